"""The direct method on the new core: the Heun NLP of any problem, its costate estimates, the
warm start with no guess, for the gallery and the underwater vehicle.

References: tests/references.py (closed forms and plain scipy), the paper (Table 1, its
Section II equations typed in below for an independent re-integration), the shipped extremal
files checked here by that re-integration.  Nothing here compares with a number the code
produced earlier.
"""

from __future__ import annotations

import json
import os

import numpy as np
import pytest

from pmp_shoot.direct import transcription as T
from pmp_shoot.direct.heun import heun_functions
from pmp_shoot.direct.warmstart import solve_from_transcription, warm_start
from pmp_shoot.io import shipped
from pmp_shoot.models import load_problem

from . import references as R

#: Table 1 of the paper (the I = 2 extremal, t_f printed to 10 digits in the brief of the paper)
TABLE1_TF = 9.6362182028
#: the 12-arc extremal of |u3| <= 0.08 that the generic cell starts find (the slower of two)
B008_SLOWER_TF = 9.7597927661
W0 = [0.0, 1.0, 0.0, 0.0, 0.0, 0.0]
WF = [2.0, 1.0, 0.0, 0.0, 0.0, 0.0]


def _vehicle_rhs(w, u, inertia, m1=13.2, m3=25.6):
    """The paper's Section II equations, typed in (not the sympy statement, not the kernels)."""
    x, z, th, v1, v3, om = w
    return [np.cos(th) * v1 + np.sin(th) * v3, np.cos(th) * v3 - np.sin(th) * v1, om, -v3 * om * m3 / m1 + u[0] / m1,
            v1 * om * m1 / m3 + u[1] / m3, v1 * v3 * (m3 - m1) / inertia + u[2] / inertia]


def _vehicle_endpoint(arcs, inertia: float) -> np.ndarray:
    """w(t_f) from w0 under piecewise-constant controls ((t0, t1, u) triples), by scipy."""
    from scipy.integrate import solve_ivp

    w = np.array(W0)
    for t0, t1, u in arcs:
        if t1 > t0:
            w = solve_ivp(lambda t, y, u=u: _vehicle_rhs(y, u, inertia), (t0, t1), w, method="DOP853",
                          rtol=1e-13, atol=1e-14).y[:, -1]
    return w


def _gallery(name):
    kw = {"T": 2.0} if name == "harmonic_lq" else {}
    return load_problem(name), kw, R.ALL[name](**kw)


# -- the NLP is the problem's own ------------------------------------------------------------

def test_heun_functions_are_the_papers_equations():
    pr = load_problem("underwater_vehicle")
    fns = heun_functions(pr, pr.parameter_values({"I": 0.7}))
    rng = np.random.default_rng(3)
    for _ in range(5):
        w, u = rng.normal(size=6), rng.uniform(-1, 1, 3)
        assert np.allclose(np.asarray(fns.F(w, u)).ravel(), _vehicle_rhs(w, u, 0.7), rtol=1e-14, atol=1e-14)
    w, u, h = rng.normal(size=6), np.array([1.0, -1.0, 0.5]), 0.01
    k1 = np.array(_vehicle_rhs(w, u, 0.7))
    k2 = np.array(_vehicle_rhs(w + h * k1, u, 0.7))
    xn, ell = fns.step(w, u, h)
    assert np.allclose(np.asarray(xn).ravel(), w + h / 2 * (k1 + k2), atol=1e-15)
    assert float(ell) == pytest.approx(h) and fns.lagrange_constant == 1.0


def test_heun_running_cost_of_a_bolza_problem():
    """double_integrator_energy: ell = h/2 (u^2/2 + u^2/2) on a cell, and the Mayer term of
    lq_terminal is w/2 |x - xT|^2 (typed from the statement's docstring)."""
    pr = load_problem("double_integrator_energy")
    fns = heun_functions(pr, pr.parameter_values())
    _, ell = fns.step(np.array([0.3, -0.2]), np.array([1.7]), 0.1)
    assert float(ell) == pytest.approx(0.1 * 1.7 ** 2 / 2, rel=1e-15) and fns.lagrange_constant is None
    pr = load_problem("lq_terminal")
    fns = heun_functions(pr, pr.parameter_values())
    assert float(fns.mayer(np.array([4.0, 1.0]))) == pytest.approx(0.5 * (1.0 + 1.0))


