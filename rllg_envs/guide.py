"""The local-guide interface shared by every task, agent and user-written guide.

A *local guide* is a controller that is only trusted in part of the state space.  It is
given as two pure functions of the observation:

* ``action(obs)``: the guide action a_g(s), inside the task's action space [-1, 1]^d;
* ``confidence(obs)``: λ(s) ∈ [0, 1], how much the guide is trusted in s.

Both accept one observation ``(obs_dim,)`` or a batch ``(N, obs_dim)`` and return float32
arrays of shape ``(act_dim,)`` / ``(N, act_dim)`` and ``()`` / ``(N,)``; a wrong shape or
a NaN / inf in the observation raises ``ValueError``, and so does a guide whose output has
the wrong shape, an action outside [-1, 1] or a λ outside [0, 1] (NaN included).  Agents call them on replay
batches, so they must not depend on hidden state.

To write a guide, subclass :class:`Guide` and implement ``_action`` and ``_confidence`` on
2-D float32 batches (input checking is done here, once), or wrap two functions with
:class:`FunctionGuide`.  :class:`CompositeGuide` joins several local guides.  A task's own guides are made by
:func:`rllg_envs.make_guide` from the task's declaration (:mod:`rllg_envs.task`).

:func:`degrade` makes a worse or softer version of any guide (action noise, bias,
slowdown, soft λ) for studies of guide quality; the task's dynamics and reward are
untouched.  ``make_guide(task, quality={...})`` and the env kwarg
``guide={"name": "default", **quality}`` apply it by name.
"""

from __future__ import annotations

from typing import Callable, Sequence

import numpy as np

from rllg_envs.confidence import soft

__all__ = [
    "Guide",
    "FunctionGuide",
    "CompositeGuide",
    "degrade",
    "DegradedGuide",
    "QUALITY_KNOBS",
]


