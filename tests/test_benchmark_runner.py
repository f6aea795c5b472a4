"""benchmark/run.py and benchmark/report.py: grid expansion, resume after a killed run, the Ray backend on a
real local cluster, and the report on synthetic logs with known means."""

import fcntl
import glob
import json
import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import time
import types
import warnings

import numpy as np
import pytest

from conftest import ROOT, TINY, run_dirs, run_script

sys.path.insert(0, os.path.join(ROOT, "benchmark"))
import grid as grid_module  # noqa: E402 (tests below name their grids `grid`)
import report  # noqa: E402
import run as runner  # noqa: E402

TINY_FLAGS = " ".join(TINY)


def write_grid(path, study, algorithms, tasks, seeds, overrides=None, common=""):
    path.write_text(f"STUDY = {study!r}\nSEEDS = {seeds!r}\nTASKS = {tasks!r}\nALGORITHMS = {algorithms!r}\n"
                    f"OVERRIDES = {overrides or {'': ''}!r}\nCOMMON = {common!r}\nOFFLINE_COMMON = '--eval-every 0'\n")
    return str(path)


def test_grid_expansion(tmp_path):
    grid = runner.load_grid(write_grid(
        tmp_path / "g.py", "exp",
        {"a": "faopd_ppo.py --beta 1", "bc": "bc_flow.py", "once": {"command": "gail_ppo.py --x {seed}", "seeds": [1]}},
        {"Hop-v5": {"steps": 1000, "gradient_steps": 50}, "Walk-v5": {"steps": 2000, "skip": ["bc"]}},
        [1, 2], {"": "", "_b0": "--beta 0"}, common="--eval-every 7"))
    runs = runner.expand(grid)
    # a: 2 tasks × 2 overrides × 2 seeds; bc: 1 task (skipped on Walk) × 2 × 2; once: 2 tasks × 2 × 1 seed
    assert len(runs) == 8 + 4 + 4
    ids = {r.run_id for r in runs}
    assert "Hop-v5__a_b0__seed2" in ids and "Walk-v5__bc__seed1" not in ids and "Hop-v5__once__seed2" not in ids
    by_id = {r.run_id: r for r in runs}
    a = by_id["Walk-v5__a_b0__seed2"]
    assert a.argv == ["python", "faopd_ppo.py", "--beta", "1", "--env-id", "Walk-v5", "--total-timesteps", "2000",
                      "--eval-every", "7", "--beta", "0", "--exp-name", "exp-a_b0", "--seed", "2"]
    bc = by_id["Hop-v5__bc__seed1"].argv
    assert bc[bc.index("--num-gradient-steps") + 1] == "50" and "--total-timesteps" not in bc
    assert bc[bc.index("--eval-every") + 1] == "0"            # OFFLINE_COMMON, not COMMON
    assert "1" == by_id["Hop-v5__once__seed1"].argv[3]        # {seed} substituted
    assert a.run_glob == os.path.join("runs", "Walk-v5__exp-a_b0__2__*")
    # Every shipped grid expands, without duplicate runs.
    for name in os.listdir(os.path.join(ROOT, "benchmark", "grids")):
        if name.endswith(".py"):
            assert runner.expand(runner.load_grid(os.path.join(ROOT, "benchmark", "grids", name)))


def test_bad_grid_errors(tmp_path):
    with pytest.raises(SystemExit, match="no grid 'nope'; use one of"):
        runner.load_grid("nope")
    (tmp_path / "bad.py").write_text("STUDY = 'x'\n")
    with pytest.raises(SystemExit, match="defines no ALGORITHMS"):
        runner.load_grid(str(tmp_path / "bad.py"))
    (tmp_path / "broken.py").write_text("STUDY = 'x'\nALGORITHMS = {\n")  # was a SyntaxError traceback
    with pytest.raises(SystemExit, match=r"error: grid .*broken.py cannot be read \(SyntaxError, line 2"):
        runner.load_grid(str(tmp_path / "broken.py"))
    dup = write_grid(tmp_path / "dup.py", "d", {"a": "faopd_ppo.py"}, {"H": {}}, [1], {"": "", "x": ""})
    dup_grid = runner.load_grid(dup)
    dup_grid.ALGORITHMS["ax"] = "faopd_ppo.py"  # a + "x" and ax + "" are the same run
    with pytest.raises(SystemExit, match="duplicate runs"):
        runner.expand(dup_grid)
    with pytest.raises(SystemExit, match=r"--only '\(' is not a regular expression"):
        runner.main([dup, "--only", "(", "--dry-run", "--workdir", str(tmp_path)])
    with pytest.raises(SystemExit, match="--workers is 0; it must be ≥ 1"):
        runner.main([dup, "--workers", "0", "--dry-run", "--workdir", str(tmp_path)])
    with pytest.raises(SystemExit, match="--only 'zzz' matches none of grid d's runs"):  # was an empty report
        runner.main([dup, "--only", "zzz", "--dry-run", "--workdir", str(tmp_path)])
    with pytest.raises(SystemExit, match="--ray-address has no effect without --backend ray"):
        runner.main([dup, "--ray-address", "1.2.3.4:6379", "--dry-run", "--workdir", str(tmp_path)])
    with pytest.raises(SystemExit, match="--update-readme has no effect with --no-report"):
        runner.main([dup, "--no-report", "--update-readme", "--dry-run", "--workdir", str(tmp_path)])
    for body, message in (("SEEDS = 1", "SEEDS must be a list of ints"),  # were tracebacks
                          ("TASKS = ['Hopper-v5']", "TASKS must be a dict"),
                          ("STUDY = '../g4'", "must be a plain name"),  # results would land outside results/
                          ("OVERRIDES = {'_b': '--seed 5'}", "OVERRIDES['_b'] sets --seed"),  # was outvoted
                          ("ALGORITHMS = {'a': \"ppo.py --env-kwargs '{x\"}", "cannot be split")):
        grid_file = tmp_path / "typed.py"
        grid_file.write_text("STUDY = 'x'\nALGORITHMS = {'a': 'ppo.py'}\nTASKS = {'H': {}}\nSEEDS = [1]\n" + body + "\n")
        with pytest.raises(SystemExit, match=re.escape(message)):
            runner.expand(runner.load_grid(str(grid_file)))


