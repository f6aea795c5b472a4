"""A faopd_ppo.py run read back from its checkpoint.pt, for the scripts that measure its teacher
(ad_target_error.py, joint_targets.py, teacher_dtype.py): the run's flags, its student and its teacher; and the
benchmark scripts' other readers of what a user passes (a task's env, a count), each with a one-line error."""

import os
import sys
from types import SimpleNamespace

import numpy as np
import torch

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
import faopd_envs  # noqa: E402,F401  (registers the tasks)
import faopd_ppo as fa  # noqa: E402


def load_torch_file(path, keys, fail):
    """torch.load of `path`, which must hold `keys`; `fail(why)` (which exits) if it is missing, not a torch file,
    or another kind of file."""
    if not os.path.isfile(path):
        fail("is not a file")
    try:
        state = torch.load(path, weights_only=False, map_location="cpu")
    except Exception as e:
        fail(f"is not a torch file ({type(e).__name__})")
    missing = [key for key in keys if not isinstance(state, dict) or key not in state]
    if missing:
        fail(f"holds no {', '.join(missing)}: it is not the kind of file asked for")
    return state


GAUSSIAN_STUDENTS = ("ppo.py", "faopd_ppo.py", "gail_ppo.py", "drail_ppo.py")  # the scripts of one Agent


def read_checkpoint(path, scripts=GAUSSIAN_STUDENTS, env_id=None):
    """The state a checkpoint.pt of one of `scripts` holds (a run folder: its checkpoint.pt), of `env_id` if given;
    a one-line exit for anything else (a .cleanrl_model, which holds no checksum or optimiser, included)."""
    if os.path.isdir(path):
        path = os.path.join(path, "checkpoint.pt")
    state = load_torch_file(path, ("agent", "args", "sha256"), lambda why: sys.exit(
        f"error: {path} {why}; pass a run's checkpoint.pt (or its folder)"))
    if state.get("script") not in scripts:
        sys.exit(f"error: {path} was written by {state.get('script')}; pass a checkpoint of {' or '.join(scripts)}")
    if env_id and state["args"].get("env_id") != env_id:
        sys.exit(f"error: {path} is a run on {state['args'].get('env_id')}; pass one on {env_id}")
    return state


def task_env(env_id, env_kwargs="{}"):
    """A one-env vector env of `env_id`, made as the training scripts make theirs: a one-line exit for an unknown id,
    a module that does not register it, kwargs it cannot take, or a non-Box action space."""
    return fa.make_vector_env(SimpleNamespace(env_id=env_id, env_kwargs=env_kwargs), 1, "probe")


def at_least_one(parser, name, value):
    """argparse's own one-line usage error unless the flag `name`'s `value` is ≥ 1."""
    if value < 1:
        parser.error(f"{name} is {value}; it must be ≥ 1")


def read_torch_file(parser, flag, path, keys):
    """load_torch_file of the file that `flag` names; argparse's one-line usage error if it is not one."""
    return load_torch_file(path, keys, lambda why: parser.error(f"{flag} {path!r} {why}"))


def load_faopd_run(path):
    """(state, run_args, agent, teacher) of a faopd_ppo.py checkpoint; a one-line exit if it is another's. The sizes
    come from the weights, the teacher's input as faopd_ppo.py builds it: (s_norm, absorbing flag, a)."""
    state = read_checkpoint(path, scripts=("faopd_ppo.py",))
    run_args = fa.Args(**{k: v for k, v in state["args"].items() if k in fa.Args.__dataclass_fields__})
    obs_dim, act_dim = state["agent"]["obs_rms.mean"].shape[0], state["agent"]["actor_logstd"].shape[1]
    agent = fa.Agent(obs_dim, act_dim, run_args.hidden_size, run_args.norm_obs)
    agent.load_state_dict(state["agent"])
    teacher = fa.Teacher(obs_dim + int(run_args.absorbing) + act_dim, run_args)
    teacher.load_state_dict(state["teacher"])
    return state, run_args, agent, teacher


def run_demonstrations(run_args):
    """The demonstrations the run learned from: its --demo-path, or the task's shipped default file."""
    safe_env = run_args.env_id.replace(":", "_").replace("/", "_")
    return np.load(run_args.demo_path or os.path.join(os.path.dirname(fa.__file__), "demos", f"{safe_env}.npz"))
