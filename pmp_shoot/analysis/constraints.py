"""Path constraints along a computed extremal: where g(x, t) and c(x, u, t) stand.

pmp_shoot states state and mixed constraints (`pmp_shoot.problem.constraints`) but does not yet
shoot boundary arcs or touch points.  What it can establish, and does here, is whether the
extremal of the problem *without* its path constraints satisfies them:

- every constraint <= ``tol`` along the extremal: it is an extremal of the constrained problem
  as well (the constrained conditions with multiplier mu = 0 and no costate jumps are the
  unconstrained ones), and it is feasible;
- some constraint > ``tol`` somewhere: it is not an extremal of the constrained problem; the
  report gives the first interval where the constraint is violated and its largest value.

The constraints are sampled on a uniform grid of the dense trajectory together with every
switching time (a violation shorter than the grid spacing between samples can be missed: the
grid is ``samples`` points, 4001 by default).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..problem.constraints import constraint_values
from ..problem.statement import Problem
from ..runs import runs

#: a constraint value above this counts as violated (the integration's own accuracy is ~1e-10)
VIOLATION_TOL = 1e-8


def _times(ext: Any, samples: int) -> np.ndarray:
    tf = float(ext.tf)
    t = np.linspace(0.0, tf, samples)
    extra = [s for s in ext.all_switching_times() if 0.0 < s < tf] if hasattr(ext, "all_switching_times") else []
    return np.unique(np.concatenate([t, np.asarray(extra, float)]))


def _intervals(t: np.ndarray, bad: np.ndarray) -> list[list[float]]:
    """The runs of ``bad`` samples as [first, last] times (`pmp_shoot.runs`)."""
    return [[float(t[a]), float(t[b - 1])] for on, a, b in runs(bool(v) for v in bad) if on]


def path_constraint_report(problem: Problem, ext: Any, *, samples: int = 4001,
                           tol: float = VIOLATION_TOL) -> dict[str, Any]:
    """The values of the problem's path constraints along ``ext`` (an `Extremal` with its dense
    trajectory).  Keys: ``satisfied`` (every constraint <= tol), ``inactive`` (every constraint
    < -tol: none touches its boundary), ``tol``, ``samples``, and ``constraints``, one entry each:
    ``text``, ``kind``, ``order``, ``max`` (the largest value of g or c), ``t_max`` (where),
    ``violated_on`` (the intervals where it exceeds tol)."""
    t = _times(ext, samples)
    x = np.atleast_2d(ext.state(t))
    u = np.atleast_2d(ext.control(t))
    values = {**problem.defaults, **dict(ext.parameters or {})}
    items = []
    for c in problem.path_constraints:
        g = constraint_values(problem, c, x, u, values)
        k = int(np.nanargmax(g)) if np.isfinite(g).any() else 0
        items.append({"text": c.text, "kind": c.kind, "order": c.order, "max": float(g[k]), "t_max": float(t[k]),
                      "violated_on": _intervals(t, ~(g <= tol))})
    return {"satisfied": all(not i["violated_on"] for i in items),
            "inactive": all(i["max"] < -tol for i in items),
            "tol": tol, "samples": int(len(t)), "constraints": items}


def violation_reason(report: dict[str, Any]) -> str:
    """The one-line reason an extremal that violates its path constraints is not a solution."""
    bad = next(i for i in report["constraints"] if i["violated_on"])
    a, b = bad["violated_on"][0]
    where = f"at t = {a:.6g}" if a == b else f"on [{a:.6g}, {b:.6g}]"
    return (f"the extremal without path constraints violates the {bad['kind']} constraint {bad['text']} {where} "
            f"(max {bad['max']:.3g} at t = {bad['t_max']:.6g}): it is not an extremal of the constrained problem "
            "(its boundary arcs and touch points are solved from a transcription: solve with no guess)")
