"""The underwater vehicle's second-order test, multipliers and sensitivities (the paper's Section IV).

Independent references: the paper's SSC statement (10x10 Hessian, 6x10 Jacobian, a 4x4 projected
Hessian, positive definite, smallest eigenvalue 0.065); a plain scipy computation of the
projected Hessian from the paper's state equations typed in here (solve_ivp with the
variational equations for S = dw(t_f)/dxi, the Hessian by central differences of S^T nu);
lambda(t_f) from event-driven multiple shooting; dt_f/dI from re-solves by event-driven
shooting; the costates from the arc problem's multipliers.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg
from scipy.integrate import solve_ivp

from pmp_shoot.analysis import (
    ArcProblem,
    kkt_sensitivities,
    second_order_test,
    split_switch_test,
    strict_bang_bang,
    structure_of,
)
from pmp_shoot.analysis.sensitivity import finite_difference_check
from pmp_shoot.analysis.ssc import durations_to_times, simultaneous_switches
from pmp_shoot.analysis.verify import _boundary_times
from pmp_shoot.flow import HamiltonianFlow
from pmp_shoot.models import underwater_vehicle
from pmp_shoot.shooting.formulations import MultipleShooting
from pmp_shoot.shooting.solve import refine_structure, shoot
from pmp_shoot.solution.extremal import Extremal

PAPER_COSTATE0 = [2.293213, -0.000011, 0.052879, 10.51066, 2.243136, -0.229126]
PAPER_XI = np.array([0.71011826, 0.31894166, 2.34499990, 0.37987736, 1.06396020,
                     1.06638530, 0.37894378, 2.34425230, 0.31793702, 0.71080287])
TF_I2 = 9.6362182028          # published (README, Table 1 converged)
M1, M3 = 13.2, 25.6
DATA = Path(__file__).resolve().parents[1] / "data"


@pytest.fixture(scope="module")
def vflow():
    return HamiltonianFlow(underwater_vehicle.PROBLEM)


@pytest.fixture(scope="module")
def extremal_I2(vflow):
    ext = shoot(vflow, PAPER_COSTATE0, float(PAPER_XI.sum()))
    assert ext.converged, ext.reason
    return ext


@pytest.fixture(scope="module")
def structure(vflow, extremal_I2):
    return structure_of(extremal_I2, vflow)


@pytest.fixture(scope="module")
def problem(vflow, structure):
    return ArcProblem(vflow, structure[0], sensitivity=("I", "b3", "xf"))


@pytest.fixture(scope="module")
def kkt(problem):
    sol = problem.solve(PAPER_XI)   # from the paper's (unconverged) Table 1
    assert sol.converged, sol.reason
    return sol


# -- an independent projected Hessian: the paper's state equations typed in, plain scipy ----------

def _field(w, u, I, b3):
    x, z, th, v1, v3, om = w
    c, s = math.cos(th), math.sin(th)
    a = (M3 - M1) / I
    f = np.array([c * v1 + s * v3, c * v3 - s * v1, om, -v3 * om * M3 / M1 + u[0] / M1,
                  v1 * om * M1 / M3 + u[1] / M3, a * v1 * v3 + b3 * u[2] / I])
    A = np.zeros((6, 6))
    A[0, 2:5] = [-s * v1 + c * v3, c, s]
    A[1, 2:5] = [-s * v3 - c * v1, -s, c]
    A[2, 5] = 1.0
    A[3, 4:] = [-om * M3 / M1, -v3 * M3 / M1]
    A[4, 3] = om * M1 / M3
    A[4, 5] = v1 * M1 / M3
    A[5, 3:5] = [a * v3, a * v1]
    return f, A


def scipy_terminal_jacobian(signs, xi, I=2.0, b3=1.0):
    """(w(t_f), S = dw(t_f)/dxi) by solve_ivp arc by arc: S' = A S, S[:, k] += F_k at the end of arc k."""
    N = len(xi)
    w = np.array([0.0, 1.0, 0.0, 0.0, 0.0, 0.0])
    S = np.zeros((6, N))
    for k in range(N):
        u = signs[k]

        def rhs(t, y, u=u):
            f, A = _field(y[:6], u, I, b3)
            return np.concatenate([f, (A @ y[6:].reshape(6, N)).ravel()])
        if xi[k] > 0:
            sol = solve_ivp(rhs, (0.0, xi[k]), np.concatenate([w, S.ravel()]), method="DOP853", rtol=1e-12,
                            atol=1e-12)
            w, S = sol.y[:6, -1], sol.y[6:, -1].reshape(6, N).copy()
        S[:, k] += _field(w, u, I, b3)[0]
    return w, S