def run_runner(grid_path, workdir, *extra, timeout=400):
    return subprocess.run([sys.executable, os.path.join(ROOT, "benchmark", "run.py"), grid_path,
                           "--workdir", str(workdir), *extra], capture_output=True, text=True, timeout=timeout)


def start_a_runner_with_one_run(tmp_path, hopper_demo, study, steps):
    """A runner (its own process group) of a one-run FA-OPD grid, once the run's first checkpoint is written:
    (the runner's process, the grid's path, the run, its folder)."""
    flags = (f"{TINY_FLAGS} --demo-path {hopper_demo} --ad-teacher-samples 64 --ad-teacher-steps 2 --num-samples 4 "
             "--disc-updates 1 --eval-every 0")
    grid = write_grid(tmp_path / "g.py", study, {"fa-opd": f"faopd_ppo.py {flags}"}, {"Hopper-v5": {"steps": steps}},
                      [1])
    proc = subprocess.Popen([sys.executable, os.path.join(ROOT, "benchmark", "run.py"), grid, "--workdir",
                             str(tmp_path), "--no-report"], start_new_session=True,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    (run,) = runner.expand(runner.load_grid(grid))
    deadline = time.time() + 120
    while time.time() < deadline and runner.run_state(run, str(tmp_path))[0] != "interrupted":
        time.sleep(0.2)
    return proc, grid, run, runner.run_state(run, str(tmp_path))[1]


def test_resume_after_killed_run(tmp_path, hopper_demo):
    """Kill the runner while its run is in flight; the next invocation resumes it from its checkpoint (not from
    scratch), finishes it, and a third invocation finds nothing to do."""
    proc, grid, run, folder = start_a_runner_with_one_run(tmp_path, hopper_demo, "resume", 128 * 40)
    time.sleep(2.0)
    os.killpg(proc.pid, signal.SIGKILL)  # the hardest interruption: no handler runs
    proc.wait()
    assert runner.run_state(run, str(tmp_path)) == ("interrupted", folder)

    second = run_runner(grid, tmp_path, "--no-report")
    assert second.returncode == 0, second.stdout + second.stderr
    assert "1 to resume" in second.stdout
    log = open(tmp_path / runner.log_rel_of(run)).read()
    assert f"--resume {os.path.relpath(folder, tmp_path)}/checkpoint.pt" in log
    resumed_at = int(log.split("resumed ")[1].split(" at step ")[1].split()[0])
    assert 0 < resumed_at < 128 * 40  # continued from where it was killed, not from scratch
    assert runner.run_state(run, str(tmp_path)) == ("finished", folder)  # the same run folder, continued
    final = json.load(open(os.path.join(folder, "final.json")))
    assert final["global_step"] == 128 * 40

    third = run_runner(grid, tmp_path, "--dry-run")
    assert "1 finished" in third.stdout and "# finished: python faopd_ppo.py" in third.stdout


def test_a_killed_runner_takes_its_runs_with_it(tmp_path, hopper_demo):
    """SIGKILL to the runner alone (no handler runs in it): its run gets SIGTERM, checkpoints, exits, and leaves
    its folder to the next invocation instead of going on as an orphan."""
    proc, grid, run, folder = start_a_runner_with_one_run(tmp_path, hopper_demo, "orphan", 128 * 400)
    # A second runner of the same grid meanwhile leaves the run to the first (it failed it on the folder lock, or
    # started a run not yet begun afresh in a second folder).
    second = run_runner(grid, tmp_path, "--no-report")
    assert second.returncode == 0 and "Hopper-v5__fa-opd__seed1: skipped: another runner is running it" in \
        second.stdout, second.stdout + second.stderr
    assert len(glob.glob(os.path.join(tmp_path, run.run_glob))) == 1
    proc.kill()  # the runner only, not its process group
    proc.wait()
    with open(os.path.join(folder, "run.lock")) as lock:  # the run holds it while it lives
        deadline = time.time() + 30
        while True:
            try:
                fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
                break
            except OSError:
                assert time.time() < deadline, "the run went on after its runner was killed"
                time.sleep(0.2)
    log = open(tmp_path / runner.log_rel_of(run)).read()
    assert "interrupted; the last good checkpoint is kept" in log and "Traceback" not in log
    assert not os.path.exists(os.path.join(folder, "final.json"))


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def start_ray_head(tmp_path, port):
    """A throw-away head node with token authentication on (Ray's default since 2.61), its token generated
    into a file of this test's own; `ray start --block` in a new session, so that stopping it signals this
    cluster's processes alone (`ray stop` would stop every Ray cluster on the machine)."""
    import secrets

    token_path = tmp_path / "ray_auth_token"
    token_path.write_text(secrets.token_hex(32))
    env = dict(os.environ, RAY_USAGE_STATS_ENABLED="0", RAY_AUTH_MODE="token", RAY_AUTH_TOKEN_PATH=str(token_path))
    env.pop("RAY_AUTH_TOKEN", None)  # it would take precedence over the file
    temp_dir = f"/tmp/ray_test_{port}"  # Ray's socket paths must stay short
    log_path = tmp_path / "ray_head.log"
    ray_bin = os.path.join(os.path.dirname(sys.executable), "ray")
    head = subprocess.Popen([ray_bin, "start", "--head", "--block", "--port", str(port), "--num-cpus", "2",
                             "--include-dashboard", "false", "--dashboard-port", str(free_port()),
                             "--ray-client-server-port", str(free_port()), "--temp-dir", temp_dir,
                             "--disable-usage-stats"],
                            stdout=open(log_path, "w"), stderr=subprocess.STDOUT, env=env, start_new_session=True)
    deadline = time.time() + 180
    while "Ray runtime started" not in log_path.read_text():
        assert head.poll() is None and time.time() < deadline, "ray start failed:\n" + log_path.read_text()
        time.sleep(0.5)
    return head, env, temp_dir


def stop_ray_head(head, temp_dir):
    """SIGTERM to the head's process group (its GCS, raylet, agents), SIGKILL after a grace period; the
    workers, started in sessions of their own, leave when their raylet is gone."""
    for sig, grace in ((signal.SIGTERM, 60), (signal.SIGKILL, 30)):
        try:
            os.killpg(head.pid, sig)
            head.wait(timeout=grace)
            break
        except ProcessLookupError:
            break
        except subprocess.TimeoutExpired:
            continue
    shutil.rmtree(temp_dir, ignore_errors=True)


def test_ray_backend_on_a_local_cluster(tmp_path, hopper_demo):
    """Start a real Ray head node with token authentication, submit a two-run grid to it with --backend ray,
    and read the report; without the token the runner stops with a one-line error."""
    pytest.importorskip("ray")
    port = free_port()
    head, env, temp_dir = start_ray_head(tmp_path, port)
    try:
        flags = f"{TINY_FLAGS} --demo-path {hopper_demo} --eval-every 0"
        grid = write_grid(tmp_path / "g.py", "raytest", {"gail": f"gail_ppo.py --variant gail {flags}"},
                          {"Hopper-v5": {"steps": 256}}, [1, 2])
        runner_cmd = [sys.executable, os.path.join(ROOT, "benchmark", "run.py"), grid, "--workdir", str(tmp_path),
                      "--backend", "ray", "--ray-address", f"127.0.0.1:{port}"]
        no_token = {k: v for k, v in env.items() if k != "RAY_AUTH_TOKEN_PATH"}
        no_token["HOME"] = str(tmp_path)  # nor a ~/.ray/auth_token
        refused = subprocess.run(runner_cmd, capture_output=True, text=True, env=no_token, timeout=120)
        assert refused.returncode != 0 and "Traceback" not in refused.stderr
        assert "needs its authentication token" in refused.stderr.strip().splitlines()[-1]

        done = subprocess.run(runner_cmd, capture_output=True, text=True, env=env, timeout=300)
        assert done.returncode == 0, done.stdout + done.stderr
        assert done.stdout.count(": ok") == 2 and " on " in done.stdout  # each run reports the node it ran on
        table = open(tmp_path / "benchmark" / "results" / "raytest" / "table.md").read()
        assert "| gail | " in table and "(2 seeds, 256 env steps)" in table
    finally:
        stop_ray_head(head, temp_dir)
    assert head.poll() is not None  # the head we started is gone; no other Ray process was signalled


def fake_run(workdir, run, final_score, curve, metric="return_mean", extra=None):
    folder = os.path.join(workdir, "runs", f"{run.task}__{run.exp_name}__{run.seed}__1")
    os.makedirs(folder)
    final = {"env_id": run.task, "exp_name": run.exp_name, "seed": run.seed, "global_step": curve[-1][0],
             "return_mean": 0.0, "success_rate": 0.0, "episodes": 10, "sps": 100, "wall_s": 120.0,
             **(extra or {})}
    final[metric] = final_score
    json.dump(final, open(os.path.join(folder, "final.json"), "w"))
    with open(os.path.join(folder, "eval.csv"), "w") as f:
        f.write("global_step,return_mean,return_std,success_rate,episodes,wall_s\n")
        for step, value in curve:
            ret, succ = (value, 0.0) if metric == "return_mean" else (0.0, value)
            f.write(f"{step},{ret},1.0,{succ},10,1.0\n")


def test_report_on_synthetic_logs(tmp_path):
    grid = runner.load_grid(write_grid(tmp_path / "g.py", "synthetic",
                                       {"fa-opd": "faopd_ppo.py", "gail": "gail_ppo.py", "fp": "bc_flow.py"},
                                       {"Hopper-v5": {"steps": 1000}, "faopd_envs:FetchPick-v0": {"steps": 1000}},
                                       [1, 2, 3]))
    runs = runner.expand(grid)
    scores = {("fa-opd", "Hopper-v5"): [1000.0, 2000.0, 3000.0], ("gail", "Hopper-v5"): [500.0, 500.0, 800.0],
              ("fa-opd", "faopd_envs:FetchPick-v0"): [0.5, 1.0, 1.0]}
    for run in runs:
        values = scores.get((run.algorithm, run.task))
        if values is None and run.algorithm != "fp":
            continue  # gail on FetchPick: not run — the table shows a dash
        if run.algorithm == "fp":
            if run.task == "Hopper-v5":
                fake_run(tmp_path, run, 1500.0, [(50, 1400.0), (100, 1500.0)], extra={"gradient_steps": 100})
            continue
        metric = "success_rate" if "Fetch" in run.task else "return_mean"
        v = values[run.seed - 1]
        fake_run(tmp_path, run, v, [(500, v / 2), (1000, v)], metric)
    refs = {"Hopper-v5": {"random": 0.0, "expert": 4000.0, "expert_from": "x", "random_episodes": 10},
            "faopd_envs:FetchPick-v0": {"random": 0.0, "expert": 1.0, "expert_from": "y", "random_episodes": 10}}
    out = tmp_path / "benchmark" / "results" / "synthetic"
    out.mkdir(parents=True)
    json.dump(refs, open(out / "reference_scores.json", "w"))
    text = report.write_report(grid, runs, str(tmp_path))
    table = open(out / "table.md").read()
    assert "| fa-opd | 2000.0 ± 816.5 (3 seeds, 1,000 env steps) | 3358.9 | 0.833 ± 0.236 (3 seeds, 1,000 env steps) " \
           "| 0.998 |" in table
    assert "| gail | 600.0 ± 141.4 (3 seeds, 1,000 env steps) | 2921.7 | – | 0.280 |" in table
    assert "| fp | 1500.0 ± 0.0 (3 seeds, 100 gradient steps) | 1950.4 |" in table
    assert "Hopper (paper, 25M steps)" in table and "Fetch-pick (paper, 10M steps)" in table
    assert "Hopper-v5 (ours, 0.004 % of the paper's env steps)" in table  # 1,000 of 25M
    normalized = open(out / "normalized.md").read()
    # fa-opd normalised: Hopper 0.25, 0.5, 0.75; Fetch 0.5, 1, 1 → IQM of the six = mean of middle 3 of
    # sorted (0.25, 0.5, 0.5, 0.75, 1, 1) at indices 1..4 = (0.5 + 0.5 + 0.75 + 1) / 4 = 0.6875
    assert "| fa-opd | 0.50 ± 0.20 | 0.83 ± 0.24 | 0.69 [" in normalized
    assert report.iqm([1, 2, 3, 4, 100, -100, 2, 3]) == pytest.approx(np.mean([2, 2, 3, 3]))
    # fa-opd's Hopper runs (1000, 2000, 3000) against gail's (500, 500, 800): above in all 9 pairs; gail has no
    # Fetch-pick runs, so one task counts. fp (1500 × 3): above in 6 of 9 pairs on Hopper.
    improvement = open(out / "improvement.md").read()
    assert "| gail | 1.00 [1.00, 1.00] | 1 |" in improvement and "| fp | 0.67 [" in improvement
    x, y = {"a": np.array([1.0, 2.0]), "b": np.array([5.0])}, {"a": np.array([2.0, 0.0]), "b": np.array([4.0, 6.0])}
    brute = np.mean([np.mean([1.0 if p > q else 0.5 if p == q else 0.0 for p in x[t] for q in y[t]]) for t in x])
    assert report.probability_of_improvement(x, y) == pytest.approx(brute) == pytest.approx((0.625 + 0.5) / 2)
    point, lo, hi = report.stratified_bootstrap_iqm({"a": np.array([0.2, 0.4, 0.6, 0.8])})
    assert lo <= point <= hi and 0.2 <= lo and hi <= 0.8
    # Runs (0, 1) resampled: (0, 0), (0, 1), (1, 0), (1, 1) with IQM 0, 0.5, 0.5, 1, so the 2.5 and 97.5 % points
    # are 0 and 1. Within tasks only: (0, 0, 0, 0) and (1, 1, 1, 1) give IQM 0.5 whatever the draw (a bootstrap
    # that pooled the tasks' runs would not).
    assert report.stratified_bootstrap_iqm({"a": np.array([0.0, 1.0])}) == (0.5, 0.0, 1.0)
    assert report.stratified_bootstrap_iqm({"a": np.zeros(4), "b": np.ones(4)}) == (0.5, 0.5, 0.5)
    assert "Hopper-v5__gail__seed3 | 1,000 env steps | 800.0 | – | – | 800.0 (1,000) | – | – | 2.0 min |" in open(out / "runs.md").read()
    # Ranks on Hopper: fa-opd (mean 2000) 1, fp (1500) 2, gail (600) 3; the paper's among the three: FA-OPD 3358.9,
    # GAIL 2921.7, FP 1950.4. The best's mean resampled from (1000, 2000, 3000) is 1000 or 3000 with chance 1/27 each
    # (> 2.5 %): its interval is [1000, 3000], which fp's 1500 reaches and gail's 600 does not. Fetch-pick has
    # fa-opd alone: nothing to rank.
    ranking = open(out / "ranking.md").read()
    assert "| Hopper-v5 | fa-opd 2000.0 [1000.0, 3000.0] | fa-opd, fp | fa-opd | 1 (1) | 3 (2) | 2 (3) |" in ranking
    assert "| best or within the best's interval | | | | 1 of 1 tasks | 0 of 1 tasks | 1 of 1 tasks |" in ranking
    assert "FetchPick" not in ranking.split("\n\n")[0]
    assert report.competition_ranks({"a": 1.0, "b": 1.0, "c": 0.0, "d": 2.0}) == {"a": 2, "b": 2, "c": 4, "d": 1}
    for name in ("curves_Hopper-v5.png", "curves_faopd_envs_FetchPick-v0.png"):
        assert os.path.getsize(out / name) > 10_000
    assert "Made by `python benchmark/run.py synthetic`" in text
    # Rebuilding from the committed copies alone (raw runs deleted) gives the same table.
    shutil.rmtree(tmp_path / "runs")
    report.write_report(grid, runs, str(tmp_path))
    assert open(out / "table.md").read() == table
    # A truncated compact log: one line naming its folder (was a JSONDecodeError traceback), nothing rewritten.
    (out / "runs" / "Hopper-v5__gail__seed2" / "final.json").write_text('{"return_mean": 5')
    with pytest.raises(SystemExit, match=r"error: the compact logs in .*Hopper-v5__gail__seed2 are unreadable"):
        report.write_report(grid, runs, str(tmp_path))
    assert open(out / "table.md").read() == table
    # A score that is not a number (was numpy's TypeError in the table's mean).
    (out / "runs" / "Hopper-v5__gail__seed2" / "final.json").write_text('{"return_mean": "abc", "success_rate": 0}')
    with pytest.raises(SystemExit, match=r"Hopper-v5__gail__seed2 are unreadable \(ValueError: final.json's "
                                         r"return_mean is 'abc', not a number"):
        report.write_report(grid, runs, str(tmp_path))


def test_readme_block_replacement(tmp_path):
    readme = tmp_path / "README.md"
    readme.write_text("top\n<!-- report:s begin -->\nold\n<!-- report:s end -->\nbottom\n")
    report.replace_readme_block("s", "new table", str(readme))
    assert readme.read_text() == "top\n<!-- report:s begin -->\nnew table\n<!-- report:s end -->\nbottom\n"
    with pytest.raises(SystemExit, match="no '<!-- report:t begin -->'"):
        report.replace_readme_block("t", "x", str(readme))


def test_a_kill_while_the_report_writes_leaves_the_readme_and_logs_whole(tmp_path, monkeypatch):
    """Every file the report writes goes to a temporary name first: a write cut short (half the text, then Ctrl-C)
    leaves the README as it was and no temporary file beside it."""
    readme = tmp_path / "README.md"
    readme.write_text("top\n<!-- report:s begin -->\nold\n<!-- report:s end -->\nbottom\n")
    before = readme.read_text()

    class HalfThenInterrupt:
        def __init__(self, path, mode):
            self.file = open(path, mode)

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            self.file.close()

        def write(self, data):
            self.file.write(data[: len(data) // 2])
            raise KeyboardInterrupt

    monkeypatch.setattr(grid_module, "open", HalfThenInterrupt, raising=False)
    with pytest.raises(KeyboardInterrupt):
        report.replace_readme_block("s", "new table", str(readme))
    assert readme.read_text() == before and os.listdir(tmp_path) == ["README.md"]


def test_sps_ratio_against_the_plain_ppo():
    common = {"task": "Hopper-v5", "wall_s": 60.0, "return_mean": 1.0, "success_rate": 0.0, "global_step": 10}
    records = [dict(common, run_id="ppo", algorithm="ppo-true-reward", sps_median=2000.0),
               dict(common, run_id="faopd", algorithm="fa-opd", sps_median=1200.0, sampled_return_mean=0.5,
                    length_mean=123.0),
               dict(common, run_id="bc", algorithm="fp", sps_median=float("nan"), gradient_steps=5)]
    table = report.runs_table(records)
    assert "| ppo | 10 env steps | 1.0 | – | – | – | 2000 | 1.00 |" in table
    assert "| faopd | 10 env steps | 1.0 | 0.5 | 123 | – | 1200 | 0.60 |" in table  # the sampled policy beside it
    assert "| bc | 5 gradient steps | 1.0 | – | – | – | – | – |" in table


def test_report_does_not_import_the_runner_and_dry_run_survives_a_closed_pipe(tmp_path):
    code = "import sys; sys.path.insert(0, 'benchmark'); import report; print('run' in sys.modules)"
    proc = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True)
    assert proc.returncode == 0 and proc.stdout.strip() == "False", proc.stderr
    grid = write_grid(tmp_path / "big.py", "big", {"fa-opd": "faopd_ppo.py"}, {"Hopper-v5": {}}, list(range(2000)))
    proc = subprocess.run(f"{sys.executable} benchmark/run.py {grid} --workdir {tmp_path} --dry-run | head -1",
                          shell=True, cwd=ROOT, capture_output=True, text=True)  # ≈ 200 kB: more than a pipe holds
    assert proc.stdout.startswith("grid big:") and proc.stderr == "", proc.stderr


def test_predictability_tells_a_markov_expert_from_one_acting_on_hidden_state(tmp_path):
    """benchmark/predictability.py: actions that are a function of the observation score R² ≈ 1 on held-out
    trajectories; actions driven by a state the observation does not hold (here: independent noise) score ≈ 0."""
    import predictability

    rng = np.random.default_rng(0)
    obs = rng.normal(size=(2000, 4)).astype(np.float32)
    starts = np.zeros(2000, dtype=bool)
    starts[::50] = True  # 40 trajectories of 50 steps
    meta = np.array(json.dumps({"expert_algo": "test"}))
    np.savez(tmp_path / "markov.npz", observations=obs, actions=np.tanh(obs[:, :2] - 0.5 * obs[:, 2:]),
             episode_starts=starts, metadata=meta)
    np.savez(tmp_path / "hidden.npz", observations=obs, actions=rng.uniform(-1, 1, (2000, 2)).astype(np.float32),
             episode_starts=starts, metadata=meta)
    assert predictability.held_out_r2(str(tmp_path / "markov.npz"), steps=1500)[3] > 0.9
    assert predictability.held_out_r2(str(tmp_path / "hidden.npz"), steps=1500)[3] < 0.1


def test_diagnostics_skips_folders_without_a_run(tmp_path, capsys):
    """A finished run (compact diagnostics), one killed before its final.json and an empty folder: the empty one
    is skipped with a note, not listed as a run; the unfinished one says so."""
    import diagnostics

    finished, killed, empty = (tmp_path / name for name in ("finished", "killed", "empty"))
    for folder in (finished, killed, empty):
        folder.mkdir()
    json.dump({"return_mean": 812.5, "return_std": 3.0}, open(finished / "final.json", "w"))
    json.dump({"approx_kl": 0.02}, open(finished / "diagnostics.json", "w"))
    json.dump({"approx_kl": 0.5}, open(killed / "diagnostics.json", "w"))
    diagnostics.main([str(tmp_path / "*")])
    out, err = capsys.readouterr()
    assert "| finished | 812.5 ± 3.0 |" in out and "| killed | not finished |" in out
    assert "empty" not in out and f"skipped {empty}: no run in it" in err
    with pytest.raises(SystemExit, match="none of the folders that match .* holds a run"):
        diagnostics.main([str(empty)])
    with pytest.raises(SystemExit, match="no run folder matches"):
        diagnostics.main([str(tmp_path / "nothing*")])
    garbage = tmp_path / "garbage"  # event files tensorboard cannot parse: warned about, not silently dashes
    garbage.mkdir()
    (garbage / "events.out.tfevents.1.host").write_bytes(b"not an event file" * 10)
    diagnostics.main([str(garbage)])
    out, err = capsys.readouterr()
    assert "| garbage | not finished |" in out and "its event files hold no readable scalars" in err


def test_report_reads_and_writes_under_its_workdir(tmp_path):
    """report.py --workdir: the report of a grid run with run.py --workdir goes there, not into the repository."""
    grid = write_grid(tmp_path / "wd.py", "wd_study", {"a": "ppo.py"}, {"Hopper-v5": {}}, [1])
    proc = subprocess.run([sys.executable, os.path.join(ROOT, "benchmark", "report.py"), grid, "--workdir",
                           str(tmp_path)], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert (tmp_path / "benchmark" / "results" / "wd_study").is_dir()
    assert not os.path.exists(os.path.join(ROOT, "benchmark", "results", "wd_study"))
    proc = subprocess.run([sys.executable, os.path.join(ROOT, "benchmark", "report.py"), grid, "--workdir",
                           str(tmp_path / "nope")], capture_output=True, text=True, timeout=120)
    assert proc.returncode != 0 and "error: --workdir" in proc.stderr and "is not a folder" in proc.stderr


def test_runs_committed_with_the_results_are_not_run_again(tmp_path):
    """runs/ does not travel between machines, the committed compact logs do: a run whose final.json is in
    benchmark/results/{study}/runs/{id}/ counts as finished; a finished folder under runs/ still comes first."""
    grid = write_grid(tmp_path / "c.py", "committed", {"a": "ppo.py --no-such-flag"}, {"Hopper-v5": {}}, [1, 2])
    runs = runner.expand(runner.load_grid(grid))
    for run in runs:
        copy = tmp_path / "benchmark" / "results" / "committed" / "runs" / run.run_id
        copy.mkdir(parents=True)
        (copy / "final.json").write_text("{}")
        assert runner.run_state(run, str(tmp_path)) == ("committed", str(copy))
    proc = run_runner(grid, tmp_path, "--no-report")  # were either run, its bad flag would fail it
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "2 runs, 2 finished (2 only in benchmark/results/committed/runs/), 0 to resume, 0 new" in proc.stdout
    assert not glob.glob(str(tmp_path / "runs" / "Hopper-v5__*"))
    os.remove(tmp_path / "benchmark" / "results" / "committed" / "runs" / runs[1].run_id / "final.json")
    proc = run_runner(grid, tmp_path, "--dry-run")
    assert "2 runs, 1 finished (1 only in" in proc.stdout and "1 new" in proc.stdout
    assert "# finished: python ppo.py --no-such-flag --env-id Hopper-v5 --exp-name committed-a --seed 1" in proc.stdout
    local = tmp_path / "runs" / "Hopper-v5__committed-a__1__1"
    local.mkdir(parents=True)
    (local / "final.json").write_text("{}")
    assert runner.run_state(runs[0], str(tmp_path)) == ("finished", str(local))


def test_sps_ratio_only_where_the_task_has_a_plain_ppo_run():
    """The runs table divides a run's SPS by its own task's plain-PPO median; a task without a plain-PPO run gets a
    dash (it was numpy's 'Mean of empty slice' warning and a NaN), and the footnote names each task's episodes."""
    def record(task, algorithm, seed, sps, episodes):
        return {"task": task, "algorithm": algorithm, "run_id": f"{task}__{algorithm}__seed{seed}", "sps_median": sps,
                "global_step": 1000, "return_mean": 1.0, "success_rate": 0.0, "wall_s": 60.0, "episodes": episodes}
    records = [record("Hopper-v5", "ppo-true-reward", 1, 1000.0, 10), record("Hopper-v5", "ppo-true-reward", 2, 3000.0, 10),
               record("Hopper-v5", "fa-opd", 1, 500.0, 10), record("faopd_envs:Maze2d-v0", "fa-opd", 1, 400.0, 50)]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        table = report.runs_table(records)
        main = report.main_table(records, types.SimpleNamespace(STUDY="s", TASKS={}, ALGORITHMS={}))
    rows = {line.split(" | ")[0][2:]: line.split(" | ") for line in table.splitlines() if "__seed" in line}
    assert rows["Hopper-v5__fa-opd__seed1"][7] == "0.25"  # 500 / median(1000, 3000)
    assert rows["faopd_envs:Maze2d-v0__fa-opd__seed1"][6:8] == ["400", "–"]
    assert "separate episodes, Hopper-v5 10; faopd_envs:Maze2d-v0 50 per run" in main


def test_the_fm_heads_have_the_papers_number_only_on_the_learned_reward():
    """fm_heads' table: the paper's policy-head comparison (Maze2d) was run on FA-OPD's learned reward, so its numbers
    stand beside the `_fa-opd` rows and not beside the true-reward ones, and the footnote says where they come from."""
    records = [{"task": "faopd_envs:Maze2d-v0", "algorithm": algorithm, "global_step": 1000, "success_rate": 0.5,
                "return_mean": 0.5, "episodes": 50, "seed": 1}
               for algorithm in ("fm-ppo_true-reward", "fm-ppo_fa-opd", "fm-ppo-ad_fa-opd", "fpo_fa-opd")]
    table = report.main_table(records, types.SimpleNamespace(STUDY="s", TASKS={}, ALGORITHMS={}))
    rows = {line.split(" | ")[0][2:]: line.split(" | ")[-1].rstrip(" |") for line in table.splitlines()
            if line.startswith("| f")}
    assert rows == {"fm-ppo_true-reward": "–", "fm-ppo_fa-opd": "0.125", "fm-ppo-ad_fa-opd": "0.161",
                    "fpo_fa-opd": "0.053"}
    assert "the flow-matching heads: its controlled policy-head comparison on Maze2d" in table


def assert_refused_in_one_line(tool, *args, cwd, said="error: "):
    """benchmark/`tool` with `args` from `cwd` fails, its last line of stderr holding `said`, with no traceback."""
    proc = run_script(os.path.join("benchmark", tool), *args, cwd=cwd, timeout=120)
    lines = [line for line in proc.stderr.strip().splitlines() if line.strip()]
    assert proc.returncode != 0 and said in lines[-1] and "Traceback" not in proc.stderr, (tool, args, proc.stderr)


@pytest.mark.parametrize("tool", ["action_noise.py", "ad_target_error.py", "normaliser_swap.py",
                                  "drail_reward_noise.py"])
def test_the_checkpoint_readers_refuse_what_is_no_checkpoint_in_one_line(tmp_path, tool):
    """A file that is not a checkpoint, a folder without one: a one-line error, no traceback."""
    (tmp_path / "notes.txt").write_text("not a checkpoint")
    (tmp_path / "empty_run").mkdir()
    for path in ("notes.txt", "empty_run"):
        assert_refused_in_one_line(tool, path, cwd=tmp_path)


@pytest.mark.parametrize("tool, args, said", [
    ("latency.py", ["--env-id", "Nope-v0"], "error: cannot make env 'Nope-v0'"),
    ("fm_timing.py", ["--env-id", "Nope-v0"], "error: cannot make env 'Nope-v0'"),
    ("ad_cost.py", ["--env-id", "CartPole-v1"], "has a Discrete action space"),
    ("latency.py", ["--batch", "0"], "error: --batch is 0; it must be ≥ 1"),
    ("ad_cost.py", ["--repeats", "0"], "error: --repeats is 0; it must be ≥ 1"),
    ("pilot_table.py", ["."], "it must hold commands.txt"),
    ("ant_expert_sac.py", ["--resume", "notes.txt"], "error: --resume 'notes.txt' is not a torch file"),
    ("ant_expert_selfimitation.py", ["--init-model", "nope.pt"], "error: --init-model 'nope.pt' is not a file"),
    ("value_clip_check.py", ["--bogus"], "error: unrecognized arguments: --bogus"),
    ("kill_sweep.py", ["--kills", "0"], "error: --kills is 0; it must be ≥ 1"),
    ("kill_sweep.py", ["ppo.py", "nope.py"], "error: 'nope.py' is not one of ppo.py faopd_ppo.py"),
])
def test_the_measuring_tools_refuse_bad_input_in_one_line(tmp_path, tool, args, said):
    """An unknown env or one without continuous actions, a count below 1, a missing or foreign file, a flag the tool
    does not have: one line that says so, no traceback, no run folder."""
    (tmp_path / "notes.txt").write_text("not a torch file")
    assert_refused_in_one_line(tool, *args, cwd=tmp_path, said=said)
    assert not (tmp_path / "runs").exists()


def test_the_checkpoint_readers_refuse_another_scripts_or_tasks_checkpoint_and_a_model_in_one_line(tmp_path):
    """Each tool reads the checkpoints of the scripts (and task) it measures: a ppo.py Hopper run's checkpoint.pt is
    another script's for the FA-OPD and DRAIL tools and another task's for the Maze2d one; its .cleanrl_model is
    no checkpoint at all."""
    proc = run_script("ppo.py", *TINY, "--total-timesteps", "128", "--eval-every", "0", "--save-model", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    (run,) = run_dirs(tmp_path)
    checkpoint, model = os.path.join(run, "checkpoint.pt"), os.path.join(run, "ppo.cleanrl_model")
    for tool, path, said in (("action_noise.py", checkpoint, "was written by ppo.py; pass a checkpoint of faopd_ppo.py"),
                             ("ad_target_error.py", checkpoint, "was written by ppo.py; pass a checkpoint of faopd_ppo.py"),
                             ("drail_reward_noise.py", checkpoint, "was written by ppo.py; pass a checkpoint of drail"),
                             ("maze_failures.py", checkpoint, "is a run on Hopper-v5; pass one on faopd_envs:Maze2d-v0"),
                             ("action_noise.py", model, "holds no sha256")):
        assert_refused_in_one_line(tool, path, cwd=tmp_path, said=said)
