"""Extremals with boundary arcs and touch points along a parameter: the engine's constrained family.

`ConstrainedFamily(problem, parameter, values, plan)` implements the `pmp_shoot.paths.engine.Family`
protocol with THE constrained-arc shooting (`pmp_shoot.shooting.constrained`) of a fixed arc
sequence (``spec = {"kind": "constrained", "plan": [...]}``).  Its ``measure`` records the
extremal, the junctions with their multipliers, the sign checks, the sequence as the
``signature``, and the **degeneracies** that announce a change of the sequence (each >= 0 on the
valid side, so that the engine's secant predictor finds where it vanishes):

- ``touch-to-arc`` at a touch point of a state constraint of order 2: -g''(x(t), u(t)), the
  curvature of g at its maximum; at zero the contact spreads into a boundary arc (Bryson's
  problem at l = 1/6);
- ``arc-vanishing`` of a boundary arc: its length t_exit - t_entry; at zero it shrinks to a touch
  point (order >= 2) or leaves the constraint inactive;
- ``contact`` on a free arc: -max g over its interior (away from its junctions): a new contact
  (reported; not crossed yet).

A point beyond a root (a degeneracy below -VIOLATION) or with a failed sign check is rejected, so
that no structure change is stepped over.  ``cross`` gives the formulation on the other side of a
``touch-to-arc`` root (the touch point replaced by a boundary arc of almost zero length, its jump
as the first entry multiplier) and of an ``arc-vanishing`` root of an order-2 constraint (the arc
replaced by a touch point), which the engine solves just beyond the predicted root and records
as an event, bracketed between the last point before and the first after it.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import sympy as sp

from ..errors import InputError, StructureError
from ..flow.flow import HamiltonianFlow
from ..problem.statement import Problem
from ..shooting.constrained import ConstrainedShooting
from ..shooting.newton import RESIDUAL_TOL, NewtonOptions, NewtonReport
from ..shooting.solve import extremal_of
from ..solution.measure import measure
from .family import ParameterFlows

#: a degeneracy below -VIOLATION (relative to max(1, its scale)) is a root stepped over
VIOLATION = 1e-9
#: the half width of the boundary arc that replaces a touch point when it is crossed (times t_f)
NEW_ARC = 1e-7


class ConstrainedFamily(ParameterFlows):
    """The constrained-arc extremals of ``problem`` along ``parameter`` (module docstring).

    Args:
        problem: the statement (or a `HamiltonianFlow` of it, whose options are kept).
        parameter: the continuation parameter (a name or alias).
        values: the other parameters (overrides of the defaults).
        plan: the start's arc sequence (`pmp_shoot.shooting.constrained.parse_constrained` items,
            e.g. the ``plan`` of an extremal's ``extra["constrained_arcs"]``).
        npoints: the grid on which each point is re-measured.
        tol: the corrector's tolerance on |S|.
    """

    def __init__(self, problem: Problem | HamiltonianFlow, parameter: str, values: Mapping[str, float] | None,
                 plan: Sequence[Any], *, npoints: int = 401, tol: float = RESIDUAL_TOL) -> None:
        self._set_base(problem, values)
        if not self.problem.path_constraints:
            raise InputError(f"{self.problem.name} states no path constraints: use ProblemFamily")
        self.parameter = self.problem.canonical(parameter)
        self.plan = [dict(p) for p in plan]
        ConstrainedShooting(self.base, self.plan)            # the plan checked now
        self.npoints = int(npoints)
        self.newton = NewtonOptions(tol=tol)
        self._flows: dict[float, HamiltonianFlow] = {}
        self._g = {k: sp.lambdify(list(self.problem.states) + list(self.problem.parameters), c.expr, "numpy")
                   for k, c in enumerate(self.problem.path_constraints) if c.kind == "state"}

    # -- the protocol ----------------------------------------------------------------------------
    def formulation(self, value: float, spec: Mapping[str, Any] | None = None) -> ConstrainedShooting:
        spec = spec or {"kind": "constrained", "plan": self.plan}
        if spec.get("kind") != "constrained":
            raise InputError(f"unknown formulation {spec.get('kind')!r} of a constrained family")
        return ConstrainedShooting(self.flow(value), spec["plan"])

    def describe(self, shoot: ConstrainedShooting) -> dict[str, Any]:
        return {"kind": "constrained", "plan": shoot.plan}

    def measure(self, value: float, shoot: ConstrainedShooting, z: np.ndarray) -> dict[str, Any]:
        """The record of a converged point (module docstring)."""
        fl = shoot.flow
        z = np.asarray(z, float)
        res = float(np.linalg.norm(shoot(z)))
        nc = measure(fl, shoot.segments(z), shoot.nu(z), npoints=self.npoints)
        report = NewtonReport(converged=True, reason=f"converged on the continuation path: |S| = {res:.1e}", z=z,
                              residual_norm=res)
        ext = extremal_of(shoot, z, report, method="constrained-arc", measured=nc)
        ext.extra["continuation_param"] = {self.parameter: float(value)}
        arcs = shoot.record(z, samples=101)
        ext.extra["constrained_arcs"] = {**arcs, "plan": shoot.plan, "unknowns": [float(v) for v in z]}
        degs = self._degeneracies(shoot, z, nc["trajectory"])
        rec: dict[str, Any] = {"converged": bool(ext.converged), "reason": ext.reason, "tf": ext.tf, "cost": ext.cost,
                               "costate0": ext.costate0, "state0": ext.state0,
                               "multipliers": [float(v) for v in shoot.nu(z)], "residual_norm": res,
                               "hamiltonian_drift": ext.hamiltonian_drift, "terminal_error": ext.terminal_error,
                               "maximum_condition": ext.maximum_condition, "formulation": self.describe(shoot),
                               "signature": {"constrained": shoot.labels()},
                               "structure_label": " ".join(shoot.labels()),
                               "junctions": arcs["junctions"], "degeneracies": degs}
        bad = [d for d in degs if d["value"] < -VIOLATION * max(1.0, d.get("scale", 1.0))]
        if rec["converged"] and bad:
            rec["converged"], rec["reason"] = False, (f"{bad[0]['kind']} of {bad[0]['control']} at t = "
                                                      f"{bad[0]['t']:.6f}: {bad[0]['value']:.2e} < 0: a change of "
                                                      "the arc sequence was stepped over")
        elif rec["converged"] and not arcs["signs_ok"]:
            fail = next(c for c in arcs["checks"] if not c["ok"])
            rec["converged"], rec["reason"] = False, f"a sign condition fails: {fail['check']} ({fail['value']:.3g})"
        rec["extremal"] = ext.to_dict()
        return rec

    def _degeneracies(self, shoot: ConstrainedShooting, z: np.ndarray, tr: Any) -> list[dict[str, Any]]:
        pr = self.problem
        fl = shoot.flow
        b = np.concatenate([[0.0], shoot.times(z)])
        out: list[dict[str, Any]] = []
        for i, jc in enumerate(shoot.junctions):
            if jc.kind != "touch" or pr.path_constraints[jc.index].order != 2:
                continue
            c = pr.path_constraints[jc.index]
            y = z[shoot.layout.node_slice(int(shoot.first_segment[jc.time]))]
            u = shoot._node_controls(y, jc.time)
            g2 = float(sp.lambdify(list(fl.derivation.y) + list(fl.derivation.u) + list(fl.derivation.p),
                                   c.derivatives[2], "numpy")(*y, *u, *[fl.values[n] for n in pr.parameter_names]))
            out.append({"kind": "touch-to-arc", "t": float(b[jc.time]), "control": c.text, "value": -g2,
                        "event": i, "junction": jc.time})
        for k, a in enumerate(shoot.arcs):
            if a.boundary is not None:
                out.append({"kind": "arc-vanishing", "t": float(0.5 * (b[k] + b[k + 1])),
                            "control": pr.path_constraints[a.boundary].text, "value": float(b[k + 1] - b[k]),
                            "event": k, "arc": k})
        # a new contact: the largest g on the free arcs away from their junctions
        ok = np.all(np.isfinite(tr.y), axis=1)
        t, Y = tr.t[ok], tr.y[ok]
        tf = float(b[-1])
        free = np.zeros(len(t), dtype=bool)
        for k, a in enumerate(shoot.arcs):
            if a.boundary is None:
                free |= (t > b[k] + 0.02 * tf) & (t < b[k + 1] - 0.02 * tf)
        p = [fl.values[n] for n in pr.parameter_names]
        for idx, g in self._g.items():
            if not np.any(free):
                continue
            vals = np.broadcast_to(np.asarray(g(*Y[free, :pr.n].T, *p), float), (int(free.sum()),))
            j = int(np.argmax(vals))
            out.append({"kind": "contact", "t": float(t[free][j]), "control": pr.path_constraints[idx].text,
                        "value": float(-vals[j]), "event": 1000 + idx})
        return out

    def cross(self, point: Any, degeneracy: Mapping[str, Any], value: float):
        """The formulation beyond a ``touch-to-arc`` or ``arc-vanishing`` root (module docstring);
        None for other degeneracies."""
        kind = degeneracy.get("kind")
        shoot: ConstrainedShooting = point.shoot
        z = np.asarray(point.z, float)
        if kind == "touch-to-arc":
            got = _touch_to_arc(shoot, z, int(degeneracy["junction"]))
            text = (f"the touch point of {degeneracy['control']} at t = {degeneracy['t']:.6f} spreads into a "
                    "boundary arc")
        elif kind == "arc-vanishing":
            got = _arc_to_touch(shoot, z, int(degeneracy["arc"]))
            text = f"the boundary arc of {degeneracy['control']} shrinks to a touch point at t = {degeneracy['t']:.6f}"
        else:
            return None
        if got is None:
            return None
        plan, z_new = got
        info = {"kind": kind, "controls": [degeneracy.get("control")], "description": text,
                "method": "degeneracy secant root; crossed by constrained-arc shooting of the new arc sequence"}
        return [({"kind": "constrained", "plan": plan}, z_new, info)]


def _parts(shoot: ConstrainedShooting, z: np.ndarray):
    y0 = shoot.initial_point(z)
    return y0, list(shoot.times(z)), shoot.nu(z), shoot.node_values(z), list(shoot.jumps(z))


def _touch_to_arc(shoot: ConstrainedShooting, z: np.ndarray, time: int) -> tuple[list, np.ndarray] | None:
    """The plan and unknowns with the touch point at t_time replaced by a boundary arc of width
    2 NEW_ARC t_f: the entry node the touch node (before its jump), the exit node after it, the
    touch jump the first entry multiplier."""
    k = time                                    # the arc after the touch point (0-based)
    a = shoot.arcs[k]
    if a.touch is None:
        return None
    fl = shoot.flow
    arc = fl.boundary_arc(a.touch)
    if arc.order != 2:
        raise StructureError("touch-to-arc crossings are derived for constraints of order 2")
    y0, times, nu, nodes, jumps = _parts(shoot, z)
    plan = shoot.plan
    pos = next(i for i, item in enumerate(plan) if item.get("touch") == a.touch
               and sum(1 for p in plan[:i] if "touch" not in p) == k)
    kinds = {n: v for n, v in plan[pos - 1].items() if n in shoot.names}
    new_plan = plan[:pos] + [{"boundary": a.touch, **kinds}] + plan[pos + 1:]
    tau, tf = times[k - 1], times[-1]
    w = NEW_ARC * max(1.0, tf)
    new_times = times[:k - 1] + [tau - w, tau + w] + times[k:]
    node = int(shoot.first_segment[k]) - 1        # index in the node list
    y = nodes[node]
    start = shoot._jump_start[time]
    pi = jumps[start]
    after = shoot.segments(z)[int(shoot.first_segment[k])].y0     # after the jump
    new_nodes = nodes[:node] + [y, after] + nodes[node + 1:]
    new_jumps = jumps[:start] + [pi] + [0.0] * (arc.jumps - 1) + jumps[start + 1:]
    new = ConstrainedShooting(fl, new_plan)
    return new.plan, new.vector(y0, new_times, nu, new_nodes, new_jumps)


def _arc_to_touch(shoot: ConstrainedShooting, z: np.ndarray, k: int) -> tuple[list, np.ndarray] | None:
    """The plan and unknowns with the boundary arc k (order 2) replaced by a touch point at its
    middle: the touch node the entry node, the first entry multiplier its jump."""
    a = shoot.arcs[k]
    fl = shoot.flow
    if a.boundary is None or k == 0 or k + 1 >= shoot.K:
        return None
    c = shoot.problem.path_constraints[a.boundary]
    if c.kind != "state" or c.order != 2:
        return None
    y0, times, nu, nodes, jumps = _parts(shoot, z)
    plan = shoot.plan
    pos = next(i for i, item in enumerate(plan) if item.get("boundary") == a.boundary
               and sum(1 for p in plan[:i] if "touch" not in p) == k)
    after = {n: v for n, v in plan[pos + 1].items() if n in shoot.names or n == "nodes"}
    new_plan = plan[:pos] + [{"touch": a.boundary}, after] + plan[pos + 2:]
    new_times = times[:k - 1] + [0.5 * (times[k - 1] + times[k])] + times[k + 1:]
    entry = int(shoot.first_segment[k]) - 1
    exit_ = int(shoot.first_segment[k + 1]) - 1
    new_nodes = nodes[:entry] + [nodes[entry]] + nodes[exit_ + 1:]
    start = shoot._jump_start[k]
    q = c.order
    new_jumps = jumps[:start] + [jumps[start]] + jumps[start + q:]
    new = ConstrainedShooting(fl, new_plan)
    return new.plan, new.vector(y0, new_times, nu, new_nodes, new_jumps)
