"""Faults: a run killed at any moment finishes on --resume with nothing lost and nothing repeated; checkpoints
that do not belong to the run are refused in one line; two processes never write one run; divergence stops
with the last finite checkpoint. The shared sections make this true of every script; FA-OPD is exercised."""

import builtins
import csv
import errno
import fcntl
import glob
import json
import os
import random
import re
import shutil
import signal
import subprocess
import sys
import time
import types

import numpy as np
import pytest
import torch

import faopd_ppo
import ppo
from conftest import (FAST, ROOT, TINY, last_line, optimiser_settings, run_dirs, run_script, run_script_sections,
                      write_random_demos)

FAST_TEACHER = FAST["faopd_ppo.py"]
MAZE_DEMO = os.path.join(ROOT, "demos", "faopd_envs_Maze2d-v0.npz")
# Maze2d: a random policy's evaluation episodes last 400 steps, a window wide enough to kill a run inside one.
MAZE = ["--env-id", "faopd_envs:Maze2d-v0", "--demo-path", MAZE_DEMO, *TINY, *FAST_TEACHER,
        "--eval-episodes", "4", "--eval-every", "256"]


def kill_when(proc, cwd, ready, timeout=240):
    """SIGKILL `proc` (no handler runs) as soon as `ready(checkpoint state, run folder)` holds; returns the folder."""
    deadline, seen = time.time() + timeout, None
    while time.time() < deadline and proc.poll() is None:
        folders = run_dirs(cwd) if os.path.isdir(os.path.join(cwd, "runs")) else []
        path = os.path.join(folders[0], "checkpoint.pt") if folders else None
        if path and os.path.exists(path) and os.path.getmtime(path) != seen:
            seen = os.path.getmtime(path)
            try:
                state = torch.load(path, weights_only=False)
            except Exception:  # replaced while being read: look again
                continue
            if ready(state, folders[0]):
                proc.send_signal(signal.SIGKILL)
                proc.wait()
                return folders[0]
        time.sleep(0.01)
    pytest.fail(f"the run ended (or timed out) before the moment to kill it: {proc.communicate()}")


def eval_rows(folder):
    return list(csv.DictReader(open(os.path.join(folder, "eval.csv"))))


def without_wall_clock(rows):
    return [{k: v for k, v in row.items() if k != "wall_s"} for row in rows]


def test_killed_during_the_final_evaluation_resumes_to_the_uninterrupted_result(tmp_path):
    """The final evaluation (mean action, then sampled) needs the restored weights, normaliser and random
    state to match the uninterrupted run's; eval.csv has the same rows, none repeated."""
    args = [*MAZE, "--total-timesteps", "512"]
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    whole = run_script("faopd_ppo.py", *args, cwd=tmp_path / "a")
    assert whole.returncode == 0, whole.stderr
    (whole_dir,) = run_dirs(tmp_path / "a")

    proc = run_script("faopd_ppo.py", *args, cwd=tmp_path / "b", background=True)
    folder = kill_when(proc, tmp_path / "b", lambda state, _: state["iteration"] == 4)  # the last one
    assert not os.path.exists(os.path.join(folder, "final.json"))
    resumed = run_script("faopd_ppo.py", *args, "--resume", os.path.join(folder, "checkpoint.pt"), cwd=tmp_path / "b")
    assert resumed.returncode == 0, resumed.stderr
    assert f"resumed {os.path.basename(folder)} at step 512" in resumed.stdout

    a = json.load(open(os.path.join(whole_dir, "final.json")))
    b = json.load(open(os.path.join(folder, "final.json")))
    for key in ("return_mean", "success_rate", "sampled_return_mean", "sampled_length_mean", "global_step"):
        assert a[key] == b[key], key
    assert without_wall_clock(eval_rows(folder)) == without_wall_clock(eval_rows(whole_dir))
    # Maze2d's returns are 0 at this budget: compare what the two runs end with, every state the checkpoint holds
    # (the student's and the teacher's weights and optimisers, the normalisers, the random state).
    whole_end = torch.load(os.path.join(whole_dir, "checkpoint.pt"), weights_only=False)
    resumed_end = torch.load(os.path.join(folder, "checkpoint.pt"), weights_only=False)
    for key in sorted(set(whole_end) - {"wall_s", "sps", "sha256", "run_name", "args"}):
        assert same(whole_end[key], resumed_end[key]), key
    assert [int(r["global_step"]) for r in eval_rows(folder)] == [256, 512]
    # Resumed once more, finished: nothing is redone (the final row was appended a second time before).
    again = run_script("faopd_ppo.py", "--resume", os.path.join(folder, "checkpoint.pt"), cwd=tmp_path / "b")
    assert again.returncode == 0 and f"{folder} is finished (final.json); nothing to do" in again.stdout, again.stderr
    assert without_wall_clock(eval_rows(folder)) == without_wall_clock(eval_rows(whole_dir))
    # --save-model asked of a run that finished without it: said, not silently nothing.
    again = run_script("faopd_ppo.py", "--resume", os.path.join(folder, "checkpoint.pt"), "--save-model",
                       cwd=tmp_path / "b")
    assert again.returncode != 0 and "Traceback" not in again.stderr
    assert last_line(again.stderr).startswith(f"error: {folder} finished without --save-model, so --save-model on "
                                              "--resume writes nothing")


