"""``rllg report DIR [DIR ...]``: the paper's tables and plots from sweep directories.

Reads every complete run below each ``DIR`` (several: e.g. a sweep of defaults and a sweep
of the authors' grids, read as one; a run of the same task, configuration and seed in two
of them is an error; two names of one configuration are read as one, :func:`load_dirs`) — a sweep's (``summary.json`` beside its
``spec.json`` and ``metrics.csv``) or ``rllg train``'s (``config.json`` and a
``metrics.csv`` with all its epochs); runs still in progress are counted and left out — and
writes, in ``DIR/report`` unless told otherwise:

* ``auc.md`` / ``auc.csv`` — normalised AUC (:mod:`rllg_envs.baselines.metrics`), mean ± std
  over seeds, of each agent's best configuration per task (highest mean AUC on the seeds
  all its configurations share, :func:`select_best`), the paper's
  "Total Mean" row, and beside it the paper's own table;
* ``auc_configs.csv`` — the same for every configuration of the grid;
* ``heldout.md`` / ``heldout.csv`` — with ``select_seeds`` (``--select-seeds``): the choice
  made on those seeds, on the seeds held out from it (:func:`heldout_tables`);
* ``safety.md`` / ``safety.csv`` — cumulative training violations at the end of training and
  evaluation violations summed over all epochs (mean ± std over seeds with a 95 %
  bootstrap interval of the mean, and how many seeds never violated during training);
* ``rliable.md`` / ``rliable.csv`` — where the ``rliable`` package is installed: IQM and mean
  of the normalised AUC with 95 % stratified-bootstrap confidence intervals, per task and
  over all tasks (for the agents that have them all) and over the tasks every agent has;
* ``curves_<task>.png`` — learning curves in the paper's style (each seed exponentially
  smoothed, mean over seeds, shaded ± half a standard deviation, one line per agent's best
  configuration); ``configs_<task>_<agent>.png`` where an agent has several configurations;
  ``violations_<task>.png`` — cumulative training violations, on tasks with a safety cost;
* ``report.md`` — all of the above in one page.

CR* is the paper's "best CR of the best agent", per task: the max over epochs of the
seed-mean curve of each agent's *chosen* configuration, over the paper's agents (SAC, SAG,
PIG, PAG; over every agent where none of them ran the task), :func:`score`.  So a grid's
unchosen configurations (often on fewer seeds, whose best epoch is high by luck) do not set
it, and adding an agent to a report (a user's own) does not rescale the others' scores: an
agent above the paper's agents' best scores above 1.
A task whose CR* is not positive, or whose runs are all still in random warm-up (every
epoch's ``env_steps`` ≤ the run's ``start_steps``), has no normalised AUC: its cells give
the reason instead of a number, and it is left out of the totals and aggregates.  A task
where a chosen configuration's mean AUC is below −1 (:data:`ILL_SCALED_AUC`: it loses more per
epoch than the best agent's best epoch earns, as on Point-Reach before any agent reaches
goals) has its AUCs in brackets and is left out of the Total Mean, the IQM and mean and the
performance profiles, which add scores across tasks; the probabilities of improvement,
which compare runs within each task, still read it.
"""

from __future__ import annotations

import contextlib
import csv
import json
import math
import re
import warnings
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from rllg_envs.baselines import claims, metrics
from rllg_envs.baselines.names import agent_key, agent_name, task_key, task_name
from rllg_envs.registration import lookup

#: The paper's Table (normalised AUC, mean ± std over 5 seeds, 1000–2000 epochs).
PAPER_AUC = {
    "RLLG/BallInCup-v0": {"sac": (0.73, 0.06), "sag": (0.74, 0.08), "pig": (0.90, 0.01), "pag": (0.95, 0.01)},
    "RLLG/PointMass-v0": {"sac": (0.72, 0.06), "sag": (0.63, 0.03), "pig": (0.71, 0.10), "pag": (0.72, 0.02)},
    "RLLG/PointFall-v0": {"sac": (0.34, 0.27), "sag": (0.38, 0.01), "pig": (0.70, 0.08), "pag": (0.85, 0.06)},
    "RLLG/SafeCartpole-v0": {"sac": (0.01, 0.01), "sag": (0.69, 0.04), "pig": (0.18, 0.09), "pag": (0.82, 0.06)},
    "RLLG/PointCircle-v0": {"sac": (0.39, 0.13), "sag": (0.55, 0.10), "pig": (0.06, 0.06), "pag": (0.71, 0.19)},
    "RLLG/PointReach-v0": {"sac": (-0.29, 0.10), "sag": (0.43, 0.12), "pig": (0.01, 0.01), "pag": (0.71, 0.09)},
}


@dataclass
class Run:
    task: str
    agent: str
    config_id: str
    params: dict
    seed: int
    dir: Path
    rows: list[dict]
    start_steps: int = 0  # uniform random actions before this many steps (warm-up)
    eval_episodes: int = 5
    steps_per_epoch: int = 1000
    identity: str | None = None  # its effective hyper-parameters (:func:`effective_config`), where known

    @property
    def in_warmup(self) -> bool:
        """Whether every epoch of the run collected only warm-up (random) steps."""
        return all(float(r["env_steps"]) <= self.start_steps for r in self.rows)

    def column(self, name: str) -> np.ndarray:
        return np.array([float(r[name]) for r in self.rows])


@dataclass
class Config:
    """The seeds of one agent configuration on one task, with their AUCs."""

    task: str
    agent: str
    config_id: str
    params: dict
    runs: list[Run]
    curves: np.ndarray  # (seeds, K) eval returns
    auc: np.ndarray = field(default_factory=lambda: np.zeros(0))  # per seed
    unscored: str | None = None  # why its task has no normalised AUC, if it has none
    ill_scaled: str | None = None  # why its task's AUCs are not on the other tasks' scale (:data:`ILL_SCALED_AUC`)
    # Complete runs whose eval_return is not finite: out of every score, but their
    # violations count (a run that diverged still violated what it violated).
    diverged: list[Run] = field(default_factory=list)

    @property
    def seeds(self) -> list[int]:
        return [r.seed for r in self.runs]

    @property
    def label(self) -> str:
        name = agent_name(self.agent)
        return name + (f" ({_params_text(self.params)})" if self.params else "")

    def final_column(self, name: str) -> np.ndarray:
        return np.array([r.column(name)[self.curves.shape[1] - 1] for r in self.runs])

    def final_violations(self) -> np.ndarray:
        """Cumulative training violations at the budget's last epoch, of every run, the
        diverged ones (:attr:`diverged`) too."""
        k = self.curves.shape[1]
        return np.array([r.column("train_violations")[min(k, len(r.rows)) - 1] for r in self.runs + self.diverged])

    def summed_violations(self) -> np.ndarray:
        """Evaluation violations summed over the budget's epochs, of every run, diverged ones too."""
        k = self.curves.shape[1]
        return np.array([np.nansum(r.column("eval_violations")[:k]) for r in self.runs + self.diverged])

    def subset(self, keep) -> "Config":
        """The same configuration on the runs where ``keep`` (a mask over :attr:`seeds`) holds."""
        keep = np.asarray(keep, bool)
        return Config(self.task, self.agent, self.config_id, self.params,
                      [r for r, k in zip(self.runs, keep) if k], self.curves[keep],
                      self.auc[keep] if len(self.auc) == len(self.runs) else self.auc,  # not scored yet: none
                      self.unscored, self.ill_scaled)

    def summed_column(self, name: str) -> np.ndarray:
        return np.array([r.column(name)[: self.curves.shape[1]].sum() for r in self.runs])


