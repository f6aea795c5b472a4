"""Make an expert for a task and write its demonstrations (FA-OPD).

    python collect_experts.py --env-id Hopper-v5                  # the task's recipe (RECIPES): PPO, then demos
    python collect_experts.py --env-id Hopper-v5 --algo sac       # SAC on the true reward instead
    python collect_experts.py --env-id Hopper-v5 --skip-training  # demos from the saved expert
    python collect_experts.py --env-id faopd_envs:HandRotate-v0   # a planner (MPPI): no training, demos directly

Each task's recipe (RECIPES, below) sets the defaults that made the shipped expert and dataset; flags override.

The expert is trained with the environment's true reward (the imitation scripts never see it), evaluated
deterministically every `eval_every` steps, and the best checkpoint by that evaluation is kept in
`experts/{env}/expert.pt`. Training resumes from `runs/experts/{env}/resume.pt` after an interruption.
Demonstrations are deterministic (mean-action) rollouts of the best checkpoint, written as .npz files in the
format documented in the README ("Demonstration file format") and read by `load_demonstrations` in every
algorithm script.

The `--algo ppo` branch is the plain PPO that faopd_ppo.py builds on (same Args plumbing, make_env, PPO
update); `charts/SPS` of the two scripts, run with the same sizes, gives FA-OPD's teacher overhead.
"""

import csv
import fcntl
import hashlib
import json
import os
import random
import shlex
import signal
import sys
import time
import zlib
from dataclasses import dataclass
from typing import Optional

import gymnasium as gym
import numpy as np
import torch
import torch.nn as nn
import torch.nn.functional as F
import torch.optim as optim
import tyro
from torch.distributions.normal import Normal
from torch.utils.tensorboard import SummaryWriter


@dataclass
class Args:
    # --- plumbing (shared section: identical in every script) -------------------------------------------
    exp_name: str = os.path.basename(__file__)[: -len(".py")]
    """the name of this experiment"""
    seed: int = 1
    """seed of the experiment"""
    torch_deterministic: bool = True
    """if toggled, `torch.backends.cudnn.deterministic=True`"""
    cuda: bool = False
    """if toggled, cuda will be used when available"""
    num_threads: int = 1
    """torch CPU threads (1 is fastest for these small networks and lets runs share cores)"""
    track: bool = False
    """if toggled, this experiment will be tracked with Weights and Biases"""
    wandb_project_name: str = "fa-opd"
    """the wandb's project name"""
    wandb_entity: Optional[str] = None
    """the entity (team) of wandb's project"""
    capture_video: bool = False
    """whether to capture videos of the agent performances (check out `videos` folder); needs moviepy"""
    save_model: bool = False
    """whether to save the final model (with its observation normaliser) into the run folder"""
    env_id: str = "Hopper-v5"
    """the id of the environment (any continuous-action gymnasium id, or `module:EnvId`)"""
    env_kwargs: str = "{}"
    """JSON dict of keyword arguments for `gym.make`"""
    total_timesteps: int = 1_000_000
    """total timesteps of the experiments"""
    eval_every: int = 25_000
    """evaluate the policy every this many env steps (0: only at the end)"""
    eval_episodes: int = 10
    """number of evaluation episodes"""
    eval_stochastic: bool = False
    """evaluate with sampled actions instead of the mean action"""
    # --- algorithm ------------------------------------------------------------------------------------------
    algo: str = "sac"
    """expert: `sac` (best per CPU hour on locomotion), `ppo` (the plain PPO of faopd_ppo.py), or a planner that
    needs no training: `maze-planner` (BFS over the maze cells + PD control; Maze2d), `fetch-script`
    (reach–grasp–carry; FetchPick), `mppi` (sampling-based MPC on the simulator; HandRotate, AntGoal)"""
    skip_training: bool = False
    """do not train: write demonstrations from the saved expert `experts/{env}/expert.pt`"""
    num_demo_episodes: int = 30
    """number of expert episodes to roll out for the demonstration pool"""
    demo_min_length: int = 0
    """discard demonstration episodes shorter than this (0: keep all); locomotion uses the full 1000 steps"""
    demo_sizes: str = "1"
    """comma-separated subsets of the pool to write besides it: `5` (first 5 trajectories, `_5traj.npz`) or
    `2500transitions` (first 2500 transitions, the last trajectory cut and marked truncated)"""
    default_demo: str = "1"
    """which of --demo-sizes (or `pool`) is written as `demos/{env}.npz`, the file every script loads by
    default (the paper's dataset for the task) instead of under its own name"""
    demo_env_kwargs: Optional[str] = None
    """JSON env kwargs for the demonstration rollouts only (e.g. Maze2d `{"coverage": 0.25}`); the expert's
    evaluation uses --env-kwargs"""
    expert_action_noise: float = 0.0
    """std of Gaussian noise added to the expert's actions, in its evaluation and demonstrations alike: a
    sub-optimal demonstrator made from a good one (the Walker2d robustness study's experts 1–5)"""
    demo_closest_return: Optional[float] = None
    """keep only the demonstration episode whose return is closest to this (the robustness study's targets)"""
    demo_success_only: bool = False
    """keep only the demonstration episodes that succeed (goal tasks)"""
    write_pool: bool = True
    """also write the whole pool as `{env}_pool{n}.npz` (off where it would only duplicate the default file)"""
    demo_name: Optional[str] = None
    """write only the pool, as `{demo_dir}/{env}_{demo_name}.npz` (e.g. the Maze2d coverage sets)"""
    demo_dir: str = "demos"
    """folder for the demonstration files"""
    mppi_samples: int = 32
    """(mppi) K: noisy action sequences per step (HandRotate 32, AntGoal 16)"""
    mppi_horizon: int = 8
    """(mppi) H: planning horizon in env steps (HandRotate 8, AntGoal 10)"""
    mppi_sigma: float = 0.5
    """(mppi) standard deviation of the action noise"""
    mppi_temperature: float = 0.05
    """(mppi) λ of the exponential weighting of the sequences' costs (HandRotate 0.05, AntGoal 0.1)"""
    mppi_knots: int = 0
    """(mppi) noise drawn at this many knots and interpolated over the horizon (0: per step; AntGoal 4)"""
    expert_dir: str = "experts"
    """folder for the expert checkpoints (`{expert_dir}/{env}/expert.pt`)"""
    resume: Optional[str] = None
    """(PPO) resume from this checkpoint.pt (default: the expert run's own checkpoint, if any)"""
    reward_norm: bool = True
    """(PPO) divide rewards by the running std of the discounted return (CleanRL's NormalizeReward)"""
    reward_clip: float = 10.0
    """(PPO) clip |reward| to this value after normalisation (0: no clip)"""
    # >>> shared: args-ppo
    num_envs: int = 32
    """the number of parallel game environments (reference: 32)"""
    num_steps: int = 128
    """the number of steps to run in each environment per policy rollout (reference: 128 locomotion)"""
    learning_rate: float = 3e-4
    """the learning rate of the student optimizer (paper: student_lr 1e-4; 3e-4 learns faster at 1M steps: README)"""
    adam_eps: float = 1e-5
    """Adam epsilon (reference: 1e-12; CleanRL: 1e-5)"""
    anneal_lr: bool = True
    """Toggle learning rate annealing for policy and value networks"""
    gamma: float = 0.99
    """the discount factor gamma"""
    gae_lambda: float = 0.95
    """the lambda for the general advantage estimation"""
    num_minibatches: int = 32
    """the number of mini-batches"""
    update_epochs: int = 10
    """the K epochs to update the policy"""
    norm_adv: bool = True
    """Toggles advantages normalization"""
    clip_coef: float = 0.2
    """the surrogate clipping coefficient"""
    clip_vloss: bool = False
    """clip the value loss at ±clip_coef around the old value (reference, on normalised rewards; our returns are
    in the hundreds, where a ±0.2 clip stalls the critic: README "Deviations")"""
    ent_coef: float = 0.001
    """coefficient of the entropy (reference: 0.001)"""
    vf_coef: float = 0.5
    """coefficient of the value function"""
    max_grad_norm: float = 0.5
    """the maximum norm for the gradient clipping"""
    target_kl: Optional[float] = None
    """the target KL divergence threshold"""
    hidden_size: int = 256
    """width of the student's actor and critic (2 tanh layers; reference: 256)"""
    init_logstd: float = -1.0
    """the student's initial log σ, every action dimension (paper: 0, σ = 1; here σ = 0.37: README 'Deviations')"""
    norm_obs: bool = True
    """running mean/std observation normalisation (paper: state_norm True); the teacher uses the same one"""
    norm_obs_until: float = 1.0
    """update the running observation statistics during this fraction of the budget only, then freeze them
    (late in a run the weights, whose learning rate anneals to 0, no longer follow statistics that still move:
    README 'Late collapses'); 1.0: to the end"""
    timeout_terminal: bool = False
    """treat time-limit truncations as terminal, without bootstrapping (the reference on locomotion; biased)"""
    # <<< shared: args-ppo
    # SAC (Haarnoja et al. 2018, CleanRL defaults)
    buffer_size: int = 1_000_000
    """the replay memory buffer size (SAC uses --gamma of the PPO section too)"""
    tau: float = 0.005
    """target smoothing coefficient"""
    sac_batch_size: int = 256
    """(SAC) the batch size of sample from the replay memory"""
    learning_starts: int = 5000
    """timestep to start learning"""
    policy_lr: float = 3e-4
    """the learning rate of the policy network optimizer"""
    q_lr: float = 1e-3
    """the learning rate of the Q network optimizer"""
    policy_frequency: int = 2
    """the frequency of training policy (delayed)"""
    alpha: float = 0.2
    """entropy regularization coefficient (initial value when autotuned)"""
    autotune: bool = True
    """automatic tuning of the entropy coefficient"""
    checkpoint_every: int = 50_000
    """save a resumable checkpoint every this many steps"""

    # >>> shared: args-derived
    batch_size: int = 0
    """the batch size (computed in runtime)"""
    minibatch_size: int = 0
    """the mini-batch size (computed in runtime)"""
    num_iterations: int = 0
    """the number of iterations (computed in runtime)"""
    # <<< shared: args-derived


