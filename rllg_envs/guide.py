"""The local-guide interface shared by every task, agent and user-written guide.

A *local guide* is a controller that is only trusted in part of the state space.  It is
given as two pure functions of the observation:

* ``action(obs)``: the guide action a_g(s), inside the task's action space [-1, 1]^d;
* ``confidence(obs)``: λ(s) ∈ [0, 1], how much the guide is trusted in s.

Both accept one observation ``(obs_dim,)`` or a batch ``(N, obs_dim)`` and return float32
arrays of shape ``(act_dim,)`` / ``(N, act_dim)`` and ``()`` / ``(N,)``.  Agents call them
on replay batches, so they must not depend on hidden state.

To write a guide, subclass :class:`Guide` and implement ``_action`` and ``_confidence`` on
2-D float32 batches (input checking is done here, once), or wrap two functions with
:class:`FunctionGuide`.  :class:`CompositeGuide` joins several local guides.
"""

from __future__ import annotations

from typing import Callable, Sequence

import numpy as np

__all__ = [
    "Guide",
    "FunctionGuide",
    "CompositeGuide",
    "GuideUnavailableError",
    "UnknownGuideError",
    "make_guide",
    "available_guides",
]


class GuideUnavailableError(LookupError):
    """A task's guide is known but is not shipped with this version of the package."""


class UnknownGuideError(KeyError):
    """The task has no guide of this name."""


class Guide:
    """Base class of local guides (see the module docstring for the contract)."""

    def __init__(self, obs_dim: int, action_dim: int, name: str = "guide"):
        if obs_dim < 1 or action_dim < 1:
            raise ValueError(f"{name}: obs_dim and action_dim must be positive, got {obs_dim}, {action_dim}")
        self.obs_dim = int(obs_dim)
        self.action_dim = int(action_dim)
        self.name = name

    # --- to implement -------------------------------------------------------------
    def _action(self, obs: np.ndarray) -> np.ndarray:
        """Guide actions of a checked ``(N, obs_dim)`` float32 batch, ``(N, action_dim)``."""
        raise NotImplementedError

    def _confidence(self, obs: np.ndarray) -> np.ndarray:
        """λ of a checked ``(N, obs_dim)`` float32 batch, ``(N,)`` in [0, 1]."""
        raise NotImplementedError

    # --- public, checked API ------------------------------------------------------
    def action(self, obs) -> np.ndarray:
        """a_g(s) for one observation or a batch; float32, inside [-1, 1]."""
        batch, single = self._as_batch(obs, "action")
        out = np.asarray(self._action(batch), dtype=np.float32)
        return out[0] if single else out

    def confidence(self, obs) -> np.ndarray:
        """λ(s) ∈ [0, 1] for one observation (a 0-d array) or a batch ``(N,)``."""
        batch, single = self._as_batch(obs, "confidence")
        out = np.asarray(self._confidence(batch), dtype=np.float32)
        return out[0] if single else out

    def __call__(self, obs) -> tuple[np.ndarray, np.ndarray]:
        """``(action(obs), confidence(obs))`` with one input check."""
        batch, single = self._as_batch(obs, "__call__")
        act = np.asarray(self._action(batch), dtype=np.float32)
        lam = np.asarray(self._confidence(batch), dtype=np.float32)
        return (act[0], lam[0]) if single else (act, lam)

    def _as_batch(self, obs, method: str) -> tuple[np.ndarray, bool]:
        arr = np.asarray(obs, dtype=np.float32)
        if arr.ndim == 1 and arr.shape[0] == self.obs_dim:
            return arr[None], True
        if arr.ndim == 2 and arr.shape[1] == self.obs_dim:
            return arr, False
        raise ValueError(
            f"{self.name}.{method}: expected an observation of shape ({self.obs_dim},) "
            f"or a batch (N, {self.obs_dim}), got shape {arr.shape}"
        )

    def __repr__(self) -> str:
        return f"{type(self).__name__}(name={self.name!r}, obs_dim={self.obs_dim}, action_dim={self.action_dim})"


class FunctionGuide(Guide):
    """A guide made of two batched functions ``(N, obs_dim) -> (N, act_dim)`` / ``(N,)``.

    The functions should be module-level (not lambdas) if the guide is to be pickled,
    e.g. to reach the workers of an async vector env.
    """

    def __init__(
        self,
        action_fn: Callable[[np.ndarray], np.ndarray],
        confidence_fn: Callable[[np.ndarray], np.ndarray],
        obs_dim: int,
        action_dim: int,
        name: str = "guide",
    ):
        super().__init__(obs_dim, action_dim, name)
        self.action_fn = action_fn
        self.confidence_fn = confidence_fn

    def _action(self, obs):
        return self.action_fn(obs)

    def _confidence(self, obs):
        return self.confidence_fn(obs)


class CompositeGuide(Guide):
    """Several local guides joined into one.

    The paper allows a guide made of local guides trusted on (ideally disjoint) regions.
    Here λ(s) is the highest confidence of the parts, and the action is that of the most
    confident part (the first one on ties).
    """

    def __init__(self, guides: Sequence[Guide], name: str = "composite"):
        guides = list(guides)
        if not guides:
            raise ValueError("CompositeGuide needs at least one guide")
        for g in guides:
            if not isinstance(g, Guide):
                raise TypeError(f"CompositeGuide: {g!r} is not a Guide")
            if (g.obs_dim, g.action_dim) != (guides[0].obs_dim, guides[0].action_dim):
                raise ValueError(
                    f"CompositeGuide: {g.name} has dims ({g.obs_dim}, {g.action_dim}), "
                    f"{guides[0].name} has ({guides[0].obs_dim}, {guides[0].action_dim})"
                )
        super().__init__(guides[0].obs_dim, guides[0].action_dim, name)
        self.guides = guides

    def _stacked_confidence(self, obs):
        return np.stack([np.asarray(g._confidence(obs), dtype=np.float32) for g in self.guides])

    def _action(self, obs):
        best = np.argmax(self._stacked_confidence(obs), axis=0)
        actions = np.stack([np.asarray(g._action(obs), dtype=np.float32) for g in self.guides])
        return actions[best, np.arange(len(obs))]

    def _confidence(self, obs):
        return self._stacked_confidence(obs).max(axis=0)


def _resolve(task) -> str:
    """A task id from an id string or an env instance (wrapped or not)."""
    if isinstance(task, str):
        return task
    spec = getattr(task, "spec", None)
    if spec is not None and getattr(spec, "id", None):
        return spec.id
    task_id = getattr(getattr(task, "unwrapped", task), "task_id", None)
    if task_id:
        return task_id
    raise TypeError(f"make_guide: expected a task id or an RLLG env, got {task!r}")


def available_guides(task) -> dict[str, str]:
    """Names of the guides of a task, each with a one-line description."""
    from rllg_envs.registration import task_spec

    return {name: g.description for name, g in task_spec(_resolve(task)).guides.items()}


def make_guide(task, name: str = "default") -> Guide:
    """The guide ``name`` of a task, given by id (``"RLLG/SafeCartpole-v0"``) or env."""
    from rllg_envs.registration import task_spec

    spec = task_spec(_resolve(task))
    if name not in spec.guides:
        raise UnknownGuideError(f"make_guide: task {spec.id} has no guide {name!r}; available: {sorted(spec.guides)}")
    return spec.guides[name].build(spec.id)