# -- costate mapping: signs and scaling in closed form ------------------------------------------

def test_costate_mapping_double_integrator():
    """(-1, 0) -> (0, 0) in minimum time: t_f = 2, lambda = (1, 1 - t), H = lambda . f - 1 = 0,
    u = sign(1 - t).  Bang-bang multipliers are determined only to O(h) (the bound multipliers
    of the switch cell leave one direction free): within h, with the maximum condition's sign."""
    tr = T.solve(load_problem("double_integrator"), grids=[40], starts=1, controls="cell")
    assert tr.success and tr.status == "Solve_Succeeded"
    assert tr.tf == pytest.approx(2.0, abs=1e-6)
    h = tr.h
    assert tr.costate0 == pytest.approx([1.0, 1.0], abs=h)        # not (-1, -1), not h (1, 1)
    assert np.allclose(tr.costates[:, 1], 1.0 - tr.t, atol=h)
    assert np.all(tr.switching[:, 0] * np.sign(tr.controls[:, 0]) > 0)
    assert np.allclose(tr.hamiltonian, 0.0, atol=h)


def test_nodal_costate_mapping_double_integrator():
    """Nodal controls: dH/du = lambda2 = 1 - t_j at the grid points to h^2, ends included (the
    trapezoidal weights); the structure +- with the switch at 1 within h."""
    from pmp_shoot.direct.detection import detect_structure

    tr = T.solve(load_problem("double_integrator"), grids=[40], starts=1, controls="nodal")
    assert tr.success and tr.control_scheme == "nodal"
    assert tr.controls.shape == (41, 1) and tr.switching.shape == (41, 1)
    h = tr.h
    assert tr.tf == pytest.approx(2.0, abs=1e-6)
    assert tr.costate0 == pytest.approx([1.0, 1.0], abs=h)
    assert np.allclose(tr.switching[:, 0], 1.0 - tr.control_times, atol=h ** 2)
    bang = np.abs(tr.controls[:, 0]) > 0.5
    assert np.all(tr.switching[bang, 0] * np.sign(tr.controls[bang, 0]) > 0)
    assert np.allclose(tr.hamiltonian, 0.0, atol=h)
    st = detect_structure(tr)
    assert st["u"].sequence == "+-" and st["u"].switching_times == pytest.approx([1.0], abs=h)


def test_nodal_and_cell_bracket_the_continuous_time_double_integrator():
    """Odd N (the switch inside a cell), closed forms: cell Heun is exact for this system, so its
    optimum is the continuous problem on N equal cells, t_f = 2/sqrt(1 - 1/N^2) > 2; nodal
    controls integrate u_k with weight h^2/2 in x1 but h/2 in x2: t_f = 2/sqrt(1 + 1/N^2) < 2."""
    pr = load_problem("double_integrator")
    N = 21
    cell = T.solve(pr, grids=[N], starts=1, controls="cell", smoothing=0.0)
    nodal = T.solve(pr, grids=[N], starts=1, controls="nodal", smoothing=0.0)
    assert cell.success and nodal.success
    assert cell.tf == pytest.approx(2.0 / np.sqrt(1.0 - 1.0 / N ** 2), abs=1e-7)
    assert nodal.tf == pytest.approx(2.0 / np.sqrt(1.0 + 1.0 / N ** 2), abs=1e-7)