def test_killed_mid_run_resumes_in_its_own_folder_from_anywhere(tmp_path, hopper_demo):
    """Killed early in a run of eight iterations: while another process holds the run, --resume is refused;
    resumed from another directory with no flag but --resume, the run finishes in its own folder with every evaluation once, the
    optimiser's step count of an uninterrupted run, a best model saved after the checkpoint kept, and its
    wall-clock carried on."""
    args = ["--env-id", "Hopper-v5", "--demo-path", hopper_demo, *TINY, *FAST_TEACHER, "--eval-every", "512",
            "--total-timesteps", "1024"]
    folder = kill_when(run_script("faopd_ppo.py", *args, cwd=tmp_path, background=True), tmp_path, lambda state, _: state["iteration"] >= 1)
    killed = torch.load(os.path.join(folder, "checkpoint.pt"), weights_only=False)
    assert 1 <= killed["iteration"] < 4 and killed["eval_rows"] == 0 and killed["best_eval_score"] == -float("inf")

    with open(os.path.join(folder, "run.lock")) as held:  # as a live process of this run holds it
        fcntl.flock(held, fcntl.LOCK_EX | fcntl.LOCK_NB)
        second = run_script("faopd_ppo.py", *args, "--resume", os.path.join(folder, "checkpoint.pt"), cwd=tmp_path)
    assert second.returncode != 0 and "Traceback" not in second.stderr
    assert last_line(second.stderr).startswith(f"error: another process is writing {folder}")

    # What a kill just after the evaluation at step 512 leaves, before its checkpoint: that evaluation's row
    # and a best model, both newer than the checkpoint. The row is redone; the model only replaced by a better.
    with open(os.path.join(folder, "eval.csv"), "a") as f:
        f.write("512,-12345.0,0,0,1,0,0,0,1,2,1.0\n")
    torch.save({"score": 1e9}, os.path.join(folder, "best.cleanrl_model"))
    # The wall-clock the run had spent before the kill goes on from there: here a day, checksummed as the script does.
    killed["wall_s"] = 86400.0
    del killed["sha256"]
    killed["sha256"] = faopd_ppo.state_digest(killed).hexdigest()
    torch.save(killed, os.path.join(folder, "checkpoint.pt"))

    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    # `--resume` alone: the flags the run was started with come from its checkpoint (Hopper, TINY's sizes, ...).
    resumed = run_script("faopd_ppo.py", "--resume", os.path.join(folder, "checkpoint.pt"), cwd=elsewhere)
    assert resumed.returncode == 0, resumed.stderr
    assert not (elsewhere / "runs").exists() and run_dirs(tmp_path) == [folder]
    rows = eval_rows(folder)
    assert [int(r["global_step"]) for r in rows] == [512, 1024]
    assert all(float(r["return_mean"]) != -12345.0 for r in rows)
    final_state = torch.load(os.path.join(folder, "checkpoint.pt"), weights_only=False)
    adam_steps = {int(s["step"]) for s in final_state["optimizer"]["state"].values()}
    assert adam_steps == {8 * 2 * 1}  # iterations × minibatches × epochs: the optimiser went on, not afresh
    assert torch.load(os.path.join(folder, "best.cleanrl_model"), weights_only=False)["score"] == 1e9
    final = json.load(open(os.path.join(folder, "final.json")))
    assert 86400 < final["wall_s"] < 86400 + 600 and all(float(r["wall_s"]) > 86400 for r in rows)


LEARNED_REWARD = ["--demo-path", MAZE_DEMO]


