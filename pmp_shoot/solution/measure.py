"""The necessary conditions, measured along an extremal re-integrated from its segments.

`measure(flow, segments)` integrates each segment (start value and flow configuration as the
shooting formulation describes it, `pmp_shoot.shooting.formulations.Segment`) with every event
located, on a grid of ``npoints`` times, and measures:

- ``hamiltonian_drift``: max |H - H_ref| on the grid, H_ref = 0 for a free t_f (H = lambda . f - L,
  lambda_0 = -1: for minimum time this is max |lambda . f - 1|), H(0) for a fixed t_f;
- ``terminal_error``: |x(t_f) - x_f| over the fixed final components (integrating from the last
  segment's start), and the terminal conditions (transversality, manifold) in ``checks``;
- ``continuity_defect``: max |y(end of a segment) - y(start of the next)|;
- ``maximum_condition``: the worst violation of the maximum condition on the grid: phi_j where a
  bang or saturated control sits at its lower bound, -phi_j at its upper bound, |phi_j| where a
  smooth control is interior (<= 0 up to noise; singular and regularized controls excluded);
- ``cost``: g(x(t_f)) + int L dt, the integral by Gauss-Legendre quadrature (8 points) on
  sub-intervals between events (L is smooth there), accurate to the integration's tolerance.

It also builds the arcs (maximal intervals of constant control kinds and bang values) from the
events, with switches of different controls closer than ``MERGE_TOL`` t_f reported as one
instant.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from types import SimpleNamespace

import numpy as np

from ..flow.flow import HamiltonianFlow, Switch
from ..problem.codegen import MODE_REGULARIZED, MODE_SINGULAR
from .extremal import Arc

#: switches of different controls closer than this (relative to max(1, t_f)) are one instant
MERGE_TOL = 1e-8
_GL_X, _GL_W = np.polynomial.legendre.leggauss(8)


@dataclass
class Trajectory:
    """An extremal integrated segment by segment."""

    converged: bool
    reason: str
    t: np.ndarray
    y: np.ndarray
    switches: list[Switch]
    sigma_start: np.ndarray
    end: np.ndarray
    continuity_defect: float
    segment_of: np.ndarray          # index of the segment of each grid time
    sigmas: list[tuple[float, np.ndarray]]   # (time, branch signs from then on)


def trajectory(flow: HamiltonianFlow, segments: Sequence, npoints: int = 2001) -> Trajectory:
    """Integrate the segments (event-driven) on a grid of ``npoints`` times over [0, t_f]."""
    tf = float(segments[-1].t1)
    t = np.linspace(0.0, tf, npoints)
    Y = np.full((npoints, flow.ny), np.nan)
    seg_of = np.zeros(npoints, dtype=np.int64)
    switches: list[Switch] = []
    sigmas: list[tuple[float, np.ndarray]] = []
    defect = 0.0
    ok, msg = True, "ok"
    end = np.asarray(segments[0].y0, float)
    sigma_prev = None
    sigma_start = None
    group = 0
    last = len(segments) - 1
    for k, sg in enumerate(segments):
        ta, tb = float(sg.t0), float(sg.t1)
        mask = (t >= ta) & ((t < tb) | (k == last))
        seg_of[mask] = k
        te = np.clip(t[mask] - ta, 0.0, tb - ta)
        a = sg.arc
        b = boundary_of(a)
        res = flow.for_arc(b)(sg.y0, 0.0, tb - ta, t_eval=te, sigma0=a.sigma0, mode=a.mode, detect=a.detect)
        if b is not None:       # the boundary arc's flow: its branch signs and events in this flow's numbering
            res = _in_problem_events(flow, b, res, sigma_prev)
        Y[mask] = res.y_eval
        if sigma_start is None:
            sigma_start = res.sigma_start
        elif sigma_prev is not None and not np.array_equal(res.sigma_start, sigma_prev):
            changed = np.flatnonzero(res.sigma_start != sigma_prev)
            group += 1
            for e in changed:
                c = int(flow.event_control[e])
                switches.append(Switch(ta, int(e), c, flow.problem.control_names[c], flow.event_kind[e],
                                       math.nan, group, len(changed) > 1))
        sigmas.append((ta, res.sigma_start.copy()))
        for sw in res.switches:
            switches.append(sw._replace(t=sw.t + ta, group=sw.group + group))
        group = max([s.group for s in switches], default=group)
        sigma_prev = res.sigma_end
        if not res.converged:
            ok, msg = False, f"segment {k + 1}: {res.reason}"
            break
        end = res.y
        if k < last:     # against the value before a junction's costate jump, where there is one
            nxt = segments[k + 1]
            before = getattr(nxt, "y_before", None)
            defect = max(defect, float(np.max(np.abs(res.y - (nxt.y0 if before is None else before)))))
    return Trajectory(ok, msg, t, Y, merge_simultaneous(switches, tf), np.asarray(sigma_start), end, defect,
                      seg_of, sigmas)


def _in_problem_events(flow: HamiltonianFlow, boundary: int, res, sigma_prev: np.ndarray | None):
    """The result of a boundary arc's flow with its branch signs and switches renumbered as this
    flow's events (the determined control's events keep their signs from before the arc)."""
    keep = flow.boundary_events(boundary)
    base = np.zeros(flow.ne, dtype=np.int64) if sigma_prev is None else np.asarray(sigma_prev, dtype=np.int64)

    def expand(sig: np.ndarray) -> np.ndarray:
        out = base.copy()
        out[keep] = sig
        return out

    return SimpleNamespace(y=res.y, y_eval=res.y_eval, converged=res.converged, reason=res.reason,
                           sigma_start=expand(res.sigma_start), sigma_end=expand(res.sigma_end),
                           switches=[sw._replace(event=int(keep[sw.event])) for sw in res.switches])


def merge_simultaneous(switches: list[Switch], tf: float, tol: float = MERGE_TOL) -> list[Switch]:
    """Events within ``tol * max(1, t_f)`` of each other made one instant.

    In a cluster closer than that, an event that happens an even number of times does not happen
    at all (a flicker of phi ~ 0 at a shooting node, for example), one that happens an odd
    number of times happens once; the survivors form one group, marked simultaneous when there
    are several.
    """
    out: list[Switch] = []
    k = 0
    while k < len(switches):
        j = k
        while j + 1 < len(switches) and switches[j + 1].t - switches[k].t <= tol * max(1.0, tf):
            j += 1
        cluster = switches[k:j + 1]
        first: dict[int, Switch] = {}
        count: dict[int, int] = {}
        for sw in cluster:
            first.setdefault(sw.event, sw)
            count[sw.event] = count.get(sw.event, 0) + 1
        keep = [first[e] for e in first if count[e] % 2 == 1]
        group = cluster[0].group
        for sw in keep:
            out.append(sw._replace(group=group, simultaneous=len(keep) > 1))
        k = j + 1
    return out


def boundary_of(arc: object) -> int | None:
    """The path constraint whose boundary arc a segment runs on (None: off the boundary)."""
    return getattr(arc, "boundary", None)


def _kinds(flow: HamiltonianFlow, sigma: np.ndarray, mode: Sequence[int] | None,
           boundary: int | None = None) -> tuple[list, list[str]]:
    """Per control: its constant value (None if it varies) and its kind, on a branch sigma (on a
    boundary arc the control it determines is "boundary", the others by the arc's flow)."""
    u: list[float | None] = []
    kinds: list[str] = []
    determined = None if boundary is None else flow.boundary_arc(boundary).control
    fl = flow.for_arc(boundary)
    if boundary is not None:
        sigma = np.asarray(sigma)[flow.boundary_events(boundary)]
    for j in range(len(flow.law_kinds)):
        md = 0 if mode is None else int(mode[j])
        if j == determined:
            u.append(None)
            kinds.append("boundary")
        elif md == MODE_SINGULAR:
            u.append(None)
            kinds.append("singular")
        elif md == MODE_REGULARIZED:
            u.append(None)
            kinds.append("smooth")
        else:
            value, arc = fl.branch(j, sigma)
            u.append(value)
            kinds.append(arc)
    return u, kinds


def arcs_of(flow: HamiltonianFlow, tr: Trajectory, segments: Sequence) -> list[Arc]:
    """Arcs between consecutive event instants and segment-mode changes."""
    names = flow.problem.control_names
    tf = float(segments[-1].t1)
    sigma = np.array(tr.sigma_start, dtype=np.int64)
    cuts: list[tuple[float, str, object]] = []
    for sw in tr.switches:
        cuts.append((sw.t, "event", sw))
    for k, sg in enumerate(segments[1:], start=1):
        if (sg.arc.mode, boundary_of(sg.arc)) != (segments[k - 1].arc.mode, boundary_of(segments[k - 1].arc)):
            cuts.append((float(sg.t0), "mode", k))
    cuts.sort(key=lambda c: c[0])
    arcs: list[Arc] = []
    t_prev = 0.0
    seg = 0
    i = 0
    while True:
        t_next = cuts[i][0] if i < len(cuts) else tf
        u, kinds = _kinds(flow, sigma, segments[seg].arc.mode, boundary_of(segments[seg].arc))
        if t_next > t_prev or not arcs:
            arcs.append(Arc(t_prev, t_next, u, dict(zip(names, kinds))))
        if i >= len(cuts):
            break
        t_c = cuts[i][0]
        while i < len(cuts) and cuts[i][0] - t_c <= MERGE_TOL * max(1.0, tf):
            _, what, obj = cuts[i]
            if what == "event":
                sigma[obj.event] *= -1
            else:
                seg = int(obj)
            i += 1
        t_prev = t_c
    # merge neighbours that ended up identical (a mode cut that changes nothing)
    merged: list[Arc] = []
    for a in arcs:
        if merged and merged[-1].u == a.u and merged[-1].kinds == a.kinds:
            merged[-1].t1 = a.t1
        else:
            merged.append(a)
    return merged


def quadrature_cost(flow: HamiltonianFlow, segments: Sequence, tr: Trajectory, pieces_per_unit: float = 40.0
                    ) -> float:
    """int_0^{t_f} L dt by 8-point Gauss-Legendre on sub-intervals between events."""
    pr = flow.problem
    if pr.lagrange.is_number:
        return float(pr.lagrange) * float(segments[-1].t1)
    total = 0.0
    for sg in segments:
        ta, tb = float(sg.t0), float(sg.t1)
        cuts = sorted({ta, tb, *[s.t for s in tr.switches if ta < s.t < tb]})
        nodes = []
        weights = []
        for a, b in zip(cuts[:-1], cuts[1:]):
            m = max(1, int(math.ceil((b - a) * pieces_per_unit)))
            edges = np.linspace(a, b, m + 1)
            for c, d in zip(edges[:-1], edges[1:]):
                nodes.append(0.5 * (c + d) + 0.5 * (d - c) * _GL_X)
                weights.append(0.5 * (d - c) * _GL_W)
        tq = np.concatenate(nodes) if nodes else np.empty(0)
        wq = np.concatenate(weights) if weights else np.empty(0)
        a = sg.arc
        fl = flow.for_arc(boundary_of(a))
        order = np.argsort(tq)
        r = fl(sg.y0, 0.0, tb - ta, t_eval=tq[order] - ta, sigma0=a.sigma0, mode=a.mode, detect=a.detect)
        if not r.converged:
            return math.nan
        # the branch at each node: from the events of this segment
        S = r.branches_at(tq[order] - ta)
        g = fl.grid(r.y_eval, S, a.mode)
        total += float(np.dot(wq[order], g["L"]))
    return total


def measure(flow: HamiltonianFlow, segments: Sequence, nu: np.ndarray | None = None, npoints: int = 2001
            ) -> dict:
    """The necessary conditions along the extremal of ``segments`` (see the module docstring)."""
    tr = trajectory(flow, segments, npoints)
    arcs = arcs_of(flow, tr, segments)
    ok = np.all(np.isfinite(tr.y), axis=1)
    t, Y = tr.t[ok], tr.y[ok]
    # branch signs on the grid, from the arcs' event instants
    S = np.tile(tr.sigma_start, (len(t), 1))
    sigma = tr.sigma_start.copy()
    for sw in tr.switches:
        sigma[sw.event] *= -1
        S[t > sw.t] = sigma
    seg = tr.segment_of[ok]
    H = np.empty(len(t))
    viol = np.full(len(t), -np.inf)
    for k, sg in enumerate(segments):
        rows = seg == k
        if not np.any(rows):
            continue
        b = boundary_of(sg.arc)
        fl = flow.for_arc(b)
        g = fl.grid(Y[rows], S[rows] if b is None else S[rows][:, flow.boundary_events(b)], sg.arc.mode)
        H[rows] = g["H"]
        mode = sg.arc.mode
        V = fl.maximum_violation(Y[rows], g["u"])
        determined = None if boundary_of(sg.arc) is None else flow.boundary_arc(boundary_of(sg.arc)).control
        for j, law_kind in enumerate(flow.law_kinds):
            if (mode is not None and mode[j] != 0) or j == determined:
                continue
            v = V[:, j]
            if law_kind == "bang":      # interior values of a bang control: a singular arc, not tested here
                uj = g["u"][:, j]
                v = np.where((uj >= flow.hi[j]) | (uj <= flow.lo[j]), v, -np.inf)
            viol[rows] = np.maximum(viol[rows], v)
    tf_free = flow.problem.tf_free
    H_ref = 0.0 if tf_free else (float(H[0]) if len(H) else 0.0)
    drift = float(np.max(np.abs(H - H_ref))) if len(H) else math.inf
    worst = float(np.max(viol)) if len(viol) else math.inf
    fixed = ~np.array(flow.problem.final_free)
    term = float(np.linalg.norm(tr.end[:flow.n][fixed] - flow.xf[fixed])) if tr.converged else math.inf
    g_t, _, _ = flow.terminal(tr.end, nu)
    kinds = flow.terminal_kinds
    checks = {"terminal": [{"label": lab, "kind": k, "residual": float(v)}
                           for lab, k, v in zip(flow.terminal_labels, kinds, g_t)],
              "transversality": float(max([abs(v) for k, v in zip(kinds, g_t) if k == "transversality"],
                                          default=0.0)),
              "hamiltonian_reference": H_ref}
    leg = flow.legendre(Y) if len(t) else None
    if leg is not None:
        k = np.unravel_index(int(np.argmax(leg)), leg.shape)
        checks["legendre"] = {"max": float(leg[k]), "t": float(t[k[0]]),
                              "control": flow.problem.control_names[flow.kernels.LEGENDRE_CONTROLS[k[1]]]}
    cost = quadrature_cost(flow, segments, tr) + flow.mayer(tr.end) if tr.converged else math.nan
    return {"trajectory": tr, "arcs": arcs, "hamiltonian_drift": drift, "terminal_error": term,
            "continuity_defect": tr.continuity_defect, "maximum_condition": worst, "cost": cost,
            "checks": checks}


def symmetry_report(arcs: list[Arc], tf: float) -> dict:
    """Time-reversal symmetry about t_f/2: xi_k vs xi_{N+1-k} and the controls' parity."""
    xi = np.array([a.duration for a in arcs])
    if len(xi) == 0 or any(v is None for a in arcs for v in a.u):
        return {}
    dev = float(np.max(np.abs(xi - xi[::-1])))
    U = np.array([a.u for a in arcs], dtype=float)
    parity = []
    for i in range(U.shape[1]):
        same = bool(np.all(U[:, i] == U[::-1, i]))
        flip = bool(np.all(U[:, i] == -U[::-1, i]))
        parity.append("even" if same else ("odd" if flip else "none"))
    return {"max_duration_asymmetry": dev, "control_parity": parity,
            "midpoint_switch": bool(np.any(np.isclose([a.t1 for a in arcs[:-1]], tf / 2, atol=1e-8)))}
