"""FPO: flow-matching policy gradients with PPO's clipped surrogate (McAllister et al., 2025, "Flow Matching Policy
Gradients"), the flow-matching policy head of FA-OPD's case study (paper: "Adversarial Dual On-Policy Distillation
from Expressive Teacher", Sec. "Case Study: FM policy with online RL"; reference code github.com/vanzll/FA-OPD).

The policy is a flow over the action, bc_flow.py's convention: a velocity MLP v_θ(a_t, t | s) on the normalised
state, noise a_0 ~ N(0, σ²I) at t = 0, the action at t = 1, K Euler steps. It has no tractable log-density;
FPO replaces PPO's likelihood ratio by
    r_θ = exp( mean_i [ℓ_old(τ_i, ε_i) − ℓ_θ(τ_i, ε_i)] ),   ℓ_θ(τ, ε) = ‖v_θ((1 − τ)·ε + τ·a, τ | s) − (a − ε)‖²,
the conditional flow-matching loss of the taken action a at N pairs (τ_i, ε_i) drawn once per transition at
rollout and reused in every epoch, so that r = 1 exactly before the first update (`--fresh-draws` draws new pairs
at every minibatch instead, the reference's defect, as an ablation). The rest (rollout, GAE, evaluation,
checkpoints) is ppo.py's code word for word; the deployed policy integrates from a_0 = 0. The reward is the
environment's (`--reward true`) or FA-OPD's learned one (`--reward fa-opd`: faopd_ppo.py's teacher, its update and
reward, word for word, from the task's demonstrations; no action distillation).

    python fpo.py --env-id faopd_envs:Maze2d-v0
    python fpo.py --env-id faopd_envs:Maze2d-v0 --reward fa-opd
"""

import atexit
import contextlib
import errno
import functools
import fcntl
import hashlib
import importlib
import inspect
import json
import os
import random
import signal
import sys
import time
import zipfile
from dataclasses import dataclass
from typing import Literal, Optional

import gymnasium as gym
import numpy as np
import torch
import torch.nn as nn
import torch.nn.functional as F
import torch.optim as optim
import tyro
from torch.utils.tensorboard import SummaryWriter


# >>> shared: args-plumbing
@dataclass
class Args:
    exp_name: str = os.path.basename(__file__)[: -len(".py")]
    """the name of this experiment"""
    seed: int = 1
    """seed of the experiment"""
    torch_deterministic: bool = True
    """if toggled, `torch.backends.cudnn.deterministic=True`"""
    num_threads: int = 1
    """torch CPU threads (1 is fastest for these small networks and lets runs share cores)"""
    track: bool = False
    """if toggled, this experiment will be tracked with Weights and Biases"""
    wandb_project_name: str = "fa-opd"
    """the wandb's project name"""
    wandb_entity: Optional[str] = None
    """the entity (team) of wandb's project"""
    capture_video: bool = False
    """record videos under `videos/{run}/`: the training episodes of env 0 (BC: its final evaluation's, env 0)"""
    save_model: bool = False
    """whether to save the final model (with its observation normaliser) into the run folder"""
    eval_checkpoint: Optional[str] = None
    """if set, load this saved model, evaluate it for `eval_episodes` episodes, and exit"""
    resume: Optional[str] = None
    """resume an interrupted run from its `checkpoint.pt`"""
    env_id: str = "Hopper-v5"
    """the id of the environment (any continuous-action gymnasium id, or `module:EnvId`)"""
    env_kwargs: str = "{}"
    """JSON dict of keyword arguments for `gym.make`"""
    eval_episodes: int = 10
    """number of evaluation episodes (fresh episodes on separate envs)"""
    # <<< shared: args-plumbing
    # >>> shared: args-online
    total_timesteps: int = 1_000_000
    """total timesteps of the experiments"""
    eval_every: int = 50_000
    """evaluate the policy every this many env steps (0: only at the end)"""
    eval_stochastic: bool = False
    """evaluate with sampled actions instead of the mean action"""
    # <<< shared: args-online
    # --- PPO (ppo.py's, without the Gaussian's entropy and σ) --------------------------------------------
    num_envs: int = 32
    """the number of parallel game environments"""
    num_steps: int = 128
    """the number of steps to run in each environment per policy rollout"""
    learning_rate: float = 3e-4
    """the learning rate of the optimizer"""
    adam_eps: float = 1e-5
    """Adam epsilon"""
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
    clip_coef: float = 0.05
    """the surrogate clipping coefficient (FPO authors' code: 0.05)"""
    vf_coef: float = 0.5
    """coefficient of the value function"""
    max_grad_norm: float = 0.5
    """the maximum norm for the gradient clipping"""
    target_kl: Optional[float] = None
    """the target KL divergence threshold"""
    hidden_size: int = 256
    """width of the critic (2 tanh layers) and of the velocity MLP"""
    norm_obs: bool = True
    """running mean/std observation normalisation"""
    norm_obs_until: float = 1.0
    """update the running observation statistics during this fraction of the budget only (1.0: to the end)"""
    timeout_terminal: bool = False
    """treat time-limit truncations as terminal, without bootstrapping (biased)"""
    # --- the flow policy and FPO ----------------------------------------------------------------------------
    depth: int = 3
    """hidden layers of the velocity MLP (bc_flow.py's)"""
    policy_time_embed_dim: int = 16
    """size of the sinusoidal embedding of the policy's flow time t"""
    policy_noise_scale: float = 1.0
    """σ of the policy's source a_0 ~ N(0, σ²I)"""
    num_inference_steps: int = 10
    """K: Euler steps per action (FPO authors' code: 10)"""
    fpo_num_pairs: int = 8
    """N: (τ, ε) pairs per transition in the ratio (FPO authors' code: 8)"""
    fresh_draws: bool = False
    """draw new (τ, ε) pairs for ℓ_θ at every minibatch, apart from the rollout's ℓ_old (the reference's defect:
    the ratio is not 1 at identical weights); off: the rollout's pairs are reused in every epoch"""
    reward: Literal["true", "fa-opd"] = "true"
    """the environment's reward, or FA-OPD's learned one (the teacher's flags below, faopd_ppo.py's defaults)"""
    # >>> shared: args-demos
    demo_path: Optional[str] = None
    """expert demonstration file (.npz, README 'Demonstration file format'); default: demos/{env}.npz in this
    script's folder"""
    # <<< shared: args-demos
    # >>> shared: args-cuda
    cuda: bool = False
    """if toggled, cuda is used when available, for the teacher/discriminator (BC: the policy), the
    networks with heavy batched passes; the student and the envs stay on the CPU"""
    # <<< shared: args-cuda
    # >>> shared: args-teacher
    # --- the FA-OPD teacher and its reward (paper Table hyp) ----------------------------------------------
    discrim_depth: int = 4
    """hidden layers of the teacher's velocity network v_θ"""
    discrim_num_unit: int = 128
    """hidden width of v_θ"""
    teacher_arch: Literal["mlp", "resnet"] = "mlp"
    """`mlp` (paper: depth × width SiLU MLP) or `resnet` (reference: input layer + 3 residual LayerNorm/SiLU
    blocks; use with --discrim-num-unit 1024 --label-repeat 10 --time-embed-dim 2)"""
    time_embed_dim: int = 16
    """size of the sinusoidal embedding of each flow time, t_s of the state part and t of the action part
    (reference: 2)"""
    label_repeat: int = 1
    """the one-hot label c is repeated this many times in the input (reference: 10 on locomotion)"""
    disc_lr: float = 1e-3
    """learning rate of the teacher (paper: 1e-4; reference: 1e-3 goal tasks, 1e-4 locomotion; README)"""
    disc_batch_size: int = 256
    """teacher minibatch (expert and agent pairs each; reference: 128)"""
    disc_updates: int = 30
    """teacher minibatch steps per teacher update, a fixed count so that its cost does not grow with the dataset
    (passes over min(expert, agent) pairs, reshuffled after each; reference: one pass; README 'Deviations')"""
    reward_update_freq: int = 1
    """update the teacher every this many PPO iterations (paper: 1)"""
    expert_loss_rate: float = 1.0
    """weight of the c=1 flow-matching loss on expert pairs, keeping the generator valid (paper: 1.0)"""
    agent_loss_rate: float = 0.0
    """weight of the c=1 flow-matching loss on agent pairs (paper: −1.0, ambiguous and unbounded; README)"""
    num_samples: int = 100
    """S: Monte-Carlo samples of (t, x0) for Dist in the reward (paper: 100), stratified in t"""
    train_num_samples: int = 1
    """Monte-Carlo samples of Dist in the teacher's training loss (1 is unbiased)"""
    common_random_numbers: bool = True
    """use the same (t, x0) draws for Dist(x|0) and Dist(x|1) (variance reduction; off: independent draws)"""
    temperature: float = 0.1
    """τ of the discriminator softmax (paper: 0.1)"""
    noise_scale: float = 0.5
    """σ of the FM source x0 ~ N(0, σ²I) (paper: 0.5; reference: 1.0)"""
    dist_reduction: Literal["mean", "sum"] = "mean"
    """`mean` over the joint dimensions (reference; the paper's reported Dist ranges) or `sum` (paper's ‖·‖²)"""
    logit_clip: float = 5.0
    """clip the reward logit to ±logit_clip before the offset (0: no clip)"""
    reward_offset: float = 5.0
    """constant added to every reward (paper: 0; reference: +20 on Hopper/Walker2d). With --absorbing it changes
    no policy's ranking (every return shifts by offset/(1 − γ)) but sets where the values sit: equal to
    --logit-clip, a clearly non-expert pair and a failure's absorbing state earn 0, so the values start near the
    critic's initial 0 (README 'Terminations'); without --absorbing it pays dying what a non-expert pair earns"""
    absorbing: bool = True
    """absorbing states (DAC): a termination leads to an absorbing state that the teacher scores like any pair
    (expert terminations are its expert absorbing pairs), and the return collects its reward r_abs/(1 − γ);
    off: a termination ends the return at 0 (README 'Terminations')"""
    reward_norm: bool = False
    """divide rewards by the running std of the discounted return (paper: False; reference: True)"""
    reward_clip: float = 0.0
    """clip |reward| to this value after offset/normalisation (0: no clip)"""
    norm_init_from_demos: bool = True
    """start the running observation statistics from the expert states (then only student visits update them)"""
    chunk_size: int = 16384
    """rows per teacher forward pass (batched, chunked; 16384 measured fastest here)"""
    teacher_dtype: Literal["auto", "float32", "bfloat16"] = "auto"
    """compute dtype of the teacher's passes (training, reward, inpainting): `float32`, `bfloat16` (autocast;
    weights and optimiser stay float32), or `auto` (bfloat16 where the CPU has AVX512-BF16/AMX: ≈2× faster)"""
    # <<< shared: args-teacher

    # >>> shared: args-derived
    batch_size: tyro.conf.Suppress[int] = 0
    """the batch size (computed in runtime; not a flag)"""
    minibatch_size: tyro.conf.Suppress[int] = 0
    """the mini-batch size (computed in runtime; not a flag)"""
    num_iterations: tyro.conf.Suppress[int] = 0
    """the number of iterations (computed in runtime; not a flag)"""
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
    except Exception as e:  # an unknown id or module, or kwargs the env does not take or cannot be made with
        renderer_error = None  # or MuJoCo's renderer, which starts as mujoco is imported, as MUJOCO_GL says
        if os.environ.get("MUJOCO_GL"):
            try:
                importlib.import_module("mujoco")
            except ModuleNotFoundError:
                pass
            except Exception as import_error:
                renderer_error = import_error
        if renderer_error:
            sys.exit(f"error: MuJoCo's renderer cannot start ({renderer_error}); MUJOCO_GL is "
                     f"{os.environ['MUJOCO_GL']!r}: set it to egl (headless), or unset it")
        unknown_id = isinstance(e, (gym.error.Error, ModuleNotFoundError, ImportError, AttributeError))
        sys.exit(f"error: cannot make env {args.env_id!r} with kwargs {args.env_kwargs}: {e}. " + (
            "Check the id (`python -c 'import gymnasium; gymnasium.pprint_registry()'`) or use module:EnvId."
            if unknown_id else "Fix --env-kwargs."))
    if not isinstance(envs.single_action_space, gym.spaces.Box):
        sys.exit(f"error: {args.env_id} has a {type(envs.single_action_space).__name__} action space; "
                 "these scripts need continuous (Box) actions")
    creator = envs.envs[0].spec.entry_point  # the kwargs' types, from its defaults: "yes" would be taken as True
    creator = gym.envs.registration.load_env_creator(creator) if isinstance(creator, str) else creator
    try:
        defaults = {key: p.default for key, p in inspect.signature(creator).parameters.items()}
    except (TypeError, ValueError):  # a creator Python cannot inspect: nothing to check the kwargs against
        defaults = {}
    for key, value in env_kwargs.items():
        default = defaults.get(key)
        if isinstance(default, bool):
            typed = isinstance(value, bool)
        elif isinstance(default, (int, float)):
            typed = isinstance(value, (int, float)) and not isinstance(value, bool)
        else:
            typed = isinstance(value, {tuple: (list, tuple), str: str}.get(type(default), object))
        if not typed:
            sys.exit(f"error: --env-kwargs gives {key} = {value!r}, but {args.env_id} takes a "
                     f"{type(default).__name__} there (default {default!r}); pass one")
    if env_kwargs:
        check_env_steps(args.env_id, args.env_kwargs)
    return envs


