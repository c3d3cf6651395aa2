"""The one run-length helper (pmp_shoot.runs.runs), checked against itertools.groupby."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from pmp_shoot.runs import runs


def _reference(items, key=None):
    out, start = [], 0
    for k, group in itertools.groupby(items, key=key):
        n = len(list(group))
        out.append((k, start, start + n))
        start += n
    return out


@pytest.mark.parametrize("items", [[], [7], [1, 1, 2, 2, 2, 1], list("aabccc"), [None, None, 0, None]])
def test_runs_are_the_maximal_runs(items):
    assert runs(items) == _reference(items)


def test_runs_cover_the_input_without_gaps():
    rng = np.random.default_rng(0)
    cls = rng.integers(0, 3, size=200)
    out = runs(cls)
    assert [(int(v), a, b) for v, a, b in out] == [(int(v), a, b) for v, a, b in _reference(cls)]
    assert out[0][1] == 0 and out[-1][2] == len(cls)
    assert all(b0 == a1 for (_, _, b0), (_, a1, _) in zip(out[:-1], out[1:]))
    assert all(np.all(cls[a:b] == v) for v, a, b in out)
    assert all(out[q][0] != out[q + 1][0] for q in range(len(out) - 1))


def test_a_key_and_a_generator():
    arcs = [{"kind": "bang+", "t": 0}, {"kind": "bang+", "t": 1}, {"kind": "singular", "t": 2}]
    assert runs((a for a in arcs), key=lambda a: a["kind"]) == [("bang+", 0, 2), ("singular", 2, 3)]
    mask = np.array([False, True, True, False, True])
    assert [(a, b) for v, a, b in runs(mask) if v] == [(1, 3), (4, 5)]


def test_unequal_keys_split():
    """Keys compared with ==: NaN is a run of its own; a tuple key compares element-wise."""
    out = runs([1.0, float("nan"), float("nan"), 1.0])
    assert [(a, b) for _, a, b in out] == [(0, 1), (1, 2), (2, 3), (3, 4)]
    assert runs([(1, None), (1, None), (-1, None)]) == [((1, None), 0, 2), ((-1, None), 2, 3)]
