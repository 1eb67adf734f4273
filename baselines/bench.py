"""``rllg bench``: a grid of agents × tasks × seeds (× hyper-parameters) under the paper's protocol.

Each run gets its own directory ``OUT/<task>/<agent>[__k=v_…]/seed<N>/``:

* ``spec.json`` — what the sweep asked for (agent, task, seed, hyper-parameters, protocol);
* ``config.json`` — the trainer's full configuration, with package versions;
* ``metrics.csv`` — one row per epoch (:data:`~rllg_envs.baselines.epoch_loop.CSV_COLUMNS`),
  the same columns for reference and third-party agents;
* ``versions.json`` — Python, torch, gymnasium, MuJoCo, … and optional SB3 / Ray versions;
* ``summary.json`` — written last, when the run is complete; its presence marks the run done;
* ``error.txt`` — the traceback of the last failed attempt, if any (removed on success);
* checkpoints (``checkpoint.pt`` + ``buffer/`` for reference agents, ``checkpoint.pkl`` for
  third-party agents with ``state_dict``), so an interrupted run resumes where it stopped.

Running the same command again skips complete runs, resumes interrupted ones and starts the
rest; asking for more ``--epochs`` than a complete run has extends it.  A run whose
directory holds a different protocol (steps per epoch, evaluation episodes, start steps) is
reported as failed rather than overwritten.

Agents: the reference names (:data:`~rllg_envs.baselines.run_config.AGENT_NAMES`), ``sb3:ALGO`` (the
Stable-Baselines3 adapter) or ``module:Class`` (the protocol of
:mod:`~rllg_envs.baselines.third_party`).  ``--grid KEY=V1,V2`` values apply to the agents
they concern: ``phi`` to PAG, ``beta`` to PIG/PAG/RG, ``delta`` and ``schedule_period``
(epochs per step of κ, the paper's 50) where the agent's β schedule on that task uses δ,
``lambda_threshold`` to the agents that switch to the guide (SAG, naive SAG, PAG), ``hidden``, ``replay_size``,
``batch_size`` to every reference agent; a third-party agent gets every key that its
``__init__`` names, and, if it takes ``**kwargs``, every key except the reference-only ones
(:data:`REFERENCE_ONLY`: the reference agents' schedule, guide and baseline keys).  An agent a key does not concern runs once.

Backends: ``local`` (a process pool of ``--workers`` processes; 0 runs in this process) and
``ray`` (``--address`` of a cluster, or a local Ray).  A run that raises, or whose worker dies,
is retried up to ``--retries`` times (not for a ``ValueError`` or ``TypeError``: a configuration
the run refuses) and, if it still fails, listed as failed with its error.
"""

from __future__ import annotations

import ast
import contextlib
import itertools
import json
import os
import time
import traceback
from dataclasses import asdict, dataclass, field
from pathlib import Path

try:
    import fcntl
except ImportError:  # Windows: sweep.json is then merged without a lock
    fcntl = None

import rllg_envs
from rllg_envs.baselines import report
from rllg_envs.baselines.config import has_delta_schedule, task_defaults
from rllg_envs.baselines.epoch_loop import atomic_write
from rllg_envs.baselines.run_config import (
    AGENT_NAMES,
    AGENT_PARAMS,
    GUIDE_AGENTS,
    PROTOCOL_OPTIONS,
    SCHEDULED_AGENTS,
    SWITCHING_AGENTS,
    check_env_id,
    check_protocol_fields,
    protocol_default,
    schedule_conflict,
)

#: Grid keys that only reference agents understand.
REFERENCE_ONLY = tuple(k for k in AGENT_PARAMS if k not in ("hidden", "replay_size", "batch_size"))
#: Grid keys that are fields of :class:`~rllg_envs.baselines.trainer.TrainConfig`.
REFERENCE_KEYS = AGENT_PARAMS
#: Runs a worker process does before it is replaced: bounds what one process accumulates
#: (compiled updates, see :data:`rllg_envs.baselines.sac.AGENTS_PER_PROCESS`; memory).
RUNS_PER_WORKER = 16
#: Protocol fields that must match for a run directory to be continued.
PROTOCOL_FIELDS = ("steps_per_epoch", "eval_episodes", "start_steps")