@functools.lru_cache(maxsize=None)  # once per process: every evaluation makes its envs again
def check_env_steps(env_id, env_kwargs):
    """Kwargs the env takes but cannot run with (frame_skip 2.5): one reset and one step of a separate env, so
    that the run's own envs and random states are untouched; a one-line exit if it fails."""
    try:
        probe = gym.make(env_id, **json.loads(env_kwargs))
        probe.reset(seed=0)
        probe.step((probe.action_space.low + probe.action_space.high) / 2)
        probe.close()
    except Exception as e:
        sys.exit(f"error: {env_id} with --env-kwargs {env_kwargs} fails on its first step "
                 f"({type(e).__name__}: {(str(e).strip().splitlines() or [''])[0]}); fix --env-kwargs")
# <<< shared: make-env


# >>> shared: demonstrations
def load_demonstrations(path, envs, args, resume_state=None):
    """Load an expert .npz (README 'Demonstration file format') for the env of `envs`; exit with a one-line
    error if unusable: unreadable, the wrong shapes, another env's, actions outside this env's bounds, or (on
    --resume) not the data the run was trained on. metadata['sha256']: the digest of its pairs."""
    obs_dim = int(np.prod(envs.single_observation_space.shape))
    act_dim = int(np.prod(envs.single_action_space.shape))
    if not os.path.isfile(path):
        what = ("is a folder" if os.path.isdir(path) else "is not a regular file" if os.path.exists(path)
                else "not found")
        sys.exit(f"error: demonstration file {path!r} {what}; make it with `python collect_experts.py --env-id <env>` "
                 "or pass --demo-path")
    if not zipfile.is_zipfile(path):  # else numpy reads it as a pickle and blames allow_pickle
        sys.exit(f"error: demonstration file {path!r} is not an .npz archive; pass one that collect_experts.py wrote")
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
    if not all(np.issubdtype(x.dtype, np.integer) or np.issubdtype(x.dtype, np.floating) for x in (obs, act)):
        sys.exit(f"error: demonstration file {path!r} has observations of {obs.dtype} and actions of {act.dtype}; "
                 "expected real numbers; re-create it with collect_experts.py")
    if obs.ndim != 2 or act.ndim != 2 or len(obs) != len(act) or len(obs) == 0:
        sys.exit(f"error: demonstration file {path!r} has observations {obs.shape} and actions {act.shape}; "
                 "expected (N, obs_dim) and (N, act_dim) with the same N > 0")
    if obs.shape[1] != obs_dim or act.shape[1] != act_dim:
        sys.exit(f"error: demonstrations {path!r} have obs/action dims {obs.shape[1]}/{act.shape[1]} but the env "
                 f"has {obs_dim}/{act_dim}; pass the demo file made for this --env-id (metadata says "
                 f"{metadata.get('env_id', 'unknown')})")
    if not isinstance(metadata, dict):
        sys.exit(f"error: demonstration file {path!r} has metadata that is not a JSON object; re-create it with "
                 "collect_experts.py")
    for key, shape in (("next_observations", obs.shape), ("terminations", (len(obs),)),
                       ("truncations", (len(obs),)), ("episode_starts", (len(obs),))):
        if key in demo and (demo[key].shape != shape or not (np.issubdtype(demo[key].dtype, np.number)
                                                             or demo[key].dtype == bool)):
            sys.exit(f"error: demonstration file {path!r} has {key} of {demo[key].dtype} {demo[key].shape}, "
                     f"expected numbers of shape {shape}; re-create it with collect_experts.py")
    if all(k in demo for k in ("terminations", "truncations", "episode_starts")):
        ends = demo["terminations"].astype(bool) | demo["truncations"].astype(bool)
        starts = demo["episode_starts"].astype(bool)
        if not starts[0] or (ends[:-1] != starts[1:]).any():  # each trajectory ends just before the next starts
            sys.exit(f"error: demonstration file {path!r} has episode ends (terminations, truncations) that do not "
                     "each come just before an episode start; re-create it with collect_experts.py")
    if not all(np.isfinite(demo[k]).all() for k in ("observations", "actions", "next_observations") if k in demo):
        sys.exit(f"error: demonstration file {path!r} holds NaN or inf; re-create it with collect_experts.py")
    if metadata.get("env_id", args.env_id) != args.env_id:
        sys.exit(f"error: demonstrations {path!r} were made on {metadata['env_id']}, not on --env-id {args.env_id}; "
                 "pass the file made for this env (or make one with collect_experts.py)")
    low, high = envs.single_action_space.low, envs.single_action_space.high
    if (act < low - 1e-5).any() or (act > high + 1e-5).any():
        sys.exit(f"error: demonstrations {path!r} hold actions in [{act.min():.3g}, {act.max():.3g}], outside "
                 f"{args.env_id}'s bounds [{low.min():.3g}, {high.max():.3g}]; were they made for this env?")
    metadata["sha256"] = state_digest({"observations": obs, "actions": act}).hexdigest()
    if resume_state and resume_state.get("demo_sha256", metadata["sha256"]) != metadata["sha256"]:
        sys.exit(f"error: {path!r} is not the data the run of --resume was trained on (its pairs differ); pass that "
                 "file with --demo-path, or start a new run")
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


