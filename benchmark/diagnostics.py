"""The training diagnostics of runs, from their tensorboard logs: medians of PPO's trust-region statistics,
the policy's σ, the teacher's D on expert and agent pairs, the reward's spread and how often its clip binds,
beside the final evaluation (mean action and sampled). A flat curve says nothing about why; this table does.

    python benchmark/diagnostics.py 'runs/Walker2d-v5__pilots_faopd-*' > benchmark/results/pilots_faopd/diagnostics.md
    python benchmark/diagnostics.py 'runs/*pilots*' --from-step 250000    # medians over the second half only

Each row is one run folder; a column is the median of that scalar over the logged iterations (from
`--from-step` on). `σ` is exp(entropy / act_dim − ½ log(2πe)), the mean per-dimension std of the Gaussian.
"""

import argparse
import glob
import json
import math
import os

import numpy as np

COLUMNS = [  # (header, tensorboard tag)
    ("approx_kl", "losses/approx_kl"),
    ("clipfrac", "losses/clipfrac"),
    ("expl. var.", "losses/explained_variance"),
    ("D_expert", "teacher/D_expert"),
    ("D_agent", "teacher/D_agent"),
    ("reward mean", "teacher/reward_mean"),
    ("reward std", "teacher/reward_std"),
    ("clip binds", "teacher/logit_clip_fraction"),
    ("r_abs", "teacher/reward_absorbing"),
    ("AD loss", "losses/action_distillation"),
    ("teacher s/it", "teacher/seconds_per_iteration"),
    ("SPS", "charts/SPS"),
]


def scalars(run_dir):
    """{tag: (steps, values)} of every scalar in the run's event files."""
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    acc = EventAccumulator(run_dir, size_guidance={"scalars": 0})
    acc.Reload()
    return {tag: (np.array([e.step for e in acc.Scalars(tag)]), np.array([e.value for e in acc.Scalars(tag)]))
            for tag in acc.Tags()["scalars"]}


def sigma_from_entropy(entropy, act_dim):
    return math.exp(entropy / act_dim - 0.5 * math.log(2 * math.pi * math.e))


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("runs", nargs="+", help="run folders or globs")
    parser.add_argument("--from-step", type=int, default=0, help="medians over the iterations from this step on")
    args = parser.parse_args(argv)
    folders = sorted({f for pattern in args.runs for f in glob.glob(pattern) if os.path.isdir(f)})
    if not folders:
        raise SystemExit(f"error: no run folder matches {' '.join(args.runs)}")
    print("| run | final return (mean action) | sampled | success (mean / sampled) | σ (median, last) | "
          + " | ".join(h for h, _ in COLUMNS) + " |")
    print("|---|---|---|---|---|" + "---|" * len(COLUMNS))
    for folder in folders:
        data = scalars(folder)
        final_path = os.path.join(folder, "final.json")
        final = json.load(open(final_path)) if os.path.exists(final_path) else {}
        checkpoint = os.path.join(folder, "checkpoint.pt")
        act_dim = None  # the student's log-std vector has one entry per action dimension
        if os.path.exists(checkpoint):
            import torch

            act_dim = torch.load(checkpoint, weights_only=False)["agent"]["actor_logstd"].shape[1]

        def median(tag):
            if tag not in data:
                return None
            steps, values = data[tag]
            values = values[steps >= args.from_step]
            return float(np.median(values)) if len(values) else None

        def fmt(value, digits=3):
            return "–" if value is None else f"{value:.{digits}g}"

        sigma = "–"
        if "losses/entropy" in data and act_dim:
            ent = data["losses/entropy"][1]
            sigma = f"{sigma_from_entropy(float(np.median(ent)), act_dim):.3g}, {sigma_from_entropy(float(ent[-1]), act_dim):.3g}"
        ret = f"{final['return_mean']:.1f} ± {final['return_std']:.1f}" if "return_mean" in final else "running"
        sampled = f"{final['sampled_return_mean']:.1f}" if "sampled_return_mean" in final else "–"
        success = (f"{final['success_rate']:.2f} / {final.get('sampled_success_rate', float('nan')):.2f}"
                   if "success_rate" in final else "–")
        print(f"| {os.path.basename(folder)} | {ret} | {sampled} | {success} | {sigma} | "
              + " | ".join(fmt(median(tag)) for _, tag in COLUMNS) + " |")


if __name__ == "__main__":
    main()
