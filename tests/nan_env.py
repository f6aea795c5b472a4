"""A task whose simulator blows up: observations turn NaN after `after` steps in this process (for the
divergence tests; `--env-id nan_env:NanAfter-v0` with tests/ on PYTHONPATH)."""

import gymnasium as gym
import numpy as np


class NanAfter(gym.Env):
    observation_space = gym.spaces.Box(-np.inf, np.inf, (3,), np.float64)
    action_space = gym.spaces.Box(-1.0, 1.0, (1,), np.float32)
    steps_taken = 0  # over every instance of the process: the vector env's and the evaluations'

    def __init__(self, after=320):
        self.after = after

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        return self.np_random.normal(size=3), {}

    def step(self, action):
        NanAfter.steps_taken += 1
        obs = np.full(3, np.nan) if NanAfter.steps_taken > self.after else self.np_random.normal(size=3)
        return obs, float(-abs(action[0])), False, False, {}


if "NanAfter-v0" not in gym.registry:
    gym.register("NanAfter-v0", entry_point=NanAfter, max_episode_steps=50)