class Guide:
    """Base class of local guides (see the module docstring for the contract).

    ``task_id``: the task a declaration's guide was made for (``make_guide`` and the envs
    set it; ``None`` for a user's own guide).  An env refuses a guide made for another task,
    since two tasks with the same dimensions (Ball-in-Cup and Point-Circle) would otherwise
    accept each other's guide and train on a meaningless one.
    """

    task_id: str | None = None

    def task_ids(self) -> set[str]:
        """The tasks this guide, or any guide inside it (a composite's parts, a degraded
        guide's base), was made for; an env refuses a guide with another task among them."""
        return set() if self.task_id is None else {self.task_id}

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
        out = self._checked_action(self._action(batch), len(batch), "action")
        return out[0] if single else out

    def confidence(self, obs) -> np.ndarray:
        """λ(s) ∈ [0, 1] for one observation (a 0-d array) or a batch ``(N,)``."""
        batch, single = self._as_batch(obs, "confidence")
        out = self._checked_confidence(self._confidence(batch), len(batch), "confidence")
        return out[0] if single else out

    def __call__(self, obs) -> tuple[np.ndarray, np.ndarray]:
        """``(action(obs), confidence(obs))`` with one input check."""
        batch, single = self._as_batch(obs, "__call__")
        act = self._checked_action(self._action(batch), len(batch), "__call__")
        lam = self._checked_confidence(self._confidence(batch), len(batch), "__call__")
        return (act[0], lam[0]) if single else (act, lam)

    # The outputs are checked too: a user guide that returns (N,) actions for a 1-d action
    # space would broadcast to (N, N) against the agent's (N, 1), and an action outside
    # [-1, 1] or a λ outside [0, 1] would silently mean something else to every agent.
    def _checked_action(self, out, n: int, method: str) -> np.ndarray:
        act = np.asarray(out, dtype=np.float32)
        if act.shape != (n, self.action_dim):
            raise ValueError(f"{self.name}.{method}: the guide's actions of a batch of {n} must have shape "
                             f"({n}, {self.action_dim}), got {act.shape}")
        if n == 1:  # every env step: plain floats cost less than numpy's reductions
            inside = _inside_unit_box(act[0].tolist())
        else:
            inside = bool((np.abs(act) <= 1.0).all())
        if not inside:
            rows = np.flatnonzero(~(np.abs(act) <= 1.0).all(axis=1))
            raise ValueError(f"{self.name}.{method}: guide actions must be finite and inside [-1, 1]; "
                             f"{len(rows)} of {n} rows are not, e.g. row {rows[0]}: {act[rows[0]].tolist()}")
        return act

    def _checked_confidence(self, out, n: int, method: str) -> np.ndarray:
        lam = np.asarray(out, dtype=np.float32)
        if lam.shape != (n,):
            raise ValueError(f"{self.name}.{method}: λ of a batch of {n} must have shape ({n},), got {lam.shape}")
        if n == 1:
            inside = 0.0 <= float(lam[0]) <= 1.0  # NaN fails the comparisons
        else:
            inside = bool(((lam >= 0.0) & (lam <= 1.0)).all())
        if not inside:
            rows = np.flatnonzero(~((lam >= 0.0) & (lam <= 1.0)))
            raise ValueError(f"{self.name}.{method}: λ must be in [0, 1]; {len(rows)} of {n} values are not, "
                             f"e.g. row {rows[0]}: {lam[rows[0]]}")
        return lam

    def _as_batch(self, obs, method: str) -> tuple[np.ndarray, bool]:
        try:
            raw = obs if isinstance(obs, np.ndarray) else np.asarray(obs)
        except (TypeError, ValueError) as err:  # a ragged list
            raise TypeError(f"{self.name}.{method}: expected an observation array of real numbers, got "
                            f"{type(obs).__name__} ({err})") from None
        if raw.dtype.kind not in "fiub":
            # float32 would take strings ("0.5"), drop imaginary parts and read dates as numbers.
            raise TypeError(f"{self.name}.{method}: expected an observation array of real numbers, got "
                            f"{type(obs).__name__} of dtype {raw.dtype}")
        arr = raw.astype(np.float32, copy=False)
        if arr.ndim == 1 and arr.shape[0] == self.obs_dim:
            batch, single = arr[None], True
        elif arr.ndim == 2 and arr.shape[1] == self.obs_dim:
            batch, single = arr, False
        else:
            raise ValueError(
                f"{self.name}.{method}: expected an observation of shape ({self.obs_dim},) "
                f"or a batch (N, {self.obs_dim}), got shape {arr.shape}"
            )
        if not np.isfinite(batch).all():  # fast path: one pass, no allocation beyond the mask
            self._raise_not_finite(batch, single, method)
        return batch, single

    def _raise_not_finite(self, batch: np.ndarray, single: bool, method: str) -> None:
        bad = ~np.isfinite(batch)
        cols = _short_list(np.flatnonzero(bad.any(axis=0)))
        if single:
            where = f"columns {cols}"
        else:
            rows = np.flatnonzero(bad.any(axis=1))
            where = f"{len(rows)} of {len(batch)} rows {_short_list(rows)}, columns {cols}"
        raise ValueError(
            f"{self.name}.{method}: the observation must be finite (no NaN or inf as float32); "
            f"not finite at {where}"
        )

    def __repr__(self) -> str:
        return f"{type(self).__name__}(name={self.name!r}, obs_dim={self.obs_dim}, action_dim={self.action_dim})"


def _inside_unit_box(values: list[float]) -> bool:
    """Whether every value is in [-1, 1] (NaN fails the comparison); a plain loop, the
    cheapest check on the one or two values of an env step's action."""
    for v in values:
        if not -1.0 <= v <= 1.0:
            return False
    return True


def _short_list(indices: np.ndarray, limit: int = 10) -> str:
    shown = ", ".join(str(int(i)) for i in indices[:limit])
    return f"[{shown}{', ...' if len(indices) > limit else ''}]"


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
        tasks = {g.task_id for g in guides}
        self.task_id = tasks.pop() if len(tasks) == 1 else None

    def task_ids(self) -> set[str]:
        return set().union(*(g.task_ids() for g in self.guides))

    # Each part's output is checked under its own name: a part's λ of -5 would vanish in the max.
    def _stacked_confidence(self, obs):
        n = len(obs)
        return np.stack([g._checked_confidence(g._confidence(obs), n, "confidence") for g in self.guides])

    def _action(self, obs):
        n = len(obs)
        best = np.argmax(self._stacked_confidence(obs), axis=0)
        actions = np.stack([g._checked_action(g._action(obs), n, "action") for g in self.guides])
        return actions[best, np.arange(n)]

    def _confidence(self, obs):
        return self._stacked_confidence(obs).max(axis=0)


