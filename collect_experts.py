"""Write a task's expert demonstrations (FA-OPD): from a trained expert, or from a planner that needs no training.

    python collect_experts.py --env-id Hopper-v5                     # from experts/Hopper-v5/expert.pt
    python collect_experts.py --env-id Hopper-v5 --expert runs/<run>/best.cleanrl_model
    python collect_experts.py --env-id faopd_envs:HandRotate-v0      # the task's planner (MPPI)

An expert is a `ppo.py` model (the plain PPO on the true reward, which the imitation scripts never see; its
`best.cleanrl_model` is the best checkpoint by deterministic evaluation; README "Tasks" gives each shipped
expert's command). The goal tasks' planners live next to the tasks in faopd_envs.py. Each task's recipe
(RECIPES, below) sets the defaults that wrote the shipped datasets; flags override. The expert's score is measured
on separate evaluation episodes; the demonstrations are deterministic (mean-action) rollouts, written as .npz
files in the format of README "Demonstration file format", which `load_demonstrations` in every algorithm
script reads. A slow planner's collection resumes after an interruption.
"""

import atexit
import errno
import functools
import importlib
import inspect
import json
import os
import shlex
import signal
import sys
import time
import zlib
from dataclasses import dataclass
from typing import Literal, Optional

import gymnasium as gym
import numpy as np
import torch
import torch.nn as nn
import tyro
from torch.distributions.normal import Normal

import faopd_envs


@dataclass
class Args:
    seed: int = 1
    """seed of the evaluation and demonstration episodes (and of MPPI's noise)"""
    num_threads: int = 1
    """torch CPU threads"""
    env_id: str = "Hopper-v5"
    """the id of the environment (any continuous-action gymnasium id, or `module:EnvId`)"""
    env_kwargs: str = "{}"
    """JSON dict of keyword arguments for `gym.make` (the expert's evaluation; see --demo-env-kwargs)"""
    expert: Optional[str] = None
    """the expert, a model saved by ppo.py (`best.cleanrl_model`, `--save-model`); default experts/{env}/expert.pt
    beside this script"""
    planner: Optional[Literal["maze-planner", "fetch-script", "mppi"]] = None
    """a planner expert instead: `maze-planner` (BFS over the maze cells + PD control; Maze2d), `fetch-script`
    (reach–grasp–carry; FetchPick), `mppi` (sampling-based MPC on the simulator; HandRotate, AntGoal)"""
    eval_episodes: int = 10
    """number of evaluation episodes of the expert (seeds apart from the demonstrations')"""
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
    """folder for the demonstration files, from the working directory (the scripts' default demos are the
    repository's demos/: run from its root to replace them)"""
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


# >>> shared: gaussian-agent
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
    """The student with its observation normaliser (`obs_rms.*` in the state dict), its sizes, the script that
    trained it and `extra`."""
    torch.save({"agent": agent.state_dict(), "obs_dim": agent.critic[0].in_features,
                "act_dim": agent.actor_logstd.shape[1], "args": vars(args), "script": os.path.basename(__file__),
                **extra}, path + ".tmp")
    os.replace(path + ".tmp", path)  # atomic: a kill never leaves half a model


def load_model(path, args):
    ck = torch.load(path, weights_only=False, map_location="cpu")
    agent = Agent(ck["obs_dim"], ck["act_dim"], ck["args"]["hidden_size"], ck["args"]["norm_obs"])
    agent.load_state_dict(ck["agent"])
    return agent
# <<< shared: gaussian-agent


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


def flags_given():
    """The flags on the command line, as Args field names (`--no-x` counts as `x`)."""
    names = {a.split("=")[0][2:].replace("-", "_") for a in sys.argv[1:] if a.startswith("--")}
    return names | {name[3:] for name in names if name.startswith("no_")}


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


# Each task's recipe: the defaults `python collect_experts.py --env-id <id>` starts from (any flag overrides
# them); they wrote the shipped datasets (README "Tasks").
LOCOMOTION = dict(num_demo_episodes=30, demo_min_length=1000)
RECIPES = {
    "Hopper-v5": dict(LOCOMOTION, demo_sizes="1"),
    "Walker2d-v5": dict(LOCOMOTION, demo_sizes="1,1000transitions,1500transitions,2000transitions,2500transitions"),
    "faopd_envs:Maze2d-v0": dict(planner="maze-planner", eval_episodes=100, num_demo_episodes=100, demo_sizes="",
                                 demo_env_kwargs='{"coverage": 0.25}', default_demo="pool", write_pool=False),
    "faopd_envs:FetchPick-v0": dict(planner="fetch-script", eval_episodes=100, num_demo_episodes=520,
                                    demo_sizes="10000transitions", default_demo="10000transitions", write_pool=False),
    "faopd_envs:HandRotate-v0": dict(planner="mppi", eval_episodes=100, num_demo_episodes=610,
                                     demo_sizes="10000transitions", default_demo="10000transitions",
                                     write_pool=False, demo_success_only=True),
    "faopd_envs:AntGoal-v0": dict(planner="mppi", mppi_samples=16, mppi_horizon=10, mppi_temperature=0.1,
                                  mppi_knots=4, eval_episodes=100, num_demo_episodes=50, demo_sizes="",
                                  default_demo="pool", write_pool=False, demo_success_only=True),
}


