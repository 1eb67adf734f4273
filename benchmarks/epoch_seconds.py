"""Seconds per epoch of each (task, agent), measured in committed runs, for the cost estimate of
``rllg bench --preset paper --dry-run`` (``baselines/epoch_seconds.json``).

    python benchmarks/epoch_seconds.py results/reference-100 [--out baselines/epoch_seconds.json]

For every complete run below the directory (``summary.json``), the median ``epoch_seconds``
of its epochs after the first (which holds the compile); per task and agent, the median
over its runs (every configuration and seed).  The runs ran two at a time on the 2-core
development machine, so each figure is the wall time of one core, under that load.
"""

from __future__ import annotations

import argparse
import csv
import json
import statistics
from pathlib import Path

OUT = Path(__file__).resolve().parents[1] / "baselines" / "epoch_seconds.json"


def measure(root: Path) -> dict:
    per: dict[str, dict[str, list[float]]] = {}
    commits = set()
    for summary in sorted(root.rglob("summary.json")):
        d = summary.parent
        spec = json.loads((d / "spec.json").read_text())
        with open(d / "metrics.csv", newline="") as f:
            secs = [float(r["epoch_seconds"]) for r in list(csv.DictReader(f))[1:]]
        if secs:
            per.setdefault(spec["task"], {}).setdefault(spec["agent"], []).append(statistics.median(secs))
        versions = d / "versions.json"
        if versions.exists():
            commits.add(json.loads(versions.read_text()).get("rllg_envs", "?"))
    return {task: {agent: round(statistics.median(v), 3) for agent, v in sorted(agents.items())}
            for task, agents in sorted(per.items())}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("root", type=Path)
    parser.add_argument("--out", type=Path, default=OUT)
    parser.add_argument("--machine", default="the 2-core x86_64 development VM, two runs at a time")
    parser.add_argument("--code", default="", help="the code version the runs used (a commit)")
    args = parser.parse_args()
    data = {"machine": args.machine, "source": f"{args.root}" + (f" at code {args.code}" if args.code else ""),
            "seconds": measure(args.root)}
    args.out.write_text(json.dumps(data, indent=2) + "\n")
    print(json.dumps(data, indent=2))


if __name__ == "__main__":
    main()
