"""Per-task defaults of the reference agents: the one place they live.

Network sizes, activations, replay sizes and epochs are the paper's (Appendix B and the
authors' configuration files).  β, Φ and δ defaults are points of the authors' grids
(β_PIG ∈ {0.5, 1, 2, 5}; Φ per task; δ ∈ {0.7, 0.8, 0.9}); the paper does not report
which point won per task, so these are starting points, overridable on the command line.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

from rllg_envs.baselines.schedules import Schedule


#: Epochs per step of κ in the β schedules (the paper's: κ = ⌊epoch / 50⌋).
SCHEDULE_PERIOD = 50


@dataclass(frozen=True)
class TaskDefaults:
    hidden: tuple[int, ...]
    activation: str
    q_activation: str
    replay_size: int
    epochs: int
    attractive: bool  # attractive guide (β_PAG constant, β_PIG decays) or repulsive (safety)
    phi: float  # PAG's perturbation bound Φ
    beta_pig: float = 1.0
    beta_rg: float = 0.1
    delta: float = 0.8
    # The literature baselines (not in the paper); their source papers tune these.
    jsrl_stages: int = 10  # JSRL: curriculum stages from h = H down to 0
    jsrl_tolerance: float = 0.05  # JSRL: advance when the return is within this share of the best
    residual_scale: float = 1.0  # residual RL: the executed action is clip(a_g + scale·r)


TASK_DEFAULTS: dict[str, TaskDefaults] = {
    "RLLG/BallInCup-v0": TaskDefaults((64, 64), "relu", "relu", 100_000, 1000, True, phi=1.0),
    "RLLG/PointMass-v0": TaskDefaults((64, 64), "relu", "relu", 100_000, 1000, True, phi=1.0),
    "RLLG/PointFall-v0": TaskDefaults((32, 32), "relu", "relu", 1_000_000, 2000, True, phi=1.0),
    "RLLG/SafeCartpole-v0": TaskDefaults((32, 32), "relu", "tanh", 1_000_000, 2000, False, phi=0.7, beta_pig=0.5),
    "RLLG/PointCircle-v0": TaskDefaults((64, 64), "relu", "relu", 100_000, 2000, False, phi=0.3, beta_pig=0.5),
    "RLLG/PointReach-v0": TaskDefaults((64, 64), "relu", "relu", 1_000_000, 2000, False, phi=0.6, beta_pig=0.5),
}

#: For tasks that are not ours (any Gymnasium env with a user guide).
GENERIC_DEFAULTS = TaskDefaults((64, 64), "relu", "relu", 1_000_000, 1000, True, phi=1.0)


def task_defaults(task_id: str) -> TaskDefaults:
    return TASK_DEFAULTS.get(task_id, GENERIC_DEFAULTS)


def with_overrides(defaults: TaskDefaults, **overrides) -> TaskDefaults:
    return replace(defaults, **{k: v for k, v in overrides.items() if v is not None})


def has_delta_schedule(agent: str, task_id: str) -> bool:
    """Whether ``agent``'s β on ``task_id`` follows δ^κ (so δ and the period apply to it)."""
    attractive = task_defaults(task_id).attractive
    return (agent == "pig" and attractive) or (agent == "pag" and not attractive)


def beta_schedule(agent: str, d: TaskDefaults, beta: float | None = None, delta: float | None = None,
                  period: int | None = None) -> Schedule | None:
    """The paper's schedule of β for ``agent`` on a task with defaults ``d``.

    Attractive tasks: β_PAG = 1 constant, β_PIG = β₀·δ^κ.  Safety tasks: β_PIG constant,
    β_PAG = 1 − δ^κ (growing from 0: PAG starts as the guide).  RG: β_RG constant.
    ``beta`` replaces β₀ (β_PAG's scale for PAG), ``delta`` replaces δ, ``period`` replaces
    the paper's 50 epochs per step of κ (a short run can scale it to its budget: with the
    paper's 50, β_PAG on a safety task stays 0 for the first 50 epochs).
    """
    delta = d.delta if delta is None else delta
    period = SCHEDULE_PERIOD if period is None else period
    if agent == "pag":
        b = 1.0 if beta is None else beta
        return Schedule("constant", b) if d.attractive else Schedule("grow", b, delta, period)
    if agent == "pig":
        b = d.beta_pig if beta is None else beta
        return Schedule("decay", b, delta, period) if d.attractive else Schedule("constant", b)
    if agent == "rg":
        return Schedule("constant", d.beta_rg if beta is None else beta)
    return None
