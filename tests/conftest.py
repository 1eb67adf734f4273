import os

# Offscreen MuJoCo rendering on machines without a display (set before dm_control loads).
os.environ.setdefault("MUJOCO_GL", "egl")

import gymnasium as gym  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

import rllg_envs  # noqa: E402

ALL_TASKS = sorted(rllg_envs.TASKS)


@pytest.fixture(params=ALL_TASKS)
def task_id(request):
    return request.param


def rollout(env, policy, seed, max_steps=None):
    """Run one episode; returns (total reward, total cost, steps, terminated)."""
    obs, info = env.reset(seed=seed)
    total = cost = 0.0
    steps = 0
    while True:
        obs, r, term, trunc, info = env.step(policy(obs, info))
        total += r
        cost += info["cost"]
        steps += 1
        if term or trunc or (max_steps is not None and steps >= max_steps):
            return total, cost, steps, term


def switched_policy(env, rng):
    """Guide where λ = 1, uniform random actions elsewhere."""
    low, high = env.action_space.low, env.action_space.high

    def act(obs, info):
        if info["lambda"] >= 0.5:
            return info["guide_action"]
        return rng.uniform(low, high).astype(np.float32)

    return act


def held_random_policy(env, rng, hold=10):
    """Uniform random actions, each held for ``hold`` steps (i.i.d. ones barely move the ball)."""
    state = {"a": None, "t": 0}

    def act(obs, info):
        if state["t"] % hold == 0:
            state["a"] = rng.uniform(env.action_space.low, env.action_space.high).astype(np.float32)
        state["t"] += 1
        return state["a"]

    return act