def test_nodal_interpolation_and_json_round_trip(tmp_path):
    from pmp_shoot.direct.nlp import solve_grid

    pr = load_problem("double_integrator")
    values = pr.parameter_values()
    g = T.controls_guess(pr, values, 20, 2.0, lambda t: np.where(t < 1.0, 1.0, -1.0)[:, None], controls="nodal")
    assert g.controls.shape == (21, 1)
    # by hand: u_j = +1 (j < 10), -1 (j >= 10); x2 = h (9 - 0 - 10) = -0.1, x1 = -1 + 0.1 * 9.0 = -0.1
    assert g.states[-1] == pytest.approx([-0.1, -0.1], abs=1e-12)
    tr = solve_grid(pr, values, 20, g, controls="nodal")
    assert tr.success
    fine = T.interpolate_guess(tr, 40, controls="nodal")
    assert fine.controls.shape == (41, 1) and fine.switching.shape == (41, 1)
    assert fine.controls[::2, 0] == pytest.approx(tr.controls[:, 0])
    assert T.interpolate_guess(tr, 40).controls.shape == (40, 1)
    tr2 = solve_grid(pr, values, 40, fine, controls="nodal")
    assert tr2.success and tr2.tf == pytest.approx(2.0, abs=1e-6) and tr2.iterations < tr.iterations + 5
    d = json.loads(json.dumps(T.to_dict(tr2, arrays=True, switching=False)))
    assert d["schema"] == "pmp_shoot.transcription/2" and d["control_scheme"] == "nodal"
    assert len(d["arrays"]["controls"]["u"]) == 41
    back = T.from_dict(d, pr)
    assert back.control_scheme == "nodal" and back.switching.shape == (41, 1) and back.problem is pr
    assert np.allclose(back.switching, tr2.switching, atol=2 * tr2.h)      # recomputed: dH/du = lambda2
    with pytest.raises(ValueError, match="controls must be one of"):
        solve_grid(pr, values, 20, controls="stage")


# -- the gallery: the transcription's own values, then shooting with no guess -------------------

GALLERY = ["double_integrator_energy", "double_integrator_free_speed", "turnpike", "lunar_landing", "lq_terminal",
           "saturated_energy", "harmonic_lq", "double_integrator", "singular_tracking"]
SMOOTH = ("double_integrator_energy", "lq_terminal", "harmonic_lq", "saturated_energy")


@pytest.mark.parametrize("name", GALLERY)
def test_gallery_transcription_is_second_order(name):
    """Cost (t_f when free) within O(h^2) of the reference: the error falls by 3..5.5 when h
    halves (or is below 1e-6: cell Heun is exact for the bang-bang double integrators); lambda(0)
    O(h^2) for the smooth problems (ratio 3..5.5), within h for the others (bang-bang
    multipliers are fixed to O(h)); the discrete H within h of the reference's constant."""
    pr, kw, ref = _gallery(name)
    errs = []
    for N in (50, 100):
        tr = T.solve(pr, kw, grids=[N], starts=1, controls="cell", smoothing=0.0)
        assert tr.success, tr.status
        key = "tf" if pr.tf_free else "cost"
        errs.append((abs(getattr(tr, key) - ref[key]), np.max(np.abs(tr.costate0 - ref["costate0"]))))
        h_ref = 0.0 if ref["hamiltonian"] is None else ref["hamiltonian"]
        if ref["hamiltonian"] is None:          # saturated_energy: H constant, its value not given
            h_ref = float(np.median(tr.hamiltonian))
        assert np.max(np.abs(tr.hamiltonian - h_ref)) <= tr.h * max(1.0, abs(h_ref))
        scale = max(1.0, float(np.max(np.abs(ref["costate0"]))))
        assert errs[-1][1] <= tr.h * scale
    (c1, l1), (c2, l2) = errs
    if c1 > 1e-6:
        assert 3.0 <= c1 / c2 <= 5.5, (c1, c2)
    else:
        assert c2 < 1e-6
    if name in SMOOTH:
        assert 3.0 <= l1 / l2 <= 5.5, (l1, l2)


@pytest.mark.parametrize("name", GALLERY)
def test_gallery_solved_from_the_transcription_with_no_guess(name):
    """solve_from_transcription (default scheme, N = 100) -> the reference's t_f, cost and
    lambda(0) to 1e-8, by the route the structure calls for."""
    pr, kw, ref = _gallery(name)
    ext = solve_from_transcription(pr, kw, grid=100)
    assert ext.converged, ext.reason
    assert ext.tf == pytest.approx(ref["tf"], abs=1e-8)
    assert ext.cost == pytest.approx(ref["cost"], abs=1e-8)
    assert np.max(np.abs(np.array(ext.costate0) - ref["costate0"])) < 1e-8
    ws = ext.extra["warm_start"]
    route = [r["method"] for r in ws["routes"] if r["converged"]][0]
    if name in ("turnpike", "singular_tracking"):
        assert route == "arc-structure shooting" and ws["structure_label"] == "bang-singular"
        assert ext.arcs[1].kinds["u"] == "singular"
        assert [a.t1 for a in ext.arcs[:-1]] == pytest.approx(ref["switching_times"], abs=1e-8)
    elif name in SMOOTH:
        assert route.startswith("multiple shooting")
    else:
        assert route.startswith("switching-time shooting")
        assert ext.switching_times["u"] == pytest.approx(ref["switching_times"], abs=1e-8)


