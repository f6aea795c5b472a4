"""Same seed, same numbers: run every script on a short, fixed budget at another git revision and at this
checkout, and compare their eval.csv rows (every column but the wall-clock). A plumbing change must leave them
equal; a change of method or default shows up here as a difference.

    python benchmark/identity.py 98ada77            # that revision against the working tree
    python benchmark/identity.py 98ada77 --only bc_flow.py

Each script runs from a temporary folder (its runs/ lands there) with the checkout's own demos; the other
revision is checked out with `git worktree` and removed afterwards.
"""

import argparse
import csv
import glob
import os
import subprocess
import sys
import tempfile

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PPO = "--num-envs 2 --num-steps 64 --num-minibatches 2 --update-epochs 2 --total-timesteps 512 --eval-every 256 " \
      "--eval-episodes 2"
TEACHER = "--num-samples 8 --disc-updates 4"  # explicit: the default changed on evidence
BC = "--num-gradient-steps 2000 --eval-every 1000 --eval-episodes 2"
COMMANDS = {
    "ppo.py": PPO,
    "faopd_ppo.py --ad-states student": f"{PPO} {TEACHER} --fm-num-steps 5",  # the paper's AD states
    "faopd_ppo.py --ad-states teacher": f"{PPO} {TEACHER} --ad-teacher-draw rollout --ad-teacher-steps 10 "
                                        "--ad-teacher-samples 64",  # explicit: the default since the AD pilots
    "gail_ppo.py": f"{PPO} --disc-epochs 1",
    "gail_ppo.py --variant airl": f"{PPO} --disc-epochs 1",
    "drail_ppo.py": f"{PPO} --disc-epochs 1 --num-samples 1",
    "fpo.py": f"{PPO} --reward fa-opd --num-samples 8 --disc-updates 4",  # no action distillation: no K
    "fm_ppo.py": f"{PPO} --reward fa-opd --beta 2 {TEACHER} --fm-num-steps 5",  # FM-PPO + AD: K reaches the targets
    "bc_flow.py": BC,
    "bc_diffusion.py": BC,
}


def eval_rows(root, script_and_variant, flags, demo):
    script, *variant = script_and_variant.split()
    with tempfile.TemporaryDirectory() as cwd:
        demo_flag = [] if script == "ppo.py" else ["--demo-path", demo]  # the plain PPO takes no demonstrations
        command = [sys.executable, os.path.join(root, script), *variant, "--env-id", "Hopper-v5", "--seed", "1",
                   *demo_flag, *flags.split()]
        proc = subprocess.run(command, cwd=cwd, capture_output=True, text=True)
        if proc.returncode != 0:  # the last line that says something (tyro's errors end in a box's border)
            said = [line for line in proc.stderr.splitlines() if any(c.isalnum() for c in line)]
            return f"failed: {said[-1].strip(' │') if said else proc.returncode}"
        (path,) = glob.glob(os.path.join(cwd, "runs", "*", "eval.csv"))
        return [{k: v for k, v in row.items() if k != "wall_s"} for row in csv.DictReader(open(path))]


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("revision", help="the git revision to compare this checkout against")
    parser.add_argument("--only", nargs="*", help="scripts (as in COMMANDS) to run; default: all")
    args = parser.parse_args(argv)
    unknown = set(args.only or []) - set(COMMANDS)
    if unknown:
        sys.exit(f"error: --only {sorted(unknown)} are not among {sorted(COMMANDS)}")
    demo = os.path.join(REPO, "demos", "Hopper-v5.npz")
    with tempfile.TemporaryDirectory() as tmp:
        old = os.path.join(tmp, "old")
        proc = subprocess.run(["git", "-C", REPO, "worktree", "add", "--detach", old, args.revision],
                              capture_output=True, text=True)
        if proc.returncode != 0:
            sys.exit(f"error: cannot check out {args.revision!r}: {proc.stderr.strip()}")
        try:
            print(f"| script (Hopper-v5, seed 1) | eval.csv rows | {args.revision} vs this checkout |")
            print("|---|---|---|")
            for name, flags in COMMANDS.items():
                if args.only and name not in args.only:
                    continue
                before, after = eval_rows(old, name, flags, demo), eval_rows(REPO, name, flags, demo)
                same = isinstance(before, list) and before == after
                rows = len(after) if isinstance(after, list) else after
                verdict = ("identical" if same else f"both {before}" if before == after  # a command neither takes
                           else f"DIFFER: {before} vs {after}")
                print(f"| `{name} {flags}` | {rows} | {verdict} |", flush=True)
        finally:
            subprocess.run(["git", "-C", REPO, "worktree", "remove", "--force", old], capture_output=True)


if __name__ == "__main__":
    main()
