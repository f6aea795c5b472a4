"""Shared helpers: run a top-level script in a subprocess or its shared sections in this process, and make small
demonstration files."""

import atexit
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import textwrap
import time

import numpy as np
import pytest
import torch

torch.set_num_threads(1)  # small networks: one thread is fastest, and CI has two cores

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

# Tiny sizes that exercise every code path of a PPO-family script in a few seconds.
TINY = ["--num-envs", "2", "--num-steps", "64", "--num-minibatches", "2", "--update-epochs", "1",
        "--eval-episodes", "2", "--num-threads", "1"]


# The flow-policy heads on tests/fake_envs.py's contextual bandit (with the fake_env_demos fixture's PYTHONPATH).
BANDIT = ["--env-id", "fake_envs:ContextualBandit-v0", "--num-envs", "16", "--num-steps", "16", "--num-minibatches",
          "4", "--update-epochs", "4", "--eval-episodes", "50", "--no-reward-norm", "--learning-rate", "1e-3",
          "--hidden-size", "64", "--num-threads", "1"]

# Fast teacher/discriminator settings per script, for tests where only the plumbing matters.
FAST = {"faopd_ppo.py": ["--num-samples", "8", "--ad-teacher-samples", "64", "--ad-teacher-steps", "2",
                        "--disc-updates", "2"],
        "gail_ppo.py": ["--disc-epochs", "1"], "drail_ppo.py": ["--disc-epochs", "1", "--num-samples", "1"],
        "fpo.py": ["--reward", "fa-opd", "--num-samples", "8", "--disc-updates", "2"]}


def pytest_deselected(items):
    """Counts the tests a -k or --deselect left out (test_install checks README's count of the whole suite)."""
    if items:
        items[0].config.deselected_tests = getattr(items[0].config, "deselected_tests", 0) + len(items)


def section_code(script, first, last):
    """A script's lines from section `first` to the end of section `last` (markers dropped), dedented as one block."""
    lines, inside = [], False
    for line in open(os.path.join(ROOT, script)):
        if line.strip() == f"# >>> shared: {first}":
            inside = True
        if inside and "# >>> shared:" not in line and "# <<< shared:" not in line:
            lines.append(line)
        if line.strip() == f"# <<< shared: {last}":
            break
    assert inside and lines, f"no section {first} in {script}"
    return textwrap.dedent("".join(lines))


def run_script_sections(script, module, first, last, **names):
    """Execute sections `first`..`last` of `script` as written, in a namespace of its `module`'s imports and
    functions (as the loop sees them) updated with `names`; returns the namespace."""
    namespace = dict(vars(module))
    namespace.update(names)
    exec(compile(section_code(script, first, last), f"{script}:{first}..{last}", "exec"), namespace)
    return namespace


