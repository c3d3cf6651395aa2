"""Maximal runs of equal consecutive items: the one run-length loop of the package.

A structure's arcs merged by kind, a sampled control's classes (bang, interior, saturated), the
sign sequence of a guess's arcs and the True stretches of a mask are each the runs of one key
over a sequence.  This module imports nothing from pmp_shoot: every layer may use it.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from typing import Any

__all__ = ["runs"]


def runs(items: Iterable[Any], key: Callable[[Any], Any] | None = None) -> list[tuple[Any, int, int]]:
    """The maximal runs of consecutive items with equal keys, in order.

    Args:
        items: a finite iterable (a list, a tuple, a 1-d numpy array, a generator).
        key: the value compared between neighbours, ``key(item)``; the item itself by default.
            Keys are compared with ``==`` only (they need not be hashable or ordered); a key
            unequal to itself (NaN) makes a run of one item.

    Returns:
        One ``(key, start, stop)`` per run: ``items[start:stop]`` is the run (``stop``
        exclusive) and ``key`` the key of its first item.  The runs cover ``0 .. len(items)``
        without gaps; an empty input gives ``[]``.
    """
    out: list[tuple[Any, int, int]] = []
    current: Any = None
    start = count = 0
    for count, item in enumerate(items, start=1):
        k = item if key is None else key(item)
        if count == 1:
            current = k
        elif not bool(k == current):
            out.append((current, start, count - 1))
            current, start = k, count - 1
    if count:
        out.append((current, start, count))
    return out
