"""The one episode loop: every place that runs whole episodes runs them through here.

:func:`run_episodes` plays one episode on each of several envs in lockstep, so a policy
acts on a batch (the agents' evaluation: one network call for all envs); one env is the
batch of one.  It serves the agents' evaluation, the third-party protocol, the guide
recipes, the reference-score script, ``rllg rollouts`` and the tests.

A *batched policy* is ``act(obs, infos, steps) -> actions`` or ``-> (actions, guided)``:
``obs`` ``(N, obs_dim)`` are the observations of the envs still running, ``infos`` their
latest ``info`` dicts, ``steps`` ``(N,)`` how many steps each has taken in its episode;
``guided`` ``(N,)`` (or ``None``) says where the guide chose the action.  :func:`each`
turns a one-observation policy ``policy(obs, info) -> action`` into a batched one.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np

#: λ at or above which the switched policy hands control to the guide (the agents' λ⁻).
LAMBDA_THRESHOLD = 0.5


@dataclass
class Episode:
    """What one episode gave."""

    ret: float  # the undiscounted return
    steps: int
    violations: int  # steps with info["cost"] > 0
    guided: float  # steps where the guide acted (NaN where the policy does not say)
    terminated: bool  # ended by the task (not by its time limit or max_steps)


def run_episodes(envs: Sequence, act: Callable, seeds: Sequence[int | None], *,
                 on_step: Callable | None = None, max_steps: int | None = None) -> list[Episode]:
    """One episode on each of ``envs`` (reset with ``seeds``), in lockstep.

    Each step the running envs are stepped in order with the actions ``act`` gives for
    them; ``on_step(i, obs, reward, info)`` (optional) sees every transition of env ``i``.
    ``max_steps`` cuts episodes short (``terminated`` stays False there).
    """
    n = len(envs)
    if len(seeds) != n:
        raise ValueError(f"run_episodes: {n} envs but {len(seeds)} seeds")
    first = [env.reset(seed=seed) for env, seed in zip(envs, seeds)]
    obs = np.stack([o for o, _ in first])
    infos = [info for _, info in first]
    returns = np.zeros(n)
    steps = np.zeros(n, dtype=np.int64)
    violations = np.zeros(n, dtype=np.int64)
    guided = np.zeros(n)
    terminated = np.zeros(n, dtype=bool)
    active = np.ones(n, dtype=bool)
    while active.any():
        idx = np.flatnonzero(active)
        out = act(obs[idx], [infos[i] for i in idx], steps[idx])
        actions, chose = out if isinstance(out, tuple) else (out, None)
        guided[idx] += np.nan if chose is None else np.asarray(chose, dtype=float)
        for j, i in enumerate(idx):
            o, r, term, trunc, info = envs[i].step(actions[j])
            obs[i], infos[i] = o, info
            returns[i] += r
            steps[i] += 1
            violations[i] += int(info.get("cost", 0.0) > 0)
            if on_step is not None:
                on_step(i, o, r, info)
            if term or trunc or (max_steps is not None and steps[i] >= max_steps):
                active[i] = False
                terminated[i] = bool(term)
    return [Episode(float(returns[i]), int(steps[i]), int(violations[i]), float(guided[i]), bool(terminated[i]))
            for i in range(n)]


def each(policy: Callable) -> Callable:
    """A batched policy from a one-observation ``policy(obs, info) -> action``."""

    def act(obs, infos, steps):
        return np.stack([np.asarray(policy(o, info), dtype=np.float32) for o, info in zip(obs, infos)])

    return act


def switched_policy(action_space, rng: np.random.Generator, threshold: float = LAMBDA_THRESHOLD) -> Callable:
    """The guide-switched policy, batched: the env's guide action (``info["guide_action"]``)
    where its λ (``info["lambda"]``) is at least ``threshold``, else a uniform random action
    drawn from ``rng`` (only for those rows, in order, so one env reproduces step by step)."""
    low, high = action_space.low, action_space.high

    def act(obs, infos, steps):
        trusted = np.array([info["lambda"] >= threshold for info in infos])
        actions = np.empty((len(obs),) + action_space.shape, dtype=np.float32)
        for j, info in enumerate(infos):
            actions[j] = info["guide_action"] if trusted[j] else rng.uniform(low, high).astype(np.float32)
        return actions, trusted

    return act


def uniform_policy(action_space, rng: np.random.Generator) -> Callable:
    """Uniform random actions from ``rng``, batched."""

    def act(obs, infos, steps):
        return np.stack([rng.uniform(action_space.low, action_space.high).astype(np.float32) for _ in obs])

    return act