@pytest.mark.parametrize("script,extra", [
    ("ppo.py", []), ("gail_ppo.py", [*LEARNED_REWARD, *FAST["gail_ppo.py"]]),
    ("drail_ppo.py", [*LEARNED_REWARD, *FAST["drail_ppo.py"]])], ids=["ppo", "gail", "drail"])
def test_each_ppo_script_restores_what_it_holds_itself(tmp_path, script, extra):
    """What each script restores outside the shared sections (its student, optimiser, discriminator, return
    normaliser; FA-OPD: the tests above; fm_ppo.py: tests/test_fm_ppo.py; fpo.py's teacher: tests/test_fpo.py)."""
    check_a_killed_run_resumes_as_if_uninterrupted(tmp_path, script, extra)


def check_a_killed_run_resumes_as_if_uninterrupted(tmp_path, script, extra):
    """Killed in its final evaluation, a run finishes bit-exactly as the uninterrupted run did: the same weights,
    optimiser, random state and evaluation rows. Killed mid-run (where resume is not bit-exact: the envs start new
    episodes), its optimiser goes on: Adam's step count is the uninterrupted run's."""
    # 6 iterations of 2 × 10 Adam steps (its ε not the default's, its learning rate annealed to a sixth); a return
    # normaliser
    args = ["--env-id", "faopd_envs:Maze2d-v0", *extra, "--num-envs", "2", "--num-steps", "64", "--num-minibatches",
            "2", "--update-epochs", "10", "--hidden-size", "64", "--eval-episodes", "4", "--eval-every", "512",
            "--total-timesteps", "768", "--reward-norm", "--adam-eps", "1e-7", "--learning-rate", "6e-4"]
    (tmp_path / "whole").mkdir()
    whole = run_script(script, *args, cwd=tmp_path / "whole")
    assert whole.returncode == 0, whole.stderr
    (whole_dir,) = run_dirs(tmp_path / "whole")
    assert optimiser_settings(whole_dir) == {1e-7}
    assert min(abs(lr - 6e-4 / 6) for lr in optimiser_settings(whole_dir, setting="lr")) < 1e-12  # the last iteration's
    a = torch.load(os.path.join(whole_dir, "checkpoint.pt"), weights_only=False)
    for case, ready in (("final", lambda state, _: state["iteration"] == 6 and not state["finished"]),
                        ("mid", lambda state, _: 2 <= state["iteration"] < 5)):
        (tmp_path / case).mkdir()
        folder = kill_when(run_script(script, *args, cwd=tmp_path / case, background=True), tmp_path / case, ready)
        resumed = run_script(script, "--resume", os.path.join(folder, "checkpoint.pt"), cwd=tmp_path / case)
        assert resumed.returncode == 0, resumed.stderr
        b = torch.load(os.path.join(folder, "checkpoint.pt"), weights_only=False)
        assert {int(s["step"]) for s in b["optimizer"]["state"].values()} == {6 * 2 * 10}, case
        if case == "final":  # every state the checkpoint holds, the discriminator's and the normalisers' too
            timing = {"wall_s", "sps", "sha256", "run_name", "args"}
            for key in sorted(set(a) - timing):
                assert same(a[key], b[key]), key
            assert without_wall_clock(eval_rows(folder)) == without_wall_clock(eval_rows(whole_dir))


def same(x, y):
    """Equal, tensors and arrays by value, containers item by item."""
    if isinstance(x, torch.Tensor):
        return isinstance(y, torch.Tensor) and torch.equal(x, y)
    if isinstance(x, np.ndarray):
        return isinstance(y, np.ndarray) and np.array_equal(x, y)
    if isinstance(x, dict):
        return isinstance(y, dict) and x.keys() == y.keys() and all(same(x[k], y[k]) for k in x)
    if isinstance(x, (list, tuple)):
        return isinstance(y, (list, tuple)) and len(x) == len(y) and all(same(u, v) for u, v in zip(x, y))
    return x == y