# >>> shared: make-env
def make_env(env_id, env_kwargs, idx, capture_video, run_name):
    """One env: Dict observations flattened, episode statistics recorded. Actions are clipped to the bounds
    by the caller, not by a wrapper, so the executed action is explicit and the action space keeps
    its finite bounds."""

    def thunk():
        if capture_video and idx == 0:
            env = gym.make(env_id, render_mode="rgb_array", **env_kwargs)
            env = gym.wrappers.RecordVideo(env, f"videos/{run_name}")
        else:
            env = gym.make(env_id, **env_kwargs)
        if isinstance(env.observation_space, gym.spaces.Dict):
            env = gym.wrappers.FlattenObservation(env)
        env = gym.wrappers.RecordEpisodeStatistics(env)
        return env

    return thunk


def make_vector_env(args, num_envs, run_name, capture_video=False):
    """SAME_STEP autoreset: a finished episode's true last observation is in info['final_obs'] and
    the observation returned with it already belongs to the next episode, so no transition spans two."""
    try:
        env_kwargs = json.loads(args.env_kwargs)
        envs = gym.vector.SyncVectorEnv(
            [make_env(args.env_id, env_kwargs, i, capture_video, run_name) for i in range(num_envs)],
            autoreset_mode=gym.vector.AutoresetMode.SAME_STEP)
    except (gym.error.Error, ModuleNotFoundError, ImportError, AttributeError, json.JSONDecodeError, TypeError,
            ValueError) as e:  # an unknown id or module, or kwargs the env does not take
        sys.exit(f"error: cannot make env {args.env_id!r} with kwargs {args.env_kwargs}: {e}. Check the id "
                 f"(`python -c 'import gymnasium; gymnasium.pprint_registry()'`) or use module:EnvId.")
    if not isinstance(envs.single_action_space, gym.spaces.Box):
        sys.exit(f"error: {args.env_id} has a {type(envs.single_action_space).__name__} action space; "
                 "these scripts need continuous (Box) actions")
    return envs
# <<< shared: make-env


# >>> shared: demonstrations
def load_demonstrations(path, envs, args):
    """Load an expert .npz (README 'Demonstration file format') for the env of `envs`; exit with a one-line
    error if unusable: unreadable, the wrong shapes, another env's, or actions outside this env's bounds."""
    obs_dim = int(np.prod(envs.single_observation_space.shape))
    act_dim = int(np.prod(envs.single_action_space.shape))
    if not os.path.isfile(path):
        sys.exit(f"error: demonstration file {path!r} not found; make it with `python collect_experts.py "
                 f"--env-id <env>` or pass --demo-path")
    try:
        with np.load(path, allow_pickle=False) as data:
            demo = {k: data[k] for k in data.files}
        metadata = json.loads(str(demo.get("metadata", "{}")))
    except Exception as e:  # zip, pickle or JSON errors all mean the same thing to the user
        sys.exit(f"error: demonstration file {path!r} is malformed ({type(e).__name__}: {e}); re-create it with "
                 "collect_experts.py")
    missing = [k for k in ("observations", "actions") if k not in demo]
    if missing:
        sys.exit(f"error: demonstration file {path!r} lacks {missing}; re-create it with collect_experts.py")
    obs, act = demo["observations"], demo["actions"]
    if obs.ndim != 2 or act.ndim != 2 or len(obs) != len(act) or len(obs) == 0:
        sys.exit(f"error: demonstration file {path!r} has observations {obs.shape} and actions {act.shape}; "
                 "expected (N, obs_dim) and (N, act_dim) with the same N > 0")
    if obs.shape[1] != obs_dim or act.shape[1] != act_dim:
        sys.exit(f"error: demonstrations {path!r} have obs/action dims {obs.shape[1]}/{act.shape[1]} but the env "
                 f"has {obs_dim}/{act_dim}; pass the demo file made for this --env-id (metadata says "
                 f"{metadata.get('env_id', 'unknown')})")
    if not (np.isfinite(obs).all() and np.isfinite(act).all()):
        sys.exit(f"error: demonstration file {path!r} holds NaN or inf; re-create it with collect_experts.py")
    if metadata.get("env_id", args.env_id) != args.env_id:
        sys.exit(f"error: demonstrations {path!r} were made on {metadata['env_id']}, not on --env-id {args.env_id}; "
                 "pass the file made for this env (or make one with collect_experts.py)")
    low, high = envs.single_action_space.low, envs.single_action_space.high
    if (act < low - 1e-5).any() or (act > high + 1e-5).any():
        sys.exit(f"error: demonstrations {path!r} hold actions in [{act.min():.3g}, {act.max():.3g}], outside "
                 f"{args.env_id}'s bounds [{low.min():.3g}, {high.max():.3g}]; were they made for this env?")
    return demo, metadata
# <<< shared: demonstrations


# >>> shared: evaluation
def evaluate(act, args, num_episodes, seed, video=None):
    """Run `num_episodes` fresh episodes, one per env of a separate vector env; `act(raw_obs) -> actions`
    maps a batch of raw observations to actions. Returns per-episode returns, success flags and lengths.
    With `video` (a run name), env 0's episodes are recorded under videos/{video}/."""
    envs = make_vector_env(args, num_episodes, video or "eval", capture_video=video is not None)
    low, high = envs.single_action_space.low, envs.single_action_space.high
    obs, _ = envs.reset(seed=seed)
    returns, successes, lengths = np.zeros(num_episodes), np.zeros(num_episodes), np.zeros(num_episodes)
    running = np.ones(num_episodes, dtype=bool)
    while running.any():
        obs, reward, term, trunc, infos = envs.step(np.clip(act(obs), low, high))
        returns += reward * running
        lengths += running
        for key in ("success", "is_success"):
            if key in infos:
                successes = np.maximum(successes, np.asarray(infos[key], dtype=float) * running)
            if "final_info" in infos and key in infos["final_info"]:
                successes = np.maximum(successes, np.asarray(infos["final_info"][key], dtype=float) * running)
        running &= ~(term | trunc)
    envs.close()
    return returns, successes, lengths
# <<< shared: evaluation


# >>> shared: resume
# Flags that may differ on --resume (where the output goes, how long to run); every other one must match.
RESUME_MAY_CHANGE = {"resume", "track", "wandb_project_name", "wandb_entity", "num_threads", "cuda", "save_model",
                     "capture_video", "total_timesteps", "num_gradient_steps", "num_iterations"}


def state_digest(obj, digest=None):
    """sha256 of a checkpoint's contents, tensors and arrays by their bytes: a corrupted file is refused."""
    digest = hashlib.sha256() if digest is None else digest
    if isinstance(obj, torch.Tensor):
        obj = obj.detach().cpu().contiguous().reshape(-1)
        digest.update(f"{obj.dtype}{obj.numel()}".encode())
        digest.update(obj.view(torch.uint8).numpy().tobytes())
    elif isinstance(obj, np.ndarray):
        digest.update(f"{obj.dtype}{obj.shape}".encode() + obj.tobytes())
    elif isinstance(obj, dict):
        for key in sorted(obj, key=str):
            digest.update(repr(key).encode())
            state_digest(obj[key], digest)
    elif isinstance(obj, (list, tuple)):
        digest.update(f"{type(obj).__name__}{len(obj)}".encode())
        for item in obj:
            state_digest(item, digest)
    else:
        digest.update(repr(obj).encode())
    return digest


def load_checkpoint(path, args):
    """The state a --resume checkpoint holds; a one-line exit if it is missing or corrupted, or was written by
    another script or with other flags."""
    if not os.path.isfile(path):
        sys.exit(f"error: --resume {path!r} is not a file; pass the checkpoint.pt of an interrupted run")
    try:
        state = torch.load(path, weights_only=False, map_location="cpu")
        expected = state.pop("sha256")
    except Exception as e:  # not a torch file, or not one of our checkpoints
        sys.exit(f"error: --resume {path!r} is not a checkpoint of this code ({type(e).__name__}); pass the "
                 "checkpoint.pt of an interrupted run")
    if state_digest(state).hexdigest() != expected:
        sys.exit(f"error: --resume {path!r} is corrupted (its checksum does not match); start the run afresh")
    script = os.path.basename(__file__)
    if state.get("script") != script:
        sys.exit(f"error: --resume {path!r} was written by {state.get('script')}, not {script}; resume it with that")
    for key, value in vars(args).items():
        if key not in RESUME_MAY_CHANGE and key in state["args"] and state["args"][key] != value:
            sys.exit(f"error: --resume {path!r} was made with --{key.replace('_', '-')} {state['args'][key]!r}, "
                     f"not {value!r}; resume with the flags the run was started with")
    return state
