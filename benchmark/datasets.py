"""The table of shipped datasets, read from the files' own metadata (so no number in it is typed by hand).

    python benchmark/datasets.py                  # print it
    python benchmark/datasets.py --update-readme  # rewrite README.md's "Shipped datasets" block
"""

import argparse
import glob
import json
import os
import sys

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(HERE)
sys.path.insert(0, HERE)


def todays_command(recorded):
    """The recorded command in today's flags: the demonstrations were written before ppo.py took over the expert
    training, by a collect_experts.py that also trained (`--skip-training`: from the saved expert, now the only
    way; `--algo <planner>`: now `--planner <planner>`). Other flags are unchanged."""
    words = recorded.split(" ")
    out = []
    for i, word in enumerate(words):
        if word == "--skip-training" or (i > 0 and words[i - 1] == "--algo" and word == "ppo"):
            continue
        if word == "--algo":
            if words[i + 1] == "ppo":
                continue
            word = "--planner"
        out.append(word)
    return " ".join(out)


def rows(demo_dir=os.path.join(REPO, "demos")):
    out = []
    for path in sorted(glob.glob(os.path.join(demo_dir, "*.npz"))):
        with np.load(path) as data:
            meta = json.loads(str(data["metadata"]))
        safe_env = meta["env_id"].replace(":", "_").replace("/", "_")
        default = os.path.basename(path) == f"{safe_env}.npz"
        goal_task = meta.get("expert_eval_success_rate", 0) > 0
        if goal_task:
            expert = (f"success {meta['expert_eval_success_rate']:.2f} ({meta['expert_eval_episodes']} episodes); "
                      f"demos {meta['success_rate']:.3f}")
        else:
            expert = (f"{meta['expert_eval_return']:.1f} ± {meta.get('expert_eval_return_std', 0):.1f} "
                      f"({meta['expert_eval_episodes']} episodes); demos {meta['mean_return']:.1f}")
        kwargs = f" `{json.dumps(meta['env_kwargs'])}`" if meta["env_kwargs"] else ""
        out.append(f"| {meta['env_id']}{kwargs} | `demos/{os.path.basename(path)}`{' (default)' if default else ''} | "
                   f"{meta['num_transitions']:,} | {meta['num_trajectories']} | {meta['expert_algo']} | {expert} | "
                   f"`{meta['command']}` | `{todays_command(meta['command'])}` |")
    header = ("| task (demo env kwargs) | file | transitions | trajectories | expert | expert score (fresh "
              "deterministic evaluation); the file's own | command (recorded) | today's equivalent |\n"
              "|---|---|---|---|---|---|---|---|")
    return header + "\n" + "\n".join(out) + "\n"


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--update-readme", action="store_true")
    args = parser.parse_args()
    table = rows()
    print(table)
    if args.update_readme:
        from report import replace_readme_block

        replace_readme_block("datasets", table)