def scipy_projected_eigenvalues(signs, xi, I=2.0, b3=1.0, h=1e-5):
    """Eigenvalues of Z^T L'' Z in durations and switching times, L = sum xi + nu.(w(t_f) - w_f),
    nu the least-squares solution of 1 + S^T nu = 0, L'' by central differences of S^T nu."""
    N = len(xi)
    _, S = scipy_terminal_jacobian(signs, xi, I, b3)
    nu = np.linalg.lstsq(S.T, -np.ones(N), rcond=None)[0]
    H = np.empty((N, N))
    for j in range(N):
        e = np.zeros(N)
        e[j] = h
        H[:, j] = (scipy_terminal_jacobian(signs, xi + e, I, b3)[1].T @ nu
                   - scipy_terminal_jacobian(signs, xi - e, I, b3)[1].T @ nu) / (2 * h)
    H = 0.5 * (H + H.T)
    D = durations_to_times(N)
    out = []
    for Hv, Jv in ((H, S), (D.T @ H @ D, S @ D)):
        Z = scipy.linalg.null_space(Jv)
        out.append(np.linalg.eigvalsh(Z.T @ Hv @ Z))
    return out[0], out[1], nu


# -- structure and derivatives --------------------------------------------------------------------

def test_structure_of_the_I2_extremal(structure):
    signs, xi = structure
    assert signs.shape == (10, 3)
    # the double switch: u1 and u3 change together at the 5th boundary, nowhere else two at once
    changes = [int(np.count_nonzero(signs[k] != signs[k + 1])) for k in range(9)]
    assert changes == [1, 1, 1, 1, 2, 1, 1, 1, 1]


def test_vehicle_derivatives_against_central_differences(problem, structure):
    """T (durations and parameters) against central differences of the exact S, and S of w."""
    xi = structure[1]
    ev = problem.evaluate(xi, order=2, with_parameters=True)
    N = problem.N
    h = 1e-6
    for k in (0, 4, 9):
        e = np.zeros(N)
        e[k] = h
        a, b = problem.evaluate(xi + e, 1, True), problem.evaluate(xi - e, 1, True)
        assert np.max(np.abs((a.w_end - b.w_end) / (2 * h) - ev.S[:, k])) < 1e-7
        assert np.max(np.abs((a.S - b.S) / (2 * h) - ev.T[:, :, k])) < 1e-6 * max(1, np.abs(ev.T).max())
    for j, name in enumerate(problem.sensitivity):
        q = problem.values[name]
        a = problem.with_parameters({name: q + h}).evaluate(xi, 1, True)
        b = problem.with_parameters({name: q - h}).evaluate(xi, 1, True)
        assert np.max(np.abs((a.w_end - b.w_end) / (2 * h) - ev.S[:, N + j])) < 1e-6
        assert np.max(np.abs((a.S[:, :N] - b.S[:, :N]) / (2 * h) - ev.T[:, :N, N + j])) < 1e-5
    assert np.max(np.abs(ev.T - ev.T.transpose(0, 2, 1))) < 1e-9


# -- the KKT point against shooting ----------------------------------------------------------------

def test_kkt_point_agrees_with_event_driven_shooting(kkt, extremal_I2, vflow):
    # the KKT residual sits at the integration's noise floor (DOP853 at rtol = atol = 1e-12 over
    # ~10 time units with costates of order 10: a few 1e-12); 1e-10 is that floor with a margin,
    # and the agreement with shooting below (1e-9) is the real check
    assert kkt.kkt_residual <= 1e-10
    assert abs(kkt.tf - TF_I2) < 1e-9
    t_shoot = np.array(extremal_I2.all_switching_times())
    assert np.max(np.abs(kkt.switching_times - t_shoot)) < 1e-9
    assert abs(kkt.tf - extremal_I2.tf) < 1e-9
    # symmetry about t_f/2 (a check, not an assumption)
    assert np.max(np.abs(kkt.xi - kkt.xi[::-1])) < 1e-9
    # multipliers: lambda(t_f) = -nu, lambda(t_f) from the last multiple-shooting node
    assert extremal_I2.nodes > 1
    fr = extremal_I2.extra["node_fractions"]
    r = vflow(np.array(extremal_I2.extra["node_values"][-1]), fr[-2] * extremal_I2.tf, extremal_I2.tf)
    assert np.max(np.abs(r.y[6:] + kkt.nu)) < 1e-9
    assert np.max(np.abs(r.y[6:] - kkt.costate_tf)) < 1e-9


