"""Kill each script's run at random moments and resume it until it finishes; check what must survive.

    python benchmark/kill_sweep.py [--kills 4] [--seed 0] [script ...]

For each of benchmark/identity.py's commands (every script at its fast settings, and the FA-OPD and AIRL variants),
a short run on Hopper-v5 (16 iterations, an evaluation every 4; BC: 3,000 gradient steps, one every 500, a
checkpoint every 1,000) runs once uninterrupted, then again, killed up to K times (SIGKILL, SIGTERM and SIGINT,
Ctrl-C's, in turn), each at a moment drawn uniformly from 5 to 95 % of the uninterrupted run's duration (fewer if
it finishes first), and each time resumed with `--resume <checkpoint>` alone (or started afresh where no checkpoint was
written yet, as benchmark/run.py does). Then: the run finished in its own folder (final.json, a finished
checkpoint); eval.csv holds the uninterrupted run's evaluation steps, once each, in order; the best model's score is
at least the best row's (a row dropped on resume may have been better); no process printed a traceback; no
temporary file is left; and eval.csv equals the uninterrupted run's (wall-clock aside) where resume is bit-exact:
in the BC scripts, which step no env to train, and in the others when no kill landed mid-training (README
"Outputs": the envs' mid-episode states are not saved). One line per command; exit status 1 if
any check fails.
"""

import argparse
import csv
import glob
import json
import os
import random
import signal
import subprocess
import sys
import tempfile
import time

import torch

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from identity import COMMANDS, REPO  # noqa: E402 (each script's fast settings, as the identity check runs them)

DEMO = os.path.join(REPO, "demos", "Hopper-v5.npz")
# identity's commands, run longer so that the kills land mid-training (a repeated flag: the last one counts)
LONGER = {"ppo": "--total-timesteps 2048 --eval-every 512 --num-threads 1",
          "bc": "--num-gradient-steps 3000 --eval-every 500 --num-threads 1"}
RUNS = {name: f"{flags} {LONGER['bc' if name.startswith('bc_') else 'ppo']}".split()
        for name, flags in COMMANDS.items()}
SCRIPTS = sorted({name.split()[0] for name in RUNS}, key=[name.split()[0] for name in RUNS].index)
NO_DEMO = {"ppo.py"}  # the plain PPO takes no demonstrations


