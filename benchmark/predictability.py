"""How much of an expert's action is a function of the observation: the held-out R² of an MLP regression
s → a fitted on a dataset's trajectories but the last fifth, scored on that fifth. A Markov expert (a policy, a
script) scores near 1; a planner whose action depends on what it keeps between steps (MPPI's warm-started plan)
scores lower, and no policy of the observation, the student's or a cloner's, can copy what it does not see.

    python benchmark/predictability.py demos/faopd_envs_AntGoal-v0.npz demos/faopd_envs_FetchPick-v0.npz
"""

import argparse
import json
import sys

import numpy as np
import torch
import torch.nn as nn


def held_out_r2(path, steps=3000, seed=0):
    with np.load(path, allow_pickle=False) as data:
        obs, act, starts = data["observations"], data["actions"], data["episode_starts"]
        expert = json.loads(str(data["metadata"])).get("expert_algo", "?")
    episode = np.cumsum(starts) - 1
    held = episode >= np.quantile(np.unique(episode), 0.8)  # whole trajectories, never split
    x, y = torch.as_tensor(obs, dtype=torch.float32), torch.as_tensor(act, dtype=torch.float32)
    mean, std = x[~held].mean(0), x[~held].std(0) + 1e-6
    x = (x - mean) / std
    torch.manual_seed(seed)
    net = nn.Sequential(nn.Linear(x.shape[1], 256), nn.Tanh(), nn.Linear(256, 256), nn.Tanh(),
                        nn.Linear(256, y.shape[1]))
    optimizer = torch.optim.Adam(net.parameters(), lr=1e-3)
    train = np.nonzero(~held)[0]
    rng = np.random.default_rng(seed)
    for _ in range(steps):
        idx = torch.as_tensor(rng.choice(train, 256))
        loss = (net(x[idx]) - y[idx]).pow(2).mean()
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
    with torch.no_grad():
        residual = (net(x[held]) - y[held]).pow(2).mean(0)
    r2 = 1 - residual / y[held].var(0, unbiased=False).clamp_min(1e-8)
    return expert, len(obs), int(episode.max() + 1), float(r2.mean()), float(y[held].std(0).mean())


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("paths", nargs="+", help="demonstration files (.npz)")
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    print("| dataset | expert | pairs | trajectories | held-out R² of s → a (mean over action dims) | action std |")
    print("|---|---|---|---|---|---|")
    for path in args.paths:
        try:
            expert, pairs, trajectories, r2, spread = held_out_r2(path)
        except (OSError, KeyError, ValueError) as e:
            sys.exit(f"error: {path!r} is not a demonstration file with episode_starts ({type(e).__name__}: {e})")
        print(f"| `{path}` | {expert} | {pairs:,} | {trajectories} | {r2:.2f} | {spread:.2f} |", flush=True)


if __name__ == "__main__":
    main()