def test_switching_time_shooting_from_the_paper_guess(vflow, structure, kkt, extremal_I2):
    signs, _ = structure
    t = np.cumsum(PAPER_XI)
    arcs = [{"t0": float(a), "t1": float(b), "u": list(s)} for a, b, s in zip(np.r_[0, t[:-1]], t, signs)]
    ext, rep = refine_structure(vflow, PAPER_COSTATE0, float(PAPER_XI.sum()), arcs)
    assert rep.converged, rep.reason
    assert rep.iterations <= 6
    assert abs(ext.tf - kkt.tf) < 1e-10
    times = [u["t"] for u in ext.extra["switching_time_unknowns"]]
    assert np.max(np.abs(_boundary_times(signs, times) - kkt.switching_times)) < 1e-9
    # the double switch: the two event times (u1, u3) converge to the same instant
    assert len(times) == 10 and abs(times[4] - times[5]) < 1e-10
    assert np.max(np.abs(np.array(ext.costate0) - np.array(extremal_I2.costate0))) < 1e-9
    assert ext.converged and ext.hamiltonian_drift < 1e-9
    # better conditioned than simple shooting at the same solution
    sh = MultipleShooting(vflow)
    _, J = sh(sh.vector(np.r_[vflow.x0, ext.costate0], ext.tf), jacobian=True)
    assert rep.condition_number * 100 < np.linalg.cond(J)


# -- SSC ------------------------------------------------------------------------------------------

def test_ssc_hold_at_I2_against_the_paper_and_scipy(kkt, problem):
    """The paper: Hessian 10x10, Jacobian 6x10, projected Hessian 4x4 positive definite with
    smallest eigenvalue 0.065 (matched to 2.2 % by the smallest in switching times; the basis
    and variables change the eigenvalues, not their signs).  The eigenvalues against the plain
    scipy computation in both parametrizations."""
    rep = second_order_test(kkt)
    assert rep.hessian_shape == (10, 10) and rep.jacobian_shape == (6, 10) and rep.jacobian_rank == 6
    assert rep.kernel_dimension == 4
    assert rep.positive_definite and rep.converged
    assert abs(rep.eigenvalues_switching_times[0] - 0.065) / 0.065 < 0.03
    assert min(rep.hessian_eigenvalues) < 0          # the full Hessian is indefinite: the constraints matter
    ed, et, nu = scipy_projected_eigenvalues(problem.signs, kkt.xi)
    assert np.max(np.abs(nu - kkt.nu)) < 1e-8
    assert np.allclose(ed, rep.eigenvalues_durations, atol=1e-5)
    assert np.allclose(et, rep.eigenvalues_switching_times, atol=1e-5)


def test_simultaneous_switch_flagged_and_split(kkt, problem):
    sim = simultaneous_switches(problem.signs, kkt.xi, ("u1", "u2", "u3"))
    assert len(sim) == 1 and sim[0]["controls"] == ["u1", "u3"]
    assert abs(sim[0]["t"] - kkt.tf / 2) < 1e-9
    split = split_switch_test(problem, kkt)
    assert len(split) == 2
    for s in split:
        assert abs(s["gradient_of_inserted_arc"]) < 1e-9
        assert len(s["eigenvalues_durations"]) == 5
        assert s["positive_definite"]


def test_strict_bang_bang_at_I2(vflow, kkt, problem, extremal_I2):
    sb = strict_bang_bang(vflow, np.array(extremal_I2.costate0), problem.signs, kkt.xi)
    assert sb["holds"]
    assert len(sb["switches"]) == 10
    assert all(abs(s["phi"]) < 1e-8 and s["D_H"] > 1e-3 for s in sb["switches"])