@dataclass
class Report:
    out: Path
    files: list[Path]
    configs: list[Config]
    cr_star: dict[str, float]
    best: dict[tuple[str, str], Config]
    notes: list[str]
    incomplete: list[Path]

    def summary(self) -> str:
        tasks = sorted({c.task for c in self.configs}, key=task_key)
        lines = [f"report of {sum(len(c.runs) for c in self.configs)} runs "
                 f"({len(self.configs)} configurations, {len(tasks)} tasks) in {self.out}"]
        if self.incomplete:
            lines.append(f"{len(self.incomplete)} incomplete run(s) left out")
        lines += [f"note: {n}" for n in self.notes]
        auc_md = self.out / "auc.md"
        if auc_md.exists():
            lines.append(auc_md.read_text())
        return "\n".join(lines)


def _params_text(params: dict) -> str:
    return ", ".join(f"{k}={'-'.join(map(str, v)) if isinstance(v, (list, tuple)) else v}" for k, v in params.items())


def _slug(text: str) -> str:
    return "".join(ch if ch.isalnum() or ch in "-_." else "_" for ch in text)


# --------------------------------------------------------------------------- loading
def config_id(agent: str, params: dict) -> str:
    """``<agent>[__k=v_…]``: an agent and its hyper-parameters, as a folder name."""
    text = agent.replace(":", "-") + ("__" + "_".join(
        f"{k}={'-'.join(map(str, v)) if isinstance(v, (list, tuple)) else v}" for k, v in sorted(params.items()))
        if params else "")
    return re.sub(r"[^A-Za-z0-9._=+-]", "_", text)


def _metrics_rows(d: Path) -> list[dict]:
    with open(d / "metrics.csv", newline="") as f:
        return list(csv.DictReader(f))


#: ``TrainConfig`` fields that say how a run ran, not what it trains.
_RUN_FIELDS = frozenset({"seed", "epochs", "out", "progress", "compile"})
#: Fields whose ``None`` means the task's default (``config.json``'s ``defaults`` holds it).
_TASK_DEFAULTED = ("hidden", "replay_size", "phi", "jsrl_stages", "jsrl_tolerance", "residual_scale")
#: Fields that act only through the β schedule, which ``config.json`` holds resolved.
_SCHEDULE_FIELDS = frozenset({"beta", "delta", "schedule_period"})


def effective_config(config: dict) -> str | None:
    """What a reference agent's run trains, from its ``config.json``: every field of its
    ``TrainConfig`` but the run's own (seed, budget, folder, compile), each default resolved
    to the task's value and β's fields to the schedule they make.  Two runs with the same
    string train the same configuration, whatever their folder names say: ``pig`` and
    ``pig__beta=1.0_delta=0.8`` on a task whose defaults are β₀ = 1, δ = 0.8.  ``None`` where
    ``config.json`` does not say (a third-party agent, an older layout): such a run is only
    ever the configuration its folder names."""
    if not isinstance(config, dict):
        return None
    train, defaults = config.get("train"), config.get("defaults")
    if not isinstance(train, dict) or not isinstance(defaults, dict) or "schedule" not in config:
        return None
    effective = {k: v for k, v in train.items() if k not in _RUN_FIELDS | _SCHEDULE_FIELDS}
    for k in _TASK_DEFAULTED:
        if effective.get(k) is None and k in defaults:
            effective[k] = defaults[k]
    effective["activations"] = [defaults.get("activation"), defaults.get("q_activation")]
    effective["schedule"] = config["schedule"]
    return json.dumps(effective, sort_keys=True, default=str)


def _identity(d: Path) -> str | None:
    path = d / "config.json"
    return effective_config(json.loads(path.read_text())) if path.exists() else None


def load_runs(root) -> tuple[list[Run], list[Path]]:
    """Complete runs below ``root`` and the directories of the incomplete ones."""
    root = Path(root)
    runs, incomplete = [], []
    for spec_path in sorted(root.rglob("spec.json")):  # runs of a sweep (rllg bench)
        d = spec_path.parent
        if not (d / "summary.json").exists():
            incomplete.append(d)
            continue
        spec = json.loads(spec_path.read_text())
        p = spec["protocol"]
        runs.append(Run(spec["task"], spec["agent"], Path(spec["run_id"]).parent.name, spec["params"],
                        int(spec["seed"]), d, _metrics_rows(d), int(p.get("start_steps", 0)), int(p["eval_episodes"]),
                        int(p["steps_per_epoch"]), _identity(d)))
    for config_path in sorted(root.rglob("config.json")):  # runs of rllg train
        d = config_path.parent
        if (d / "spec.json").exists() or not (d / "metrics.csv").exists():
            continue
        config = json.loads(config_path.read_text())
        train, rows = config.get("train"), _metrics_rows(d)
        if not isinstance(train, dict) or "agent" not in train or len(rows) < int(config.get("epochs", 0)):
            incomplete.append(d)
            continue
        params = config.get("params", {})
        runs.append(Run(train["env"], train["agent"], config_id(train["agent"], params), params, int(train["seed"]), d,
                        rows[: int(config["epochs"])], int(train.get("start_steps", 0)), int(train["eval_episodes"]),
                        int(train["steps_per_epoch"]), effective_config(config)))
    return runs, incomplete


def load_dirs(roots, notes: list[str] | None = None) -> tuple[list[Run], list[Path]]:
    """:func:`load_runs` of several sweep directories read as one.

    One run per task, configuration and seed: the same run id in two directories would be
    counted twice, so overlapping directories are an error.  Two names of one configuration
    (equal :func:`effective_config`, e.g. a grid that contains the defaults, beside a sweep
    of the defaults) are read as one configuration under the later directory's name; where
    both hold a seed, the later directory's run is used and the other is set aside.  Each
    such merge is said in ``notes``."""
    runs, incomplete, origin = [], [], {}
    for index, root in enumerate(map(Path, roots)):
        if not root.is_dir():
            raise ValueError(f"{root} is not a directory")
        found, unfinished = load_runs(root)
        origin.update({id(r): index for r in found})
        runs += found
        incomplete += unfinished
    seen: dict[tuple, Path] = {}
    for r in runs:
        key = (r.task, r.config_id, r.seed)
        if key in seen:
            raise ValueError(f"{r.task} {r.config_id} seed {r.seed} is in two places: {seen[key]} and {r.dir}; "
                             "read directories that do not overlap")
        seen[key] = r.dir
    return _merge_names(runs, origin, notes if notes is not None else []), incomplete


