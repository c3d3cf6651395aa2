"""Direct transcription (Heun + IPOPT), structure detection, costate mapping, warm start."""

from __future__ import annotations

import json

import numpy as np
import pytest

from pmp_shoot.structure import detect_control

# -- structure detection on known cases (no optimization) ------------------------------------


def _grid(N=100, tf=10.0):
    return np.linspace(0.0, tf, N + 1)


def test_switch_inside_a_cell_is_placed_by_the_impulse():
    t = _grid()
    u = np.ones(100)
    u[40] = 0.2                     # +1 on 60 % of cell 40, then -1
    u[41:] = -1.0
    cs = detect_control(t, u, -1.0, 1.0, None)
    assert [a.kind for a in cs.arcs] == ["bang+", "bang-"]
    assert cs.switching_times == pytest.approx([4.0 + 0.1 * 0.6])
    assert cs.arcs[0].t1 == cs.arcs[1].t0


def test_switch_refined_by_the_switching_function():
    t = _grid()
    tm = 0.5 * (t[:-1] + t[1:])
    ts = 4.237
    sigma = ts - tm                 # phi > 0 before ts
    u = np.where(sigma > 0, 1.0, -1.0)
    cs = detect_control(t, u, -1.0, 1.0, sigma)
    assert cs.switching_times == pytest.approx([ts], abs=1e-12)
    assert cs.arcs[0].t1_source == "switching function"
    # without refinement the grid point is all we know
    cs0 = detect_control(t, u, -1.0, 1.0, sigma, refine=False)
    assert cs0.switching_times == pytest.approx([4.2])


def test_unresolved_short_arc_between_equal_bangs():
    t = _grid()
    u = -np.ones(100)
    u[30:33] = [-0.5, 0.0, -0.5]    # impulse of a +1 arc of length 0.1 * (0.25 + 0.5 + 0.25)
    cs = detect_control(t, u, -1.0, 1.0, None)
    assert [a.kind for a in cs.arcs] == ["bang-", "bang+", "bang-"]
    assert cs.arcs[1].duration == pytest.approx(0.1)
    assert 0.5 * (cs.arcs[1].t0 + cs.arcs[1].t1) == pytest.approx(3.15)


def test_singular_and_zero_arcs():
    t = _grid()
    u = np.ones(100)
    u[20:60] = 0.3 * np.sin(np.arange(40))      # interior over 40 % of the horizon
    u[60:] = -1.0
    cs = detect_control(t, u, -1.0, 1.0, None)
    assert [a.kind for a in cs.arcs] == ["bang+", "singular", "bang-"]
    assert cs.junction_times == pytest.approx([2.0, 6.0])
    assert not cs.bang_bang and cs.sequence == "+S-"
    z = detect_control(t, np.zeros(100), -1.0, 1.0, None)
    assert z.arcs[0].kind == "singular" and z.arcs[0].zero and z.sequence == "0"


def test_singular_feedback_tells_a_singular_arc_from_a_discretized_fast_switching():
    """Two deep interior runs: on the first u follows a given feedback u_sing (up to 1e-3
    noise), on the second u alternates +-0.8 (a fast switching smeared by the grid) around
    u_sing = 0.  Both pass the depth test; only the first is verified by the feedback."""
    t = _grid()
    u = np.ones(100)
    us = np.zeros(100)
    us[20:40] = 0.2 * np.linspace(-1, 1, 20)
    u[20:40] = us[20:40] + 1e-3 * np.cos(np.arange(20))
    u[40:50] = -1.0
    u[50:70] = np.where(np.arange(20) % 2 == 0, 0.8, -0.8)
    u[70:] = -1.0
    cs = detect_control(t, u, -1.0, 1.0, None, min_singular=1.0, feedback=us, feedback_tol=0.1)
    sing = cs.singular_arcs
    assert [a.kind for a in cs.arcs] == ["bang+", "singular", "bang-", "singular", "bang-"]
    assert sing[0].feedback_rms < 2e-3 and sing[1].feedback_rms > 0.7
    assert cs.verified_singular_arcs == [sing[0]]
    assert "feedback_rms" in sing[0].to_dict()
    plain = detect_control(t, u, -1.0, 1.0, None, min_singular=1.0)
    assert plain.verified_singular_arcs == [] and "feedback_rms" not in plain.arcs[1].to_dict()


