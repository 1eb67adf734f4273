"""End-to-end training speed of the reference SAC against Stable-Baselines3's SAC.

Same task, same settings (64-64 networks, batch 256, one gradient update per environment
step, one torch thread), same process, epochs interleaved so both see the same machine
load.  Each "epoch" is the paper's protocol: 1000 environment steps with 1000 updates,
then 5 deterministic evaluation episodes (ours: in lockstep, one batched forward pass per
step; SB3: its own ``evaluate_policy``).  Warm-up (buffer filling, compilation) is
excluded.  Prints a Markdown table; the ratio is ours ÷ SB3 in steps per second.

    python benchmarks/agent_speed.py [--env RLLG/PointCircle-v0] [--epochs 3] [--agent sac]
"""

from __future__ import annotations

import argparse
import platform
import shutil
import statistics
import tempfile
import time

import gymnasium as gym
import torch

import rllg_envs  # noqa: F401
from rllg_envs.baselines.trainer import TrainConfig, Trainer


def ours(env_id: str, agent: str, compile: bool, out: str) -> Trainer:
    config = TrainConfig(agent=agent, env=env_id, epochs=10**6, hidden=(64, 64), start_steps=1000,
                         out=out, compile=compile, progress=False)
    trainer = Trainer(config)
    trainer.run_epoch()  # fills the buffer and compiles the update
    trainer.run_epoch()
    return trainer


def ours_epoch(trainer: Trainer) -> tuple[float, float]:
    row = trainer.run_epoch()
    return row["train_steps_per_s"], 1000 / row["epoch_seconds"]


def sb3(env_id: str):
    from stable_baselines3 import SAC

    env = gym.make(env_id, guide=None)
    model = SAC("MlpPolicy", env, batch_size=256, buffer_size=100_000, learning_starts=1000, train_freq=1,
                gradient_steps=1, policy_kwargs={"net_arch": [64, 64]}, device="cpu", seed=0, verbose=0)
    model.learn(2000)
    return model, gym.make(env_id, guide=None)


def sb3_epoch(model, eval_env) -> tuple[float, float]:
    from stable_baselines3.common.evaluation import evaluate_policy

    t0 = time.perf_counter()
    model.learn(1000, reset_num_timesteps=False)
    t1 = time.perf_counter()
    evaluate_policy(model, eval_env, n_eval_episodes=5, deterministic=True)
    t2 = time.perf_counter()
    return 1000 / (t1 - t0), 1000 / (t2 - t0)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="RLLG/PointCircle-v0")
    parser.add_argument("--agent", default="sac")
    parser.add_argument("--epochs", type=int, default=3)
    parser.add_argument("--no-compile", action="store_true")
    args = parser.parse_args()
    torch.set_num_threads(1)
    import stable_baselines3

    out = tempfile.mkdtemp(prefix="rllg_speed_")
    try:
        trainer = ours(args.env, args.agent, not args.no_compile, out + "/ours")
        model, eval_env = sb3(args.env)
        rows = {"ours": [], "sb3": []}
        for _ in range(args.epochs):
            rows["ours"].append(ours_epoch(trainer))
            rows["sb3"].append(sb3_epoch(model, eval_env))
        trainer.close()
    finally:
        shutil.rmtree(out, ignore_errors=True)

    def med(name, i):
        return statistics.median(r[i] for r in rows[name])

    print(f"{args.env}, agent {args.agent} ({'compiled' if not args.no_compile else 'eager'}) vs SB3 "
          f"{stable_baselines3.__version__} SAC; torch {torch.__version__}, 1 thread, {platform.machine()}; "
          f"median of {args.epochs} interleaved epochs after warm-up\n")
    print("| | ours steps/s | SB3 steps/s | ratio |")
    print("|---|---|---|---|")
    for i, label in enumerate(("training (1000 steps + 1000 updates)", "epoch incl. 5 evaluation episodes")):
        print(f"| {label} | {med('ours', i):,.0f} | {med('sb3', i):,.0f} | {med('ours', i) / med('sb3', i):.1f}× |")


if __name__ == "__main__":
    main()