def _merge_names(runs: list[Run], origin: dict[int, int], notes: list[str]) -> list[Run]:
    """One configuration per effective configuration (:func:`load_dirs`)."""
    by: dict[tuple, list[Run]] = {}
    for r in runs:
        if r.identity is not None:
            by.setdefault((r.task, r.agent, r.identity), []).append(r)
    dropped: set[int] = set()
    renamed: dict[int, Run] = {}
    for (task, _, _), same in by.items():
        names = sorted({r.config_id for r in same})
        if len(names) < 2:
            continue
        # Later directory first; within one, the name that spells its values out.
        rank = sorted(same, key=lambda r: (origin[id(r)], len(r.params), r.config_id), reverse=True)
        name, params = rank[0].config_id, rank[0].params
        kept: dict[int, Run] = {}
        for r in rank:
            if r.seed in kept:
                dropped.add(id(r))
            else:
                kept[r.seed] = r
        for r in kept.values():
            renamed[id(r)] = replace(r, config_id=name, params=params)
        set_aside = sorted((r for r in same if id(r) in dropped), key=lambda r: r.seed)
        notes.append(f"{task}: {' and '.join(names)} are one configuration (the same effective hyper-parameters), "
                     f"read as one, {name}" + (
                         f"; seed(s) {', '.join(str(r.seed) for r in set_aside)} ran under both names: the runs of "
                         f"{', '.join(sorted({str(kept[r.seed].dir.parent) for r in set_aside}))} are used, those of "
                         f"{', '.join(sorted({str(r.dir.parent) for r in set_aside}))} set aside" if set_aside else ""))
    return [renamed.get(id(r), r) for r in runs if id(r) not in dropped]


def group(runs: list[Run], notes: list[str]) -> list[Config]:
    by: dict[tuple[str, str], list[Run]] = {}
    for r in runs:
        by.setdefault((r.task, r.config_id), []).append(r)
    configs = []
    for (task, config_id), rs in by.items():
        rs.sort(key=lambda r: r.seed)
        broken = [r for r in rs if not np.isfinite(r.column("eval_return")).all()]
        for r in broken:  # a diverged run: CR* and every AUC of its task would be NaN, or order-dependent
            bad = np.flatnonzero(~np.isfinite(r.column("eval_return")))
            notes.append(f"{r.dir}: eval_return is not finite at epoch(s) {bad[:5].tolist()}"
                         f"{' …' if len(bad) > 5 else ''}; the run is left out of the scores" +
                         ("; its violations count in the safety table and claim" if len(broken) < len(rs) else
                          " (with every seed of its configuration, whose violations are then not counted)"))
        rs = [r for r in rs if r not in broken]
        if not rs:
            continue
        odd = [r for r in rs if r.rows and "env_steps" in r.rows[-1]
               and float(r.rows[-1]["env_steps"]) != len(r.rows) * r.steps_per_epoch]
        if odd:  # e.g. an on-policy algorithm's rollouts of its own length: more data per evaluation point
            r = odd[0]
            notes.append(f"{task} {config_id}: {len(odd)} run(s) collected another number of env steps than "
                         f"{r.steps_per_epoch} an epoch ({r.dir}: {float(r.rows[-1]['env_steps']):.0f} in "
                         f"{len(r.rows)} epochs), so their epochs are not the other agents'; compare them by env steps")
        lengths = {len(r.rows) for r in rs}
        k = min(lengths)
        if len(lengths) > 1:
            notes.append(f"{task} {config_id}: seeds have {sorted(lengths)} epochs; the first {k} are used")
        curves = np.stack([r.column("eval_return")[:k] for r in rs])
        configs.append(Config(task, rs[0].agent, config_id, rs[0].params, rs, curves, diverged=broken))
    configs.sort(key=lambda c: (task_key(c.task), agent_key(c.agent), c.config_id))
    return configs


#: A chosen configuration's mean normalised AUC below this marks its task ill-scaled: the
#: agent loses more per epoch, on average, than the best agent's best epoch earns (CR*), so
#: the AUC counts penalties in units of a reward not yet earned.  The paper's table never
#: goes below −0.29; Point-Reach at 100 epochs does (CR* 0.86 against −1000 collisions).
#: Within the task the AUC still orders the agents; across tasks it would outweigh the others.
ILL_SCALED_AUC = -1.0


def score(configs: list[Config], notes: list[str], select_seeds=None) -> tuple[dict[str, float], dict[tuple[str, str], Config]]:
    """Choose each agent's configuration (:func:`select_best`), then fill every
    configuration's per-seed AUC; return CR* per task and the choices.

    CR*: the max over epochs of the seed-mean curve of the chosen configurations of the
    paper's agents (:data:`claims.PAPER_AGENTS`), or of every chosen one where none of them
    ran the task; the module's docstring says why.  The choice needs no CR*: it goes by
    mean return, which is the AUC's order wherever CR* > 0."""
    best = select_best(configs, select_seeds, notes)
    cr: dict[str, float] = {}
    for task in sorted({c.task for c in configs}, key=task_key):
        group_ = [c for c in configs if c.task == task]
        chosen = sorted((c for (t, _), c in best.items() if t == task), key=lambda c: agent_key(c.agent))
        reference = [c for c in chosen if c.agent in claims.PAPER_AGENTS] or chosen
        budgets = sorted({c.curves.shape[1] for c in group_})
        if len(budgets) > 1:
            notes.append(f"{task_name(task)}: its configurations ran {budgets} epochs; each AUC is over its own "
                         "epochs and CR* over all of them, so a longer configuration is compared with shorter ones "
                         "on another budget")
        cr[task] = metrics.cr_star([c.curves for c in reference])
        reason = None
        if cr[task] <= 0:
            reason = f"not scored: CR* = {cr[task]:.3g} ≤ 0"
        elif all(r.in_warmup for c in group_ for r in c.runs):
            reason = "not scored: every run's epochs collected only warm-up (uniform random) steps"
        if reason:
            notes.append(f"{task}: {reason}; the normalised AUC divides by CR* and would not mean anything")
        for c in group_:
            c.unscored = reason
            c.auc = (metrics.normalised_auc(c.curves, cr[task]) if cr[task] != 0
                     else np.full(len(c.runs), math.nan))
        worst = None if reason else min(chosen, key=lambda c: float(np.mean(c.auc)))
        if worst is not None and float(np.mean(worst.auc)) < ILL_SCALED_AUC:
            why = (f"CR* = {cr[task]:.3g} is less than {worst.label} loses per epoch on average (its normalised "
                   f"AUC is {float(np.mean(worst.auc)):.3g}, below {ILL_SCALED_AUC:g})")
            for c in group_:
                c.ill_scaled = why
            notes.append(f"{task_name(task)}: {why}; its AUCs are in brackets and left out of the Total Mean, "
                         "the IQM and mean and the performance profiles, which add scores across tasks (they still "
                         "order the agents on the task, and the probabilities of improvement read them)")
    return cr, best


