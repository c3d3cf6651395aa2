"""Constrained-arc shooting: boundary arcs, touch points and junctions, solved from no guess.

Every answer is checked against the closed forms of tests/references.py (Bryson and Ho's
constrained double integrator, the speed-limited minimum-time problem, the mixed-constraint
regulator), which tests/test_references.py checks a second way by plain scipy integration.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
import sympy as sp
from scipy.integrate import solve_ivp

import pmp_shoot
from pmp_shoot import Control, Problem
from pmp_shoot.errors import ProblemError, StructureError
from pmp_shoot.flow.flow import HamiltonianFlow
from pmp_shoot.models import load_problem
from pmp_shoot.problem.boundary import boundary_arc
from pmp_shoot.shooting.constrained import ConstrainedShooting, parse_constrained
from tests import references as R

TOL = 1e-8


def close(a, b, tol=TOL):
    a, b = np.asarray(a, float), np.asarray(b, float)
    return bool(np.all(np.abs(a - b) <= tol * np.maximum(1.0, np.abs(b))))


@pytest.fixture(scope="module")
def solved():
    """The four gallery problems solved by pmp_shoot.solve from no guess (once per module)."""
    names = ("bryson_boundary_arc", "bryson_touch_point", "velocity_limited_min_time", "mixed_constraint_regulator")
    return {name: pmp_shoot.solve(load_problem(name)) for name in names}


def junction_times(ext):
    return [j["t"] for j in ext.extra["constrained_arcs"]["junctions"]]


def test_bryson_boundary_arc_from_no_guess(solved):
    ext, r = solved["bryson_boundary_arc"], R.bryson(0.1)
    assert ext.converged, ext.reason
    assert ext.extra["route"] == "transcription" or ext.method == "constrained-arc"
    assert close(ext.cost, r["cost"]) and close(ext.costate0, r["costate0"])
    assert close(junction_times(ext), r["switching_times"])
    rec = ext.extra["constrained_arcs"]
    assert rec["signs_ok"] and rec["direct_signs_checked"]
    assert close([j["direct_jump"] for j in rec["junctions"]], r["jumps"], 1e-7)
    mu = next(a for a in rec["arcs"] if a["kind"] == "boundary")["mu_range"]
    assert max(abs(v) for v in mu) < 1e-7
    assert ext.extra["path_constraints"]["satisfied"]


def test_bryson_touch_point_from_no_guess(solved):
    ext, r = solved["bryson_touch_point"], R.bryson(0.2)
    assert ext.converged, ext.reason
    assert close(ext.cost, r["cost"]) and close(ext.costate0, r["costate0"])
    (touch,) = ext.extra["constrained_arcs"]["junctions"]
    assert touch["kind"] == "touch" and close(touch["t"], 0.5)
    assert close(touch["jump_multipliers"], [r["jump"]], 1e-7)


def test_velocity_limited_min_time_from_no_guess(solved):
    ext, r = solved["velocity_limited_min_time"], R.velocity_limited(0.5)
    assert ext.converged, ext.reason
    assert close(ext.tf, r["tf"]) and close(ext.costate0, r["costate0"])
    assert close(junction_times(ext), r["switching_times"])
    rec = ext.extra["constrained_arcs"]
    assert [a["kind"] for a in rec["arcs"]] == ["free", "boundary", "free"]
    assert [a["controls"]["u"] for a in rec["arcs"]] == ["bang+", "boundary", "bang-"]
    mu = next(a for a in rec["arcs"] if a["kind"] == "boundary")["mu_range"]
    assert close(mu, [r["mu"], r["mu"]], 1e-7)
    assert close([j["direct_jump"] for j in rec["junctions"]], r["jumps"], 1e-7)


def test_mixed_constraint_regulator_from_no_guess(solved):
    ext, r = solved["mixed_constraint_regulator"], R.mixed_constraint_regulator(2.0)
    assert ext.converged, ext.reason
    assert close(ext.cost, r["cost"]) and close(ext.costate0, r["costate0"])
    assert close(junction_times(ext), r["switching_times"])
    for t in (0.3, 1.0, 1.7):
        assert close(ext.state(t), r["state"](t), 1e-7) and close(ext.costate(t), r["costate"](t), 1e-7)
    # on the boundary the control is the boundary control u = -x/2 (the closed-loop flow reports it)
    assert close(ext.control(0.5), -ext.state(0.5) / 2, 1e-9)


def test_the_dense_trajectory_rides_the_boundary_and_survives_json(solved, tmp_path):
    ext = solved["bryson_boundary_arc"]
    t = np.linspace(0.32, 0.68, 7)
    assert np.allclose(ext.state(t)[:, 0], 0.1, atol=1e-10) and np.allclose(ext.control(t)[:, 0], 0.0, atol=1e-9)
    for s in (0.1, 0.2, 0.85):
        assert close(ext.state(s), R.bryson(0.1)["state"](s), 1e-8)
    path = tmp_path / "e.json"
    ext.to_json(path)
    back = pmp_shoot.Extremal.from_json(path, problem=load_problem("bryson_boundary_arc"))
    assert np.allclose(back.state(t), ext.state(t), atol=1e-12)


def test_the_boundary_flow_against_solve_ivp_of_the_closed_loop_equations():
    """The compiled flow on a boundary arc of the mixed constraint u >= -x/2 (u_b depends on x, so
    the costate equation carries -H_u du_b/dx) against solve_ivp of the equations written here:
    x' = -x/2, lambda' = lambda/2 + 5x/4."""
    fl = HamiltonianFlow(load_problem("mixed_constraint_regulator"))
    y0 = np.array([0.8, -0.6])
    r = fl.boundary_flow(0)(y0, 0.0, 1.3)
    ref = solve_ivp(lambda t, w: [-w[0] / 2, w[1] / 2 + 1.25 * w[0]], (0, 1.3), y0, rtol=1e-12, atol=1e-13)
    assert r.converged and np.allclose(r.y, ref.y[:, -1], atol=1e-10)


def _fd_error(sh, z):
    r, J = sh(z, jacobian=True)
    Jn = np.zeros_like(J)
    for i in range(z.size):
        h = 1e-6 * max(1.0, abs(z[i]))
        zp, zm = z.copy(), z.copy()
        zp[i] += h
        zm[i] -= h
        Jn[:, i] = (sh(zp) - sh(zm)) / (2 * h)
    return float(np.max(np.abs(J - Jn)) / max(1.0, np.max(np.abs(J))))


@pytest.mark.parametrize("name", ["bryson_boundary_arc", "bryson_touch_point", "velocity_limited_min_time",
                                  "mixed_constraint_regulator"])
def test_the_jacobian_is_exact(solved, name):
    """dS/dz of the constrained-arc system against central differences, at the solution and at a
    perturbed point (the jumps' Hessian terms, the junction rows, both flows' variations)."""
    ext = solved[name]
    rec = ext.extra["constrained_arcs"]
    fl = HamiltonianFlow(load_problem(name))
    sh = ConstrainedShooting(fl, rec["plan"])
    z = np.asarray(rec["unknowns"])
    assert sh.size == sh.unknowns
    assert _fd_error(sh, z) < 1e-6
    rng = np.random.default_rng(3)
    assert _fd_error(sh, z + 1e-3 * rng.standard_normal(z.size) * np.maximum(1.0, np.abs(z))) < 1e-6


def test_nonlinear_constraint_jumps_use_its_hessian():
    """A curved constraint x1 + x1^2/4 <= l (order 2: g' = (1 + x1/2) x2, g'' holds u): the jump
    lambda += pi_0 grad g + pi_1 grad g' depends on x; its value against the gradients written
    here, its derivatives against central differences (no flow is compiled: the junction
    functions need only the derivation)."""
    from types import SimpleNamespace

    from pmp_shoot.problem.derivation import derive
    from pmp_shoot.shooting.constrained import _Functions, costate_jump

    x1, x2, u, l = sp.symbols("x1 x2 u l", real=True)
    pr = Problem(name="curved_wall", states=[x1, x2], controls=[u], dynamics=[x2, u], lagrange=u**2 / 2,
                 final_time=1, initial=[0, 1], final=[0, -1], parameters={l: 0.1},
                 state_constraints=[x1 + x1**2 / 4 <= l])
    c = pr.path_constraints[0]
    assert c.order == 2
    flow_like = SimpleNamespace(derivation=derive(pr), values={"l": 0.1}, problem=pr, n=2)
    jump = costate_jump(_Functions(list(c.derivatives[:2]), flow_like, hessians=True), 2, 1)
    rng = np.random.default_rng(5)
    y, pi = rng.standard_normal(4), rng.standard_normal(2)
    out, dy, dpi = jump(y, pi)
    grad_g = np.array([1 + y[0] / 2, 0.0])
    grad_g1 = np.array([y[1] / 2, 1 + y[0] / 2])
    assert np.allclose(out[:2], y[:2]) and np.allclose(out[2:] - y[2:], pi[0] * grad_g + pi[1] * grad_g1, atol=1e-14)
    h = 1e-6
    for j in range(4):
        e = np.zeros(4)
        e[j] = h
        assert np.allclose(dy[:, j], (jump(y + e, pi)[0] - jump(y - e, pi)[0]) / (2 * h), atol=1e-8)
    for j in range(2):
        e = np.zeros(2)
        e[j] = h
        assert np.allclose(dpi[:, j], (jump(y, pi + e)[0] - jump(y, pi - e)[0]) / (2 * h), atol=1e-8)
    assert np.abs(dy[2:, :2]).max() > 0.1          # the Hessian terms are there (and tested above)


def test_the_arc_sequence_is_refused_in_one_line_where_ill_posed():
    pr = load_problem("bryson_boundary_arc")
    with pytest.raises(StructureError, match="between two free arcs"):
        parse_constrained(pr, [{"touch": 0}, "free"])
    with pytest.raises(StructureError, match="two boundary arcs"):
        parse_constrained(pr, ["free", {"boundary": 0}, {"boundary": 0}, "free"])
    with pytest.raises(StructureError, match="no path constraint"):
        parse_constrained(pr, ["free", {"boundary": "x2 <= 3"}, "free"])
    vel = load_problem("velocity_limited_min_time")
    with pytest.raises(StructureError, match="order >= 2"):
        parse_constrained(vel, ["bang+", {"touch": 0}, "bang-"])


def test_a_boundary_control_that_is_not_unique_is_refused():
    x, u1, u2 = sp.symbols("x u1 u2", real=True)
    pr = Problem(name="two_gains", states=[x], controls=[Control(u1, -1, 1), Control(u2, -1, 1)],
                 dynamics=[u1 + u2], lagrange=1, final_time=pmp_shoot.free(guess=1), initial=[0], final=[1],
                 state_constraints=[x <= 2])
    with pytest.raises(ProblemError, match="not unique"):
        boundary_arc(pr, 0)


def test_a_wrong_structure_is_not_called_converged(monkeypatch):
    """Goddard's rocket shot with the singular arc left out (bang, boundary, coast): the system
    converges (|S| ~ 1e-13), but mu < 0 on the boundary arc, so that route must not be reported
    converged (the correct structure's answer is tested above against casadi)."""
    import pmp_shoot.direct.warmstart as ws

    right = ws.constrained_plan

    def without_the_singular_arc(st, problem, h, singular=()):
        items, times = right(st, problem, h, singular)
        assert [next(iter(i.values())) if "boundary" not in i else "boundary" for i in items] == [
            "bang+", "singular", "boundary", "bang-"]
        return [{"u": "bang+"}, {"boundary": 0, "u": "free"}, {"u": "bang-"}], times[1:]

    monkeypatch.setattr(ws, "constrained_plan", without_the_singular_arc)
    ext = pmp_shoot.solve(load_problem("goddard_max_speed"))
    (route,) = [r for r in ext.extra["warm_start"]["routes"] if r["route"] == "constrained-arc shooting"]
    assert route["converged"] is False and "sign condition fails" in route["reason"] and "mu >= 0" in route["reason"]
    assert not (ext.converged and ext.extra.get("route") == "constrained-arc shooting")


def test_continue_passes_the_touch_to_arc_transition(tmp_path):
    """The issue's continuation: l from 0.2 to 0.1 on bryson_touch_point; the touch point becomes a
    boundary arc at l = 1/6 (u(1/2) = 4 - 24 l reaches 0), bracketed within 1e-6, and the end
    point is the boundary-arc answer at l = 0.1."""
    from pmp_shoot.cli import main

    out = tmp_path / "run"
    code = main(["continue", "--model", "bryson_touch_point", "--param", "l", "--from", "0.2", "--to", "0.1",
                 "--out", str(out), "--quiet"])
    assert code == 0
    summ = json.loads((out / "summary.json").read_text())
    (ev,) = [e for e in summ["events"] if e["kind"] == "touch-to-arc"]
    lo, hi = ev["bracket"]
    assert abs(lo - 1 / 6) < 1e-6 and abs(hi - 1 / 6) < 1e-6 and lo <= 1 / 6 + 1e-12
    last = [json.loads(s) for s in (out / "path.jsonl").read_text().splitlines()][-1]
    r = R.bryson(0.1)
    assert abs(last["value"] - 0.1) < 1e-12
    assert close(last["cost"], r["cost"]) and close(last["costate0"], r["costate0"])
    assert close([j["t"] for j in last["junctions"]], r["switching_times"])


def test_verify_prints_the_checks_and_a_right_or_undecided_verdict(solved, tmp_path, capsys):
    from pmp_shoot.cli import main

    verdicts = {}
    for name, ext in solved.items():
        path = tmp_path / f"{name}.json"
        ext.to_json(path)
        code = main(["verify", "--model", name, "--extremal", str(path)])
        text = capsys.readouterr().out
        assert "constrained-arc system: |S| =" in text and "verdict:" in text
        assert "FAIL" not in text
        verdicts[name] = (code, text.strip().splitlines()[-1])
    # convex, t_f fixed, every direct-adjoining sign checked: Mangasarian with path constraints
    for name in ("bryson_boundary_arc", "bryson_touch_point", "mixed_constraint_regulator"):
        assert verdicts[name][0] == 0 and "global minimum" in verdicts[name][1]
    # t_f free: no test applies, said so
    code, line = verdicts["velocity_limited_min_time"]
    assert code == 1 and "undecided" in line and "t_f is free" in line


def _goddard_direct(N: int) -> dict:
    """Goddard's rocket with v <= 0.1 by a plain casadi/IPOPT transcription written here (RK4 on N
    equal steps of a free t_f, piecewise-constant u, one SX step function mapped over the grid):
    max r(t_f); the control and speed on the grid."""
    import casadi as ca

    Tmax, A, k, b, vmax = 3.5, 310.0, 500.0, 2.0, 0.1
    x, u, h = ca.SX.sym("x", 3), ca.SX.sym("u"), ca.SX.sym("h")

    def f(x, u):
        D = A * x[1] ** 2 * ca.exp(-k * (x[0] - 1))
        return ca.vertcat(x[1], (Tmax * u - D) / x[2] - 1 / x[0] ** 2, -b * Tmax * u)

    k1 = f(x, u)
    k2 = f(x + h / 2 * k1, u)
    k3 = f(x + h / 2 * k2, u)
    k4 = f(x + h * k3, u)
    step = ca.Function("step", [x, u, h], [x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)]).map(N)
    X, U, T = ca.SX.sym("X", 3, N + 1), ca.SX.sym("U", 1, N), ca.SX.sym("T")
    defects = step(X[:, :-1], U, T / N) - X[:, 1:]
    w = ca.vertcat(ca.vec(X), ca.vec(U), T)
    g = ca.vertcat(ca.vec(defects), X[:, 0] - ca.DM([1, 0, 1]), X[2, N] - 0.6)
    lbw = np.concatenate([np.tile([0.5, -np.inf, 0.1], N + 1), np.zeros(N), [0.05]])
    ubw = np.concatenate([np.tile([np.inf, vmax, 1.0], N + 1), np.ones(N), [1.0]])
    w0 = np.concatenate([np.tile([1.0, 0.05, 0.8], N + 1), 0.5 * np.ones(N), [0.2]])
    solver = ca.nlpsol("goddard", "ipopt", {"x": w, "f": -X[0, N], "g": g},
                       {"print_time": False, "ipopt": {"print_level": 0, "tol": 1e-12, "max_iter": 3000}})
    sol = solver(x0=w0, lbx=lbw, ubx=ubw, lbg=0, ubg=0)
    assert solver.stats()["success"], solver.stats()["return_status"]
    wv = np.asarray(sol["x"]).ravel()
    Xv = wv[:3 * (N + 1)].reshape(N + 1, 3)
    return {"rf": float(Xv[-1, 0]), "tf": float(wv[-1]), "u": wv[3 * (N + 1):-1], "v": Xv[:, 1]}


def test_goddard_bang_singular_boundary_coast_against_a_direct_reference():
    """Issue 19's ascent-type problem: the structure bang, singular, boundary arc, coast in one
    extremal, solved from no guess; r(t_f) against a plain casadi RK4 transcription at N = 500
    and 1000, Richardson-extrapolated (its error converges as h^2 here: the N = 500 and 1000 values
    differ by 1.7e-8), t_f to the references' own spread (6e-5), the junctions against where the
    fine reference's control leaves 1, its speed reaches and leaves v_max and its control drops to
    0 (to a few steps), every sign check passed."""
    ext = pmp_shoot.solve(load_problem("goddard_max_speed"))
    assert ext.converged, ext.reason
    coarse, fine = _goddard_direct(500), _goddard_direct(1000)
    gap = abs(fine["rf"] - coarse["rf"])
    extrapolated = fine["rf"] + (fine["rf"] - coarse["rf"]) / 3
    assert abs(-ext.cost - extrapolated) <= max(0.3 * gap, 1e-9), (ext.cost, extrapolated, gap)
    assert abs(ext.tf - fine["tf"]) <= 2 * max(abs(fine["tf"] - coarse["tf"]), 1e-6)
    rec = ext.extra["constrained_arcs"]
    assert [a["controls"]["u"] for a in rec["arcs"]] == ["bang+", "singular", "boundary", "bang-"]
    assert rec["signs_ok"]
    h = fine["tf"] / 1000
    t = np.arange(1000) * h
    u, v = fine["u"], fine["v"]
    leave_full = t[np.argmax(u < 0.99)]
    on = np.flatnonzero(v[:-1] >= 0.1 - 1e-7)
    coast = t[np.argmax((t > 0.08) & (u < 1e-3))]
    times = [j["t"] for j in rec["junctions"]]
    for ours, ref in zip(times, [leave_full, t[on[0]], t[on[-1]] + h]):
        assert abs(ours - ref) <= 4 * h, (times, leave_full, t[on[0]], t[on[-1]])
    assert abs(rec["arcs"][-1]["t0"] - coast) <= 4 * h


def test_continue_passes_the_arc_to_touch_transition_backwards(tmp_path):
    """The other way: l from 0.1 to 0.2 on bryson_boundary_arc; the arc [3l, 1 - 3l] shrinks to the
    touch point at l = 1/6, crossed and reported, and the end point is the touch-point answer."""
    from pmp_shoot.cli import main

    out = tmp_path / "run"
    assert main(["continue", "--model", "bryson_boundary_arc", "--param", "l", "--from", "0.1", "--to", "0.2",
                 "--out", str(out), "--quiet"]) == 0
    summ = json.loads((out / "summary.json").read_text())
    (ev,) = [e for e in summ["events"] if e["kind"] == "arc-vanishing"]
    assert all(abs(v - 1 / 6) < 1e-6 for v in ev["bracket"])
    last = [json.loads(s) for s in (out / "path.jsonl").read_text().splitlines()][-1]
    r = R.bryson(0.2)
    assert close(last["cost"], r["cost"]) and close(last["costate0"], r["costate0"])
    (touch,) = last["junctions"]
    assert touch["kind"] == "touch" and close(touch["jump_multipliers"], [r["jump"]], 1e-7)
