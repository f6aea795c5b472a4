"""What FA-OPD's action distillation adds to each PPO minibatch step: the student's own Agent (faopd_ppo.py's sizes
for the task) takes PPO's minibatch of 128 transitions, with and without `n` extra rows through its actor for the
AD term (--ad-teacher-samples: 1024, the reference's; 128, as many as the minibatch), forward, backward and Adam
step, 320 times (one iteration: 10 epochs × 32 minibatches), one torch thread, alternating so that a shared
machine slows every setting alike. Losses are stand-ins of the same shapes: the cost does not depend on values.

    python benchmark/ad_cost.py --env-id Walker2d-v5
"""

import argparse
import os
import sys
import time

import numpy as np
import torch

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)
import faopd_ppo  # noqa: E402  (its command line is parsed under __main__ only)
from faopd_checkpoint import at_least_one, task_env  # noqa: E402


def iteration_seconds(agent, optimizer, obs_dim, ad_rows, minibatch=128, steps=320):
    start = time.perf_counter()
    for _ in range(steps):
        _, logprob, entropy, value = agent.get_action_and_value(torch.randn(minibatch, obs_dim),
                                                                torch.randn(minibatch, agent.actor_logstd.shape[1]))
        loss = -logprob.mean() - 0.001 * entropy.mean() + 0.5 * value.pow(2).mean()
        if ad_rows:
            loss = loss + agent.actor_mean(torch.randn(ad_rows, obs_dim)).pow(2).mean()
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
    return time.perf_counter() - start


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--env-id", default="Walker2d-v5")
    parser.add_argument("--repeats", type=int, default=5)
    cli = parser.parse_args()
    at_least_one(parser, "--repeats", cli.repeats)
    torch.set_num_threads(1)
    envs = task_env(cli.env_id)
    obs_dim, act_dim = envs.single_observation_space.shape[0], envs.single_action_space.shape[0]
    envs.close()
    agent = faopd_ppo.Agent(obs_dim, act_dim, faopd_ppo.Args.hidden_size)
    optimizer = torch.optim.Adam(agent.parameters(), lr=3e-4)
    settings = [0, 128, 1024]
    times = {n: [] for n in settings}
    for _ in range(cli.repeats):
        for n in settings:
            times[n].append(iteration_seconds(agent, optimizer, obs_dim, n))
    lines = [f"# AD's cost per PPO iteration, {cli.env_id} (obs {obs_dim}, actions {act_dim}, hidden "
             f"{faopd_ppo.Args.hidden_size})", "", f"`python benchmark/ad_cost.py --env-id {cli.env_id}`: seconds for "
             "one iteration's 320 minibatch steps (128 PPO transitions each), median of "
             f"{cli.repeats}, one thread.", "", "| AD rows per minibatch | seconds | over PPO's own |", "|---|---|---|"]
    base = float(np.median(times[0]))
    for n in settings:
        median = float(np.median(times[n]))
        lines.append(f"| {n} | {median:.2f} | {median / base:.2f}× |")
    text = "\n".join(lines) + "\n"
    print(text)
    path = os.path.join(ROOT, "benchmark", "results", f"ad_cost_{cli.env_id.replace(':', '_')}.md")
    with open(path, "w") as f:
        f.write(text)
