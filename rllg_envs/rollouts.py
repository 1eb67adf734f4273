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
from rllg_envs.episodes import LAMBDA_THRESHOLD, run_episodes, switched_policy, uniform_policy
from rllg_envs.registration import make_guide

POLICIES = ("random", "switched", "guide")


@dataclass
class RolloutStats:
    task: str
    policy: str
    returns: list[float]
    violations: int
    guide_share: float  # share of steps with λ = 1 (>= threshold)
    steps: int
    guide: str = "default"  # the task's guide that ``switched`` and ``guide`` follow

    @property
    def mean(self) -> float:
        return float(np.mean(self.returns))

    @property
    def std(self) -> float:
        return float(np.std(self.returns))


def run_policy(task: str, policy: str, episodes: int, seed: int, guide: str = "default") -> RolloutStats:
    """``episodes`` seeded episodes (reset seeds ``seed``, ``seed + 1``, ...) of one policy;
    ``guide`` names the task's guide that ``switched`` and ``guide`` follow (e.g.
    Point-Reach's ``"navigator"``)."""
    if policy not in POLICIES:
        raise ValueError(f"unknown policy {policy!r};{did_you_mean(policy, POLICIES)} choose from {POLICIES}")
    if episodes < 1:
        raise ValueError(f"episodes must be >= 1, got {episodes}")
    # The random policy keeps the task's default guide too: it reports λ for the share.
    env = gym.make(task) if policy == "random" else gym.make(task, guide=make_guide(task, guide))
    rng = np.random.default_rng(seed)
    choose = {"switched": switched_policy(env.action_space, rng, LAMBDA_THRESHOLD),
              "random": uniform_policy(env.action_space, rng),
              "guide": lambda obs, infos, steps: np.stack([info["guide_action"] for info in infos])}[policy]

    def act(obs, infos, steps):  # the share is of λ >= threshold steps, whoever acts
        out = choose(obs, infos, steps)
        return (out[0] if isinstance(out, tuple) else out), [info["lambda"] >= LAMBDA_THRESHOLD for info in infos]

    # One env, episode after episode: one random stream, as the reference scores were measured.
    runs = [run_episodes([env], act, [seed + episode])[0] for episode in range(episodes)]
    env.close()
    steps = sum(e.steps for e in runs)
    return RolloutStats(task, policy, [e.ret for e in runs], sum(e.violations for e in runs),
                        sum(e.guided for e in runs) / steps, steps, guide)


def report(tasks, episodes: int = 5, seed: int = 0, policies=POLICIES, guide: str = "default") -> list[RolloutStats]:
    """Run every policy on every task (``guide``: the guide name, on every task)."""
    stats = []
    for task in tasks:
        for policy in policies:
            stats.append(run_policy(task, policy, episodes, seed, guide))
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
        policy = s.policy if s.guide == "default" or s.policy == "random" else f"{s.policy} (`{s.guide}`)"
        lines.append(f"| {s.task} | {policy} | {s.mean:.1f} ± {s.std:.1f} | {s.violations} | {s.guide_share:.2f} |")
    return "\n".join(lines)
