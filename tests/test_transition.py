"""The structure transition in the u3 bound at I = 0.12 (the paper's Remark 4.2), fast checks.

- |u3| <= 0.08: multiple shooting warm-started from a coarse Heun transcription (N = 200) gives a
  totally bang-bang extremal with H = 1 and the terminal conditions to 1e-9, its t_f within the
  Heun error of the transcription's;
- a coarse transcription (N = 200) has u3-singular arcs at b3 = 0.2 and none at b3 = 0.08;
- the structure of a continuation point ignores zero-length arcs (a control switching twice in
  one instant).
"""

from __future__ import annotations

import numpy as np
import pytest

from pmp_shoot import transcription as T
from pmp_shoot.continuation import _structure
from pmp_shoot.integrate import HamiltonianFlow
from pmp_shoot.models import get_model
from pmp_shoot.transition import artefact_verdict, classify
from pmp_shoot.warmstart import shoot_from_transcription

MODEL = get_model("underwater_vehicle")
SMALL = {"I": 0.12, "b3": 0.08}


@pytest.fixture(scope="module")
def small_bound():
    tr = T.solve(MODEL, SMALL, grid=200)
    flow = HamiltonianFlow(MODEL, SMALL)
    ext = shoot_from_transcription(tr, MODEL, nodes=10, flow=flow)
    return flow, ext, tr


@pytest.fixture(scope="module")
def small_bound_extremal(small_bound):
    return small_bound[:2]


def test_small_bound_extremal_is_totally_bang_bang(small_bound_extremal):
    flow, ext = small_bound_extremal
    assert ext.converged, ext.reason
    assert ext.terminal_error < 1e-9
    assert ext.hamiltonian_drift < 1e-9
    assert ext.maximum_condition <= 1e-9
    # every arc bang in every control: |u3| = 0.08, |u1| = |u2| = 1
    for arc in ext.arcs:
        u = np.abs(np.asarray(arc.u, float))
        assert np.allclose(u, [1.0, 1.0, 0.08])
    # the switching function of u3 has isolated zeros: it is far from zero between its switches
    ts = sorted(ext.switching_times["u3"])
    assert 4 <= len(ts) <= 10
    grid = np.linspace(0.0, ext.tf, 2001)
    from pmp_shoot.extremal import trajectory

    tr = trajectory(flow, ext.costate0, ext.tf, len(grid), ext.extra.get("node_values"),
                    ext.extra.get("node_fractions"))
    phi3 = np.array([flow.switching(y)[2] for y in tr.y])
    away = np.min(np.abs(np.array(ts)[None, :] - tr.t[:, None]), axis=1) > 0.1
    assert np.min(np.abs(phi3[away])) > 1e-4 * np.max(np.abs(phi3))


def test_coarse_transcriptions_see_the_transition(small_bound):
    _, ext, small = small_bound
    big = T.solve(MODEL, {"I": 0.12, "b3": 0.2}, grid=200)
    a, b = classify(small, "u3", 4), classify(big, "u3", 4)
    assert a["feasible"] and b["feasible"]
    assert a["bang_bang"] and a["singular_arcs"] == 0
    assert not b["bang_bang"] and b["singular_arcs"] >= 1
    assert b["singular_length"] > 0.2
    # more torque is faster; the transcription is within its Heun error (h = 0.05) of the extremal
    assert b["tf"] < a["tf"]
    assert abs(a["tf"] - ext.tf) < 2e-3


def test_zero_length_arcs_are_not_structure():
    names = ("u1", "u2", "u3")
    s = _structure((1, 1, -1), [(1.0, 2), (4.8, 0), (4.8, 1), (4.8, 1), (6.0, 2)], names, 9.7, 1e-7)
    assert s.instants == ((2,), (0,), (2,))
    plain = _structure((1, 1, -1), [(1.0, 2), (4.8, 0), (6.0, 2)], names, 9.7, 1e-7)
    assert s == plain


def test_artefact_verdict():
    run = {"t0": 1.0, "t1": 1.2, "cells": 20}
    assert artefact_verdict({"longest_interior": run},
                            {"longest_interior": {"t0": 1.0, "t1": 1.2, "cells": 40}}) == "singular"
    assert artefact_verdict({"longest_interior": {"t0": 1.0, "t1": 1.02, "cells": 2}},
                            {"longest_interior": {"t0": 1.0, "t1": 1.01, "cells": 2}}) == "grid artefact"


def test_bracket_follows_the_chosen_structure_criterion(tmp_path):
    """Three recorded solves: bang-bang at 0.1; at 0.15 a deep interior arc that does not follow
    the singular feedback (a discretized fast switching); at 0.2 a verified singular arc.  The
    depth-and-length test brackets the change in [0.1, 0.15], the feedback test in [0.15, 0.2]."""
    from pmp_shoot.models import get_model
    from pmp_shoot.transition import StructureSweep

    recs = [{"value": 0.1, "bang_bang": True, "bang_bang_verified": True},
            {"value": 0.15, "bang_bang": False, "bang_bang_verified": True},
            {"value": 0.2, "bang_bang": False, "bang_bang_verified": False}]
    got = {}
    for crit in ("bang_bang", "bang_bang_verified"):
        sw = StructureSweep(get_model("underwater_vehicle"), "b3", {"I": 0.12}, tmp_path / crit,
                            grid=100, criterion=crit, progress=False)
        sw.records = [{**r, "grid": 100, "feasible": True, "tf": 9.5, "start": "cold"} for r in recs]
        got[crit] = sw.bracket([0.1, 0.15, 0.2], width=1.0)["bracket"]
    assert got == {"bang_bang": [0.1, 0.15], "bang_bang_verified": [0.15, 0.2]}
    with pytest.raises(ValueError):
        StructureSweep(get_model("underwater_vehicle"), "b3", {}, tmp_path / "x", criterion="nope")
