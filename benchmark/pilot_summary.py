"""Pilots compared on more than their last evaluation: per task and variant, the final score and the mean of
every evaluation in the second half of the budget, per seed and averaged (from the committed compact logs).
A single final evaluation of a deterministic gait is a noisy measure: the second-half mean is steadier.

    python benchmark/pilot_summary.py pilots_faopd > benchmark/results/pilots_faopd/summary.md
"""

import csv
import json
import os
import sys
from collections import defaultdict

import numpy as np

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(REPO, "benchmark"))
from report import metric_of  # noqa: E402


def main(study):
    root = os.path.join(REPO, "benchmark", "results", study, "runs")
    if not os.path.isdir(root):
        raise SystemExit(f"error: no committed runs under {root}; run `python benchmark/report.py {study}` first")
    groups = defaultdict(list)
    for run_id in sorted(os.listdir(root)):
        task, variant, seed = run_id.rsplit("__", 2)
        final = json.load(open(os.path.join(root, run_id, "final.json")))
        metric = metric_of(task)
        rows = list(csv.DictReader(open(os.path.join(root, run_id, "eval.csv"))))
        budget = int(rows[-1]["global_step"])
        late = [float(r[metric]) for r in rows if int(r["global_step"]) >= budget / 2]
        groups[(task, variant)].append((seed, float(final[metric]), float(np.mean(late)), len(late)))
    print("| task | variant | final, per seed | final, mean | second-half mean, per seed | second-half mean |")
    print("|---|---|---|---|---|---|")
    for (task, variant), runs in sorted(groups.items()):
        fmt = (lambda v: f"{v:.3f}") if metric_of(task) == "success_rate" else (lambda v: f"{v:.0f}")
        print(f"| {task} | {variant} | {', '.join(fmt(r[1]) for r in runs)} | {fmt(np.mean([r[1] for r in runs]))} | "
              f"{', '.join(fmt(r[2]) for r in runs)} | {fmt(np.mean([r[2] for r in runs]))} |")


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "pilots_faopd")