def test_costates_of_the_shooting_extremal_against_the_transcription():
    """Cross-check on lq_terminal: the transcription's lambda_k against lambda(t_k) of the shot
    extremal (re-integrated by the flow) fall as h^2 (ratio 3..5.5), and the extremal's lambda(0)
    is the reference's."""
    from pmp_shoot.flow import HamiltonianFlow

    pr, kw, ref = _gallery("lq_terminal")
    flow = HamiltonianFlow(pr, kw)
    errs = []
    for N in (50, 100):
        ws = warm_start(pr, kw, grids=[N], flow=flow, starts=1)
        ext, tr = ws.extremal, ws.transcription
        assert ext.converged and np.max(np.abs(np.array(ext.costate0) - ref["costate0"])) < 1e-9
        r = flow(np.r_[ext.state0, ext.costate0], 0.0, ext.tf, t_eval=tr.t)
        errs.append(np.max(np.abs(tr.costates - r.y_eval[:, pr.n:])))
    assert 3.0 <= errs[0] / errs[1] <= 5.5, errs


# -- the underwater vehicle ---------------------------------------------------------------------

@pytest.fixture(scope="module")
def vehicle():
    return load_problem("underwater_vehicle")


@pytest.fixture(scope="module")
def warm_I2(vehicle):
    return warm_start(vehicle, {"I": 2.0})


def test_shipped_faster_extremal_is_admissible_and_faster():
    """Independent check (scipy, the paper's equations): the bang-bang control of
    data/underwater_I2_best.json steers w0 to wf in a t_f below Table 1's."""
    d = json.loads(shipped("underwater_I2_best.json").read_text())
    assert all(abs(v) == 1.0 for a in d["arcs"] for v in a["u"])
    w = _vehicle_endpoint([(a["t0"], a["t1"], a["u"]) for a in d["arcs"]], inertia=2.0)
    assert np.max(np.abs(w - WF)) < 1e-8
    assert d["tf"] < TABLE1_TF - 8e-3 and d["converged"]


def test_I2_with_defaults_lands_on_the_faster_extremal(warm_I2):
    """No guess, default options: the faster 16-arc extremal (the shipped one, admissible by the
    scipy check above; its mirror image z -> 2 z0 - z has the same t_f), not Table 1's."""
    ws = warm_I2
    assert ws.transcription.status == "Solve_Succeeded" and ws.structure.bang_bang
    ext = ws.extremal
    assert ext.converged, ws.reason
    assert ext.residual_norm < 1e-10 and ext.hamiltonian_drift < 1e-9 and ext.terminal_error < 1e-9
    assert ext.maximum_condition < 1e-9
    best = json.loads(shipped("underwater_I2_best.json").read_text())
    assert ext.tf == pytest.approx(best["tf"], abs=1e-8) and len(ext.arcs) == 16
    assert np.max(np.abs(_vehicle_endpoint([(a.t0, a.t1, a.u) for a in ext.arcs], 2.0) - WF)) < 1e-7
    assert ext.tf < TABLE1_TF - 8e-3
    assert abs(ws.transcription.tf - ext.tf) < 2 * ws.transcription.h
    assert ext.switching_times["u1"] == pytest.approx([ext.tf / 2], abs=1e-9)
    for c in ws.structure.controls:
        assert len(ext.switching_times[c.name]) == len(c.switching_times)


