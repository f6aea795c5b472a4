"""Collect finished runs into a committed study folder: compact logs, a results table, a learning curve.

    python benchmark/summarize.py --study hopper_1M --runs 'runs/Hopper-v5__faopd_ppo__*' \
        --runs 'runs/Hopper-v5__collect_experts__*'

For each run folder (one that holds `final.json`), copies `eval.csv`, `final.json` and the run's scalar
`charts/SPS` series (as `sps.csv`) to `benchmark/results/<study>/<run>/`, then writes
`benchmark/results/<study>/table.md` (final evaluation return mean ± std over seeds, per algorithm) and
`curves.png` (evaluation return vs env steps: mean over seeds, shaded ± std). Raw runs stay out of git.
"""

import argparse
import csv
import glob
import json
import os
import shutil

import numpy as np


def read_sps(run_dir):
    """(step, SPS) pairs of charts/SPS from the run's tensorboard file."""
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    acc = EventAccumulator(run_dir, size_guidance={"scalars": 0})
    acc.Reload()
    if "charts/SPS" not in acc.Tags()["scalars"]:
        return []
    return [(e.step, e.value) for e in acc.Scalars("charts/SPS")]


def collect(run_dirs, out_dir):
    """Copy each finished run's compact logs into out_dir; return one record per run."""
    records = []
    for run_dir in sorted(run_dirs):
        final_path = os.path.join(run_dir, "final.json")
        if not os.path.exists(final_path):
            print(f"skip {run_dir}: unfinished (no final.json)")
            continue
        name = os.path.basename(run_dir.rstrip("/"))
        dest = os.path.join(out_dir, name)
        os.makedirs(dest, exist_ok=True)
        shutil.copy(final_path, dest)
        shutil.copy(os.path.join(run_dir, "eval.csv"), dest)
        sps = read_sps(run_dir)
        if sps:
            with open(os.path.join(dest, "sps.csv"), "w") as f:
                f.write("global_step,sps\n" + "".join(f"{s},{v:.1f}\n" for s, v in sps))
        records.append(load_record(dest))
    return records


def load_record(run_copy):
    final = json.load(open(os.path.join(run_copy, "final.json")))
    rows = list(csv.DictReader(open(os.path.join(run_copy, "eval.csv"))))
    final["curve"] = [(int(r["global_step"]), float(r["return_mean"])) for r in rows]
    sps_path = os.path.join(run_copy, "sps.csv")
    final["sps_median"] = float(np.median([float(r["sps"]) for r in csv.DictReader(open(sps_path))])) \
        if os.path.exists(sps_path) else float("nan")
    return final


def fmt_sps(value):
    return "–" if np.isnan(value) else f"{value:.0f}"


def table(records):
    groups = {}
    for r in records:
        groups.setdefault((r["env_id"], r["exp_name"]), []).append(r)
    lines = ["| env | algorithm | seeds | env steps | final return (mean ± std over seeds) | per-seed | "
             "eval episodes | median SPS | wall-clock per run |",
             "|---|---|---|---|---|---|---|---|---|"]
    for (env, algo), rs in sorted(groups.items()):
        finals = np.array([r["return_mean"] for r in rs])
        steps = f"{rs[0]['global_step']:,}" if "gradient_steps" not in rs[0] else \
            f"0 ({rs[0]['gradient_steps']:,} gradient steps)"
        lines.append(f"| {env} | {algo} | {len(rs)} | {steps} | {finals.mean():.1f} ± "
                     f"{finals.std():.1f} | {', '.join(f'{v:.0f}' for v in finals)} | {rs[0]['episodes']} | "
                     f"{fmt_sps(np.median([r['sps_median'] for r in rs]))} | "
                     f"{np.median([r['wall_s'] for r in rs]) / 60:.0f} min |")
    return "\n".join(lines) + "\n"


def plot(records, path, title):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    groups = {}
    for r in records:
        groups.setdefault(r["exp_name"], []).append(r)
    fig, ax = plt.subplots(figsize=(7, 4.2))
    offline_only = all("gradient_steps" in r for r in records)
    online_steps = [s for r in records if "gradient_steps" not in r for s, _ in r["curve"]]
    for algo, rs in sorted(groups.items()):
        if "gradient_steps" in rs[0] and not offline_only:
            # Offline methods learn from no environment step: their final score is a flat line here.
            finals = np.array([r["return_mean"] for r in rs])
            x = np.array([0, max(online_steps)]) / 1e6
            ax.plot(x, [finals.mean()] * 2, linestyle="--", label=f"{algo} (offline, final; {len(rs)} seeds)")
            ax.fill_between(x, finals.mean() - finals.std(), finals.mean() + finals.std(), alpha=0.15)
            continue
        steps = sorted(set.intersection(*[set(s for s, _ in r["curve"]) for r in rs]))
        values = np.array([[dict(r["curve"])[s] for s in steps] for r in rs])
        mean, std = values.mean(0), values.std(0)
        ax.plot(np.array(steps) / 1e6, mean, label=f"{algo} ({len(rs)} seeds)")
        ax.fill_between(np.array(steps) / 1e6, mean - std, mean + std, alpha=0.25)
    ax.set_xlabel("gradient steps (millions)" if offline_only else "environment steps (millions)")
    ax.set_ylabel(f"evaluation return ({records[0]['episodes']} episodes)")
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right")
    fig.tight_layout()
    fig.savefig(path, dpi=120)


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--study", required=True, help="name of the folder under benchmark/results/")
    parser.add_argument("--runs", action="append", default=[], help="glob of run folders (repeatable)")
    parser.add_argument("--title", default=None, help="plot title")
    parser.add_argument("--min-steps", type=int, default=0,
                        help="ignore runs whose final env step (or gradient step) count is below this")
    args = parser.parse_args()
    out_dir = os.path.join(os.path.dirname(os.path.abspath(__file__)), "results", args.study)
    os.makedirs(out_dir, exist_ok=True)
    run_dirs = [d for pattern in args.runs for d in glob.glob(pattern)]
    records = collect(run_dirs, out_dir)
    # Runs copied earlier (e.g. from another machine) count too.
    copied = {os.path.basename(d.rstrip("/")) for d in run_dirs}
    for d in sorted(glob.glob(os.path.join(out_dir, "*", "final.json"))):
        if os.path.basename(os.path.dirname(d)) not in copied:
            records.append(load_record(os.path.dirname(d)))
    records = [r for r in records if max(r["global_step"], r.get("gradient_steps", 0)) >= args.min_steps]
    if not records:
        raise SystemExit("error: no finished runs matched --runs and none are in the study folder")
    with open(os.path.join(out_dir, "table.md"), "w") as f:
        f.write(table(records))
    plot(records, os.path.join(out_dir, "curves.png"), args.title or args.study)
    print(open(os.path.join(out_dir, "table.md")).read())