def parse_args():
    """tyro's parse, with the defaults of the task's recipe (if it has one) in place of the generic ones; an
    --expert replaces the recipe's planner."""
    argv, env_id = sys.argv[1:], Args.env_id
    for i, arg in enumerate(argv):
        if arg == "--env-id" and i + 1 < len(argv):
            env_id = argv[i + 1]
        elif arg.startswith("--env-id="):
            env_id = arg.split("=", 1)[1]
    recipe = dict(RECIPES.get(env_id, {}))
    given = {a.split("=")[0] for a in argv}
    if "--expert" in given and "--planner" not in given:  # a trained expert in place of the task's planner
        recipe.pop("planner", None)
    return tyro.cli(Args, default=Args(env_id=env_id, **recipe))


def demo_sizes(args):
    """--demo-sizes as (name, count, by_transitions) triples; a one-line exit if one is not a count ≥ 1."""
    sizes = []
    for size in [size.strip() for size in args.demo_sizes.split(",") if size.strip()]:
        by_transitions = size.endswith("transitions")
        count = size[:-len("transitions")] if by_transitions else size
        if not (count.isascii() and count.isdigit() and int(count) >= 1):
            sys.exit(f"error: --demo-sizes {args.demo_sizes!r} holds {size!r}; each size counts trajectories (`5`) "
                     "or transitions (`2500transitions`), at least 1")
        sizes.append((size, int(count), by_transitions))
    return sizes