def test_I2_costate_estimates_agree_with_shooting(warm_I2):
    """lambda(0) and dH/du of the transcription against the shot extremal: O(h) for bang-bang
    multipliers (relative lambda(0) error below h/10, dH/du below 2h of its maximum)."""
    from pmp_shoot.flow import HamiltonianFlow

    tr, ext = warm_I2.transcription, warm_I2.extremal
    h = tr.h
    lam = np.array(ext.costate0)
    assert np.max(np.abs(tr.costate0 - lam)) < 0.1 * h * np.max(np.abs(lam))
    flow = HamiltonianFlow(tr.problem, tr.parameters)
    fr = ext.extra["node_fractions"]
    starts = [np.r_[ext.state0, ext.costate0]] + [np.array(v) for v in ext.extra["node_values"]]
    times = tr.control_times * ext.tf / tr.tf
    phi = np.empty((len(times), 3))
    for k, y0 in enumerate(starts):
        a, b = fr[k] * ext.tf, fr[k + 1] * ext.tf
        sel = (times >= a) & ((times < b) | (k == len(starts) - 1))
        r = flow(y0, 0.0, b - a, t_eval=np.clip(times[sel] - a, 0.0, b - a))
        phi[sel] = flow.grid(r.y_eval)["phi"]
    for i in range(3):
        err = np.max(np.abs(tr.switching[:, i] - phi[:, i])) / np.max(np.abs(phi[:, i]))
        assert err < 2.0 * h, (i, err)


def test_table1_controls_start_lands_on_table1(vehicle):
    """A transcription started from Table 1's controls shoots to the Table 1 extremal."""
    d = json.loads(shipped("underwater_I2_table1.json").read_text())
    arcs = d["arcs"]

    def law(t):
        return np.array([next(a["u"] for a in arcs if a["t0"] <= ti <= a["t1"] + 1e-12) for ti in t])

    values = vehicle.parameter_values({"I": 2.0})
    g = T.controls_guess(vehicle, values, 200, d["tf"], law, controls="cell")
    tr = T.solve(vehicle, values, grids=[200], guess=g, controls="cell")
    ext = warm_start(vehicle, values, transcription=tr).extremal
    assert ext.converged, ext.reason
    assert ext.tf == pytest.approx(TABLE1_TF, abs=1e-8)


def test_nodal_start_finds_faster_bang_bang_extremal_u3_bound_008(vehicle):
    """I = 0.12, |u3| <= 0.08, nodal controls: a totally bang-bang extremal faster than the
    12-arc one (9.7597927661) by more than 0.01, its bang arcs admissible by the scipy check
    (reaching w_f: the terminal state's sensitivity to the switching times is ~1e7)."""
    ws = warm_start(vehicle, {"I": 0.12, "b3": 0.08}, grids=[100, 200], controls="nodal")
    assert ws.structure.bang_bang and ws.converged, ws.reason
    ext = ws.extremal
    assert ext.residual_norm < 1e-10 and ext.hamiltonian_drift < 1e-9 and ext.maximum_condition < 1e-9
    assert ext.tf < B008_SLOWER_TF - 0.01
    best = json.loads(shipped("underwater_I012_b008_best.json").read_text())
    assert ext.tf == pytest.approx(best["tf"], abs=1e-8)
    assert abs(ws.transcription.tf - ext.tf) < 2 * ws.transcription.h
    for a in ext.arcs:
        assert [abs(v) for v in a.u] == pytest.approx([1.0, 1.0, 0.08])
    w = _vehicle_endpoint([(a.t0, a.t1, a.u) for a in ext.arcs], inertia=0.12)
    assert np.max(np.abs(w - WF)) < 1e-6


def test_five_singular_arcs_of_the_shipped_I012_transcription(vehicle):
    """I = 0.12, N = 10^4 (shipped, schema /1): five u3-singular arcs deep in the box (mean u3
    within 0.2 of zero, each longer than 0.4), with or without the depth test."""
    from pmp_shoot.direct.detection import detect_structure

    tr = T.from_dict(json.loads(shipped("transcription_I0.12_N10000.json").read_text()), vehicle)
    u3 = detect_structure(tr)["u3"]
    assert len(u3.singular_arcs) == 5 and u3.shallow_runs == []
    assert all(abs(a.value) < 0.2 and a.duration > 0.4 for a in u3.singular_arcs)
    assert [a.kind for a in detect_structure(tr, singular_depth=0.0)["u3"].arcs] == [a.kind for a in u3.arcs]
    assert np.max(np.abs(tr.hamiltonian)) < 1e-2          # H = lambda . f - 1 ~ 0 (schema /1 read)