def run_script(script, *args, cwd, timeout=300, background=False, fresh=False):
    """Run `python <script> args...` from `cwd` (so runs/ lands there); return the CompletedProcess, or with
    `background` a running process with Popen's poll/wait/send_signal/communicate. The process is forked from
    tests/zygote.py's interpreter, whose imports are done (≈ 3 s of CPU saved per run); `fresh` (or the environment
    variable TESTS_FRESH_PROCESSES=1, for the whole suite): a new interpreter, as a user starts it."""
    env = dict(os.environ, PYTHONUNBUFFERED="1", MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"))
    command = [sys.executable, os.path.join(ROOT, script), *map(str, args)]
    if fresh or os.environ.get("TESTS_FRESH_PROCESSES") == "1" or env["MUJOCO_GL"] != "egl":  # zygote's: egl
        if background:
            return subprocess.Popen(command, cwd=cwd, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        return subprocess.run(command, cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout)
    proc = ForkedRun(command, str(cwd), env)
    if background:
        return proc
    try:
        stdout, stderr = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()
        raise
    return subprocess.CompletedProcess(command, proc.returncode, stdout, stderr)


class ForkedRun:
    """A script's process forked by the zygote, with Popen's interface (its exit status comes from the zygote)."""

    zygote, folder, count = None, None, 0

    def __init__(self, command, cwd, env):
        cls = ForkedRun
        if cls.zygote is None or cls.zygote.poll() is not None:
            cls.folder = tempfile.mkdtemp(prefix="zygote-")
            atexit.register(shutil.rmtree, cls.folder, True)
            zygote_env = {k: v for k, v in env.items() if k != "PYTHONPATH"}  # each child adds its request's
            cls.zygote = subprocess.Popen([sys.executable, os.path.join(ROOT, "tests", "zygote.py")], text=True,
                                          stdin=subprocess.PIPE, stdout=subprocess.PIPE, env=zygote_env)
        cls.count += 1
        base = os.path.join(cls.folder, str(cls.count))
        self.args, self.returncode = command, None
        self.files = {"stdout": base + ".out", "stderr": base + ".err", "status": base + ".status"}
        for name in ("stdout", "stderr"):  # there from the start, as a pipe is
            open(self.files[name], "w").close()
        cls.zygote.stdin.write(json.dumps({"argv": command[1:], "cwd": cwd, "env": env, **self.files}) + "\n")
        cls.zygote.stdin.flush()
        self.pid = int(cls.zygote.stdout.readline())

    def poll(self):
        if self.returncode is None and os.path.exists(self.files["status"]):
            self.returncode = int(open(self.files["status"]).read())
        return self.returncode

    def wait(self, timeout=None):
        deadline = None if timeout is None else time.time() + timeout
        while self.poll() is None:
            if deadline is not None and time.time() > deadline:
                raise subprocess.TimeoutExpired(self.args, timeout)
            time.sleep(0.005)
        return self.returncode

    def send_signal(self, signum):
        if self.poll() is None:
            os.kill(self.pid, signum)

    def kill(self):
        self.send_signal(signal.SIGKILL)

    def terminate(self):
        self.send_signal(signal.SIGTERM)

    def communicate(self, timeout=None):
        self.wait(timeout)
        return tuple(open(self.files[name], encoding="utf-8", errors="replace").read() for name in ("stdout", "stderr"))


def write_random_demos(path, env_id, num_episodes=2, seed=0, max_steps=200):
    """A demonstration file in the shipped format, from a random policy (only its shapes matter here)."""
    import collect_experts as ce

    env = ce.make_env(env_id, {}, 0, False, "")()
    rng = np.random.default_rng(seed)
    low, high = env.action_space.low, env.action_space.high
    env.close()
    episodes = ce.rollout_episodes(env_id, {}, lambda o: rng.uniform(low, high), num_episodes, seed,
                                   max_steps=max_steps)
    return ce.write_demonstrations(path, episodes, {"env_id": env_id, "env_kwargs": {}, "seed": seed,
                                                    "command": "tests/conftest.py"})


def run_dirs(cwd):
    """The run folders a script wrote under cwd/runs, sorted."""
    return sorted(os.path.join(cwd, "runs", d) for d in os.listdir(os.path.join(cwd, "runs")))


def scalar_series(run_dir, tag):
    """The values a run logged to tensorboard under `tag`, in order ([] if it logged none)."""
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    acc = EventAccumulator(run_dir)
    acc.Reload()
    return [e.value for e in acc.Scalars(tag)] if tag in acc.Tags()["scalars"] else []


def optimiser_settings(run_dir, key="optimizer", setting="eps"):
    """A setting (Adam's ε, the learning rate) of every parameter group of one of the run's optimisers (the
    student's; or the teacher's, the discriminator's), from its checkpoint."""
    state = torch.load(os.path.join(run_dir, "checkpoint.pt"), weights_only=False)
    return {group[setting] for group in state[key]["param_groups"]}


def last_line(text):
    lines = [l for l in text.strip().splitlines() if l.strip()]
    return lines[-1] if lines else ""


@pytest.fixture(scope="session")
def hopper_demo(tmp_path_factory):
    path = str(tmp_path_factory.mktemp("demos") / "hopper_random.npz")
    write_random_demos(path, "Hopper-v5", num_episodes=3)
    return path


@pytest.fixture
def fake_env_demos(tmp_path, monkeypatch):
    """tests/fake_envs.py's tasks reachable from the scripts (`--env-id fake_envs:<Id>`); `demos(env_id)` writes
    a small random demonstration file for one and returns its path."""
    monkeypatch.setenv("PYTHONPATH", os.path.dirname(os.path.abspath(__file__)))
    import fake_envs  # noqa: F401  (registers the tasks in this process too, for the demonstrations)

    def demos(env_id):
        path = str(tmp_path / f"{env_id.split(':')[1]}.npz")
        write_random_demos(path, env_id, num_episodes=2, max_steps=50)
        return path
    return demos