def load_for_evaluation(load_model, args):
    """--eval-checkpoint's model, loaded by `load_model` and tried on one observation of the env: a one-line exit
    if the file is missing, is not a model this script saved, or was trained on an env of other sizes."""
    path, script = args.eval_checkpoint, os.path.basename(__file__)
    if not os.path.isfile(path):
        sys.exit(f"error: --eval-checkpoint {path!r} is not a file; pass a run's best.cleanrl_model (or the "
                 "<exp-name>.cleanrl_model that --save-model writes)")
    probe = make_vector_env(args, 1, "eval")
    try:
        saved = torch.load(path, weights_only=False, map_location="cpu")
        if "sha256" in saved:  # a checkpoint.pt: the weights with the optimisers, RNGs, ... (checksummed)
            raise ValueError("it is a run's checkpoint, for --resume, not a model: pass a .cleanrl_model of its run")
        saved_by = saved.get("script", script)  # older: none
        if saved_by != script:  # the PPO scripts' students have one shape: only the name tells them apart
            raise ValueError(f"{saved_by} trained it; evaluate it with `python {saved_by} --eval-checkpoint …`")
        agent = load_model(path, args)
        with torch.random.fork_rng(devices=[]):  # a sampling policy: the evaluation's random stream stays as it was
            action = np.asarray(agent.act(probe.reset(seed=args.seed)[0]))
        if action.shape != (1, *probe.single_action_space.shape):
            raise ValueError(f"its actions have shape {action.shape[1:]}, the env's {probe.single_action_space.shape}")
    except Exception as e:  # not a torch file, another script's model, another env's sizes
        sys.exit(f"error: --eval-checkpoint {path!r} is not a model of {script} for {args.env_id} "
                 f"({type(e).__name__}: {str(e).splitlines()[0] if str(e) else ''}); pass a .cleanrl_model that "
                 f"{script} saved on this env")
    finally:
        probe.close()
    return agent


EVAL_MODE_FLAGS = {"eval_checkpoint", "env_id", "env_kwargs", "eval_episodes", "eval_stochastic", "seed",
                   "num_threads", "torch_deterministic", "cuda", "capture_video"}


def check_eval_mode(inference_flags=""):
    """--eval-checkpoint evaluates a saved model with its own sizes and settings: any other flag given (a size, a
    rate, --resume, …) would go unread, a one-line exit. `inference_flags`: the script's settings that may change."""
    unread = sorted(flags_given() - EVAL_MODE_FLAGS - set(inference_flags.split()))
    if unread:
        sys.exit(f"error: --{unread[0].replace('_', '-')} has no effect with --eval-checkpoint, which evaluates the "
                 "model with its own sizes and settings; drop it")
# <<< shared: evaluation


# >>> shared: resume
# Flags that may differ on --resume (where the output goes, how long to run); every other one must match.
RESUME_MAY_CHANGE = {"resume", "track", "wandb_project_name", "wandb_entity", "num_threads", "cuda", "save_model",
                     "capture_video", "total_timesteps", "num_gradient_steps", "num_iterations",
                     "demo_path"}  # the file may move: its pairs' digest must match (load_demonstrations)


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


def flags_given():
    """The flags on the command line, as Args field names (`--no-x` counts as `x`)."""
    names = {a.split("=")[0][2:].replace("-", "_") for a in sys.argv[1:] if a.startswith("--")}
    return names | {name[3:] for name in names if name.startswith("no_")}


def load_checkpoint(path, args):
    """The state a --resume checkpoint holds; a one-line exit if it is missing or corrupted, or was written by
    another script or with other flags. Flags not given on the command line take the run's own values (in
    `args`), so `--resume <checkpoint>` alone continues the run as it was started."""
    if not os.path.isfile(path):
        early = os.path.basename(path) == "checkpoint.pt" and os.path.isfile(  # killed before its first checkpoint
            os.path.join(os.path.dirname(path), "eval.csv"))
        inside = os.path.join(path, "checkpoint.pt")
        sys.exit(f"error: --resume {path!r} is not a file; " + (
            "its run was stopped before its first checkpoint: start it afresh (delete that folder)" if early else
            f"it is a run's folder: pass --resume {inside}" if os.path.isfile(inside) else
            "pass the checkpoint.pt of an interrupted run"))
    try:
        state = torch.load(path, weights_only=False, map_location="cpu")
        expected = state.pop("sha256")
    except Exception as e:  # not a torch file, or not one of our checkpoints
        sys.exit(f"error: --resume {path!r} is not a checkpoint of this code ({type(e).__name__}); pass the "
                 "checkpoint.pt of an interrupted run" + (" (a .cleanrl_model is a policy: its checkpoint.pt is "
                                                          "beside it)" if path.endswith(".cleanrl_model") else ""))
    if state_digest(state).hexdigest() != expected:
        sys.exit(f"error: --resume {path!r} is corrupted (its checksum does not match); start the run afresh")
    script = os.path.basename(__file__)
    if state.get("script") != script:
        sys.exit(f"error: --resume {path!r} was written by {state.get('script')}, not {script}; resume it with that")
    given = flags_given()
    for key, value in state["args"].items():
        if hasattr(args, key) and key not in given:
            setattr(args, key, value)
    for key, value in vars(args).items():
        if key not in RESUME_MAY_CHANGE and key in state["args"] and state["args"][key] != value:
            sys.exit(f"error: --resume {path!r} was made with --{key.replace('_', '-')} {state['args'][key]!r}, "
                     f"not {value!r}; resume with the flags the run was started with")
        if key in given and key not in RESUME_MAY_CHANGE and key not in state["args"] \
                and value != Args.__dataclass_fields__[key].default:  # a flag newer than the run
            sys.exit(f"error: --resume {path!r} predates --{key.replace('_', '-')}; resume without it")
    return state
# <<< shared: resume


# >>> shared: normaliser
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
# <<< shared: normaliser