def select_best(configs: list[Config], select_seeds=None, notes: list[str] | None = None) -> dict[tuple[str, str], Config]:
    """Each agent's best configuration per task: the highest mean evaluation return over the
    epochs (the AUC's order wherever CR* > 0; where CR* ≤ 0 dividing by it would reverse it)
    on the seeds that all of its configurations share (so extra seeds run for the winner
    cannot change the choice); on all of each configuration's seeds where they share none.
    Each configuration is scored on the epochs all the seeds it is scored on have, so a
    shorter held-out seed cannot shorten the budget of the choice.

    ``select_seeds`` (e.g. ``{0, 1, 2}``): choose on these seeds only, so that the others are
    held out from the choice (:func:`heldout_tables` reports how the choice fares on them).
    Where the configurations share none of them, each is scored on those of them it has
    (one that has none cannot be chosen), never on a held-out seed; ``notes`` says so."""
    grids: dict[tuple[str, str], list[Config]] = {}
    for c in configs:
        grids.setdefault((c.task, c.agent), []).append(c)
    best = {}
    for key, grid in grids.items():
        shared = set.intersection(*(set(c.seeds) for c in grid))
        label = f"{task_name(key[0])} {agent_name(key[1])}"
        if select_seeds is None:
            def seeds_of(c: Config) -> set[int]:
                return shared or set(c.seeds)
        else:
            select = set(select_seeds)
            chosen_on = shared & select
            if chosen_on and notes is not None and chosen_on != select and len(grid) > 1:
                notes.append(f"{label}: chosen on seeds {sorted(chosen_on)} only, the selection seeds all "
                             f"{len(grid)} configurations have")
            any_selection = any(set(c.seeds) & select for c in grid)
            if not chosen_on and notes is not None:
                notes.append(f"{label}: its configurations share none of the selection seeds; " + (
                    "each is scored on the selection seeds it has (never on a held-out one)" if any_selection else
                    "none has one, so the choice is made as without --select-seeds (nothing is held out here)"))

            def seeds_of(c: Config) -> set[int]:
                if chosen_on:
                    return chosen_on
                return set(c.seeds) & select if any_selection else (shared or set(c.seeds))

        def selection_value(c: Config) -> float:
            scored = [r for r in c.runs if r.seed in seeds_of(c)]
            if not scored:
                return -math.inf
            k = min(len(r.rows) for r in scored)
            return float(np.mean([r.column("eval_return")[:k].mean() for r in scored]))

        best[key] = max(grid, key=selection_value)  # the first of equals, in the sorted order
    return best


# --------------------------------------------------------------------------- tables
def _pm(values, digits: int = 2) -> str:
    mean, std = metrics.mean_std(values)
    return f"{mean:.{digits}f} ± {std:.{digits}f}"


def _auc_cell(c: Config) -> str:
    """A configuration's AUC as a table shows it: the reason where it has none, in brackets
    where its task is ill-scaled."""
    if c.unscored:
        return c.unscored
    return f"({_pm(c.auc)})" if c.ill_scaled else _pm(c.auc)


def comparable_tasks(best) -> list[str]:
    """The tasks whose normalised AUCs may be added up with other tasks': scored, not ill-scaled."""
    return sorted({t for (t, _), c in best.items() if not c.unscored and not c.ill_scaled}, key=task_key)


def _markdown(header: list[str], rows: list[list[str]]) -> str:
    out = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    out += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(out) + "\n"


def _write_csv(path: Path, header: list[str], rows: list[list]) -> None:
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(header)
        w.writerows(rows)


def auc_tables(out: Path, configs, cr, best, select_seeds=None) -> tuple[str, list[Path]]:
    tasks = sorted({c.task for c in configs}, key=task_key)
    agents = sorted({c.agent for c in configs}, key=agent_key)
    rows, csv_rows = [], []
    for task in tasks:
        cells = []
        for a in agents:
            c = best.get((task, a))
            cells.append("—" if c is None else _auc_cell(c))
            if c is not None:
                csv_rows.append(_auc_csv_row(c, cr[task]))
        rows.append([task_name(task)] + cells)
    total = []
    scored = comparable_tasks(best)
    for a in agents:
        means = [float(np.mean(best[(t, a)].auc)) for t in scored if (t, a) in best]
        n = len(means)
        total.append("—" if not n else f"{np.mean(means):.2f}" + ("" if n == len(scored) else f" ({n} of {len(scored)} tasks)"))
    rows.append(["Total Mean"] + total)
    left_out = [t for t in tasks if t not in scored]
    k_text = ", ".join(f"{task_name(t)} K={best_k(configs, t)}" for t in tasks)
    md = ("Normalised AUC, mean ± std over seeds, each agent's best configuration "
          f"(epochs per task: {k_text}).\n\n" + _markdown(["task"] + [agent_name(a) for a in agents], rows))
    if left_out:
        why = "; ".join(f"{task_name(t)}: {next(c.unscored or c.ill_scaled for c in configs if c.task == t)}"
                        for t in left_out)
        md += (f"\nThe Total Mean is over the {len(scored)} tasks whose AUCs share a scale; left out ({why}). "
               "Brackets: an ill-scaled task's AUCs, which order its agents but not on the others' scale.\n")
    chosen = [[task_name(t), agent_name(a), best[(t, a)].label, ", ".join(map(str, best[(t, a)].seeds))]
              for t in tasks for a in agents if (t, a) in best]
    rule = ("share" if select_seeds is None else
            "share among seeds " + ", ".join(map(str, sorted(set(select_seeds)))) + ", the others held out")
    md += (f"\nConfigurations (the best of each agent's grid, by mean return over the epochs, the AUC's order, on the "
           f"seeds its configurations {rule}) and seeds:\n\n")
    md += _markdown(["task", "agent", "configuration", "seeds"], chosen)
    paper_rows = []
    for task in tasks:
        if task not in PAPER_AUC:
            continue
        cells = []
        for a in ("sac", "sag", "pig", "pag"):
            ours = _auc_cell(best[(task, a)]) if (task, a) in best else "—"
            theirs = "%.2f ± %.2f" % PAPER_AUC[task][a]
            cells.append(f"{ours} / {theirs}")
        paper_rows.append([task_name(task)] + cells)
    if paper_rows:
        md += "\nOurs / the paper's (normalised AUC, paper: 5 seeds, 1000–2000 epochs of 1000 steps):\n\n"
        md += _markdown(["task", "SAC", "SAG", "PIG", "PAG"], paper_rows)
    header = ["task", "agent", "config", "seeds", "epochs", "cr_star", "auc_mean", "auc_std", "auc_per_seed",
              "ill_scaled"]
    files = [out / "auc.md", out / "auc.csv", out / "auc_configs.csv"]
    (out / "auc.md").write_text(md)
    _write_csv(out / "auc.csv", header, csv_rows)
    all_rows = [_auc_csv_row(c, cr[c.task]) + [int(best.get((c.task, c.agent)) is c)] for c in configs]
    _write_csv(out / "auc_configs.csv", header + ["best"], all_rows)
    return md, files