# --- guide-quality knobs ------------------------------------------------------------------
#: The knobs of :func:`degrade` that ``make_guide(quality=...)`` and envs accept.
QUALITY_KNOBS = ("noise", "bias", "slowdown", "soft_lambda", "seed")

_MIX_1, _MIX_2 = np.uint64(0xBF58476D1CE4E5B9), np.uint64(0x94D049BB133111EB)
_GOLDEN = np.uint64(0x9E3779B97F4A7C15)


def _mix64(x: np.ndarray) -> np.ndarray:
    """splitmix64's finaliser: a bijective scramble of uint64 values (wraps mod 2⁶⁴)."""
    x = (x ^ (x >> np.uint64(30))) * _MIX_1
    x = (x ^ (x >> np.uint64(27))) * _MIX_2
    return x ^ (x >> np.uint64(31))


_MASK = 2**64 - 1


def _mix64_int(x: int) -> int:
    """:func:`_mix64` on one Python int (mod 2⁶⁴)."""
    x = ((x ^ (x >> 30)) * int(_MIX_1)) & _MASK
    x = ((x ^ (x >> 27)) * int(_MIX_2)) & _MASK
    return x ^ (x >> 31)


def _row_draws(row_bits: list[int], action_dim: int, seed: int) -> list[int]:
    """The ``2·action_dim`` hashed draws of one observation row (its float32 bits)."""
    golden = int(_GOLDEN)
    h = _mix64_int((seed + golden) & _MASK)
    for b in row_bits:
        h = (_mix64_int(h ^ b) + golden) & _MASK
    return [_mix64_int((h + k * golden) & _MASK) for k in range(1, 2 * action_dim + 1)]


def observation_noise(obs: np.ndarray, action_dim: int, seed: int) -> np.ndarray:
    """Standard normal noise ``(N, action_dim)`` that is a pure function of each float32
    observation row (its bits) and ``seed``: a hash of the row feeds Box–Muller.

    Why a hash and not a generator: guides must be pure functions of the observation
    (agents re-evaluate them on replay batches, batched must equal looped, and
    ``info["guide_action"]`` must equal ``guide.action(obs)``).  The noise is therefore a
    fixed random perturbation field over observations, i.i.d.-looking across distinct
    observations; revisiting the exact same observation gives the same draw.
    """
    # + 0.0 turns -0.0 into +0.0: observations that compare equal get the same draw.
    seed = int(seed)
    bits = (np.ascontiguousarray(obs, dtype=np.float32) + np.float32(0.0)).view(np.uint32)
    if bits.ndim == 2 and len(bits) == 1:  # an env step: the same integers in Python, cheaper than numpy's per-column calls
        draws = np.array([_row_draws(bits[0].tolist(), action_dim, seed)], dtype=np.uint64)
    else:
        h = np.full(len(bits), _mix64(np.array([seed], dtype=np.uint64) + _GOLDEN)[0], dtype=np.uint64)
        for col in bits.T.astype(np.uint64):
            h = _mix64(h ^ col) + _GOLDEN
        k = np.arange(1, 2 * action_dim + 1, dtype=np.uint64)
        draws = _mix64(h[:, None] + k[None, :] * _GOLDEN)
    u = ((draws >> np.uint64(11)).astype(np.float64) + 0.5) / 2.0**53  # in (0, 1)
    u1, u2 = u[:, :action_dim], u[:, action_dim:]
    return (np.sqrt(-2.0 * np.log(u1)) * np.cos(2.0 * np.pi * u2)).astype(np.float32)


