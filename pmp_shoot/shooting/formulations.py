"""Shooting functions: unknown layouts and pieces on the one assembly (`assembly.Assembly`).

- `MultipleShooting`: event-driven shooting with nodes at fixed fractions s_k of t_f (one
  segment: simple shooting).  Unknowns (initial unknowns, t_f if free, nu, node values); the
  controls follow the maximum condition, every event located by the flow, so the structure is
  free to change.  With an `ArcMode` whose modes regularize a control, the same function shoots
  the regularized problem (`pmp_shoot.singular.regularization`).
- `SwitchingTimeShooting`: a known bang-bang structure, the switching times as unknowns
  (lambda(0), tau_1..tau_J, t_f), with phi_{i_j}(y(tau_j)) = 0 at every switch; no event
  location, so the Jacobian is smooth and far better conditioned than simple shooting's on the
  underwater vehicle (7e3 against 9e6).  Each control's own switches must stay ordered; events of
  different controls may cross (the flow of a control-affine system is C^1 in the switching
  times across such a crossing).

Both are callables ``shoot(z, jacobian=True) -> (S, dS/dz)`` with ``size`` and ``unknowns``, and
describe their trajectory (`segments`) so that an `Extremal` can be re-integrated and measured.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..errors import InputError, ShootingError, float_vector
from ..flow.flow import HamiltonianFlow
from .assembly import ArcMode, Assembly, Condition, Layout, Piece


@dataclass
class Segment:
    """One piece of a trajectory: [t0, t1], its start y, how the flow runs on it."""

    t0: float
    t1: float
    y0: np.ndarray
    arc: ArcMode = field(default_factory=ArcMode)


class Formulation:
    """Common unknown handling: the initial unknowns, t_f, nu (subclasses add the rest)."""

    flow: HamiltonianFlow
    assembly: Assembly

    @property
    def layout(self) -> Layout:
        return self.assembly.layout

    @property
    def unknowns(self) -> int:
        return self.layout.size

    @property
    def size(self) -> int:
        return self.assembly.rows(self.pieces(np.zeros(self.unknowns), probe=True))

    def pieces(self, z: np.ndarray, probe: bool = False) -> list[Piece]:  # pragma: no cover
        raise NotImplementedError

    def check_unknowns(self, z: np.ndarray) -> np.ndarray:
        """``z`` as a float array of shape ``(unknowns,)``; InputError (with the actual shape) otherwise:
        a vector of another length is refused, never cut or padded."""
        return float_vector(z, self.unknowns, f"the unknowns of {type(self).__name__}",
                            f" for problem {self.flow.problem.name}")

    def __call__(self, z: np.ndarray, jacobian: bool = False):
        z = self.check_unknowns(z)
        ev = self.assembly.evaluate(z, self.pieces(z), jacobian=jacobian)
        return (ev.residual, ev.jacobian) if jacobian else ev.residual

    def initial_point(self, z: np.ndarray) -> np.ndarray:
        """y(0) of the unknowns z."""
        return self.assembly.initial_point(np.asarray(z, float)[: self.flow.n])

    def costate0(self, z: np.ndarray) -> np.ndarray:
        return self.initial_point(z)[self.flow.n:]

    def residual_scale(self, z: np.ndarray) -> float:
        """The magnitude of the states and costates the residual is made of: the largest |y| at
        t = 0 and at the nodes, and of the fixed final values, at least 1 -- the scale of the
        relative convergence test (`pmp_shoot.shooting.newton.NewtonOptions.scale`)."""
        z = np.asarray(z, float)
        lay = self.layout
        c = lay.n + lay.times + lay.multipliers
        xf = np.asarray(self.flow.xf, float)
        parts = [np.abs(self.initial_point(z)), np.abs(z[c:c + lay.nodes * lay.ny]), np.abs(xf[np.isfinite(xf)])]
        m = max((float(np.max(v)) for v in parts if v.size), default=1.0)
        return m if np.isfinite(m) and m > 1.0 else 1.0

    def nu(self, z: np.ndarray) -> np.ndarray:
        return np.asarray(z, float)[self.layout.nu_slice]


class ArcSequence(Formulation):
    """A prescribed sequence of arcs k = 1..K on [t_{k-1}, t_k] (t_0 = 0, t_K = t_f), each cut into
    equal shooting segments, every segment but the first starting at a node (bang-singular and
    constrained-arc shooting).  Subclasses set ``K``, ``S`` (segments), ``segments_of`` ((arc,
    start fraction, end fraction) per segment), ``tf_free`` and ``_pieces``."""

    K: int
    S: int
    tf_free: bool
    segments_of: list[tuple[int, float, float]]
    _pieces: list[Piece]

    def _set_arcs(self, flow: HamiltonianFlow, arcs: Sequence[Any]) -> None:
        """The arcs (each with ``nodes`` segments), their segments and the sizes of the flow."""
        self.arcs = list(arcs)
        self.n, self.m, self.ny = flow.n, flow.m, flow.ny
        self.K = len(self.arcs)
        self.tf_free = bool(flow.problem.tf_free)
        self.segments_of = [(k, s / a.nodes, (s + 1) / a.nodes) for k, a in enumerate(self.arcs)
                            for s in range(a.nodes)]
        self.first_segment = np.cumsum([0] + [a.nodes for a in self.arcs])[:-1]
        self.S = len(self.segments_of)

    def times(self, z: np.ndarray) -> np.ndarray:
        """The arc end times t_1..t_K (t_K = t_f)."""
        tau = np.asarray(z, float)[self.layout.times_slice]
        return tau if self.tf_free else np.append(tau, float(self.flow.tf_fixed))

    def tf(self, z: np.ndarray) -> float:
        return float(self.times(z)[-1])

    def node_values(self, z: np.ndarray) -> list[np.ndarray]:
        z = np.asarray(z, float)
        return [z[self.layout.node_slice(k)] for k in range(1, self.S)]

    def duration(self, k: int, fa: float, fb: float) -> tuple[np.ndarray, float]:
        """(coefficients, offset) of the duration of the segment [fa, fb] (fractions) of arc k,
        linear in the time unknowns: (fb - fa)(t_{k+1} - t_k), t_K = t_f fixed or unknown."""
        T = self.layout.times
        c, off, d = np.zeros(T), 0.0, fb - fa
        if k < T:
            c[k] += d
        else:
            off += d * float(self.flow.tf_fixed)
        if k > 0:
            c[k - 1] -= d
        return c, off

    def segment_times(self, times: np.ndarray) -> list[tuple[float, float]]:
        """Absolute (start, end) of every segment for arc end times t_1..t_K."""
        b = np.concatenate([[0.0], np.asarray(times, float)])
        return [(b[k] + fa * (b[k + 1] - b[k]), b[k] + fb * (b[k + 1] - b[k])) for k, fa, fb in self.segments_of]

    def pieces(self, z: np.ndarray, probe: bool = False) -> list[Piece]:
        """THE assembly's pieces (fixed); ShootingError unless the arc times increase."""
        if not probe:
            b = np.concatenate([[0.0], self.times(z)])
            if np.any(np.diff(b) <= 0):
                raise ShootingError(f"arc times not increasing: {np.round(b, 6).tolist()}")
        return self._pieces