# --------------------------------------------------------------------------- the grid
@dataclass(frozen=True)
class Protocol:
    """What every run of a sweep shares: TrainConfig's "protocol" fields (their defaults
    and checks are TrainConfig's, :mod:`rllg_envs.baselines.run_config`)."""

    epochs: int | None = protocol_default("epochs")  # None: the task's (paper: 1000 or 2000)
    steps_per_epoch: int = protocol_default("steps_per_epoch")
    eval_episodes: int = protocol_default("eval_episodes")
    start_steps: int = protocol_default("start_steps")
    compile: bool = protocol_default("compile")

    def __post_init__(self):
        check_protocol_fields(self, as_flags=True)


@dataclass(frozen=True)
class RunSpec:
    agent: str
    task: str
    seed: int
    params: tuple = ()  # sorted (key, value) pairs
    protocol: Protocol = field(default_factory=Protocol)

    @property
    def epochs(self) -> int:
        return self.protocol.epochs or task_defaults(self.task).epochs

    @property
    def config_id(self) -> str:
        """``<agent>[__k=v_…]``: the agent and its hyper-parameters, as a folder name."""
        return report.config_id(self.agent, dict(self.params))

    @property
    def run_id(self) -> str:
        # A "module:" prefix (a user's task, see rllg_envs.registration.bare_id) is not in the path.
        return f"{self.task.rpartition(':')[2].replace('/', '_')}/{self.config_id}/seed{self.seed}"

    def to_json(self) -> dict:
        return {"agent": self.agent, "task": self.task, "seed": self.seed, "params": dict(self.params),
                "protocol": asdict(self.protocol), "epochs": self.epochs, "run_id": self.run_id}

    @classmethod
    def from_json(cls, d: dict) -> "RunSpec":
        params = tuple(sorted((k, tuple(v) if isinstance(v, list) else v) for k, v in d["params"].items()))
        return cls(d["agent"], d["task"], int(d["seed"]), params, Protocol(**d["protocol"]))


def parse_value(text: str):
    """A grid value: ``64-64`` → (64, 64), numbers and booleans as Python literals, else a string."""
    text = text.strip()
    if "-" in text[1:] and all(p.isdigit() for p in text.split("-")):
        return tuple(int(p) for p in text.split("-"))
    try:
        return ast.literal_eval(text)
    except (ValueError, SyntaxError):
        return text


def parse_grid(items: list[str] | None) -> dict[str, list]:
    """``["phi=0.3,0.5", "delta=0.8"]`` → ``{"phi": [0.3, 0.5], "delta": [0.8]}``."""
    grid: dict[str, list] = {}
    for item in items or ():
        key, sep, values = item.partition("=")
        key = key.strip().replace("-", "_")
        if not sep or not key or not values.strip():
            raise ValueError(f"--grid expects KEY=V1,V2,…, got {item!r}")
        if key in grid:
            raise ValueError(f"--grid key {key!r} given twice")
        grid[key] = [parse_value(v) for v in values.split(",")]
    return grid


def resolve_tasks(tasks: list[str]) -> list[str]:
    out: list[str] = []
    for t in tasks:
        names = sorted(rllg_envs.TASKS) if t == "all" else [t]
        for name in names:
            check_env_id(name)  # before any other lookup imports a "module:" prefix
            if name not in out:
                out.append(name)
    return out