def test_short_bang_inside_a_singular_arc_is_an_interruption():
    t = _grid()
    u = np.ones(100)
    u[20:70] = 0.1
    u[44:46] = -1.0                 # 0.2 s of bang inside the interior run: one singular arc
    u[70:] = -1.0
    cs = detect_control(t, u, -1.0, 1.0, None, min_singular=0.5)
    assert cs.sequence == "+S-"
    assert cs.arcs[1].interruptions == 1
    assert (cs.arcs[1].t0, cs.arcs[1].t1) == pytest.approx((2.0, 7.0))
    assert cs.junction_times == pytest.approx([2.0, 7.0]) and cs.switching_times == []


def test_bounds_other_than_one():
    t = _grid(50, 5.0)
    u = np.r_[np.full(20, 0.08), np.full(30, -0.08)]
    cs = detect_control(t, u, -0.08, 0.08, None)
    assert [a.kind for a in cs.arcs] == ["bang+", "bang-"]
    assert cs.switching_times == pytest.approx([2.0])


def test_near_bound_run_is_not_singular():
    """An interior-point optimizer leaves u slightly off its bound where the switching function
    is tiny: |u| = 0.95 b over 40 % of the horizon is a bang arc, not a singular arc (it is
    listed as a shallow run); the same run at |u| = 0.5 b is singular; singular_depth = 0
    restores the length-only test."""
    t = _grid()
    b = 0.08
    u = np.full(100, b)
    u[20:60] = 0.95 * b
    u[60:] = -b
    cs = detect_control(t, u, -b, b, None)
    assert cs.bang_bang and cs.sequence == "+-"
    assert cs.switching_times == pytest.approx([6.0])
    assert cs.shallow_runs == [pytest.approx((2.0, 6.0))]
    u[20:60] = -0.95 * b                      # near the other bound: two switches, no singular arc
    cs = detect_control(t, u, -b, b, None)
    assert cs.bang_bang and cs.sequence == "+-"
    assert cs.switching_times == pytest.approx([2.0])
    u[20:60] = 0.5 * b
    assert detect_control(t, u, -b, b, None).sequence == "+S-"
    u[20:60] = 0.95 * b
    assert detect_control(t, u, -b, b, None, singular_depth=0.0).sequence == "+S-"
    # alternating between the bounds (a switch splitting on the grid): switches, no singular arc
    u[20:60] = 0.997 * b * np.where(np.arange(40) % 8 < 4, 1.0, -1.0)
    cs = detect_control(t, u, -b, b, None)
    assert cs.bang_bang and cs.switching_times == pytest.approx(np.arange(2.4, 5.7, 0.4))


def test_five_singular_arcs_of_the_shipped_I012_transcription():
    """I = 0.12, |u_i| <= 1, N = 10^4 (shipped): the five u3-singular arcs are deep in the box
    (mean u3 within 0.2 of zero) and survive the depth test."""
    import json

    from pmp_shoot import transcription as T
    from pmp_shoot.guess import shipped
    from pmp_shoot.structure import detect_structure

    tr = T.from_dict(json.loads(shipped("transcription_I0.12_N10000.json").read_text()))
    u3 = detect_structure(tr)["u3"]
    assert len(u3.singular_arcs) == 5 and u3.shallow_runs == []
    assert all(abs(a.value) < 0.2 and a.duration > 0.4 for a in u3.singular_arcs)
    assert [a.kind for a in detect_structure(tr, singular_depth=0.0)["u3"].arcs] == \
        [a.kind for a in u3.arcs]


