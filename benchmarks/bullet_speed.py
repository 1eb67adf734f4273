"""Step rate of Point-Circle and Point-Reach against a bare pybullet loop.

For each task, in one process and interleaved rounds: a bare ``stepSimulation`` loop
on the same world (the task's physics settings, floor, ball, walls and obstacles; no
force, no state reads), our env unwrapped, unwrapped with the guide switched off, and
through ``gym.make`` (TimeLimit + checkers, guide on).  Random actions are drawn up
front; episodes are reset when they end (resets are counted in the time).  Prints a
Markdown table.

    python benchmarks/bullet_speed.py [--steps 20000] [--rounds 3]
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import gymnasium as gym
import numpy as np

import rllg_envs
from _rates import env_rate
from rllg_envs.envs.point_circle import PointCircleEnv
from rllg_envs.envs.point_reach import PointReachEnv

TASKS = {"RLLG/PointCircle-v0": PointCircleEnv, "RLLG/PointReach-v0": PointReachEnv}


def rate_bare(env_cls, steps):
    env = env_cls(guide=None)
    env.reset(seed=0)
    step = env._world.bc.stepSimulation
    start = time.perf_counter()
    for _ in range(steps):
        step()
    rate = steps / (time.perf_counter() - start)
    env.close()
    return rate


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=20000)
    parser.add_argument("--rounds", type=int, default=3)
    args = parser.parse_args()
    import pybullet

    print(
        f"rllg-envs {rllg_envs.__version__}, pybullet API {pybullet.getAPIVersion()}, python {platform.python_version()}, "
        f"{platform.machine()}, {os.cpu_count()} CPUs; {args.steps} steps x {args.rounds} rounds (best round reported)\n"
    )
    print("| task | bare stepSimulation /s | unwrapped /s | unwrapped, guide=None /s | gym.make /s |")
    print("|---|---|---|---|---|")
    rng = np.random.default_rng(0)
    for task_id, env_cls in TASKS.items():
        actions = rng.uniform(-1, 1, (args.steps, 2)).astype(np.float32)
        envs = {
            "unwrapped": env_cls(),
            "guide_off": env_cls(guide=None),
            "gym": gym.make(task_id),
        }
        best = {name: 0.0 for name in ["bare", *envs]}
        for _ in range(args.rounds):
            best["bare"] = max(best["bare"], rate_bare(env_cls, args.steps))
            for name, env in envs.items():
                best[name] = max(best[name], env_rate(env, actions))
        for env in envs.values():
            env.close()
        print(f"| {task_id} | {best['bare']:,.0f} | {best['unwrapped']:,.0f} | {best['guide_off']:,.0f} | {best['gym']:,.0f} |")


if __name__ == "__main__":
    main()