def applies(agent: str, task: str, key: str) -> bool:
    """Whether grid key ``key`` is a hyper-parameter of ``agent`` on ``task`` (see the module docstring)."""
    if agent in AGENT_NAMES:
        if key == "phi":
            return agent == "pag"
        if key == "beta":
            return agent in SCHEDULED_AGENTS
        if key in ("delta", "schedule_period"):
            return has_delta_schedule(agent, task)
        if key == "lambda_threshold":
            return agent in SWITCHING_AGENTS
        return key in REFERENCE_KEYS
    from rllg_envs.baselines.third_party import accepted_keywords, load_agent_class

    cls, _ = load_agent_class(agent)
    named, var_kw = accepted_keywords(cls)
    return key in named or (var_kw and key not in REFERENCE_ONLY)


def expand(agents: list[str], tasks: list[str], seeds: list[int], grid: dict[str, list] | None = None,
           protocol: Protocol = Protocol()) -> list[RunSpec]:
    """Every run of the sweep, in a stable order (agent, task, configuration, seed)."""
    grid = grid or {}
    for agent in agents:
        check_agent(agent)
    used: set[str] = set()
    specs = []
    for agent, task in itertools.product(agents, tasks):
        keys = [k for k in sorted(grid) if applies(agent, task, k)]
        used.update(keys)
        for values in itertools.product(*(grid[k] for k in keys)):
            params = tuple(zip(keys, values))
            specs += [RunSpec(agent, task, seed, params, protocol) for seed in seeds]
    unused = sorted(set(grid) - used)
    if unused:
        flags = [{"seed": "--seeds", "compile": "--no-compile"}.get(k, f"--{k.replace('_', '-')}")
                 for k in unused if k in PROTOCOL_OPTIONS or k == "seed"]
        hint = f" ({', '.join(flags)}: a flag of the whole sweep, not a grid key)" if flags else ""
        raise ValueError(f"--grid key(s) {unused} apply to none of the agents {agents} on {tasks}{hint}")
    # Two runs with one id would train into one folder at once (--agent sac --agent sac,
    # --grid phi=0.3,0.30).
    seen: dict[str, RunSpec] = {}
    for spec in specs:
        if spec.run_id in seen:
            raise ValueError(f"run {spec.run_id} is asked for twice (a repeated --agent, --task, --seeds "
                             f"value or --grid value); give each once")
        seen[spec.run_id] = spec
    return specs


def check_agent(agent: str) -> None:
    """Fail early, in the driver, for an unknown name or a bad ``module:Class``."""
    if agent in AGENT_NAMES:
        return
    if ":" not in agent:
        raise ValueError(f"unknown agent {agent!r}: use one of {sorted(AGENT_NAMES)}, sb3:ALGO or module:Class")
    from rllg_envs.baselines.third_party import load_agent_class

    load_agent_class(agent)


def check_guides(specs: list[RunSpec]) -> None:
    """Refuse, before any run starts, agents that need a guide their task cannot give: an
    env that is not an RLLG task, or a guide that fails to load (damaged weights)."""
    from rllg_envs.registration import lookup

    problems = []
    for agent, task in sorted({(s.agent, s.task) for s in specs}):
        needs = agent in GUIDE_AGENTS if agent in AGENT_NAMES else _third_party_uses_guide(agent)
        if not needs:
            continue
        spec = lookup(task)
        if spec is None:
            problems.append(f"  {agent} on {task}: not an RLLG task, so it has no guide (rllg_envs.register_task "
                            "declares one)")
            continue
        try:
            spec.guide()
        except Exception as err:  # noqa: BLE001 — a guide that fails to load: the run could not start
            problems.append(f"  {agent} on {task}: its guide failed to load: {type(err).__name__}: {err}")
    if problems:
        raise ValueError("these agents need a guide their task cannot give:\n" + "\n".join(problems))


def _third_party_uses_guide(agent: str) -> bool:
    from rllg_envs.baselines.third_party import load_agent_class

    return bool(getattr(load_agent_class(agent)[0], "uses_guide", False))