# -- the NLP is the model's own --------------------------------------------------------------

def test_casadi_field_matches_the_model(vehicle, flow):
    from pmp_shoot.transcription import casadi_field, heun_step

    F = casadi_field(vehicle, flow.values)
    rng = np.random.default_rng(3)
    for _ in range(5):
        y = rng.normal(size=12)
        sigma = rng.choice([-1, 1], size=3)
        u = flow.controls(y, sigma)
        ref = flow.field(y, sigma)[:6]
        assert np.allclose(np.asarray(F(y[:6], u)).ravel(), ref, rtol=1e-14, atol=1e-14)
    Phi = heun_step(F)
    w, u, h = rng.normal(size=6), np.array([1.0, -1.0, 0.5]), 0.01
    k1 = np.asarray(F(w, u)).ravel()
    k2 = np.asarray(F(w + h * k1, u)).ravel()
    assert np.allclose(np.asarray(Phi(w, u, h)).ravel(), w + h / 2 * (k1 + k2), atol=1e-15)


# -- costate mapping: signs and scaling on the double integrator (closed form) -----------------

def test_costate_mapping_double_integrator():
    """x1' = x2, x2' = u, (-1, 0) -> (0, 0): t_f = 2, lambda = (1, 1 - t), H = 1, u = sign(1 - t)."""
    from pmp_shoot.models import get_model
    from pmp_shoot.transcription import solve

    model = get_model("double_integrator")
    tr = solve(model, None, grids=[40], starts=1)
    assert tr.success and tr.status == "Solve_Succeeded"
    assert tr.tf == pytest.approx(2.0, abs=1e-6)
    h = tr.h
    # sign and scaling: lambda(0) ~ (1, 1), not (-1, -1) nor (1, 1) * h
    assert tr.costate0 == pytest.approx([1.0, 1.0], abs=h)
    assert np.allclose(tr.costates[:, 1], 1.0 - tr.t, atol=h)
    # the discrete switching function has the sign of the maximum condition
    assert np.all(tr.switching[:, 0] * np.sign(tr.controls[:, 0]) > 0)
    # discrete Hamiltonian: H = 1 to the discretization's accuracy
    assert np.allclose(tr.hamiltonian, 1.0, atol=h)


# -- the vehicle at I = 2: end to end on small grids ----------------------------------------

@pytest.fixture(scope="module")
def warm_I2(vehicle):
    from pmp_shoot.warmstart import solve_from_transcription

    return solve_from_transcription(vehicle, {"I": 2.0}, grids=[100, 200], starts=2)


def test_pipeline_I2_no_guess(warm_I2):
    ws = warm_I2
    assert ws.transcription.status == "Solve_Succeeded"
    assert ws.structure.bang_bang
    ext = ws.extremal
    assert ext is not None and ext.converged, ws.reason
    assert ext.residual_norm < 1e-10
    assert ext.hamiltonian_drift < 1e-9 and ext.terminal_error < 1e-9
    assert ext.maximum_condition < 1e-9
    # the transcription's t_f is the continuous one to O(h)
    assert abs(ws.transcription.tf - ext.tf) < 2 * ws.transcription.h
    # the generic start finds the bang-bang extremal faster than Table 1 (t_f 9.6362182028)
    assert ext.tf < 9.6362182028 - 1e-3
    # structure of the shot extremal: u1 one switch at t_f/2; same number of switches per
    # control as the transcription found
    assert ext.switching_times["u1"] == pytest.approx([ext.tf / 2], abs=1e-9)
    for c in ws.structure.controls:
        assert len(ext.switching_times[c.name]) == len(c.switching_times)