# <<< shared: resume


# >>> shared: ppo-agent
def layer_init(layer, std=np.sqrt(2), bias_const=0.0):
    torch.nn.init.orthogonal_(layer.weight, std)
    torch.nn.init.constant_(layer.bias, bias_const)
    return layer


class RunningMeanStd(nn.Module):
    """Running observation mean/var (parallel Welford); a module so the statistics save with the model."""

    def __init__(self, shape, epsilon=1e-4, clip=10.0):
        super().__init__()
        self.register_buffer("mean", torch.zeros(shape, dtype=torch.float64))
        self.register_buffer("var", torch.ones(shape, dtype=torch.float64))
        self.register_buffer("count", torch.tensor(epsilon, dtype=torch.float64))
        self.clip = clip

    def update(self, x):
        x = torch.as_tensor(x, dtype=torch.float64)
        batch_mean, batch_var, batch_count = x.mean(0), x.var(0, unbiased=False), x.shape[0]
        delta, tot = batch_mean - self.mean, self.count + batch_count
        self.mean += delta * batch_count / tot
        m2 = self.var * self.count + batch_var * batch_count + delta**2 * self.count * batch_count / tot
        self.var.copy_(m2 / tot)
        self.count.copy_(tot)

    def forward(self, x):
        x = torch.as_tensor(x, dtype=torch.float64)
        return torch.clamp((x - self.mean) / torch.sqrt(self.var + 1e-8), -self.clip, self.clip).float()


class Agent(nn.Module):
    """Diagonal Gaussian MLP student: state-dependent mean, one global learnable log-std (initial value given)."""

    def __init__(self, obs_dim, act_dim, hidden, norm_obs=True, init_logstd=0.0):
        super().__init__()
        self.obs_rms = RunningMeanStd(obs_dim)
        self.norm_obs = norm_obs
        self.critic = nn.Sequential(
            layer_init(nn.Linear(obs_dim, hidden)), nn.Tanh(),
            layer_init(nn.Linear(hidden, hidden)), nn.Tanh(),
            layer_init(nn.Linear(hidden, 1), std=1.0),
        )
        self.actor_mean = nn.Sequential(
            layer_init(nn.Linear(obs_dim, hidden)), nn.Tanh(),
            layer_init(nn.Linear(hidden, hidden)), nn.Tanh(),
            layer_init(nn.Linear(hidden, act_dim), std=0.01),
        )
        self.actor_logstd = nn.Parameter(torch.full((1, act_dim), float(init_logstd)))

    def normalize(self, raw_obs):
        """Raw observations → the student's (and the teacher's) input; never updates the statistics."""
        return self.obs_rms(raw_obs) if self.norm_obs else torch.as_tensor(raw_obs, dtype=torch.float32)

    def act(self, raw_obs, stochastic=False):
        """Deployment: raw observations (batch) → actions (numpy), mean action unless `stochastic`."""
        with torch.no_grad():
            x = self.normalize(raw_obs)
            action = self.get_action_and_value(x)[0] if stochastic else self.actor_mean(x)
        return action.numpy()

    def get_value(self, x):
        return self.critic(x)

    def get_action_and_value(self, x, action=None):
        action_mean = self.actor_mean(x)
        action_std = torch.exp(self.actor_logstd.expand_as(action_mean))
        probs = Normal(action_mean, action_std, validate_args=False)  # diverged weights: the loss check says so
        if action is None:
            action = probs.sample()
        return action, probs.log_prob(action).sum(1), probs.entropy().sum(1), self.critic(x)


def save_model(path, agent, args, **extra):
    """The student with its observation normaliser (`obs_rms.*` in the state dict), its sizes and `extra`."""
    torch.save({"agent": agent.state_dict(), "obs_dim": agent.critic[0].in_features,
                "act_dim": agent.actor_logstd.shape[1], "args": vars(args), **extra}, path + ".tmp")
    os.replace(path + ".tmp", path)  # atomic: a kill never leaves half a model


def load_model(path, args):
    ck = torch.load(path, weights_only=False, map_location="cpu")
    agent = Agent(ck["obs_dim"], ck["act_dim"], ck["args"]["hidden_size"], ck["args"]["norm_obs"])
    agent.load_state_dict(ck["agent"])
    return agent
# <<< shared: ppo-agent


LOG_STD_MAX = 2
LOG_STD_MIN = -5


class SoftQNetwork(nn.Module):
    def __init__(self, obs_dim, act_dim):
        super().__init__()
        self.net = nn.Sequential(nn.Linear(obs_dim + act_dim, 256), nn.ReLU(), nn.Linear(256, 256), nn.ReLU(),
                                 nn.Linear(256, 1))

    def forward(self, x, a):
        return self.net(torch.cat([x, a], 1))


class SACActor(nn.Module):
    def __init__(self, obs_dim, action_space):
        super().__init__()
        act_dim = int(np.prod(action_space.shape))
        self.trunk = nn.Sequential(nn.Linear(obs_dim, 256), nn.ReLU(), nn.Linear(256, 256), nn.ReLU())
        self.fc_mean = nn.Linear(256, act_dim)
        self.fc_logstd = nn.Linear(256, act_dim)
        self.register_buffer("action_scale", torch.tensor((action_space.high - action_space.low) / 2.0,
                                                          dtype=torch.float32))
        self.register_buffer("action_bias", torch.tensor((action_space.high + action_space.low) / 2.0,
                                                         dtype=torch.float32))

    def forward(self, x):
        h = self.trunk(x)
        mean = self.fc_mean(h)
        log_std = torch.tanh(self.fc_logstd(h))
        log_std = LOG_STD_MIN + 0.5 * (LOG_STD_MAX - LOG_STD_MIN) * (log_std + 1)
        return mean, log_std

    def get_action(self, x):
        mean, log_std = self(x)
        normal = Normal(mean, log_std.exp())
        x_t = normal.rsample()
        y_t = torch.tanh(x_t)
        action = y_t * self.action_scale + self.action_bias
        log_prob = normal.log_prob(x_t) - torch.log(self.action_scale * (1 - y_t.pow(2)) + 1e-6)
        return action, log_prob.sum(1, keepdim=True), torch.tanh(mean) * self.action_scale + self.action_bias


def rollout_episodes(env_id, env_kwargs, act_fn, num_episodes, seed, max_steps=None, make_act=None,
                     progress_path=None, label="episodes"):
    """Run `num_episodes` episodes with `act_fn(obs) -> action` (at most `max_steps` steps each, the last
    marked truncated); return a list of per-episode dicts of arrays. A planner that needs the simulator passes
    `make_act(env) -> (act_fn, reset_fn)` instead. With `progress_path`, finished episodes are saved there as
    they come and a restarted call continues after them (slow planners resume after an interruption)."""
    env = make_env(env_id, env_kwargs, 0, False, "")()
    reset_fn = None
    if make_act is not None:
        act_fn, reset_fn = make_act(env)
    episodes, start = [], time.time()
    if progress_path and os.path.exists(progress_path):
        with np.load(progress_path, allow_pickle=True) as saved:
            episodes = list(saved["episodes"])
        print(f"resuming {label}: {len(episodes)} of {num_episodes} episodes done ({progress_path})")
    for ep in range(len(episodes), num_episodes):
        obs, _ = env.reset(seed=seed + ep)
        if reset_fn is not None:
            reset_fn()
        rec = {k: [] for k in ("observations", "actions", "next_observations", "rewards", "terminations",
                               "truncations", "successes")}
        done = False
        while not done:
            # The action the env executes (clipped to its bounds) is the one the expert demonstrates.
            action = np.clip(act_fn(obs), env.action_space.low, env.action_space.high)
            next_obs, reward, term, trunc, info = env.step(action)
            rec["observations"].append(obs)
            rec["actions"].append(action)
            rec["next_observations"].append(next_obs)
            rec["rewards"].append(reward)
            rec["terminations"].append(term)
            rec["truncations"].append(trunc)
            rec["successes"].append(float(info.get("success", info.get("is_success", 0.0))))
            if max_steps is not None and len(rec["rewards"]) >= max_steps and not term:
                trunc = rec["truncations"][-1] = True
            obs, done = next_obs, term or trunc
        episodes.append({k: np.asarray(v) for k, v in rec.items()})
        if progress_path or num_episodes >= 50:
            if (ep + 1) % 10 == 0 or ep + 1 == num_episodes:
                rate = np.mean([e["successes"].max() for e in episodes])
                print(f"{label}: {ep + 1}/{num_episodes} episodes, success {rate:.3f}, "
                      f"{(time.time() - start) / 60:.1f} min", flush=True)
            if progress_path:
                os.makedirs(os.path.dirname(progress_path) or ".", exist_ok=True)
                np.savez(progress_path + ".tmp.npz", episodes=np.array(episodes + [None], dtype=object)[:-1])
                os.replace(progress_path + ".tmp.npz", progress_path)  # atomic: a kill never leaves half a file
    env.close()
    return episodes


