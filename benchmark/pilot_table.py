"""Render a study's pilot runs as a markdown table: flags (from commands.txt) beside measured evaluations.

    python benchmark/pilot_table.py benchmark/results/pilots_hopper > benchmark/results/pilots_hopper/table.md
"""

import csv
import os
import sys

if len(sys.argv) != 2 or not os.path.isfile(os.path.join(sys.argv[1], "commands.txt")):
    sys.exit("usage: python benchmark/pilot_table.py <study folder>; it must hold commands.txt (lines `name | flags`) "
             "and each pilot's <name>/eval.csv")
study = sys.argv[1]
print("| pilot | flags | steps run | best eval return | last eval return (step) |")
print("|---|---|---|---|---|")
for line in open(os.path.join(study, "commands.txt")):
    if line.startswith("#") or "|" not in line:
        continue
    name, flags = (part.strip() for part in line.split("|", 1))
    eval_csv = os.path.join(study, name, "eval.csv")
    rows = list(csv.DictReader(open(eval_csv))) if os.path.isfile(eval_csv) else []
    if not rows:
        print(f"| {name} | `{flags}` | 0 | – | – |")
        continue
    best = max(float(r["return_mean"]) for r in rows)
    last = rows[-1]
    print(f"| {name} | `{flags}` | {int(last['global_step']):,} | {best:.0f} | "
          f"{float(last['return_mean']):.0f} ± {float(last['return_std']):.0f} ({int(last['global_step']):,}) |")