def check_args(args):
    check_flags(args, {"≥ 1": "num_threads eval_episodes num_demo_episodes mppi_samples mppi_horizon",
                       "≥ 0": "demo_min_length expert_action_noise mppi_knots",
                       "> 0": "mppi_sigma mppi_temperature"})
    if args.planner and args.env_id not in faopd_envs.PLANNER_TASKS[args.planner]:
        sys.exit(f"error: --planner {args.planner} solves {', '.join(faopd_envs.PLANNER_TASKS[args.planner])}, "
                 f"not {args.env_id}; pass --expert (a ppo.py model) for other tasks")
    if not args.demo_name and args.default_demo not in [name for name, _, _ in demo_sizes(args)] + ["pool"]:
        sys.exit(f"error: --default-demo {args.default_demo!r} is none of --demo-sizes {args.demo_sizes!r} or pool")
    for name, count, by_transitions in demo_sizes(args):
        if not by_transitions and count > args.num_demo_episodes:
            sys.exit(f"error: --demo-sizes holds {name} trajectories, more than --num-demo-episodes "
                     f"{args.num_demo_episodes} collects; collect at least that many")
    if args.demo_name is not None and (not args.demo_name.strip() or "/" in args.demo_name):
        sys.exit(f"error: --demo-name {args.demo_name!r} cannot be part of a file name; pass a name without '/'")
    if args.planner and args.expert:
        sys.exit("error: --planner and --expert both name the expert; pass one of them")
    check_unused(args, [(args.planner == "mppi", "--planner mppi",
                         "mppi_samples mppi_horizon mppi_sigma mppi_temperature mppi_knots"),
                        (not args.planner, "a ppo.py --expert (a planner's actions are its own)", "expert_action_noise"),
                        (args.demo_name is None, "no --demo-name (which writes the pool alone)",
                         "demo_sizes default_demo write_pool")])
    if args.demo_closest_return is not None and not args.demo_name and any(
            count > 1 for _, count, by_transitions in demo_sizes(args) if not by_transitions):
        sys.exit("error: --demo-closest-return keeps one trajectory, fewer than --demo-sizes asks; pass "
                 "--demo-sizes 1 (or a --demo-name)")
    if args.demo_closest_return is not None and not np.isfinite(args.demo_closest_return):
        sys.exit(f"error: --demo-closest-return is {args.demo_closest_return}; pass a finite return")
    # Before the rollouts, so that a folder that cannot be written loses no work; made only when written to.
    existing = os.path.abspath(args.demo_dir)
    while not os.path.exists(existing):
        existing = os.path.dirname(existing)
    if not os.path.isdir(existing) or not os.access(existing, os.W_OK):
        problem = "not a folder" if not os.path.isdir(existing) else "not writable"
        sys.exit(f"error: --demo-dir {args.demo_dir!r} cannot be written ({existing} is {problem}); pass a folder "
                 "you can write")
    if args.demo_env_kwargs is not None:
        try:
            demo_env_kwargs = json.loads(args.demo_env_kwargs)
        except json.JSONDecodeError:
            demo_env_kwargs = None
        if not isinstance(demo_env_kwargs, dict):
            sys.exit(f"error: --demo-env-kwargs {args.demo_env_kwargs!r} is not a JSON object; pass e.g. "
                     "'{\"coverage\": 0.25}'")
    for flag, kwargs in (("--env-kwargs", args.env_kwargs), ("--demo-env-kwargs", args.demo_env_kwargs)):
        if kwargs is None:  # no --demo-env-kwargs: the demonstrations use --env-kwargs
            continue
        try:  # unknown keywords, or values the env refuses, before any rollout
            env = gym.make(args.env_id, **json.loads(kwargs))
            env.close()
        except (gym.error.Error, ModuleNotFoundError, ImportError, AttributeError, TypeError, ValueError) as e:
            sys.exit(f"error: cannot make {args.env_id} with {flag} {kwargs}: {e}; check the id and the keywords")
        limit = env.spec.max_episode_steps if env.spec else None
        if limit and args.demo_min_length > limit:
            sys.exit(f"error: --demo-min-length {args.demo_min_length} exceeds {args.env_id}'s {limit}-step episodes; "
                     f"pass at most {limit}")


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
        if progress_path:  # saved before the progress line that counts it
            os.makedirs(os.path.dirname(progress_path) or ".", exist_ok=True)
            np.savez(progress_path + ".tmp.npz", episodes=np.array(episodes + [None], dtype=object)[:-1])
            os.replace(progress_path + ".tmp.npz", progress_path)  # atomic: a kill never leaves half a file
        if (progress_path or num_episodes >= 50) and ((ep + 1) % 10 == 0 or ep + 1 == num_episodes):
            rate = np.mean([e["successes"].max() for e in episodes])
            print(f"{label}: {ep + 1}/{num_episodes} episodes, success {rate:.3f}, "
                  f"{(time.time() - start) / 60:.1f} min", flush=True)
    env.close()
    return episodes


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
    """Write episodes to one .npz (float32 arrays, flat over steps; README: 'Demonstration file format'), atomically:
    a kill while it writes leaves the file that was there before, not half of a new one."""
    cat = lambda k, dt: np.concatenate([e[k] for e in episodes]).astype(dt)
    starts = np.concatenate([np.arange(len(e["rewards"])) == 0 for e in episodes])
    returns = [float(e["rewards"].sum()) for e in episodes]
    meta = dict(metadata, num_trajectories=len(episodes), num_transitions=int(starts.size),
                returns=returns, mean_return=float(np.mean(returns)),
                success_rate=float(np.mean([e["successes"].max() for e in episodes])))
    os.makedirs(os.path.dirname(path) or ".", exist_ok=True)
    np.savez_compressed(path + ".tmp.npz", observations=cat("observations", np.float32),
                        actions=cat("actions", np.float32), next_observations=cat("next_observations", np.float32),
                        rewards=cat("rewards", np.float32), terminations=cat("terminations", bool),
                        truncations=cat("truncations", bool), episode_starts=starts,
                        metadata=np.array(json.dumps(meta)))
    os.replace(path + ".tmp.npz", path)
    return meta


def load_expert_policy(expert_path):
    """The saved ppo.py expert as `act(raw_obs) -> action` (deterministic: its mean action) and its file's
    contents; a one-line exit if there is none."""
    if not os.path.isfile(expert_path):
        sys.exit(f"error: no expert at {expert_path}; train one with ppo.py and pass its best.cleanrl_model as "
                 "--expert (README 'Tasks')")
    try:
        ck = torch.load(expert_path, weights_only=False, map_location="cpu")
        script = ck.get("script", "ppo.py") if isinstance(ck, dict) else None
        if script == "ppo.py":
            agent = load_model(expert_path, None)
    except Exception as e:  # not a torch file, or not a ppo.py model
        sys.exit(f"error: --expert {expert_path!r} is not a model saved by ppo.py ({type(e).__name__}: "
                 f"{str(e).splitlines()[0] if str(e) else ''})")
    if script != "ppo.py":  # an imitation learner's student is no expert of record
        sys.exit(f"error: --expert {expert_path!r} was trained by {script or 'no script of this repository'}, not "
                 "ppo.py; pass a ppo.py model (README 'Tasks')")

    def act(o):
        with torch.no_grad():
            return agent.actor_mean(agent.normalize(torch.as_tensor(o, dtype=torch.float32)[None]))[0].numpy()

    return act, ck