# --- planner experts (no training; they use the task's structure or its simulator) --------------------------
def maze_planner(env):
    """Maze2d: breadth-first search over the maze's free cells from the point's cell to the goal's, then PD
    control towards the next cell's centre (the goal itself in the goal's cell)."""
    from collections import deque

    from faopd_envs import MEDIUM_MAZE

    walls = np.array(MEDIUM_MAZE)
    cell_of = lambda xy: (int(np.floor(4 - xy[1])), int(np.floor(xy[0] + 4)))  # noqa: E731 (maze centred)
    centre = lambda c: np.array([c[1] + 0.5 - 4, 4 - (c[0] + 0.5)])  # noqa: E731

    def next_cell(start, goal):
        previous, queue = {start: None}, deque([start])
        while queue:
            c = queue.popleft()
            if c == goal:
                break
            for d in ((1, 0), (-1, 0), (0, 1), (0, -1)):
                n = (c[0] + d[0], c[1] + d[1])
                if walls[n] == 0 and n not in previous:
                    previous[n] = c
                    queue.append(n)
        path = [goal]
        while previous[path[-1]] is not None:
            path.append(previous[path[-1]])
        return path[-2] if len(path) > 1 else None

    def act(obs):
        pos, vel, goal = obs[:2], obs[2:4], obs[4:6]
        step = next_cell(cell_of(pos), cell_of(goal))
        target = goal if step is None else centre(step)
        return np.clip(10.0 * (target - pos) - 1.0 * vel, -1.0, 1.0)

    return act, None


def fetch_script(env):
    """FetchPick: move above the object with the gripper open, descend, close, carry the object to the goal."""

    def act(obs):
        grip, obj, rel, fingers, goal = obs[0:3], obs[3:6], obs[6:9], obs[9:11], obs[13:16]
        action = np.zeros(4)
        if np.linalg.norm(rel) < 0.02 and fingers.sum() < 0.06:  # grasped: carry
            action[:3], action[3] = 10.0 * (goal - obj), -1.0
        elif np.linalg.norm(rel) < 0.012:                         # at the object: close
            action[3] = -1.0
        elif np.linalg.norm(rel[:2]) > 0.01:                      # above it, open
            action[:3], action[3] = 10.0 * (obj + np.array([0.0, 0.0, 0.04]) - grip), 1.0
        else:                                                      # descend, open
            action[:3], action[3] = 10.0 * (obj - grip), 1.0
        return np.clip(action, -1.0, 1.0)

    return act, None


def quat_mul(a, b):
    """Hamilton product of (..., 4) quaternions (w, x, y, z)."""
    w1, x1, y1, z1 = np.moveaxis(a, -1, 0)
    w2, x2, y2, z2 = np.moveaxis(b, -1, 0)
    return np.stack([w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2, w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                     w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2, w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2], -1)


def make_mppi(args):
    """MPPI (model-predictive path integral control) with the simulator as its model: from the saved full
    physics state, `mujoco.rollout` plays K noisy action sequences of H env steps; the plan is their average
    weighted by exp(−cost/λ), warm-started by shifting. Costs: HandRotate, the block's rotation error (plus a
    drop penalty); AntGoal, the distance to the goal plus tilt, height and flip penalties and a small control
    cost (without the flip penalty it reaches the goal by cartwheeling)."""
    import faopd_envs
    import mujoco
    from mujoco import rollout

    def make_act(env):
        task = env
        while not isinstance(task, (faopd_envs.HandRotate, faopd_envs.AntGoal)):
            if not hasattr(task, "env"):
                sys.exit(f"error: --algo mppi supports faopd_envs:HandRotate-v0 and faopd_envs:AntGoal-v0, "
                         f"not {args.env_id}")
            task = task.env
        sim = task.unwrapped
        model, data = sim.model, sim.data
        spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
        state = np.empty(mujoco.mj_stateSize(model, spec))
        rollout_data = [mujoco.MjData(model)]
        rng = np.random.default_rng(args.seed)
        horizon, samples, knots = args.mppi_horizon, args.mppi_samples, args.mppi_knots
        if knots:  # linear interpolation from the knots to the steps, as an (H, knots) matrix
            grid = np.linspace(0, 1, knots)
            interp = np.stack([np.interp(np.linspace(0, 1, horizon), grid, np.eye(knots)[i]) for i in range(knots)], 1)
        plan = np.zeros((horizon, model.nu))
        rest_height = {}  # HandRotate: the block's height at reset (the drop penalty's reference)
        if isinstance(task, faopd_envs.HandRotate):
            substeps = sim.n_substeps
            lo, hi = model.actuator_ctrlrange[:, 0], model.actuator_ctrlrange[:, 1]
            to_ctrl = lambda a: np.clip((hi + lo) / 2 + a * (hi - lo) / 2, lo, hi)  # noqa: E731 (hand_env)
            adr = model.jnt_qposadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, "object:joint")]

            def cost(qpos, actions):
                target_conj = sim.goal[3:] * np.array([1.0, -1.0, -1.0, -1.0])
                diff = quat_mul(qpos[..., adr + 3:adr + 7], np.broadcast_to(target_conj, qpos[..., :4].shape))
                angle = 2 * np.arccos(np.clip(np.abs(diff[..., 0]), 0.0, 1.0))
                drop = np.maximum(0.0, rest_height["z"] - qpos[..., adr + 2] - 0.02)
                return (angle + 50.0 * drop).sum(1)
        else:
            substeps = sim.frame_skip
            to_ctrl = lambda a: a  # noqa: E731 (Ant: ctrl = action)

            def cost(qpos, actions):
                distance = np.linalg.norm(qpos[..., :2] - task.goal, axis=-1)
                _, x, y, _ = np.moveaxis(qpos[..., 3:7], -1, 0)
                up = 1 - 2 * (x * x + y * y)  # z component of the torso's up axis
                height = qpos[..., 2]
                penalty = (1.0 - up) + 5.0 * (np.maximum(0, 0.3 - height) + np.maximum(0, height - 1.0)) \
                    + 50.0 * (up < 0.2)
                return (distance + penalty).sum(1) + 0.01 * (actions ** 2).sum((1, 2))

        def reset():
            plan[:] = 0.0
            if isinstance(task, faopd_envs.HandRotate):
                rest_height["z"] = data.qpos[adr + 2]

        def act(obs):
            nonlocal plan
            mujoco.mj_getState(model, data, state, spec)
            if knots:
                noise = np.einsum("hn,knu->khu", interp, rng.normal(0, args.mppi_sigma, (samples, knots, model.nu)))
            else:
                noise = rng.normal(0, args.mppi_sigma, (samples, horizon, model.nu))
            noise[0] = 0.0  # the warm-started plan itself is one of the candidates
            actions = np.clip(plan[None] + noise, -1.0, 1.0)
            states, _ = rollout.rollout(model, rollout_data, state, np.repeat(to_ctrl(actions), substeps, axis=1))
            qpos = states[:, substeps - 1::substeps, 1:1 + model.nq]  # state = (time, qpos, qvel, …)
            c = cost(qpos, actions)
            weights = np.exp(-(c - c.min()) / args.mppi_temperature)
            plan = np.einsum("k,khu->hu", weights / weights.sum(), actions)
            action, plan = plan[0].copy(), np.concatenate([plan[1:], plan[-1:]])
            return action

        return act, reset

    return make_act


PLANNERS = {"maze-planner": lambda args: maze_planner, "fetch-script": lambda args: fetch_script, "mppi": make_mppi}

# Each task's recipe: the defaults `python collect_experts.py --env-id <id>` starts from (any flag overrides
# them). They make the shipped experts and datasets; times measured on this 2-core machine (README "Tasks").
LOCOMOTION = dict(algo="ppo", eval_every=100_000, num_demo_episodes=30, demo_min_length=1000,
                  clip_vloss=True, init_logstd=0.0)  # the shipped experts' settings: value clipping, σ0 = 1
RECIPES = {
    "Hopper-v5": dict(LOCOMOTION, total_timesteps=3_000_000, demo_sizes="1"),
    "Walker2d-v5": dict(LOCOMOTION, total_timesteps=2_000_000,
                        demo_sizes="1,1000transitions,1500transitions,2000transitions,2500transitions"),
    "faopd_envs:Maze2d-v0": dict(algo="maze-planner", eval_episodes=100, num_demo_episodes=100, demo_sizes="",
                                 demo_env_kwargs='{"coverage": 0.25}', default_demo="pool", write_pool=False),
    "faopd_envs:FetchPick-v0": dict(algo="fetch-script", eval_episodes=100, num_demo_episodes=520,
                                    demo_sizes="10000transitions", default_demo="10000transitions", write_pool=False),
    "faopd_envs:HandRotate-v0": dict(algo="mppi", eval_episodes=100, num_demo_episodes=610,
                                     demo_sizes="10000transitions", default_demo="10000transitions",
                                     write_pool=False, demo_success_only=True),
    "faopd_envs:AntGoal-v0": dict(algo="mppi", mppi_samples=16, mppi_horizon=10, mppi_temperature=0.1,
                                  mppi_knots=4, eval_episodes=100, num_demo_episodes=50, demo_sizes="",
                                  default_demo="pool", write_pool=False, demo_success_only=True),
}


def parse_args():
    """tyro's parse, with the defaults of the task's recipe (if it has one) in place of the generic ones."""
    argv, env_id = sys.argv[1:], Args.env_id
    for i, arg in enumerate(argv):
        if arg == "--env-id" and i + 1 < len(argv):
            env_id = argv[i + 1]
        elif arg.startswith("--env-id="):
            env_id = arg.split("=", 1)[1]
    return tyro.cli(Args, default=Args(env_id=env_id, **RECIPES.get(env_id, {})))


