"""A tiny task for agent tests: act to match the observation (learned in ~1k updates)."""

import gymnasium as gym
import numpy as np
from gymnasium import spaces


class MatchTarget(gym.Env):
    """Observation: a target t ∈ [-0.8, 0.8]²; reward −‖a − t‖²; 10 steps, then truncated."""

    def __init__(self):
        self.observation_space = spaces.Box(-1.0, 1.0, (2,), np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, (2,), np.float32)

    def _target(self):
        self.t = self.np_random.uniform(-0.8, 0.8, 2).astype(np.float32)
        return self.t.copy()

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        return self._target(), {}

    def step(self, action):
        reward = -float(np.sum((np.asarray(action) - self.t) ** 2))
        return self._target(), reward, False, False, {"cost": 0.0}


if "Toy/MatchTarget-v0" not in gym.registry:
    gym.register("Toy/MatchTarget-v0", entry_point=MatchTarget, max_episode_steps=10)
