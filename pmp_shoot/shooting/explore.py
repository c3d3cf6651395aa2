"""Which extremal: the others around the one a no-guess solve found (the cheapest kept, all of
them listed), and the word said when a route leaves the extremal its guess leads to.

A transcription from generic starts lands on one KKT point, and the shooting that follows refines
it to one extremal; a nonconvex problem has others, some cheaper (pumping a pendulum to an energy
level in T = 3 has at least seven; the transcription's starts all meet the second cheapest).
`explore` shoots from a seeded scrambled-Sobol set of costates (`scipy.stats.qmc.Sobol`) in a box
around the extremal found, lambda(0) + R s with s in [-1, 1]^n and R = 2 max(1, |lambda(0)|_inf)
per component (t_f as found), each by event-driven multiple shooting with a short budget, and
returns the distinct converged extremals met.  `cheapest` keeps the cheapest of them and lists
every one in ``extra["extremals_met"]`` (cost, t_f, lambda(0), where it came from).

Exploration is for small problems (`EXPLORE_STATES` states at most: random costates seldom reach
an extremal of a larger system, and each start costs a shooting solve) whose extremal is a plain
one (no singular or boundary arc, which simple event-driven shooting cannot hold).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from ..errors import PmpError
from ..flow.flow import HamiltonianFlow
from ..solution.extremal import Extremal
from .newton import NewtonOptions
from .solve import shoot

#: the largest number of states for which a no-guess solve explores
EXPLORE_STATES = 4
#: the costate starts tried (a power of 2: the Sobol sequence's balance)
EXPLORE_STARTS = 16
#: Newton's budget per start (function evaluations of the trust region)
_BUDGET = NewtonOptions(globalization="trust-region", trust_method="dogbox", max_nfev=60, polish=4)


def explorable(flow: HamiltonianFlow, ext: Extremal) -> bool:
    """The exploration applies: a converged plain extremal of a problem of at most
    `EXPLORE_STATES` states (no path constraint, no singular or boundary arc)."""
    pr = flow.problem
    plain = not any(k == "singular" for a in ext.arcs for k in getattr(a, "kinds", {}).values())
    return bool(ext.converged and pr.n <= EXPLORE_STATES and not pr.path_constraints and plain
                and "constrained_arcs" not in ext.extra)


def _same(a: Extremal, b: Extremal) -> bool:
    la, lb = np.asarray(a.costate0, float), np.asarray(b.costate0, float)
    scale = max(1.0, float(np.max(np.abs(la))), float(np.max(np.abs(lb))))
    return bool(np.max(np.abs(la - lb)) <= 1e-6 * scale and abs(a.tf - b.tf) <= 1e-6 * max(1.0, abs(b.tf)))


def explore(flow: HamiltonianFlow, found: Extremal, *, starts: int = EXPLORE_STARTS, seed: int = 0,
            tol: float | None = None, nodes: int = 3) -> list[tuple[str, Extremal]]:
    """The distinct converged extremals met from the costate starts around ``found`` (module
    docstring), each with the start it came from; ``found`` itself is not among them."""
    from scipy.stats import qmc  # heavy import (scipy.stats): only when a problem is explored

    lam = np.asarray(found.costate0, float)
    radius = 2.0 * max(1.0, float(np.max(np.abs(lam))))
    points = qmc.Sobol(d=lam.size, scramble=True, seed=seed).random(starts) * 2.0 - 1.0
    opts = _BUDGET if tol is None else dataclasses.replace(_BUDGET, tol=tol)
    tf = found.tf if flow.problem.tf_free else None
    met: list[tuple[str, Extremal]] = []
    for k, s in enumerate(points):
        try:
            ext = shoot(flow, lam + radius * s, tf, nodes=nodes, fallback_nodes=None, options=opts)
        except PmpError:
            continue
        if not ext.converged or not np.isfinite(ext.cost) or _same(ext, found):
            continue
        if any(_same(ext, other) for _, other in met):
            continue
        met.append((f"costate start {k + 1} of {starts}", ext))
    return met


def _entry(ext: Extremal, source: str, kept: bool) -> dict:
    return {**_point(ext), "source": source, "kept": kept}


def cheapest(flow: HamiltonianFlow, found: Extremal, source: str, *, tol: float | None = None,
             log: Callable[[str], None] | None = None) -> Extremal:
    """The cheapest of ``found`` and the extremals `explore` meets, with every one of them listed
    (cheapest first) in its ``extra["extremals_met"]``; ``found`` unchanged if the exploration
    does not apply or meets nothing."""
    if not explorable(flow, found):
        return found
    met = [(source, found), *explore(flow, found, tol=tol)]
    if len(met) == 1:
        found.extra["extremals_met"] = [_entry(found, source, True)]
        return found
    met.sort(key=lambda m: m[1].cost)
    best_source, best = met[0]
    if best is not found:
        best.extra = {**found.extra, **best.extra, "route": found.extra.get("route"),
                      "explored_from": _entry(found, source, False)}
        best.extra.pop("extremals_met", None)
        best.problem = found.problem
    best.extra["extremals_met"] = [_entry(e, s, e is best) for s, e in met]
    if log:
        log(extremals_text(best.extra["extremals_met"]))
    return best


def extremals_text(entries: list[dict]) -> str:
    """One line: the extremals met, cheapest first, the kept one marked."""
    parts = [f"cost {e['cost']:.10g} (lambda(0) = [" + ", ".join(f"{v:.6g}" for v in e["costate0"]) + "]"
             + (", kept" if e["kept"] else "") + ")" for e in entries]
    return f"extremals met ({len(entries)}): " + "; ".join(parts)


#: Newton from the guess "stalled on an extremal" when it stopped within this factor of its tolerance
NEAR_EXTREMAL = 1e4


def _point(ext: Extremal) -> dict[str, Any]:
    return {"costate0": [float(v) for v in ext.costate0], "tf": float(ext.tf), "cost": float(ext.cost),
            "residual_norm": float(ext.residual_norm)}


def left_guess(first: Extremal, returned: Extremal) -> dict | None:
    """When Newton from the guess (the first route) stopped near an extremal (|S| within
    `NEAR_EXTREMAL` times its tolerance) and the route kept returned a different one (lambda(0) or
    t_f apart by more than 1e-6 relative): both, so that the change of answer is said (issue 20)."""
    tol = first.extra.get("tolerance", {}).get("tolerance")
    if first.converged or not returned.converged or tol is None or not first.residual_norm <= NEAR_EXTREMAL * tol:
        return None
    if _same(first, returned):
        return None
    return {"route": returned.extra.get("route"), "guess_newton": _point(first), "returned": _point(returned)}


def left_guess_text(left: Mapping[str, Any]) -> str:
    """One line saying that the route kept left the extremal the guess leads to."""
    g, r = left["guess_newton"], left["returned"]

    def vec(v: Sequence[float]) -> str:
        return "[" + ", ".join(f"{x:.8g}" for x in v) + "]"

    return (f"note: route {left['route']} returned another extremal than the one the guess leads to: Newton from "
            f"the guess stopped at |S| = {g['residual_norm']:.2e} near cost {g['cost']:.10g}, t_f = {g['tf']:.10g}, "
            f"lambda(0) = {vec(g['costate0'])}; returned: cost {r['cost']:.10g}, t_f = {r['tf']:.10g}, "
            f"lambda(0) = {vec(r['costate0'])}")
