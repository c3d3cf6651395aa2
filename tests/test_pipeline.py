"""The solve path from a guess with a structure: switching-time shooting, then event-driven."""

import json

import numpy as np

from pmp_shoot.guess import load_guess, shipped
from pmp_shoot.pipeline import solve_from_guess


def test_table1_structure_refined_then_verified(vehicle, flow, extremal_I2):
    g = load_guess(shipped("underwater_I2_paper.json"), 6)
    assert len(g.arcs) == 10
    ext = solve_from_guess(vehicle, g.costate0, g.tf, arcs=g.arcs, flow=flow)
    ref = ext.extra["refinement"]
    assert ref["converged"] and ref["condition_number"] < 1e5
    assert ext.converged and ext.terminal_error < 1e-10 and ext.hamiltonian_drift < 1e-10
    assert abs(ext.tf - extremal_I2.tf) < 1e-10
    assert np.max(np.abs(np.array(ext.costate0) - extremal_I2.costate0)) < 1e-8


def test_unusable_structure_falls_back_to_event_driven(vehicle, flow, tmp_path):
    g = load_guess(shipped("underwater_I2_paper.json"), 6)
    arcs = [dict(a) for a in g.arcs]
    arcs[2]["u"] = [1.0, 0.3, 1.0]          # not bang: the structure stage declines, honestly
    ext = solve_from_guess(vehicle, g.costate0, g.tf, arcs=arcs, flow=flow)
    assert ext.extra["refinement"]["converged"] is False
    assert "not bang" in ext.extra["refinement"]["reason"]
    assert ext.converged
    json.dumps(ext.to_dict())