if __name__ == "__main__":
    args = parse_args()
    check_args(args)
    for signum in (signal.SIGTERM, signal.SIGINT):  # the episodes so far are not lost: say so in one line
        signal.signal(signum, lambda *_: sys.exit("interrupted; run the same command again (a planner's finished "
                                                  "episodes are kept in runs/experts/ and reused)"))
    torch.set_num_threads(args.num_threads)
    env_kwargs = json.loads(args.env_kwargs)
    safe_env = args.env_id.replace(":", "_").replace("/", "_")
    planner = args.planner is not None
    if args.planner == "mppi":
        act, ck, make_act = None, {}, faopd_envs.make_mppi(args.mppi_samples, args.mppi_horizon, args.mppi_sigma,
                                                           args.mppi_temperature, args.mppi_knots, args.seed)
    elif planner:
        act, ck, make_act = None, {}, {"maze-planner": faopd_envs.maze_planner,
                                       "fetch-script": faopd_envs.fetch_script}[args.planner]
    else:
        expert_path = args.expert or os.path.join("experts", safe_env, "expert.pt")  # as the metadata names it
        act, ck = load_expert_policy(expert_path if args.expert else
                                     os.path.join(os.path.dirname(os.path.abspath(__file__)), expert_path))
        make_act = None
        probe = make_env(args.env_id, env_kwargs, 0, False, "")()
        act_shape = probe.action_space.shape
        if (ck["obs_dim"], ck["act_dim"]) != (int(np.prod(probe.observation_space.shape)), int(np.prod(act_shape))):
            sys.exit(f"error: the expert {expert_path} has obs/action dims {ck['obs_dim']}/{ck['act_dim']}, which "
                     f"{args.env_id} does not; pass the expert of this --env-id")
        probe.close()
        if args.expert_action_noise > 0:
            noise_rng, clean_act = np.random.default_rng(args.seed), act
            act = lambda o: clean_act(o) + args.expert_action_noise * noise_rng.normal(size=act_shape)  # noqa: E731
    # The expert's score, measured now on separate evaluation episodes (deterministic, seeds ≠ the demos').
    # Progress files of the slow planners, keyed by everything that shapes the episodes.
    key = json.dumps([env_kwargs, args.demo_env_kwargs, args.mppi_samples, args.mppi_horizon, args.mppi_sigma,
                      args.mppi_temperature, args.mppi_knots], sort_keys=True)
    progress = os.path.join("runs", "experts", f"{safe_env}__{args.planner}__{args.seed}__{zlib.crc32(key.encode()):08x}")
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
        long_enough = sum(len(e["rewards"]) >= args.demo_min_length for e in episodes)
        succeeded = sum(e["successes"].max() > 0 for e in episodes)
        sys.exit(f"error: no demonstration episode was kept: of {len(episodes)}, {long_enough} last "
                 f"--demo-min-length {args.demo_min_length} steps"
                 + (f" and {succeeded} succeed (--demo-success-only; an env whose info has no 'success' or "
                    "'is_success' never does)" if args.demo_success_only else "")
                 + "; relax these, or improve the expert")
    if args.demo_closest_return is not None:
        kept = [min(kept, key=lambda e: abs(e["rewards"].sum() - args.demo_closest_return))]
    returns = [e["rewards"].sum() for e in kept]
    print(f"rolled out {len(episodes)} expert episodes, kept {len(kept)}: return {np.mean(returns):.1f} ± "
          f"{np.std(returns):.1f}")
    metadata = dict(env_id=args.env_id, env_kwargs=demo_kwargs, eval_env_kwargs=env_kwargs,
                    expert_algo=args.planner or "ppo", expert_path=None if planner else expert_path,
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
        for size, count, by_transitions in demo_sizes(args):
            if not by_transitions and count > len(kept):  # the filters kept fewer than this subset names
                sys.exit(f"error: --demo-sizes asks for {count} trajectories, but {len(kept)} of the "
                         f"{len(episodes)} rolled out were kept; collect more (--num-demo-episodes) or lower it")
            subsets[size] = first_transitions(kept, count) if by_transitions else kept[:count]
            names[size] = f"{safe_env}_{size}.npz" if by_transitions else f"{safe_env}_{size}traj.npz"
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