def _check_fixed_tf(flow: HamiltonianFlow, tf: float | None) -> float:
    if flow.problem.tf_free:
        if tf is None or not np.isfinite(tf) or tf <= 0:
            raise InputError(f"a final time > 0 is needed (free t_f), got {tf!r}")
        return float(tf)
    return float(flow.tf_fixed)


#: the most segments a multiple-shooting formulation takes: its dense Jacobian has (2n K)^2
#: entries (the vehicle at K = 1000: 12 000 unknowns, 1.2 GB; at K = 10^4, 115 GB)
MAX_SEGMENTS = 1000


def segment_count(k: Any, what: str = "shooting segments") -> int:
    """``k`` as a number of shooting segments: a whole number in [1, MAX_SEGMENTS], else an
    InputError saying so (checked before anything is built)."""
    if isinstance(k, bool) or not isinstance(k, int | np.integer) or not 1 <= int(k) <= MAX_SEGMENTS:
        raise InputError(f"{what}: at most {MAX_SEGMENTS} shooting segments (a whole number >= 1; the dense "
                         f"Jacobian grows as their square), got {k!r}")
    return int(k)


class MultipleShooting(Formulation):
    """Event-driven (multiple) shooting with nodes at fractions of t_f (module docstring)."""

    def __init__(self, flow: HamiltonianFlow, fractions: Sequence[float] = (0.0, 1.0),
                 arc: ArcMode | None = None) -> None:
        fr = np.asarray(fractions, float)
        if (fr.ndim != 1 or fr.size < 2 or not np.all(np.isfinite(fr)) or fr[0] != 0.0 or fr[-1] != 1.0
                or np.any(np.diff(fr) <= 0)):
            raise InputError(f"node fractions must increase from 0 to 1, got {fr.tolist()}")
        segment_count(fr.size - 1, "node fractions")
        self.flow = flow
        self.fractions = fr
        self.arc = arc or ArcMode()
        pr = flow.problem
        layout = Layout(n=flow.n, times=1 if pr.tf_free else 0, multipliers=flow.nnu,
                        nodes=fr.size - 2, ny=flow.ny)
        self.assembly = Assembly(flow, layout)
        ds = np.diff(fr)
        if pr.tf_free:
            self._pieces = [Piece(self.arc, np.array([d]), 0.0, node=(k if k else None)) for k, d in enumerate(ds)]
        else:
            T = float(flow.tf_fixed)
            self._pieces = [Piece(self.arc, np.zeros(0), d * T, node=(k if k else None)) for k, d in enumerate(ds)]

    @property
    def nodes(self) -> int:
        """Number of shooting segments."""
        return self.fractions.size - 1

    def pieces(self, z: np.ndarray, probe: bool = False) -> list[Piece]:
        return self._pieces

    def tf(self, z: np.ndarray) -> float:
        z = np.asarray(z, float)
        return float(z[self.layout.n]) if self.flow.problem.tf_free else float(self.flow.tf_fixed)

    def node_values(self, z: np.ndarray) -> list[np.ndarray]:
        z = np.asarray(z, float)
        return [z[self.layout.node_slice(k)] for k in range(1, self.layout.nodes + 1)]

    def vector(self, y0: np.ndarray, tf: float | None, nu: Sequence[float] | None = None,
               node_values: Sequence[np.ndarray] = ()) -> np.ndarray:
        """z from y(0), t_f, nu and the node values."""
        parts = [self.assembly.initial_unknowns(y0)]
        if self.flow.problem.tf_free:
            parts.append([float(tf)])
        parts.append(np.zeros(self.layout.multipliers) if nu is None else np.asarray(nu, float))
        parts += [np.asarray(v, float) for v in node_values]
        z = np.concatenate([np.ravel(p) for p in parts])
        if z.size != self.unknowns:
            raise InputError(f"{len(node_values)} node values given, {self.layout.nodes} needed")
        return z

    def initial_vector(self, y0: np.ndarray, tf: float | None = None, nu: Sequence[float] | None = None
                       ) -> np.ndarray:
        """z for given y(0) and t_f, the node values by integrating the guess (ShootingError if
        that integration fails)."""
        T = _check_fixed_tf(self.flow, tf)
        y = np.asarray(y0, float)
        nodes = []
        for k in range(1, self.nodes):
            r = self.flow(y, self.fractions[k - 1] * T, self.fractions[k] * T, sigma0=self.arc.sigma0,
                          mode=self.arc.mode, detect=self.arc.detect)
            if not r.converged:
                raise ShootingError(f"integrating the guess to node {k}: {r.reason}")
            y = r.y
            nodes.append(y)
        return self.vector(y0, T if self.flow.problem.tf_free else None, nu, nodes)

    def segments(self, z: np.ndarray) -> list[Segment]:
        z = self.check_unknowns(z)
        T = self.tf(z)
        starts = [self.initial_point(z)] + self.node_values(z)
        return [Segment(float(a * T), float(b * T), y, self.arc)
                for a, b, y in zip(self.fractions[:-1], self.fractions[1:], starts)]

    def with_flow(self, flow: HamiltonianFlow) -> MultipleShooting:
        """The same formulation for another flow of the same problem (other parameters, eps)."""
        return MultipleShooting(flow, self.fractions, self.arc)


