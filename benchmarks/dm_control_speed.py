"""Step rate of the dm_control tasks against dm_control's own ``Environment.step``.

For each task, in one process and interleaved rounds: the raw dm_control suite env
(``suite.load(...).step``), our env unwrapped, with the guide switched off, and through
``gym.make`` (TimeLimit + checkers).  Random actions are drawn up front.  Prints a
Markdown table; the ratio is raw time per step over ours (> 1: ours is faster).

    python benchmarks/dm_control_speed.py [--steps 20000] [--rounds 3]
"""

from __future__ import annotations

import argparse
import platform
import time

import gymnasium as gym
import numpy as np

import rllg_envs
from _rates import env_rate
import rllg_envs.envs  # noqa: F401  (sets MUJOCO_GL for headless machines before dm_control loads)
from dm_control import suite  # noqa: E402

TASKS = {
    "RLLG/BallInCup-v0": ("ball_in_cup", "catch"),
    "RLLG/PointMass-v0": ("point_mass", "easy"),
    "RLLG/SafeCartpole-v0": ("cartpole", "swingup"),
}


def rate_raw(domain, task, actions):
    env = suite.load(domain, task, task_kwargs={"random": 0})
    env.reset()
    start = time.perf_counter()
    for a in actions:
        if env.step(a).last():
            env.reset()
    return len(actions) / (time.perf_counter() - start)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=20000)
    parser.add_argument("--rounds", type=int, default=3)
    args = parser.parse_args()
    print(f"rllg-envs {rllg_envs.__version__}, python {platform.python_version()}, {platform.machine()}, "
          f"{args.steps} steps x {args.rounds} rounds (best round reported)\n")
    print("| task | raw dm_control steps/s | ours, unwrapped | ours, guide off | ours, gym.make | raw ÷ ours (unwrapped) |")
    print("|---|---|---|---|---|---|")
    for task_id, (domain, task) in TASKS.items():
        probe = gym.make(task_id)
        actions = np.random.default_rng(0).uniform(-1, 1, (args.steps,) + probe.action_space.shape).astype(np.float32)
        probe.close()
        best = {"raw": 0.0, "ours": 0.0, "off": 0.0, "made": 0.0}
        for _ in range(args.rounds):
            best["raw"] = max(best["raw"], rate_raw(domain, task, actions))
            best["ours"] = max(best["ours"], env_rate(gym.make(task_id).unwrapped, actions))
            best["off"] = max(best["off"], env_rate(gym.make(task_id, guide=None).unwrapped, actions))
            best["made"] = max(best["made"], env_rate(gym.make(task_id), actions))
        ratio = best["ours"] / best["raw"]
        print(f"| {task_id} | {best['raw']:,.0f} | {best['ours']:,.0f} | {best['off']:,.0f} | {best['made']:,.0f} | {1 / ratio:.2f} |")


if __name__ == "__main__":
    main()
