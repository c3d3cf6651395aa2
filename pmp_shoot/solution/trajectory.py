"""The dense trajectory of an extremal: x(t), lambda(t), u(t) and the switching functions phi(t) at
any times of [0, t_f] (what `Extremal.state`, ``costate``, ``control`` and ``switching_functions``
return).

`segments_of(ext, flow)` gives the segments an `Extremal` was shot on, each from its own recorded
start value: a multiple-shooting extremal's ``extra["node_values"]`` at ``extra["node_fractions"]``,
a bang-singular or regularized one's ``extra["segments"]`` with their control modes, otherwise the
one segment from (x(0), lambda(0)).  The dense trajectory is then the one the solver converged on,
segment by segment, not a re-integration from y(0) that drifts from it on a sensitive extremal.
A recorded segment keeps its modes only; the branch signs it started from and which events it
located (`pmp_shoot.shooting.assembly.ArcMode`) are read from the extremal's arcs and switching
times: a bang control takes the sign of its value on the arc at the segment's start (a junction
after a singular arc has phi = 0 there, where the state's sign is no answer), and its events are
located where it switches inside the segment.

`DenseTrajectory(flow, segments)` integrates each segment with the compiled flow (every event
located) and keeps y = (x, lambda) at knots that include every event time; between two knots y is
the cubic Hermite interpolant of the values and of the field F(y) (the control branch of the
interval on both ends: y' jumps at an event, y does not).  The interpolation error is measured at
the midpoint of every interval, integrated in the same pass, and an interval above ``tol`` (relative
to 1 + |y|) is split until none is: ``interpolation_error`` records the largest midpoint error left.
The controls and switching functions at t are the flow's maximizing controls at y(t) on the branch
(and mode) in force there, so they are exact functions of the interpolated y.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import InputError, PmpError
from ..flow.flow import HamiltonianFlow
from ..problem.codegen import MODE_REGULARIZED, MODE_SINGULAR

#: the largest midpoint error of the interpolant, relative to 1 + |y|
TOL = 1e-11
#: knots of the first pass over [0, t_f] (shared among the segments by duration)
START_KNOTS = 256
#: passes of refinement (each one integration per segment)
MAX_PASSES = 8
#: times beyond [0, t_f] by less than this (relative to max(1, t_f)) are rounding, taken at the end
TIME_SLACK = 1e-12


@dataclass(frozen=True)
class SegmentMode:
    """How the flow runs on a recorded segment (the fields of `pmp_shoot.shooting.assembly.ArcMode`,
    which lives in a layer above this one): modes per control, start branch signs per event (0 or
    None: from the state), event location per control (None: all)."""

    mode: tuple[int, ...] | None = None
    sigma0: tuple[int, ...] | None = None
    detect: tuple[bool, ...] | None = None
    boundary: int | None = None      # the path constraint of a boundary arc (its closed-loop flow)


@dataclass(frozen=True)
class RecordedSegment:
    """One piece of a recorded extremal: [t0, t1], its start y = (x, lambda), how the flow runs on it
    (the fields `pmp_shoot.solution.measure.trajectory` reads from a shooting segment)."""

    t0: float
    t1: float
    y0: np.ndarray
    arc: SegmentMode = SegmentMode()


def _vector(value: Any, size: int, what: str) -> np.ndarray:
    try:
        v = np.asarray(value, dtype=float).ravel()
    except (TypeError, ValueError):
        raise InputError(f"the extremal's {what} must be numbers") from None
    if v.shape != (size,) or not np.all(np.isfinite(v)):
        raise InputError(f"the extremal's {what} must be {size} finite numbers, got {np.asarray(value).tolist()}")
    return v


def _arc_at(ext: Any, t: float, tol: float):
    """The arc of ``ext`` that starts at or contains ``t`` (None if it has no arcs)."""
    for a in ext.arcs:
        if a.t1 > t + tol:
            return a
    return ext.arcs[-1] if ext.arcs else None


def _segment_mode(ext: Any, flow: HamiltonianFlow, rec: Mapping[str, Any], t0: float, t1: float) -> SegmentMode:
    """The flow configuration of a recorded segment with control modes (module docstring)."""
    mode = rec.get("mode")
    if mode is None:
        return SegmentMode()
    try:
        mode = tuple(int(v) for v in mode)
    except (TypeError, ValueError):
        raise InputError(f"malformed segment modes in the extremal: {mode!r}") from None
    if len(mode) != flow.m:
        raise InputError(f"a recorded segment has {len(mode)} control modes, the problem has {flow.m} controls")
    boundary = rec.get("boundary")
    if boundary is not None:
        cons = getattr(flow.problem, "path_constraints", ())
        if not (isinstance(boundary, int) and not isinstance(boundary, bool) and 0 <= boundary < len(cons)):
            raise InputError(f"a recorded segment is on the boundary of path constraint {boundary!r}; the problem "
                             f"has {len(cons)}")
    if rec.get("sigma0") is not None and rec.get("detect") is not None:
        return SegmentMode(mode, tuple(int(s) for s in rec["sigma0"]), tuple(bool(d) for d in rec["detect"]), boundary)
    tol = 1e-9 * max(1.0, float(ext.tf))
    arc = _arc_at(ext, t0, tol)
    names = flow.problem.control_names
    sigma = [0] * flow.ne
    detect = []
    for j, md in enumerate(mode):
        events = flow.control_events(j)
        inside = any(t0 + tol < float(s) < t1 - tol for s in (ext.switching_times or {}).get(names[j], []))
        if md == MODE_SINGULAR:
            for e in events:
                sigma[e] = 1
            detect.append(False)
        elif md == MODE_REGULARIZED:
            detect.append(False)
        elif flow.law_kinds[j] == "bang":
            value = arc.u[j] if arc is not None and j < len(arc.u) else None
            if value is not None and events:
                if math.isclose(value, flow.hi[j], rel_tol=1e-9, abs_tol=1e-12):
                    sigma[events[0]] = 1
                elif math.isclose(value, flow.lo[j], rel_tol=1e-9, abs_tol=1e-12):
                    sigma[events[0]] = -1
            detect.append(inside)
        else:                       # a smooth control is always free: its saturations located
            detect.append(True)
    return SegmentMode(mode, tuple(sigma), tuple(detect))


def segments_of(ext: Any, flow: HamiltonianFlow) -> list[RecordedSegment]:
    """The segments ``ext`` was shot on, each from its recorded start value (module docstring)."""
    n = flow.n
    tf = float(ext.tf)
    if not (math.isfinite(tf) and tf >= 0):
        raise InputError(f"the extremal's t_f must be a finite number >= 0, got {ext.tf!r}")
    x0 = _vector(ext.state0 if len(ext.state0) else np.where(np.isnan(flow.x0), 0.0, flow.x0), n, "state0")
    y0 = np.concatenate([x0, _vector(ext.costate0, n, "costate0")])
    extra = ext.extra or {}
    if extra.get("segments"):
        out = []
        for k, rec in enumerate(extra["segments"]):
            try:
                a, b = float(rec["t0"]), float(rec["t1"])
            except (KeyError, TypeError, ValueError):
                raise InputError(f"malformed segment {k + 1} in the extremal: {rec!r}") from None
            out.append(RecordedSegment(a, b, _vector(rec.get("y0"), 2 * n, f"segment {k + 1} start"),
                                       _segment_mode(ext, flow, rec, a, b)))
        return out
    if extra.get("node_values"):
        fr = np.asarray(extra.get("node_fractions", []), dtype=float)
        nodes = extra["node_values"]
        if fr.ndim != 1 or fr.size != len(nodes) + 2 or fr[0] != 0.0 or fr[-1] != 1.0 or np.any(np.diff(fr) <= 0):
            raise InputError(f"the extremal's node_fractions {fr.tolist()} do not fit its {len(nodes)} node values")
        starts = [y0] + [_vector(v, 2 * n, f"node value {k + 1}") for k, v in enumerate(nodes)]
        return [RecordedSegment(float(a * tf), float(b * tf), y) for a, b, y in zip(fr[:-1], fr[1:], starts)]
    return [RecordedSegment(0.0, tf, y0)]


class _Piece:
    """One segment's knots, values, fields and events (the interpolant's data)."""

    def __init__(self, flow: HamiltonianFlow, seg: RecordedSegment, knots: int, tol: float) -> None:
        self.t0, self.t1 = float(seg.t0), float(seg.t1)
        self.mode = seg.arc.mode
        a = seg.arc
        self.flow = flow = flow.for_arc(a.boundary)
        dur = self.t1 - self.t0
        if not dur >= 0:
            raise InputError(f"a segment of the extremal ends before it starts ([{self.t0:g}, {self.t1:g}])")
        sigma0 = None if a.sigma0 is None or not any(a.sigma0) else a.sigma0

        def run(end: float, t_eval=None):
            return flow(seg.y0, 0.0, end, t_eval=t_eval, sigma0=sigma0, mode=a.mode, detect=a.detect)

        first = run(dur)
        #: where the integration stopped short of t1 (None: it reached t1), and why
        self.failure: str | None = None if first.converged else first.reason
        reach = dur if first.converged else max(0.0, float(first.t))
        self.reach = self.t0 + reach
        self.sigma_start = np.asarray(first.sigma_start, dtype=np.int64).copy()
        self.event_t = np.array([s.t for s in first.switches if s.t <= reach], dtype=float)
        self.event_i = np.array([s.event for s in first.switches if s.t <= reach], dtype=np.int64)
        grid = np.linspace(0.0, reach, max(2, int(math.ceil(knots * reach / dur)) if dur > 0 else 2) + 1)
        if self.event_t.size:
            close = np.min(np.abs(grid[:, None] - self.event_t[None, :]), axis=1) <= 1e-13 * max(1.0, dur)
            grid = grid[~close | (grid == 0.0) | (grid == reach)]
        s = np.unique(np.concatenate([grid, np.clip(self.event_t, 0.0, reach)]))
        self.error = math.inf
        for _ in range(MAX_PASSES):
            if s.size < 2:                          # a segment of zero length
                s = np.array([0.0, reach])
            mids = 0.5 * (s[:-1] + s[1:])
            te = np.empty(2 * s.size - 1)
            te[0::2], te[1::2] = s, mids
            r = run(reach, te)
            ok = np.all(np.isfinite(r.y_eval), axis=1)
            if not np.all(ok):                      # the failure came earlier on this pass: keep what integrated
                last = int(np.argmin(ok)) - 1
                keep = (last + 2) // 2 if last >= 0 else 0
                if keep < 2:
                    raise PmpError(f"the extremal cannot be integrated from t = {self.t0:.10g}: "
                                   f"{r.reason if not r.converged else 'non-finite values'}")
                s, mids, te = s[:keep], mids[:keep - 1], te[:2 * keep - 1]
                self.failure = self.failure or r.reason
                self.reach = self.t0 + float(s[-1])
                r_y = r.y_eval[:2 * keep - 1]
            else:
                r_y = r.y_eval
            Y, Ym = r_y[0::2], r_y[1::2]
            Fa, Fb = self._fields(flow, Y, r.branches_at(mids))
            h = np.diff(s)[:, None]
            guess = 0.5 * (Y[:-1] + Y[1:]) + 0.125 * h * (Fa - Fb)
            err = np.max(np.abs(Ym - guess) / (1.0 + np.abs(Ym)), axis=1) if len(Ym) else np.zeros(0)
            self.s, self.Y, self.Fa, self.Fb = s, Y, Fa, Fb
            self.error = float(err.max()) if err.size else 0.0
            bad = err > tol
            if not np.any(bad):
                break
            s = np.unique(np.concatenate([s, mids[bad]]))
        self.reach = self.t0 + float(self.s[-1])

    def _fields(self, flow: HamiltonianFlow, Y: np.ndarray, S: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """F at both ends of every interval, on the interval's branch (one field evaluation per
        knot where the branch does not change)."""
        k = len(S)
        Fa, Fb = np.empty((k, Y.shape[1])), np.empty((k, Y.shape[1]))
        for i in range(k):
            if i and np.array_equal(S[i], S[i - 1]):
                Fa[i] = Fb[i - 1]
            else:
                Fa[i] = flow.field(Y[i], S[i], self.mode)
            Fb[i] = flow.field(Y[i + 1], S[i], self.mode)
        return Fa, Fb

    def y(self, tau: np.ndarray) -> np.ndarray:
        """y at local times tau in [0, t1 - t0] (cubic Hermite between knots)."""
        s = self.s
        i = np.clip(np.searchsorted(s, tau, side="right") - 1, 0, len(s) - 2)
        h = s[i + 1] - s[i]
        with np.errstate(invalid="ignore", divide="ignore"):
            x = np.where(h > 0, (tau - s[i]) / np.where(h > 0, h, 1.0), 0.0)
        x2, x3 = x * x, x * x * x
        h00, h10, h01, h11 = 2 * x3 - 3 * x2 + 1, x3 - 2 * x2 + x, -2 * x3 + 3 * x2, x3 - x2
        return (h00[:, None] * self.Y[i] + (h10 * h)[:, None] * self.Fa[i] + h01[:, None] * self.Y[i + 1]
                + (h11 * h)[:, None] * self.Fb[i])

    def branches(self, tau: np.ndarray) -> np.ndarray:
        """The branch signs in force at local times tau (those after an event hold for times after it)."""
        S = np.tile(self.sigma_start, (len(tau), 1))
        sigma = self.sigma_start.copy()
        for t, e in zip(self.event_t, self.event_i):
            sigma[e] *= -1
            S[tau > t] = sigma
        return S


class DenseTrajectory:
    """y = (x, lambda), u and phi of an extremal at any times of [0, t_f] (module docstring).

    Args:
        flow: the flow of the extremal's problem at its parameters.
        segments: the segments (`segments_of`), consecutive from 0 to t_f.
        tol: the largest midpoint error of the interpolant, relative to 1 + |y|.
    """

    def __init__(self, flow: HamiltonianFlow, segments: Sequence[RecordedSegment], tol: float = TOL) -> None:
        if not segments:
            raise InputError("an extremal needs at least one segment")
        self.flow = flow
        self.n, self.m = flow.n, flow.m
        self.tf = float(segments[-1].t1)
        total = max(self.tf, 1e-300)
        self.pieces = [_Piece(flow, sg, int(math.ceil(START_KNOTS * (sg.t1 - sg.t0) / total)) if self.tf > 0 else 2,
                              tol) for sg in segments]
        self.starts = np.array([p.t0 for p in self.pieces])
        #: the largest midpoint error of the interpolant left (relative to 1 + |y|)
        self.interpolation_error = max(p.error for p in self.pieces)
        #: why the integration of a segment stopped short of its end (None: every segment integrated)
        self.failure = next((f"at t = {p.reach:.10g}: {p.failure}" for p in self.pieces if p.failure), None)

    def valid(self, t: Any) -> np.ndarray:
        """Whether each of the times ``t`` (in [0, t_f]) lies where the integration went (all of them
        unless a segment's integration stopped short: ``failure`` says where and why)."""
        flat, shape = self.times(t, partial=True)
        seg = self._locate(flat)
        reach = np.array([p.reach for p in self.pieces])[seg]
        return (flat <= reach + TIME_SLACK * max(1.0, self.tf)).reshape(shape)

    @property
    def knots(self) -> int:
        """How many knots the interpolant holds (all segments)."""
        return int(sum(p.s.size for p in self.pieces))

    def times(self, t: Any, partial: bool = False) -> tuple[np.ndarray, tuple[int, ...]]:
        """``t`` as a flat float array checked to lie in [0, t_f] (InputError otherwise) and, unless
        ``partial``, where the integration went (PmpError otherwise), and its shape."""
        try:
            arr = np.asarray(t, dtype=float)
        except (TypeError, ValueError):
            raise InputError(f"times must be numbers, got {type(t).__name__}") from None
        flat = arr.ravel()
        if not np.all(np.isfinite(flat)):
            raise InputError("times must be finite numbers")
        slack = TIME_SLACK * max(1.0, self.tf)
        if flat.size and (flat.min() < -slack or flat.max() > self.tf + slack):
            bad = flat[(flat < -slack) | (flat > self.tf + slack)][0]
            raise InputError(f"t = {bad:.10g} lies outside the extremal's [0, t_f] = [0, {self.tf:.10g}]")
        flat = np.clip(flat, 0.0, self.tf)
        if self.failure is not None and not partial:
            seg = self._locate(flat)
            reach = np.array([p.reach for p in self.pieces])[seg]
            over = flat > reach + slack
            if np.any(over):
                raise PmpError(f"the extremal's integration stopped {self.failure}: no trajectory at "
                               f"t = {flat[over][0]:.10g}")
        return flat, arr.shape

    def _locate(self, t: np.ndarray) -> np.ndarray:
        """The segment of each time: [t0, t1) of every segment, the last one closed."""
        return np.clip(np.searchsorted(self.starts, t, side="right") - 1, 0, len(self.pieces) - 1)

    def evaluate(self, t: Any) -> dict[str, np.ndarray]:
        """At times ``t`` (any shape): ``y`` (shape t.shape + (2n,)), the controls ``u`` and the
        switching functions ``phi`` (t.shape + (m,)); InputError for a time outside [0, t_f]."""
        flat, shape = self.times(t)
        k = flat.size
        Y, U, PHI = np.empty((k, 2 * self.n)), np.empty((k, self.m)), np.empty((k, self.m))
        seg = self._locate(flat)
        for j, p in enumerate(self.pieces):
            rows = np.flatnonzero(seg == j)
            if not rows.size:
                continue
            tau = np.clip(flat[rows] - p.t0, 0.0, p.t1 - p.t0)
            Y[rows] = p.y(tau)
            g = p.flow.grid(Y[rows], p.branches(tau), p.mode)
            U[rows], PHI[rows] = g["u"], g["phi"]
        return {"y": Y.reshape(shape + (2 * self.n,)), "u": U.reshape(shape + (self.m,)),
                "phi": PHI.reshape(shape + (self.m,))}

    def y(self, t: Any) -> np.ndarray:
        """y = (x, lambda) at times ``t``: shape t.shape + (2n,)."""
        flat, shape = self.times(t)
        Y = np.empty((flat.size, 2 * self.n))
        seg = self._locate(flat)
        for j, p in enumerate(self.pieces):
            rows = np.flatnonzero(seg == j)
            if rows.size:
                Y[rows] = p.y(np.clip(flat[rows] - p.t0, 0.0, p.t1 - p.t0))
        return Y.reshape(shape + (2 * self.n,))


def flow_of(ext: Any, problem: Any) -> HamiltonianFlow:
    """The flow of ``problem`` at the extremal's parameters (eps, the regularization parameter a
    regularized extremal records among them, passed to the flow)."""
    params = dict(ext.parameters or {})
    eps = params.get("eps")
    if "eps" not in problem.parameter_names:
        params.pop("eps", None)
    else:
        eps = None
    eps = eps if eps is not None else (ext.extra or {}).get("eps")
    segs = (ext.extra or {}).get("segments") or []
    regularized = any(MODE_REGULARIZED in (s.get("mode") or ()) for s in segs)
    return HamiltonianFlow(problem, params, eps=float(eps) if regularized and eps is not None else None)


__all__ = ["DenseTrajectory", "RecordedSegment", "SegmentMode", "flow_of", "segments_of"]