def test_strict_bang_bang_fails_for_a_wrong_structure(vflow, kkt, problem, extremal_I2):
    """The I = 2 costates with u2 flipped on arc 3: phi_2 has the wrong sign there."""
    signs = problem.signs.copy()
    signs[2, 1] = -signs[2, 1]
    sb = strict_bang_bang(vflow, np.array(extremal_I2.costate0), signs, kkt.xi)
    assert not sb["holds"]
    assert sb["controls"]["u2"]["wrong_sign_samples"] > 0


# -- sensitivities ---------------------------------------------------------------------------------

def test_sensitivities_against_resolves(vflow, problem, kkt):
    sens = kkt_sensitivities(problem, kkt)
    assert np.allclose(sens.dtf, sens.envelope, atol=1e-9)   # dt_f/dq = dL/dq
    assert sens.dtf[2] == pytest.approx(kkt.costate_tf[0], abs=1e-9)   # dt_f/dxf = lambda_1 (envelope)
    fd = finite_difference_check(problem, kkt, sens)
    for name in ("I", "b3", "xf"):
        assert fd[name]["max_abs_error_dt"] < 1e-6, (name, fd[name])
    # dt_f/dI against event-driven shooting re-solves (independent of the arc machinery)
    h = 1e-4
    tfs = []
    for sgn in (1, -1):
        ext = shoot(vflow.with_parameters({"I": 2.0 + sgn * h}), PAPER_COSTATE0, 9.63621866)
        assert ext.converged
        tfs.append(ext.tf)
    assert abs((tfs[0] - tfs[1]) / (2 * h) - sens.dtf[0]) < 1e-6


# -- the command -------------------------------------------------------------------------------------

def _verify(*args):
    return subprocess.run([sys.executable, "-m", "pmp_shoot.cli", "verify", *args], capture_output=True, text=True,
                          timeout=900)


def test_verify_command_json(tmp_path, extremal_I2):
    src = tmp_path / "ext.json"
    extremal_I2.to_json(src)
    out = tmp_path / "verify.json"
    r = _verify("--extremal", str(src), "--json", str(out), "--no-fd", "--quiet")
    assert r.returncode == 0, r.stderr
    d = json.loads(out.read_text())
    assert d["schema"] == "pmp_shoot.verify/1" and d["ok"] is True
    assert d["ssc"]["positive_definite"] is True
    assert len(d["ssc"]["eigenvalues_durations"]) == 4
    assert len(d["ssc"]["eigenvalues_switching_times"]) == 4
    assert d["strict_bang_bang"]["holds"] is True
    assert set(d["sensitivities"]) >= {"I", "b3", "xf"}
    assert len(d["sensitivities"]["I"]["dt"]) == 9
    assert d["agreement"]["switching_times_vs_event_shooting"] < 1e-9
    assert d["agreement"]["multipliers_lambda_tf_plus_nu"] < 1e-9
    assert d["simultaneous_switches"][0]["controls"] == ["u1", "u3"]
    assert abs(d["arc_optimization"]["tf"] - TF_I2) < 1e-9
    for key in ("structure", "event_shooting", "switching_time_shooting", "arc_optimization", "agreement",
                "ssc", "strict_bang_bang", "simultaneous_switches", "sensitivities", "summary", "model",
                "parameters", "source"):
        assert key in d


def test_verify_command_bad_input(tmp_path):
    r = _verify("--extremal", str(tmp_path / "missing.json"))
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "Traceback" not in r.stderr
    bad = tmp_path / "singular.json"
    bad.write_text(json.dumps({"costate0": [1, 0, 0, 1, 1, 1], "tf": 1.0,
                               "arcs": [{"t0": 0, "t1": 1, "u": [1, 0.3, 1]}]}))
    r = _verify("--extremal", str(bad))
    assert r.returncode == 2 and "not bang" in r.stderr and "Traceback" not in r.stderr
    r = _verify("--sensitivity", "nope", "--quiet")
    assert r.returncode == 2 and "unknown parameter" in r.stderr


