"""The actions of a saved FM-A2C checkpoint (deployed and sampled) on 301 states of a seeded random walk, and the
score of the constant action (−1, −1) on the run's own 50 evaluation episodes.

    PYTHONPATH=. python benchmark/results/fm_a2c_checks/probe_actions.py <run>/checkpoint.pt
"""
import importlib.util
import sys

import gymnasium as gym
import numpy as np
import torch

import faopd_envs  # noqa: F401  (registers the tasks)

spec = importlib.util.spec_from_file_location("fm", "fm_ppo.py")
fm = importlib.util.module_from_spec(spec)
spec.loader.exec_module(fm)
ck = torch.load(sys.argv[1], weights_only=False)
args = fm.Args(**{k: v for k, v in ck["args"].items() if k in fm.Args.__dataclass_fields__})
env = gym.make(args.env_id)
env.action_space.seed(0)
agent = fm.FlowAgent(env.observation_space.shape[0], env.action_space.shape[0], args)
agent.load_state_dict(ck["agent"])
torch.manual_seed(0)
o, _ = env.reset(seed=1)
states = [o]
for _ in range(300):
    o, _, terminated, truncated, _ = env.step(env.action_space.sample())
    states.append(o)
    if terminated or truncated:
        o, _ = env.reset()
states = np.array(states)
print("step", ck["global_step"])
for name, stochastic in (("deployed", False), ("sampled", True)):
    a = agent.act(states, stochastic)
    print(f"{name}: share of components outside [-1, 1] {(np.abs(a) > 1).mean():.3f}, mean {a.mean(0)}, std {a.std(0)}")
returns, successes, lengths = fm.evaluate(lambda o: -np.ones((len(o), 2), dtype=np.float32), args,
                                          args.eval_episodes, seed=args.seed + 10_000)
print(f"constant (-1, -1) on the evaluation's {len(returns)} episodes: success {successes.mean():.2f}, "
      f"length {lengths.mean():.1f}")