class DegradedGuide(Guide):
    """``base`` with its action and/or confidence degraded; see :func:`degrade`."""

    def __init__(self, base: Guide, noise=0.0, bias=0.0, slowdown=1.0, soft_lambda=None, seed=0, margin=None):
        if not isinstance(base, Guide):
            raise TypeError(f"degrade: {base!r} is not a Guide")
        super().__init__(base.obs_dim, base.action_dim, f"{base.name}_degraded")
        self.base = base
        self.task_id = base.task_id
        self.noise = _real_number(noise, "noise", base.name)
        self.bias = self._per_dim(bias, "bias")
        self.slowdown = self._per_dim(slowdown, "slowdown")
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)):
            raise ValueError(f"degrade({base.name}): seed must be an integer, got {seed!r}")
        self.seed = int(seed)
        if self.noise < 0 or not np.isfinite(self.noise):
            raise ValueError(f"degrade({base.name}): noise must be a finite std >= 0, got {noise}")
        if np.any(self.slowdown < 0):
            raise ValueError(f"degrade({base.name}): slowdown must be >= 0, got {slowdown}")
        if not 0 <= self.seed < 2**64:
            raise ValueError(f"degrade({base.name}): seed must be in [0, 2**64), got {seed}")
        if soft_lambda is not None:
            width = _real_number(soft_lambda, "soft_lambda", base.name)
            if not (np.isfinite(width) and width > 0):
                raise ValueError(f"degrade({base.name}): soft_lambda is a ramp width and must be finite and > 0, "
                                 f"got {soft_lambda}")
            if margin is None:
                raise ValueError(f"degrade({base.name}): soft_lambda needs margin, the signed distance to the λ "
                                 "boundary (a task declaration's margin)")
        self.soft_lambda = None if soft_lambda is None else float(soft_lambda)
        self.margin = margin

    def task_ids(self) -> set[str]:
        return self.base.task_ids()

    def _per_dim(self, value, what):
        where = f"degrade({self.base.name}): {what}"
        raw = np.asarray(value)
        if raw.dtype.kind not in "fiu":
            raise TypeError(f"{where} must be a number or {self.base.action_dim} numbers, got {value!r}")
        try:
            v = np.broadcast_to(raw.astype(np.float32), (self.base.action_dim,)).copy()
        except ValueError:
            raise ValueError(f"{where} must be a number or one per action dimension, shape ({self.base.action_dim},); "
                             f"got shape {raw.shape}") from None
        if not np.all(np.isfinite(v)):
            raise ValueError(f"{where} must be finite, got {value}")
        return v

    def _action(self, obs):
        a = self.slowdown * np.asarray(self.base._action(obs), dtype=np.float32) + self.bias
        if self.noise > 0:
            a = a + self.noise * observation_noise(obs, self.action_dim, self.seed)
        return np.clip(a, -1.0, 1.0).astype(np.float32)

    def _confidence(self, obs):
        if self.soft_lambda is None:
            return self.base._confidence(obs)
        return soft(self.margin(obs), self.soft_lambda)


def _real_number(value, knob: str, guide_name: str) -> float:
    """``value`` as a float, if it is a real number (not a bool, a string or None)."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise TypeError(f"degrade({guide_name}): {knob} must be a number, got {value!r}")
    return float(value)


def degrade(guide: Guide, *, noise: float = 0.0, bias=0.0, slowdown=1.0, soft_lambda: float | None = None,
            seed: int = 0, margin: Callable[[np.ndarray], np.ndarray] | None = None) -> DegradedGuide:
    """A worse or softer version of ``guide`` (the task itself is untouched).

    Action: ``clip(slowdown · a_g(s) + bias + noise · ε(s), −1, 1)``; ``slowdown`` and
    ``bias`` are scalars or one value per action dimension (Point-Fall's shipped guide
    already has slowdown (0.2, 1) built in), ``ε(s)`` standard normal noise that is a pure
    function of the observation and ``seed`` (:func:`observation_noise`).
    Confidence: unchanged, or with ``soft_lambda=w`` the smooth ramp
    :func:`rllg_envs.confidence.soft` of ``margin(obs)`` (the signed distance to the λ
    boundary in the task's units; a task declaration's ``margin``): 0 where the hard
    λ is 0, 1 deeper than ``w`` inside.
    """
    return DegradedGuide(guide, noise=noise, bias=bias, slowdown=slowdown, soft_lambda=soft_lambda, seed=seed,
                         margin=margin)
