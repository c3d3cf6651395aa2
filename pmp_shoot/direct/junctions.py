"""Boundary arcs, touch points and their multipliers, read off a transcription with path constraints.

The NLP (`pmp_shoot.direct.nlp`) imposes g(x_k) <= 0 at every grid point and c(x_k, u_k) <= 0 at
every control point; IPOPT's multipliers w_k >= 0 of those rows are the discrete form of the
constraint's multiplier measure (direct adjoining, Hartl, Sethi and Vickson 1995, with H = lambda
. f - L maximized and the constraint written h = -g >= 0):

    lambda' = -H_x + mu g_x on a boundary arc (mu >= 0, density w_k / h),
    lambda(tau+) = lambda(tau-) + eta g_x(x(tau)) at a junction or touch point (eta >= 0, the
    sum of the w_k around tau).

`constrained_structure` finds, for each constraint, the runs of grid points where it is active
(g >= -``tol``): a run longer than ``min_cells`` cells is a boundary arc [t_entry, t_exit], a shorter
one a touch point; it reports the jumps eta at the entry, the exit and the touch points (the w_k
within ``window`` cells of the instant), the mean of mu on the rest of the arc, and whether every
multiplier has the sign the conditions require.  These estimates are what a shooting of the
constrained structure would start from; the accuracy is the grid's (Heun: second order in h).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import StructureError
from ..problem.constraints import constraint_values
from ..runs import runs
from ..solution.structure import ConstrainedArc, ConstraintStructure, Structure

if TYPE_CHECKING:
    from .data import Transcription

#: a constraint value above -ACTIVE_TOL counts as active
ACTIVE_TOL = 1e-6
#: a multiplier below -SIGN_TOL has the wrong sign
SIGN_TOL = 1e-8


def _runs(active: np.ndarray) -> list[tuple[int, int]]:
    """The [first, last] indices of the runs of True (`pmp_shoot.runs`)."""
    return [(a, b - 1) for on, a, b in runs(bool(v) for v in active) if on]


def _values(tr: Transcription, constraint: Any, times: np.ndarray) -> np.ndarray:
    """The constraint at the grid points (state constraints) or the control points (mixed)."""
    pr = tr.problem
    x = tr.states if len(times) == len(tr.t) else tr.control_points()[:, :pr.n]
    u = np.asarray(tr.controls, float) if constraint.kind == "mixed" else np.zeros((len(times), pr.m))
    return constraint_values(pr, constraint, x, u, tr.parameters)


def _peak(w: np.ndarray, lo: int, hi: int, floor: float) -> int | None:
    """The index of the largest multiplier in [lo, hi] if it stands out of the arc's density
    (over ``floor``: a jump's mass, not the density of mu), else None."""
    if hi < lo:
        return None
    k = lo + int(np.argmax(w[lo:hi + 1]))
    return k if w[k] > floor else None


def constrained_structure(tr: Transcription, *, tol: float = ACTIVE_TOL, band: float | None = None,
                          min_cells: int = 3, window: int = 5) -> list[ConstraintStructure]:
    """One `ConstraintStructure` per path constraint of ``tr``'s problem (module docstring): its
    boundary arcs and touch points (`ConstrainedArc`; a mixed constraint has no jumps), the
    smallest multiplier and whether every multiplier has its sign.

    An arc is a maximal run of points with g >= -``band`` (default 100 h^2: the discrete solution
    sags off the boundary between junctions where mu = 0) holding a point with g >= -``tol``.  Its
    entry (exit) is the largest multiplier in its first (last) half where that stands out of the
    density (a jump's mass: over 20 h times the median density), else the first (last) point with
    g >= -``tol``; a jump is the multipliers' sum within ``window`` points of the instant (the
    density's share included: about 2 window h mu), ``mu_mean`` the multipliers' sum over the arc
    away from the junctions (2 ``window`` points off) divided by its length: the mean of mu there
    (node by node the multipliers of a nodal grid oscillate; their sums do not)."""
    pr = tr.problem
    if pr is None or not pr.path_constraints:
        return []
    h = tr.tf / tr.grid
    sag = 100 * h * h if band is None else band
    out = []
    k_state = k_mixed = 0
    for c in pr.path_constraints:
        if c.kind == "state":
            times, w = tr.t, tr.state_constraint_multipliers[:, k_state]
            k_state += 1
        else:
            times, w = tr.control_times, tr.mixed_constraint_multipliers[:, k_mixed]
            k_mixed += 1
        g = _values(tr, c, times)
        arcs = []
        for a0, b0 in _runs(g >= -max(sag, tol)):
            close = np.flatnonzero(g[a0:b0 + 1] >= -tol)
            if close.size == 0:
                continue
            a, b = a0 + int(close[0]), a0 + int(close[-1])
            if b - a >= min_cells:
                typical = float(np.median(w[a:b + 1]))        # w of the density (nodal grids oscillate)
                floor = max(20 * typical, 1e3 * SIGN_TOL)
                mid = (a0 + b0) // 2
                a = _peak(w, a0, mid, floor) if _peak(w, a0, mid, floor) is not None else a
                b = _peak(w, mid + 1, b0, floor) if _peak(w, mid + 1, b0, floor) is not None else b
                inner = slice(a + 2 * window + 1, b - 2 * window)
                span = float(times[inner][-1] - times[inner][0]) + h if b - a > 4 * window + 2 else 0.0
                arc = ConstrainedArc("boundary", float(times[a]), float(times[b]),
                                     mu_mean=float(w[inner].sum()) / span if span > 0 else None)
                if c.kind == "state":
                    arc.entry_jump = float(w[max(a - window, 0):a + window + 1].sum())
                    arc.exit_jump = float(w[b - window:min(b + window, len(w) - 1) + 1].sum())
            else:
                k = a + int(np.argmax(g[a:b + 1]))
                arc = ConstrainedArc("touch", float(times[k]), float(times[k]),
                                     entry_jump=float(w[max(a0 - window, 0):min(b0 + window, len(w) - 1) + 1].sum()))
            arcs.append(arc)
        out.append(ConstraintStructure(c.text, c.kind, c.order, arcs, float(w.min()) if w.size else 0.0,
                                       bool(w.size == 0 or w.min() >= -SIGN_TOL)))
    return out


def constrained_plan(st: Structure, problem: Any, h: float, singular: Sequence[int] = ()
                     ) -> tuple[list[dict], list[float]]:
    """The arc sequence of constrained-arc shooting (`pmp_shoot.shooting.constrained`) that a
    transcription's structure shows, and its arc end times: the boundary arcs and touch points of
    ``st.constraints``, the free arcs between them cut where a bang control switches (switches
    within 8 ``h`` of a junction are the junction's own), each control's kind on a free arc read at
    its middle (bang+ / bang-; singular for the controls in ``singular`` whose singular arc it is;
    else free); a control's arc ends within 8 h of a constraint's junction are that junction.
    StructureError if no constraint is active."""
    names = problem.control_names
    texts = [c.text for c in problem.path_constraints]
    marks: list[tuple[float, float, str, int]] = []        # (t0, t1, "boundary" | "touch", constraint)
    tf = float(st.tf)
    for cs in st.constraints:
        k = texts.index(cs.text)
        for a in cs.arcs:       # an arc that starts (ends) within 3 h of an end point starts (ends) there
            t0 = 0.0 if a.kind == "boundary" and a.t0 <= 3 * h else float(a.t0)
            t1 = tf if a.kind == "boundary" and a.t1 >= tf - 3 * h else float(a.t1)
            marks.append((t0, t1, a.kind, k))
    if not marks:
        raise StructureError("no path constraint is active in the transcription")
    marks.sort()
    junction_times = [t for m in marks for t in ((m[0],) if m[2] == "touch" else (m[0], m[1]))]
    ends = {a.t1 for j, c in enumerate(st.controls) for a in c.arcs[:-1]
            if a.bang or a.kind == "singular" and j in singular
            or c.arcs[c.arcs.index(a) + 1].kind == "singular" and j in singular}
    switches = sorted(t for t in ends if all(abs(t - s) > 8 * h for s in junction_times)
                      and not any(m[2] == "boundary" and m[0] < t < m[1] for m in marks))

    def kinds_at(t: float) -> dict:
        out = {}
        for j, (name, c) in enumerate(zip(names, st.controls)):
            arc = next((a for a in c.arcs if a.t0 <= t <= a.t1), None)
            kind = arc.kind if arc is not None else "free"
            out[name] = kind if kind in ("bang+", "bang-") or kind == "singular" and j in singular else "free"
        return out

    items: list[dict] = []
    times: list[float] = []
    t = 0.0
    cuts = sorted([(s, "switch", -1) for s in switches] + [(m[0], m[2], m[3]) for m in marks])
    ends = {m[0]: m[1] for m in marks if m[2] == "boundary"}
    for when, what, k in cuts + [(tf, "end", -1)]:
        if when > t:
            kinds = kinds_at(0.5 * (t + when))
            if items and items[-1] == kinds:        # a switch that changes nothing: one arc
                times[-1] = when
            else:
                items.append(kinds)
                times.append(when)
        if what == "touch":
            items.append({"touch": k})
            t = when
        elif what == "boundary":
            items.append({"boundary": k, **{n: "free" for n in names}})
            times.append(ends[when])
            t = ends[when]
        else:
            t = when
    return items, times
