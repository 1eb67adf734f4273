"""Error helpers shared by the lookups of tasks, guides and reference scores."""

from __future__ import annotations

import difflib
from typing import Iterable


class PlainKeyError(KeyError):
    """A ``KeyError`` whose ``str()`` is its message as written.

    ``KeyError.__str__`` repr-quotes a single argument (it expects a key), which wraps a
    sentence in quotes and escapes the quotes inside it.
    """

    def __str__(self) -> str:
        if len(self.args) == 1:
            return str(self.args[0])
        return super().__str__()


def closest(name: object, candidates: Iterable[str]) -> str | None:
    """The candidate closest to ``name`` (case-insensitive), or None if none is close."""
    if not isinstance(name, str):
        return None
    by_lower: dict[str, str] = {}
    for c in candidates:
        by_lower.setdefault(c.lower(), c)
    key = name.lower()
    if key in by_lower:
        return by_lower[key]
    matches = difflib.get_close_matches(key, list(by_lower), n=1, cutoff=0.6)
    return by_lower[matches[0]] if matches else None


def did_you_mean(name: object, candidates: Iterable[str]) -> str:
    """``" did you mean 'x'?"`` for the closest candidate, or ``""``."""
    match = closest(name, candidates)
    return "" if match is None or match == name else f" did you mean {match!r}?"
