"""What every RLLG environment shares: reset / step skeleton, guide bookkeeping, action checks, pickling."""

from __future__ import annotations

from typing import Any, ClassVar

import gymnasium as gym
import numpy as np

from rllg_envs.guide import Guide
from rllg_envs.task import TaskSpec, UnknownGuideError


class RLLGEnv(gym.Env):
    """Base class of the six tasks.

    Subclasses are declared with :func:`rllg_envs.task.declare` (which sets ``task``, the
    declaration, and ``task_id``), build ``action_space`` / ``observation_space`` and
    implement :meth:`_reset` and :meth:`_step`; :meth:`reset` and :meth:`step` here seed
    the generator, check the action, refuse a step before the first reset
    (``RuntimeError`` from the env itself, the same for every task; through ``gym.make``
    Gymnasium's order check raises ``gymnasium.error.ResetNeeded`` first) and fill ``info``.  ``info`` always holds ``"cost"``; unless the
    guide is switched off (``guide=None``) it also holds ``"lambda"`` (λ of the returned
    observation) and ``"guide_action"`` (a_g of it), on reset and on every step.

    ``guide`` is a guide name of :func:`rllg_envs.available_guides`, a
    :class:`~rllg_envs.guide.Guide` instance, ``None``, or a JSON-serialisable dict
    ``{"name": "default", "noise": 0.1, "bias": 0.0, "slowdown": 1.0, "soft_lambda":
    0.05, "seed": 0}``: the named guide degraded by the guide-quality knobs of
    :func:`rllg_envs.guide.degrade` (``name`` defaults to ``"default"``; every knob is
    optional).  The knobs change only ``info["guide_action"]`` / ``info["lambda"]``,
    never the dynamics or the reward.  Named guides come from the env's own declaration.

    Pickling rebuilds the env from its constructor arguments and restores its generator
    (its seed, and the spaces' generators once seeded) and simulator state, so a pickled
    env continues its episode exactly.
    """

    task: ClassVar[TaskSpec]
    task_id: ClassVar[str]
    #: Whether an episode is in progress (reset() has been called); step() needs one.
    _started: bool = False

    def __init__(self, *, render_mode: str | None = None, guide: str | Guide | None = "default", **init_kwargs):
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"{self.task_id}: render_mode={render_mode!r} not supported; use one of {self.metadata['render_modes']} or None"
            )
        self.render_mode = render_mode
        self._init_kwargs = dict(render_mode=render_mode, guide=guide, **init_kwargs)
        self._guide_spec = guide

    # --- guide ------------------------------------------------------------------
    def _setup_guide(self) -> None:
        """Resolve the guide; call once the spaces exist."""
        guide = self._guide_spec
        obs_dim, act_dim = self.observation_space.shape[0], self.action_space.shape[0]
        self.guide: Guide | None = None
        if guide is None:
            return
        if isinstance(guide, dict):
            knobs = dict(guide)
            name = knobs.pop("name", "default")
            if not isinstance(name, str):
                raise TypeError(f"{self.task_id}: guide['name'] must be a guide name, got {name!r}")
            self.guide = self._named_guide(name, knobs)
        elif isinstance(guide, str):
            self.guide = self._named_guide(guide, None)
        elif isinstance(guide, Guide):
            self.guide = guide
        else:
            raise TypeError(
                f"{self.task_id}: guide must be a guide name, a Guide, a dict of guide-quality knobs or None, "
                f"got {type(guide).__name__}"
            )
        self.check_guide(self.guide)
        if (self.guide.obs_dim, self.guide.action_dim) != (obs_dim, act_dim):
            raise ValueError(
                f"{self.task_id}: guide {self.guide.name} expects obs_dim={self.guide.obs_dim}, "
                f"action_dim={self.guide.action_dim}; this task has {obs_dim}, {act_dim}"
            )

    def check_guide(self, guide: Guide) -> None:
        """Refuse a guide made for another task (Ball-in-Cup's and Point-Circle's guides have
        the same dimensions).  A task made from this env class, or from a class this env
        derives from, is this task (a variant, or a second declaration of it)."""
        for tag in sorted(guide.task_ids()):
            if tag != self.task_id and not self._is_made_like_this(tag):
                raise ValueError(
                    f"{self.task_id}: guide {guide.name} was made for {tag}, not this task; pass "
                    f"guide='default', make_guide() of this task, your own Guide, or None"
                )

    def _is_made_like_this(self, task_id: str) -> bool:
        """Whether Gymnasium's registration of ``task_id`` makes this env's class or a base of it."""
        try:
            entry_point = gym.spec(task_id).entry_point
            cls = gym.envs.registration.load_env_creator(entry_point) if isinstance(entry_point, str) else entry_point
        except (gym.error.Error, ImportError, AttributeError, ValueError):
            return False
        return isinstance(cls, type) and isinstance(self, cls)

    def _named_guide(self, name: str, knobs: dict | None) -> Guide:
        """The declaration's guide ``name``; a mistake names the argument the user gave."""
        try:
            return self.task.guide(name, quality=knobs)
        except UnknownGuideError as err:
            raise UnknownGuideError(f"{self.task_id}: guide={self._guide_spec!r}: {err}") from None

    def _guide_info(self, obs: np.ndarray, cost: float) -> dict[str, Any]:
        info: dict[str, Any] = {"cost": cost}
        if self.guide is None:
            return info
        batch = obs[None]
        # The internals, without the input check (obs is ours, of the right shape and dtype);
        # their outputs are checked, since a user's guide may return anything.
        guide = self.guide
        info["lambda"] = float(guide._checked_confidence(guide._confidence(batch), 1, "confidence")[0])
        info["guide_action"] = guide._checked_action(guide._action(batch), 1, "action")[0]
        return info

    # --- Gymnasium API ------------------------------------------------------------
    def _is_closed(self) -> bool:
        """Whether ``close()`` released the simulator (the bridges say; a kinematic task never is)."""
        return False

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        if self._is_closed():
            raise RuntimeError(f"{self.task_id}: reset() on a closed env; make a new one with gym.make")
        super().reset(seed=seed)
        self._started = False  # a reset that raises leaves no episode to step
        obs = self._reset(options)
        self._started = True
        return obs, self._guide_info(obs, 0.0)

    def step(self, action):
        if not self._started:
            raise RuntimeError(f"{self.task_id}: step() called before reset(); call reset() first")
        if self._is_closed():
            raise RuntimeError(f"{self.task_id}: step() on a closed env; make a new one with gym.make")
        obs, reward, terminated, truncated, cost = self._step(self._check_action(action))
        return obs, reward, terminated, truncated, self._guide_info(obs, cost)

    def _reset(self, options: dict | None) -> np.ndarray:
        """Start an episode from ``self.np_random`` (already seeded); the first observation."""
        raise NotImplementedError

    def _step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, float]:
        """One step of a checked float64 action: ``(obs, reward, terminated, truncated, cost)``."""
        raise NotImplementedError

    # --- actions ----------------------------------------------------------------
    def _check_action(self, action) -> np.ndarray:
        """The action as float64, clipped to [-1, 1]; NaN/inf, a wrong shape or anything but
        real numbers (complex, strings, bools: a cast would drop or invent a value) is an error."""
        a = np.asarray(action)
        if a.dtype.kind not in "fiu":
            raise ValueError(f"{self.task_id}: action must be real numbers, got dtype {a.dtype}: {action!r}")
        a = a.astype(np.float64, copy=False)
        if a.shape != self.action_space.shape:
            raise ValueError(f"{self.task_id}: action must have shape {self.action_space.shape}, got {a.shape}")
        # Fast path on plain floats (numpy reductions cost more than the check on 1-2
        # values); NaN fails the comparison and takes the slow path.
        for v in a.tolist():
            if not -1.0 <= v <= 1.0:
                break
        else:
            return a
        if not np.isfinite(a).all():
            raise ValueError(f"{self.task_id}: action must be finite, got {a.tolist()}")
        return np.clip(a, -1.0, 1.0)

    # --- pickling ----------------------------------------------------------------
    def _get_sim_state(self) -> Any:
        """Simulator and episode state needed to continue an episode (subclasses)."""
        return None

    def _set_sim_state(self, state: Any) -> None:
        pass

    def __getstate__(self):
        if self._is_closed():
            raise RuntimeError(f"{self.task_id}: a closed env cannot be pickled (its simulator is gone); "
                               "pickle it before close(), or make a new one with gym.make")
        rng = self._np_random.bit_generator.state if self._np_random is not None else None
        spaces = {name: space._np_random.bit_generator.state for name, space in
                  (("action_space", self.action_space), ("observation_space", self.observation_space))
                  if getattr(space, "_np_random", None) is not None}  # only once seeded or sampled
        return {
            "init_kwargs": self._init_kwargs,
            "np_random": rng,
            # Without it, reading np_random_seed on the copy would reseed its generator.
            "np_random_seed": getattr(self, "_np_random_seed", None),
            "space_rngs": spaces,
            "sim": self._get_sim_state(),
            "started": self._started,
        }

    @staticmethod
    def _generator(state: dict) -> np.random.Generator:
        bit_generator = getattr(np.random, state["bit_generator"])()
        bit_generator.state = state
        return np.random.Generator(bit_generator)

    def __setstate__(self, state):
        self.__init__(**state["init_kwargs"])
        if state["np_random"] is not None:
            self._np_random = self._generator(state["np_random"])
            if state.get("np_random_seed") is not None:
                self._np_random_seed = state["np_random_seed"]
        for name, rng in state.get("space_rngs", {}).items():
            getattr(self, name)._np_random = self._generator(rng)
        if state["sim"] is not None:
            self._set_sim_state(state["sim"])
        self._started = state.get("started", state["sim"] is not None)