@pytest.mark.slow
def test_I012_defaults_reach_the_symmetric_branch_on_a_smaller_grid(vehicle):
    """The hardening line on N = 2000 (the full N = 10^4 run is measured by hand): with the
    defaults, t_f within 1e-4 of the paper's 9.254699 (its transcription); five
    u3-singular arcs deep in the box, at least four of which follow u3_sing of the transcription's
    own y (the one containing t_f/2, where u1 and u2 switch, does not at N = 10^4: rms 0.47);
    u1 switching once, at t_f/2 within a grid step."""
    from pmp_shoot.direct.detection import detect_structure
    from pmp_shoot.flow import HamiltonianFlow

    tr = T.solve(vehicle, {"I": 0.12}, grid=2000)
    assert tr.success and tr.control_scheme == "nodal"
    assert abs(tr.tf - 9.254699) < 1e-4
    st = detect_structure(tr, flow=HamiltonianFlow(vehicle, {"I": 0.12}))
    u3 = st["u3"]
    assert len(u3.singular_arcs) == 5 and len(u3.verified_singular_arcs) >= 4
    assert st["u1"].switching_times == pytest.approx([tr.tf / 2], abs=tr.h)


def test_transcription_route_from_a_rough_guess():
    """The transcription route of the globalized solve (pmp_shoot.solver): the NLP started from a
    rough guess's own trajectory, then the warm start: the closed form of the double integrator."""
    from types import SimpleNamespace

    from pmp_shoot.direct.warmstart import warm_start_from_guess
    from pmp_shoot.flow import HamiltonianFlow

    pr, kw, ref = _gallery("double_integrator")
    ext = warm_start_from_guess(HamiltonianFlow(pr, kw), SimpleNamespace(costate0=[0.7, 1.4], tf=2.6), grid=60)
    assert ext.converged and ext.tf == pytest.approx(ref["tf"], abs=1e-9)
    assert np.array(ext.costate0) == pytest.approx(ref["costate0"], abs=1e-9)


@pytest.mark.skipif(not os.path.exists("/proc/self/maps") or "OPENBLAS_NUM_THREADS" in os.environ,
                    reason="needs /proc/self/maps and no OPENBLAS_NUM_THREADS")
def test_the_openblas_copy_mumps_uses_runs_on_one_thread():
    """casadi's wheel ships its OpenBLAS as three separate files; the thread limit must reach the
    copy mapped into the process (setting it on another copy left MUMPS spinning two threads)."""
    import ctypes
    from pathlib import Path

    import casadi as ca

    from pmp_shoot.direct.nlp import solve_grid

    pr = load_problem("double_integrator")
    assert solve_grid(pr, pr.parameter_values(), 20, controls="nodal").success
    maps = {line.split()[-1] for line in Path("/proc/self/maps").read_text().splitlines() if "/" in line}
    loaded = [p for p in sorted(Path(ca.__file__).parent.glob("libcasadi-tp-openblas.so*")) if str(p) in maps]
    if not loaded:
        pytest.skip("this casadi build does not map a bundled OpenBLAS")
    for p in loaded:
        assert ctypes.CDLL(str(p)).openblas_get_num_threads() == 1, p.name


def _manifold_problem():
    """A Bolza problem with a nonlinear terminal manifold, a Mayer cost and a one-sided bound:
    x1' = x2, x2' = -sin(x1) + u, u <= 1, J = x1(t_f)^2 x2(t_f) + int (u^2 + x1 x2^2) dt, t_f = 2,
    x(0) = (0.3, 0), x1(t_f)^2 + x2(t_f)^2 = 0.25."""
    import sympy as sp

    from pmp_shoot import Control, Problem, free

    x1, x2, u = sp.symbols("x1 x2 u", real=True)
    return Problem(name="manifold_bolza", states=(x1, x2), controls=(Control(u, None, 1.0),),
                   dynamics=(x2, -sp.sin(x1) + u), lagrange=u ** 2 + x1 * x2 ** 2, mayer=x1 ** 2 * x2,
                   final_time=2.0, initial=(0.3, 0.0), final=(free, free),
                   terminal_manifold=(x1 ** 2 + x2 ** 2 - 0.25,))


