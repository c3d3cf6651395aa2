"""Chattering at a fixed end point of a bang-bang extremal (Fuller's phenomenon).

A bang control u_j whose switching function phi_j vanishes at a fixed end point together with its
first derivative, phi_j = phi_j' = 0, puts that end point on the order-2 singular surface of u_j:
the optimal control there is not a finite sequence of bang arcs but chatters, its switches
accumulating at the end point.  A finite approximation shows it as phi_j = 0 at the end point (the
end is one more zero of phi_j, without a switch) with the intervals between the zeros of phi_j
shrinking towards it (phi_j' small: it tends to 0 as the number of switches grows); at an
order-1 singular surface the end point is a junction instead (no chattering).  Fuller's
problem: min int x1^2, x1'' = u, |u| <= 1, to the origin (Marchal, JOTA 11 (1973); Zelikin and
Borisov, *Theory of Chattering Control* (1994)).  An extremal with finitely many switches that
reaches such an end point is one finite approximation of the chattering optimum, not the optimum:
`end_point_chattering` says so, with what the switching times of that approximation tell (the
ratio of successive intervals and, where they decrease geometrically, the accumulation time it
predicts).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..flow.flow import HamiltonianFlow
from ..solution.extremal import Extremal
from ..solution.measure import boundary_of
from .conjugate import segments_of

#: phi_j and phi_j' below this, relative to max(1, |lambda|) at the end point: on the singular surface
TOL = 1e-7


def _switches(ext: Extremal, j: int) -> list[float]:
    """The switching times of control j along the extremal's arcs."""
    arcs = ext.arcs
    return [float(a.t1) for a, b in zip(arcs[:-1], arcs[1:]) if a.u[j] != b.u[j]]


def _geometry(times: list[float], end: float, at_start: bool) -> dict[str, Any]:
    """The intervals between successive switches, counted from the chattering end point, their
    ratio and the accumulation time a geometric decrease predicts."""
    s = sorted(times)
    if at_start:                       # by time reversal: count from t = 0 onwards
        s = [end - t for t in reversed(s)]
    d = [b - a for a, b in zip(s[:-1], s[1:])]
    out: dict[str, Any] = {"intervals": d, "ratio": None, "accumulation_time": None}
    if len(d) >= 2 and d[-1] > 0:
        r = d[-2] / d[-1]
        out["ratio"] = r
        if r > 1:
            acc = s[-1] + d[-1] / (r - 1)
            out["accumulation_time"] = end - acc if at_start else acc
    return out


def end_point_chattering(flow: HamiltonianFlow, ext: Extremal, tol: float = TOL) -> list[dict[str, Any]]:
    """For a bang-bang extremal: each (control, fixed end point) where phi_j = 0 (relative to
    max(1, |lambda|) there) and the singular arcs of u_j have order 2 or more (at order 1 the end
    point is a junction with a singular arc, not a chattering point), with phi_j' and the
    switching geometry of this finite approximation; empty when there is none (or the extremal
    cannot be re-integrated).  The singular-arc order is derived only where phi_j vanishes."""
    pr = flow.problem
    if "bang" not in flow.law_kinds or not ext.arcs:
        return []
    segs = segments_of(flow, ext)
    if any(boundary_of(s.arc) is not None for s in segs):
        return []                   # boundary arcs of path constraints: their own checks apply
    first, last = segs[0], segs[-1]
    r = flow(last.y0, float(last.t0), float(last.t1), sigma0=last.arc.sigma0, mode=last.arc.mode,
             detect=last.arc.detect)
    if not r.converged:
        return []
    tf = float(last.t1)
    ends = []
    if all(v is not None for v in pr.initial):
        y0 = np.asarray(first.y0, float)
        ends.append(("t = 0", 0.0, y0, first.arc.sigma0, first.arc.mode))
    if not any(pr.final_free) and not pr.terminal_manifold:
        ends.append(("t_f", tf, r.y, r.sigma_end, last.arc.mode))
    names = pr.control_names
    found = []
    for label, t, y, sigma, mode in ends:
        pt = flow.point(y, sigma=sigma, mode=mode)
        grad = flow.event_gradient(y)
        scale = max(1.0, float(np.max(np.abs(y[flow.n:]))))
        for j, kind in enumerate(flow.law_kinds):
            if kind != "bang":
                continue
            phi = float(pt["phi"][j])
            dphi = float(grad[flow.control_events(j)[0]] @ pt["f"])
            if not abs(phi) <= tol * scale:
                continue
            order = flow.singular_order(j)
            if order < 2:           # an order-1 singular surface: a junction, no chattering
                continue
            times = _switches(ext, j)
            geo = _geometry(sorted(times + [t]), tf, label == "t = 0")     # the end point: one more zero
            found.append({"control": names[j], "end": label, "t": t, "phi": phi, "dphi": dphi, "order": order,
                          "switches": len(times), "cost": float(ext.cost), **geo})
    return found


def chattering_reason(found: list[dict[str, Any]]) -> str:
    """One line for a result whose extremal ends on a singular surface."""
    parts = []
    for c in found:
        geo = (f"; successive intervals shrink by {c['ratio']:.4g}" if c["ratio"] else "")
        acc = (f", accumulating at t = {c['accumulation_time']:.10g}" if c["accumulation_time"] is not None else "")
        parts.append(f"{c['control']} at {c['end']}: phi = {c['phi']:.2g}, phi' = {c['dphi']:.2g}, singular "
                     f"order {c['order']}{geo}{acc}")
    return ("chattering: the extremal reaches a fixed end point on a singular surface of order 2 ("
            + "; ".join(parts) + f"); the optimal control chatters there and this {found[0]['switches']}-switch "
            f"extremal (cost {found[0]['cost']:.10g}) is a finite approximation of it, not the optimum (the gap "
            "to the chattering cost is not estimated from one approximation)")