# --------------------------------------------------------------------------- one run
def _protocol_diff(spec: RunSpec, run_dir: Path) -> dict:
    """{field: (the run's, ours)} where ``run_dir`` holds a run of another protocol."""
    spec_path = run_dir / "spec.json"
    if not spec_path.exists():
        return {}
    try:
        old = json.loads(spec_path.read_text())["protocol"]
    except (json.JSONDecodeError, KeyError, TypeError) as err:
        raise ValueError(f"{spec_path} is damaged ({type(err).__name__}: {err}); remove the run's folder to "
                         "run it again") from None
    return {k: (old[k], getattr(spec.protocol, k)) for k in PROTOCOL_FIELDS if old[k] != getattr(spec.protocol, k)}


def _schedule_conflict(spec: RunSpec, run_dir: Path) -> str | None:
    """Why continuing the checkpoint in ``run_dir`` under ``spec`` would change its β
    schedule (a period scaled by ``schedule_period=auto`` to another budget), or ``None``."""
    if spec.agent not in AGENT_NAMES or not (run_dir / "checkpoint.pt").exists() or not (run_dir / "config.json").exists():
        return None
    return schedule_conflict(json.loads((run_dir / "config.json").read_text()),
                             _train_config(spec, run_dir).beta_schedule())


def _not_extendable(run_dir: Path) -> str | None:
    """Why a complete run cannot be extended in place, or ``None``: an agent without
    ``state_dict`` (SB3's adapter among them) keeps no checkpoint, so "more epochs" would
    retrain it from epoch 0 over the complete run."""
    try:
        stored = json.loads((run_dir / "config.json").read_text())
    except (OSError, json.JSONDecodeError):
        return None
    if stored.get("resumable", True) or (run_dir / "checkpoint.pkl").exists():
        return None
    return ("its agent keeps no checkpoint (no state_dict), so it would train again from epoch 0 over the "
            "complete run; use another --out, or remove the run's folder to train it from the start")


def planned(spec: RunSpec, out) -> tuple[str, int]:
    """What running ``spec`` into ``out`` would do, without doing it (``--dry-run``), and how
    many of its epochs are there already:

    * ``("complete", n)``: nothing, it has its epochs;
    * ``("resume", k)``: continue from its checkpoint (``k`` epochs in ``metrics.csv``; a kill
      between a row and its checkpoint may leave one more row than the checkpoint holds);
    * ``("start", 0)``: train it from the start, also where rows are there without a
      checkpoint (CSVs copied from another machine: the run begins again);
    * ``("conflict", n)``: it would stop with an error (another protocol, more epochs than
      asked for, or a checkpoint whose β schedule the new budget changes: a period scaled by
      ``--schedule-period auto``)."""
    d = Path(out) / spec.run_id
    if _protocol_diff(spec, d):
        return "conflict", 0
    if (d / "summary.json").exists():
        done = int(json.loads((d / "summary.json").read_text())["epochs"])
        if done >= spec.epochs:
            return ("complete" if done == spec.epochs else "conflict"), done
        if _not_extendable(d):
            return "conflict", done
    checkpoint = "checkpoint.pt" if spec.agent in AGENT_NAMES else "checkpoint.pkl"
    if (d / checkpoint).exists() and (d / "metrics.csv").exists() and (d / "config.json").exists():
        if _schedule_conflict(spec, d):
            return "conflict", 0
        with open(d / "metrics.csv") as f:
            rows = max(sum(1 for _ in f) - 1, 0)  # less the header
        return "resume", min(rows, spec.epochs)
    return "start", 0


