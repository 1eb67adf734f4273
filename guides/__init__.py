"""Guide policies of the RLLG tasks (installed as ``rllg_envs.guides``).

Scripted guides live in :mod:`rllg_envs.guides.scripted`, trained ones (SAC actors
shipped as numpy weights in ``weights/``) in :mod:`rllg_envs.guides.trained`.  Guides
are numpy only and work without torch; only :mod:`rllg_envs.guides.recipes`, which
retrains the weights, needs it.
"""