def first_transitions(episodes, n):
    """The first n transitions of a list of episodes: whole episodes, then the start of the next one, cut and
    marked truncated (not terminated) at the cut."""
    out, total = [], 0
    for e in episodes:
        if total >= n:
            break
        take = min(len(e["rewards"]), n - total)
        cut = {k: v[:take].copy() for k, v in e.items()}
        if take < len(e["rewards"]):
            cut["terminations"][-1], cut["truncations"][-1] = False, True
        out.append(cut)
        total += take
    if total < n:
        sys.exit(f"error: the pool holds {total} transitions, fewer than the {n} asked for; raise --num-demo-episodes")
    return out


def write_demonstrations(path, episodes, metadata):
    """Write episodes to one .npz (float32 arrays, flat over steps; README: 'Demonstration file format')."""
    cat = lambda k, dt: np.concatenate([e[k] for e in episodes]).astype(dt)
    starts = np.concatenate([np.arange(len(e["rewards"])) == 0 for e in episodes])
    returns = [float(e["rewards"].sum()) for e in episodes]
    meta = dict(metadata, num_trajectories=len(episodes), num_transitions=int(starts.size),
                returns=returns, mean_return=float(np.mean(returns)),
                success_rate=float(np.mean([e["successes"].max() for e in episodes])))
    os.makedirs(os.path.dirname(path) or ".", exist_ok=True)
    np.savez_compressed(path, observations=cat("observations", np.float32), actions=cat("actions", np.float32),
                        next_observations=cat("next_observations", np.float32),
                        rewards=cat("rewards", np.float32), terminations=cat("terminations", bool),
                        truncations=cat("truncations", bool), episode_starts=starts,
                        metadata=np.array(json.dumps(meta)))
    return meta


def train_sac(args, envs, writer, run_dir, expert_path):
    obs_dim = int(np.prod(envs.single_observation_space.shape))
    act_dim = int(np.prod(envs.single_action_space.shape))
    actor = SACActor(obs_dim, envs.single_action_space)
    qf1, qf2 = SoftQNetwork(obs_dim, act_dim), SoftQNetwork(obs_dim, act_dim)
    qf1_target, qf2_target = SoftQNetwork(obs_dim, act_dim), SoftQNetwork(obs_dim, act_dim)
    qf1_target.load_state_dict(qf1.state_dict())
    qf2_target.load_state_dict(qf2.state_dict())
    q_optimizer = torch.optim.Adam(list(qf1.parameters()) + list(qf2.parameters()), lr=args.q_lr)
    actor_optimizer = torch.optim.Adam(actor.parameters(), lr=args.policy_lr)
    target_entropy = -float(act_dim)
    log_alpha = torch.tensor([float(np.log(args.alpha))], requires_grad=True)
    a_optimizer = torch.optim.Adam([log_alpha], lr=args.q_lr)
    alpha = log_alpha.exp().item()

    n = min(args.buffer_size, args.total_timesteps)
    buf = dict(obs=np.zeros((n, obs_dim), np.float32), next_obs=np.zeros((n, obs_dim), np.float32),
               actions=np.zeros((n, act_dim), np.float32), rewards=np.zeros(n, np.float32),
               terms=np.zeros(n, np.float32))
    start_step, best_eval, buf_pos, buf_full = 0, -np.inf, 0, False
    resume_path = os.path.join(run_dir, "resume.pt")
    if os.path.exists(resume_path):
        ck = torch.load(resume_path, weights_only=False)
        for m, k in ((actor, "actor"), (qf1, "qf1"), (qf2, "qf2"), (qf1_target, "qf1_target"),
                     (qf2_target, "qf2_target"), (q_optimizer, "q_opt"), (actor_optimizer, "actor_opt"),
                     (a_optimizer, "a_opt")):
            m.load_state_dict(ck[k])
        with torch.no_grad():
            log_alpha.copy_(ck["log_alpha"])
        alpha = log_alpha.exp().item()
        buf, buf_pos, buf_full = ck["buf"], ck["buf_pos"], ck["buf_full"]
        n = len(buf["rewards"])
        start_step, best_eval = ck["global_step"], ck["best_eval"]
        print(f"resumed from {resume_path} at step {start_step} (best eval {best_eval:.1f})")

    def deterministic_action(raw_obs):
        with torch.no_grad():
            return actor.get_action(torch.as_tensor(raw_obs, dtype=torch.float32))[2].numpy()

    envs.single_action_space.seed(args.seed + start_step)
    obs, _ = envs.reset(seed=args.seed + start_step)
    start_time, sps_step = time.time(), start_step
    for global_step in range(start_step, args.total_timesteps):
        if global_step < args.learning_starts:
            actions = np.array([envs.single_action_space.sample() for _ in range(envs.num_envs)])
        else:
            with torch.no_grad():
                actions = actor.get_action(torch.as_tensor(obs, dtype=torch.float32))[0].numpy()
        next_obs, rewards, terminations, truncations, infos = envs.step(actions)
        if "episode" in infos:
            for i in np.nonzero(infos["_episode"])[0]:
                writer.add_scalar("charts/episodic_return", infos["episode"]["r"][i], global_step)
                writer.add_scalar("charts/episodic_length", infos["episode"]["l"][i], global_step)
        # SAME_STEP autoreset: the true last observation of a finished episode is in final_obs.
        real_next_obs = next_obs.copy()
        if "final_obs" in infos:
            for i in np.nonzero(infos["_final_obs"])[0]:
                real_next_obs[i] = infos["final_obs"][i]
        i = buf_pos
        buf["obs"][i], buf["next_obs"][i], buf["actions"][i] = obs[0], real_next_obs[0], actions[0]
        buf["rewards"][i], buf["terms"][i] = rewards[0], float(terminations[0])  # truncation bootstraps
        buf_pos = (buf_pos + 1) % n
        buf_full = buf_full or buf_pos == 0
        obs = next_obs

        if global_step >= args.learning_starts:
            idx = np.random.randint(0, n if buf_full else buf_pos, args.sac_batch_size)
            b = {k: torch.as_tensor(v[idx]) for k, v in buf.items()}
            with torch.no_grad():
                next_a, next_logp, _ = actor.get_action(b["next_obs"])
                min_q_next = torch.min(qf1_target(b["next_obs"], next_a), qf2_target(b["next_obs"], next_a))
                min_q_next = min_q_next - alpha * next_logp
                target_q = b["rewards"] + (1 - b["terms"]) * args.gamma * min_q_next.view(-1)
            qf1_a, qf2_a = qf1(b["obs"], b["actions"]).view(-1), qf2(b["obs"], b["actions"]).view(-1)
            qf_loss = F.mse_loss(qf1_a, target_q) + F.mse_loss(qf2_a, target_q)
            q_optimizer.zero_grad()
            qf_loss.backward()
            q_optimizer.step()
            if global_step % args.policy_frequency == 0:
                for _ in range(args.policy_frequency):  # TD3-style delayed, compensated policy updates
                    pi, log_pi, _ = actor.get_action(b["obs"])
                    min_q_pi = torch.min(qf1(b["obs"], pi), qf2(b["obs"], pi))
                    actor_loss = (alpha * log_pi - min_q_pi).mean()
                    actor_optimizer.zero_grad()
                    actor_loss.backward()
                    actor_optimizer.step()
                    if args.autotune:
                        with torch.no_grad():
                            _, log_pi, _ = actor.get_action(b["obs"])
                        alpha_loss = (-log_alpha.exp() * (log_pi + target_entropy)).mean()
                        a_optimizer.zero_grad()
                        alpha_loss.backward()
                        a_optimizer.step()
                        alpha = log_alpha.exp().item()
            with torch.no_grad():
                for p, tp in zip(list(qf1.parameters()) + list(qf2.parameters()),
                                 list(qf1_target.parameters()) + list(qf2_target.parameters())):
                    tp.data.mul_(1 - args.tau).add_(args.tau * p.data)
            if global_step % 1000 == 0:
                sps = int((global_step - sps_step) / (time.time() - start_time))
                writer.add_scalar("losses/qf_loss", qf_loss.item() / 2.0, global_step)
                writer.add_scalar("losses/actor_loss", actor_loss.item(), global_step)
                writer.add_scalar("losses/alpha", alpha, global_step)
                writer.add_scalar("charts/SPS", sps, global_step)

        step = global_step + 1
        if (args.eval_every and step % args.eval_every == 0) or step == args.total_timesteps:
            score = float(evaluate(deterministic_action, args, args.eval_episodes, seed=10_000 + args.seed)[0].mean())
            writer.add_scalar("eval/return", score, step)
            sps = int((step - sps_step) / (time.time() - start_time))
            print(f"step {step}: eval return {score:.1f} (best {max(best_eval, score):.1f}), SPS {sps}", flush=True)
            if score > best_eval:
                best_eval = score
                torch.save({"actor": actor.state_dict(), "algo": "sac", "obs_dim": obs_dim, "act_dim": act_dim,
                            "eval_return": score, "global_step": step, "env_id": args.env_id,
                            "env_kwargs": args.env_kwargs}, expert_path)
        if step % args.checkpoint_every == 0 or step == args.total_timesteps:
            tmp = resume_path + ".tmp"
            torch.save({"actor": actor.state_dict(), "qf1": qf1.state_dict(), "qf2": qf2.state_dict(),
                        "qf1_target": qf1_target.state_dict(), "qf2_target": qf2_target.state_dict(),
                        "q_opt": q_optimizer.state_dict(), "actor_opt": actor_optimizer.state_dict(),
                        "a_opt": a_optimizer.state_dict(), "log_alpha": log_alpha.detach(), "buf": buf,
                        "buf_pos": buf_pos, "buf_full": buf_full, "global_step": step,
                        "best_eval": best_eval}, tmp)
            os.replace(tmp, resume_path)  # atomic: an interruption never leaves a half-written checkpoint