# >>> shared: teacher
# --- the FA-OPD teacher -------------------------------------------------------------------------------------
def time_embedding(t, dim):
    """Sinusoidal features of the flow time t ∈ [0, 1]; dim=2 gives the reference's (sin, cos) code."""
    half = max(dim // 2, 1)
    freqs = torch.exp(torch.linspace(0.0, np.log(100.0), half, device=t.device)) if half > 1 else \
        torch.ones(1, device=t.device)
    angles = t[:, None] * freqs[None] * np.pi
    return torch.cat([torch.sin(angles), torch.cos(angles)], dim=1)


class Teacher(nn.Module):
    """Label-conditioned velocity field v_θ(x_t, t | c) over the joint x = (s_norm, a) (paper Eq. dist). It is
    given the flow time of the state part, t_s, and of the action part, t, apart (UniDiffuser-style): t_s = t is
    the paper's joint flow (Dist, the reward), t_s = 1 the flow of a | s with the state clean (action targets)."""

    def __init__(self, x_dim, args):
        super().__init__()
        self.time_dim, self.label_repeat = args.time_embed_dim, args.label_repeat
        in_dim = x_dim + 4 * (args.time_embed_dim // 2 if args.time_embed_dim > 1 else 1) + 2 * args.label_repeat
        width, self.arch = args.discrim_num_unit, args.teacher_arch
        if self.arch == "mlp":
            layers, d = [], in_dim
            for _ in range(args.discrim_depth):
                layers += [nn.Linear(d, width), nn.SiLU()]
                d = width
            self.net = nn.Sequential(*layers, nn.Linear(d, x_dim))
        elif self.arch == "resnet":
            self.inp = nn.Linear(in_dim, width)
            self.blocks = nn.ModuleList(nn.Sequential(nn.LayerNorm(width), nn.SiLU(), nn.Linear(width, width))
                                        for _ in range(3))
            self.out = nn.Sequential(nn.LayerNorm(width), nn.SiLU(), nn.Linear(width, x_dim))
        else:
            raise ValueError(f"unknown --teacher-arch {self.arch!r}; use mlp or resnet")

    def forward(self, x_t, t, c, t_state=None):
        """x_t: (B, x_dim); t: (B,) the action part's time; c: (B,) in {0, 1}; t_state: (B,), default t."""
        label = F.one_hot(c.long(), 2).float().repeat(1, self.label_repeat)
        t_state = t if t_state is None else t_state
        h = torch.cat([x_t, time_embedding(t_state, self.time_dim), time_embedding(t, self.time_dim), label], dim=1)
        if self.arch == "mlp":
            return self.net(h)
        h = self.inp(h)
        for block in self.blocks:
            h = h + block(h)
        return self.out(h)


def flow_matching_error(teacher, x1, t, x0, c, reduction):
    """Per-row ‖v_θ(x_t, t | c) − (x1 − x0)‖² on the straight (OT) path x_t = (1 − t)·x0 + t·x1."""
    x_t = (1 - t[:, None]) * x0 + t[:, None] * x1
    err = (teacher(x_t, t, c) - (x1 - x0)).pow(2)
    return err.sum(1) if reduction == "sum" else err.mean(1)


def estimate_dist(teacher, x1, num_samples, noise_scale, reduction, common_random_numbers=True, stratified=True):
    """Monte-Carlo Dist_θ(x | c) for both labels (paper Eq. dist, Appendix G): mean over S draws of
    (t, x0), t stratified as t_i = (i + U_i) / S; all S samples of all rows, both labels, in one teacher pass.
    Returns (dist0, dist1), each of shape (B,). Differentiable (the teacher's loss uses it with S = 1)."""
    B, S = len(x1), num_samples
    n_draws = 1 if common_random_numbers else 2                           # CRN: one (t, x0) draw for both
    u = torch.rand(n_draws, B, S, device=x1.device)
    t = ((torch.arange(S, device=x1.device) + u) / S if stratified else u).reshape(n_draws, B * S)
    rows = x1.repeat_interleave(S, dim=0)                                 # (B·S, dim), row b repeated S times
    x0 = noise_scale * torch.randn(n_draws, *rows.shape, device=x1.device)
    t, x0 = t.expand(2, -1).reshape(-1), x0.expand(2, -1, -1).reshape(-1, rows.shape[1])
    c = torch.arange(2, device=x1.device).repeat_interleave(B * S)      # label 0 rows, then label 1 rows
    err = flow_matching_error(teacher, rows.repeat(2, 1), t, x0, c, reduction)
    dist = err.view(2, B, S).mean(2)
    return dist[0], dist[1]


def conditional_flow_matching_error(teacher, x1, state_dim, noise_scale, reduction):
    """Per-row flow-matching error of the c=1 flow of a | s: the state part stays clean (t_s = 1), the action
    part is on the straight path a_t = (1 − t)·a0 + t·a, and only the action velocity is scored."""
    n = len(x1)
    t, a = torch.rand(n, device=x1.device), x1[:, state_dim:]
    a0 = noise_scale * torch.randn_like(a)
    x_t = torch.cat([x1[:, :state_dim], (1 - t[:, None]) * a0 + t[:, None] * a], 1)
    ones = torch.ones(n, device=x1.device)
    err = (teacher(x_t, t, ones, t_state=ones)[:, state_dim:] - (a - a0)).pow(2)
    return err.sum(1) if reduction == "sum" else err.mean(1)


def teacher_uses_bfloat16(args, device):
    """--teacher-dtype resolved on `device`: `auto` is bfloat16 only where the hardware has it (AVX512-BF16/AMX, a
    CUDA GPU), so the same command computes in float32 elsewhere: logged as teacher/bfloat16."""
    bf16_fast = torch.cuda.is_bf16_supported() if device.type == "cuda" else torch.cpu._is_avx512_bf16_supported()
    return args.teacher_dtype == "bfloat16" or (args.teacher_dtype == "auto" and bf16_fast)


def teacher_autocast(args, device):
    """Autocast context for the teacher's passes on `device` (see --teacher-dtype)."""
    return (torch.autocast(device.type, dtype=torch.bfloat16) if teacher_uses_bfloat16(args, device)
            else contextlib.nullcontext())


@torch.no_grad()
def estimate_dist_chunked(teacher, x1, args):
    """estimate_dist over a large batch, in chunks of ~chunk_size teacher rows (the rollout's reward), on the
    teacher's device; the result on x1's."""
    rows_per_chunk = max(1, args.chunk_size // (2 * args.num_samples))  # each row: S samples × 2 labels
    device = next(teacher.parameters(), torch.zeros(())).device  # (a parameterless oracle: the CPU)
    with teacher_autocast(args, device):
        parts = [estimate_dist(teacher, x1[i:i + rows_per_chunk].to(device), args.num_samples, args.noise_scale,
                               args.dist_reduction, args.common_random_numbers)
                 for i in range(0, len(x1), rows_per_chunk)]
    dist0, dist1 = torch.cat([p[0] for p in parts]), torch.cat([p[1] for p in parts])
    return dist0.float().to(x1.device), dist1.float().to(x1.device)


def discriminator_logit(dist0, dist1, temperature):
    """logit of D = exp(−Dist1/τ) / (exp(−Dist1/τ) + exp(−Dist0/τ)) (paper Eq. D); also the reward
    r = log D − log(1 − D) = (Dist0 − Dist1) / τ (Eq. reward_eq)."""
    return (dist0 - dist1) / temperature


def teacher_loss(teacher, x_expert, x_agent, args, state_dim, fit_conditional):
    """BCE of D (expert → 1, agent → 0, paper Eq. disc) plus the c=1 flow-matching loss on expert pairs
    (expert_loss_rate) and, if set, on agent pairs (agent_loss_rate). With S = 1 the c=1 error of a pair *is*
    its flow-matching loss, so the BCE's forward pass supplies both. With `fit_conditional` (FA-OPD's action
    targets by `--ad-sampler conditional`) the c=1 flow of a | s (state part clean) is fitted on the expert pairs
    too, at the same weight."""
    d0, d1 = estimate_dist(teacher, torch.cat([x_expert, x_agent]), args.train_num_samples, args.noise_scale,
                           args.dist_reduction, args.common_random_numbers)  # one pass for all four
    n = len(x_expert)
    d0_e, d1_e, d0_a, d1_a = d0[:n], d1[:n], d0[n:], d1[n:]
    logit_e = discriminator_logit(d0_e, d1_e, args.temperature)
    logit_a = discriminator_logit(d0_a, d1_a, args.temperature)
    bce = (F.binary_cross_entropy_with_logits(logit_e, torch.ones_like(logit_e))
           + F.binary_cross_entropy_with_logits(logit_a, torch.zeros_like(logit_a)))
    loss = bce + args.expert_loss_rate * d1_e.mean() + args.agent_loss_rate * d1_a.mean()
    stats = {"bce": bce.item(), "fm_expert": d1_e.mean().item(), "D_expert": torch.sigmoid(logit_e).mean().item(),
             "D_agent": torch.sigmoid(logit_a).mean().item()}
    if fit_conditional:
        fm_conditional = conditional_flow_matching_error(teacher, x_expert, state_dim, args.noise_scale,
                                                         args.dist_reduction).mean()
        loss = loss + args.expert_loss_rate * fm_conditional
        stats["fm_expert_conditional"] = fm_conditional.item()
    return loss, stats
# <<< shared: teacher


# --- the flow policy (its flow time embedded as the teacher's) ---------------------------------------------
class FlowAgent(nn.Module):
    """a | s by a K-step Euler flow from a_0 ~ N(0, σ²I) (t = 0) to the action (t = 1), and a value MLP; the
    interface of ppo.py's Gaussian Agent (normalize, act, get_value, get_action_and_value) so that the shared
    rollout drives it. It has no log-probability: get_action_and_value returns 0 in its place."""

    def __init__(self, obs_dim, act_dim, args):
        super().__init__()
        self.obs_rms = RunningMeanStd(obs_dim)
        self.norm_obs, self.act_dim = args.norm_obs, act_dim
        self.time_dim, self.noise_scale = args.policy_time_embed_dim, args.policy_noise_scale
        self.num_steps = args.num_inference_steps
        self.critic = nn.Sequential(
            layer_init(nn.Linear(obs_dim, args.hidden_size)), nn.Tanh(),
            layer_init(nn.Linear(args.hidden_size, args.hidden_size)), nn.Tanh(),
            layer_init(nn.Linear(args.hidden_size, 1), std=1.0),
        )
        layers, d = [], act_dim + obs_dim + 2 * (args.policy_time_embed_dim // 2)
        for _ in range(args.depth):
            layers += [nn.Linear(d, args.hidden_size), nn.SiLU()]
            d = args.hidden_size
        self.velocity_net = nn.Sequential(*layers, nn.Linear(d, act_dim))

    def normalize(self, raw_obs):
        """Raw observations → the policy's input; never updates the statistics."""
        return self.obs_rms(raw_obs) if self.norm_obs else torch.as_tensor(raw_obs, dtype=torch.float32)

    def velocity(self, a_t, t, s):
        return self.velocity_net(torch.cat([a_t, time_embedding(t, self.time_dim), s], 1))

    def sample(self, s, a0):
        """Integrate da/dt = v(a, t | s) from a0 at t = 0 to t = 1 with K Euler steps."""
        a = a0
        for k in range(self.num_steps):
            a = a + self.velocity(a, torch.full((len(s),), k / self.num_steps), s) / self.num_steps
        return a

    def act(self, raw_obs, stochastic=False):
        """Deployment: raw observations (batch) → actions (numpy); from a_0 = 0 unless `stochastic`."""
        with torch.no_grad():
            s = self.normalize(raw_obs)
            a0 = self.noise_scale * torch.randn(len(s), self.act_dim) if stochastic else torch.zeros(len(s), self.act_dim)
            return self.sample(s, a0).numpy()

    def get_value(self, x):
        return self.critic(x)

    def get_action_and_value(self, x, action=None):
        if action is None:
            action = self.sample(x, self.noise_scale * torch.randn(len(x), self.act_dim))
        return action, torch.zeros(len(x)), None, self.critic(x)


# --- FPO ---------------------------------------------------------------------------------------------------
def flow_losses(agent, s, actions, taus, noises):
    """ℓ_θ(τ, ε) = ‖v_θ((1 − τ)·ε + τ·a, τ | s) − (a − ε)‖² for each transition's N pairs:
    s (B, obs), actions (B, act), taus (B, N), noises (B, N, act) → (B, N)."""
    B, N = taus.shape
    a = actions[:, None].expand(-1, N, -1)
    a_t = (1 - taus[..., None]) * noises + taus[..., None] * a
    v = agent.velocity(a_t.reshape(B * N, -1), taus.reshape(-1), s.repeat_interleave(N, 0))
    return (v.view(B, N, -1) - (a - noises)).pow(2).sum(2)


def draw_pairs(n, args, act_dim):
    """N (τ, ε) pairs for each of n transitions: τ ~ U(0, 1), ε ~ N(0, σ²I)."""
    return torch.rand(n, args.fpo_num_pairs), args.policy_noise_scale * torch.randn(n, args.fpo_num_pairs, act_dim)


# >>> shared: flow-agent-io
def save_model(path, agent, args, **extra):
    """The policy with its observation normaliser (`obs_rms.*` in the state dict), its sizes, the script that
    trained it and `extra`."""
    torch.save({"agent": agent.state_dict(), "obs_dim": agent.critic[0].in_features, "act_dim": agent.act_dim,
                "args": vars(args), "script": os.path.basename(__file__), **extra}, path + ".tmp")
    os.replace(path + ".tmp", path)  # atomic: a kill never leaves half a model


def load_model(path, args):
    ck = torch.load(path, weights_only=False, map_location="cpu")
    saved = Args(**{k: v for k, v in ck["args"].items() if k in Args.__dataclass_fields__})
    agent = FlowAgent(ck["obs_dim"], ck["act_dim"], saved)
    agent.load_state_dict(ck["agent"])
    return agent
# <<< shared: flow-agent-io


# >>> shared: check-flags
FLAG_TESTS = {"≥ 1": lambda v: v >= 1, "≥ 0": lambda v: v >= 0, "> 0": lambda v: v > 0,
              "in [0, 1]": lambda v: 0 <= v <= 1, "in (0, 1]": lambda v: 0 < v <= 1, "in (0, 1)": lambda v: 0 < v < 1,
              "finite": lambda v: True, "even, ≥ 2": lambda v: v >= 2 and v % 2 == 0}  # sin/cos pairs


def check_flags(args, rules):
    """Before any work: a one-line exit that names the first flag whose value no run can use. `rules` maps a
    requirement of FLAG_TESTS to the names it applies to (space-separated; None values are not checked)."""
    for need, names in rules.items():
        for name in names.split():
            value = getattr(args, name)
            if isinstance(value, int) and abs(value) >= 2**31:  # past what numpy, torch and gymnasium take
                sys.exit(f"error: --{name.replace('_', '-')} is {value}; it must be below 2**31")
            if value is not None and not (np.isfinite(float(value)) and FLAG_TESTS[need](value)):
                sys.exit(f"error: --{name.replace('_', '-')} is {value!r}; it must be {need}")
    if not 0 <= args.seed < 2**31:  # gymnasium's and numpy's seeds are unsigned 32-bit; envs get seed + index
        sys.exit(f"error: --seed is {args.seed}; it must be in [0, 2**31)")
    exp_name = getattr(args, "exp_name", "x")  # a run folder's name
    if not exp_name.strip() or "/" in exp_name:
        sys.exit(f"error: --exp-name {exp_name!r} cannot name a run folder; pass a name without '/'")
    if len(f"{args.env_id}__{exp_name}__{args.seed}__{int(time.time())}".encode()) > 255:  # a file name's limit
        sys.exit(f"error: --exp-name is {len(exp_name)} characters; the run folder's name (env id, name, seed, "
                 "time) must fit in 255 bytes: shorten it")
    try:
        env_kwargs = json.loads(args.env_kwargs)
    except json.JSONDecodeError:
        env_kwargs = None
    if not isinstance(env_kwargs, dict):
        sys.exit(f"error: --env-kwargs {args.env_kwargs!r} is not a JSON object; pass e.g. "
                 "'{\"init_noise_ratio\": 1.5}'")
    if "render_mode" in env_kwargs:
        sys.exit("error: --env-kwargs sets render_mode, which the scripts choose themselves (--capture-video); drop it")
    for key, value in env_kwargs.items():  # JSON's 1e400 and NaN: a reward or simulator of inf/NaN
        if isinstance(value, float) and not np.isfinite(value):
            sys.exit(f"error: --env-kwargs gives {key} = {value}; pass a finite number")
    sys.excepthook = exit_on_exhausted_resources  # from here on
    for signum in (signal.SIGTERM, signal.SIGINT):  # one line, not a KeyboardInterrupt traceback (until a run's own)
        signal.signal(signum, lambda *_: sys.exit("interrupted while starting (a checkpoint it resumes is "
                                                  "untouched): run the command again"))
        atexit.register(signal.signal, signum, signal.SIG_DFL)  # as Python exits: a signal just ends it (no hook)
    if hasattr(sys.stdout, "reconfigure"):  # an output encoding without "≈" or "σ" (e.g. latin-1) shows "?"
        sys.stdout.reconfigure(errors="replace")


def exit_on_exhausted_resources(kind, error, traceback):
    """Sizes this machine cannot hold (a network's width, the batch, the teacher's samples), a full disk, and an
    output pipe closed by its reader: one line, not a traceback; the last checkpoint is kept. Any other error goes
    to Python's own hook."""
    if isinstance(error, (MemoryError, torch.OutOfMemoryError)) or "can't allocate memory" in str(error):
        asked = str(error).partition("tried to allocate ")[2].split(" ")[0]  # the CPU allocator's bytes
        print(f"error: out of memory{f' ({int(asked) / 2**30:,.1f} GiB asked for)' if asked.isdigit() else ''}; "
              "lower the sizes this run asks for (--hidden-size, the batch or sample counts) and rerun",
              file=sys.stderr)
    elif ((isinstance(error, OSError) and error.errno in (errno.ENOSPC, errno.EDQUOT))
          or (isinstance(error, RuntimeError) and "inline_container" in str(error))):  # torch.save's own error
        print(f"error: no space left to write {getattr(error, 'filename', None) or 'a file'} (the disk or quota is "
              "full); free some, then rerun (a run: --resume its checkpoint.pt, the last good one is kept)",
              file=sys.stderr)
    elif isinstance(error, BrokenPipeError):  # stdout's reader left (`| head`): end, as a pipeline's writer does
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())  # or the exit's flush fails on it again
        print("error: the program reading this output closed it (e.g. `| head`), so the run stopped; redirect the "
              "output to a file to watch it (a run: --resume its checkpoint.pt, the last good one is kept)",
              file=sys.stderr)
    else:
        sys.__excepthook__(kind, error, traceback)
# <<< shared: check-flags


# >>> shared: check-teacher-flags
def check_teacher_flags(args):
    """The FA-OPD teacher's flags (see check_flags)."""
    check_flags(args, {"≥ 1": "discrim_depth discrim_num_unit label_repeat disc_batch_size "
                              "reward_update_freq num_samples train_num_samples chunk_size disc_updates",
                       "≥ 0": "agent_loss_rate expert_loss_rate logit_clip reward_clip",
                       "> 0": "disc_lr temperature noise_scale", "finite": "reward_offset",
                       "even, ≥ 2": "time_embed_dim"})
    check_unused(args, [(args.teacher_arch == "mlp", "--teacher-arch mlp (resnet has 3 blocks)", "discrim_depth")])
# <<< shared: check-teacher-flags


# >>> shared: check-unused
def check_unused(args, rules):
    """A flag given on the command line that this run would not read: a one-line exit that says what it needs.
    `rules`: (whether the flags are read, what that takes, the flags, space-separated) triples."""
    given = flags_given()
    for read, takes, names in rules:
        for name in names.split():
            if not read and name in given:
                sys.exit(f"error: --{name.replace('_', '-')} has no effect unless {takes}; drop it (or add that)")
# <<< shared: check-unused


# >>> shared: check-batch
def check_batch(args):
    """The rollout batch splits into minibatches of at least 2 transitions (advantages are normalised per minibatch)."""
    if args.num_minibatches > args.num_envs * args.num_steps:
        sys.exit(f"error: --num-minibatches {args.num_minibatches} exceeds the batch (--num-envs × --num-steps = "
                 f"{args.num_envs * args.num_steps}); use at most that many")
    if args.num_envs * args.num_steps % args.num_minibatches:  # else a last, smaller minibatch (of 1: std NaN)
        sys.exit(f"error: --num-minibatches {args.num_minibatches} does not divide the batch (--num-envs × "
                 f"--num-steps = {args.num_envs * args.num_steps}); pick a divisor of it")
    if args.norm_adv and args.num_envs * args.num_steps // args.num_minibatches < 2:
        sys.exit(f"error: --num-minibatches {args.num_minibatches} leaves one transition per minibatch, whose "
                 "advantage cannot be normalised; use fewer minibatches or a larger --num-envs × --num-steps (or "
                 "--no-norm-adv)")
# <<< shared: check-batch


# >>> shared: teacher-flag-names
# the teacher's flags (and the demonstrations'): read only with --reward fa-opd
TEACHER_FLAGS = ("demo_path cuda discrim_depth discrim_num_unit teacher_arch time_embed_dim label_repeat disc_lr "
                 "disc_batch_size disc_updates reward_update_freq expert_loss_rate agent_loss_rate num_samples "
                 "train_num_samples common_random_numbers temperature noise_scale dist_reduction logit_clip "
                 "reward_offset absorbing norm_init_from_demos chunk_size teacher_dtype")
# <<< shared: teacher-flag-names


def check_args(args):
    check_flags(args, {"≥ 1": "num_envs num_steps num_minibatches update_epochs total_timesteps eval_episodes "
                              "hidden_size num_threads depth num_inference_steps fpo_num_pairs",
                       "≥ 0": "eval_every vf_coef", "even, ≥ 2": "policy_time_embed_dim",
                       "> 0": "adam_eps clip_coef max_grad_norm target_kl policy_noise_scale",
                       "in (0, 1]": "gamma learning_rate", "in [0, 1]": "gae_lambda norm_obs_until"})
    check_batch(args)
    check_teacher_flags(args)
    if args.reward == "fa-opd" and args.absorbing and args.gamma == 1:
        sys.exit("error: --gamma 1 makes the absorbing state's return r_abs/(1 − γ) infinite; pass --gamma < 1 "
                 "or --no-absorbing")
    check_unused(args, [(args.norm_obs, "--norm-obs", "norm_obs_until norm_init_from_demos"),
                        (args.reward == "fa-opd", "--reward fa-opd", TEACHER_FLAGS)])


if __name__ == "__main__":
    # >>> shared: setup
    args = tyro.cli(Args)
    if args.eval_checkpoint:
        check_eval_mode()
    resume_state = load_checkpoint(args.resume, args) if args.resume else None  # takes the run's own flags
    check_args(args)
    args.batch_size = int(args.num_envs * args.num_steps)
    args.minibatch_size = int(args.batch_size // args.num_minibatches)
    args.num_iterations = max(1, args.total_timesteps // args.batch_size)
    if args.num_iterations * args.batch_size != args.total_timesteps and not args.eval_checkpoint:
        print(f"note: --total-timesteps {args.total_timesteps:,} is not a multiple of the batch (--num-envs × "
              f"--num-steps = {args.batch_size:,}); the run takes {args.num_iterations * args.batch_size:,} steps")
    random.seed(args.seed)
    np.random.seed(args.seed)
    torch.manual_seed(args.seed)
    torch.backends.cudnn.deterministic = args.torch_deterministic
    torch.set_num_threads(args.num_threads)
    if args.capture_video:
        os.environ.setdefault("MUJOCO_GL", "egl")  # headless rendering
    safe_env = args.env_id.replace(":", "_").replace("/", "_")

    if args.eval_checkpoint:
        agent = load_for_evaluation(load_model, args)
        returns, successes, _ = evaluate(lambda o: agent.act(o, args.eval_stochastic), args, args.eval_episodes,
                                      seed=args.seed + 10_000, video=f"{safe_env}__eval" if args.capture_video else None)
        print(f"eval of {args.eval_checkpoint} on {args.env_id} over {args.eval_episodes} episodes: "
              f"return {returns.mean():.2f} ± {returns.std():.2f}, success rate {successes.mean():.3f}")
        sys.exit(0)

    run_name = f"{args.env_id}__{args.exp_name}__{args.seed}__{int(time.time())}"
    envs = make_vector_env(args, args.num_envs, run_name, args.capture_video)
    obs_dim = int(np.prod(envs.single_observation_space.shape))
    act_dim = int(np.prod(envs.single_action_space.shape))
    action_low, action_high = envs.single_action_space.low, envs.single_action_space.high
    # <<< shared: setup
    # >>> shared: device
    device = torch.device("cuda" if args.cuda and torch.cuda.is_available() else "cpu")
    if args.cuda and device.type == "cpu":
        print("--cuda: no CUDA device is available; running on the CPU")
    # <<< shared: device
    if args.reward == "fa-opd":
        # >>> shared: teacher-setup
        demo_path = args.demo_path  # an empty one names no file (refused), not the shipped demos
        if demo_path is None:  # the shipped demonstrations, beside this script
            demo_path = os.path.join(os.path.dirname(os.path.abspath(__file__)), "demos", f"{safe_env}.npz")
        demo, demo_meta = load_demonstrations(demo_path, envs, args, resume_state)
        expert_obs = torch.as_tensor(demo["observations"], dtype=torch.float32)
        expert_actions = torch.as_tensor(demo["actions"], dtype=torch.float32)
        # Absorbing states (DAC): the teacher's state part gets a flag, 1 only in the absorbing pair (state 0,
        # flag 1, action 0); each expert trajectory that ends by termination adds one expert absorbing pair.
        flag_dim = int(args.absorbing)
        state_dim, x_dim = obs_dim + flag_dim, obs_dim + flag_dim + act_dim
        absorbing_pair = torch.zeros(1, x_dim)
        absorbing_pair[0, obs_dim:state_dim] = 1.0
        num_expert_terminations = int(np.sum(demo.get("terminations", 0))) if args.absorbing else 0
        teacher_bfloat16 = teacher_uses_bfloat16(args, device)  # --teacher-dtype auto: this machine's choice
        print(f"{len(expert_obs)} expert pairs from {demo_path} (expert return {demo_meta.get('mean_return', '?')}; "
              f"{num_expert_terminations} end by termination); the teacher computes in "
              f"{'bfloat16' if teacher_bfloat16 else 'float32'}")

        def teacher_input(states_norm, acts):
            """x = (s_norm, [absorbing flag 0], a), the teacher's joint vector of ordinary pairs."""
            return torch.cat([states_norm, torch.zeros(len(states_norm), flag_dim), acts], 1)
        # <<< shared: teacher-setup
    # >>> shared: logging
    if args.track:
        try:
            import wandb
        except ImportError:
            sys.exit("error: --track needs wandb, which is not installed: `pip install wandb`, or run without --track")
    if resume_state:  # the run goes on in the checkpoint's own folder, wherever this is started from
        run_name, run_dir = resume_state["run_name"], os.path.dirname(os.path.abspath(args.resume))
        if resume_state.get("finished") and all(getattr(args, key, 0) <= resume_state["args"].get(key, 0)
                                                for key in ("total_timesteps", "num_gradient_steps")):
            if args.save_model and not resume_state["args"].get("save_model"):  # the model is written as a run ends
                best = os.path.join(run_dir, "best.cleanrl_model")
                best = f"; its best evaluated policy is {best}" if os.path.exists(best) else ""
                sys.exit(f"error: {run_dir} finished without --save-model, so --save-model on --resume writes "
                         f"nothing (the final weights are only in checkpoint.pt){best}; or start a new run with it")
            print(f"{run_dir} is finished (final.json); nothing to do (a larger --total-timesteps or "
                  "--num-gradient-steps extends it)")
            sys.exit(0)
        budget = (args.num_gradient_steps if hasattr(args, "num_gradient_steps")
                  else args.num_iterations * args.batch_size)
        if resume_state["global_step"] > budget:
            sys.exit(f"error: --resume {args.resume!r} is at step {resume_state['global_step']:,}, past the budget "
                     f"given ({budget:,}); pass a larger --total-timesteps (or --num-gradient-steps), or none")
    else:
        run_dir = os.path.join("runs", run_name)
    try:
        os.makedirs(run_dir, exist_ok=True)
        run_lock = open(os.path.join(run_dir, "run.lock"), "w")
    except OSError as e:
        sys.exit(f"error: cannot write the run folder {run_dir} ({e.strerror}); run where runs/ can be written")
    try:  # held until this process ends: two processes never write one run
        fcntl.flock(run_lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        sys.exit(f"error: another process is writing {run_dir}; let it end (or stop it), then --resume")
    if args.track:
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
    if resume_state:  # a row written after the checkpoint is redone, not repeated
        kept = []
        if os.path.exists(eval_csv):
            with open(eval_csv) as f:
                kept = f.readlines()[:1 + resume_state["eval_rows"]]
        if len(kept) < 1 + resume_state["eval_rows"]:
            sys.exit(f"error: {eval_csv} holds fewer rows than the checkpoint counts ({resume_state['eval_rows']}); "
                     "put the run's own eval.csv back beside its checkpoint.pt, or start the run afresh")
        with open(eval_csv + ".tmp", "w") as f:  # then replaced whole: a kill here loses no row
            f.writelines(kept)
        os.replace(eval_csv + ".tmp", eval_csv)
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
    agent = FlowAgent(obs_dim, act_dim, args)
    optimizer = optim.Adam(agent.parameters(), lr=args.learning_rate, eps=args.adam_eps)
    if args.reward == "fa-opd":
        # >>> shared: teacher-init
        teacher = Teacher(x_dim, args).to(device)
        teacher_optimizer = optim.Adam(teacher.parameters(), lr=args.disc_lr, fused=True)
        # <<< shared: teacher-init
        teacher_fits_conditional = False  # no action distillation: the teacher needs no flow of a | s
    return_rms = RunningMeanStd(())  # running std of the discounted return, for --reward-norm
    discounted_return = np.zeros(args.num_envs)

    # >>> shared: storage
    obs = torch.zeros((args.num_steps, args.num_envs, obs_dim))           # normalised, as the student saw them
    actions = torch.zeros((args.num_steps, args.num_envs, act_dim))       # sampled (for log-probabilities)
    logprobs = torch.zeros((args.num_steps, args.num_envs))
    rewards = torch.zeros((args.num_steps, args.num_envs))
    ends = torch.zeros((args.num_steps, args.num_envs))                   # episode ended at this step
    truncation_bootstrap = torch.zeros((args.num_steps, args.num_envs))   # γ·V(final obs) at time-limit ends
    values = torch.zeros((args.num_steps, args.num_envs))
    # <<< shared: storage
    # >>> shared: storage-pairs
    raw_obs = torch.zeros((args.num_steps, args.num_envs, obs_dim))       # raw, re-normalised for the teacher
    env_actions = torch.zeros((args.num_steps, args.num_envs, act_dim))   # clipped, as executed
    terms = torch.zeros((args.num_steps, args.num_envs))                  # ... by a termination
    # <<< shared: storage-pairs
    global_step, start_iteration = 0, 1
    if args.reward == "fa-opd" and args.norm_init_from_demos and args.norm_obs and not resume_state:
        agent.obs_rms.update(expert_obs)
    if resume_state:
        agent.load_state_dict(resume_state["agent"])
        optimizer.load_state_dict(resume_state["optimizer"])
        return_rms.load_state_dict(resume_state["return_rms"])
        if args.reward == "fa-opd":
            teacher.load_state_dict(resume_state["teacher"])
            if resume_state.get("teacher_bfloat16", teacher_bfloat16) != teacher_bfloat16:  # --teacher-dtype auto
                print(f"note: the teacher computed in {'float32' if teacher_bfloat16 else 'bfloat16'} before the "
                      f"checkpoint and in {'bfloat16' if teacher_bfloat16 else 'float32'} from here on (another CPU); "
                      "the run mixes the two")
            teacher_optimizer.load_state_dict(resume_state["teacher_optimizer"])
        global_step, start_iteration = resume_state["global_step"], resume_state["iteration"] + 1
        print(f"resumed {run_name} at step {global_step}")

    def extra_checkpoint_state():
        teacher_state = {"teacher": teacher.state_dict(), "teacher_optimizer": teacher_optimizer.state_dict(),
                         "demo_sha256": demo_meta["sha256"], "teacher_bfloat16": teacher_bfloat16} \
            if args.reward == "fa-opd" else {}
        return {"return_rms": return_rms.state_dict(), "best_eval_score": best_eval_score, "sps": sps, **teacher_state}

    # >>> shared: checkpointing
    def save_checkpoint(iteration, finished=False):
        """Everything that shapes the rest of the run, with its checksum, written atomically (an interruption
        never leaves half a file); `finished`: after the final evaluation."""
        with open(eval_csv) as f:
            eval_rows = len(f.readlines()) - 1  # a resumed run drops rows written after this checkpoint
        state = {"script": os.path.basename(__file__), "run_name": run_name, "global_step": global_step,
                 "iteration": iteration, "agent": agent.state_dict(), "optimizer": optimizer.state_dict(),
                 "args": vars(args), "eval_rows": eval_rows, "finished": finished,
                 "wall_s": previous_wall_s + time.time() - start_time,
                 "rng": {"torch": torch.get_rng_state(), "numpy": np.random.get_state(), "random": random.getstate(),
                         "cuda": torch.cuda.get_rng_state_all() if torch.cuda.is_available() else []}}
        state.update(extra_checkpoint_state())
        state["sha256"] = state_digest(state).hexdigest()
        tmp = os.path.join(run_dir, "checkpoint.pt.tmp")
        try:
            torch.save(state, tmp)
        except BaseException:  # a full disk, an interruption: no half-written file is left to fill it
            if os.path.exists(tmp):
                os.remove(tmp)
            raise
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
        # It may land inside the writer's or the envs' code, holding their locks: closing them here could deadlock
        # (it did, in tensorboard's writer), so it only leaves; SystemExit unwinds the stack, releasing them.
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        sys.exit(f"interrupted; the last good checkpoint is kept: continue with --resume "
                 f"{os.path.join(run_dir, 'checkpoint.pt')}")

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
        try:
            best_eval_score = max(best_eval_score, torch.load(best_path, weights_only=False).get("score", -np.inf))
        except Exception as e:  # unreadable (not ours, or damaged): the next evaluation writes a good one
            best_eval_score = -np.inf
            print(f"note: {best_path} is unreadable ({type(e).__name__}); the next evaluation replaces it")

    def keep_if_best(ev, best_score):
        """best.cleanrl_model: the student of the best evaluation so far (periodic or final; success first, then
        return), replaced only by a better one. Returns the best score."""
        score = ev["return_mean"] + ev["success_rate"] * 1e6
        if score > best_score:
            save_model(best_path, agent, args, score=score, global_step=global_step)
        return max(score, best_score)
    # <<< shared: ppo-start
    # >>> shared: start-or-resume
    if resume_state:  # the random streams go on where the checkpoint left them
        torch.set_rng_state(resume_state["rng"]["torch"])
        np.random.set_state(resume_state["rng"]["numpy"])
        random.setstate(resume_state["rng"]["random"])
        if torch.cuda.is_available() and resume_state["rng"]["cuda"]:
            torch.cuda.set_rng_state_all(resume_state["rng"]["cuda"])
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
            obs[step] = agent.normalize(next_obs_raw)
            with torch.no_grad():
                action, logprob, _, value = agent.get_action_and_value(obs[step])
                values[step] = value.flatten()
            actions[step], logprobs[step] = action, logprob
            env_action = np.clip(action.numpy(), action_low, action_high)
            # <<< shared: rollout
            raw_obs[step] = torch.as_tensor(next_obs_raw, dtype=torch.float32)
            env_actions[step] = torch.as_tensor(env_action)
            # >>> shared: rollout-env
            next_obs_raw, true_reward, terminations, truncations, infos = envs.step(env_action)
            rewards[step] = torch.as_tensor(true_reward, dtype=torch.float32)  # true reward: imitation replaces it
            ends[step] = torch.as_tensor(terminations | truncations, dtype=torch.float32)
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
            # <<< shared: rollout-env
            terms[step] = torch.as_tensor(terminations, dtype=torch.float32)

        if args.reward == "fa-opd":  # FA-OPD's learned reward replaces the true one (faopd_ppo.py's code)
            # >>> shared: teacher-update
            teacher_start = time.time()
            b_raw_obs = raw_obs.reshape(-1, obs_dim)
            states_norm = agent.normalize(b_raw_obs)
            x_agent = teacher_input(states_norm, env_actions.reshape(-1, act_dim))
            num_agent_terminations = int(terms.sum()) if args.absorbing else 0
            if (iteration - 1) % args.reward_update_freq == 0:
                # Expert states go through the student's normaliser, without updating it; each termination,
                # the expert's and this rollout's, adds one absorbing pair to its side.
                x_expert = torch.cat([teacher_input(agent.normalize(expert_obs), expert_actions),
                                      absorbing_pair.expand(num_expert_terminations, -1)])
                x_agent_train = torch.cat([x_agent, absorbing_pair.expand(num_agent_terminations, -1)])
                x_expert, x_agent_train = x_expert.to(device), x_agent_train.to(device)
                if args.absorbing:  # counted in the pairs it trains on: each termination of the demos adds one
                    writer.add_scalar("teacher/absorbing_pairs_expert", int((x_expert[:, obs_dim] > 0.5).sum()),
                                      global_step)
                n_batches = max(1, min(len(x_expert), len(x_agent_train)) // args.disc_batch_size)
                for update in range(args.disc_updates):
                    j = update % n_batches
                    if j == 0:  # a new pass over min(expert, agent) pairs
                        perm_e, perm_a = torch.randperm(len(x_expert)), torch.randperm(len(x_agent_train))
                    sl = slice(j * args.disc_batch_size, (j + 1) * args.disc_batch_size)
                    with teacher_autocast(args, device):
                        t_loss, t_stats = teacher_loss(teacher, x_expert[perm_e[sl]], x_agent_train[perm_a[sl]],
                                                       args, state_dim, teacher_fits_conditional)
                    if not torch.isfinite(t_loss):
                        stop(f"error: teacher loss is {t_loss.item()} at step {global_step}")
                    teacher_optimizer.zero_grad()
                    t_loss.backward()
                    teacher_optimizer.step()
                for key, value in t_stats.items():
                    writer.add_scalar(f"teacher/{key}", value, global_step)
                writer.add_scalar("teacher/loss", t_loss.item(), global_step)
            # Reward of the whole rollout (and of the absorbing pair, the last row) with the teacher as it is
            # after its update.
            dist0, dist1 = estimate_dist_chunked(teacher, torch.cat([x_agent, absorbing_pair]), args)
            logit = discriminator_logit(dist0, dist1, args.temperature)
            writer.add_scalar("teacher/Dist0", dist0[:-1].mean().item(), global_step)
            writer.add_scalar("teacher/Dist1", dist1[:-1].mean().item(), global_step)
            # <<< shared: teacher-update
            # >>> shared: learned-reward
            # `logit`: the rollout's pairs, then the absorbing pair (last row).
            learned_reward = logit.clamp(-args.logit_clip, args.logit_clip) if args.logit_clip > 0 else logit
            learned_reward = learned_reward + args.reward_offset
            learned_reward, absorbing_reward = learned_reward[:-1], learned_reward[-1]
            clip_binds = (logit[:-1].abs() >= args.logit_clip).float().mean().item() if args.logit_clip > 0 else 0.0
            writer.add_scalar("teacher/reward_mean", learned_reward.mean().item(), global_step)
            writer.add_scalar("teacher/reward_std", learned_reward.std().item(), global_step)
            writer.add_scalar("teacher/logit_clip_fraction", clip_binds, global_step)
            rewards.copy_(learned_reward.view(args.num_steps, args.num_envs))
            if args.absorbing:
                # After a termination the return collects r_abs at every later step: Σ_k γ^k r_abs = γ r_abs/(1 − γ)
                # beyond the terminal step's own reward (DAC).
                writer.add_scalar("teacher/reward_absorbing", absorbing_reward.item(), global_step)
                rewards += terms * args.gamma * absorbing_reward / (1 - args.gamma)
            # <<< shared: learned-reward
            writer.add_scalar("teacher/seconds_per_iteration", time.time() - teacher_start, global_step)
            writer.add_scalar("teacher/bfloat16", float(teacher_bfloat16), global_step)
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
        # --- FPO: the rollout's (τ, ε) pairs and their flow-matching losses under the rollout's policy ------
        b_taus, b_noises = draw_pairs(args.batch_size, args, act_dim)
        with torch.no_grad():
            b_old_losses = flow_losses(agent, b_obs, b_actions, b_taus, b_noises)

        b_inds = np.arange(args.batch_size)
        clipfracs, ratios_at_start = [], None
        for epoch in range(args.update_epochs):
            np.random.shuffle(b_inds)
            for start in range(0, args.batch_size, args.minibatch_size):
                mb_inds = b_inds[start:start + args.minibatch_size]
                taus, noises = draw_pairs(len(mb_inds), args, act_dim) if args.fresh_draws else \
                    (b_taus[mb_inds], b_noises[mb_inds])
                losses = flow_losses(agent, b_obs[mb_inds], b_actions[mb_inds], taus, noises)
                logratio = (b_old_losses[mb_inds] - losses).mean(1)  # FPO's log-ratio
                ratio = logratio.exp()
                with torch.no_grad():
                    old_approx_kl = (-logratio).mean()
                    approx_kl = ((ratio - 1) - logratio).mean()
                    clipfracs += [((ratio - 1.0).abs() > args.clip_coef).float().mean().item()]
                    if ratios_at_start is None:  # the first minibatch, before any update: 1 unless --fresh-draws
                        ratios_at_start = ratio.clone()
                mb_advantages = b_advantages[mb_inds]
                if args.norm_adv:
                    mb_advantages = (mb_advantages - mb_advantages.mean()) / (mb_advantages.std() + 1e-8)
                pg_loss1 = -mb_advantages * ratio
                pg_loss2 = -mb_advantages * torch.clamp(ratio, 1 - args.clip_coef, 1 + args.clip_coef)
                pg_loss = torch.max(pg_loss1, pg_loss2).mean()
                newvalue = agent.get_value(b_obs[mb_inds]).view(-1)
                v_loss = 0.5 * ((newvalue - b_returns[mb_inds]) ** 2).mean()
                loss = pg_loss + v_loss * args.vf_coef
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
        writer.add_scalar("charts/learning_rate", optimizer.param_groups[0]["lr"], global_step)
        writer.add_scalar("losses/value_loss", v_loss.item(), global_step)
        writer.add_scalar("losses/policy_loss", pg_loss.item(), global_step)
        writer.add_scalar("losses/old_approx_kl", old_approx_kl.item(), global_step)
        writer.add_scalar("losses/approx_kl", approx_kl.item(), global_step)
        writer.add_scalar("losses/clipfrac", np.mean(clipfracs), global_step)
        writer.add_scalar("losses/explained_variance", explained_var, global_step)
        writer.add_scalar("losses/flow_loss", b_old_losses.mean().item(), global_step)
        writer.add_scalar("losses/ratio_deviation_at_start", (ratios_at_start - 1).abs().max().item(), global_step)
        writer.add_scalar("losses/clipfrac_at_start",
                          ((ratios_at_start - 1).abs() > args.clip_coef).float().mean().item(), global_step)
        # the share of the sampled actions' components that the env's bounds clip: a flow has no bound of its own
        writer.add_scalar("charts/action_clip_fraction", (actions != env_actions).float().mean().item(), global_step)
        # >>> shared: iteration-end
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
            best_eval_score = keep_if_best(ev, best_eval_score)
            time_outside_training += time.time() - eval_start
        save_checkpoint(iteration)  # every iteration: cheap (≈1 MB), and an interruption loses at most one

    ev = evaluate_and_log(lambda o: agent.act(o, args.eval_stochastic), global_step,
                          act_sampled=lambda o: agent.act(o, True))
    best_eval_score = keep_if_best(ev, best_eval_score)  # (a run killed after this redoes it: not better, kept)
    if args.save_model:  # before final.json: a run killed in between redoes its last evaluation and the model
        model_path = os.path.join(run_dir, f"{args.exp_name}.cleanrl_model")
        save_model(model_path, agent, args)
        print(f"model saved to {model_path}")
    final = {"env_id": args.env_id, "exp_name": args.exp_name, "seed": args.seed, "global_step": global_step,
             **ev, "sps": sps, "wall_s": previous_wall_s + time.time() - start_time}
    with open(os.path.join(run_dir, "final.json.tmp"), "w") as f:
        json.dump(final, f, indent=1)
    os.replace(os.path.join(run_dir, "final.json.tmp"), os.path.join(run_dir, "final.json"))  # a run is finished, or not
    save_checkpoint(args.num_iterations, finished=True)  # counts the final row: a longer --total-timesteps extends it
    print(f"final eval over {ev['episodes']} episodes: return {ev['return_mean']:.1f} ± {ev['return_std']:.1f}, "
          f"success {ev['success_rate']:.2f} (sampled: {ev['sampled_return_mean']:.1f}, "
          f"{ev['sampled_success_rate']:.2f}), SPS {sps}")
    envs.close()
    writer.close()
    # Done: from here a signal just ends the process (the handler's SystemExit, landing in an atexit callback as
    # the interpreter exits, is printed as a traceback; check-flags' reset at exit comes after the callbacks
    # registered since)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    signal.signal(signal.SIGINT, signal.SIG_DFL)
    # <<< shared: iteration-end