def run_one(spec_json: dict, out_root: str) -> dict:
    """Run, resume or skip one run; never raises for the run's own errors (returns status "failed").

    Module-level and taking plain data, so a process pool or Ray can ship it.
    """
    t0 = time.time()
    spec = RunSpec.from_json(spec_json)
    run_dir = Path(out_root) / spec.run_id
    result = {"run_id": spec.run_id, "spec": spec.to_json(), "dir": str(run_dir)}
    try:
        status = _run(spec, run_dir)
        (run_dir / "error.txt").unlink(missing_ok=True)
        summary = json.loads((run_dir / "summary.json").read_text())
        result.update(status=status, summary={k: summary[k] for k in SUMMARY_KEYS})
    except Exception as err:  # noqa: BLE001 — reported, retried, listed
        run_dir.mkdir(parents=True, exist_ok=True)
        (run_dir / "error.txt").write_text(traceback.format_exc())
        result.update(status="failed", error=f"{type(err).__name__}: {err}")
    result["seconds"] = time.time() - t0
    return result


#: Errors a retry cannot mend: a configuration the run refuses, or a call that does not fit.
NOT_RETRIED = ("ValueError", "TypeError")

SUMMARY_KEYS = ("epochs", "env_steps", "final_eval_return", "best_eval_return", "mean_eval_return",
                "train_violations", "eval_violations")


def _run(spec: RunSpec, run_dir: Path) -> str:
    # One core per run: inductor would otherwise compile with a pool as wide as the node
    # (up to 32 processes a run on a big node); read when torch first loads inductor.
    os.environ.setdefault("TORCHINDUCTOR_COMPILE_THREADS", "1")
    import torch

    torch.set_num_threads(1)
    summary_path = run_dir / "summary.json"
    spec_path = run_dir / "spec.json"
    diff = _protocol_diff(spec, run_dir)
    if diff:
        raise ValueError(f"{run_dir} holds a run with another protocol {diff} (theirs, ours); use another --out")
    conflict = _schedule_conflict(spec, run_dir)  # before anything is changed: the run stays complete
    if conflict:
        raise ValueError(f"cannot continue {run_dir}: {conflict}")
    if summary_path.exists():
        done = json.loads(summary_path.read_text())["epochs"]
        if done == spec.epochs:
            return "skipped"
        if done > spec.epochs:
            raise ValueError(f"{run_dir} is complete with {done} epochs, more than the {spec.epochs} asked for")
        why = _not_extendable(run_dir)
        if why:  # before anything is changed: the run stays complete
            raise ValueError(f"cannot extend {run_dir} from {done} to {spec.epochs} epochs: {why}")
        summary_path.unlink()  # more epochs asked for: extend the run
    run_dir.mkdir(parents=True, exist_ok=True)
    # Atomic: a kill mid-write must not leave a half file that every later attempt trips on.
    atomic_write(spec_path, lambda f: f.write(json.dumps(spec.to_json(), indent=2).encode()))
    atomic_write(run_dir / "versions.json", lambda f: f.write(json.dumps(package_versions(), indent=2).encode()))
    started = (run_dir / "metrics.csv").exists()
    resumed = (_run_reference if spec.agent in AGENT_NAMES else _run_third_party)(spec, run_dir, started)
    write_summary(spec, run_dir)
    return "resumed" if resumed else "complete"


def _train_config(spec: RunSpec, run_dir: Path):
    from rllg_envs.baselines.run_config import TrainConfig  # torch-free: a dry run validates without torch

    p = spec.protocol
    return TrainConfig(agent=spec.agent, env=spec.task, seed=spec.seed, epochs=spec.epochs,
                       steps_per_epoch=p.steps_per_epoch, eval_episodes=p.eval_episodes, start_steps=p.start_steps,
                       out=str(run_dir), compile=p.compile, progress=False, **dict(spec.params))


def _protocol_config(spec: RunSpec, run_dir: Path):
    from rllg_envs.baselines.third_party import ProtocolConfig

    p = spec.protocol
    return ProtocolConfig(agent=spec.agent, env=spec.task, seed=spec.seed, epochs=spec.epochs,
                          steps_per_epoch=p.steps_per_epoch, eval_episodes=p.eval_episodes,
                          start_steps=p.start_steps, out=str(run_dir), agent_kwargs=dict(spec.params),
                          progress=False)


