"""How much of DRAIL's per-pair reward is estimator noise: load a drail_ppo.py checkpoint, roll its student
out on the task for `--steps` steps (sampled actions, as in training), and score every visited pair twice with
independent (k, ε) draws for each S in `--num-samples`. The correlation of the two estimates is the share of
the reward's variance that is signal (1 = noiseless); README "Adversarial baselines" quotes it.

    python benchmark/drail_reward_noise.py runs/Hopper-v5__cpu-drail__2__*/checkpoint.pt
"""

import argparse
import glob
import json
import os
import sys

import gymnasium as gym
import numpy as np
import torch

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
import drail_ppo as dr  # noqa: E402
from faopd_checkpoint import read_checkpoint  # noqa: E402

parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
parser.add_argument("checkpoint", help="a drail_ppo.py checkpoint.pt (a glob is expanded; the first match is used)")
parser.add_argument("--steps", type=int, default=3000)
parser.add_argument("--num-samples", type=int, nargs="+", default=[1, 4, 16])
parser.add_argument("--seed", type=int, default=0)
cli = parser.parse_args()

matches = sorted(glob.glob(cli.checkpoint))
if not matches:
    sys.exit(f"error: no checkpoint matches {cli.checkpoint!r}")
state = read_checkpoint(matches[0], scripts=("drail_ppo.py",))
args = dr.Args(**{k: v for k, v in state["args"].items() if k in dr.Args.__dataclass_fields__})
env = gym.make(args.env_id, **json.loads(args.env_kwargs))
obs_dim, act_dim = env.observation_space.shape[0], env.action_space.shape[0]
agent = dr.Agent(obs_dim, act_dim, args.hidden_size, args.norm_obs)
agent.load_state_dict(state["agent"])
disc = dr.DiffusionDiscriminator(obs_dim + act_dim, args)
disc.load_state_dict(state["disc"])

torch.manual_seed(cli.seed)
obs, _ = env.reset(seed=cli.seed)
pairs = []
with torch.no_grad():
    for _ in range(cli.steps):
        x = agent.normalize(obs[None])
        action = np.clip(agent.get_action_and_value(x)[0].numpy(), env.action_space.low, env.action_space.high)
        pairs.append(np.concatenate([x[0].numpy(), action[0]]))
        obs, _, term, trunc, _ = env.step(action[0])
        if term or trunc:
            obs, _ = env.reset()
    pairs = torch.as_tensor(np.array(pairs), dtype=torch.float32)
    print(f"{matches[0]} at step {state['global_step']}: {len(pairs)} agent pairs")
    print("| S | reward logit mean | std over pairs | corr. of two independent estimates | share beyond ±2 | beyond ±5 |")
    print("|---|---|---|---|---|---|")
    for s in cli.num_samples:
        first, second = dr.drail_logit(disc, pairs, s), dr.drail_logit(disc, pairs, s)
        beyond = [(first.abs() > c).float().mean().item() for c in (2, 5)]
        print(f"| {s} | {first.mean():.3f} | {first.std():.3f} | {np.corrcoef(first, second)[0, 1]:.3f} | "
              f"{beyond[0]:.2f} | {beyond[1]:.2f} |")