def test_costate_estimates_agree_with_shooting(warm_I2, flow):
    """lambda(0) and the switching functions of the transcription against the shot extremal."""
    from pmp_shoot.extremal import trajectory

    tr, ext = warm_I2.transcription, warm_I2.extremal
    h = tr.h
    lam = np.array(ext.costate0)
    scale = np.max(np.abs(lam))
    # measured relative error 1.6e-3 at N = 200 (h = 0.048), 1.0e-3 at N = 1000: the multipliers
    # of a bang-bang discretization are determined only to O(h)
    assert np.max(np.abs(tr.costate0 - lam)) < 0.1 * h * scale
    traj = trajectory(flow, ext.costate0, ext.tf, npoints=tr.grid + 1,
                      nodes=ext.extra.get("node_values"), fractions=ext.extra.get("node_fractions"))
    tm = tr.cell_midpoints * ext.tf / tr.tf
    phi = np.array([flow.switching(y) for y in traj.y])
    for i in range(3):
        phi_mid = np.interp(tm, traj.t, phi[:, i])
        err = np.max(np.abs(tr.switching[:, i] - phi_mid)) / np.max(np.abs(phi[:, i]))
        # measured: 1e-3, 0.020, 0.053 at N = 200; 2e-4, 0.005, 0.012 at N = 1000 (O(h))
        assert err < 2.0 * h, (i, err)


def test_table1_controls_start_lands_on_table1(vehicle, flow, extremal_I2):
    """A transcription initialized with Table 1's controls shoots to the Table 1 extremal."""
    from pmp_shoot.transcription import controls_guess, solve
    from pmp_shoot.warmstart import solve_from_transcription

    arcs = extremal_I2.arcs

    def law(t):
        return np.array([next(a.u for a in arcs if a.t0 <= ti <= a.t1 + 1e-12) for ti in t])

    g = controls_guess(vehicle, flow.values, 200, extremal_I2.tf, law)
    tr = solve(vehicle, flow.values, grids=[200], guess=g)
    ws = solve_from_transcription(vehicle, flow.values, transcription=tr)
    assert ws.converged, ws.reason
    assert ws.extremal.tf == pytest.approx(9.6362182028, abs=1e-8)


# -- command line --------------------------------------------------------------------------------

def _cli(argv, capsys):
    from pmp_shoot.cli import main

    code = main(argv)
    out = capsys.readouterr()
    return code, out.out, out.err


@pytest.mark.parametrize("argv,needle", [
    (["transcribe", "--grid", "5"], "grid must be >= 10"),
    (["transcribe", "--grid", "abc"], "expected a whole number"),
    (["transcribe", "--inertia", "two"], "invalid float value"),
    (["transcribe", "--u3-bound", "0"], "u3-bound must be > 0"),
    (["transcribe", "--grids", "100,50"], "increasing"),
    (["transcribe", "--tf-max", "-1"], "expected a number > 0"),
    (["solve", "--from-transcription", "--grid", "3"], "grid must be >= 10"),
])
def test_bad_input_one_line(argv, needle, capsys):
    code, out, err = _cli(argv, capsys)
    assert code == 2
    assert needle in err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err


def test_infeasible_request_is_reported(capsys, tmp_path):
    out_json = tmp_path / "inf.json"
    code, out, err = _cli(["transcribe", "--grid", "20", "--starts", "1", "--tf-max", "3",
                           "--json", str(out_json)], capsys)
    assert code == 1
    assert "Traceback" not in err
    assert "FAILED" in out and "Infeasible" in out
    d = json.loads(out_json.read_text())
    assert d["status"] == "Infeasible_Problem_Detected" and d["success"] is False


