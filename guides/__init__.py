"""Guide policies of the RLLG tasks (installed as ``rllg_envs.guides``).

Scripted guides live in :mod:`rllg_envs.guides.scripted`.  Everything here is numpy
only: guides work without torch.
"""
