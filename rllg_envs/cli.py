"""The ``rllg`` command line.

``rllg rollouts`` needs only the core package; commands that train agents import torch
lazily, so a core install gives a clear message instead of an import error.
"""

from __future__ import annotations

import argparse
import sys

import rllg_envs
from rllg_envs import GuideUnavailableError, UnknownGuideError, UnknownTaskError

#: Errors that are the user's input, reported as one line rather than a traceback.
USAGE_ERRORS: tuple[type[Exception], ...] = (UnknownTaskError, UnknownGuideError, GuideUnavailableError)


def _rollouts(args) -> int:
    from rllg_envs import rollouts

    tasks = args.env or sorted(rllg_envs.TASKS)
    for task in tasks:
        rllg_envs.task_spec(task)  # unknown ids fail before any work
    stats = rollouts.report(tasks, episodes=args.episodes, seed=args.seed)
    print(rollouts.markdown(stats, args.episodes, args.seed))
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="rllg", description="RLLG tasks, guides and reference agents.")
    parser.add_argument("--version", action="version", version=f"rllg-envs {rllg_envs.__version__}")
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("rollouts", help="random vs guide-switched vs guide-only rollouts on each task")
    p.add_argument("--env", action="append", help="task id (repeatable; default: all)")
    p.add_argument("--episodes", type=int, default=5)
    p.add_argument("--seed", type=int, default=0)
    p.set_defaults(func=_rollouts)
    return parser


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except USAGE_ERRORS as err:
        parser.exit(2, f"rllg {args.command}: error: {err.args[0] if err.args else err}\n")


if __name__ == "__main__":
    sys.exit(main())
