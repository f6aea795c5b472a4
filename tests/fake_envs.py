"""Small tasks for the behaviour tests, reachable from the scripts as `--env-id fake_envs:<Id>` with tests/ on
PYTHONPATH: NanAfter-v0, whose simulator blows up (observations turn NaN after `after` steps in this process);
ZeroReward-v0, whose true reward is always 0 (so that any value the critic learns came from the learned reward);
InstantSuccess-v0, whose every episode succeeds at its first step (and ends there); TransientSuccess-v0, which
reports success at its third step only and runs on (as gymnasium-robotics' own ids report is_success);
Uninspectable-v0, a ZeroReward whose constructor `inspect.signature` cannot read; SlowStart-v0, a ZeroReward whose
constructor, given a `marker` path, writes it and then takes a minute (an interruption lands in env construction);
ContextualBandit-v0, one step per episode: a context c ~ U[−1, 1]², reward −‖a − c/2‖² (a policy head that learns
reaches ≈ 0 from the untrained ≈ −0.17); Endless-v0, reward 1 at every step, one constant observation, cut by a
4-step time limit and never terminated (its value, bootstrapped across the cuts, is 1/(1 − γ)); Ending-v0, the same
but terminated at its first step (its value: that step's reward, 1); SeedLength-v0, reward 1 per step, terminated
after 1 + (seed mod 3) steps, the seed of its first reset (so a vector env's episodes end at different steps)."""

import time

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


class ZeroReward(gym.Env):
    observation_space = gym.spaces.Box(-np.inf, np.inf, (3,), np.float64)
    action_space = gym.spaces.Box(-1.0, 1.0, (1,), np.float32)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        return self.np_random.normal(size=3), {}

    def step(self, action):
        return self.np_random.normal(size=3), 0.0, False, False, {}


class InstantSuccess(ZeroReward):
    def step(self, action):
        return self.np_random.normal(size=3), 1.0, True, False, {"success": True}


class TransientSuccess(ZeroReward):
    def reset(self, *, seed=None, options=None):
        self.t = 0
        return super().reset(seed=seed)

    def step(self, action):
        self.t += 1
        return self.np_random.normal(size=3), 0.0, False, False, {"success": self.t == 3}


class Uninspectable(ZeroReward):
    __signature__ = "none"  # inspect.signature raises on it, as on some compiled creators: kwargs go unchecked

    def __init__(self, scale=1.0):
        self.scale = scale


class SlowStart(ZeroReward):
    def __init__(self, marker=None):
        if marker:
            open(marker, "w").close()
            time.sleep(60)


for _id, _entry in (("ZeroReward-v0", ZeroReward), ("InstantSuccess-v0", InstantSuccess),
                    ("TransientSuccess-v0", TransientSuccess), ("Uninspectable-v0", Uninspectable),
                    ("SlowStart-v0", SlowStart)):
    if _id not in gym.registry:
        gym.register(_id, entry_point=_entry, max_episode_steps=50)


class ContextualBandit(gym.Env):
    observation_space = gym.spaces.Box(-1.0, 1.0, (2,), np.float64)
    action_space = gym.spaces.Box(-1.0, 1.0, (2,), np.float32)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.context = self.np_random.uniform(-1, 1, size=2)
        return self.context.copy(), {}

    def step(self, action):
        reward = -float(np.sum((np.asarray(action) - self.context / 2) ** 2))
        return self.context.copy(), reward, True, False, {}


if "ContextualBandit-v0" not in gym.registry:
    gym.register("ContextualBandit-v0", entry_point=ContextualBandit, max_episode_steps=1)


class Endless(gym.Env):
    observation_space = gym.spaces.Box(-1.0, 1.0, (2,), np.float64)
    action_space = gym.spaces.Box(-1.0, 1.0, (1,), np.float32)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        return np.zeros(2), {}

    def step(self, action):
        return np.zeros(2), 1.0, False, False, {}


class Ending(Endless):
    def step(self, action):
        return np.zeros(2), 1.0, True, False, {}


if "Endless-v0" not in gym.registry:
    gym.register("Endless-v0", entry_point=Endless, max_episode_steps=4)
    gym.register("Ending-v0", entry_point=Ending, max_episode_steps=4)


class NarrowBounds(ZeroReward):
    """Actions bounded to ±0.01: nearly every sample of a Gaussian student with σ = 1 falls outside and is clipped."""
    action_space = gym.spaces.Box(-0.01, 0.01, (1,), np.float32)


if "NarrowBounds-v0" not in gym.registry:
    gym.register("NarrowBounds-v0", entry_point=NarrowBounds, max_episode_steps=50)


class SeedLength(Endless):
    def reset(self, *, seed=None, options=None):
        if seed is not None:  # the seeded first reset fixes the length; autoresets keep it
            self.length = 1 + seed % 3
        self.t = 0
        return super().reset(seed=seed)

    def step(self, action):
        self.t += 1
        return np.zeros(2), 1.0, self.t >= self.length, False, {}


if "SeedLength-v0" not in gym.registry:
    gym.register("SeedLength-v0", entry_point=SeedLength, max_episode_steps=10)