def best_k(configs, task) -> str:
    ks = sorted({c.curves.shape[1] for c in configs if c.task == task})
    return "/".join(map(str, ks))


def _auc_csv_row(c: Config, cr_star: float) -> list:
    if c.unscored:  # no number where it would not mean anything
        return [c.task, c.agent, c.config_id, len(c.runs), c.curves.shape[1], f"{cr_star:.6g}", "", "", c.unscored, ""]
    mean, std = metrics.mean_std(c.auc)
    return [c.task, c.agent, c.config_id, len(c.runs), c.curves.shape[1], f"{cr_star:.6g}", f"{mean:.6f}",
            f"{std:.6f}", ";".join(f"{x:.6f}" for x in c.auc), c.ill_scaled or ""]


def heldout_tables(out: Path, configs, best, select_seeds) -> tuple[str, list[Path]]:
    """How each choice made on ``select_seeds`` fares on the other seeds (the held-out ones).

    Per task and agent: the chosen configuration's mean AUC on the selection seeds and on the
    held-out seeds, the shift (held-out − selection), and, where the agent has several
    configurations, the one the held-out seeds alone would have chosen."""
    select = set(select_seeds)
    rows, csv_rows, shifts = [], [], []
    for (task, agent), c in sorted(best.items(), key=lambda kv: (task_key(kv[0][0]), agent_key(kv[0][1]))):
        if c.unscored:
            continue
        on = np.array([s in select for s in c.seeds])
        if not on.any() or on.all():
            continue
        sel, held = c.auc[on], c.auc[~on]
        grid = [g for g in configs if g.task == task and g.agent == agent]
        held_choice, compared = "", 0
        if len(grid) > 1:
            # Only the configurations run on held-out seeds can be compared on them (where
            # only the winner was, the column says so rather than "the same" by default).
            with_held = [g for g in grid if any(s not in select for s in g.seeds)]
            compared = len(with_held)

            def held_mean(g):
                mask = np.array([s not in select for s in g.seeds])
                return float(np.mean(g.auc[mask]))
            if compared > 1:
                other = max(with_held, key=held_mean)
                held_choice = "the same" if other is c else other.label
        shift = float(np.mean(held) - np.mean(sel))
        if len(grid) > 1 and not c.ill_scaled:  # a choice was made, on a task with the others' scale
            shifts.append(shift)
        pm = (lambda v: f"({_pm(v)})") if c.ill_scaled else _pm
        if held_choice:
            shown = f"{held_choice} (of {compared} with held-out seeds)"
        else:
            shown = "— (only the chosen one has held-out seeds)" if len(grid) > 1 else "—"
        rows.append([task_name(task), agent_name(agent), c.label, f"{pm(sel)} ({len(sel)})", f"{pm(held)} ({len(held)})",
                     f"({shift:+.2f})" if c.ill_scaled else f"{shift:+.2f}", shown])
        csv_rows.append([task, agent, c.config_id, len(grid), ";".join(map(str, np.array(c.seeds)[on])),
                         ";".join(map(str, np.array(c.seeds)[~on])), f"{np.mean(sel):.6f}", f"{np.mean(held):.6f}",
                         f"{shift:.6f}", held_choice, compared])
    if not rows:
        return "", []
    seeds_text = ", ".join(map(str, sorted(select)))
    md = (f"Each agent's configuration was chosen on seeds {seeds_text}; the other seeds are held out from the "
          "choice.  Normalised AUC of the chosen configuration, mean ± std (seeds), and the shift "
          "(held-out − selection); the last column names the configuration the held-out seeds alone would "
          "choose among those run on them, where the agent has several.\n\n")
    md += _markdown(["task", "agent", "chosen configuration", "selection seeds", "held-out seeds", "shift",
                     "held-out choice"], rows)
    # The summary reads only the rows where a configuration was chosen among several (elsewhere
    # the shift is seed-to-seed spread, not the choice's optimism), on tasks with a common
    # scale; the median, of the unrounded shifts ("-0.00" is negative).
    if shifts:
        md += (f"\nMedian shift over the {len(shifts)} rows where a configuration was chosen among several: "
               f"{np.median(shifts):+.2f}; negative in {sum(s < 0 for s in shifts)} of them.  In the other rows "
               "the agent had one configuration, and the shift is seed-to-seed spread.\n")
    else:
        md += ("\nNo agent here had several configurations to choose from (on a task with a common scale): "
               "every shift above is seed-to-seed spread.\n")
    (out / "heldout.md").write_text(md)
    _write_csv(out / "heldout.csv", ["task", "agent", "config", "configurations", "selection_seeds", "heldout_seeds",
                                     "selection_auc", "heldout_auc", "shift", "heldout_choice",
                                     "heldout_compared"], csv_rows)
    return md, [out / "heldout.md", out / "heldout.csv"]


def bootstrap_mean_interval(values, reps: int, seed: int = 0) -> tuple[float, float]:
    """95 % percentile-bootstrap interval of the mean over seeds (``reps`` resamples of the
    seeds with replacement; seeded, so every report gives the same)."""
    values = np.asarray(values, dtype=float)
    idx = np.random.default_rng(seed).integers(0, len(values), size=(reps, len(values)))
    low, high = np.percentile(values[idx].mean(axis=1), [2.5, 97.5])
    return float(low), float(high)


def clean_seed_bound(n: int) -> float:
    """With no violation on any of ``n`` seeds: the 95 % upper bound on the chance that a
    further seed violates (exact binomial, one-sided): 1 − 0.05^(1/n), 45 % for 5 seeds."""
    return 1.0 - 0.05 ** (1.0 / n)


def safety_tables(out: Path, configs, best, reps: int = 2000) -> tuple[str, list[Path]]:
    rows, csv_rows = [], []
    for (task, agent), c in sorted(best.items(), key=lambda kv: (task_key(kv[0][0]), agent_key(kv[0][1]))):
        train = c.final_violations()  # diverged runs too
        evals = c.summed_violations()
        episodes = c.curves.shape[1] * _eval_episodes(c)
        clean = int((train == 0).sum())
        t_ci, e_ci = bootstrap_mean_interval(train, reps), bootstrap_mean_interval(evals, reps)
        rows.append([task_name(task), c.label, f"{_pm(train, 1)} [{t_ci[0]:.1f}, {t_ci[1]:.1f}]",
                     f"{clean}/{len(train)}", f"{_pm(evals, 1)} [{e_ci[0]:.1f}, {e_ci[1]:.1f}]", str(episodes)])
        csv_rows.append([task, agent, c.config_id, len(train), *metrics.mean_std(train), int(train.max()), clean,
                         *metrics.mean_std(evals), episodes, *t_ci, *e_ci])
    n_seeds = sorted({len(c.final_violations()) for c in best.values()})
    md = ("Safety: training violations (steps with cost > 0, cumulative over training), seeds with none, "
          "evaluation violations (steps with cost > 0, summed over every evaluation episode of every epoch); "
          f"mean ± std over seeds [95 % percentile-bootstrap interval of the mean, {reps} resamples of the seeds], "
          "each agent's best configuration, its runs that diverged included.  An interval of [0.0, 0.0] says "
          "only that no seed violated: with n clean seeds, the chance that a further seed violates is below "
          "1 − 0.05^(1/n) at 95 % confidence (" + ", ".join(f"{clean_seed_bound(n):.0%} for {n}" for n in n_seeds) +
          ").\n\n")
    md += _markdown(["task", "agent", "training violations [95 % CI]", "seeds with 0", "evaluation violations [95 % CI]",
                     "evaluation episodes per seed"], rows)
    (out / "safety.md").write_text(md)
    _write_csv(out / "safety.csv", ["task", "agent", "config", "seeds", "train_violations_mean", "train_violations_std",
                                    "train_violations_max", "seeds_without_train_violation", "eval_violations_mean",
                                    "eval_violations_std", "eval_episodes_per_seed", "train_violations_low",
                                    "train_violations_high", "eval_violations_low", "eval_violations_high"], csv_rows)
    return md, [out / "safety.md", out / "safety.csv"]


