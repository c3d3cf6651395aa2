"""State and mixed path constraints: stated, their order derived, refused where ill-posed, and
checked along the extremal `solve` finds (no boundary arcs are shot yet: a violated constraint is a
reported result, never a "converged").

The reference is Bryson and Ho's constrained double integrator (Applied Optimal Control, 1975,
section 3.11): min 1/2 int_0^1 u^2, x1' = x2, x2' = u, x(0) = (0, 1), x(1) = (0, -1), x1 <= l.
Without the constraint the solution is u = -2, x1 = t - t^2, x2 = 1 - 2t, cost 2, lambda = (0, -2)
(u = lambda2 maximizes H = lambda . f - u^2/2) -- from the equations, not from pmp_shoot: it is the constrained
solution when l >= 1/4 (max x1 = 1/4 at t = 1/2), and violates x1 <= l on
((1 - sqrt(1 - 4l))/2, (1 + sqrt(1 - 4l))/2) when l < 1/4.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import sympy as sp

import pmp_shoot
from pmp_shoot import Control, Problem, Status, free, t
from pmp_shoot.analysis.constraints import VIOLATION_TOL
from pmp_shoot.errors import InputError, ProblemError, StructureError

x1, x2, u, l, m = sp.symbols("x1 x2 u l m", real=True)


def bryson(**kw) -> Problem:
    args = dict(name="bryson_constrained_test", states=[x1, x2], controls=[u], dynamics=[x2, u],
                lagrange=u ** 2 / 2, final_time=1, initial=[0, 1], final=[0, -1], parameters={l: 0.1, m: 10.0},
                state_constraints=[(x1 <= l, "the wall")], mixed_constraints=[u + x2 >= -m])
    args.update(kw)
    return Problem(**args)


def test_orders_and_boundary_controls_are_derived():
    p = bryson()
    (g,), (c,) = p.state_constraints, p.mixed_constraints
    assert (g.kind, g.order, c.kind, c.order) == ("state", 2, "mixed", 0)
    assert [sp.simplify(d - e) for d, e in zip(g.derivatives, (x1 - l, x2, u))] == [0, 0, 0]
    assert g.control_gradient == (1,) and c.control_gradient == (-1,)
    assert "order 2" in g.describe() and "the wall" in g.describe()
    v = Problem(name="velocity_test", states=[x1, x2], controls=[Control(u, -1, 1)], dynamics=[x2, u], lagrange=1,
                final_time=free, initial=[0, 0], final=[2, 0], state_constraints=[x2 <= 0.5])
    assert v.state_constraints[0].order == 1
    # explicit time: the clock joins the states and the order counts its derivative
    tp = bryson(name="bryson_time_test", state_constraints=[x1 <= l + t / 10], mixed_constraints=[])
    assert tp.time_dependent and tp.state_constraints[0].order == 2
    assert sp.simplify(tp.state_constraints[0].derivatives[1] - (x2 - sp.Rational(1, 10))) == 0


def test_constraints_change_the_fingerprint():
    assert bryson().fingerprint() != bryson(state_constraints=[]).fingerprint()


@pytest.mark.parametrize("change, message", [
    ({"state_constraints": [x1 + u <= 1]}, "involves a control: state it in mixed_constraints"),
    ({"mixed_constraints": [x1 <= 1]}, "involves no control: state it in state_constraints"),
    ({"state_constraints": [sp.Eq(x1, 1)]}, "state an inequality"),
    ({"state_constraints": ["y <= 1"]}, "uses y, which is not a state, control, parameter or t"),
    ({"state_constraints": [(x1 <= 1, 3)]}, "is a relation or (relation, message)"),
    ({"mixed_constraints": [x1 * u - x1 * u + x2 <= 0]}, "involves no control"),
    ({"mixed_constraints": [sp.sin(u) ** 2 + sp.cos(u) ** 2 + x2 <= 2]}, "is not regular"),
    ({"states": [x1, x2], "dynamics": [u, 0], "state_constraints": [x2 <= 2]}, "its order cannot be derived"),
])
def test_ill_posed_constraints_are_refused_in_one_line(change, message):
    with pytest.raises(ProblemError) as exc:
        bryson(**change)
    assert message in str(exc.value) and "\n" not in str(exc.value)


def test_a_constraint_violated_at_a_fixed_end_point_is_refused():
    p = bryson(state_constraints=[x2 <= l])          # x2(0) = 1 > l
    with pytest.raises(ProblemError, match="violated at the fixed initial point"):
        p.parameter_values()
    assert p.parameter_values({"l": 1.0})["l"] == 1.0   # satisfied there at l = 1
    q = bryson(state_constraints=[x2 >= -l])         # x2(1) = -1 < -l
    with pytest.raises(ProblemError, match="violated at the fixed final point"):
        q.parameter_values()
    r = bryson(name="bryson_time_end_test", state_constraints=[x2 >= t - 1.5], mixed_constraints=[])
    with pytest.raises(ProblemError, match=r"violated at the fixed final point \(g = 0.5\)"):
        r.parameter_values()                         # t_f = 1: 1 - 1.5 - x2(1) = 0.5; at t = 0: -2.5


def _unconstrained(tt):
    """The solution without path constraints, from the equations: u = -2."""
    return tt - tt ** 2, 1 - 2 * tt


@pytest.fixture(scope="module")
def problem():
    return bryson()


def test_an_inactive_constraint_leaves_the_extremal_converged(problem):
    ext = pmp_shoot.solve(problem, parameters={"l": 0.3})
    assert ext.converged, ext.reason
    assert abs(ext.cost - 2.0) < 1e-8 and np.max(np.abs(np.array(ext.costate0) - [0.0, -2.0])) < 1e-8
    rep = ext.extra["path_constraints"]
    assert rep["satisfied"] and rep["inactive"]
    wall, mixed = rep["constraints"]
    assert abs(wall["max"] - (0.25 - 0.3)) < 1e-8 and abs(wall["t_max"] - 0.5) < 1e-3
    assert abs(mixed["max"] - (-10 + 3)) < 1e-8 and abs(mixed["t_max"] - 1.0) < 1e-9   # -m - (u + x2) at t = 1
    tt = np.linspace(0, 1, 11)
    xs = ext.state(tt)
    assert np.max(np.abs(xs[:, 0] - _unconstrained(tt)[0])) < 1e-8


def test_a_touching_constraint_is_satisfied_but_active(problem):
    ext = pmp_shoot.solve(problem, parameters={"l": 0.25})
    rep = ext.extra["path_constraints"]
    assert ext.converged and rep["satisfied"] and not rep["inactive"]
    assert abs(rep["constraints"][0]["max"]) < VIOLATION_TOL


def test_a_violated_state_constraint_is_a_reported_result(problem):
    """l = 0.2 < 1/4: the unconstrained extremal crosses the wall on ((1 - sqrt(0.2))/2, (1 + sqrt(0.2))/2).
    Shot from a guess by Newton alone, it is reported not converged with the violation; with the
    default strategy the orchestrator then solves from a transcription and finds the touch point
    (cost 2.24, tests/references.py)."""
    guess = {"costate0": [0.0, -2.0]}
    ext = pmp_shoot.solve(problem, guess, parameters={"l": 0.2}, strategy="newton")
    assert not ext.converged and ext.status is Status.CONSTRAINT_VIOLATED
    assert "violates the state constraint x1 <= l" in ext.reason and "solve with no guess" in ext.reason
    (a, b), = ext.extra["path_constraints"]["constraints"][0]["violated_on"]
    exact = ((1 - math.sqrt(0.2)) / 2, (1 + math.sqrt(0.2)) / 2)
    spacing = 1.0 / 4000
    assert abs(a - exact[0]) <= spacing and abs(b - exact[1]) <= spacing
    assert abs(ext.extra["path_constraints"]["constraints"][0]["max"] - 0.05) < 1e-8
    fixed = pmp_shoot.solve(problem, guess, parameters={"l": 0.2})
    assert fixed.converged and abs(fixed.cost - 2.24) < 1e-8, fixed.reason
    assert fixed.extra["first_start"]["reason"].startswith("the extremal without path constraints violates")


def _mixed_reference(m: float) -> tuple[float, float]:
    """(exit time, cost) of the wall problem with u + x2 >= -m active at the end (x1 <= l
    inactive): a free arc u = lambda2 (cubic x1) then the boundary u = -m - x2 (x2 + m decays
    as e^{-t}); fsolve on x(1) = (0, -1) and u continuous at the junction."""
    from scipy.optimize import fsolve

    def F(p):
        l1, l20, t1 = p
        x2 = 1 + l20 * t1 - l1 * t1**2 / 2
        x1 = t1 + l20 * t1**2 / 2 - l1 * t1**3 / 6
        s, a = 1 - t1, x2 + m
        return [x1 - m * s + a * (1 - math.exp(-s)), -m + a * math.exp(-s) + 1, (l20 - l1 * t1) + m + x2]

    l1, l20, t1 = fsolve(F, [-2.0, -2.0, 0.5], xtol=1e-14)
    x2 = 1 + l20 * t1 - l1 * t1**2 / 2
    cost = (l20**3 - (l20 - l1 * t1) ** 3) / (6 * l1) + (x2 + m) ** 2 * (1 - math.exp(-2 * (1 - t1))) / 4
    return float(t1), float(cost)


def test_a_violated_mixed_constraint_is_a_reported_result(problem):
    """u + x2 >= -2.5 with u = -2, x2 = 1 - 2t: violated where t > 3/4 (Newton from a guess); from
    no guess the boundary arc of the mixed constraint, against an fsolve of its two arcs."""
    ext = pmp_shoot.solve(problem, {"costate0": [0.0, -2.0]}, parameters={"l": 0.3, "m": 2.5}, strategy="newton")
    assert not ext.converged and ext.status is Status.CONSTRAINT_VIOLATED
    assert "mixed constraint" in ext.reason
    (a, b), = ext.extra["path_constraints"]["constraints"][1]["violated_on"]
    assert abs(a - 0.75) <= 1.0 / 4000 and b == 1.0
    t1, cost = _mixed_reference(2.5)
    ext = pmp_shoot.solve(problem, parameters={"l": 0.3, "m": 2.5})
    assert ext.converged, ext.reason
    assert abs(ext.cost - cost) < 1e-8
    (entry,) = ext.extra["constrained_arcs"]["junctions"]
    assert entry["kind"] == "entry" and abs(entry["t"] - t1) < 1e-8


def test_commands_that_do_not_take_constraints_yet_refuse_them(problem, tmp_path, capsys):
    model = tmp_path / "bryson_model.py"
    model.write_text("import sympy as sp\nfrom pmp_shoot import Problem\n"
                     "x1, x2, u, l = sp.symbols('x1 x2 u l', real=True)\n"
                     "PROBLEM = Problem(name='bryson_model', states=[x1, x2], controls=[u], dynamics=[x2, u],\n"
                     "    lagrange=u**2/2, final_time=1, initial=[0, 1], final=[0, -1], parameters={l: 0.2},\n"
                     "    state_constraints=[x1 <= l])\n")
    from pmp_shoot.cli import main

    for argv in (["atlas", "--model", str(model), "--grid", "l=0.1:0.3:3", "--out", str(tmp_path / "atlas")],
                 ["continue", "--model", str(model), "--param", "l", "--from", "0.2", "--to", "0.1", "--regularized",
                  "u", "--out", str(tmp_path / "path")]):
        code = main(argv)
        err = capsys.readouterr().err
        assert code == 2 and "does not take state or mixed constraints yet" in err, (argv, err)
    assert not (tmp_path / "atlas").exists() and not (tmp_path / "path").exists()


# ---------------------------------------------------------------------------------------------
# the transcription takes the constraints as they are: against Bryson and Ho's closed forms

def bryson_closed_form(lv: float, tt: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
    """(cost, x1(t), lambda(0)) of the constrained problem, written from the equations.

    l <= 1/6: a boundary arc on [3l, 1 - 3l]; before it x1 = l (1 - (1 - t/(3l))^3) (u linear,
    reaching x1 = l with x1' = x1'' = 0), symmetric after it; cost 4/(9l), lambda(0) =
    (-2/(9l^2), -2/(3l)).  1/6 <= l <= 1/4: a touch point at t = 1/2; on [0, 1/2] the cubic
    x1 = t + a t^2 + b t^3 with x1(1/2) = l, x1'(1/2) = 0 (b = 4 - 16 l, a = -1 - 3b/4), symmetric
    after it; u = 2a + 6bt, cost = 2 * 1/2 int_0^{1/2} u^2, lambda(0) = (-u'(0), u(0)) = (-6b, 2a)."""
    s = np.minimum(tt, 1 - tt)
    if lv <= 1 / 6:
        x1 = np.where(s < 3 * lv, lv * (1 - (1 - s / (3 * lv)) ** 3), lv)
        return 4 / (9 * lv), x1, np.array([-2 / (9 * lv ** 2), -2 / (3 * lv)])
    b = 4 - 16 * lv
    a = -1 - 0.75 * b
    cost = (4 * a ** 2 * 0.5 + 2 * a * 6 * b * 0.5 ** 2 + 12 * b ** 2 * 0.5 ** 3)   # int_0^1/2 (2a + 6bt)^2
    return cost, s + a * s ** 2 + b * s ** 3, np.array([-6 * b, 2 * a])


def test_the_closed_form_is_the_issues_reference():
    assert abs(bryson_closed_form(0.1, np.zeros(1))[0] - 4.4444444444) < 1e-9
    cost, _, lam0 = bryson_closed_form(0.2, np.zeros(1))
    assert abs(cost - 2.24) < 1e-12 and np.allclose(lam0, [-4.8, -3.2], atol=1e-12)


@pytest.mark.parametrize("lv", [0.1, 0.2])
def test_the_transcription_takes_a_state_constraint(problem, lv):
    """Heun on N = 1000 cells: second order, so cost and states to ~1e-5 (measured 2.5e-5 on the
    cost at l = 0.1); lambda(0) from the defect multipliers, which carry the costate jumps."""
    tr = pmp_shoot.transcribe(problem, {"l": lv, "m": 10.0}, grid=1000)
    assert tr.converged, tr.reason
    cost, x1, lam0 = bryson_closed_form(lv, tr.t)
    assert abs(tr.cost - cost) < 1e-4 * cost
    assert np.max(np.abs(tr.states[:, 0] - x1)) < 1e-4
    assert np.max(tr.states[:, 0]) <= lv + 1e-7
    assert np.max(np.abs(tr.costates[0] - lam0)) < 1e-3 * np.max(np.abs(lam0))
    on = tr.t[np.abs(tr.states[:, 0] - lv) < 1e-6]
    arc = (3 * lv, 1 - 3 * lv) if lv <= 1 / 6 else (0.5, 0.5)
    assert abs(on.min() - arc[0]) < 0.01 and abs(on.max() - arc[1]) < 0.01


def test_the_transcription_takes_a_first_order_state_constraint_with_bang_arcs():
    """x2 <= 1/2, |u| <= 1, (0, 0) -> (2, 0) in minimum time: accelerate to 1/2 (t = 1/2), cruise
    for 3 (x1 from 1/8 to 15/8), brake: t_f = 4.5."""
    v = Problem(name="velocity_limited_test", states=[x1, x2], controls=[Control(u, -1, 1)], dynamics=[x2, u],
                lagrange=1, final_time=free, initial=[0, 0], final=[2, 0], state_constraints=[x2 <= 0.5])
    tr = pmp_shoot.transcribe(v, grid=1000)
    assert tr.converged, tr.reason
    assert abs(tr.tf - 4.5) < 1e-4 and np.max(tr.states[:, 1]) <= 0.5 + 1e-7
    cruise = tr.t[np.abs(tr.states[:, 1] - 0.5) < 1e-6]
    assert abs(cruise.min() - 0.5) < 0.01 and abs(cruise.max() - 4.0) < 0.01


def test_the_transcription_takes_a_mixed_constraint(problem):
    """u + x2 >= -2.5 cuts the unconstrained u = -2 near t = 1: the answer is feasible at every
    control point and costs more than the unconstrained 2."""
    tr = pmp_shoot.transcribe(problem, {"l": 0.3, "m": 2.5}, grid=500)
    assert tr.converged, tr.reason
    c = -2.5 - (tr.controls[:, 0] + tr.states[:len(tr.controls), 1])
    assert np.max(c) <= 1e-7 and tr.cost > 2.0 + 1e-3


def test_solve_names_the_transcriptions_answer_when_it_cannot_shoot_it(problem, monkeypatch):
    """Where the constrained-arc shooting cannot be set up (here made to fail), the unconstrained
    extremal the other routes find is reported not converged, naming the transcription's answer."""
    import pmp_shoot.direct.warmstart as ws

    def broken(*a, **k):
        raise StructureError("constrained-arc shooting disabled for this test")

    monkeypatch.setattr(ws, "shoot_constrained", broken)
    ext = pmp_shoot.solve(problem, parameters={"l": 0.1})
    assert not ext.converged
    rec = ext.extra["path_constraints"]["transcription"]
    assert abs(rec["cost"] - 4 / 0.9) < 1e-3 and "the transcription with the path constraints" in ext.reason
    (arc,) = rec["structure"][0]["arcs"]
    assert arc["type"] == "boundary" and abs(arc["t_entry"] - 0.3) < 0.01 and "boundary arc [0.3" in ext.reason


# ---------------------------------------------------------------------------------------------
# verify: what carries over from the test without the constraints

@pytest.mark.parametrize("lv, inactive", [(0.3, True), (0.25, False)])
def test_verify_a_minimum_that_satisfies_its_constraints(problem, lv, inactive):
    """l = 0.3: inactive, the LQ problem without the wall has no conjugate point (a local minimum
    by the Jacobi test), and is one with the wall too.  l = 0.25: the wall is touched at t = 1/2
    with a zero jump; the transcription sees the contact and the extremal is shot as a touch point
    (a convex problem, every sign checked: Mangasarian's global minimum)."""
    ext = pmp_shoot.solve(problem, parameters={"l": lv})
    rep = pmp_shoot.verify(ext)
    assert rep.ok, rep.summary
    assert rep.path_constraints["satisfied"] and rep.path_constraints["inactive"] is inactive
    assert ("inactive along the extremal" if inactive else "global minimum") in rep.summary


def test_verify_a_violated_constraint_applies_no_test(problem):
    ext = pmp_shoot.solve(problem, {"costate0": [0.0, -2.0]}, parameters={"l": 0.2}, strategy="newton")
    rep = pmp_shoot.verify(ext)
    assert not rep.ok and rep.test.startswith("none") and "violates the state constraint" in rep.summary
    assert rep.conjugate_points is None and rep.ssc is None


def test_a_negative_verdict_with_a_touching_constraint_is_undecided():
    from pmp_shoot.analysis.verify import VerifyReport, with_path_constraints

    failed = VerifyReport(converged=True, reason="", ok=False,
                          summary="verify: not a local minimum (conjugate time 1.2)", model="m", parameters={},
                          test="conjugate points (Jacobi fields)")
    touching = {"satisfied": True, "inactive": False, "constraints": [{"text": "x1 <= l", "max": 0.0, "t_max": 0.5}]}
    rep = with_path_constraints(failed, touching)
    assert not rep.ok and rep.summary.startswith("verify: undecided: a path constraint touches its boundary")
    inactive = {"satisfied": True, "inactive": True, "constraints": [{"text": "x1 <= l", "max": -0.1, "t_max": 0.5}]}
    rep = with_path_constraints(VerifyReport(converged=True, reason="", ok=False, summary="verify: not a local minimum",
                                             model="m", parameters={}, test="t"), inactive)
    assert rep.summary.startswith("verify: not a local minimum") and not rep.ok


def test_verify_command_on_a_constrained_model(tmp_path, capsys):
    from pmp_shoot.cli import main

    model = tmp_path / "wall.py"
    model.write_text("import sympy as sp\nfrom pmp_shoot import Problem\n"
                     "x1, x2, u = sp.symbols('x1 x2 u', real=True)\n"
                     "PROBLEM = Problem(name='bryson_constrained_test', states=[x1, x2], controls=[u],\n"
                     "    dynamics=[x2, u],\n"
                     "    lagrange=u**2/2, final_time=1, initial=[0, 1], final=[0, -1],\n"
                     "    state_constraints=[x1 <= 0.3])\n")
    out, rep = tmp_path / "e.json", tmp_path / "v.json"
    assert main(["solve", "--model", str(model), "--json", str(out), "--quiet"]) == 0
    code = main(["verify", "--model", str(model), "--extremal", str(out), "--json", str(rep)])
    text = capsys.readouterr().out
    assert code == 0 and "path constraints inactive along the extremal" in text, text


# ---------------------------------------------------------------------------------------------
# boundary arcs, touch points and multipliers read off the transcription (direct adjoining)

def test_boundary_arc_and_its_junction_jumps(problem):
    """l = 0.1: the arc [3l, 1 - 3l]; lambda1 = -2/(9l^2) before it, 0 on it, +2/(9l^2) after:
    jumps eta = 2/(9l^2) = 22.22 at entry and exit, mu = 0 between (measured at N = 1000: the
    junctions at the grid points 0.3 and 0.7, the jumps 0.4 % low, the rest of their mass a
    few cells away, in the mean of mu)."""
    from pmp_shoot.direct.junctions import constrained_structure

    tr = pmp_shoot.transcribe(problem, {"l": 0.1, "m": 10.0}, grid=1000)
    wall, mixed = constrained_structure(tr)
    assert wall.signs_ok and mixed.arcs == []
    (arc,) = wall.arcs
    h, eta = 1e-3, 2 / (9 * 0.1 ** 2)
    assert arc.kind == "boundary" and abs(arc.t0 - 0.3) <= 2 * h and abs(arc.t1 - 0.7) <= 2 * h
    assert abs(arc.entry_jump - eta) < 0.01 * eta and abs(arc.exit_jump - eta) < 0.01 * eta
    assert abs(arc.mu_mean) < 0.02 * eta
    from pmp_shoot.direct.detection import detect_structure

    st = detect_structure(tr)          # the one structure type carries them
    assert [c.to_dict() for c in st.constraints] == [wall.to_dict(), mixed.to_dict()]
    assert "state constraint x1 <= l (order 2): boundary arc [0.3, 0.7]" in st.table()


def test_touch_point_and_its_jump(problem):
    """l = 0.2: lambda1 jumps from -6b to +6b (b = 4 - 16 l): eta = 12 b = 9.6 at t = 1/2."""
    from pmp_shoot.direct.junctions import constrained_structure

    tr = pmp_shoot.transcribe(problem, {"l": 0.2, "m": 10.0}, grid=1000)
    (arc,) = constrained_structure(tr)[0].arcs
    assert arc.kind == "touch" and abs(arc.t0 - 0.5) <= 1e-3 and abs(arc.entry_jump - 9.6) < 1e-3 * 9.6
    assert arc.to_dict() == {"type": "touch", "t": arc.t0, "jump": arc.entry_jump}


def test_first_order_boundary_arc_multiplier():
    """x2 <= 1/2 in minimum time: on the arc lambda2 = 0, H = 0 gives lambda1 = 2 and lambda2' =
    -lambda1 + mu = 0 gives mu = 2; no jumps at first-order junctions entered with a bounded
    control (the windows' sums hold the density's share, 11 h mu = 0.05 at N = 1000)."""
    from pmp_shoot.direct.junctions import constrained_structure

    v = Problem(name="velocity_limited_test", states=[x1, x2], controls=[Control(u, -1, 1)], dynamics=[x2, u],
                lagrange=1, final_time=free, initial=[0, 0], final=[2, 0], state_constraints=[x2 <= 0.5])
    tr = pmp_shoot.transcribe(v, grid=1000)
    (c,) = constrained_structure(tr)
    (arc,) = c.arcs
    h = tr.tf / tr.grid
    assert c.signs_ok and c.order == 1
    assert abs(arc.t0 - 0.5) <= 2 * h and abs(arc.t1 - 4.0) <= 2 * h
    assert abs(arc.mu_mean - 2.0) < 0.01 and max(arc.entry_jump, arc.exit_jump) < 0.1
    assert c.describe().startswith("state constraint x2 <= 0.5 (order 1): boundary arc [")


def test_mixed_constraint_arc_reaches_the_end(problem):
    from pmp_shoot.direct.junctions import constrained_structure

    tr = pmp_shoot.transcribe(problem, {"l": 0.3, "m": 2.5}, grid=500)
    wall, mixed = constrained_structure(tr)
    assert wall.arcs == [] and mixed.signs_ok
    (arc,) = mixed.arcs
    assert arc.kind == "boundary" and abs(arc.t1 - 1.0) <= 2e-3 and arc.mu_mean > 0 and arc.entry_jump is None
    assert tr.summary()["path_constraints"] == [wall.to_dict(), mixed.to_dict()]


def test_an_ill_posed_constraint_in_a_model_file_is_exit_2(tmp_path, capsys):
    from pmp_shoot.cli import main

    model = tmp_path / "bad.py"
    model.write_text("import sympy as sp\nfrom pmp_shoot import Problem\n"
                     "x1, x2, u = sp.symbols('x1 x2 u', real=True)\n"
                     "PROBLEM = Problem(name='bad', states=[x1, x2], controls=[u], dynamics=[x2, u],\n"
                     "    lagrange=u**2/2, final_time=1, initial=[0, 1], final=[0, -1],\n"
                     "    state_constraints=[x2 <= 0.5])\n")          # x2(0) = 1 > 0.5
    out = tmp_path / "e.json"
    code = main(["solve", "--model", str(model), "--json", str(out)])
    err = capsys.readouterr().err
    assert code == 2 and "violated at the fixed initial point" in err and len(err.strip().splitlines()) == 1, err
    assert not out.exists()


def test_the_continuation_api_refuses_path_constraints(problem):
    """The family of the engine refuses them (the API and the commands go through it)."""
    from pmp_shoot.paths import ProblemFamily

    with pytest.raises(InputError, match="continuation does not take state or mixed constraints yet"):
        ProblemFamily(problem, "l")