def test_transcribe_json_and_plot(capsys, tmp_path):
    out_json, out_png = tmp_path / "t.json", tmp_path / "t.png"
    code, out, err = _cli(["transcribe", "--inertia", "2", "--grids", "50", "--grid", "50",
                           "--starts", "1", "--json", str(out_json), "--arrays", "--plot",
                           str(out_png)], capsys)
    assert code == 0, err
    d = json.loads(out_json.read_text())
    for key in ("tf", "status", "grid", "structure", "costate0", "history", "bang_bang"):
        assert key in d
    assert d["grid"] == 50 and len(d["costate0"]) == 6
    for name in ("u1", "u2", "u3"):
        arcs = d["structure"][name]
        assert arcs[0]["t0"] == 0.0 and arcs[-1]["t1"] == pytest.approx(d["tf"])
        assert all(a["kind"] in ("bang+", "bang-", "singular") for a in arcs)
        assert all(a["t1"] >= a["t0"] for a in arcs)
    assert len(d["arrays"]["controls"]["u1"]) == 50 and len(d["arrays"]["costates"]["lambda1"]) == 51
    assert out_png.stat().st_size > 10000
    from pmp_shoot.transcription import from_dict

    tr = from_dict(d)
    assert tr.grid == 50 and tr.tf == pytest.approx(d["tf"])


def _vehicle_endpoint(arcs, inertia: float, m1: float = 13.2, m3: float = 25.6) -> np.ndarray:
    """w(t_f) from w0 = (0, 1, 0, 0, 0, 0) under piecewise-constant controls ``arcs`` ((t0, t1, u)
    triples), integrated by scipy with the paper's Section II equations typed in here -- not the
    sympy model, not the numba kernels: the independent admissibility check."""
    from scipy.integrate import solve_ivp

    def f(t, w, u):
        x, z, th, v1, v3, om = w
        return [np.cos(th) * v1 + np.sin(th) * v3, np.cos(th) * v3 - np.sin(th) * v1, om,
                -v3 * om * m3 / m1 + u[0] / m1, v1 * om * m1 / m3 + u[1] / m3,
                v1 * v3 * (m3 - m1) / inertia + u[2] / inertia]

    w = np.array([0.0, 1.0, 0.0, 0.0, 0.0, 0.0])
    for t0, t1, u in arcs:
        if t1 > t0:
            w = solve_ivp(f, (t0, t1), w, args=(u,), method="DOP853", rtol=1e-13, atol=1e-14).y[:, -1]
    return w


def test_shipped_faster_extremal_is_admissible_and_faster():
    """Independent check (scipy, the paper's equations typed from Section II): the bang-bang
    control of data/underwater_I2_best.json steers w0 to wf in t_f < Table 1's t_f."""
    from pmp_shoot.guess import load_guess, shipped

    path = shipped("underwater_I2_best.json")
    d = json.loads(path.read_text())
    assert load_guess(path, 6).tf == d["tf"]
    assert all(abs(v) == 1.0 for a in d["arcs"] for v in a["u"])
    w = _vehicle_endpoint([(a["t0"], a["t1"], a["u"]) for a in d["arcs"]], inertia=2.0)
    assert np.max(np.abs(w - [2.0, 1.0, 0.0, 0.0, 0.0, 0.0])) < 1e-8
    assert d["tf"] < 9.6362182028 - 8e-3 and d["converged"]


# -- Heun with the controls at the grid points (controls="nodal") -------------------------------

def test_nodal_costate_mapping_double_integrator():
    """Same closed form (t_f = 2, lambda = (1, 1 - t), H = 1) with N + 1 nodal controls: sigma_j
    estimates phi(t_j) = 1 - t_j at the grid points, with the maximum condition's sign."""
    from pmp_shoot.models import get_model
    from pmp_shoot.structure import detect_structure
    from pmp_shoot.transcription import solve

    model = get_model("double_integrator")
    tr = solve(model, None, grids=[40], starts=1, controls="nodal")
    assert tr.success and tr.control_scheme == "nodal"
    assert tr.controls.shape == (41, 1) and tr.switching.shape == (41, 1)
    assert tr.tf == pytest.approx(2.0, abs=1e-6)
    h = tr.h
    assert tr.costate0 == pytest.approx([1.0, 1.0], abs=h)      # not (-1, -1), not h (1, 1)
    assert np.allclose(tr.costates[:, 1], 1.0 - tr.t, atol=h)
    # the trapezoidal weights (h/2 at both ends) make sigma a node value of phi, ends included
    assert np.allclose(tr.switching[:, 0], 1.0 - tr.control_times, atol=h ** 2)
    bang = np.abs(tr.controls[:, 0]) > 0.5
    assert np.all(tr.switching[bang, 0] * np.sign(tr.controls[bang, 0]) > 0)
    assert np.allclose(tr.hamiltonian, 1.0, atol=h)
    st = detect_structure(tr)
    assert st["u"].sequence == "+-" and st["u"].switching_times == pytest.approx([1.0], abs=h)


