"""Reference agents (installed as ``rllg_envs.baselines``; needs the ``[agents]`` extra).

SAC and the guided agents of the paper as hooks on one SAC core
(:mod:`rllg_envs.baselines.agents`), the per-task defaults
(:mod:`rllg_envs.baselines.config`) and the trainer (:mod:`rllg_envs.baselines.trainer`).
"""