def train_ppo(args, envs, run_name, expert_path):
    """Plain PPO on the true reward: faopd_ppo.py without the teacher (same shared sections, same sizes)."""
    obs_dim = int(np.prod(envs.single_observation_space.shape))
    act_dim = int(np.prod(envs.single_action_space.shape))
    action_low, action_high = envs.single_action_space.low, envs.single_action_space.high
    # >>> shared: logging
    resume_state = load_checkpoint(args.resume, args) if args.resume else None
    if resume_state:  # the run goes on in the checkpoint's own folder, wherever this is started from
        run_name, run_dir = resume_state["run_name"], os.path.dirname(os.path.abspath(args.resume))
    else:
        run_dir = os.path.join("runs", run_name)
    os.makedirs(run_dir, exist_ok=True)
    run_lock = open(os.path.join(run_dir, "run.lock"), "w")
    try:  # held until this process ends: two processes never write one run
        fcntl.flock(run_lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        sys.exit(f"error: another process is writing {run_dir}; let it end (or stop it), then --resume")
    if args.track:
        import wandb

        wandb.init(project=args.wandb_project_name, entity=args.wandb_entity, sync_tensorboard=True,
                   config=vars(args), name=run_name, monitor_gym=True, save_code=True)
    writer = SummaryWriter(run_dir)
    writer.add_text("hyperparameters", "|param|value|\n|-|-|\n%s" % "\n".join(
        f"|{key}|{value}|" for key, value in vars(args).items()))
    eval_csv = os.path.join(run_dir, "eval.csv")
    eval_columns = {"return_mean": "eval/return", "return_std": None, "success_rate": "eval/success_rate",
                    "length_mean": "eval/length", "sampled_return_mean": "eval/sampled_return",
                    "sampled_return_std": None, "sampled_success_rate": "eval/sampled_success_rate",
                    "sampled_length_mean": None, "episodes": None}
    previous_wall_s = resume_state["wall_s"] if resume_state else 0.0  # wall-clock before this process
    if resume_state and os.path.exists(eval_csv):  # a row written after the checkpoint is redone, not repeated
        with open(eval_csv) as f:
            kept = f.readlines()[:1 + resume_state["eval_rows"]]
        with open(eval_csv, "w") as f:
            f.writelines(kept)
    else:
        with open(eval_csv, "w") as f:
            f.write(",".join(["global_step", *eval_columns, "wall_s"]) + "\n")

    def evaluate_and_log(act, global_step, act_sampled=None, video=None):
        """Evaluation episodes of the deployed policy `act` and, if given, of the sampling policy `act_sampled`
        (the same episodes' seeds) → eval/*, a row of eval.csv; returns the row as a dict."""
        summary = {}
        for prefix, policy in (("", act), ("sampled_", act_sampled)):
            if policy is None:
                continue
            with torch.random.fork_rng(devices=[]):  # a sampling policy must not shift training's random stream
                returns, successes, lengths = evaluate(policy, args, args.eval_episodes, seed=args.seed + 10_000,
                                                       video=video if policy is act else None)
            summary.update({f"{prefix}return_mean": float(returns.mean()), f"{prefix}return_std": float(returns.std()),
                            f"{prefix}success_rate": float(successes.mean()),
                            f"{prefix}length_mean": float(lengths.mean())})
        summary["episodes"] = len(returns)
        for key, tag in eval_columns.items():
            if tag and key in summary:
                writer.add_scalar(tag, summary[key], global_step)
        with open(eval_csv, "a") as f:
            f.write(",".join([str(global_step), *(f"{summary[k]:.4f}" if isinstance(summary.get(k), float)
                                                  else str(summary.get(k, "")) for k in eval_columns),
                              f"{previous_wall_s + time.time() - start_time:.1f}"]) + "\n")
        return summary
    # <<< shared: logging

    agent = Agent(obs_dim, act_dim, args.hidden_size, args.norm_obs, args.init_logstd)
    optimizer = optim.Adam(agent.parameters(), lr=args.learning_rate, eps=args.adam_eps)
    return_rms = RunningMeanStd(())  # running std of the discounted return, for --reward-norm
    discounted_return = np.zeros(args.num_envs)

    # >>> shared: storage
    obs = torch.zeros((args.num_steps, args.num_envs, obs_dim))           # normalised, as the student saw them
    raw_obs = torch.zeros((args.num_steps, args.num_envs, obs_dim))       # raw, re-normalised for the teacher
    actions = torch.zeros((args.num_steps, args.num_envs, act_dim))       # sampled (for log-probabilities)
    env_actions = torch.zeros((args.num_steps, args.num_envs, act_dim))   # clipped, as executed
    logprobs = torch.zeros((args.num_steps, args.num_envs))
    rewards = torch.zeros((args.num_steps, args.num_envs))
    ends = torch.zeros((args.num_steps, args.num_envs))                   # episode ended at this step
    terms = torch.zeros((args.num_steps, args.num_envs))                  # ... by a termination
    truncation_bootstrap = torch.zeros((args.num_steps, args.num_envs))   # γ·V(final obs) at time-limit ends
    values = torch.zeros((args.num_steps, args.num_envs))
    # <<< shared: storage

    global_step, start_iteration = 0, 1
    if resume_state:
        agent.load_state_dict(resume_state["agent"])
        optimizer.load_state_dict(resume_state["optimizer"])
        return_rms.load_state_dict(resume_state["return_rms"])
        global_step, start_iteration = resume_state["global_step"], resume_state["iteration"] + 1
        print(f"resumed {run_name} at step {global_step}")

    def extra_checkpoint_state():
        return {"return_rms": return_rms.state_dict(), "best_eval_score": best_eval_score, "sps": sps}

    # >>> shared: checkpointing
    def save_checkpoint(iteration):
        """Everything that shapes the rest of the run, with its checksum, written atomically (an interruption
        never leaves half a file)."""
        with open(eval_csv) as f:
            eval_rows = len(f.readlines()) - 1  # a resumed run drops rows written after this checkpoint
        state = {"script": os.path.basename(__file__), "run_name": run_name, "global_step": global_step,
                 "iteration": iteration, "agent": agent.state_dict(), "optimizer": optimizer.state_dict(),
                 "args": vars(args), "eval_rows": eval_rows, "wall_s": previous_wall_s + time.time() - start_time,
                 "rng": {"torch": torch.get_rng_state(), "numpy": np.random.get_state(), "random": random.getstate()}}
        state.update(extra_checkpoint_state())
        state["sha256"] = state_digest(state).hexdigest()
        tmp = os.path.join(run_dir, "checkpoint.pt.tmp")
        torch.save(state, tmp)
        os.replace(tmp, os.path.join(run_dir, "checkpoint.pt"))

    def stop(message):
        """Leave with the last good checkpoint on disk and a one-line message that says what to do."""
        signal.signal(signal.SIGTERM, signal.SIG_IGN)  # a second signal must not cut the clean exit short
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        writer.close()
        envs.close()
        checkpoint = os.path.join(run_dir, "checkpoint.pt")
        sys.exit(f"{message}; the last good checkpoint is kept: continue with --resume {checkpoint}")

    def on_signal(signum, frame):  # SIGTERM (a runner, a scheduler) or Ctrl-C, wherever it lands
        stop("interrupted")

    signal.signal(signal.SIGTERM, on_signal)
    signal.signal(signal.SIGINT, on_signal)
    # <<< shared: checkpointing

    # >>> shared: ppo-start
    start_time, time_outside_training = time.time(), 0.0
    steps_at_start, sps = global_step, resume_state["sps"] if resume_state else 0
    recent_returns = []  # the training episodes' true returns since the last progress line
    progress_every = 1 if sys.stdout.isatty() else 10  # iterations between progress lines (a log file: fewer)
    best_eval_score = resume_state["best_eval_score"] if resume_state else -np.inf
    best_path = os.path.join(run_dir, "best.cleanrl_model")
    if resume_state and os.path.exists(best_path):  # a best saved after the checkpoint: only a better one replaces it
        best_eval_score = max(best_eval_score, torch.load(best_path, weights_only=False).get("score", -np.inf))
    # <<< shared: ppo-start
    # >>> shared: start-or-resume
    if resume_state:  # the random streams go on where the checkpoint left them
        torch.set_rng_state(resume_state["rng"]["torch"])
        np.random.set_state(resume_state["rng"]["numpy"])
        random.setstate(resume_state["rng"]["random"])
    else:
        save_checkpoint(0)  # so that a failure in the first iteration still leaves a good checkpoint
    # <<< shared: start-or-resume
    # >>> shared: rollout
    next_obs_raw, _ = envs.reset(seed=args.seed + global_step)
    iteration = start_iteration
    for iteration in range(start_iteration, args.num_iterations + 1):
        if args.anneal_lr:
            frac = 1.0 - (iteration - 1.0) / args.num_iterations
            optimizer.param_groups[0]["lr"] = frac * args.learning_rate

        for step in range(0, args.num_steps):
            global_step += args.num_envs
            if args.norm_obs and global_step <= args.norm_obs_until * args.total_timesteps:
                agent.obs_rms.update(next_obs_raw)
            raw_obs[step] = torch.as_tensor(next_obs_raw, dtype=torch.float32)
            obs[step] = agent.normalize(next_obs_raw)
            with torch.no_grad():
                action, logprob, _, value = agent.get_action_and_value(obs[step])
                values[step] = value.flatten()
            actions[step], logprobs[step] = action, logprob
            env_action = np.clip(action.numpy(), action_low, action_high)
            env_actions[step] = torch.as_tensor(env_action)
            next_obs_raw, true_reward, terminations, truncations, infos = envs.step(env_action)
            rewards[step] = torch.as_tensor(true_reward, dtype=torch.float32)  # replaced by the learned reward
            ends[step] = torch.as_tensor(terminations | truncations, dtype=torch.float32)
            terms[step] = torch.as_tensor(terminations, dtype=torch.float32)
            truncation_bootstrap[step] = 0.0
            real_next_obs = next_obs_raw.copy()  # with a finished episode's true last observation
            if "final_obs" in infos:
                done_envs = np.nonzero(infos["_final_obs"])[0]
                real_next_obs[done_envs] = np.stack(infos["final_obs"][done_envs])
                # Bootstrap on truncation, not on termination: V of the true last observation.
                cut = done_envs[truncations[done_envs] & ~terminations[done_envs]]
                if len(cut) and not args.timeout_terminal:
                    with torch.no_grad():
                        final_value = agent.get_value(agent.normalize(real_next_obs[cut])).flatten()
                    truncation_bootstrap[step, cut] = args.gamma * final_value
                fi = infos["final_info"]
                for i in np.nonzero(fi.get("_episode", []))[0]:
                    writer.add_scalar("charts/episodic_return", fi["episode"]["r"][i], global_step)
                    recent_returns.append(float(fi["episode"]["r"][i]))
                    writer.add_scalar("charts/episodic_length", fi["episode"]["l"][i], global_step)
                for key in ("success", "is_success"):
                    for i in np.nonzero(fi.get("_" + key, []))[0]:
                        writer.add_scalar("charts/success", float(fi[key][i]), global_step)
        # <<< shared: rollout

        # >>> shared: reward-scaling
        if args.reward_norm:
            for step in range(args.num_steps):
                discounted_return = discounted_return * args.gamma + rewards[step].numpy()
                return_rms.update(discounted_return)
                discounted_return *= 1.0 - ends[step].numpy()
            rewards /= torch.sqrt(return_rms.var.float() + 1e-8)
        if args.reward_clip > 0:
            rewards.clamp_(-args.reward_clip, args.reward_clip)
        # <<< shared: reward-scaling

        # >>> shared: gae
        with torch.no_grad():
            next_value = agent.get_value(agent.normalize(next_obs_raw)).reshape(1, -1)
            advantages = torch.zeros_like(rewards)
            lastgaelam = 0
            for t in reversed(range(args.num_steps)):
                nextvalues = next_value if t == args.num_steps - 1 else values[t + 1]
                nextnonterminal = 1.0 - ends[t]
                delta = (rewards[t] + truncation_bootstrap[t] + args.gamma * nextvalues * nextnonterminal
                         - values[t])
                advantages[t] = lastgaelam = delta + args.gamma * args.gae_lambda * nextnonterminal * lastgaelam
            returns = advantages + values

        b_obs = obs.reshape((-1, obs_dim))
        b_logprobs = logprobs.reshape(-1)
        b_actions = actions.reshape((-1, act_dim))
        b_advantages = advantages.reshape(-1)
        b_returns = returns.reshape(-1)
        b_values = values.reshape(-1)
        # <<< shared: gae

        # >>> shared: ppo-update
        b_inds = np.arange(args.batch_size)
        clipfracs = []
        for epoch in range(args.update_epochs):
            np.random.shuffle(b_inds)
            for start in range(0, args.batch_size, args.minibatch_size):
                mb_inds = b_inds[start:start + args.minibatch_size]
                _, newlogprob, entropy, newvalue = agent.get_action_and_value(b_obs[mb_inds], b_actions[mb_inds])
                logratio = newlogprob - b_logprobs[mb_inds]
                ratio = logratio.exp()
                with torch.no_grad():
                    old_approx_kl = (-logratio).mean()
                    approx_kl = ((ratio - 1) - logratio).mean()
                    clipfracs += [((ratio - 1.0).abs() > args.clip_coef).float().mean().item()]
                mb_advantages = b_advantages[mb_inds]
                if args.norm_adv:
                    mb_advantages = (mb_advantages - mb_advantages.mean()) / (mb_advantages.std() + 1e-8)
                pg_loss1 = -mb_advantages * ratio
                pg_loss2 = -mb_advantages * torch.clamp(ratio, 1 - args.clip_coef, 1 + args.clip_coef)
                pg_loss = torch.max(pg_loss1, pg_loss2).mean()
                newvalue = newvalue.view(-1)
                if args.clip_vloss:
                    v_loss_unclipped = (newvalue - b_returns[mb_inds]) ** 2
                    v_clipped = b_values[mb_inds] + torch.clamp(newvalue - b_values[mb_inds],
                                                                -args.clip_coef, args.clip_coef)
                    v_loss_clipped = (v_clipped - b_returns[mb_inds]) ** 2
                    v_loss = 0.5 * torch.max(v_loss_unclipped, v_loss_clipped).mean()
                else:
                    v_loss = 0.5 * ((newvalue - b_returns[mb_inds]) ** 2).mean()
                entropy_loss = entropy.mean()
                loss = pg_loss - args.ent_coef * entropy_loss + v_loss * args.vf_coef
                # <<< shared: ppo-update
                # >>> shared: ppo-step
                if not torch.isfinite(loss):
                    stop(f"error: PPO loss is {loss.item()} at step {global_step}")
                optimizer.zero_grad()
                loss.backward()
                nn.utils.clip_grad_norm_(agent.parameters(), args.max_grad_norm)
                optimizer.step()
            if args.target_kl is not None and approx_kl > args.target_kl:
                break
        if not all(torch.isfinite(p).all() for p in agent.parameters()):  # before they act or are checkpointed
            stop(f"error: the student's weights diverged (inf or NaN) at step {global_step}")

        y_pred, y_true = b_values.numpy(), b_returns.numpy()
        var_y = np.var(y_true)
        explained_var = np.nan if var_y == 0 else 1 - np.var(y_true - y_pred) / var_y
        # <<< shared: ppo-step

        # >>> shared: iteration-logging
        writer.add_scalar("charts/learning_rate", optimizer.param_groups[0]["lr"], global_step)
        writer.add_scalar("losses/value_loss", v_loss.item(), global_step)
        writer.add_scalar("losses/policy_loss", pg_loss.item(), global_step)
        writer.add_scalar("losses/entropy", entropy_loss.item(), global_step)
        writer.add_scalar("losses/old_approx_kl", old_approx_kl.item(), global_step)
        writer.add_scalar("losses/approx_kl", approx_kl.item(), global_step)
        writer.add_scalar("losses/clipfrac", np.mean(clipfracs), global_step)
        writer.add_scalar("losses/explained_variance", explained_var, global_step)
        sps = int((global_step - steps_at_start) / (time.time() - start_time - time_outside_training))
        writer.add_scalar("charts/SPS", sps, global_step)
        if (iteration - start_iteration) % progress_every == 0:
            minutes_left = (time.time() - start_time) / (iteration - start_iteration + 1) / 60 * (
                args.num_iterations - iteration)
            episodes = f"{np.mean(recent_returns):.1f}" if recent_returns else "–"
            print(f"step {global_step:,} of {args.num_iterations * args.batch_size:,}, SPS {sps}, training "
                  f"episodes' return {episodes}, ≈ {minutes_left:.1f} min left", flush=True)
            recent_returns.clear()

        last_iteration = iteration == args.num_iterations
        if (args.eval_every and global_step // args.eval_every > (global_step - args.batch_size) // args.eval_every
                and not last_iteration):
            eval_start = time.time()
            ev = evaluate_and_log(lambda o: agent.act(o, args.eval_stochastic), global_step,
                                  act_sampled=lambda o: agent.act(o, True))
            print(f"step {global_step}: eval return {ev['return_mean']:.1f} ± {ev['return_std']:.1f}, success "
                  f"{ev['success_rate']:.2f} (sampled: {ev['sampled_return_mean']:.1f}, "
                  f"{ev['sampled_success_rate']:.2f}), SPS {sps}", flush=True)
            if ev["return_mean"] + ev["success_rate"] * 1e6 > best_eval_score:
                best_eval_score = ev["return_mean"] + ev["success_rate"] * 1e6  # success first
                save_model(best_path, agent, args, score=best_eval_score)
            time_outside_training += time.time() - eval_start
        save_checkpoint(iteration)  # every iteration: cheap (≈1 MB), and an interruption loses at most one

    ev = evaluate_and_log(lambda o: agent.act(o, args.eval_stochastic), global_step,
                          act_sampled=lambda o: agent.act(o, True))
    final = {"env_id": args.env_id, "exp_name": args.exp_name, "seed": args.seed, "global_step": global_step,
             **ev, "sps": sps, "wall_s": previous_wall_s + time.time() - start_time}
    with open(os.path.join(run_dir, "final.json.tmp"), "w") as f:
        json.dump(final, f, indent=1)
    os.replace(os.path.join(run_dir, "final.json.tmp"), os.path.join(run_dir, "final.json"))  # a run is finished, or not
    save_checkpoint(args.num_iterations)  # now counting the final row: a longer --total-timesteps extends the run
    print(f"final eval over {ev['episodes']} episodes: return {ev['return_mean']:.1f} ± {ev['return_std']:.1f}, "
          f"success {ev['success_rate']:.2f} (sampled: {ev['sampled_return_mean']:.1f}, "
          f"{ev['sampled_success_rate']:.2f}), SPS {sps}")
    if args.save_model:
        model_path = os.path.join(run_dir, f"{args.exp_name}.cleanrl_model")
        save_model(model_path, agent, args)
        print(f"model saved to {model_path}")
    envs.close()
    writer.close()
    # <<< shared: iteration-logging
    best_path = os.path.join(run_dir, "best.cleanrl_model")
    save_model(expert_path, load_model(best_path, args) if os.path.exists(best_path) else agent, args)
    rows = list(csv.DictReader(open(eval_csv)))
    best_row = max(rows, key=lambda r: float(r["return_mean"]) + 1e6 * float(r["success_rate"]))
    torch.save(dict(torch.load(expert_path, weights_only=False), global_step=int(best_row["global_step"])),
               expert_path)  # which checkpoint became the expert


def load_expert_policy(expert_path, action_space, obs_dim):
    """The saved expert as `act(raw_obs) -> action` (deterministic: tanh-mean for SAC, mean for PPO)."""
    ck = torch.load(expert_path, weights_only=False)
    if "actor" in ck:
        actor = SACActor(obs_dim, action_space)
        actor.load_state_dict(ck["actor"])
        policy = lambda x: actor.get_action(x)[2]
    else:
        agent = load_model(expert_path, None)
        policy = lambda x: agent.actor_mean(agent.normalize(x))

    def act(o):
        with torch.no_grad():
            return policy(torch.as_tensor(o, dtype=torch.float32)[None])[0].numpy()

    return act, ck


if __name__ == "__main__":
    args = parse_args()
    args.batch_size = int(args.num_envs * args.num_steps)
    args.minibatch_size = int(args.batch_size // args.num_minibatches)
    args.num_iterations = max(1, args.total_timesteps // args.batch_size)
    env_kwargs = json.loads(args.env_kwargs)
    run_name = f"{args.env_id}__{args.exp_name}__{args.seed}__{int(time.time())}"
    safe_env = args.env_id.replace(":", "_").replace("/", "_")
    run_dir = os.path.join("runs", "experts", f"{safe_env}__{args.algo}__{args.seed}")
    os.makedirs(os.path.join(args.expert_dir, safe_env), exist_ok=True)
    expert_path = os.path.join(args.expert_dir, safe_env, "expert.pt")

    random.seed(args.seed)
    np.random.seed(args.seed)
    torch.manual_seed(args.seed)
    torch.backends.cudnn.deterministic = args.torch_deterministic
    torch.set_num_threads(args.num_threads)
    if args.algo not in ("sac", "ppo", *PLANNERS):
        sys.exit(f"error: unknown --algo {args.algo!r}; use one of sac, ppo, {', '.join(PLANNERS)}")
    planner = args.algo in PLANNERS

    if planner:
        pass  # nothing to train
    elif not args.skip_training and args.algo == "sac":
        os.makedirs(run_dir, exist_ok=True)
        writer = SummaryWriter(run_dir)
        writer.add_text("hyperparameters", "|param|value|\n|-|-|\n%s" % "\n".join(
            f"|{k}|{v}|" for k, v in vars(args).items()))
        envs = make_vector_env(args, 1, run_name, args.capture_video)
        train_sac(args, envs, writer, run_dir, expert_path)
        envs.close()
        writer.close()
    elif not args.skip_training:
        envs = make_vector_env(args, args.num_envs, run_name, args.capture_video)
        train_ppo(args, envs, run_name, expert_path)

    if planner:
        act, make_act, ck = None, PLANNERS[args.algo](args), {}
    else:
        if not os.path.exists(expert_path):
            sys.exit(f"error: no expert at {expert_path}; train one first (drop --skip-training)")
        probe = make_env(args.env_id, env_kwargs, 0, False, "")()
        act, ck = load_expert_policy(expert_path, probe.action_space, int(np.prod(probe.observation_space.shape)))
        probe.close()
        make_act = None
        if args.expert_action_noise > 0:
            noise_rng, clean_act = np.random.default_rng(args.seed), act
            act = lambda o: clean_act(o) + args.expert_action_noise * noise_rng.normal(size=probe.action_space.shape)  # noqa
    # The expert's score, measured now on separate evaluation episodes (deterministic, seeds ≠ the demos').
    # Progress files of the slow planners, keyed by everything that shapes the episodes.
    key = json.dumps([env_kwargs, args.demo_env_kwargs, args.mppi_samples, args.mppi_horizon, args.mppi_sigma,
                      args.mppi_temperature, args.mppi_knots], sort_keys=True)
    progress = os.path.join("runs", "experts", f"{safe_env}__{args.algo}__{args.seed}__{zlib.crc32(key.encode()):08x}")
    evaluation = rollout_episodes(args.env_id, env_kwargs, act, args.eval_episodes, seed=10_000 + args.seed,
                                  make_act=make_act, progress_path=planner and progress + "_eval.npz",
                                  label="expert evaluation")
    eval_returns = [float(e["rewards"].sum()) for e in evaluation]
    eval_success = float(np.mean([e["successes"].max() for e in evaluation]))
    print(f"expert evaluation over {len(evaluation)} episodes: return {np.mean(eval_returns):.1f} ± "
          f"{np.std(eval_returns):.1f}, success rate {eval_success:.3f}")
    demo_kwargs = json.loads(args.demo_env_kwargs) if args.demo_env_kwargs else env_kwargs
    demo_tag = f"_{args.demo_name}" if args.demo_name else ""
    episodes = rollout_episodes(args.env_id, demo_kwargs, act, args.num_demo_episodes, seed=100_000 + args.seed,
                                make_act=make_act, progress_path=planner and progress + f"_demos{demo_tag}.npz",
                                label="demonstrations")
    kept = [e for e in episodes if len(e["rewards"]) >= args.demo_min_length
            and (e["successes"].max() > 0 or not args.demo_success_only)]
    if not kept:
        sys.exit(f"error: no demonstration episode was kept (--demo-min-length {args.demo_min_length}"
                 f"{', --demo-success-only' if args.demo_success_only else ''}); improve the expert or relax these")
    if args.demo_closest_return is not None:
        kept = [min(kept, key=lambda e: abs(e["rewards"].sum() - args.demo_closest_return))]
    returns = [e["rewards"].sum() for e in kept]
    print(f"rolled out {len(episodes)} expert episodes, kept {len(kept)}: return {np.mean(returns):.1f} ± "
          f"{np.std(returns):.1f}")
    metadata = dict(env_id=args.env_id, env_kwargs=demo_kwargs, eval_env_kwargs=env_kwargs,
                    expert_algo=args.algo if planner else ("sac" if "actor" in ck else "ppo"),
                    expert_eval_return=float(np.mean(eval_returns)), expert_eval_return_std=float(np.std(eval_returns)),
                    expert_eval_success_rate=eval_success, expert_eval_episodes=len(evaluation),
                    expert_train_steps=ck.get("global_step"), expert_action_noise=args.expert_action_noise,
                    seed=args.seed, command="python " + " ".join(shlex.quote(a) for a in sys.argv),
                    created=time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()))
    if args.demo_name:
        subsets = {"pool": kept}
        names = {"pool": f"{safe_env}{demo_tag}.npz"}
    else:
        subsets, names = {"pool": kept}, {"pool": f"{safe_env}_pool{len(kept)}.npz"}
        for size in [s.strip() for s in args.demo_sizes.split(",") if s.strip()]:
            subsets[size] = first_transitions(kept, int(size[:-len("transitions")])) \
                if size.endswith("transitions") else kept[:int(size)]
            names[size] = f"{safe_env}_{size}.npz" if size.endswith("transitions") else f"{safe_env}_{size}traj.npz"
        if args.default_demo not in subsets:
            sys.exit(f"error: --default-demo {args.default_demo!r} is none of --demo-sizes {args.demo_sizes!r} or pool")
        names[args.default_demo] = f"{safe_env}.npz"  # the file every script loads by default
    for key, subset in subsets.items():
        if key == "pool" and not args.write_pool and names[key] != f"{safe_env}.npz" and not args.demo_name:
            continue
        path = os.path.join(args.demo_dir, names[key])
        meta = write_demonstrations(path, subset, metadata)
        print(f"wrote {path}: {meta['num_trajectories']} trajectories, {meta['num_transitions']} transitions, "
              f"mean return {meta['mean_return']:.1f}, success {meta['success_rate']:.3f}")
    for path in (progress + "_eval.npz", progress + f"_demos{demo_tag}.npz"):
        if planner and os.path.exists(path):
            os.remove(path)  # done: a later call starts afresh
