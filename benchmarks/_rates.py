"""Shared timing loop of the environment speed benchmarks."""

import time


def env_rate(env, actions) -> float:
    """Steps per second of ``env`` over the given actions, resets included."""
    env.reset(seed=0)
    step = env.step  # one attribute lookup, not one per step
    start = time.perf_counter()
    for a in actions:
        _, _, term, trunc, _ = step(a)
        if term or trunc:
            env.reset()
    return len(actions) / (time.perf_counter() - start)
