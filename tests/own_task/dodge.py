"""A user's guided task, declared outside the package: the whole of it is this one module.

Dodge: a point on a line is paid for going right, and the line ends in a drop at |x| = 1
(−1000, cost 1, the episode ends).  Its local guide is repulsive: full speed back towards
the centre once |x| ≥ 0.7.  ``import dodge`` registers ``Toy/Dodge-v0``; from a shell,
``rllg train --env dodge:Toy/Dodge-v0`` imports it first (Gymnasium's "module:id").
"""

from __future__ import annotations

import numpy as np
from gymnasium import spaces

from rllg_envs import AgentDefaults, FunctionGuide, GuideEntry, declare, register_task
from rllg_envs.envs.base import RLLGEnv
from rllg_envs.task import VIOLATION_REWARD

EDGE, GUIDE_ZONE, SPEED = 1.0, 0.7, 0.1


def confidence(obs: np.ndarray) -> np.ndarray:
    """λ = 1 where |x| ≥ 0.7, on (N, 1) batches."""
    return (np.abs(obs[:, 0]) >= GUIDE_ZONE).astype(np.float32)


def margin(obs: np.ndarray) -> np.ndarray:
    return np.abs(obs[:, 0]) - GUIDE_ZONE


def guide_action(obs: np.ndarray) -> np.ndarray:
    return -np.sign(obs[:, :1]).astype(np.float32)


def guide() -> FunctionGuide:
    return FunctionGuide(guide_action, confidence, obs_dim=1, action_dim=1, name="dodge_guide")


class DodgeEnv(RLLGEnv):
    """Observation ``(x,)``; action: velocity in [−1, 1] × 0.1; reward ``x`` a step."""

    metadata = {"render_modes": []}

    def __init__(self, *, render_mode=None, guide="default"):
        super().__init__(render_mode=render_mode, guide=guide)
        self.observation_space = spaces.Box(-2.0, 2.0, (1,), np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, (1,), np.float32)
        self._setup_guide()

    def _reset(self, options):
        self.x = float(self.np_random.uniform(-0.3, 0.3))
        return np.array([self.x], dtype=np.float32)

    def _step(self, action):
        self.x = float(np.clip(self.x + SPEED * action[0] + 0.01 * self.np_random.normal(), -2.0, 2.0))
        obs = np.array([self.x], dtype=np.float32)
        if abs(self.x) > EDGE:
            return obs, VIOLATION_REWARD, True, False, 1.0
        return obs, self.x, False, False, 0.0


TASK = register_task(declare(
    DodgeEnv,
    id="Toy/Dodge-v0",
    name="dodge",
    kind="safety",
    max_episode_steps=50,
    confidence=confidence,
    margin=margin,
    guides={"default": GuideEntry(f"{__name__}:guide", "full speed towards the centre where |x| >= 0.7")},
    agents=AgentDefaults(hidden=(16, 16), replay_size=10_000, epochs=20, phi=0.5),
))


class SealedGuide(FunctionGuide):
    """A guide that refuses to be pickled (as one holding a native handle would)."""

    def __getstate__(self):
        raise TypeError("a sealed guide cannot be pickled")


def sealed_guide() -> SealedGuide:
    return SealedGuide(guide_action, confidence, obs_dim=1, action_dim=1, name="sealed_guide")
