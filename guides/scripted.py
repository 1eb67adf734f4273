"""Scripted (repulsive) guides of the three safety tasks.

Each factory returns a :class:`~rllg_envs.guide.Guide` whose action and confidence are
pure, batched numpy functions of the observation.
"""

from __future__ import annotations

import numpy as np

from rllg_envs import confidence
from rllg_envs.guide import FunctionGuide
from rllg_envs.layouts import REACH_OBS_DIM, PointCircleObs, SafeCartpoleObs


def _towards_zero(values: np.ndarray) -> np.ndarray:
    """-sign(v): full force towards 0 (0 at 0, where these guides are not trusted)."""
    return (-np.sign(values)).astype(np.float32)


def safe_cartpole_action(obs: np.ndarray) -> np.ndarray:
    """Full force towards the centre of the rail, a = -sign(x)."""
    return _towards_zero(obs[:, SafeCartpoleObs.X])[:, None]


def safe_cartpole() -> FunctionGuide:
    return FunctionGuide(
        safe_cartpole_action, confidence.safe_cartpole, len(SafeCartpoleObs), 1, name="safe_cartpole_guide"
    )


def point_circle_action(obs: np.ndarray) -> np.ndarray:
    """Full force towards the centre line x = 0, a = (-sign(x), 0)."""
    out = np.zeros((len(obs), 2), dtype=np.float32)
    out[:, 0] = _towards_zero(obs[:, PointCircleObs.X])
    return out


def point_circle() -> FunctionGuide:
    return FunctionGuide(point_circle_action, confidence.point_circle, len(PointCircleObs), 2, name="point_circle_guide")


def point_reach_action(obs: np.ndarray) -> np.ndarray:
    """Away from the nearest obstacle along its quadrant's diagonal, +1 on ties."""
    away = -confidence.nearest_obstacle_offset(obs)  # agent − obstacle
    return np.where(away >= 0.0, 1.0, -1.0).astype(np.float32)


def point_reach() -> FunctionGuide:
    return FunctionGuide(point_reach_action, confidence.point_reach, REACH_OBS_DIM, 2, name="point_reach_guide")
