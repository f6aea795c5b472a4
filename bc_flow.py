"""Flow-matching behaviour cloning: the FP (Flow Matching Policy) baseline of FA-OPD.

Paper: "Adversarial Dual On-Policy Distillation from Expressive Teacher" (FA-OPD),
Sec. 3.1 (flow matching as a policy class) and the baseline
appendix. A conditional flow-matching policy a | s is cloned from the demonstrations and never interacts with
the environment during training: straight (OT) path a_t = (1 − t)·a0 + t·a, a0 ~ N(0, σ²I), velocity MLP
v(a_t, t | s_norm) regressed onto a − a0 (the FM loss of Sec. 3.1); acting integrates the ODE with K Euler
steps from noise (or from a0 = 0 with --deterministic). Evaluation uses the environment's true reward.

    python bc_flow.py --env-id Hopper-v5
    python bc_flow.py --env-id Hopper-v5 --num-inference-steps 1
    python bc_flow.py --env-id Hopper-v5 --eval-checkpoint runs/<run>/bc_flow.cleanrl_model
"""

import atexit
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
from typing import Optional

import gymnasium as gym
import numpy as np
import torch
import torch.nn as nn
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
    # --- behaviour cloning ----------------------------------------------------------------------------------
    num_gradient_steps: int = 50_000
    """gradient steps of behaviour cloning (no environment interaction)"""
    eval_every: int = 10_000
    """evaluate the policy every this many gradient steps (0: only at the end)"""
    batch_size: int = 256
    """demonstration pairs per gradient step"""
    learning_rate: float = 3e-4
    """Adam learning rate"""
    hidden_size: int = 256
    """width of the velocity MLP"""
    depth: int = 3
    """hidden layers of the velocity MLP"""
    time_embed_dim: int = 16
    """size of the sinusoidal embedding of the flow time t"""
    noise_scale: float = 1.0
    """σ of the source a0 ~ N(0, σ²I)"""
    num_inference_steps: int = 10
    """K: Euler steps per action (1: one-step generation)"""
    deterministic: bool = False
    """act from a0 = 0 instead of a0 ~ N(0, σ²I) (a deterministic policy)"""
    norm_obs: bool = True
    """normalise states by the demonstrations' mean and std"""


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


def check_args(args):
    check_flags(args, {"≥ 1": "num_gradient_steps batch_size hidden_size depth num_inference_steps "
                              "eval_episodes num_threads",
                       "≥ 0": "eval_every", "even, ≥ 2": "time_embed_dim", "> 0": "noise_scale",
                       "in (0, 1]": "learning_rate"})