def _eval_episodes(c: Config) -> int:
    return c.runs[0].eval_episodes


#: The paper's comparisons, reported as probabilities of improvement: (agent, than).
IMPROVEMENT_PAIRS = (("pag", "sag"), ("pag", "sac"))


@contextlib.contextmanager
def _seeded_numpy_global(seed: int = 0):
    """numpy's global generator seeded for the block, then restored.  rliable's stratified
    bootstrap draws its indices from ``np.random`` itself, not from the ``random_state``
    it is given, so without this the intervals change from one report to the next."""
    state = np.random.get_state()
    np.random.seed(seed)
    try:
        yield
    finally:
        np.random.set_state(state)


def rliable_tables(out: Path, configs, best, reps: int, notes: list[str]) -> tuple[str, list[Path], dict]:
    """IQM and mean with intervals per task and over all tasks, the probabilities of
    improvement of :data:`IMPROVEMENT_PAIRS`, and performance profiles; also returns the
    all-task IQM intervals and the probabilities, ``{"iqm": {agent: (point, low, high)},
    "improvement": {(a, b): (point, low, high, tasks)}}``, for the claims."""
    try:
        from rliable import library as rly
        from rliable import metrics as rmetrics
    except Exception as err:  # ImportError, or a broken install (arch/pandas versions)
        notes.append(f"rliable not available ({type(err).__name__}: {err}); no IQM table (pip install 'rllg-envs[rliable]')")
        return "", [], {}

    def aggregates(x):
        return np.array([rmetrics.aggregate_iqm(x), rmetrics.aggregate_mean(x)])

    scored = sorted({t for t, _ in best if not best[(t, _)].unscored}, key=task_key)
    tasks = comparable_tasks(best)  # the aggregates add scores across tasks: one scale
    if not tasks:
        notes.append("no task has a normalised AUC on a common scale: no rliable table")
        return "", [], {}
    agents = sorted({a for _, a in best}, key=agent_key)
    scopes = [(task_name(t), [t]) for t in tasks]
    common = [t for t in tasks if all((t, a) in best for a in agents)]
    if len(tasks) > 1:
        scopes.append((f"all {len(tasks)} tasks", tasks))  # the agents that have every task
        if common and common != tasks:
            scopes.append((f"tasks every agent has ({', '.join(task_name(t) for t in common)})", common))
    rows, csv_rows, overall, overall_runs = [], [], {}, {}
    for scope, ts in scopes:
        scores = {}
        for a in agents:
            if not all((t, a) in best for t in ts):
                continue
            scores[a], most = _runs_by_task(best, a, ts)
            n = scores[a].shape[0]
            if n < most and len(ts) == len(tasks):  # said once, for the all-task scope
                notes.append(f"rliable, {scope}: {agent_name(a)}'s chosen configurations have {n}–{most} "
                             f"runs per task; the first {n} of each are used")
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            with _seeded_numpy_global():
                point, ci = rly.get_interval_estimates(scores, aggregates, reps=reps,
                                                       random_state=np.random.RandomState(0))
        for a in scores:
            (iqm, mean), lo, hi = point[a], ci[a][0], ci[a][1]
            if ts == tasks and len(tasks) > 1:
                overall[a] = (float(iqm), float(lo[0]), float(hi[0]))
                overall_runs[a] = int(scores[a].shape[0])
            rows.append([scope, agent_name(a), f"{iqm:.2f} [{lo[0]:.2f}, {hi[0]:.2f}]",
                         f"{mean:.2f} [{lo[1]:.2f}, {hi[1]:.2f}]", str(scores[a].shape[0])])
            csv_rows.append([scope, a, scores[a].shape[0], len(ts), iqm, lo[0], hi[0], mean, lo[1], hi[1]])
    left_out = [task_name(t) for t in scored if t not in tasks]
    md = (f"rliable aggregates of the normalised AUC: IQM and mean with 95 % stratified-bootstrap confidence "
          f"intervals ({reps} repetitions), each agent's best configuration on all its seeds (for one chosen "
          "among several, the seeds that chose it too, so its intervals lean optimistic; the claims read its "
          "held-out seeds)" + (f"; without {', '.join(left_out)}, whose AUCs are ill-scaled (the notes say why)"
                               if left_out else "") + ".\n\n")
    md += _markdown(["scope", "agent", "IQM [95 % CI]", "mean [95 % CI]", "runs per task"], rows)
    files = [out / "rliable.md", out / "rliable.csv"]
    # Within-task comparisons: an ill-scaled task's runs still order correctly.
    improvement, improvement_runs, poi_md = _improvement(out, best, scored, reps, rly, rmetrics, files, notes)
    md += poi_md + _performance_profiles(out, best, tasks, agents, reps, rly, files, notes)
    (out / "rliable.md").write_text(md)
    _write_csv(out / "rliable.csv", ["scope", "agent", "runs_per_task", "tasks", "iqm", "iqm_low", "iqm_high", "mean",
                                     "mean_low", "mean_high"], csv_rows)
    return md, files, {"iqm": overall, "improvement": improvement, "iqm_runs": overall_runs, "iqm_tasks": len(tasks),
                       "improvement_runs": improvement_runs}


def _runs_by_task(best, agent: str, tasks) -> tuple[np.ndarray, int]:
    """rliable's ``(runs, tasks)`` matrix of an agent's AUCs: the first runs of each task, as
    many as the task with the fewest has; and the most runs a task has."""
    counts = [len(best[(t, agent)].auc) for t in tasks]
    n = min(counts)
    return np.stack([best[(t, agent)].auc[:n] for t in tasks], axis=1), max(counts)


