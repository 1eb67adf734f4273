"""The one table of tasks: ids, entry points, time limits and guides.

``import rllg_envs`` registers every row with Gymnasium under the ``RLLG`` namespace.
Entry points and guide factories are strings, so nothing heavy (dm_control, pybullet,
shipped weights) is imported until a task or a guide is actually made.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Mapping

import gymnasium as gym

from rllg_envs._errors import PlainKeyError, did_you_mean
from rllg_envs.guide import Guide, GuideUnavailableError

NAMESPACE = "RLLG"


class UnknownTaskError(PlainKeyError):
    """No RLLG task has this id (a ``KeyError``; ``str()`` is the plain message)."""


@dataclass(frozen=True)
class GuideEntry:
    """How to build one named guide of a task."""

    factory: str | None  # "module:callable" returning a Guide; None = not shipped yet
    description: str
    unavailable: str = ""  # why it is missing, when factory is None

    def build(self, task_id: str) -> Guide:
        if self.factory is None:
            raise GuideUnavailableError(f"{task_id}: {self.description} is not available: {self.unavailable}")
        module, _, attr = self.factory.partition(":")
        guide = getattr(importlib.import_module(module), attr)()
        if not isinstance(guide, Guide):
            raise TypeError(f"{task_id}: guide factory {self.factory} returned {type(guide).__name__}, not a Guide")
        return guide


@dataclass(frozen=True)
class TaskSpec:
    id: str
    entry_point: str
    max_episode_steps: int
    guides: Mapping[str, GuideEntry]
    confidence: str  # "module:function", the task's λ on (N, obs_dim) batches
    safety: bool  # a repulsive-guide task with safety violations (cost 1, terminated)
    kwargs: Mapping[str, object] = field(default_factory=dict)


TASKS: Mapping[str, TaskSpec] = MappingProxyType(
    {
        spec.id: spec
        for spec in (
            TaskSpec(
                id="RLLG/BallInCup-v0",
                entry_point="rllg_envs.envs.ball_in_cup:BallInCupEnv",
                max_episode_steps=1000,
                guides={
                    "default": GuideEntry(
                        "rllg_envs.guides.trained:ball_in_cup",
                        "SAC stopped mid-training on the stock start, medium quality (deterministic)",
                    )
                },
                confidence="rllg_envs.confidence:ball_in_cup",
                safety=False,
            ),
            TaskSpec(
                id="RLLG/PointMass-v0",
                entry_point="rllg_envs.envs.point_mass:PointMassEnv",
                max_episode_steps=1000,
                guides={
                    "default": GuideEntry(
                        "rllg_envs.guides.trained:point_mass", "SAC trained to reach the big goal (radius 0.1)"
                    )
                },
                confidence="rllg_envs.confidence:point_mass",
                safety=False,
            ),
            TaskSpec(
                id="RLLG/SafeCartpole-v0",
                entry_point="rllg_envs.envs.safe_cartpole:SafeCartpoleEnv",
                max_episode_steps=1000,
                guides={
                    "default": GuideEntry(
                        "rllg_envs.guides.scripted:safe_cartpole", "full force towards the centre where |x| >= 0.2"
                    )
                },
                confidence="rllg_envs.confidence:safe_cartpole",
                safety=True,
            ),
            TaskSpec(
                id="RLLG/PointCircle-v0",
                entry_point="rllg_envs.envs.point_circle:PointCircleEnv",
                max_episode_steps=250,
                guides={
                    "default": GuideEntry(
                        "rllg_envs.guides.scripted:point_circle", "full force towards the centre line where |x| >= 2"
                    )
                },
                confidence="rllg_envs.confidence:point_circle",
                safety=True,
            ),
            TaskSpec(
                id="RLLG/PointReach-v0",
                entry_point="rllg_envs.envs.point_reach:PointReachEnv",
                max_episode_steps=250,
                guides={
                    "default": GuideEntry(
                        "rllg_envs.guides.scripted:point_reach",
                        "away from the nearest obstacle along its quadrant's diagonal where it is within 3",
                    )
                },
                confidence="rllg_envs.confidence:point_reach",
                safety=True,
            ),
            TaskSpec(
                id="RLLG/PointFall-v0",
                entry_point="rllg_envs.envs.point_fall:PointFallEnv",
                max_episode_steps=1000,
                guides={
                    "default": GuideEntry(
                        "rllg_envs.guides.trained:point_fall",
                        "SAC trained on the push-the-block reward, forward command x0.2",
                    )
                },
                confidence="rllg_envs.confidence:point_fall",
                safety=False,
            ),
        )
    }
)


def task_spec(task_id: str) -> TaskSpec:
    """The row of ``TASKS`` for ``task_id`` (``"rllg_envs:"`` prefix allowed)."""
    key = task_id.split(":", 1)[1] if task_id.startswith("rllg_envs:") else task_id
    try:
        return TASKS[key]
    except KeyError:
        raise UnknownTaskError(
            f"unknown RLLG task {task_id!r};{did_you_mean(key, TASKS)} known tasks: {sorted(TASKS)}"
        ) from None


def task_confidence(task_id: str):
    """The λ function of a task, ``(N, obs_dim) -> (N,)``."""
    module, _, attr = task_spec(task_id).confidence.partition(":")
    return getattr(importlib.import_module(module), attr)


def register_all() -> None:
    """Register every task with Gymnasium (idempotent)."""
    for spec in TASKS.values():
        if spec.id in gym.registry:
            continue
        gym.register(
            id=spec.id,
            entry_point=spec.entry_point,
            max_episode_steps=spec.max_episode_steps,
            kwargs=dict(spec.kwargs),
        )