def start(name, cwd, resume=None):
    script, *variant = name.split()
    args = ["--resume", resume] if resume else [*variant, "--env-id", "Hopper-v5", *RUNS[name]] + (
        [] if script in NO_DEMO else ["--demo-path", DEMO])
    env = dict(os.environ, MUJOCO_GL="egl", PYTHONUNBUFFERED="1")
    return subprocess.Popen([sys.executable, os.path.join(REPO, script), *args], cwd=cwd, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def run_dir(cwd):
    found = glob.glob(os.path.join(cwd, "runs", "*"))
    return found[0] if len(found) == 1 else None


def rows(folder):
    with open(os.path.join(folder, "eval.csv")) as f:
        return list(csv.DictReader(f))


def unclocked(table):
    return [{k: v for k, v in r.items() if k != "wall_s"} for r in table]


def sweep(name, kills, rng):
    with tempfile.TemporaryDirectory() as tmp:
        ref_cwd, cwd = os.path.join(tmp, "ref"), os.path.join(tmp, "killed")
        os.makedirs(ref_cwd)
        os.makedirs(cwd)
        began = time.time()
        ref = start(name, ref_cwd)
        out = ref.communicate()[0]
        duration = time.time() - began
        if ref.returncode != 0:
            return False, f"the uninterrupted run failed: {out.strip().splitlines()[-1:]}"
        ref_rows = rows(run_dir(ref_cwd))

        outputs, kills_at = [], []  # (moment, where the kill landed)
        proc = start(name, cwd)
        for k in range(kills):
            moment = rng.uniform(0.05, 0.95) * duration
            try:
                outputs.append(proc.communicate(timeout=moment)[0])
                break  # it finished first
            except subprocess.TimeoutExpired:
                proc.send_signal((signal.SIGKILL, signal.SIGTERM, signal.SIGINT)[k % 3])  # SIGINT: Ctrl-C
                outputs.append(proc.communicate()[0])
            folder = run_dir(cwd)
            checkpoint = folder and os.path.join(folder, "checkpoint.pt")
            if checkpoint and os.path.exists(checkpoint):
                state = torch.load(checkpoint, weights_only=False)
                budget = state["args"].get("num_gradient_steps") or state["args"]["total_timesteps"]
                landed = ("after training" if state["global_step"] >= budget else
                          "before the first iteration" if state["iteration"] == 0 else "mid-training")
                proc = start(name, cwd, resume=checkpoint)
            else:  # killed before its first checkpoint: nothing to resume, so afresh (its folder goes)
                landed = "before the first checkpoint"
                if folder:
                    subprocess.run(["rm", "-rf", folder], check=True)
                proc = start(name, cwd)
            kills_at.append(f"{moment:.1f} s ({landed})")
        else:
            outputs.append(proc.communicate()[0])
        # The resumed run is the uninterrupted one: no kill landed mid-training, or the script steps no env to train
        same_history = name.startswith("bc_") or not any("mid-training" in k for k in kills_at)

        folder, problems = run_dir(cwd), []
        if proc.returncode != 0:
            problems.append(f"the last resume ended with {proc.returncode}: {outputs[-1].strip().splitlines()[-1:]}")
        if any("Traceback" in o for o in outputs):
            problems.append("a traceback: " + next(o for o in outputs if "Traceback" in o).strip()[-300:])
        if folder is None or not os.path.exists(os.path.join(folder, "final.json")):
            problems.append("no final.json")
        else:
            state = torch.load(os.path.join(folder, "checkpoint.pt"), weights_only=False)
            if not state["finished"]:
                problems.append("the checkpoint is not marked finished")
            got = rows(folder)
            if [r["global_step"] for r in got] != [r["global_step"] for r in ref_rows]:
                problems.append(f"eval.csv steps {[r['global_step'] for r in got]} against "
                                f"{[r['global_step'] for r in ref_rows]}")
            best_path = os.path.join(folder, "best.cleanrl_model")
            if os.path.exists(best_path):  # the PPO scripts keep one
                best = torch.load(best_path, weights_only=False)["score"]
                top = max(float(r["return_mean"]) + float(r["success_rate"]) * 1e6 for r in got)
                if best < top - 1e-3:
                    problems.append(f"best.cleanrl_model's score {best:.4f} is below the best row's {top:.4f}")
            if same_history and unclocked(got) != unclocked(ref_rows):
                problems.append(f"resumed where resume is bit-exact, yet eval.csv {unclocked(got)} differs "
                                f"from the uninterrupted {unclocked(ref_rows)}")
            leftovers = [p for p in glob.glob(os.path.join(cwd, "**", "*"), recursive=True) if p.endswith(".tmp")]
            if leftovers:
                problems.append(f"temporary files left: {leftovers}")
        summary = f"killed at {', '.join(kills_at)} of a {duration:.0f} s run"
        return not problems, summary + ("" if not problems else "; " + "; ".join(problems))


def main(argv):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scripts", nargs="*", help=f"of {' '.join(SCRIPTS)} (default: all)")
    parser.add_argument("--kills", type=int, default=4, help="kills per script (≥ 1)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the kill moments")
    args = parser.parse_args(argv)
    if args.kills < 1:
        parser.error(f"--kills is {args.kills}; it must be ≥ 1")
    unknown = sorted(set(args.scripts) - set(SCRIPTS))
    if unknown:
        parser.error(f"{unknown[0]!r} is not one of {' '.join(SCRIPTS)}")
    names = [name for name in RUNS if not args.scripts or name.split()[0] in args.scripts]
    rng, failed = random.Random(args.seed), 0
    for name in names:
        ok, summary = sweep(name, args.kills, rng)
        failed += not ok
        print(f"{'OK    ' if ok else 'FAILED'} {name}: {summary}", flush=True)
    print(f"{failed} of {len(names)} failed")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