def claims_view(configs, best, select_seeds) -> tuple[dict, dict]:
    """The runs the claims may use, and for each chosen agent what its choice was made on.

    An agent whose configuration was chosen among several (a grid) looks better on the
    seeds that chose it than it is: with 9 equal configurations, the best of them on 3 seeds
    beats an equal agent "significantly" about half the time.  With ``select_seeds``, the
    claims therefore read such an agent's held-out seeds only (its choice never saw them);
    without, they read every seed and say that the choice saw them too.
    Returns ``(best for the claims, {(task, agent): "held-out" | "same seeds" | "no held-out
    seeds"})``; ``best`` itself where no seed is held out from any choice."""
    grids: dict[tuple[str, str], list[Config]] = {}
    for c in configs:
        grids.setdefault((c.task, c.agent), []).append(c)
    chosen = {key for key, grid in grids.items() if len(grid) > 1 and key in best}
    if select_seeds is None:
        return best, {key: "same seeds" for key in chosen}
    select = set(select_seeds)
    view, labels = dict(best), {}
    for key in chosen:
        if not any(set(c.seeds) & select for c in grids[key]):  # select_best chose on all seeds (its note says so)
            labels[key] = "same seeds"
            continue
        keep = [s not in select for s in best[key].seeds]
        if any(keep):
            view[key], labels[key] = best[key].subset(keep), "held-out"
        else:
            del view[key]  # only selection seeds: nothing these claims may read
            labels[key] = "no held-out seeds"
    if all(v == "same seeds" for v in labels.values()):
        return best, labels
    return view, labels


def claim_intervals_of(best, reps: int, notes: list[str]) -> dict:
    """The claims' intervals (all-task IQM, probability of improvement) on ``best``, without
    writing tables (the report's tables are those of :func:`rliable_tables`)."""
    try:
        from rliable import library as rly
        from rliable import metrics as rmetrics
    except Exception:  # rliable_tables has said so already
        return {}
    scored = sorted({t for t, _ in best if not best[(t, _)].unscored}, key=task_key)
    tasks = comparable_tasks(best)
    overall, overall_runs, uneven = {}, {}, []
    if len(tasks) > 1:
        scores = {}
        for a in sorted({a for _, a in best}, key=agent_key):
            if all((t, a) in best for t in tasks):
                scores[a], most = _runs_by_task(best, a, tasks)
                if scores[a].shape[0] < most:
                    uneven.append(f"{agent_name(a)} ({scores[a].shape[0]}–{most})")
        if scores:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                with _seeded_numpy_global():
                    point, ci = rly.get_interval_estimates(scores, rmetrics.aggregate_iqm, reps=reps,
                                                           random_state=np.random.RandomState(0))
            for a in scores:
                overall[a] = (float(np.ravel(point[a])[0]), float(np.ravel(ci[a])[0]), float(np.ravel(ci[a])[1]))
                overall_runs[a] = int(scores[a].shape[0])
    scratch: list[str] = []  # _improvement's notes describe the tables; one note here describes the claims
    improvement, improvement_runs, _ = _improvement(None, best, scored, reps, rly, rmetrics, None, scratch)
    if uneven:
        notes.append("the claims' intervals: runs per task differ for " + ", ".join(uneven) +
                     " (held-out seeds of a chosen configuration against every seed elsewhere); rliable takes "
                     "the first n of each task, as many as the fewest")
    return {"iqm": overall, "improvement": improvement, "iqm_runs": overall_runs, "iqm_tasks": len(tasks),
            "improvement_runs": improvement_runs}


def _improvement(out, best, tasks, reps, rly, rmetrics, files, notes) -> tuple[dict, dict, str]:
    """P(X > Y) (rliable: the probability that a run of X beats one of Y on a task,
    averaged over the tasks both have), with 95 % stratified-bootstrap intervals.

    rliable takes one (runs, tasks) matrix per agent: where an agent's chosen configurations
    have different numbers of seeds on different tasks (a grid still running), the first
    runs of each, as many as the fewest, as in the aggregates' table; a note says so."""
    result, result_runs, rows = {}, {}, []
    for a, b in IMPROVEMENT_PAIRS:
        ts = [t for t in tasks if (t, a) in best and (t, b) in best]
        if not ts:
            continue
        pair, runs = [], []
        for agent in (a, b):
            counts = [len(best[(t, agent)].auc) for t in ts]
            n = min(counts)
            if n < max(counts):
                notes.append(f"P({agent_name(a)} > {agent_name(b)}): {agent_name(agent)}'s chosen configurations have "
                             f"{min(counts)}–{max(counts)} runs per task; the first {n} of each are used")
            pair.append(np.stack([best[(t, agent)].auc[:n] for t in ts], axis=1))
            runs.append(n)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            with _seeded_numpy_global():
                point, ci = rly.get_interval_estimates({"pair": pair}, rmetrics.probability_of_improvement,
                                                       reps=reps, random_state=np.random.RandomState(0))
        p, (lo, hi) = float(np.ravel(point["pair"])[0]), (float(np.ravel(ci["pair"])[0]), float(np.ravel(ci["pair"])[1]))
        result[(a, b)] = (p, lo, hi, ts)
        result_runs[(a, b)] = (min(runs), min(runs) * len(ts))  # (runs per task, runs in all) of the smaller
        rows.append([f"P({agent_name(a)} > {agent_name(b)})", f"{p:.2f} [{lo:.2f}, {hi:.2f}]", str(len(ts))])
    if not rows or out is None:  # out None: the claims' own intervals, no table
        return result, result_runs, ""
    _write_csv(out / "improvement.csv", ["pair", "probability", "low", "high", "tasks"],
               [[f"{a}>{b}", p, lo, hi, len(ts)] for (a, b), (p, lo, hi, ts) in result.items()])
    files.append(out / "improvement.csv")
    return result, result_runs, ("\n\nProbability of improvement (rliable; a run of the first beats one of the second on a task, "
                    "averaged over the tasks both have; 95 % stratified-bootstrap interval):\n\n"
                    + _markdown(["comparison", "probability [95 % CI]", "tasks"], rows))


