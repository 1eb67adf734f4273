"""Guided-versus-unguided rollouts: what a task's guide is worth before any learning.

For every task, seeded episodes of three policies:

* ``random``: uniform actions in [-1, 1];
* ``switched``: the guide's action where λ(s) >= 0.5, uniform random elsewhere (the
  behaviour a guided agent starts from);
* ``guide``: the guide's action everywhere (its quality alone; for a local guide this is
  usually poor, it is only trusted where λ = 1).
"""

from __future__ import annotations

from dataclasses import dataclass

import gymnasium as gym
import numpy as np

from rllg_envs._errors import did_you_mean
from rllg_envs.registration import make_guide

POLICIES = ("random", "switched", "guide")
LAMBDA_THRESHOLD = 0.5


@dataclass
class RolloutStats:
    task: str
    policy: str
    returns: list[float]
    violations: int
    guide_share: float  # share of steps with λ = 1 (>= threshold)
    steps: int

    @property
    def mean(self) -> float:
        return float(np.mean(self.returns))

    @property
    def std(self) -> float:
        return float(np.std(self.returns))


def run_policy(task: str, policy: str, episodes: int, seed: int) -> RolloutStats:
    if policy not in POLICIES:
        raise ValueError(f"unknown policy {policy!r};{did_you_mean(policy, POLICIES)} choose from {POLICIES}")
    # The random policy keeps the task's default guide too: it reports λ for the share.
    env = gym.make(task) if policy == "random" else gym.make(task, guide=make_guide(task))
    rng = np.random.default_rng(seed)
    returns, violations, trusted, steps = [], 0, 0, 0
    for episode in range(episodes):
        obs, info = env.reset(seed=seed + episode)
        total, done = 0.0, False
        while not done:
            confident = info["lambda"] >= LAMBDA_THRESHOLD
            trusted += confident
            if policy == "guide" or (policy == "switched" and confident):
                action = info["guide_action"]
            else:
                action = rng.uniform(-1.0, 1.0, env.action_space.shape).astype(np.float32)
            obs, reward, terminated, truncated, info = env.step(action)
            total += reward
            violations += int(info["cost"] > 0)
            steps += 1
            done = terminated or truncated
        returns.append(total)
    env.close()
    return RolloutStats(task, policy, returns, violations, trusted / steps, steps)


def report(tasks, episodes: int = 5, seed: int = 0, policies=POLICIES) -> list[RolloutStats]:
    """Run every policy on every task."""
    stats = []
    for task in tasks:
        for policy in policies:
            stats.append(run_policy(task, policy, episodes, seed))
    return stats


def markdown(stats: list[RolloutStats], episodes: int, seed: int) -> str:
    lines = [
        f"Episodes per cell: {episodes}, seeds {seed}..{seed + episodes - 1}; "
        "guide share = steps with λ ≥ 0.5 / all steps.",
        "",
        "| task | policy | return (mean ± std) | violations | guide share |",
        "|---|---|---|---|---|",
    ]
    for s in stats:
        lines.append(f"| {s.task} | {s.policy} | {s.mean:.1f} ± {s.std:.1f} | {s.violations} | {s.guide_share:.2f} |")
    return "\n".join(lines)
