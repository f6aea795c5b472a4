"""Action latency of every deployed policy, measured in one process: the FA-OPD student (one MLP pass) versus
the FP and DP behaviour-cloning policies (K Euler / T denoising passes), at their default sizes.

    python benchmark/latency.py --env-id Hopper-v5

Weights do not change the cost of a forward pass, so freshly built policies are timed; each `act` call
includes the observation normalisation, as in evaluation. Writes benchmark/results/latency_<env>.md.
"""

import argparse
import os
import sys
import time

import numpy as np
import torch

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)
import bc_diffusion  # noqa: E402
import bc_flow  # noqa: E402
import faopd_ppo  # noqa: E402
from faopd_checkpoint import at_least_one, task_env  # noqa: E402


def action_latencies(act, raw_obs, batch):
    """Median wall-clock milliseconds of one `act` call on a batch of 1 and of `batch` copies of raw_obs."""
    out = {}
    for n in (1, batch):
        obs = np.repeat(np.asarray(raw_obs)[:1], n, axis=0)
        act(obs)  # warm-up
        times = []
        for _ in range(50):
            start = time.perf_counter()
            act(obs)
            times.append(time.perf_counter() - start)
        out[f"latency_ms_batch{n}"] = 1000 * float(np.median(times))
    return out

if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--env-id", default="Hopper-v5")
    parser.add_argument("--batch", type=int, default=32)
    args = parser.parse_args()
    at_least_one(parser, "--batch", args.batch)
    torch.set_num_threads(1)
    envs = task_env(args.env_id)
    obs_dim, act_dim = envs.single_observation_space.shape[0], envs.single_action_space.shape[0]
    obs = envs.reset(seed=0)[0][0]
    envs.close()
    fa_args = faopd_ppo.Args()
    policies = {
        "FA-OPD student (faopd_ppo.py)": faopd_ppo.Agent(obs_dim, act_dim, fa_args.hidden_size).act,
        "FP, K = 10 Euler steps (bc_flow.py)": bc_flow.FlowPolicy(obs_dim, act_dim, bc_flow.Args()).act,
        "FP, K = 1 (bc_flow.py --num-inference-steps 1)":
            bc_flow.FlowPolicy(obs_dim, act_dim, bc_flow.Args(num_inference_steps=1)).act,
        "DP, DDPM T = 100 (bc_diffusion.py)":
            bc_diffusion.DiffusionPolicy(obs_dim, act_dim, bc_diffusion.Args()).act,
        "DP, DDIM 10 steps (bc_diffusion.py --num-inference-steps 10)":
            bc_diffusion.DiffusionPolicy(obs_dim, act_dim, bc_diffusion.Args(num_inference_steps=10)).act,
    }
    lines = [f"Action latency on {args.env_id} (median of 50 calls, 1 CPU thread, one process):", "",
             f"| policy | batch 1 (ms) | batch {args.batch} (ms) | × student (batch 1) |", "|---|---|---|---|"]
    student = None
    for name, act in policies.items():
        lat = action_latencies(act, obs[None], args.batch)
        student = student or lat["latency_ms_batch1"]
        lines.append(f"| {name} | {lat['latency_ms_batch1']:.3f} | {lat[f'latency_ms_batch{args.batch}']:.3f} | "
                     f"{lat['latency_ms_batch1'] / student:.1f} |")
    text = "\n".join(lines) + "\n"
    out = os.path.join(ROOT, "benchmark", "results", f"latency_{args.env_id}.md")
    open(out, "w").write(text)
    print(text)
