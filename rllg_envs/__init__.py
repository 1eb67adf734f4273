"""rllg-envs: continuous-control tasks with local guides (Daoudi et al., AAMAS 2023).

``import rllg_envs`` registers the tasks under the ``RLLG`` namespace::

    import gymnasium as gym
    import rllg_envs

    env = gym.make("RLLG/SafeCartpole-v0")
    guide = rllg_envs.make_guide("RLLG/SafeCartpole-v0")
    obs, info = env.reset(seed=0)
    action = guide.action(obs) if guide.confidence(obs) >= 0.5 else env.action_space.sample()
"""

from rllg_envs.guide import (
    CompositeGuide,
    FunctionGuide,
    Guide,
    GuideUnavailableError,
    UnknownGuideError,
    available_guides,
    degrade,
    make_guide,
)
from rllg_envs.registration import TASKS, UnknownTaskError, register_all, task_spec
from rllg_envs.scores import normalize_score, reference_scores

__version__ = "0.1.0"

__all__ = [
    "TASKS",
    "CompositeGuide",
    "FunctionGuide",
    "Guide",
    "GuideUnavailableError",
    "UnknownGuideError",
    "UnknownTaskError",
    "available_guides",
    "degrade",
    "make_guide",
    "normalize_score",
    "reference_scores",
    "task_spec",
    "__version__",
]

register_all()
