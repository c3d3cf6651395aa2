"""Bang-singular shooting with a prescribed arc sequence (pmp_shoot.bangsingular)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from pmp_shoot.bangsingular import (
    BangSingularShooting,
    StructureError,
    parse_structure,
    solve_structure,
)
from pmp_shoot.models import get_model


def reference_times(a=0.5, b=1.0, L=3.0, e0=0.5, ef=0.5):
    """Independent of pmp_shoot (states only, scipy): the entry time (u = -b from (0, e0) until
    e = x2 - a sin x1 = 0), the exit time (backwards from the final state with u = +b until
    e = 0) and t_f; on the arc e = 0, x1' = 1."""
    def fwd(_t, x, u):
        return [1 - (x[1] - a * np.sin(x[0])) ** 2, u]

    def bwd(_t, x, u):
        return [-(1 - (x[1] - a * np.sin(x[0])) ** 2), -u]

    def on_curve(_t, x, _u):
        return x[1] - a * np.sin(x[0])

    on_curve.terminal = True
    kw = {"events": on_curve, "rtol": 1e-13, "atol": 1e-13, "method": "DOP853"}
    s1 = solve_ivp(fwd, (0, 10), [0.0, e0], args=(-b,), **kw)
    s3 = solve_ivp(bwd, (0, 10), [L, a * np.sin(L) + ef], args=(b,), **kw)
    t1, x_in = s1.t_events[0][0], s1.y_events[0][0][0]
    d3, x_out = s3.t_events[0][0], s3.y_events[0][0][0]
    t2 = t1 + (x_out - x_in)
    return np.array([t1, t2, t2 + d3])


@pytest.fixture(scope="module")
def tracking():
    return get_model("singular_tracking")


@pytest.fixture(scope="module")
def order1(tracking):
    sh = BangSingularShooting(tracking, ["bang-", "singular", "bang+"])
    z0 = sh.guess_by_integration([1.0, -0.15], [0.3, 2.6, 3.0])
    return sh, solve_structure(sh, z0)


def test_order1_counts_square(order1):
    sh, res = order1
    c = sh.counts
    assert c["equations"] == c["unknowns"] == 13      # 2 + 3 times + 2 nodes x 4
    assert c["junction_equations"] == 2                 # phi = phi' = 0 at the entry (q = 1)
    assert res.method.startswith("newton")
    assert res.rank == res.unknowns


def test_order1_converges_exactly_to_the_reference(order1):
    sh, res = order1
    assert res.converged, res.reason
    assert res.residual_norm < 1e-10
    ref = reference_times()
    assert np.max(np.abs(np.array(res.times) - ref)) < 1e-9
    assert abs(res.tf - ref[2]) < 1e-9
    ch = res.checks
    assert ch["hamiltonian_drift"] < 1e-9 and ch["terminal_error"] < 1e-9
    # maximum condition on the bang arcs (phi = lambda2 < 0 on u = -b, > 0 on u = +b)
    assert ch["maximum_condition_min_margin"] > -1e-9
    # lambda1 = 1 on the singular arc (H = lambda1 (1 - e^2) = 1 with e = 0)
    _, _, ys = sh.unpack(res.z)
    assert abs(ys[1][2] - 1.0) < 1e-9


def test_order1_singular_control_keeps_phi_zero(order1, tracking):
    sh, res = order1
    arc = res.checks["arcs"][1]
    assert arc["kind"] == "singular" and arc["order"] == 1
    assert arc["max_abs_junction"] < 1e-9                # phi and phi' stay 0 along the arc
    assert arc["glc_strict"] and arc["glc_range"][1] < 0  # -2 lambda1 = -2
    assert arc["within_bounds"]
    # u_sing = a cos x1 on the arc (e = 0), sampled independently of the checks
    _, times, ys = sh.unpack(res.z)
    r = sh._integrate(1, ys[1], times[1] - times[0], t_eval=np.linspace(0, times[1] - times[0], 7))
    for y in r.y_eval:
        u = sh.controls_at(1, y)
        assert abs(u[0] - 0.5 * np.cos(y[0])) < 1e-8
        assert abs(y[1] - 0.5 * np.sin(y[0])) < 1e-9


def test_order1_jacobian_is_exact(tracking):
    sh = BangSingularShooting(tracking, [{"u": "bang-"}, {"u": "singular", "nodes": 2}, "u=bang+"])
    z = sh.guess_by_integration([1.05, -0.17], [0.33, 2.7, 3.05])
    r, J = sh(z, jacobian=True)
    h = 1e-6
    for c in range(len(z)):
        zp, zm = z.copy(), z.copy()
        zp[c] += h
        zm[c] -= h
        fd = (sh(zp) - sh(zm)) / (2 * h)
        assert np.max(np.abs(fd - J[:, c])) < 1e-6 * max(1.0, np.max(np.abs(J[:, c])))


def test_bounds_violation_is_reported(tracking):
    """b = 0.4 < max a cos x1 on the arc: the equations still have a solution, and the check
    reports where u_sing leaves [-b, b]."""
    sh = BangSingularShooting(tracking, ["-", "s", "+"], {"b": 0.4})
    ref = reference_times(b=0.4)
    z0 = sh.guess_by_integration([1.0, -0.2], ref * 1.02)
    res = solve_structure(sh, z0)
    assert res.converged, res.reason
    assert np.max(np.abs(np.array(res.times) - ref)) < 1e-9
    assert not res.checks["bounds_ok"]
    v = res.checks["bounds_violations"][0]
    assert v["arc"] == 2 and v["u_sing"] > 0.4 and v["excess"] > 0.01


def test_structure_errors(tracking, vehicle):
    with pytest.raises(StructureError):
        parse_structure(tracking, ["-", "-"])
    with pytest.raises(StructureError):
        parse_structure(tracking, ["s", "f"])          # free right after a singular arc
    with pytest.raises(StructureError):
        parse_structure(vehicle, ["ssf"])               # two singular controls on one arc
    with pytest.raises(StructureError):
        parse_structure(tracking, ["bang"])


def test_vehicle_five_arcs_over_determined(vehicle):
    """The five-arc structure of the regularized eps = 1e-5 extremal (shipped start): 4 junction
    equations at each entry, one unknown time per arc -> more equations than unknowns, full
    column rank, and the least-squares residual does not go to zero (coarse: few evaluations)."""
    from pmp_shoot.guess import shipped

    start = json.loads(shipped("underwater_I012_bangsingular_start.json").read_text())
    sh = BangSingularShooting(vehicle, start["structure"], start["parameters"])
    z0 = sh.vector(start["costate0"], start["times"], start["node_values"])
    c = sh.counts
    entries = sum(1 for k in range(1, sh.K) if sh.arcs[k].singular is not None
                  and sh.arcs[k - 1].singular is None)
    assert entries == 5
    assert c["junction_equations"] >= 4 * entries
    assert c["excess"] == c["equations"] - c["unknowns"] > 0
    res = solve_structure(sh, z0, max_nfev=12, samples=11)
    assert not res.converged
    assert res.equations > res.unknowns and res.rank == res.unknowns
    assert res.residual_norm > 1e-3                      # the floor: far above integration noise
    assert res.residual_norm < np.linalg.norm(sh(z0))    # but the least squares did decrease |S|
    assert abs(res.tf - 9.2545950935) < 1e-2
    sing = [a for a in res.to_dict(sh)["arcs"] if a["kind"] == "singular"]
    assert all(a["order"] == 2 and a["control"] == "u3" for a in sing)
