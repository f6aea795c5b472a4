"""The training diagnostics of runs: medians of PPO's trust-region statistics, the policy's σ, the teacher's D
on expert and agent pairs, the reward's spread and how often its clip binds, beside the final evaluation
(mean action and sampled). A flat curve says nothing about why; this table does.

    python benchmark/diagnostics.py 'runs/Walker2d-v5__pilots_faopd-*'             # raw run folders
    python benchmark/diagnostics.py 'benchmark/results/pilots_faopd/runs/*'        # committed compact copies

A raw run folder is read from its tensorboard events; benchmark/report.py writes the same summary as
`diagnostics.json` beside each run's committed final.json, which this script reads where no events exist.
Each column is the median of that scalar over the run's logged iterations; σ is the mean per-dimension std of
the Gaussian student, exp(entropy / act_dim − ½ log(2πe)), at the median entropy and at the last iteration.
"""

import argparse
import glob
import json
import math
import os
import sys

import numpy as np

COLUMNS = {  # header: tensorboard tag
    "approx_kl": "losses/approx_kl",
    "clipfrac": "losses/clipfrac",
    "expl. var.": "losses/explained_variance",
    "D_expert": "teacher/D_expert",
    "D_agent": "teacher/D_agent",
    "f_expert": "teacher/critic_expert",  # WAIL's critic, whose level its loss does not fix
    "f_agent": "teacher/critic_agent",
    "reward mean": "teacher/reward_mean",
    "reward std": "teacher/reward_std",
    "clip binds": "teacher/logit_clip_fraction",
    "r_abs": "teacher/reward_absorbing",
    "AD loss": "losses/action_distillation",
    "actor grad": "losses/actor_grad_norm",  # FM-A2C: the actor's step on −Q
    "action clipped": "charts/action_clip_fraction",  # the flow heads: components outside the action bounds
    "ratio bounded": "losses/logratio_bounded_fraction",  # FM-PPO: transitions past the log-ratio's bound
    "teacher s/it": "teacher/seconds_per_iteration",
    "teacher bf16": "teacher/bfloat16",  # 1: the teacher computed in bfloat16 (--teacher-dtype auto: the CPU decides)
    "SPS": "charts/SPS",
}


def summarize(run_dir):
    """{header: median} over the run's tensorboard scalars, with σ (median, last); needs the event files."""
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    acc = EventAccumulator(run_dir, size_guidance={"scalars": 0})
    acc.Reload()
    tags = set(acc.Tags()["scalars"])
    out = {header: float(np.median([e.value for e in acc.Scalars(tag)])) for header, tag in COLUMNS.items()
           if tag in tags}
    checkpoint = os.path.join(run_dir, "checkpoint.pt")
    if "losses/entropy" in tags and os.path.exists(checkpoint):
        import torch

        act_dim = torch.load(checkpoint, weights_only=False)["agent"]["actor_logstd"].shape[1]
        entropy = [e.value for e in acc.Scalars("losses/entropy")]
        sigma = lambda h: math.exp(h / act_dim - 0.5 * math.log(2 * math.pi * math.e))  # noqa: E731
        out["σ median"], out["σ last"] = sigma(float(np.median(entropy))), sigma(entropy[-1])
    return out


def is_run(folder):
    """A folder a script wrote: its final.json, its event files, its checkpoint or its compact diagnostics."""
    return any(f in ("final.json", "checkpoint.pt", "diagnostics.json") or f.startswith("events")
               for f in os.listdir(folder))


def row(folder):
    final_path = os.path.join(folder, "final.json")
    try:
        final = json.load(open(final_path)) if os.path.exists(final_path) else {}
    except ValueError as e:  # a truncated or hand-edited file
        sys.exit(f"error: {final_path} is unreadable ({e}); restore it (`git checkout -- '{final_path}'`) or rerun the run")
    if any(f.startswith("events") for f in os.listdir(folder)):
        diag = summarize(folder)
        if not diag:  # tensorboard skips what it cannot parse: say so rather than print a row of dashes
            print(f"warning: {folder}: its event files hold no readable scalars (truncated or not tensorboard's); "
                  "its diagnostics are missing", file=sys.stderr)
    elif os.path.exists(os.path.join(folder, "diagnostics.json")):
        diag = json.load(open(os.path.join(folder, "diagnostics.json")))
    else:
        diag = {}
    fmt = lambda v: "–" if v is None else f"{v:.3g}"  # noqa: E731
    score = f"{final['return_mean']:.1f} ± {final['return_std']:.1f}" if "return_mean" in final else "not finished"
    sampled = f"{final['sampled_return_mean']:.1f}" if "sampled_return_mean" in final else "–"
    success = (f"{final['success_rate']:.2f} / {final['sampled_success_rate']:.2f}"
               if "sampled_success_rate" in final else "–")
    length = fmt(final.get("length_mean"))
    return (f"| {os.path.basename(folder)} | {score} | {sampled} | {success} | {length} | "
            f"{fmt(diag.get('σ median'))}, {fmt(diag.get('σ last'))} | "
            + " | ".join(fmt(diag.get(h)) for h in COLUMNS) + " |")


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("runs", nargs="+", help="run folders or globs")
    args = parser.parse_args(argv)
    matched = sorted({f for pattern in args.runs for f in glob.glob(pattern) if os.path.isdir(f)})
    folders = [f for f in matched if is_run(f)]
    for folder in sorted(set(matched) - set(folders)):
        print(f"skipped {folder}: no run in it (no final.json, event file or checkpoint)", file=sys.stderr)
    if not folders:
        raise SystemExit(f"error: {'none of the folders that match' if matched else 'no run folder matches'} "
                         f"{' '.join(args.runs)}{' holds a run' if matched else ''}")
    print("| run | final return (mean action) | sampled | success (mean / sampled) | episode length | σ (median, last) | "
          + " | ".join(COLUMNS) + " |")
    print("|---|---|---|---|---|---|" + "---|" * len(COLUMNS))
    for folder in folders:
        print(row(folder))


if __name__ == "__main__":
    main()