def time_embedding(t, dim):
    """Sinusoidal features of the flow time t ∈ [0, 1]."""
    freqs = torch.exp(torch.linspace(0.0, np.log(100.0), dim // 2, device=t.device))
    angles = t[:, None] * freqs[None] * np.pi
    return torch.cat([torch.sin(angles), torch.cos(angles)], dim=1)


class FlowPolicy(nn.Module):
    """a | s by conditional flow matching; the state normaliser (from the demonstrations) is part of it."""

    def __init__(self, obs_dim, act_dim, args):
        super().__init__()
        self.register_buffer("obs_mean", torch.zeros(obs_dim))
        self.register_buffer("obs_std", torch.ones(obs_dim))
        self.act_dim, self.time_dim, self.noise_scale = act_dim, args.time_embed_dim, args.noise_scale
        self.num_inference_steps, self.deterministic = args.num_inference_steps, args.deterministic
        layers, d = [], act_dim + obs_dim + 2 * (args.time_embed_dim // 2)
        for _ in range(args.depth):
            layers += [nn.Linear(d, args.hidden_size), nn.SiLU()]
            d = args.hidden_size
        self.net = nn.Sequential(*layers, nn.Linear(d, act_dim))

    def normalize(self, raw_obs):
        raw_obs = torch.as_tensor(raw_obs, dtype=torch.float32, device=self.obs_mean.device)
        return ((raw_obs - self.obs_mean) / self.obs_std).clamp(-10, 10)

    def velocity(self, a_t, t, s):
        return self.net(torch.cat([a_t, time_embedding(t, self.time_dim), s], 1))

    def loss(self, s, actions):
        """Conditional flow-matching loss (paper Sec. 3.1): E ‖v(a_t, t | s) − (a − a0)‖²."""
        t = torch.rand(len(actions), device=actions.device)
        a0 = self.noise_scale * torch.randn_like(actions)
        a_t = (1 - t[:, None]) * a0 + t[:, None] * actions
        return (self.velocity(a_t, t, s) - (actions - a0)).pow(2).sum(1).mean()

    @torch.no_grad()
    def sample(self, s, num_steps=None, deterministic=None):
        """Integrate da/dt = v(a, t | s) from t = 0 to 1 with K Euler steps."""
        num_steps = num_steps or self.num_inference_steps
        deterministic = self.deterministic if deterministic is None else deterministic
        a = torch.zeros(len(s), self.act_dim, device=s.device) if deterministic else \
            self.noise_scale * torch.randn(len(s), self.act_dim, device=s.device)
        for k in range(num_steps):
            a = a + self.velocity(a, torch.full((len(s),), k / num_steps, device=s.device), s) / num_steps
        return a

    def act(self, raw_obs):
        return self.sample(self.normalize(raw_obs)).cpu().numpy()


def save_model(path, agent, args):
    torch.save({"policy": agent.state_dict(), "obs_dim": agent.obs_mean.shape[0], "act_dim": agent.act_dim,
                "args": vars(args), "script": os.path.basename(__file__)}, path + ".tmp")
    os.replace(path + ".tmp", path)  # atomic: a kill never leaves half a model


INFERENCE_FLAGS = "num_inference_steps deterministic"  # may differ at --eval-checkpoint from the training's


def load_model(path, args):
    """The saved policy with its own inference settings, but those of INFERENCE_FLAGS given on the command line."""
    ck = torch.load(path, weights_only=False, map_location="cpu")
    saved = Args(**{k: v for k, v in ck["args"].items() if k in Args.__dataclass_fields__})
    given = flags_given() if args is not None else set()  # None: a caller in Python, no command line
    for name in set(INFERENCE_FLAGS.split()) & given:
        setattr(saved, name, getattr(args, name))
    agent = FlowPolicy(ck["obs_dim"], ck["act_dim"], saved)
    agent.load_state_dict(ck["policy"])
    agent.inference = {name: getattr(saved, name) for name in INFERENCE_FLAGS.split()}  # what it samples with
    return agent


if __name__ == "__main__":
    # >>> shared: bc-setup
    args = tyro.cli(Args)
    if args.eval_checkpoint:
        check_eval_mode(INFERENCE_FLAGS)
    resume_state = load_checkpoint(args.resume, args) if args.resume else None  # takes the run's own flags
    check_args(args)
    random.seed(args.seed)
    np.random.seed(args.seed)
    torch.manual_seed(args.seed)
    torch.backends.cudnn.deterministic = args.torch_deterministic
    torch.set_num_threads(args.num_threads)
    safe_env = args.env_id.replace(":", "_").replace("/", "_")

    if args.eval_checkpoint:
        agent = load_for_evaluation(load_model, args)
        returns, successes, _ = evaluate(agent.act, args, args.eval_episodes, seed=args.seed + 10_000,
                                         video=f"{safe_env}__eval" if args.capture_video else None)
        settings = ", ".join(f"--{name.replace('_', '-')} {value}" for name, value in agent.inference.items())
        print(f"eval of {args.eval_checkpoint} ({settings}) on {args.env_id} over {args.eval_episodes} episodes: "
              f"return {returns.mean():.2f} ± {returns.std():.2f}, success rate {successes.mean():.3f}")
        sys.exit(0)

    run_name = f"{args.env_id}__{args.exp_name}__{args.seed}__{int(time.time())}"
    envs = make_vector_env(args, 1, run_name)  # for its spaces only: behaviour cloning never steps it
    obs_dim = int(np.prod(envs.single_observation_space.shape))
    act_dim = int(np.prod(envs.single_action_space.shape))
    demo_path = args.demo_path  # an empty one names no file (refused), not the shipped demos
    if demo_path is None:  # the shipped demonstrations, beside this script
        demo_path = os.path.join(os.path.dirname(os.path.abspath(__file__)), "demos", f"{safe_env}.npz")
    demo, demo_meta = load_demonstrations(demo_path, envs, args, resume_state)
    expert_obs = torch.as_tensor(demo["observations"], dtype=torch.float32)
    expert_actions = torch.as_tensor(demo["actions"], dtype=torch.float32)
    print(f"{len(expert_obs)} expert pairs from {demo_path} (expert return {demo_meta.get('mean_return', '?')})")
    # <<< shared: bc-setup
    # >>> shared: device
    device = torch.device("cuda" if args.cuda and torch.cuda.is_available() else "cpu")
    if args.cuda and device.type == "cpu":
        print("--cuda: no CUDA device is available; running on the CPU")
    # <<< shared: device
    agent = FlowPolicy(obs_dim, act_dim, args)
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

    # >>> shared: bc-init
    if args.norm_obs:  # the demonstrations' statistics; a constant dimension (or a single state) keeps scale 1
        obs_std = expert_obs.std(0) if len(expert_obs) > 1 else torch.ones(obs_dim)
        agent.obs_mean.copy_(expert_obs.mean(0))
        agent.obs_std.copy_(torch.where(obs_std > 1e-6, obs_std, torch.ones(obs_dim)))
    agent.to(device)
    optimizer = optim.Adam(agent.parameters(), lr=args.learning_rate)
    global_step = 0
    if resume_state:
        agent.load_state_dict(resume_state["agent"])
        optimizer.load_state_dict(resume_state["optimizer"])
        global_step = resume_state["global_step"]
        print(f"resumed {run_name} at gradient step {global_step}")

    def extra_checkpoint_state():
        return {"demo_sha256": demo_meta["sha256"]}
    start_time, steps_at_start = time.time(), global_step
    # <<< shared: bc-init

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
    # >>> shared: bc-train
    states, expert_actions = agent.normalize(expert_obs), expert_actions.to(device)
    for global_step in range(global_step + 1, args.num_gradient_steps + 1):
        idx = torch.randint(len(states), (args.batch_size,))
        loss = agent.loss(states[idx], expert_actions[idx])
        if not torch.isfinite(loss):
            stop(f"error: behaviour-cloning loss is {loss.item()} at gradient step {global_step}")
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
        if args.eval_every and global_step % args.eval_every == 0 and global_step < args.num_gradient_steps:
            ev = evaluate_and_log(agent.act, global_step)  # before this step's checkpoint, which counts its row
            print(f"gradient step {global_step}: eval return {ev['return_mean']:.1f} ± "
                  f"{ev['return_std']:.1f}, success {ev['success_rate']:.2f}", flush=True)
        if global_step % 1000 == 0:
            writer.add_scalar("losses/bc_loss", loss.item(), global_step)
            writer.add_scalar("charts/gradient_steps_per_second",
                              (global_step - steps_at_start) / (time.time() - start_time), global_step)
            save_checkpoint(global_step)
            if sys.stdout.isatty() or global_step % 5000 == 0:  # a log file gets fewer lines
                rate = (global_step - steps_at_start) / (time.time() - start_time)
                print(f"gradient step {global_step:,} of {args.num_gradient_steps:,}, loss {loss.item():.4f}, "
                      f"≈ {(args.num_gradient_steps - global_step) / rate / 60:.1f} min left", flush=True)

    ev = evaluate_and_log(agent.act, global_step, video=run_name if args.capture_video else None)
    if args.save_model:  # before final.json: a run killed in between redoes its last evaluation and the model
        model_path = os.path.join(run_dir, f"{args.exp_name}.cleanrl_model")
        save_model(model_path, agent, args)
        print(f"model saved to {model_path}")
    final = {"env_id": args.env_id, "exp_name": args.exp_name, "seed": args.seed, "global_step": 0,
             "gradient_steps": global_step, **ev, "wall_s": previous_wall_s + time.time() - start_time}
    with open(os.path.join(run_dir, "final.json.tmp"), "w") as f:
        json.dump(final, f, indent=1)
    os.replace(os.path.join(run_dir, "final.json.tmp"), os.path.join(run_dir, "final.json"))  # a run is finished, or not
    print(f"final eval over {ev['episodes']} episodes: return {ev['return_mean']:.1f} ± "
          f"{ev['return_std']:.1f}, success {ev['success_rate']:.2f}")
    save_checkpoint(global_step, finished=True)
    envs.close()
    writer.close()
    # Done: from here a signal just ends the process (the handler's SystemExit, landing in an atexit callback as
    # the interpreter exits, is printed as a traceback; check-flags' reset at exit comes after the callbacks
    # registered since)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    signal.signal(signal.SIGINT, signal.SIG_DFL)
    # <<< shared: bc-train