def validate(specs: list[RunSpec]) -> None:
    """Check every run's configuration as its trainer will, so that a bad value fails the
    sweep before anything is created, not every run after it is launched."""
    for spec in specs:
        try:
            (_train_config if spec.agent in AGENT_NAMES else _protocol_config)(spec, Path(".")).validate()
        except (TypeError, ValueError) as err:
            raise ValueError(f"{spec.run_id}: {err}") from None


def _run_reference(spec: RunSpec, run_dir: Path, started: bool) -> bool:
    """Train (or continue) a reference agent with the trainer; returns whether it resumed a checkpoint."""
    from rllg_envs.baselines.epoch_loop import clear_run
    from rllg_envs.baselines.trainer import train

    # A run killed during its first epoch has no checkpoint: the trainer starts it again;
    # one killed before it wrote its config.json is only a stub: start it afresh.
    if started and not (run_dir / "config.json").exists():
        clear_run(run_dir)
        started = False
    resumed = started and (run_dir / "checkpoint.pt").exists()
    train(_train_config(spec, run_dir), resume=started)
    return resumed


def _run_third_party(spec: RunSpec, run_dir: Path, started: bool) -> bool:
    from rllg_envs.baselines.third_party import train_protocol

    resumed = started and (run_dir / "checkpoint.pkl").exists()
    train_protocol(_protocol_config(spec, run_dir), resume=started)
    return resumed


