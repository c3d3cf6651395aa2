"""The solution object: an extremal of the maximum principle, and its JSON form.

An `Extremal` records what a solve produced and what was verified about it: the problem and its
parameters, converged and reason, t_f, the cost, lambda(0), the arcs and switching times, the
Newton residual and its history, and the necessary conditions measured along the trajectory
(`pmp_shoot.solution.measure`): the drift of H, the terminal error, the transversality
residuals, the maximum condition on every arc.  JSON keys are stable and documented in
docs/json.md; schema ``pmp_shoot.extremal/2`` adds ``cost``, ``tf_free``, ``checks`` and the
per-arc control ``kinds`` to version 1, whose files it still reads (and writes the derived
``status``, which a reader ignores: it is read again from ``converged`` and ``reason``).

An extremal that carries its problem is also a trajectory: ``ext.state(t)``, ``ext.costate(t)``,
``ext.control(t)`` and ``ext.switching_functions(t)`` at any times of [0, t_f] (the segments the
solver converged on, integrated once and interpolated densely: `pmp_shoot.solution.trajectory`),
and ``ext.plot()`` draws its figure.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import GuessError, InputError
from ..flow.flow import STATUS_NAMES
from ..io import read_json_object, write_json
from ..results import Result

#: per-arc control kinds
ARC_KINDS = ("bang", "singular", "smooth", "saturated", "off", "sphere")


@dataclass
class Arc:
    """A maximal interval on which every control keeps its kind and, where it is constant
    (bang or saturated), its value; ``u`` holds None for a control that varies (smooth,
    singular), ``kinds`` the kind of each control by name."""

    t0: float
    t1: float
    u: list[float | None]
    kinds: dict[str, str] = field(default_factory=dict)

    @property
    def duration(self) -> float:
        return self.t1 - self.t0

    def to_dict(self) -> dict[str, Any]:
        d: dict[str, Any] = {"t0": self.t0, "t1": self.t1, "u": list(self.u)}
        if self.kinds:
            d["kinds"] = dict(self.kinds)
        return d

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> Arc:
        return cls(float(d["t0"]), float(d["t1"]), [None if v is None else float(v) for v in d["u"]],
                   dict(d.get("kinds") or {}))


class Status(enum.IntEnum):
    """What became of a solve, beside ``converged`` and the one-line ``reason`` it is read from
    (`Extremal.status`; `status_of` lists the reasons each code stands for)."""

    #: the shooting function is zero to the tolerance and the extremal integrates
    CONVERGED = 0
    #: the Newton method stopped above the tolerance
    NOT_CONVERGED = 1
    #: an over-determined shooting system stopped at its least-squares floor
    LEAST_SQUARES_FLOOR = 2
    #: the flow could not integrate the guess or the extremal (step size, too many steps,
    #: non-finite values, a singular control undefined)
    INTEGRATION_FAILED = 3
    #: the flow stopped on events piling up (chattering)
    CHATTERING = 4
    #: the shooting converged, but to another extremal than the transcription it started from
    OTHER_EXTREMAL = 5
    #: the stationary control is not the maximizer along the extremal (d2H/du2 >= 0)
    LEGENDRE_FAILED = 6
    #: the direct transcription that was to give the start failed (IPOPT)
    TRANSCRIPTION_FAILED = 7
    #: the extremal found without the path constraints violates one of them
    CONSTRAINT_VIOLATED = 8


def status_of(converged: bool, reason: str) -> Status:
    """The `Status` of a result from ``converged`` and its ``reason``, as the solvers word it:
    ``chattering`` (the flow's status 1) anywhere in the reason -> CHATTERING; "integration of the
    converged extremal failed", "shooting function not defined at the guess", "cannot be
    integrated" or another failure of the flow -> INTEGRATION_FAILED; "converged to another
    extremal" -> OTHER_EXTREMAL; "the Legendre condition fails" -> LEGENDRE_FAILED; "transcription
    failed" or "IPOPT" -> TRANSCRIPTION_FAILED; "least-squares floor" -> LEAST_SQUARES_FLOOR;
    "the extremal without path constraints violates" -> CONSTRAINT_VIOLATED;
    any other unconverged reason -> NOT_CONVERGED."""
    if converged:
        return Status.CONVERGED
    text = str(reason or "")
    low = text.lower()
    if STATUS_NAMES[1].split(":")[0] in low:
        return Status.CHATTERING
    flow_failures = [STATUS_NAMES[k] for k in sorted(STATUS_NAMES) if k > 1]
    if (low.startswith(("integration of the converged extremal failed", "shooting function not defined"))
            or "cannot be integrated" in low or any(f in text for f in flow_failures)):
        return Status.INTEGRATION_FAILED
    if "converged to another extremal" in low:
        return Status.OTHER_EXTREMAL
    if "legendre condition fails" in low:
        return Status.LEGENDRE_FAILED
    if "transcription failed" in low or low.startswith("ipopt"):
        return Status.TRANSCRIPTION_FAILED
    if low.startswith("least-squares floor"):
        return Status.LEAST_SQUARES_FLOOR
    if low.startswith("the extremal without path constraints violates"):
        return Status.CONSTRAINT_VIOLATED
    return Status.NOT_CONVERGED


@dataclass(kw_only=True)
class Extremal(Result):
    """A (candidate) extremal and the record of how it was obtained and checked."""

    SCHEMA = "pmp_shoot.extremal/2"

    model: str
    parameters: dict[str, float]
    tf: float
    costate0: list[float]
    state0: list[float]
    switching_times: dict[str, list[float]]
    arcs: list[Arc]
    switches: list[dict]
    residual_norm: float
    residual_history: list[float]
    hamiltonian_drift: float
    terminal_error: float
    maximum_condition: float
    cost: float = math.nan
    tf_free: bool = True
    checks: dict = field(default_factory=dict)
    method: str = "simple"
    nodes: int = 1
    iterations: int = 0
    condition_number: float = math.nan
    solve_seconds: float = math.nan
    attempts: list = field(default_factory=list)
    symmetry: dict = field(default_factory=dict)
    extra: dict = field(default_factory=dict)
    problem: Any = field(default=None, repr=False, compare=False, metadata={"json": False})
    #: the dense trajectory (built on first use, with the fingerprint of what it was built from)
    _dense: Any = field(default=None, init=False, repr=False, compare=False, metadata={"json": False})

    # -- status --------------------------------------------------------------------------------
    @property
    def status(self) -> Status:
        """The status code of ``converged`` and ``reason`` (`status_of`)."""
        return status_of(self.converged, self.reason)

    # -- the dense trajectory ------------------------------------------------------------------
    def _fingerprint(self) -> str:
        extra = self.extra or {}
        return repr((id(self.problem), self.tf, list(self.state0), list(self.costate0),
                     sorted((self.parameters or {}).items()), extra.get("segments"), extra.get("node_values"),
                     extra.get("node_fractions"), extra.get("eps"), [a.to_dict() for a in self.arcs],
                     self.switching_times))

    def dense(self):
        """The dense trajectory (`pmp_shoot.solution.trajectory.DenseTrajectory`): the segments the
        solver converged on, each integrated once from its own start value with the compiled flow
        and interpolated between knots that include every event; built on first use and kept on
        the object (not written to JSON; rebuilt if the extremal's numbers or problem change).
        InputError if the extremal does not carry its problem."""
        from .trajectory import DenseTrajectory, flow_of, segments_of

        if self.problem is None:
            raise InputError(f"this extremal ({self.model or 'no model'}) does not carry its problem: pass it, "
                             "Extremal.from_json(path, problem=PROBLEM) or ext.problem = PROBLEM")
        key = self._fingerprint()
        if self._dense is None or self._dense[0] != key:
            name = getattr(self.problem, "name", None)
            if self.model and name != self.model:
                raise InputError(f"this extremal is of problem {self.model!r}, its problem attribute is {name!r}")
            flow = flow_of(self, self.problem)
            self._dense = (key, DenseTrajectory(flow, segments_of(self, flow)))
        return self._dense[1]

    def state(self, t: Any) -> np.ndarray:
        """x(t): shape (n,) for a scalar t, (len(t), n) for an array of times in [0, t_f]
        (InputError outside)."""
        d = self.dense()
        return d.y(t)[..., :d.n]

    def costate(self, t: Any) -> np.ndarray:
        """lambda(t) (lambda_0 = -1: H = lambda . f - L maximized): shape (n,) for a scalar t,
        (len(t), n) for an array of times in [0, t_f] (InputError outside)."""
        d = self.dense()
        return d.y(t)[..., d.n:]

    def control(self, t: Any) -> np.ndarray:
        """u(t), the maximizing controls on the branch in force at t (at a switching instant, the
        arc before it): shape (m,) for a scalar t, (len(t), m) for an array (InputError outside
        [0, t_f])."""
        return self.dense().evaluate(t)["u"]

    def switching_functions(self, t: Any) -> np.ndarray:
        """phi(t) = dH/du, one per control (for a bang control its switching function: u at its
        upper bound where phi > 0): shape (m,) for a scalar t, (len(t), m) for an array of times
        in [0, t_f] (InputError outside)."""
        return self.dense().evaluate(t)["phi"]

    def plot(self, path: str | Path | None = None, *, npoints: int = 3001):
        """The figure of the extremal (`pmp_shoot.plots.extremal`: controls, switching functions,
        states, costates, the path in the plane for a planar vehicle) on ``npoints`` times, as a
        matplotlib Figure (closed in pyplot: save it with ``fig.savefig`` or show it in a notebook);
        with ``path``, also written there atomically (the format from its suffix).  InputError if
        the extremal does not carry its problem."""
        import importlib

        # the plots layer sits above this one: it is reached by name when a figure is asked for (as
        # matplotlib is), so that the solution layer never loads it, nor matplotlib, on its own
        figures = importlib.import_module("pmp_shoot.plots.extremal")
        return figures.extremal_figure(self, path=path, npoints=npoints)

    # -- views -------------------------------------------------------------------------------
    @property
    def switching_table(self) -> list[tuple[int, float, float, list[float | None]]]:
        """Rows (k, xi_k, t_k, u on arc k) as in the paper's Table 1."""
        return [(k + 1, a.duration, a.t1, a.u) for k, a in enumerate(self.arcs)]

    def all_switching_times(self) -> list[float]:
        return [a.t1 for a in self.arcs[:-1]]

    @property
    def bang_bang(self) -> bool:
        """Every control bang on every arc."""
        return bool(self.arcs) and all(all(k == "bang" for k in a.kinds.values()) if a.kinds else True
                                       for a in self.arcs)

    # -- JSON ----------------------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        d = super().to_dict()
        d["arcs"] = [a.to_dict() for a in self.arcs]
        out: dict[str, Any] = {}
        for k, v in d.items():
            out[k] = v
            if k == "reason":
                out["status"] = self.status.name.lower()
        return out

    def to_json(self, path: str | Path) -> None:
        """Write the JSON file atomically."""
        write_json(path, self.to_dict())

    @classmethod
    def upgrade(cls, d: dict[str, Any], version: int) -> dict[str, Any]:
        if version < 2:
            # version 1 held minimum-time extremals only: the cost is t_f
            d.setdefault("cost", d.get("tf"))
            d.setdefault("tf_free", True)
        return d

    @classmethod
    def from_dict(cls, d: Mapping[str, Any], problem: Any = None) -> Extremal:
        """Read an extremal record (any schema version; ``status`` is derived, not read); with
        ``problem`` the extremal carries it (its dense trajectory and figure need it)."""
        d = dict(d)
        d.pop("status", None)
        try:
            d["arcs"] = [Arc.from_dict(a) for a in d.get("arcs", [])]
        except (KeyError, TypeError, ValueError) as exc:
            raise GuessError(f"malformed arcs in an extremal record: {exc}") from None
        for key, default in (("converged", False), ("reason", ""), ("switching_times", {}), ("switches", []),
                             ("residual_norm", math.nan), ("residual_history", []),
                             ("hamiltonian_drift", math.nan), ("terminal_error", math.nan),
                             ("maximum_condition", math.nan), ("state0", []), ("parameters", {}),
                             ("model", "")):
            if d.get(key) is None:
                d[key] = default
        for key in ("tf", "costate0"):
            if key not in d:
                raise GuessError(f"an extremal record needs '{key}'")
        ext = super().from_dict(d)
        ext.problem = problem
        return ext

    @classmethod
    def from_json(cls, path: str | Path, problem: Any = None) -> Extremal:
        """Read an extremal file; with ``problem`` the extremal carries it."""
        return cls.from_dict(read_json_object(path, "extremal file"), problem)