def test_bc_killed_after_an_evaluation_resumes_with_every_row_and_refuses_a_damaged_eval_csv(tmp_path, hopper_demo):
    """BC checkpoints every 1000 gradient steps: that step's evaluation comes first, so the checkpoint counts its
    row (it did not: a kill before the next checkpoint lost the row for good). A resume whose eval.csv has fewer
    rows than its checkpoint counts, whose budget is already past, or whose demonstration file no longer holds
    the pairs it was trained on, is refused in one line."""
    demo = str(tmp_path / "demo.npz")
    shutil.copy(hopper_demo, demo)
    args = ["--env-id", "Hopper-v5", "--demo-path", demo, "--num-gradient-steps", "6000", "--eval-every",
            "1000", "--eval-episodes", "1", "--batch-size", "32"]
    folder = kill_when(run_script("bc_flow.py", *args, cwd=tmp_path, background=True), tmp_path,
                       lambda state, _: 1000 <= state["global_step"] < 5000)
    step = torch.load(os.path.join(folder, "checkpoint.pt"), weights_only=False)["global_step"]
    checkpoint, csv_path = os.path.join(folder, "checkpoint.pt"), os.path.join(folder, "eval.csv")
    whole = open(csv_path).read()
    assert [int(r["global_step"]) for r in eval_rows(folder)][:step // 1000] == list(range(1000, step + 1, 1000))

    open(csv_path, "w").write(whole.splitlines(keepends=True)[0])  # the header alone
    damaged = run_script("bc_flow.py", "--resume", checkpoint, cwd=tmp_path)
    assert damaged.returncode != 0 and "Traceback" not in damaged.stderr, damaged.stderr
    assert last_line(damaged.stderr).startswith(f"error: {csv_path} holds fewer rows than the checkpoint counts")
    open(csv_path, "w").write(whole)
    past = run_script("bc_flow.py", "--resume", checkpoint, "--num-gradient-steps", "500", cwd=tmp_path)
    assert past.returncode != 0 and "Traceback" not in past.stderr, past.stderr
    assert last_line(past.stderr).startswith(f"error: --resume {checkpoint!r} is at step {step:,}, past the budget")
    write_random_demos(demo, "Hopper-v5", num_episodes=3, seed=1)  # the same file name, other pairs
    other = run_script("bc_flow.py", "--resume", checkpoint, cwd=tmp_path)
    assert other.returncode != 0 and "Traceback" not in other.stderr, other.stderr
    assert last_line(other.stderr).startswith(f"error: {demo!r} is not the data the run of --resume was trained on")
    shutil.copy(hopper_demo, demo)

    resumed = run_script("bc_flow.py", "--resume", checkpoint, cwd=tmp_path)
    assert resumed.returncode == 0, resumed.stderr
    assert [int(r["global_step"]) for r in eval_rows(folder)] == [1000, 2000, 3000, 4000, 5000, 6000]


def test_the_default_demonstrations_are_found_from_any_directory(tmp_path):
    """demos/{env}.npz beside the script, not in the working directory: a run (or a resume, or a runner's
    --workdir) started elsewhere finds it."""
    proc = run_script("gail_ppo.py", *TINY, *FAST["gail_ppo.py"], "--total-timesteps", "128", "--eval-every", "0",
                      cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert f"from {os.path.join(ROOT, 'demos', 'Hopper-v5.npz')}" in proc.stdout


def test_a_checkpoint_that_is_not_this_runs_is_refused_in_one_line(tmp_path):
    args = [*MAZE, "--total-timesteps", "128", "--eval-every", "0"]
    assert run_script("faopd_ppo.py", *args, cwd=tmp_path).returncode == 0
    (folder,) = run_dirs(tmp_path)
    checkpoint = os.path.join(folder, "checkpoint.pt")

    def refusal(*extra):
        proc = run_script("faopd_ppo.py", *args, *extra, cwd=tmp_path)
        assert proc.returncode != 0 and "Traceback" not in proc.stderr, proc.stderr
        return last_line(proc.stderr)

    assert "was made with --hidden-size 256, not 64" in refusal("--resume", checkpoint, "--hidden-size", "64")
    assert "was made with --beta 2.0, not 0.5" in refusal("--resume", checkpoint, "--beta", "0.5")
    assert "is not a file" in refusal("--resume", str(tmp_path / "missing.pt"))
    missing = refusal("--resume", os.path.join(folder, "faopd_ppo.cleanrl_model"))  # not written: no --save-model
    assert "is not a file; pass the checkpoint.pt" in missing, missing  # not "stopped before its first"
    # With no periodic evaluation the final one is the run's best: a model, which is not a checkpoint.
    final = json.load(open(os.path.join(folder, "final.json")))
    best = torch.load(os.path.join(folder, "best.cleanrl_model"), weights_only=False)
    assert best["score"] == final["return_mean"] + 1e6 * final["success_rate"] and best["global_step"] == 128
    assert "is not a checkpoint of this code" in refusal("--resume", os.path.join(folder, "best.cleanrl_model"))
    state = torch.load(checkpoint, weights_only=False)
    torch.save(dict(state, script="gail_ppo.py"), tmp_path / "other.pt")
    assert "is corrupted" in refusal("--resume", str(tmp_path / "other.pt"))  # edited: its checksum is stale
    raw = bytearray(open(checkpoint, "rb").read())
    position = raw.find(b"data/0") + 4096  # inside the first tensor's bytes
    raw[position] ^= 0xFF
    (tmp_path / "flipped.pt").write_bytes(bytes(raw))
    assert "is corrupted" in refusal("--resume", str(tmp_path / "flipped.pt"))
    (tmp_path / "text.pt").write_text("not a checkpoint")
    assert "is not a checkpoint of this code" in refusal("--resume", str(tmp_path / "text.pt"))
    assert run_dirs(tmp_path) == [folder]  # none of them wrote anything


def test_a_checkpoint_of_another_script_is_refused(tmp_path, hopper_demo):
    common = ["--env-id", "Hopper-v5", "--demo-path", hopper_demo, *TINY, "--total-timesteps", "128",
              "--eval-every", "0"]
    assert run_script("gail_ppo.py", *common, cwd=tmp_path).returncode == 0
    (folder,) = run_dirs(tmp_path)
    proc = run_script("faopd_ppo.py", *common, *FAST_TEACHER, "--resume", os.path.join(folder, "checkpoint.pt"),
                      cwd=tmp_path)
    assert proc.returncode != 0 and "Traceback" not in proc.stderr, proc.stderr
    assert "was written by gail_ppo.py, not faopd_ppo.py" in last_line(proc.stderr)


def test_a_simulator_that_blows_up_stops_the_run_with_its_last_finite_checkpoint(tmp_path, fake_env_demos):
    """Observations turn NaN in the third iteration: the run stops in one line (not a traceback from
    torch.distributions) and keeps the checkpoint of the second, finite and trained."""
    demo = fake_env_demos("fake_envs:NanAfter-v0")
    proc = run_script("faopd_ppo.py", "--env-id", "fake_envs:NanAfter-v0", "--demo-path", demo, *TINY, *FAST_TEACHER,
                      "--total-timesteps", "1024", "--eval-every", "0", "--no-norm-init-from-demos", cwd=tmp_path)
    assert proc.returncode != 0 and "Traceback" not in proc.stderr, proc.stderr
    message = last_line(proc.stderr)
    assert message.startswith("error: teacher loss is nan at step 384") and "--resume" in message
    (folder,) = run_dirs(tmp_path)
    state = torch.load(os.path.join(folder, "checkpoint.pt"), weights_only=False)
    assert state["iteration"] == 2 and state["optimizer"]["state"]  # trained: not the untrained checkpoint 0
    assert all(torch.isfinite(v).all() for v in state["agent"].values())


@pytest.mark.parametrize("script,finished", [("ppo.py", True), ("bc_flow.py", True), ("ppo.py", False)])
def test_a_signal_as_a_run_exits_ends_it_without_a_traceback(tmp_path, script, finished, hopper_demo):
    """Once a run is done its handler is gone: SIGTERM as the interpreter exits (here in an atexit callback that
    waits) ends the process, where the handler's SystemExit was printed by atexit as a traceback (found by
    benchmark/kill_sweep.py); the PPO scripts' section, and the BC scripts'. The same as a run exits on an error
    after its flags are checked (an --init-model that is no file): the startup handler is gone as Python exits."""
    args = [*TINY[:8], "--total-timesteps", "128"] if script == "ppo.py" else [
        "--demo-path", hopper_demo, "--num-gradient-steps", "10", "--eval-episodes", "1"]
    args += [] if finished else ["--init-model", "nope.pt"]
    code = ("import atexit, runpy, sys, time; atexit.register(lambda: (open('exiting', 'w').close(), time.sleep(60))); "
            f"sys.argv = {[script, *args]!r}; runpy.run_path({os.path.join(ROOT, script)!r}, run_name='__main__')")
    proc = subprocess.Popen([sys.executable, "-c", code], cwd=tmp_path, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, env=dict(os.environ, MUJOCO_GL="egl"))
    deadline = time.time() + 240
    while not (tmp_path / "exiting").exists() and proc.poll() is None and time.time() < deadline:
        time.sleep(0.1)
    proc.send_signal(signal.SIGTERM)
    output = proc.communicate(timeout=30)[0]
    assert "Traceback" not in output and proc.returncode == -signal.SIGTERM, output
    if finished:
        (folder,) = run_dirs(tmp_path)
        assert os.path.exists(os.path.join(folder, "final.json"))
    else:
        assert last_line(output).startswith("error: --init-model 'nope.pt' is not a model")
        assert not (tmp_path / "runs").exists()


def test_a_kill_while_resume_rewrites_eval_csv_loses_no_row(tmp_path):
    """--resume drops the rows written after the checkpoint by writing eval.csv again: cut short there (half the
    text, then Ctrl-C), the file keeps every row it had, and the next --resume drops them as it should."""
    run_dir = tmp_path / "runs" / "Hopper-v5__ppo__1__1"
    run_dir.mkdir(parents=True)
    rows = "global_step,return_mean\n2048,1.0\n4096,2.0\n6144,3.0\n"  # the last row came after the checkpoint
    (run_dir / "eval.csv").write_text(rows)
    args = types.SimpleNamespace(track=False, resume=str(run_dir / "checkpoint.pt"), save_model=False,
                                 total_timesteps=8192, num_iterations=4, batch_size=2048)
    resume_state = {"run_name": run_dir.name, "finished": False, "global_step": 4096, "args": vars(args),
                    "eval_rows": 2, "wall_s": 0.0}

    class CutShort:
        def __init__(self, file):
            self.file = file

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            self.file.close()

        def writelines(self, lines):
            self.file.write("".join(lines)[:10])
            raise KeyboardInterrupt

    def cut_short_open(path, mode="r", *more, **kw):
        file = builtins.open(path, mode, *more, **kw)
        return CutShort(file) if "w" in mode and os.path.basename(path).startswith("eval.csv") else file

    def logging(**names):
        return run_script_sections("ppo.py", ppo, "logging", "logging", args=args, resume_state=resume_state, **names)

    with pytest.raises(KeyboardInterrupt):
        logging(open=cut_short_open)
    assert (run_dir / "eval.csv").read_text() == rows
    logging()["writer"].close()
    assert (run_dir / "eval.csv").read_text() == "global_step,return_mean\n2048,1.0\n4096,2.0\n"


def test_an_output_that_cannot_show_unicode_gets_a_question_mark_and_one_its_reader_closes_stops_the_run_in_one_line(
        tmp_path):
    """`PYTHONIOENCODING=ascii python ppo.py … | head -1`: the progress line's "≈" becomes "?" (an ASCII or latin-1
    terminal: a UnicodeEncodeError traceback before); once head has its line and leaves, the next print meets a
    closed pipe and the run stops there, as a pipeline's writer does, with one line on stderr (a BrokenPipeError
    traceback before); its checkpoint finishes the run on --resume. (check-flags, which sets both up, is a shared
    section: ppo.py's stands for all.)"""
    proc = subprocess.Popen([sys.executable, os.path.join(ROOT, "ppo.py"), "--env-id", "Hopper-v5", *TINY,
                             "--total-timesteps", "1024", "--eval-every", "256"], cwd=tmp_path,
                            env=dict(os.environ, MUJOCO_GL="egl", PYTHONIOENCODING="ascii"), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    first = proc.stdout.readline()
    proc.stdout.close()
    said = proc.stderr.read()
    assert proc.wait(timeout=120) == 1
    assert re.fullmatch(r"step 128 of 1,024, .*, \? [0-9.]+ min left\n", first), first
    assert said.strip().splitlines() == [
        "error: the program reading this output closed it (e.g. `| head`), so the run stopped; redirect the output to "
        "a file to watch it (a run: --resume its checkpoint.pt, the last good one is kept)"]
    (run,) = run_dirs(tmp_path)
    assert not os.path.exists(os.path.join(run, "final.json"))
    resumed = run_script("ppo.py", "--resume", os.path.join(run, "checkpoint.pt"), cwd=tmp_path)
    assert resumed.returncode == 0 and os.path.exists(os.path.join(run, "final.json")), resumed.stderr


def test_an_interrupt_while_a_run_starts_or_a_planner_collects_says_what_to_do_in_one_line(tmp_path,
                                                                                          fake_env_demos):
    """Ctrl-C before a run's first checkpoint (here while ppo.py makes its envs: the check-flags section's handler,
    shared by every script), and during a planner's collection: one line each, not a KeyboardInterrupt traceback
    (nor, cut short in env construction, a misleading "cannot make env … MuJoCo is not installed"); the planner's
    finished episodes stay in their progress file, which the same command reuses."""
    marker = tmp_path / "constructing"
    proc = subprocess.Popen([sys.executable, os.path.join(ROOT, "ppo.py"), "--env-id", "fake_envs:SlowStart-v0",
                             *TINY, "--env-kwargs", json.dumps({"marker": str(marker)})], cwd=tmp_path,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    while not marker.exists():
        assert proc.poll() is None, proc.stderr.read()
        time.sleep(0.1)
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 1 and err.strip().splitlines() == [
        "interrupted while starting (a checkpoint it resumes is untouched): run the command again"], err

    proc = subprocess.Popen([sys.executable, "-u", os.path.join(ROOT, "collect_experts.py"), "--env-id",
                             "faopd_envs:Maze2d-v0", "--eval-episodes", "200", "--num-demo-episodes", "1"],
                            cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    while not proc.stdout.readline().startswith("expert evaluation: 10/200 episodes"):
        assert proc.poll() is None, proc.stderr.read()
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 1 and "Traceback" not in err and last_line(err) == (
        "interrupted; run the same command again (a planner's finished episodes are kept in runs/experts/ and "
        "reused)"), err  # (after gymnasium-robotics' import-time warning)
    (progress,) = glob.glob(str(tmp_path / "runs" / "experts" / "faopd_envs_Maze2d-v0__maze-planner__1__*_eval.npz"))
    with np.load(progress, allow_pickle=True) as saved:
        assert 10 <= len(saved["episodes"]) < 200


def test_a_full_disk_keeps_the_last_checkpoint_leaves_no_partial_file_and_says_so_in_one_line(tmp_path, capsys):
    """torch.save cut short by a full disk (its own RuntimeError, as a real one raised on a 2 MB tmpfs): the
    `checkpointing` section removes the half-written checkpoint.pt.tmp and keeps checkpoint.pt; the scripts' error
    hook turns that error, and an OSError of a full disk (eval.csv, final.json), into one line. The sections are
    word-for-word the same in every script (test_shared_sections): ppo.py's stand for all."""
    (tmp_path / "checkpoint.pt").write_bytes(b"the last good one")
    (tmp_path / "eval.csv").write_text("global_step\n")
    full = RuntimeError("[enforce fail at inline_container.cc:672] . unexpected pos 1415680 vs 1415568")

    def save_on_a_full_disk(state, path):
        open(path, "wb").write(b"half a checkpo")
        raise full

    agent = ppo.Agent(3, 1, 8)
    ns = run_script_sections(
        "ppo.py", ppo, "checkpointing", "checkpointing", run_dir=str(tmp_path), eval_csv=str(tmp_path / "eval.csv"),
        run_name="r", global_step=0, agent=agent, optimizer=torch.optim.Adam(agent.parameters()),
        args=types.SimpleNamespace(), previous_wall_s=0.0, start_time=time.time(), random=random,
        extra_checkpoint_state=dict, torch=types.SimpleNamespace(save=save_on_a_full_disk, cuda=torch.cuda,
                                                                   get_rng_state=torch.get_rng_state),
        signal=types.SimpleNamespace(signal=lambda *a: None, SIGTERM=None, SIGINT=None, SIG_IGN=None))
    with pytest.raises(RuntimeError):
        ns["save_checkpoint"](1)
    assert sorted(os.listdir(tmp_path)) == ["checkpoint.pt", "eval.csv"]
    assert (tmp_path / "checkpoint.pt").read_bytes() == b"the last good one"
    for error, named in ((full, "a file"), (OSError(errno.ENOSPC, "No space left on device", "runs/r/eval.csv"),
                                            "runs/r/eval.csv")):
        ppo.exit_on_exhausted_resources(type(error), error, None)
        lines = capsys.readouterr().err.strip().splitlines()
        assert lines == [f"error: no space left to write {named} (the disk or quota is full); free some, then rerun "
                         "(a run: --resume its checkpoint.pt, the last good one is kept)"]
    ppo.exit_on_exhausted_resources(ValueError, ValueError("a bug"), None)  # anything else: Python's own report
    assert "ValueError: a bug" in capsys.readouterr().err
