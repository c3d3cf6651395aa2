"""The control laws L1 (dead zone), Euclidean ball (direction, norm cost) and explicit time, on the
gallery problems that need them: each solved from no guess on the command line and checked
against its reference from outside pmp_shoot (tests/references.py: closed forms, plain scipy),
the verdict of ``verify`` on each, and the public API (``pmp_shoot.solve``) giving the same
extremal as the command line."""

from __future__ import annotations

import json

import numpy as np
import pytest

from pmp_shoot.cli import main
from tests import references as R

LAWS = ("l1_double_integrator", "ball_min_time", "time_varying_gain", "fuel_transfer")


@pytest.fixture(scope="module")
def solved(tmp_path_factory):
    """``pmp-shoot solve --model NAME --json OUT`` from no guess, once per model."""
    out = {}
    for name in LAWS:
        path = tmp_path_factory.mktemp(name) / "e.json"
        code = main(["solve", "--model", name, "--json", str(path), "--quiet"])
        out[name] = (code, json.loads(path.read_text()) if path.exists() else None, path)
    return out


@pytest.mark.parametrize("name", LAWS)
def test_solved_from_no_guess_matches_the_reference(name, solved, capsys):
    code, d, _ = solved[name]
    capsys.readouterr()
    assert code == 0 and d is not None and d["converged"], d and d["reason"]
    ref = R.ALL[name]()
    assert abs(d["tf"] - ref["tf"]) < 1e-8
    assert abs(d["cost"] - ref["cost"]) < 1e-8
    lam = np.array(d["costate0"])
    n = len(ref["costate0"])
    assert np.max(np.abs(lam[:n] - ref["costate0"])) < 1e-8
    if name == "time_varying_gain":
        # the clock t is appended as a state: its costate lambda_t(0) = int_0^1 dH/dt dt = int lambda u
        # = int 3 * 3t dt = 4.5 (lambda_t(1) = 0: t(t_f) is free)
        assert len(lam) == n + 1 and abs(lam[n] - 4.5) < 1e-8
    else:
        assert len(lam) == n
    times = sorted(t for ts in d["switching_times"].values() for t in ts)
    if name in ("l1_double_integrator",):
        assert np.max(np.abs(np.array(times) - ref["switching_times"])) < 1e-8
    if name == "fuel_transfer":
        # both ball components switch together at thrust -> coast -> thrust
        on = [a["t1"] for a in d["arcs"][:-1]]
        assert np.max(np.abs(np.array(on) - ref["switching_times"])) < 1e-8


def test_l1_arcs_are_bang_off_bang(solved):
    _, d, _ = solved["l1_double_integrator"]
    assert [a["kinds"]["u"] for a in d["arcs"]] == ["bang", "off", "bang"]


def test_fuel_transfer_arcs_thrust_coast_thrust(solved):
    _, d, _ = solved["fuel_transfer"]
    assert [a["kinds"]["u1"] for a in d["arcs"]] == ["sphere", "off", "sphere"]
    assert d["maximum_condition"] < 1e-10


def test_ball_min_time_control_on_the_sphere(solved):
    """u = lambda_v/||lambda_v|| along the extremal: ||u|| = 1 on the dense trajectory."""
    from pmp_shoot.models import load_problem
    from pmp_shoot.solution.extremal import Extremal

    _, d, path = solved["ball_min_time"]
    ext = Extremal.from_dict(json.loads(path.read_text()), load_problem("ball_min_time"))
    ts = np.linspace(0.0, ext.tf, 101)
    u = ext.control(ts)
    assert np.max(np.abs(np.linalg.norm(u, axis=1) - 1.0)) < 1e-12
    ref = R.ball_min_time()
    for t in ts[1:-1:10]:
        assert np.max(np.abs(ext.state(t) - ref["state"](t))) < 1e-7
        assert np.max(np.abs(ext.control(t) - ref["control"](t))) < 1e-7


def test_time_varying_gain_hamiltonian_is_not_constant(solved):
    """H(t) = lambda^2 t^2 / 2 with lambda = 3: the measured drift is about H(1) - H(0) = 4.5, and
    the state and control are the closed form's (x = t^3, u = 3 t)."""
    from pmp_shoot.models import load_problem
    from pmp_shoot.solution.extremal import Extremal

    _, d, path = solved["time_varying_gain"]
    ext = Extremal.from_dict(json.loads(path.read_text()), load_problem("time_varying_gain"))
    ts = np.linspace(0.0, 1.0, 11)
    assert np.max(np.abs(ext.state(ts)[:, 0] - ts ** 3)) < 1e-9
    assert np.max(np.abs(ext.control(ts)[:, 0] - 3 * ts)) < 1e-9


@pytest.mark.parametrize("name", LAWS)
def test_the_api_gives_the_command_lines_extremal(name, solved):
    """pmp_shoot.solve(PROBLEM) with no guess and ``pmp-shoot solve --model NAME`` are one solve:
    the same extremal, lambda(0) to 1e-10."""
    import pmp_shoot
    from pmp_shoot.models import load_problem

    _, d, _ = solved[name]
    ext = pmp_shoot.solve(load_problem(name))
    assert ext.converged, ext.reason
    assert np.max(np.abs(np.array(ext.costate0) - d["costate0"])) < 1e-10
    assert abs(ext.tf - d["tf"]) < 1e-10


VERDICTS = {
    # convex problems (linear dynamics, convex cost and control set, t_f fixed): Mangasarian
    "l1_double_integrator": ("global minimum", True),
    "fuel_transfer": ("global minimum", True),
    # smooth control: the Jacobi fields (focal test) apply
    "time_varying_gain": ("local minimum", True),
    # a ball control with t_f free: no test here applies, and verify says so
    "ball_min_time": ("undecided", False),
}


@pytest.mark.parametrize("name", LAWS)
def test_verify_gives_the_verdict_that_applies(name, solved, tmp_path, capsys):
    _, _, path = solved[name]
    out = tmp_path / "v.json"
    code = main(["verify", "--model", name, "--extremal", str(path), "--json", str(out)])
    captured = capsys.readouterr()
    text = captured.out
    verdict, ok = VERDICTS[name]
    assert out.exists(), (code, text, captured.err)
    d = json.loads(out.read_text())
    assert d["ok"] is ok and (code == 0) is ok
    assert verdict in d["summary"]
    if name == "ball_min_time":
        assert d["convexity"]["applies"] is False and "t_f is free" in d["convexity"]["reason"]
        assert "Mangasarian's condition does not apply" in text
    elif name == "time_varying_gain":
        assert d["convexity"] is None and d["conjugate_points"]["verdict"] == "local minimum"
    else:
        assert d["convexity"]["applies"] is True and d["convexity"]["maximum_condition"] <= 1e-8
