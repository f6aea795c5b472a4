"""collect_experts.py: experts (a ppo.py model, a planner) write loadable demonstrations; the shipped files are
what they claim and regenerate."""

import glob
import json
import os
import runpy
import shlex
import signal
import sys
from types import SimpleNamespace

import gymnasium as gym
import numpy as np
import pytest
import torch
from mujoco import rollout

import collect_experts as ce
import faopd_envs
import faopd_ppo
from conftest import ROOT, TINY, last_line, run_dirs, run_script, write_random_demos


def load(path):
    with np.load(path) as data:
        return {k: data[k] for k in data.files}


def check_demo_file(path):
    """Loads through the algorithm scripts' loader, matches its env, and its metadata matches its arrays."""
    demo = load(path)
    meta = json.loads(str(demo["metadata"]))
    args = SimpleNamespace(env_id=meta["env_id"], env_kwargs=json.dumps(meta["env_kwargs"]))
    envs = faopd_ppo.make_vector_env(args, 1, "")
    low, high = envs.single_action_space.low, envs.single_action_space.high
    assert np.all(low <= demo["actions"]) and np.all(demo["actions"] <= high)
    faopd_ppo.load_demonstrations(path, envs, args)
    envs.close()
    n = len(demo["observations"])
    for key in ("actions", "next_observations", "rewards", "terminations", "truncations", "episode_starts"):
        assert len(demo[key]) == n, key
    assert demo["observations"].dtype == np.float32 and demo["episode_starts"][0]
    # Each episode ends exactly once, at a termination or truncation, right before the next episode's start.
    ends = demo["terminations"] | demo["truncations"]
    assert np.array_equal(np.flatnonzero(ends) + 1, np.append(np.flatnonzero(demo["episode_starts"])[1:], n))
    assert meta["num_trajectories"] == demo["episode_starts"].sum() and meta["num_transitions"] == n
    episode_id = np.cumsum(demo["episode_starts"]) - 1
    returns = np.bincount(episode_id, weights=demo["rewards"].astype(np.float64))
    assert np.allclose(returns, meta["returns"], rtol=1e-4)
    assert np.isclose(meta["mean_return"], returns.mean(), rtol=1e-4)
    # Within an episode, next_observations[i] is observations[i + 1].
    inside = ~ends[:-1]
    assert np.allclose(demo["next_observations"][:-1][inside], demo["observations"][1:][inside])
    return meta


