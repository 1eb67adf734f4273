"""Error helpers shared by the lookups of tasks, guides and reference scores."""

from __future__ import annotations

import difflib
import os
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
    # Compared without the prefix and suffix the two share ("rllg/" and "-v0" of task ids,
    # the "--" of flags): that text alone made "RLLG/Nope-v0" close to "RLLG/BallInCup-v0".
    best, best_ratio = None, 0.0
    for lower, original in by_lower.items():
        a, b = _without_shared_affixes(key, lower)
        ratio = difflib.SequenceMatcher(None, a, b).ratio()
        if ratio > best_ratio:  # the first of equals
            best, best_ratio = original, ratio
    return best if best_ratio >= 0.6 else None


_SEPARATORS = "/-_:."


def _without_shared_affixes(a: str, b: str) -> tuple[str, str]:
    """``a`` and ``b`` without a first segment and a last segment they share (up to the
    first separator, from the last one: a namespace, a version, a flag's dash)."""
    prefix = os.path.commonprefix([a, b])
    firsts = [prefix.find(c) for c in _SEPARATORS if c in prefix]
    if firsts:
        cut = min(firsts) + 1
        a, b = a[cut:], b[cut:]
    suffix = os.path.commonprefix([a[::-1], b[::-1]])[::-1]
    lasts = [suffix.rfind(c) for c in _SEPARATORS if c in suffix]
    if lasts:
        n = len(suffix) - max(lasts)
        if n < len(a) and n < len(b):
            a, b = a[:-n], b[:-n]
    return a, b


def did_you_mean(name: object, candidates: Iterable[str]) -> str:
    """``" did you mean 'x'?"`` for the closest candidate, or ``""``."""
    match = closest(name, candidates)
    return "" if match is None or match == name else f" did you mean {match!r}?"