def write_summary(spec: RunSpec, run_dir: Path) -> dict:
    """``summary.json`` from ``metrics.csv``; fails if the run has fewer epochs than asked for."""
    import csv
    import math

    with open(run_dir / "metrics.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    if len(rows) != spec.epochs:
        raise RuntimeError(f"{run_dir}: metrics.csv has {len(rows)} epochs, expected {spec.epochs}")
    returns = [float(r["eval_return"]) for r in rows]
    summary = {
        "spec": spec.to_json(),
        "status": "complete",
        "epochs": len(rows),
        "env_steps": int(float(rows[-1]["env_steps"])),
        "final_eval_return": returns[-1],
        "best_eval_return": max(returns),
        "mean_eval_return": sum(returns) / len(returns),
        "train_violations": int(float(rows[-1]["train_violations"])),
        "eval_violations": int(sum(float(r["eval_violations"]) for r in rows)),
        "train_seconds": sum(float(r["epoch_seconds"]) for r in rows if not math.isnan(float(r["epoch_seconds"]))),
        "finished": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
        "versions": package_versions(),
    }
    atomic_write(run_dir / "summary.json", lambda f: f.write(json.dumps(summary, indent=2).encode()))
    return summary


def package_versions() -> dict:
    from importlib.metadata import PackageNotFoundError, version

    from rllg_envs.baselines.epoch_loop import versions

    out = versions()
    for dist in ("stable-baselines3", "ray", "pybullet", "scipy"):
        try:
            out[dist] = version(dist)
        except PackageNotFoundError:
            pass
    return out


# --------------------------------------------------------------------------- backends
def _local_map(specs: list[RunSpec], out: str, workers: int):
    """Yield ``(spec, result)`` as runs finish; a dead worker gives a failed result."""
    if workers == 0:
        for spec in specs:
            yield spec, run_one(spec.to_json(), out)
        return
    import multiprocessing as mp
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait

    # Workers are recycled by giving each pool at most RUNS_PER_WORKER runs per worker, then a
    # fresh pool.  Not max_tasks_per_child: with the spawn context it deadlocks once the first
    # workers retire (CPython 3.11.7 here: a sweep of 42 runs on 2 workers hung after 32).
    chunk = max(1, workers) * RUNS_PER_WORKER
    for start in range(0, len(specs), chunk):
        batch = specs[start:start + chunk]
        pool = ProcessPoolExecutor(max_workers=min(workers, len(batch)), mp_context=mp.get_context("spawn"))
        try:
            futures = {pool.submit(run_one, spec.to_json(), out): spec for spec in batch}
            pending = set(futures)
            while pending:
                # A timed wait: a blocking one is not interrupted by Ctrl-C (seen here: the
                # driver heard it only when a run ended).
                done, pending = wait(pending, timeout=1.0, return_when=FIRST_COMPLETED)
                for future in done:
                    spec = futures[future]
                    try:
                        yield spec, future.result()
                    except Exception as err:  # noqa: BLE001 — e.g. BrokenProcessPool: the worker died
                        yield spec, _crashed(spec, out, err)
        except BaseException:
            # Ctrl-C (or a consumer that stops): a plain shutdown would first run every queued
            # run to its end.  Drop the queue and stop the workers; each run resumes from its
            # last checkpoint (files are written atomically).
            _stop_workers(pool)
            raise
        pool.shutdown(wait=True)


def _stop_workers(pool) -> None:
    # The processes first: shutdown() forgets them.  (CPython's attribute; 3.14 has terminate_workers.)
    processes = list((getattr(pool, "_processes", None) or {}).values())
    for process in processes:
        process.terminate()
    pool.shutdown(wait=False, cancel_futures=True)
    for process in processes:
        process.join(timeout=10)


def _ray_map(specs: list[RunSpec], out: str, address: str | None, ray_init: dict | None):
    try:
        import ray
    except ImportError as err:
        raise ValueError(f"--backend ray needs Ray: pip install 'rllg-envs[ray]' ({err})") from None
    if not ray.is_initialized():
        ray.init(address=address, **(ray_init or {}))
    remote = ray.remote(num_cpus=1, max_retries=0, max_calls=RUNS_PER_WORKER)(run_one)
    refs = {remote.remote(spec.to_json(), out): spec for spec in specs}
    while refs:
        done, _ = ray.wait(list(refs), num_returns=1)
        spec = refs.pop(done[0])
        try:
            yield spec, ray.get(done[0])
        except Exception as err:  # noqa: BLE001 — a worker that died, a lost node, …
            yield spec, _crashed(spec, out, err)


def _crashed(spec: RunSpec, out: str, err: Exception) -> dict:
    error = f"worker lost: {type(err).__name__}: {err}"
    run_dir = Path(out) / spec.run_id
    try:  # the listing points at error.txt: this attempt's, not an older one's
        run_dir.mkdir(parents=True, exist_ok=True)
        (run_dir / "error.txt").write_text(error + "\n")
    except OSError:
        pass
    return {"run_id": spec.run_id, "spec": spec.to_json(), "dir": str(run_dir), "status": "failed",
            "error": error, "seconds": float("nan")}


def default_workers() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:
        return os.cpu_count() or 1


def check_sweep_options(out, backend: str = "local", workers: int | None = None, retries: int = 2) -> None:
    """The sweep's own options (``rllg bench --dry-run`` checks them too)."""
    if backend not in ("local", "ray"):
        raise ValueError(f"unknown backend {backend!r}: local or ray")
    if retries < 0:
        raise ValueError(f"retries must be >= 0, got {retries}")
    if workers is not None and workers < 0:
        raise ValueError(f"workers must be >= 0, got {workers}")
    if Path(out).exists() and not Path(out).is_dir():
        raise FileExistsError(f"--out {out} is a file, not a sweep's directory")


def run_sweep(specs: list[RunSpec], out: str, backend: str = "local", workers: int | None = None,
              address: str | None = None, retries: int = 2, ray_init: dict | None = None, log=print) -> list[dict]:
    """Run every spec (skipping complete ones), retrying failures; returns one final result per run.

    Also merges this invocation's runs, their status, attempts and errors into
    ``OUT/sweep.json`` (:func:`record_sweep`).
    """
    check_sweep_options(out, backend, workers, retries)
    # Absolute, resolved here: a Ray worker resolves a relative path against its own
    # working directory (the raylet's, on each node), not the driver's.
    out = str(Path(out).resolve())
    workers = default_workers() if workers is None else workers
    Path(out).mkdir(parents=True, exist_ok=True)
    final: dict[str, dict] = {}
    attempts = {s.run_id: 0 for s in specs}
    errors: dict[str, list[str]] = {s.run_id: [] for s in specs}
    pending = list(specs)
    while pending:
        stream = _local_map(pending, out, workers) if backend == "local" else _ray_map(pending, out, address, ray_init)
        retry = []
        for spec, result in stream:
            attempts[spec.run_id] += 1
            result["attempts"] = attempts[spec.run_id]
            if result["status"] == "failed":
                errors[spec.run_id].append(result["error"])
                result["errors"] = list(errors[spec.run_id])
                again = attempts[spec.run_id] <= retries and not result["error"].startswith(NOT_RETRIED)
                log(f"[{'retry' if again else 'FAILED'}] {spec.run_id} (attempt {attempts[spec.run_id]}): {result['error']}")
                if again:
                    retry.append(spec)
            else:
                s = result["summary"]
                log(f"[{result['status']}] {spec.run_id}: {s['epochs']} epochs, final eval return "
                    f"{s['final_eval_return']:.1f}, training violations {s['train_violations']} ({result['seconds']:.0f} s)")
            final[spec.run_id] = result
        pending = retry
    results = [final[s.run_id] for s in specs]
    record_sweep(Path(out), results, backend)
    return results


SWEEP_RECORD_KEYS = ("run_id", "status", "attempts", "errors", "seconds")


def record_sweep(out: Path, results: list[dict], backend: str) -> None:
    """Merge this invocation's results into ``OUT/sweep.json``, one entry per run.

    Two ``rllg bench`` commands may share a sweep directory (two slots of one machine,
    seed-major, each taking its own seeds): each rewrites only its own runs' entries, under
    an exclusive lock on ``OUT/sweep.json.lock``, so neither loses the other's.  An entry
    keeps its first place in the file and holds its run's latest status and when it was
    reported; ``backend`` and ``finished`` are the last invocation's.
    """
    finished = time.strftime("%Y-%m-%dT%H:%M:%S%z")
    path = out / "sweep.json"
    with _exclusive(out / "sweep.json.lock"):
        try:
            runs = {r["run_id"]: r for r in json.loads(path.read_text())["runs"]}
        except (FileNotFoundError, ValueError, KeyError, TypeError):  # none yet, or not ours: start it again
            runs = {}
        for r in results:
            runs[r["run_id"]] = {**{k: r.get(k) for k in SWEEP_RECORD_KEYS}, "backend": backend, "reported": finished}
        listing = {"out": str(out), "backend": backend, "finished": finished, "runs": list(runs.values())}
        atomic_write(path, lambda f: f.write(json.dumps(listing, indent=2).encode()))


@contextlib.contextmanager
def _exclusive(lock_path: Path):
    """An exclusive advisory lock on ``lock_path`` (blocking); no lock where fcntl is missing (Windows)."""
    with open(lock_path, "a") as f:
        if fcntl is not None:
            fcntl.flock(f, fcntl.LOCK_EX)
        try:
            yield
        finally:
            if fcntl is not None:
                fcntl.flock(f, fcntl.LOCK_UN)


def listing(results: list[dict]) -> str:
    """The sweep's final listing: counts by status, then every failed run and why."""
    counts: dict[str, int] = {}
    for r in results:
        counts[r["status"]] = counts.get(r["status"], 0) + 1
    lines = [f"{len(results)} runs: " + ", ".join(f"{n} {k}" for k, n in sorted(counts.items()))]
    for r in results:
        if r["status"] == "failed":
            lines.append(f"  FAILED {r['run_id']} after {r['attempts']} attempt(s): {r['error']} (see {r['dir']}/error.txt)")
    return "\n".join(lines)
