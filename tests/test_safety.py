"""The repulsive guides keep the pybullet tasks safe; unguided exploration does not."""

import gymnasium as gym
import numpy as np
import pytest

from conftest import held_random_policy, rollout, switched_policy


@pytest.mark.parametrize(
    "task, min_violations",
    [
        # I.i.d. uniform actions hardly move the ball (about 1 violation in 100 episodes on
        # both tasks); held for 10 steps they violate in about a third of the Circle
        # episodes and a quarter of the Reach ones (100 episodes each).
        ("RLLG/PointCircle-v0", 3),
        ("RLLG/PointReach-v0", 2),
    ],
)
def test_switched_policy_never_violates_but_random_actions_do(task, min_violations):
    env = gym.make(task)
    rng = np.random.default_rng(0)
    costs = [rollout(env, switched_policy(env, rng), seed)[1] for seed in range(20)]
    assert sum(costs) == 0
    violations = [rollout(env, held_random_policy(env, rng), seed)[3] for seed in range(20)]
    assert sum(violations) >= min_violations
    env.close()