def test_nodal_and_cell_bracket_the_continuous_time_double_integrator():
    """Odd N: the switch at t_f/2 falls inside a cell.  Per-cell controls are exact Heun for this
    system, so the discrete optimum is the continuous problem restricted to N equal cells:
    (N^2 - 1) h^2 / 4 = 1, t_f = 2 / sqrt(1 - 1/N^2) > 2.  Nodal controls integrate u_k with weight
    h^2/2 in x1 but h/2 in x2, a consistency defect at the switch that the optimizer exploits:
    (N^2 + 1) h^2 / 4 = 1, t_f = 2 / sqrt(1 + 1/N^2) < 2, below the continuous optimum."""
    from pmp_shoot.models import get_model
    from pmp_shoot.transcription import solve

    model = get_model("double_integrator")
    N = 21
    cell = solve(model, None, grids=[N], starts=1)
    nodal = solve(model, None, grids=[N], starts=1, controls="nodal")
    assert cell.success and nodal.success
    assert cell.tf == pytest.approx(2.0 / np.sqrt(1.0 - 1.0 / N ** 2), abs=1e-7)
    assert nodal.tf == pytest.approx(2.0 / np.sqrt(1.0 + 1.0 / N ** 2), abs=1e-7)
    assert nodal.tf < 2.0 < cell.tf


def test_nodal_interpolation_and_json_round_trip(tmp_path):
    from pmp_shoot.models import get_model
    from pmp_shoot.transcription import (
        controls_guess,
        from_dict,
        interpolate_guess,
        solve_grid,
        to_dict,
    )

    model = get_model("double_integrator")
    g = controls_guess(model, model.parameter_values(None), 20, 2.0,
                       lambda t: np.where(t < 1.0, 1.0, -1.0)[:, None], controls="nodal")
    assert g.controls.shape == (21, 1)
    # by hand: u_j = +1 (j < 10), -1 (j >= 10); x2 = h (9 - 0 - 10) = -0.1,
    # x1 = -1 + h sum_k x2_k + h^2/2 sum_k u_k = -1 + 0.1 * 9.0 + 0 = -0.1
    assert g.states[-1] == pytest.approx([-0.1, -0.1], abs=1e-12)
    tr = solve_grid(model, None, 20, g, controls="nodal")
    assert tr.success
    fine = interpolate_guess(tr, 40, controls="nodal")
    assert fine.controls.shape == (41, 1) and fine.switching.shape == (41, 1)
    assert fine.controls[::2, 0] == pytest.approx(tr.controls[:, 0])    # nodes kept
    cell = interpolate_guess(tr, 40)                                   # nodal -> cell controls
    assert cell.controls.shape == (40, 1)
    tr2 = solve_grid(model, None, 40, fine, controls="nodal")
    assert tr2.success and tr2.tf == pytest.approx(2.0, abs=1e-6) and tr2.iterations < tr.iterations + 5
    d = json.loads(json.dumps(to_dict(tr2, arrays=True, switching=False)))
    assert d["control_scheme"] == "nodal" and len(d["arrays"]["controls"]["u"]) == 41
    back = from_dict(d)
    assert back.control_scheme == "nodal" and back.switching.shape == (41, 1)
    # recomputed phi = lambda_k . g at the nodes: the multiplier estimate to O(h)
    assert np.allclose(back.switching, tr2.switching, atol=2 * tr2.h)
    with pytest.raises(ValueError, match="controls must be one of"):
        solve_grid(model, None, 20, controls="stage")


