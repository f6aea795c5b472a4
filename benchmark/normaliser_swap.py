"""Is a late collapse of the deterministic policy the weights' doing or the observation normaliser's? Evaluate
the run's final and best-evaluated students with each other's normaliser statistics (the 2 × 2 swap).

    python benchmark/normaliser_swap.py 'runs/Walker2d-v5__pilots_faopd-fa-opd-adboth__*'

Each run folder needs its checkpoint.pt (final) and best.cleanrl_model (the best evaluation's student).
"""

import argparse
import glob
import os
import sys

import torch

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
import faopd_ppo as fa  # noqa: E402
from faopd_checkpoint import read_checkpoint  # noqa: E402

NORMALISER = ("obs_rms.mean", "obs_rms.var", "obs_rms.count")


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("runs", help="run folders (a glob)")
    parser.add_argument("--episodes", type=int, default=10)
    args = parser.parse_args(argv)
    folders = sorted(glob.glob(args.runs))
    if not folders:
        raise SystemExit(f"error: no run folder matches {args.runs}")
    torch.set_num_threads(1)
    print("| run | weights | normaliser | return (mean action) | episode length |")
    print("|---|---|---|---|---|")
    for folder in folders:
        final = read_checkpoint(folder)
        if not os.path.isfile(os.path.join(folder, "best.cleanrl_model")):
            raise SystemExit(f"error: {folder} holds no best.cleanrl_model (no evaluation finished); pass a run folder "
                             "past its first evaluation")
        best = torch.load(os.path.join(folder, "best.cleanrl_model"), weights_only=False)
        run_args = fa.Args(**{k: v for k, v in final["args"].items() if k in fa.Args.__dataclass_fields__})
        students = {"final": final["agent"], "best": best["agent"]}
        for weights in ("final", "best"):
            for stats in ("final", "best"):
                state = {k: (students[stats] if k in NORMALISER else students[weights])[k] for k in students[weights]}
                agent = fa.Agent(best["obs_dim"], best["act_dim"], run_args.hidden_size, run_args.norm_obs)
                agent.load_state_dict(state)
                returns, _, lengths = fa.evaluate(lambda o: agent.act(o), run_args, args.episodes,
                                                  seed=run_args.seed + 10_000)
                print(f"| {os.path.basename(folder)} | {weights} | {stats} | {returns.mean():.1f} ± {returns.std():.1f} | "
                      f"{lengths.mean():.0f} |")
        shift = ((final["agent"]["obs_rms.mean"] - best["agent"]["obs_rms.mean"]).abs()
                 / final["agent"]["obs_rms.var"].sqrt()).max().item()
        print(f"| {os.path.basename(folder)} | largest shift of the normaliser's mean, best → final | | {shift:.3f} std | |")


if __name__ == "__main__":
    main()
