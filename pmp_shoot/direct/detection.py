"""The arc structure of a transcription, as THE `Structure` (`pmp_shoot.solution.structure`).

Bang controls (the derivation's law "bang"): from the discrete controls u_k and the dH/du
estimates sigma_k (`pmp_shoot.direct.costates`) each control's time axis is cut into

- ``bang+`` / ``bang-``: u at its upper / lower bound (u = bound by the sign of dH/du);
- ``singular``: interior values over an interval at least ``min_singular`` long where dH/du
  vanishes identically (``zero`` when u = 0 there).

The singular-arc criterion is the depth of the run in the box, not only its length: an interior
run is a singular arc only if the median over its cells of the distance to the nearer bound, in
half-widths (1 - |s|, s = (2u - hi - lo)/(hi - lo)), exceeds ``singular_depth`` (0.1).  An
interior-point optimizer leaves a control slightly off its bound where dH/du is tiny (near a
switch that is about to split): such a run is long but shallow.  Its cells within
``singular_depth`` of a bound count as that bound (a bang run; alternating, a burst of switches),
its deeper cells as interior runs that are switches whatever their length, and it is listed in
``ControlStructure.shallow_runs``.  sigma does not discriminate (it is tiny on both kinds).

Short interior runs between bang runs are how a grid represents a switch inside a cell: the
switching time keeps the control's impulse (one cell: t_s = t_k + h (u_k - lo)/(hi - lo) for a
+ to - switch), then moves to the zero of the interpolated sigma in the same window (sigma is
the discrete adjoint, accurate where the control is bang).  An interior run between two bang
runs of the same sign is an arc of the opposite sign too short for the grid, with the length and
centre that keep the impulse.  A bang run shorter than ``min_singular`` between two singular arcs
is an interruption of one singular arc (grid chattering).

The singular-feedback test: with a flow (`pmp_shoot.flow.HamiltonianFlow`), each singular arc of a
control that has a derived singular law gets ``feedback_rms``, the rms of u - u_sing(y, u) in
half-widths on its central half, u_sing from the flow's singular kernels at the transcription's
own states and costate estimates; the arcs within ``feedback_tol`` are
`ControlStructure.verified_singular_arcs` (a discretized fast switching is deep and long, but
does not follow u_sing).

Smooth controls (law "smooth", H strictly concave in u): ``smooth`` where u is interior,
``saturated+`` / ``saturated-`` at a bound; a junction moves to the zero of the saturation
function w - bound (w the unconstrained maximizer, from the flow at the transcription's y) in
its window when a flow is given.

Nodal controls are read as the piecewise-constant control on the dual cells
(`Transcription.control_edges`), sigma_j as the estimate at t_j.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any

import numpy as np

from ..flow.flow import HamiltonianFlow
from ..problem.derivation import derive
from ..solution.structure import ControlArc, ControlStructure, Structure
from .data import Transcription
from .junctions import constrained_structure

FlowSource = HamiltonianFlow | Callable[[], HamiltonianFlow] | None


def _runs(cls: np.ndarray) -> list[tuple[int, int, int]]:
    """Maximal runs (value, start, stop) of an integer array."""
    out = []
    k, n = 0, len(cls)
    while k < n:
        j = k + 1
        while j < n and cls[j] == cls[k]:
            j += 1
        out.append((int(cls[k]), k, j))
        k = j
    return out


def _zero(times: np.ndarray, values: np.ndarray, ta: float, tb: float, sign_before: int) -> float | None:
    """The zero in [ta, tb] of the piecewise-linear values(times) where it leaves ``sign_before``
    (the one nearest the window's centre)."""
    lo = max(int(np.searchsorted(times, ta)) - 1, 0)
    hi = min(int(np.searchsorted(times, tb)) + 1, len(times) - 1)
    best = None
    mid = 0.5 * (ta + tb)
    for k in range(lo, hi):
        a, b = values[k], values[k + 1]
        if sign_before * a > 0 and sign_before * b <= 0:
            t = times[k] + (times[k + 1] - times[k]) * a / (a - b) if a != b else times[k]
            if ta - 1e-12 <= t <= tb + 1e-12 and (best is None or abs(t - mid) < abs(best - mid)):
                best = float(t)
    return best


def detect_control(t: np.ndarray, u: np.ndarray, lo: float, hi: float, sigma: np.ndarray | None, *,
                   name: str = "u", bound_tol: float = 1e-3, min_singular: float | None = None,
                   refine: bool = True, singular_depth: float = 0.1,
                   feedback: np.ndarray | Callable[[], np.ndarray | None] | None = None,
                   feedback_tol: float = 0.1, not_singular: np.ndarray | None = None) -> ControlStructure:
    """The arcs of one bang control from its values ``u`` (N,) on the cells of ``t`` (N+1 edges).

    Args:
        bound_tol: a value within ``bound_tol`` (hi - lo) of a bound counts as that bound.
        min_singular: the shortest interior run reported as a singular arc (default: the larger
            of 8 cells and 1 % of t_f); shorter interior runs are switches.
        singular_depth: the depth test (module docstring); 0 restores the length-only test.
        sigma: the dH/du estimate at the control points (N,), or None.
        refine: move switching times to the zero of the interpolated sigma in their window.
        feedback: u_sing at the control points (N,), a function returning it (called only if
            there is a singular arc; None from it: no test), or None.
        not_singular: cells (a boolean mask, (N,)) whose interior runs are switches whatever
            their length (the runs that failed the singular-feedback test, `detect_structure`).
    """
    t = np.asarray(t, float)
    u = np.asarray(u, float)
    N = len(u)
    h = np.diff(t)
    tf = float(t[-1])
    width = hi - lo
    if min_singular is None:
        min_singular = max(8 * tf / N, 0.01 * tf)
    s = (2.0 * u - (hi + lo)) / width
    cls = np.where(s >= 1 - 2 * bound_tol, 1, np.where(s <= -1 + 2 * bound_tol, -1, 0))
    shallow: list[tuple[float, float]] = []
    in_shallow = np.zeros(N, bool)
    if singular_depth > 0:
        depth = 1.0 - np.abs(s)
        for val, a, b in _runs(cls.copy()):
            if val == 0 and t[b] - t[a] >= min_singular - 1e-12 and float(np.median(depth[a:b])) <= singular_depth:
                near = depth[a:b] <= singular_depth
                cls[a:b][near] = np.where(s[a:b][near] > 0, 1, -1)
                in_shallow[a:b] = True
                shallow.append((float(t[a]), float(t[b])))
    t_mid = 0.5 * (t[:-1] + t[1:])
    items: list[dict[str, Any]] = []
    for val, a, b in _runs(cls):
        if val == 0:
            long = t[b] - t[a] >= min_singular - 1e-12 and not in_shallow[a]
            kind = "singular" if long and not (not_singular is not None and np.any(not_singular[a:b])) else "transition"
        else:
            kind = "bang+" if val > 0 else "bang-"
        items.append({"kind": kind, "a": a, "b": b, "t0": float(t[a]), "t1": float(t[b]), "src0": "grid",
                      "src1": "grid"})

    def refined(ts: float, ta: float, tb: float, before: str) -> tuple[float, str]:
        if refine and sigma is not None:
            z = _zero(t_mid, sigma, ta, tb, 1 if before == "bang+" else -1)
            if z is not None:
                return z, "switching function"
        return ts, "grid"

    # 1. transitions (short interior runs; their neighbours are bang runs or the ends)
    out: list[dict[str, Any]] = []
    for j, it in enumerate(items):
        if it["kind"] != "transition":
            out.append(it)
            continue
        prev = out[-1] if out else None
        nxt = items[j + 1] if j + 1 < len(items) else None
        a, b = it["a"], it["b"]
        ta, tb = float(t[a]), float(t[b])
        tplus = float(np.sum(h[a:b] * (s[a:b] + 1.0) / 2.0))   # time at hi keeping the impulse
        if prev is not None and nxt is not None and prev["kind"] != nxt["kind"]:
            ts = ta + tplus if prev["kind"] == "bang+" else tb - tplus
            ts, src = refined(ts, ta - h[max(a - 1, 0)], tb + h[min(b, N - 1)], prev["kind"])
            prev["t1"], prev["src1"] = ts, src
            nxt["t0"], nxt["src0"] = ts, src
        elif prev is not None and nxt is not None:
            # an arc of the opposite sign too short for the grid: length and centre by impulse
            plus = prev["kind"] == "bang+"
            dur = (tb - ta) - tplus if plus else tplus
            wgt = h[a:b] * ((1.0 - s[a:b]) / 2.0 if plus else (s[a:b] + 1.0) / 2.0)
            centre = float(np.sum(wgt * t_mid[a:b]) / np.sum(wgt)) if np.sum(wgt) > 0 else 0.5 * (ta + tb)
            prev["t1"] = centre - dur / 2
            nxt["t0"] = centre + dur / 2
            out.append({"kind": "bang-" if plus else "bang+", "a": a, "b": b, "t0": centre - dur / 2,
                        "t1": centre + dur / 2, "src0": "grid", "src1": "grid"})
        elif nxt is not None:          # at t = 0: part of the first bang arc
            nxt["t0"], nxt["a"] = 0.0, 0
        elif prev is not None:         # at t = t_f: part of the last bang arc
            prev["t1"], prev["b"] = tf, N
        else:                          # the whole control is one short interior run
            out.append({**it, "kind": "singular"})
    # 2. runs meeting at a grid point
    for prev, it in zip(out[:-1], out[1:]):
        tg = float(t[it["a"]])
        if prev["b"] != it["a"] or prev["t1"] != tg or it["t0"] != tg:
            continue                   # already placed inside a transition
        tj, src = tg, "grid"
        if prev["kind"] != "singular" and it["kind"] != "singular":
            k = it["a"]
            tj, src = refined(tj, tj - h[max(k - 1, 0)], tj + h[min(k, N - 1)], prev["kind"])
        prev["t1"], prev["src1"] = tj, src
        it["t0"], it["src0"] = tj, src
    # 3. a bang run shorter than min_singular between two singular arcs: an interruption
    merged: list[dict[str, Any]] = []
    for it in out:
        merged.append(it)
        while (len(merged) >= 3 and merged[-1]["kind"] == "singular" and merged[-3]["kind"] == "singular"
               and merged[-2]["kind"] != "singular" and merged[-2]["t1"] - merged[-2]["t0"] < min_singular):
            last = merged.pop()
            merged.pop()
            first = merged[-1]
            first["t1"], first["b"], first["src1"] = last["t1"], last["b"], last["src1"]
            first["interruptions"] = first.get("interruptions", 0) + 1 + last.get("interruptions", 0)
    if callable(feedback):
        feedback = feedback() if any(it["kind"] == "singular" for it in merged) else None
    arcs = []
    for it in merged:
        arc = ControlArc(it["kind"], float(it["t0"]), float(it["t1"]), cells=it["b"] - it["a"],
                         t0_source=it["src0"], t1_source=it["src1"])
        if arc.kind == "singular":
            a, b = it["a"], it["b"]
            arc.value = float(np.sum(u[a:b] * h[a:b]) / np.sum(h[a:b]))
            arc.zero = bool(np.max(np.abs(u[a:b])) <= bound_tol * width)
            arc.interruptions = int(it.get("interruptions", 0))
            if feedback is not None:
                q = slice(a + (b - a) // 4, b - (b - a) // 4)
                d = (u[q] - np.asarray(feedback, float)[q]) / (0.5 * width)
                arc.feedback_rms = float(np.sqrt(np.mean(d * d))) if d.size else None
        arcs.append(arc)
    arcs[0].t0, arcs[0].t0_source = 0.0, "boundary"
    arcs[-1].t1, arcs[-1].t1_source = tf, "boundary"
    return ControlStructure(name, arcs, shallow, None if feedback is None else float(feedback_tol))


def detect_smooth_control(t: np.ndarray, u: np.ndarray, lo: float, hi: float, *, name: str = "u",
                          bound_tol: float = 1e-3, times: np.ndarray | None = None,
                          saturation: Callable[[], tuple[np.ndarray | None, np.ndarray | None]] | None = None
                          ) -> ControlStructure:
    """The arcs of one smooth control: ``smooth`` (interior), ``saturated+`` / ``saturated-``.

    A value within ``bound_tol`` times the interval's width (or max(1, |bound|) for a one-sided
    interval) of a bound is at that bound.  ``saturation`` (called only when there is a
    junction) returns the saturation functions w - lo and w - hi at the control points
    ``times`` (None for an absent side); a junction moves to their zero in its window.
    """
    t = np.asarray(t, float)
    u = np.asarray(u, float)
    N = len(u)
    h = np.diff(t)
    tf = float(t[-1])
    finite = [v for v in (lo, hi) if np.isfinite(v)]
    scale = (hi - lo) if len(finite) == 2 else max([1.0] + [abs(v) for v in finite])
    tol = bound_tol * scale
    cls = np.where(u >= hi - tol, 1, np.where(u <= lo + tol, -1, 0)) if finite else np.zeros(N, int)
    arcs: list[ControlArc] = []
    for val, a, b in _runs(cls):
        kind = {1: "saturated+", -1: "saturated-", 0: "smooth"}[val]
        arc = ControlArc(kind, float(t[a]), float(t[b]), cells=b - a)
        if kind == "smooth":
            arc.value = float(np.sum(u[a:b] * h[a:b]) / np.sum(h[a:b]))
        arcs.append(arc)
    if len(arcs) > 1 and saturation is not None and times is not None:
        lower, upper = saturation()
        for prev, nxt in zip(arcs[:-1], arcs[1:]):
            sat = prev if prev.kind != "smooth" else nxt
            fn = upper if sat.kind == "saturated+" else lower
            if fn is None or "smooth" not in (prev.kind, nxt.kind):
                continue
            k = int(round(np.searchsorted(t, prev.t1)))
            ta, tb = prev.t1 - h[max(k - 1, 0)], prev.t1 + h[min(k, N - 1)]
            # w - hi < 0 on a smooth arc below hi, > 0 on the saturated+ arc (w - lo: the reverse)
            inside = -1 if sat.kind == "saturated+" else 1
            z = _zero(times, fn, ta, tb, inside if prev.kind == "smooth" else -inside)
            if z is not None:
                prev.t1 = nxt.t0 = z
                prev.t1_source = nxt.t0_source = "saturation function"
    arcs[0].t0, arcs[0].t0_source = 0.0, "boundary"
    arcs[-1].t1, arcs[-1].t1_source = tf, "boundary"
    return ControlStructure(name, arcs)


def singular_feedback(tr: Transcription, flow: HamiltonianFlow, control: int) -> np.ndarray | None:
    """u_sing(y, u) of bang control ``control`` at the transcription's control points, from its own
    states and costate estimates (`Transcription.control_points`); None without a singular law."""
    if flow.singular_order(control) == 0:
        return None
    Y = tr.control_points()
    U = np.asarray(tr.controls, float)
    return np.array([flow.singular(control, "control", Y[k], U[k]) for k in range(len(U))])


def _resolve(flow: FlowSource, cache: dict) -> HamiltonianFlow | None:
    if "flow" not in cache:
        cache["flow"] = flow() if callable(flow) and not isinstance(flow, HamiltonianFlow) else flow
    return cache["flow"]


def detect_structure(tr: Transcription, *, flow: FlowSource = None, bound_tol: float = 1e-3,
                     min_singular: float | None = None, refine: bool = True, singular_depth: float = 0.1,
                     feedback_tol: float = 0.1, verified_only: bool = False) -> Structure:
    """The arcs of every control of ``tr`` (`detect_control` for bang controls,
    `detect_smooth_control` for smooth ones), as a `Structure`.

    ``flow``: a `HamiltonianFlow` of the transcription's problem and parameters, or a function
    returning one (called only when a singular arc or a smooth junction needs it), or None (no
    singular-feedback test, smooth junctions at the grid).  ``verified_only``: a singular arc that
    fails the feedback test (rms > ``feedback_tol``) is not an arc: its cells become switches (a
    discretized fast switching, or a short bang arc smeared over a deep interior run), so that
    the structure returned has only singular arcs that follow u_sing (the warm start's structure).
    Where the problem has path constraints, ``constraints`` holds their boundary arcs and touch
    points (`pmp_shoot.direct.junctions`).
    """
    pr = tr.problem
    d = derive(pr)
    edges = tr.control_edges
    times = tr.control_times
    cache: dict[str, Any] = {}
    controls = []
    constraints = constrained_structure(tr)
    for i, law in enumerate(d.laws):
        name = pr.control_names[i]
        lo, hi = float(tr.lower[i]), float(tr.upper[i])
        boundary = _boundary_intervals(pr, constraints, i)
        on_boundary = np.zeros(len(tr.controls), bool)
        for a, b in boundary:
            on_boundary[int(np.searchsorted(edges, a - 1e-12)):int(np.searchsorted(edges, b - 1e-12))] = True
        if law.kind == "bang":
            def feedback(i: int = i, on_boundary: np.ndarray = on_boundary) -> np.ndarray | None:
                fl = _resolve(flow, cache)
                if fl is None:
                    return None
                raw = singular_feedback(tr, fl, i)
                if raw is None:
                    return None
                f = np.array(raw, float)
                f[on_boundary] = tr.controls[on_boundary, i]       # the boundary control: not a singular test
                return f

            sig = tr.switching[:, i] if tr.switching.size else None
            kw = dict(name=name, bound_tol=bound_tol, min_singular=min_singular, refine=refine,
                      singular_depth=singular_depth, feedback=feedback if flow is not None else None,
                      feedback_tol=feedback_tol)
            cs = _with_boundary_arcs(detect_control(edges, tr.controls[:, i], lo, hi, sig, **kw), boundary,
                                     8 * float(tr.h), tr.controls[:, i], edges, feedback, hi - lo)
            failed = [a for a in cs.singular_arcs if a not in cs.verified_singular_arcs]
            if verified_only and cs.feedback_tol is not None and failed:
                mask = np.zeros(len(tr.controls), bool)
                for a in failed:
                    mask[int(np.searchsorted(edges, a.t0 - 1e-12)):int(np.searchsorted(edges, a.t1 - 1e-12))] = True
                cs = _with_boundary_arcs(detect_control(edges, tr.controls[:, i], lo, hi, sig, not_singular=mask, **kw),
                                         boundary, 8 * float(tr.h), tr.controls[:, i], edges, feedback, hi - lo)
            controls.append(cs)
        else:
            def saturation(i: int = i) -> tuple[np.ndarray | None, np.ndarray | None]:
                fl = _resolve(flow, cache)
                if fl is None:
                    return None, None
                E = fl.grid(tr.control_points())["e"]
                ev = d.event_indices(i)
                low = [k for k in ev if d.events[k].kind == "lower"]
                up = [k for k in ev if d.events[k].kind == "upper"]
                return (E[:, low[0]] if low else None), (E[:, up[0]] if up else None)

            cs = detect_smooth_control(edges, tr.controls[:, i], lo, hi, name=name, bound_tol=bound_tol,
                                       times=times, saturation=saturation if flow is not None else None)
            controls.append(_cut(cs, boundary, 8 * float(tr.h)))
    return Structure(controls, float(tr.tf), source=f"transcription (N = {tr.grid}, {tr.control_scheme} controls)",
                     grid=int(tr.grid), constraints=constraints)


def _boundary_intervals(problem: Any, constraints: list, control: int) -> list[tuple[float, float]]:
    """The boundary arcs [t0, t1] of the path constraints whose boundary control is ``control``
    (the top derivative, or the mixed constraint, depends on it)."""
    out = []
    for cs in constraints:
        c = next(p for p in problem.path_constraints if p.text == cs.text)
        if c.control_gradient[control] != 0:
            out += [(float(a.t0), float(a.t1)) for a in cs.arcs if a.kind == "boundary"]
    return sorted(out)


def _with_boundary_arcs(cs: ControlStructure, intervals: list[tuple[float, float]], min_length: float,
                        u: np.ndarray | None = None, edges: np.ndarray | None = None,
                        feedback: Callable[[], np.ndarray | None] | None = None, width: float = 1.0
                        ) -> ControlStructure:
    """The control's arcs with its boundary arcs cut in (kind "boundary"): on a boundary arc the
    control is the constraint's, whatever its values look like; pieces of other kinds shorter than
    ``min_length`` beside one are absorbed into it.  With ``u``, ``edges`` and ``feedback``, the
    singular pieces' feedback test is made again on the piece itself (the middle half of the
    piece, as `detect_control` does: the transcription smears the junction with the boundary)."""
    if not intervals:
        return cs
    cs = _cut(cs, intervals, min_length)
    f = feedback() if callable(feedback) and u is not None and any(a.kind == "singular" for a in cs.arcs) else None
    if f is not None:
        for a in cs.arcs:
            if a.kind == "singular" and a.feedback_rms is not None:
                ia, ib = int(np.searchsorted(edges, a.t0 - 1e-12)), int(np.searchsorted(edges, a.t1 - 1e-12))
                q = slice(ia + (ib - ia) // 4, ib - (ib - ia) // 4)
                d = (u[q] - np.asarray(f, float)[q]) / (0.5 * width)
                a.feedback_rms = float(np.sqrt(np.mean(d * d))) if d.size else None
    return cs


def _cut(cs: ControlStructure, intervals: list[tuple[float, float]], min_length: float) -> ControlStructure:
    arcs: list[ControlArc] = []
    for arc in cs.arcs:
        pieces = [(arc.t0, arc.t1)]
        for a, b in intervals:
            pieces = [p for lo, hi in pieces for p in ((lo, min(hi, a)), (max(lo, b), hi)) if p[1] > p[0]]
        for lo, hi in pieces:
            arcs.append(dataclasses.replace(arc, t0=lo, t1=hi))
    for a, b in intervals:
        arcs.append(ControlArc("boundary", a, b, t0_source="path constraint", t1_source="path constraint"))
    arcs.sort(key=lambda x: x.t0)
    kept: list[ControlArc] = []
    for arc in arcs:
        if arc.kind != "boundary" and arc.t1 - arc.t0 < min_length and len(arcs) > 1:
            nb = [x for x in (kept[-1] if kept else None,) if x is not None and x.kind == "boundary"]
            if nb:
                nb[0].t1 = arc.t1
                continue
            nxt = arcs[arcs.index(arc) + 1] if arcs.index(arc) + 1 < len(arcs) else None
            if nxt is not None and nxt.kind == "boundary":
                nxt.t0 = arc.t0
                continue
        if kept and kept[-1].kind == arc.kind and arc.kind != "boundary":
            kept[-1].t1 = arc.t1
            continue
        kept.append(arc)
    return dataclasses.replace(cs, arcs=kept)
