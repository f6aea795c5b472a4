"""How fast does the student's critic reach returns in the tens to hundreds, with PPO's value clipping (±clip_coef
around the old value, the earlier default) and without? The critic of faopd_ppo.Agent and its update (10 epochs ×
32 minibatches per iteration, Adam 3e-4, gradient norm 0.5) fit fixed targets R(s) = scale · (1 + 0.3 tanh(w·s)).

    python benchmark/value_clip_check.py > benchmark/results/pilots_faopd/value_clip_check.md
"""

import argparse
import os
import sys

import numpy as np
import torch
import torch.nn as nn

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
import faopd_ppo as fa  # noqa: E402


def fit(clip, scale, iterations=5, n=4096, obs_dim=11, seed=0):
    torch.manual_seed(seed)
    states = torch.randn(n, obs_dim)
    returns = scale * (1 + 0.3 * torch.tanh(states @ torch.randn(obs_dim) / np.sqrt(obs_dim)))
    agent = fa.Agent(obs_dim, 3, 256)
    optimizer = torch.optim.Adam(agent.parameters(), lr=3e-4, eps=1e-5)
    errors = []
    for _ in range(iterations):
        with torch.no_grad():
            old_values = agent.get_value(states).flatten()
        for _ in range(10):
            for mb in torch.randperm(n).view(32, -1):
                new = agent.get_value(states[mb]).flatten()
                unclipped = (new - returns[mb]) ** 2
                if clip:
                    clipped = old_values[mb] + torch.clamp(new - old_values[mb], -0.2, 0.2)
                    loss = 0.5 * torch.max(unclipped, (clipped - returns[mb]) ** 2).mean()
                else:
                    loss = 0.5 * unclipped.mean()
                optimizer.zero_grad()
                loss.backward()
                nn.utils.clip_grad_norm_(agent.parameters(), 0.5)
                optimizer.step()
        with torch.no_grad():
            errors.append(float((agent.get_value(states).flatten() - returns).pow(2).mean().sqrt()))
    return errors


if __name__ == "__main__":
    argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter).parse_args()
    torch.set_num_threads(1)
    print("| target scale | value loss | RMS error after iterations 1 … 5 |")
    print("|---|---|---|")
    for scale in (30.0, 300.0):
        for clip in (True, False):
            errors = fit(clip, scale)
            print(f"| {scale:.0f} | {'clipped ±0.2' if clip else 'not clipped'} | "
                  + ", ".join(f"{e:.2f}" for e in errors) + " |")
