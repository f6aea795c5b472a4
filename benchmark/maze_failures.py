"""Where a Maze2d student fails: success by the start-to-goal path length (in maze cells, by breadth-first
search), and what a failing episode looks like at its end (speed over the last 100 steps, distance to goal).

    python benchmark/maze_failures.py 'runs/faopd_envs:Maze2d-v0__pilots_faopd-fa-opd-sigma37__*/checkpoint.pt'

Each checkpoint's student acts by its mean action on 60 fresh episodes (seeds 10,000 …, as the evaluations).
"""

import argparse
import collections
import glob
import os
import sys

import gymnasium as gym
import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
import faopd_envs  # noqa: E402,F401  (registers the tasks)
import faopd_ppo  # noqa: E402
from faopd_envs import MEDIUM_MAZE  # noqa: E402
from faopd_checkpoint import read_checkpoint  # noqa: E402

FREE = {(i, j) for i, row in enumerate(MEDIUM_MAZE) for j, v in enumerate(row) if v == 0}


def path_length(start, goal):
    queue, seen = collections.deque([(start, 0)]), {start}
    while queue:
        cell, d = queue.popleft()
        if cell == goal:
            return d
        for di, dj in ((1, 0), (-1, 0), (0, 1), (0, -1)):
            nxt = (cell[0] + di, cell[1] + dj)
            if nxt in FREE and nxt not in seen:
                seen.add(nxt)
                queue.append((nxt, d + 1))


def probe(checkpoint, episodes=60):
    state = read_checkpoint(checkpoint, env_id="faopd_envs:Maze2d-v0")
    agent = faopd_ppo.Agent(6, 2, state["args"]["hidden_size"], state["args"]["norm_obs"])
    agent.load_state_dict(state["agent"])
    env = gym.make("faopd_envs:Maze2d-v0")
    rows = []
    for episode in range(episodes):
        obs, _ = env.reset(seed=10_000 + episode)
        task = env.unwrapped
        cells, speeds, done = path_length(task.start_cell, task.goal_cell), [], False
        while not done:
            obs, _, term, trunc, info = env.step(np.clip(agent.act(obs[None])[0], -1, 1))
            speeds.append(np.linalg.norm(obs[2:4]))
            done = term or trunc
        rows.append((info["success"], cells, np.mean(speeds[-100:]), np.linalg.norm(obs[:2] - obs[4:])))
    return np.array(rows, dtype=float)


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("checkpoints", nargs="+", help="faopd_ppo.py checkpoint.pt files (globs are expanded)")
    paths = sorted(p for pattern in parser.parse_args().checkpoints for p in glob.glob(pattern))
    if not paths:
        sys.exit("error: no checkpoint matches; pass Maze2d runs' checkpoint.pt")
    print("| run | success | success by path length (cells: rate, episodes) | failures: speed, last 100 steps | "
          "failures: final distance |\n|---|---|---|---|---|")
    for path in paths:
        rows = probe(path)
        by_length = ", ".join(f"{int(d)}: {rows[rows[:, 1] == d, 0].mean():.2f} ({int((rows[:, 1] == d).sum())})"
                              for d in sorted(set(rows[:, 1])))
        failed = rows[:, 0] == 0
        print(f"| {os.path.basename(os.path.dirname(path))} | {rows[:, 0].mean():.2f} | {by_length} | "
              f"{np.median(rows[failed, 2]):.2f} | {np.median(rows[failed, 3]):.2f} |")