def test_nodal_vehicle_I2_warm_start(vehicle):
    """Nodal transcription of the vehicle at I = 2 on small grids, then multiple shooting: the
    same verified bang-bang extremal (t_f 9.6275238968 or Table 1's 9.6362182028)."""
    from pmp_shoot.warmstart import solve_from_transcription

    ws = solve_from_transcription(vehicle, {"I": 2.0}, grids=[100, 200], starts=2, controls="nodal")
    tr = ws.transcription
    assert tr.status == "Solve_Succeeded" and tr.control_scheme == "nodal"
    assert ws.structure.bang_bang
    assert ws.converged, ws.reason
    ext = ws.extremal
    assert ext.residual_norm < 1e-10 and ext.maximum_condition < 1e-9
    assert abs(tr.tf - ext.tf) < 2 * tr.h
    # measured: max |lambda(0) error| 0.059 (lambda5) at N = 200 (h = 0.048), 5.5e-3 relative;
    # the cell scheme's worst lambda error on the same grid is 0.10 (O(h) for both)
    assert np.max(np.abs(tr.costate0 - ext.costate0)) < 0.2 * tr.h * np.max(np.abs(ext.costate0))
    assert ext.extra["warm_start"]["transcription_controls"] == "nodal"
    u1 = ws.structure["u1"]
    assert u1.sequence == "+-" and u1.switching_times == pytest.approx([tr.tf / 2], abs=tr.h)


def test_cli_controls_option(capsys, tmp_path):
    out_json = tmp_path / "n.json"
    code, out, err = _cli(["transcribe", "--inertia", "2", "--grids", "50", "--grid", "50",
                           "--starts", "1", "--controls", "nodal", "--json", str(out_json),
                           "--arrays"], capsys)
    assert code == 0, err
    assert "(nodal controls)" in out
    d = json.loads(out_json.read_text())
    assert d["control_scheme"] == "nodal" and len(d["arrays"]["controls"]["u1"]) == 51
    code, out, err = _cli(["transcribe", "--controls", "stage"], capsys)
    assert code == 2 and "invalid choice" in err and len(err.strip().splitlines()) == 1
    code, out, err = _cli(["solve", "--from-transcription", "--controls", "x"], capsys)
    assert code == 2 and "invalid choice" in err


def test_nodal_start_finds_faster_bang_bang_extremal_u3_bound_008(vehicle):
    """I = 0.12, |u3| <= 0.08: a generic nodal start (seed 1) lands on a totally bang-bang
    extremal with t_f = 9.74139 (u2 6 switches, u3 5 with u1 and u3 together at t_f/2), faster
    than the 12-arc one of the cell pipeline's 4 starts (9.7597927661).  Independent check: the
    bang arcs integrated by scipy with the paper's equations typed in reach w_f."""
    from pmp_shoot.warmstart import solve_from_transcription

    ws = solve_from_transcription(vehicle, {"I": 0.12, "b3": 0.08}, grids=[100, 200], starts=2,
                                  controls="nodal")
    assert ws.structure.bang_bang and ws.converged, ws.reason
    ext = ws.extremal
    assert ext.residual_norm < 1e-10 and ext.hamiltonian_drift < 1e-9
    assert ext.maximum_condition < 1e-9
    assert ext.tf < 9.7597927661 - 0.01
    assert abs(ws.transcription.tf - ext.tf) < 2 * ws.transcription.h
    for a in ext.arcs:
        assert [abs(v) for v in a.u] == pytest.approx([1.0, 1.0, 0.08])
    w = _vehicle_endpoint([(a.t0, a.t1, a.u) for a in ext.arcs], inertia=0.12)
    # measured 3e-8: the terminal state's sensitivity to the switching times is ~1e7
    assert np.max(np.abs(w - [2.0, 1.0, 0.0, 0.0, 0.0, 0.0])) < 1e-6