def test_verify_the_16_arc_extremal(vflow, tmp_path):
    """data/underwater_I2_best.json (t_f = 9.6275238968, faster than Table 1): SSC hold with a
    10x10 projected Hessian, smallest eigenvalue 8.6e-4 in durations -- against the plain scipy
    computation."""
    out = tmp_path / "best.json"
    r = _verify("--extremal", str(DATA / "underwater_I2_best.json"), "--json", str(out), "--no-fd", "--quiet")
    assert r.returncode == 0, r.stderr
    d = json.loads(out.read_text())
    assert abs(d["arc_optimization"]["tf"] - 9.6275238968) < 1e-9
    s = d["ssc"]
    assert s["kernel_dimension"] == 10 and s["positive_definite"] is True
    assert all(sp["positive_definite"] for sp in s["split_switches"])
    assert d["strict_bang_bang"]["holds"] is True
    ed, et, _ = scipy_projected_eigenvalues(np.array(d["structure"]["signs"], float),
                                            np.array(d["arc_optimization"]["xi"]))
    assert np.allclose(ed, s["eigenvalues_durations"], atol=2e-5)
    assert np.allclose(et, s["eigenvalues_switching_times"], atol=2e-5)
    assert f"{s['eigenvalues_durations'][0]:.1e}" == "8.6e-04"


def test_verify_the_I012_u3_bound_008_extremal(tmp_path):
    """I = 0.12, |u3| <= 0.08, t_f = 9.7413931252: |dw(t_f)/dxi| ~ 2e6, so the raw KKT residual
    stalls near 1e-5 (scaled: 5e-12) and phi integrated from lambda(0) alone drifts by 3e-4; with
    the multiple-shooting restarts the sign test must hold with the margins of an independent
    scipy integration (u2 dips to -1e-4 between its switches at 4.816 and 4.925).  The published
    SSC figures (README): 6x6, smallest eigenvalue 3.7e-3 (durations) / 8.4e-3 (times)."""
    out = tmp_path / "b008.json"
    r = _verify("--extremal", str(DATA / "underwater_I012_b008_best.json"), "--json", str(out), "--no-fd",
                "--quiet", "--sensitivity", "I")
    assert r.returncode == 0, r.stderr
    d = json.loads(out.read_text())
    assert d["arc_optimization"]["converged"] is True
    assert abs(d["arc_optimization"]["tf"] - 9.7413931252) < 1e-9
    assert d["agreement"]["switching_times_vs_event_shooting"] < 1e-8
    assert d["agreement"]["multipliers_lambda_tf_plus_nu"] < 1e-8
    assert d["ssc"]["kernel_dimension"] == 6 and d["ssc"]["positive_definite"] is True
    assert f"{d['ssc']['eigenvalues_durations'][0]:.1e}" == "3.7e-03"
    assert f"{d['ssc']['eigenvalues_switching_times'][0]:.1e}" == "8.4e-03"
    assert all(sp["positive_definite"] for sp in d["ssc"]["split_switches"])
    sb = d["strict_bang_bang"]
    assert sb["holds"] is True and sb["restarts"] == 7
    assert all(c["wrong_sign_samples"] == 0 for c in sb["controls"].values())
    assert 1.5e-3 < sb["controls"]["u2"]["min_interior_ratio"] < 2.2e-3   # scipy: 1.83e-3
    assert 0.015 < sb["controls"]["u3"]["min_interior_ratio"] < 0.022     # scipy: 1.88e-2
    assert max(abs(s["phi"]) for s in sb["switches"]) < 1e-8


def test_strict_bang_bang_from_lambda0_alone_drifts_at_I012(vflow):
    """The artefact the restarts remove: without nodes, the same test drifts at I = 0.12."""
    e = Extremal.from_json(DATA / "underwater_I012_b008_best.json")
    fl = vflow.with_parameters(e.parameters)
    signs, xi = structure_of(e, fl)
    # durations shifted by 2e-10 (the size of the KKT point's difference from event shooting):
    # |dw(t_f)/dxi| ~ 2e6 turns that into a drift of phi along the single sweep
    xi = xi + 2e-10 * np.where(np.arange(len(xi)) % 2 == 0, 1.0, -1.0)
    sb = strict_bang_bang(fl, np.array(e.costate0), signs, xi)
    drift = max(abs(s["phi"]) for s in sb["switches"])
    nodes = [(f * e.tf, v) for f, v in zip(e.extra["node_fractions"][1:-1], e.extra["node_values"])]
    sb2 = strict_bang_bang(fl, np.array(e.costate0), signs, xi, nodes=nodes)
    restarted = max(abs(s["phi"]) for s in sb2["switches"])
    assert sb2["holds"] and restarted < 1e-7
    assert drift > 30 * restarted, (drift, restarted)