@pytest.mark.parametrize("case", ["vehicle-nodal", "vehicle-cell", "lunar-nodal", "manifold-nodal", "manifold-cell",
                                  "double_integrator-cell"])
def test_cell_by_cell_derivatives_equal_casadis(case):
    """The Hessian of the Lagrangian and the constraint Jacobian assembled cell by cell
    (`pmp_shoot.direct.kkt`) against casadi's own derivatives of the same NLP expressions, entry
    by entry at a random point with random multipliers: free and fixed t_f, cell and nodal
    controls, constant and state-dependent running costs, a Mayer cost, a terminal manifold, the
    smoothing term."""
    import casadi as ca

    from pmp_shoot.direct.nlp import heun_nlp

    name, controls = case.rsplit("-", 1)
    pr = {"vehicle": lambda: load_problem("underwater_vehicle"), "lunar": lambda: load_problem("lunar_landing"),
          "manifold": _manifold_problem, "double_integrator": lambda: load_problem("double_integrator")}[name]()
    values = pr.parameter_values({"I": 0.12} if name == "vehicle" else None)
    nlp = heun_nlp(heun_functions(pr, values), pr.numeric(values), 7, controls, smoothing=1e-3)
    rng = np.random.default_rng(5)
    nx, ng = nlp.x.size1(), nlp.g.size1()
    assert (nx, ng) == (nlp.layout.nx, nlp.layout.ng)
    xv, lg, lf = rng.normal(size=nx), rng.normal(size=ng), 0.7
    ref_h, ref_j = nlp.casadi_derivatives()
    H = ca.densify(nlp.hessian()(xv, [], lf, lg)).full()
    H_ref = ca.densify(ref_h(xv, [], lf, lg)).full()
    g, J = (ca.densify(v).full() for v in nlp.jacobian()(xv, []))
    g_ref, J_ref = (ca.densify(v).full() for v in ref_j(xv, []))
    assert np.abs(H_ref).max() > 0 and np.abs(J_ref).max() > 0
    assert np.allclose(H, H_ref, rtol=1e-12, atol=1e-12 * np.abs(H_ref).max())
    assert np.allclose(J, J_ref, rtol=1e-12, atol=1e-13)
    assert np.array_equal(g, g_ref)
    if name == "manifold":
        assert nlp.layout.r == 1 and np.abs(J_ref[-1, :]).sum() > 0


def test_starts_stopping_at_t_f_0_are_not_kept():
    """x' = u, min t_f + 1/2 int (x^2 + u^2), x(0) = 0, x(t_f) = 2, t_f free (written here):
    x = sqrt(2) sinh t, lambda = sqrt(2) cosh t (H = 0), sinh t_f = sqrt(2), cost t_f + sinh t_f cosh t_f.
    Some generic starts stop at "Acceptable" with t_f ~ 0 (a degenerate point of the NLP) or fail
    with t_f < 0; the kept start is the admissible one, and the solve lands on the closed form."""
    import math

    import sympy as sp

    from pmp_shoot import Problem, free, solve

    x, u = sp.symbols("x u", real=True)
    problem = Problem(name="bolza_free_tf_test", states=(x,), controls=(u,), dynamics=(u,),
                      lagrange=1 + (x ** 2 + u ** 2) / 2, final_time=free(guess=1.0), initial=(0.0,), final=(2.0,))
    tf = math.asinh(math.sqrt(2.0))
    tr = T.solve(problem, grid=100, grids=[100])
    starts = [h for h in tr.history if "start" in h]          # every start reported
    assert len(starts) == T.DEFAULTS["starts"] and tr.feasible and tr.tf > T.TF_MIN
    assert tr.tf == pytest.approx(tf, rel=1e-2)
    ext = solve(problem, None)
    assert ext.converged, ext.reason
    assert ext.tf == pytest.approx(tf, rel=1e-9)
    assert ext.cost == pytest.approx(tf + math.sqrt(2.0) * math.sqrt(3.0), rel=1e-9)
    assert ext.costate0[0] == pytest.approx(math.sqrt(2.0), rel=1e-9)