def _performance_profiles(out, best, tasks, agents, reps, rly, files, notes) -> str:
    """Performance profiles of the normalised AUC over the tasks every agent has."""
    common = [t for t in tasks if all((t, a) in best for a in agents)]
    if not common:
        return ""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return ""
    scores = {}
    for a in agents:
        n = min(len(best[(t, a)].auc) for t in common)
        scores[a] = np.stack([best[(t, a)].auc[:n] for t in common], axis=1)
    tau = np.linspace(min(0.0, min(float(x.min()) for x in scores.values())), 1.0, 51)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with _seeded_numpy_global():
            profiles, cis = rly.create_performance_profile(scores, tau, reps=reps)
    fig, ax = plt.subplots(figsize=(6, 4))
    for a in agents:
        (line,) = ax.plot(tau, profiles[a], label=agent_name(a))
        ax.fill_between(tau, cis[a][0], cis[a][1], color=line.get_color(), alpha=0.2, linewidth=0)
    ax.set_xlabel("normalised AUC τ")
    ax.set_ylabel("fraction of runs with score > τ")
    ax.set_title(f"performance profiles ({len(common)} tasks)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    path = out / "profiles.png"
    fig.savefig(path, dpi=120)
    plt.close(fig)
    files.append(path)
    return (f"\n\nPerformance profiles over {', '.join(task_name(t) for t in common)}: `{path.name}` (the fraction of "
            "runs whose normalised AUC exceeds τ, 95 % stratified-bootstrap bands).\n")


# --------------------------------------------------------------------------- plots
def write_plots(out: Path, configs, best, smoothing: float, notes: list[str]) -> list[Path]:
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError as err:
        notes.append(f"matplotlib not installed ({err}); no plots (pip install 'rllg-envs[bench]')")
        return []
    files = []
    tasks = sorted({t for t, _ in best}, key=task_key)

    def curve_plot(path, title, items, column="eval_return", smooth=True, ylabel="evaluation return"):
        fig, ax = plt.subplots(figsize=(6, 4))
        for label, c in items:
            k = c.curves.shape[1]
            data = np.stack([r.column(column)[:k] for r in c.runs])
            mean, low, high = metrics.smoothed_band(data, smoothing if smooth else 0.0, band=0.5)
            x = np.arange(k)
            (line,) = ax.plot(x, mean, label=f"{label} (n={len(c.runs)})")
            ax.fill_between(x, low, high, color=line.get_color(), alpha=0.25, linewidth=0)
        ax.set_title(title)
        ax.set_xlabel("epoch (1 epoch = %s steps)" % _steps_per_epoch(items[0][1]))
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
        fig.tight_layout()
        fig.savefig(path, dpi=120)
        plt.close(fig)
        files.append(path)

    for task in tasks:
        items = [(agent_name(a), best[(task, a)]) for a in sorted({a for t, a in best if t == task}, key=agent_key)]
        curve_plot(out / f"curves_{_slug(task_name(task))}.png",
                   f"{task_name(task)}: smoothed mean over seeds ± ½ std", items)
        safety = lookup(task).safety if lookup(task) is not None else any(
            c.final_column("train_violations").any() for _, c in items)
        if safety:
            curve_plot(out / f"violations_{_slug(task_name(task))}.png",
                       f"{task_name(task)}: cumulative training violations (mean ± ½ std)", items,
                       column="train_violations", smooth=False, ylabel="training violations (cumulative)")
        for agent in sorted({c.agent for c in configs if c.task == task}, key=agent_key):
            group_ = [c for c in configs if c.task == task and c.agent == agent]
            if len(group_) > 1:
                curve_plot(out / f"configs_{_slug(task_name(task))}_{_slug(agent)}.png",
                           f"{task_name(task)}: {agent_name(agent)} configurations",
                           [(_params_text(c.params) or c.config_id, c) for c in group_])
    return files


def _steps_per_epoch(c: Config) -> int:
    return c.runs[0].steps_per_epoch


# --------------------------------------------------------------------------- entry point
def write_report(root, out=None, smoothing: float = 0.9, bootstrap_reps: int = 2000, plots: bool = True,
                 seeds=None, select_seeds=None) -> Report:
    """Write every table and plot of the sweep under ``root`` (a directory, or a list of them read
    as one: :func:`load_dirs`); returns what was written.

    ``seeds`` (e.g. ``[0, 1]``): only the runs of these seeds (the others are left out and
    said so), e.g. the seeds every agent has so far, or held-out seeds.  ``select_seeds``
    (e.g. ``[0, 1, 2]``): choose each agent's configuration on these seeds only; the tables
    then report the choice on all seeds, and ``heldout.md`` how it fares on the others."""
    # Checked first: a bad value found halfway would leave new tables beside an old report.md.
    if not (isinstance(smoothing, (int, float)) and 0 <= smoothing < 1):
        raise ValueError(f"smoothing (--smoothing) is an exponential-smoothing weight in [0, 1), got {smoothing}")
    if isinstance(bootstrap_reps, bool) or not isinstance(bootstrap_reps, int) or bootstrap_reps < 1:
        raise ValueError(f"bootstrap_reps (--bootstrap-reps) must be a positive integer, got {bootstrap_reps!r}")
    roots = [Path(r) for r in (root if isinstance(root, (list, tuple)) else [root])]
    notes: list[str] = []
    runs, incomplete = load_dirs(roots, notes)
    root = roots[0] if len(roots) == 1 else ", ".join(map(str, roots))  # for the messages and the title
    out = Path(out) if out else roots[0] / "report"
    if seeds is not None:
        kept = [r for r in runs if r.seed in set(seeds)]
        if runs and not kept:
            raise ValueError(f"no complete run of seeds {sorted(set(seeds))} below {root}; its {len(runs)} complete "
                             f"run(s) have seeds {sorted({r.seed for r in runs})}")
        if len(kept) < len(runs):
            notes.append(f"only seeds {', '.join(map(str, sorted(set(seeds))))}: {len(runs) - len(kept)} complete "
                         "run(s) of other seeds left out")
        runs = kept
    if not runs:
        raise ValueError(f"no complete run below {root} (a sweep's summary.json or rllg train's config.json)" +
                         (f"; {len(incomplete)} incomplete" if incomplete else ""))
    out.mkdir(parents=True, exist_ok=True)
    configs = group(runs, notes)
    cr, best = score(configs, notes, select_seeds)
    auc_md, files = auc_tables(out, configs, cr, best, select_seeds)
    heldout_md, f_heldout = heldout_tables(out, configs, best, select_seeds) if select_seeds is not None else ("", [])
    files += f_heldout
    safety_md, f2 = safety_tables(out, configs, best, bootstrap_reps)
    rl_md, f3, intervals = rliable_tables(out, configs, best, bootstrap_reps, notes)
    claim_best, chosen_on = claims_view(configs, best, select_seeds)
    claim_intervals = (intervals if claim_best is best else
                       claim_intervals_of(claim_best, bootstrap_reps, notes))
    claims_md = claims.claims_section(claim_best, claim_intervals, chosen_on, every_seed=best)
    stability_md = claims.ranking_stability_section(best)
    images = write_plots(out, configs, best, smoothing, notes) if plots else []
    files += f2 + f3 + images
    page = [f"# Benchmark report: {root}\n",
            f"{len(runs)} complete runs" + (f", {len(incomplete)} incomplete left out" if incomplete else "") + ".\n",
            "CR* per task (the best epoch of the seed-mean evaluation return of each agent's chosen configuration, "
            "over the paper's four agents where any ran the task): " + ", ".join(f"{task_name(t)} {v:.4g}" for t, v in cr.items()) + ".\n",
            "## Normalised AUC\n", auc_md]
    if heldout_md:
        page += ["## Held-out seeds\n", heldout_md]
    page += ["## Safety\n", safety_md]
    if rl_md:
        page += ["## rliable aggregates\n", rl_md]
    page += ["## The paper's claims at this budget\n", claims_md, "## When the rankings stop changing\n", stability_md]
    if images:
        page += ["## Learning curves\n"] + [f"![{p.stem}]({p.name})\n" for p in images]
    if notes:
        page += ["## Notes\n"] + [f"- {n}\n" for n in notes]
    (out / "report.md").write_text("\n".join(page))
    files.append(out / "report.md")
    return Report(out, files, configs, cr, best, notes, incomplete)