def test_ppo_expert_writes_demonstrations(tmp_path):
    """ppo.py trains an expert; collect_experts.py writes its demonstrations from the best checkpoint."""
    proc = run_script("ppo.py", "--env-id", "Hopper-v5", *TINY, "--total-timesteps", "512", "--eval-every", "256",
                      cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    (run_dir,) = run_dirs(tmp_path)
    best = os.path.join(run_dir, "best.cleanrl_model")
    best_step = torch.load(best, weights_only=False)["global_step"]
    proc = run_script("collect_experts.py", "--env-id", "Hopper-v5", "--expert", best, "--eval-episodes", "2",
                      "--num-demo-episodes", "3", "--demo-min-length", "0", "--demo-sizes", "1,2", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    meta = check_demo_file(str(tmp_path / "demos" / "Hopper-v5_pool3.npz"))
    assert meta["expert_algo"] == "ppo" and meta["env_id"] == "Hopper-v5" and "collect_experts.py" in meta["command"]
    assert meta["expert_train_steps"] == best_step == 256 and meta["expert_path"] == best
    assert check_demo_file(str(tmp_path / "demos" / "Hopper-v5.npz"))["num_trajectories"] == 1  # --default-demo 1
    assert check_demo_file(str(tmp_path / "demos" / "Hopper-v5_2traj.npz"))["num_trajectories"] == 2
    # --demo-closest-return keeps the trajectory whose return is nearest (here: the pool's farthest from its first)
    pool = load(str(tmp_path / "demos" / "Hopper-v5_pool3.npz"))
    returns = np.add.reduceat(pool["rewards"], np.flatnonzero(pool["episode_starts"]))
    assert len(np.unique(returns.round(3))) == 3
    target = float(returns[np.argmax(np.abs(returns - returns[0]))])
    proc = run_script("collect_experts.py", "--env-id", "Hopper-v5", "--expert", best, "--num-demo-episodes", "3",
                      "--demo-min-length", "0", "--demo-sizes", "1", "--demo-closest-return", str(target + 0.01),
                      "--demo-dir", "closest", "--no-write-pool", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert load(str(tmp_path / "closest" / "Hopper-v5.npz"))["rewards"].sum() == pytest.approx(target, abs=1e-3)
    assert os.listdir(tmp_path / "closest") == ["Hopper-v5.npz"]  # --no-write-pool: no pool beside it
    # A second collection re-rolls the expert deterministically: the same first trajectory again.
    proc = run_script("collect_experts.py", "--env-id", "Hopper-v5", "--expert", best, "--num-demo-episodes", "1",
                      "--demo-min-length", "0", "--demo-dir", "again", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    again = load(str(tmp_path / "again" / "Hopper-v5.npz"))
    assert np.array_equal(again["actions"], load(str(tmp_path / "demos" / "Hopper-v5.npz"))["actions"])
    # --expert-action-noise σ: a sub-optimal demonstrator from the same expert (other actions; the metadata says σ)
    proc = run_script("collect_experts.py", "--env-id", "Hopper-v5", "--expert", best, "--num-demo-episodes", "1",
                      "--demo-min-length", "0", "--demo-dir", "noisy", "--expert-action-noise", "0.3", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    noisy = load(str(tmp_path / "noisy" / "Hopper-v5.npz"))
    assert json.loads(str(noisy["metadata"]))["expert_action_noise"] == 0.3
    assert not np.allclose(noisy["actions"][:5], again["actions"][:5], atol=0.05)


def test_the_shipped_hopper_demonstration_regenerates(tmp_path):
    """The shipped default file's recorded command, in today's flags (README "Shipped datasets"), writes it again
    from the shipped expert (fewer episodes: the first is the file's one trajectory): the same trajectory to 1e-4
    for its first 50 steps, the same shapes and episode ends, the same return to 0.1 %. Not array for array: that
    held on the Intel CPUs that wrote the file, but on an AMD EPYC the expert's float32 actions differ in the last
    bit from step 3 and by 1e-3 from step 109, Hopper's dynamics amplifying it."""
    sys.path.insert(0, os.path.join(ROOT, "benchmark"))
    from datasets import todays_command

    shipped = load(os.path.join(ROOT, "demos", "Hopper-v5.npz"))
    command = shlex.split(todays_command(json.loads(str(shipped["metadata"]))["command"]))
    assert command[:2] == ["python", "collect_experts.py"]
    (tmp_path / "experts").symlink_to(os.path.join(ROOT, "experts"))
    proc = run_script("collect_experts.py", *command[2:], "--num-demo-episodes", "1", "--eval-episodes", "1",
                      "--no-write-pool", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    ours = load(str(tmp_path / "demos" / "Hopper-v5.npz"))
    for key in shipped:
        if key == "metadata":
            continue
        assert ours[key].shape == shipped[key].shape and ours[key].dtype == shipped[key].dtype, key
        if key in ("observations", "actions", "next_observations", "rewards"):
            assert np.allclose(ours[key][:50], shipped[key][:50], rtol=0, atol=1e-4), key
        else:  # episode starts, terminations, truncations
            assert np.array_equal(ours[key], shipped[key]), key
    assert np.isclose(ours["rewards"].sum(), shipped["rewards"].sum(), rtol=1e-3)


def test_task_recipes_set_the_defaults_and_flags_override(monkeypatch):
    monkeypatch.setattr("sys.argv", ["collect_experts.py", "--env-id", "faopd_envs:AntGoal-v0"])
    args = ce.parse_args()
    assert (args.planner, args.mppi_samples, args.mppi_knots, args.num_demo_episodes) == ("mppi", 16, 4, 50)
    monkeypatch.setattr("sys.argv", ["collect_experts.py", "--env-id=faopd_envs:AntGoal-v0", "--mppi-samples", "8"])
    assert ce.parse_args().mppi_samples == 8
    monkeypatch.setattr("sys.argv", ["collect_experts.py", "--env-id", "Pendulum-v1"])  # no recipe: generic
    assert (ce.parse_args().planner, ce.parse_args().demo_min_length) == (None, 0)
    monkeypatch.setattr("sys.argv", ["collect_experts.py", "--env-id", "faopd_envs:Maze2d-v0", "--expert", "x.pt"])
    assert (ce.parse_args().planner, ce.parse_args().num_demo_episodes) == (None, 100)  # the expert, not the planner
    monkeypatch.setattr("sys.argv", ["collect_experts.py", "--env-id", "faopd_envs:Maze2d-v0", "--expert=x.pt",
                                     "--planner", "maze-planner"])
    assert ce.parse_args().planner == "maze-planner"  # both given: check_args refuses them


@pytest.mark.parametrize("extra,message", [
    (["--planner", "mppi"], "error: --planner mppi solves faopd_envs:HandRotate-v0, faopd_envs:AntGoal-v0, not "
                            "Hopper-v5; pass --expert (a ppo.py model) for other tasks"),
    (["--expert", "none.pt"], "error: no expert at none.pt; train one with ppo.py and pass its best.cleanrl_model "
                              "as --expert (README 'Tasks')"),
    (["--expert", "bad.pt"], "error: --expert 'bad.pt' is not a model saved by ppo.py"),
    (["--expert", "fpo.cleanrl_model"], "error: --expert 'fpo.cleanrl_model' was trained by fpo.py, not ppo.py; pass "
                                        "a ppo.py model (README 'Tasks')"),
    (["--expert", "list.pt"], "error: --expert 'list.pt' was trained by no script of this repository, not ppo.py"),
    (["--expert", os.path.join(ROOT, "experts", "Walker2d-v5", "expert.pt")],
     "error: the expert {walker} has obs/action dims 17/6, which Hopper-v5 does not; pass the expert of this "
     "--env-id"),
    (["--num-demo-episodes", "0"], "error: --num-demo-episodes is 0; it must be ≥ 1"),
    (["--demo-env-kwargs", "{bad"], "error: --demo-env-kwargs '{{bad' is not a JSON object"),
    # refused before the rollouts, not after them (the work was lost)
    (["--demo-sizes", "1,5xtransitions"], "error: --demo-sizes '1,5xtransitions' holds '5xtransitions'"),
    (["--demo-sizes", "0"], "error: --demo-sizes '0' holds '0'"),
    (["--default-demo", "7"], "error: --default-demo '7' is none of --demo-sizes '1' or pool"),
    (["--demo-closest-return", "nan"], "error: --demo-closest-return is nan; pass a finite return"),
    (["--demo-dir", "bad.pt/demos"], "error: --demo-dir 'bad.pt/demos' cannot be written")])
def test_bad_expert_input_is_a_clear_error(tmp_path, extra, message):
    (tmp_path / "bad.pt").write_text("not a model")
    torch.save({"script": "fpo.py", "agent": {"velocity_net.0.weight": torch.zeros(1)}}, tmp_path / "fpo.cleanrl_model")
    torch.save([1, 2], tmp_path / "list.pt")
    proc = run_script("collect_experts.py", "--env-id", "Hopper-v5", *extra, cwd=tmp_path)
    walker = os.path.join(ROOT, "experts", "Walker2d-v5", "expert.pt")
    assert proc.returncode != 0 and last_line(proc.stderr).startswith(message.format(walker=walker)), proc.stderr
    assert "Traceback" not in proc.stderr
    assert not (tmp_path / "demos").exists()  # refused before anything is written


SHIPPED = sorted(glob.glob(os.path.join(ROOT, "demos", "*.npz")))


@pytest.mark.parametrize("path", SHIPPED, ids=[os.path.basename(p) for p in SHIPPED])
def test_shipped_demonstrations(path):
    meta = check_demo_file(path)
    assert {"env_id", "env_kwargs", "expert_algo", "seed", "command", "created"} <= set(meta)
    if meta["env_id"] == "Hopper-v5":
        assert meta["mean_return"] >= 3000 and min(meta["returns"]) >= 3000


# Expert-quality bars of issue 3 (success rate over ≥ 100 evaluation episodes for the goal tasks).
QUALITY = {"Hopper-v5": ("expert_eval_return", 3000, 10), "Walker2d-v5": ("expert_eval_return", 4000, 10),
           "faopd_envs:Maze2d-v0": ("expert_eval_success_rate", 0.95, 100),
           "faopd_envs:FetchPick-v0": ("expert_eval_success_rate", 0.95, 100),
           "faopd_envs:HandRotate-v0": ("expert_eval_success_rate", 0.9, 100),
           "faopd_envs:AntGoal-v0": ("expert_eval_success_rate", 0.9, 100)}


@pytest.mark.parametrize("path", SHIPPED, ids=[os.path.basename(p) for p in SHIPPED])
def test_shipped_experts_meet_the_quality_bar(path):
    meta = json.loads(str(load(path)["metadata"]))
    if meta.get("expert_action_noise", 0) > 0:
        pytest.skip("a deliberately sub-optimal demonstrator (robustness study): see the next test")
    key, bar, episodes = QUALITY[meta["env_id"]]
    assert meta[key] >= bar and meta["expert_eval_episodes"] >= episodes


def test_suboptimal_walker_experts_increase_in_quality():
    metas = [json.loads(str(load(os.path.join(ROOT, "demos", f"Walker2d-v5_expert{i}.npz"))["metadata"]))
             for i in range(1, 6)]
    noise = [m["expert_action_noise"] for m in metas]
    returns = [m["mean_return"] for m in metas]  # the one demonstrated trajectory of each
    assert noise == sorted(noise, reverse=True) and noise[-1] == 0.0
    assert returns == sorted(returns) and returns[0] < 500 and returns[-1] > 4000
    assert all(m["num_trajectories"] == 1 for m in metas)


def test_every_task_has_its_default_dataset():
    for env_id in QUALITY:
        assert os.path.exists(os.path.join(ROOT, "demos", env_id.replace(":", "_") + ".npz")), env_id


@pytest.mark.parametrize("env_id,planner,extra", [
    ("faopd_envs:Maze2d-v0", "maze-planner", []),
    ("faopd_envs:FetchPick-v0", "fetch-script", []),
    ("faopd_envs:AntGoal-v0", "mppi", ["--mppi-samples", "4", "--mppi-horizon", "3", "--mppi-knots", "2",
                                       "--no-demo-success-only"])])  # a planner this small rarely succeeds
def test_planner_experts_write_demonstrations(tmp_path, env_id, planner, extra):
    proc = run_script("collect_experts.py", "--env-id", env_id, "--planner", planner, *extra, "--eval-episodes", "2",
                      "--num-demo-episodes", "3", "--demo-sizes", "2,30transitions", "--default-demo", "2",
                      cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    safe = env_id.replace(":", "_")
    default = check_demo_file(str(tmp_path / "demos" / f"{safe}.npz"))
    assert default["num_trajectories"] == 2 and default["expert_algo"] == planner
    cut = check_demo_file(str(tmp_path / "demos" / f"{safe}_30transitions.npz"))
    assert cut["num_transitions"] == 30
    if planner != "mppi":  # the scripted experts succeed every time
        assert default["success_rate"] == 1.0 and default["expert_eval_success_rate"] == 1.0


def test_demo_name_writes_the_pool_alone_under_that_name(tmp_path):
    """--demo-name cov --demo-env-kwargs '{"coverage": 0.25}' (the Maze2d coverage sets): the demonstrations are
    rolled out with those kwargs (the metadata says so) and go to {env}_cov.npz alone, not to the default file every
    script loads. --demo-min-length 400, the time limit, keeps none of the planner's episodes (it reaches the goal
    sooner): a one-line error, and nothing written."""
    maze = ["collect_experts.py", "--env-id", "faopd_envs:Maze2d-v0", "--planner", "maze-planner", "--eval-episodes",
            "1", "--num-demo-episodes", "2"]
    proc = run_script(*maze, "--demo-name", "cov", "--demo-env-kwargs", '{"coverage": 0.25}', cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert os.listdir(tmp_path / "demos") == ["faopd_envs_Maze2d-v0_cov.npz"]
    meta = check_demo_file(str(tmp_path / "demos" / "faopd_envs_Maze2d-v0_cov.npz"))
    assert meta["num_trajectories"] == 2 and meta["env_kwargs"] == {"coverage": 0.25} and meta["eval_env_kwargs"] == {}
    proc = run_script(*maze, "--demo-min-length", "400", "--demo-dir", "none", cwd=tmp_path)
    assert proc.returncode != 0 and "of 2, 0 last --demo-min-length 400 steps" in proc.stderr, proc.stderr
    assert not (tmp_path / "none").exists()


def test_demo_success_only_keeps_no_failed_episode(tmp_path):
    """A planner too small to reach Ant-goal's target fails every episode: --demo-success-only keeps none of them,
    so nothing is written and the one-line error says why."""
    proc = run_script("collect_experts.py", "--env-id", "faopd_envs:AntGoal-v0", "--planner", "mppi", "--mppi-samples",
                      "4", "--mppi-horizon", "3", "--mppi-knots", "2", "--demo-success-only", "--eval-episodes", "1",
                      "--num-demo-episodes", "2", "--demo-sizes", "", cwd=tmp_path)
    assert proc.returncode != 0 and "0 succeed (--demo-success-only" in proc.stderr, proc.stderr
    assert "Traceback" not in proc.stderr and not list(tmp_path.glob("demos/*.npz"))


def test_planner_collection_resumes(tmp_path):
    """Finished episodes are saved as they come; a restarted collection reuses them and runs only the rest."""
    progress = str(tmp_path / "progress.npz")
    first = ce.rollout_episodes("faopd_envs:Maze2d-v0", {}, None, 2, seed=7, make_act=faopd_envs.maze_planner,
                                progress_path=progress)
    calls = []

    def counting_planner(env):
        act, reset = faopd_envs.maze_planner(env)
        return (lambda obs: calls.append(1) or act(obs)), reset

    again = ce.rollout_episodes("faopd_envs:Maze2d-v0", {}, None, 3, seed=7, make_act=counting_planner,
                                progress_path=progress)
    assert len(again) == 3 and len(calls) == len(again[2]["actions"])  # only the third episode was run
    for a, b in zip(first, again[:2]):
        assert np.array_equal(a["observations"], b["observations"])


def test_a_kill_while_demonstrations_are_written_keeps_the_file_that_was_there(tmp_path, monkeypatch):
    """The archive goes to a temporary name and replaces the old one whole: a write cut short (here: half an
    archive, then Ctrl-C) leaves the earlier file as it was, and no half-written one under its name."""
    path = str(tmp_path / "demos.npz")
    write_random_demos(path, "faopd_envs:Maze2d-v0", num_episodes=1, max_steps=20)
    before = open(path, "rb").read()

    def cut_short(file, **arrays):
        open(file, "wb").write(before[: len(before) // 2])
        raise KeyboardInterrupt

    monkeypatch.setattr(np, "savez_compressed", cut_short)
    episodes = ce.rollout_episodes("faopd_envs:Maze2d-v0", {}, lambda o: np.zeros(2), 1, seed=1, max_steps=20)
    with pytest.raises(KeyboardInterrupt):
        ce.write_demonstrations(path, episodes, {"env_id": "faopd_envs:Maze2d-v0"})
    assert open(path, "rb").read() == before


def test_hopper_demonstrations_are_shipped():
    names = {os.path.basename(p) for p in SHIPPED}
    assert "Hopper-v5.npz" in names
    pools = [p for p in SHIPPED if os.path.basename(p).startswith("Hopper-v5_pool")]
    assert pools and json.loads(str(load(pools[0])["metadata"]))["num_trajectories"] >= 25
    one = json.loads(str(load(os.path.join(ROOT, "demos", "Hopper-v5.npz"))["metadata"]))
    assert one["num_transitions"] == 1000


def test_a_transition_budget_cuts_the_last_episode_as_a_time_limit_would():
    """--demo-sizes 7transitions from episodes of 5 steps: the first episode whole (its termination kept), the first
    2 steps of the second, whose cut is a truncation (the expert did not fail there), not a termination; the pool's
    own episodes are untouched."""
    def episode(terminated):
        flags = np.zeros(5, dtype=bool)
        return {"rewards": np.arange(5.0), "terminations": flags | (np.arange(5) == 4) & terminated,
                "truncations": flags | (np.arange(5) == 4) & (not terminated), "observations": np.zeros((5, 2))}
    pool = [episode(True), episode(False), episode(True)]
    cut = ce.first_transitions(pool, 7)
    assert [len(e["rewards"]) for e in cut] == [5, 2]
    assert cut[0]["terminations"].tolist() == [False] * 4 + [True] and not cut[0]["truncations"].any()
    assert cut[1]["terminations"].tolist() == [False, False] and cut[1]["truncations"].tolist() == [False, True]
    assert pool[1]["truncations"].tolist() == [False] * 4 + [True] and not pool[1]["terminations"].any()


def test_mppi_plays_its_samples_with_its_noise_knots_and_temperature_and_warm_starts_by_shifting(monkeypatch):
    """faopd_envs.make_mppi on Ant-goal (ctrl = action), each candidate set read off mujoco.rollout as it is played:
    K = `samples` sequences of H = `horizon` steps, the first the warm plan itself, the others that plan plus noise
    of std `sigma`, piecewise linear over the horizon with `knots` (per-step noise without); λ = `temperature` huge
    weights them evenly (the action is their mean's first step), λ tiny picks one; the next plan starts from the
    last one shifted by a step."""
    played, real = [], rollout.rollout
    monkeypatch.setattr(rollout, "rollout", lambda model, data, state, ctrl, *a, **k: (
        played.append(ctrl.copy()), real(model, data, state, ctrl, *a, **k))[1])
    env = gym.make("faopd_envs:AntGoal-v0")
    env.reset(seed=0)
    substeps = env.unwrapped.frame_skip

    def plan_twice(**kwargs):
        played.clear()
        act, reset = faopd_envs.make_mppi(**kwargs)(env)
        reset()
        first = act(None)
        act(None)
        return first, [c[:, ::substeps] for c in played]  # (K, H, nu): one action per env step

    first, (candidates, after) = plan_twice(samples=6, horizon=4, sigma=0.1, temperature=1e9, knots=0)
    assert candidates.shape == (6, 4, env.action_space.shape[0]) and played[0].shape[1] == 4 * substeps
    assert np.all(candidates[0] == 0.0)  # the warm plan of a reset planner: zeros
    assert 0.08 < candidates[1:].std() < 0.12 and np.abs(np.diff(candidates[1:], 2, axis=1)).max() > 0.01
    mean_plan = candidates.mean(0)  # even weights
    np.testing.assert_allclose(first, mean_plan[0], atol=1e-6)
    np.testing.assert_allclose(after[0], np.concatenate([mean_plan[1:], mean_plan[-1:]]), atol=1e-6)

    _, (candidates, _) = plan_twice(samples=5, horizon=5, sigma=0.3, temperature=1e9, knots=2)
    assert candidates.shape[0] == 5 and 0.2 < candidates[1:].std() < 0.4
    np.testing.assert_allclose(np.diff(candidates[1:], 2, axis=1), 0.0, atol=1e-9)  # a line from knot to knot

    first, (candidates, _) = plan_twice(samples=6, horizon=4, sigma=0.1, temperature=1e-9, knots=0)
    assert np.abs(candidates[:, 0] - first).max(1).min() < 1e-9  # the lowest-cost candidate's first action
    assert np.abs(candidates[:, 0].mean(0) - first).max() > 1e-3
    env.close()


def test_the_mppi_flags_build_the_planner(monkeypatch):
    """collect_experts.py hands --mppi-samples, --mppi-horizon, --mppi-sigma, --mppi-temperature, --mppi-knots and
    --seed to the planner (stopped there: what each does is the test above)."""
    built = []

    class Built(Exception):
        pass

    def recording(*args):
        built.append(args)
        raise Built

    monkeypatch.setattr(faopd_envs, "make_mppi", recording)
    monkeypatch.setattr("sys.argv", ["collect_experts.py", "--env-id", "faopd_envs:AntGoal-v0", "--mppi-samples", "7",
                                     "--mppi-horizon", "5", "--mppi-sigma", "0.2", "--mppi-temperature", "0.3",
                                     "--mppi-knots", "3", "--seed", "9"])
    monkeypatch.setattr(sys, "excepthook", sys.excepthook)  # the script sets its own hook and handlers: undone after
    handlers = {signum: signal.getsignal(signum) for signum in (signal.SIGTERM, signal.SIGINT)}
    try:
        with pytest.raises(Built):
            runpy.run_path(os.path.join(ROOT, "collect_experts.py"), run_name="__main__")
    finally:
        for signum, handler in handlers.items():
            signal.signal(signum, handler)
    assert built == [(7, 5, 0.2, 0.3, 3, 9)]