def _event_condition(flow: HamiltonianFlow, e: int, label: str) -> Condition:
    def g(y: np.ndarray, before: ArcMode, after: ArcMode | None) -> tuple[np.ndarray, np.ndarray]:
        return flow.events(y)[e:e + 1], flow.event_gradient(y)[e:e + 1]
    return Condition(g, (label,))


class SwitchingTimeShooting(Formulation):
    """Shooting of a known bang-bang structure with the switching times as unknowns.

    Args:
        flow: the flow.
        sigma0: the branch signs on the first arc (one per event).
        events: the event (switch) index of each switching time, in the order of the unknowns.
    """

    def __init__(self, flow: HamiltonianFlow, sigma0: Sequence[int], events: Sequence[int]) -> None:
        self.flow = flow
        self.sigma0 = np.asarray(sigma0, dtype=np.int64)
        if self.sigma0.shape != (flow.ne,) or not np.all(np.abs(self.sigma0) == 1):
            raise InputError(f"sigma0 must be {flow.ne} signs +-1, got {np.asarray(sigma0).tolist()}")
        self.events = np.asarray(events, dtype=np.int64)
        if np.any((self.events < 0) | (self.events >= flow.ne)):
            raise InputError("switching-time shooting: event index out of range")
        pr = flow.problem
        J = len(self.events)
        layout = Layout(n=flow.n, times=J + (1 if pr.tf_free else 0), multipliers=flow.nnu,
                        nodes=0, ny=flow.ny)
        self.assembly = Assembly(flow, layout)
        labels = flow.problem.control_names
        self._conditions = [_event_condition(flow, int(e), f"phi_{labels[flow.event_control[e]]}(tau_{j + 1}) = 0")
                            for j, e in enumerate(self.events)]
        self._none = tuple(False for _ in range(flow.m))

    def times(self, z: np.ndarray) -> np.ndarray:
        z = np.asarray(z, float)
        return z[self.layout.n:self.layout.n + len(self.events)]

    def tf(self, z: np.ndarray) -> float:
        z = np.asarray(z, float)
        return float(z[self.layout.n + len(self.events)]) if self.flow.problem.tf_free else float(self.flow.tf_fixed)

    def vector(self, y0: np.ndarray, times: Sequence[float], tf: float | None = None,
               nu: Sequence[float] | None = None) -> np.ndarray:
        if np.shape(times) != (len(self.events),):
            raise InputError(f"{len(self.events)} switching times needed, got shape {np.shape(times)}")
        parts = [self.assembly.initial_unknowns(y0), np.asarray(times, float)]
        if self.flow.problem.tf_free:
            parts.append([_check_fixed_tf(self.flow, tf)])
        parts.append(np.zeros(self.layout.multipliers) if nu is None else np.asarray(nu, float))
        return np.concatenate([np.ravel(p) for p in parts])

    def _order(self, z: np.ndarray) -> np.ndarray:
        tau, tf = self.times(z), self.tf(z)
        for e in np.unique(self.events):
            te = tau[self.events == e]
            if np.any(np.diff(te) < 0):
                raise ShootingError(f"switches of {self.flow.problem.control_names[self.flow.event_control[e]]} "
                                    "changed order: structure lost")
        if np.any(tau < 0) or np.any(tau > tf):
            raise ShootingError("a switching time left [0, t_f]: structure lost")
        return np.argsort(tau, kind="stable")

    def pieces(self, z: np.ndarray, probe: bool = False) -> list[Piece]:
        L = self.layout
        J = len(self.events)
        order = np.arange(J) if probe else self._order(z)
        sigma = self.sigma0.copy()
        out: list[Piece] = []
        prev = None
        tf_fixed = None if self.flow.problem.tf_free else float(self.flow.tf_fixed)
        for j in list(order) + [None]:
            c = np.zeros(L.times)
            offset = 0.0
            if j is None:
                if tf_fixed is None:
                    c[J] += 1.0
                else:
                    offset += tf_fixed
            else:
                c[j] += 1.0
            if prev is not None:
                c[prev] -= 1.0
            conds = () if j is None else (self._conditions[j],)
            out.append(Piece(ArcMode(sigma0=tuple(int(s) for s in sigma), detect=self._none), c, offset,
                             conditions=conds))
            if j is not None:
                sigma[self.events[j]] *= -1
            prev = j
        return out

    def segments(self, z: np.ndarray) -> list[Segment]:
        """One event-driven segment from y(0) (for re-integration and measurement)."""
        z = self.check_unknowns(z)
        return [Segment(0.0, self.tf(z), self.initial_point(z), ArcMode())]
