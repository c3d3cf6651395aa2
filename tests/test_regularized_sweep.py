"""scripts/regularized_sweep.py: the interval detector and one continuation step in I and in b3."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import numpy as np

from pmp_shoot.guess import shipped
from pmp_shoot.models import get_model
from pmp_shoot.regularization import RegularizedFlow, RegularizedShooting, sparse_newton, start_from

_SCRIPT = Path(__file__).resolve().parents[1] / "scripts" / "regularized_sweep.py"
_SPEC = importlib.util.spec_from_file_location("regularized_sweep", _SCRIPT)
sweep = importlib.util.module_from_spec(_SPEC)
_SPEC.loader.exec_module(sweep)


def test_runs_below_keeps_long_runs_only():
    t = np.linspace(0.0, 1.0, 101)
    a = np.ones_like(t)
    a[10:31] = 0.2          # 0.10 .. 0.30: kept
    a[50:52] = 0.2          # 0.01 long: dropped
    runs = sweep.runs_below(t, a, 0.9, 0.05)
    assert len(runs) == 1
    assert abs(runs[0][0] - 0.10) < 1e-12 and abs(runs[0][1] - 0.30) < 1e-12


def test_one_step_in_inertia_from_the_shipped_member():
    """The shipped eps = 1e-2 member at I = 0.12 re-solved at I = 0.13 (previous point as the
    guess): converges, the flow carries the new I, and t_f grows with I (as in the sweep)."""
    model = get_model("underwater_vehicle")
    member = json.loads(shipped("underwater_I012_regularized.json").read_text())
    flow = RegularizedFlow(model, "u3", {"I": 0.12, "eps": member["parameters"]["eps"]})
    sh, z = start_from(flow, member)
    fl = sh.flow.with_parameters({"I": 0.13})
    assert fl.values["I"] == 0.13 and sh.flow.values["I"] == 0.12
    rep = sparse_newton(RegularizedShooting(fl, sh.fractions), z, tol=1e-9)
    assert rep.converged, rep.reason
    tf = rep.z[fl.n]
    assert member["tf"] + 1e-3 < tf < member["tf"] + 2e-2


def test_one_step_in_the_u3_bound_keeps_u3_inside_the_new_bound():
    """The same member re-solved at b3 = 0.9 (Path1D of --param u3_bound): converges, u3 stays in
    [-0.9, 0.9] and reaches the bound, and t_f grows as the bound shrinks."""
    model = get_model("underwater_vehicle")
    member = json.loads(shipped("underwater_I012_regularized.json").read_text())
    path = sweep.Path1D(model, "u3_bound", member["parameters"]["eps"])
    sh, z = start_from(path.flow, member)
    sh9, rep = path.solve(0.9, sh.fractions, z, 1e-9)
    assert rep.converged, rep.reason
    assert sh9.flow.values["b3"] == 0.9 and sh9.flow.flow.hi[2] == 0.9
    t = np.linspace(0.0, rep.z[sh9.flow.n], 801)
    u3 = np.array([sh9.flow.controls(y)[2] for y in sh9.states_at(rep.z, t)])
    assert np.max(np.abs(u3)) <= 0.9 + 1e-12 and np.max(np.abs(u3)) > 0.89
    assert rep.z[sh9.flow.n] > member["tf"]


def test_value_of_reads_old_and_new_lines():
    assert sweep.value_of({"I": 0.5}) == 0.5
    assert sweep.value_of({"param": "b3", "value": 0.107, "b3": 0.107}) == 0.107
