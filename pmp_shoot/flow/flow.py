"""The Hamiltonian flow of a problem: the compiled integrator seen from Python.

`HamiltonianFlow` is the callable object around the compiled integrator (`_integrator.py`):
``flow(y0, t0, t1)`` integrates the state-costate system with the maximizing controls, locating
every event (switches of bang controls, saturations of smooth ones), and optionally carries the
variational equations (the Jacobian of the flow, with the saltation jumps).  It holds the
problem, the parameter values and the options; the numerics live in the compiled module.
Arguments are checked (shapes, finite times, the direction of integration): it never reports
"ok" for work it did not do.
"""

from __future__ import annotations

import math
import time
from collections.abc import Collection, Mapping, Sequence
from dataclasses import dataclass, field
from functools import cached_property
from types import ModuleType
from typing import Any, NamedTuple

import numpy as np

from ..errors import InputError, ProblemError, float_vector
from ..problem.codegen import MODE_REGULARIZED, MODE_SINGULAR, MODE_STANDARD
from ..problem.derivation import Derivation, derive
from ..problem.statement import NumericData, Problem
from ..results import Result
from ._kernels import arc_descriptor, flow_descriptor
from .compiled import announce_compile, compiled_core, compiled_module

STATUS_NAMES = {
    0: "ok",
    1: "chattering: events pile up (too many, or accumulating in a vanishing interval)",
    2: "step size too small",
    3: "too many steps",
    4: "non-finite values in the state-costate system",
    5: ("a control law undefined on the way (it divides by zero: a singular feedback's denominator, or "
        "lambda_B = 0 for a ball control's direction)"),
}
MODES = {"standard": MODE_STANDARD, "singular": MODE_SINGULAR, "regularized": MODE_REGULARIZED}
#: the largest number of events one integration may record
MAX_EVENTS = 100000


class Switch(NamedTuple):
    """One event: time, event index, control index and name, kind ("switch", "lower",
    "upper"), slope of the event function there (grad e . F-), group, simultaneous."""

    t: float
    event: int
    control: int
    name: str
    kind: str
    slope: float
    group: int
    simultaneous: bool

    def to_dict(self) -> dict[str, Any]:
        d = {"t": self.t, "control": self.name, "slope": self.slope, "simultaneous": self.simultaneous}
        if self.kind != "switch":
            d["event"] = "saturation at the " + self.kind + " bound"
        return d


@dataclass(kw_only=True)
class FlowResult(Result):
    """What one integration produced; ``converged`` means t1 was reached (``status`` 0).

    ``switches`` (the events hit, as `Switch` tuples) is built from the integrator's event
    arrays (``event_log``) when first read: a shooting residual never reads it, and building
    the tuples cost ~10 us per integration, 5 % of an evaluation of the vehicle's S."""

    status: int
    t: float
    y: np.ndarray
    jacobian: np.ndarray | None
    sigma_start: np.ndarray
    sigma_end: np.ndarray
    nsteps: int
    nreject: int
    t_eval: np.ndarray = field(default_factory=lambda: np.empty(0))
    y_eval: np.ndarray = field(default_factory=lambda: np.empty((0, 0)))
    jacobian_eval: np.ndarray | None = None
    #: (times, event indices, slopes, groups, per-event (control, name, kind)) from the integrator
    event_log: tuple = field(default=(), repr=False, compare=False, metadata={"json": False})

    @cached_property
    def switches(self) -> list[Switch]:
        """The events hit, in order (simultaneous: more than one event in the same group)."""
        if not self.event_log:
            return []
        ev_t, ev_i, ev_slope, ev_group, info = self.event_log
        groups = ev_group.tolist()
        counts: dict[int, int] = {}
        for g in groups:
            counts[g] = counts.get(g, 0) + 1
        return [Switch(t_, e, *info[e], sl, g, counts[g] > 1)
                for t_, e, sl, g in zip(ev_t.tolist(), ev_i.tolist(), ev_slope.tolist(), groups)]

    def branches_at(self, times: np.ndarray) -> np.ndarray:
        """The branch signs sigma in force at each of ``times`` (one row per time; the signs after
        an event at t hold for times > t): the integrator's start signs flipped at every event."""
        S = np.tile(self.sigma_start, (len(times), 1))
        sigma = self.sigma_start.copy()
        for sw in self.switches:
            sigma[sw.event] *= -1
            S[times > sw.t] = sigma
        return S

    @property
    def ok(self) -> bool:
        return self.converged

    @property
    def message(self) -> str:
        return self.reason


class HamiltonianFlow:
    """The flow of the state-costate system of ``problem`` at given parameter values.

    Args:
        problem: the statement.
        parameters: overrides of the default parameters (aliases allowed), validated.
        rtol, atol: tolerances of the embedded RK error control (on y and on the Jacobian).
        hmax: largest step; with ``nsamp`` dense-output samples a step this bounds how short an
            arc between two zeros of an event function can be and still be seen.
        max_events: the integration stops with status 'chattering' beyond this many events.
        sim_tol: events closer than this (relative time) are one simultaneous event.
        eps: the regularization parameter read by controls in mode "regularized".
    """

    def __init__(self, problem: Problem, parameters: Mapping[str, Any] | None = None, *,
                 rtol: float = 1e-12, atol: float = 1e-12, hmax: float = 0.25, max_events: int = 400,
                 sim_tol: float = 1e-11, nsamp: int = 8, eps: float | None = None) -> None:
        for name, v in (("rtol", rtol), ("atol", atol), ("hmax", hmax), ("sim_tol", sim_tol)):
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise InputError(f"{name} must be a finite number > 0, got {v!r}")
        if not 1 <= int(max_events) <= MAX_EVENTS:
            raise InputError(f"max_events must lie in [1, {MAX_EVENTS}], got {max_events}")
        if not 2 <= int(nsamp) <= 64:
            raise InputError(f"nsamp must lie in [2, 64], got {nsamp}")
        self.problem = problem
        self.kernels = k = compiled_module(problem)
        self._core = compiled_core()
        announce_compile(self._core)
        announce_compile(k)
        self._kd = flow_descriptor(k)
        self._kd_special: dict[frozenset, np.ndarray] = {}
        self._ka: np.ndarray | None = None
        self.rtol, self.atol, self.hmax = float(rtol), float(atol), float(hmax)
        self.max_events, self.sim_tol, self.nsamp = int(max_events), float(sim_tol), int(nsamp)
        self.n, self.m = problem.n, problem.m
        self.ny = 2 * problem.n
        self.ne = int(k.NE)
        self.event_control = np.array(k.EVENT_CONTROL[:self.ne], dtype=np.int64)
        self.event_kind: tuple[str, ...] = tuple(k.EVENT_KINDS)
        self.law_kinds: tuple[str, ...] = tuple(k.LAW_KINDS)
        self.terminal_kinds: tuple[str, ...] = tuple(k.TERMINAL_KINDS)
        self.terminal_labels: tuple[str, ...] = tuple(
            f"{problem.states[i]}(t_f) = {problem.final[i]}" if kind == "fixed" else label     # values: run time
            for kind, i, label in zip(k.TERMINAL_KINDS, k.TERMINAL_INDEX, k.TERMINAL_LABELS))
        self.nnu = int(k.NNU)
        self._control_events = tuple(tuple(e for e in range(self.ne) if self.event_control[e] == j)
                                     for j in range(self.m))
        names = problem.control_names
        self._event_info = [(int(c), names[int(c)], kind) for c, kind in zip(self.event_control, self.event_kind)]
        self._set_values(problem.parameter_values(parameters), eps)
        self._zeros_e = np.zeros(self.ne, np.int64)
        self._standard = np.full(self.m, MODE_STANDARD, dtype=np.int64)
        self._all = np.ones(self.m, dtype=np.bool_)
        self._no_times = np.empty(0)
        self._modes: dict[tuple, np.ndarray] = {}
        self._options = {"rtol": self.rtol, "atol": self.atol, "hmax": self.hmax, "max_events": self.max_events,
                         "sim_tol": self.sim_tol, "nsamp": self.nsamp}
        self._boundary: dict[int, HamiltonianFlow] = {}

    @property
    def derivation(self) -> Derivation:
        """The symbolic derivation (sympy; computed on first use, not needed to integrate)."""
        return derive(self.problem)

    def branch(self, control: int, sigma: Sequence[int]) -> tuple[float | None, str]:
        """The branch of ``control``'s law taken under the branch signs ``sigma``: its constant
        value (None where the control is a feedback u(y)) and the arc kind it produces."""
        for conds, value, arc, _ in self.kernels.CONTROL_BRANCHES[control]:
            if all(sg * sigma[k] > 0 for k, sg in conds):
                if value == "upper":
                    return float(self.hi[control]), arc
                if value == "lower":
                    return float(self.lo[control]), arc
                return value, arc
        raise AssertionError("a law's last branch holds unconditionally")   # pragma: no cover

    def maximum_violation(self, Y: np.ndarray, U: np.ndarray) -> np.ndarray:
        """Per row and control: <= 0 where the controls U maximize H at Y under their laws
        (> 0: by how much the maximum condition fails), `pmp_shoot.problem.laws.ControlLaw.violation`."""
        Y = np.ascontiguousarray(Y, dtype=float)
        U = np.ascontiguousarray(U, dtype=float)
        out = np.empty((len(Y), self.m))
        self.kernels.maximum_violation_grid(Y, U, self.p, out)
        return out

    def legendre(self, Y: np.ndarray) -> np.ndarray | None:
        """d2H/du_j2 at the rows of Y for the smooth controls whose concavity depends on y
        (`LEGENDRE_CONTROLS`); None if there are none."""
        controls = self.kernels.LEGENDRE_CONTROLS
        if not controls:
            return None
        Y = np.ascontiguousarray(Y, dtype=float)
        out = np.empty((len(Y), len(controls)))
        for r in range(len(Y)):
            self.kernels.legendre_hessian(Y[r], self.p, out[r])
        return out

    def control_events(self, control: int) -> tuple[int, ...]:
        """The event indices of a control (a bang control's switch; a smooth one's saturations)."""
        return self._control_events[control]

    def _set_values(self, values: dict[str, float], eps: float | None) -> None:
        smooth = self.kernels.SMOOTH_CONTROLS
        if smooth and not self.kernels.LEGENDRE_CONTROLS:       # else checked along each extremal
            hess = np.empty((len(smooth), len(smooth)))
            self.kernels.smooth_hessian(np.append([values[n] for n in self.problem.parameter_names], 0.0), hess)
            if not (np.all(np.isfinite(hess)) and np.linalg.eigvalsh(0.5 * (hess + hess.T)).max() < 0):
                raise ProblemError(f"{self.problem.name}: H must be strictly concave in the smooth controls, "
                                   f"d2H/du2 = {hess.tolist()} at these parameters")
        self.values = values
        self.data: NumericData = self.problem.numeric(values)
        self.eps = float("nan") if eps is None else float(eps)
        self.p = np.append(self.data.p, self.eps)
        self.x0, self.xf, self.lo, self.hi = self.data.x0, self.data.xf, self.data.lo, self.data.hi

    # -- the same flow elsewhere -------------------------------------------------------------------
    def with_parameters(self, parameters: Mapping[str, Any], eps: float | None = None) -> HamiltonianFlow:
        """The same compiled flow and options at other parameter values (cheap)."""
        other = object.__new__(HamiltonianFlow)
        other.__dict__.update(self.__dict__)
        merged = dict(self.values)
        for k, v in parameters.items():
            merged[self.problem.canonical(k)] = v
        other._set_values(self.problem.parameter_values(merged), self.eps if eps is None else eps)
        other._boundary = {k: f.with_parameters(other.values) for k, f in self._boundary.items()}
        return other

    # -- boundary arcs of path constraints ---------------------------------------------------------
    def boundary_arc(self, index: int) -> Any:
        """The derived boundary arc of path constraint ``index`` (`pmp_shoot.problem.boundary`)."""
        from ..problem.boundary import boundary_arc

        return boundary_arc(self.problem, int(index))

    def boundary_flow(self, index: int) -> HamiltonianFlow:
        """The flow on a boundary arc of path constraint ``index``: the compiled flow of its
        closed-loop problem, at these parameter values and options (built once per flow)."""
        fl = self._boundary.get(int(index))
        if fl is None:
            fl = HamiltonianFlow(self.boundary_arc(index).closed_loop, self.values, **self._options)
            self._boundary[int(index)] = fl
        return fl

    def boundary_events(self, index: int) -> np.ndarray:
        """The events of this flow that the boundary arc's flow of path constraint ``index`` has, in
        its order (those of the controls the constraint does not determine): the closed-loop
        flow's branch signs are ``sigma[boundary_events(index)]``."""
        j = self.boundary_arc(index).control
        keep = np.array([e for e in range(self.ne) if self.event_control[e] != j], dtype=np.int64)
        other = self.boundary_flow(index)
        if keep.size != other.ne or any(self.event_kind[e] != k for e, k in zip(keep, other.event_kind)):
            raise ProblemError(f"{self.problem.name}: the events on the boundary arc of "
                               f"{self.boundary_arc(index).constraint.text} do not match the problem's")
        return keep

    def for_arc(self, boundary: int | None) -> HamiltonianFlow:
        """This flow (``boundary`` None) or the flow on a boundary arc of that path constraint."""
        return self if boundary is None else self.boundary_flow(boundary)

    def with_eps(self, eps: float) -> HamiltonianFlow:
        """The same flow with the regularization parameter ``eps`` (> 0)."""
        if not (math.isfinite(eps) and eps > 0):
            raise InputError(f"the regularization eps must be a finite number > 0, got {eps!r}")
        other = object.__new__(HamiltonianFlow)
        other.__dict__.update(self.__dict__)
        other.eps = float(eps)
        other.p = np.append(self.data.p, other.eps)
        return other

    def warm_up(self) -> float:
        """Compile (or load from numba's cache) the standard kernels now; the seconds it took.

        numba compiles a function at its first call; calling each kernel once on trivial data
        separates that time from the first solve's, and lets the processes started after this one
        (an atlas's workers) load the compiled code from the cache instead of compiling it in
        parallel."""
        start = time.perf_counter()
        y = np.concatenate([np.where(np.isfinite(self.x0), self.x0, 0.0), np.ones(self.n)])
        phi = np.zeros((self.ny, 1))
        self(y, 0.0, 0.0, jacobian=phi, t_eval=[0.0])
        self.point(y)
        self.grid(y[None, :])
        self.event_gradient(y)
        self.terminal(y)
        self.mayer(y)
        return time.perf_counter() - start

    @property
    def tf_fixed(self) -> float:
        """The fixed final time (nan when it is free)."""
        return self.data.tf

    # -- argument checks -----------------------------------------------------------------------------
    def state_costate(self, y: Any, what: str = "state-costate vector") -> np.ndarray:
        """``y`` as a float array of length 2n (InputError with the actual shape otherwise)."""
        return np.ascontiguousarray(float_vector(y, self.ny, what, f" for problem {self.problem.name}"))

    def sigma_vector(self, sigma: Sequence[int] | None, y: np.ndarray | None = None) -> np.ndarray:
        """Branch signs (one per event); None: the signs of the event functions at ``y``."""
        if sigma is None:
            if y is None:
                return self._zeros_e
            return np.where(self.events(y) >= 0.0, 1, -1).astype(np.int64)
        s = np.asarray(sigma, dtype=np.int64)
        if s.shape != (self.ne,) or (self.ne and np.abs(s).max() > 1):
            raise InputError(f"branch signs must be {self.ne} values in (-1, 0, 1), got {np.asarray(sigma).tolist()}")
        return s

    def mode_vector(self, mode: Sequence[int | str] | None) -> np.ndarray:
        """Control modes (standard / singular / regularized), one per control."""
        if mode is None:
            return self._standard
        key = (tuple(mode), self.eps > 0)
        hit = self._modes.get(key)
        if hit is not None:
            return hit
        try:
            md = np.array([MODES[v] if isinstance(v, str) else int(v) for v in mode], dtype=np.int64)
        except (KeyError, TypeError, ValueError):
            raise InputError(f"modes must be {self.m} of {tuple(MODES)}, got {list(mode)}") from None
        if md.shape != (self.m,) or md.min() < 0 or md.max() > max(MODES.values()):
            raise InputError(f"modes must be {self.m} of {tuple(MODES)}, got {list(mode)}")
        for i in np.flatnonzero(md == MODE_SINGULAR):
            if self.singular_order(int(i)) == 0:
                raise InputError(f"control {self.problem.control_names[i]} has no singular law")
        for i in np.flatnonzero(md == MODE_REGULARIZED):
            if self.law_kinds[i] != "bang":
                raise InputError(f"control {self.problem.control_names[i]} is smooth: only bang controls "
                                 "are regularized")
            if not self.eps > 0:
                raise InputError("a regularized control needs eps > 0 (HamiltonianFlow.with_eps)")
        if self.eps > 0 or not np.any(md == MODE_REGULARIZED):
            self._modes[key] = md
        return md

    def _standard_modes(self, md: np.ndarray) -> bool:
        return md is self._standard or not md.any()

    # -- pointwise quantities ------------------------------------------------------------------------

    def _descriptor(self, md: np.ndarray) -> np.ndarray:
        """The kernels' descriptor for the modes ``md``: the standard control laws, or (compiled
        on first use) the special ones that also know the singular and regularized modes."""
        if self._standard_modes(md):
            return self._kd
        which = frozenset(int(i) for i in np.flatnonzero(md != MODE_STANDARD))
        kd = self._kd_special.get(which)
        if kd is None:
            special = self.special_kernels(which)
            announce_compile(special)
            kd = self._kd_special[which] = flow_descriptor(self.kernels, special)
        return kd

    def special_kernels(self, controls: Collection[int]) -> ModuleType:
        """The kernel module with the singular-arc and regularized kernels of ``controls``
        (generated on first use, once per problem structure and set of controls)."""
        return compiled_module(self.problem, special=controls)

    def arc_sweep(self, *args: Any) -> tuple:
        """The compiled arc sweep (`pmp_shoot.flow._arc_sweep.arc_sweep`) of a bang-bang problem,
        its kernels compiled on first use."""
        if self._ka is None:
            self._ka = arc_descriptor(self.kernels)
        return self._core.arc_sweep(self._ka, *args)
    def events(self, y: np.ndarray) -> np.ndarray:
        """The event functions at y (switching functions of bang controls, saturation functions)."""
        out = np.empty(self.ne)
        self._core.events_at(self._kd, self.state_costate(y), self.p, out)
        return out

    def event_gradient(self, y: np.ndarray) -> np.ndarray:
        out = np.empty((self.ne, self.ny))
        self._core.events_grad_at(self._kd, self.state_costate(y), self.p, out)
        return out

    def point(self, y: np.ndarray, sigma: Sequence[int] | None = None,
              mode: Sequence[int | str] | None = None) -> dict[str, Any]:
        """At y: controls ``u``, field ``f``, events ``e``, switching functions ``phi`` (dH/du),
        ``H`` and ``L`` (with the regularization penalty where a control is regularized)."""
        y = self.state_costate(y)
        s, md = self.sigma_vector(sigma, y), self.mode_vector(mode)
        u, f, ev, sw = np.empty(self.m), np.empty(self.ny), np.empty(self.ne), np.empty(self.m)
        h, lag = self._core.eval_point(self._descriptor(md), y, self.p, s, md, u, f, ev, sw)
        return {"u": u, "f": f, "e": ev, "phi": sw, "H": float(h), "L": float(lag)}

    def controls(self, y: np.ndarray, sigma: Sequence[int] | None = None,
                 mode: Sequence[int | str] | None = None) -> np.ndarray:
        """u(y): the maximizing controls (default branch: the signs of the events at y)."""
        return self.point(y, sigma, mode)["u"]

    def field(self, y: np.ndarray, sigma: Sequence[int] | None = None,
              mode: Sequence[int | str] | None = None) -> np.ndarray:
        """F(y, u(y))."""
        return self.point(y, sigma, mode)["f"]

    def hamiltonian(self, y: np.ndarray, sigma: Sequence[int] | None = None,
                    mode: Sequence[int | str] | None = None) -> float:
        """H(y, u(y)) = lambda . f - L (minus eps psi on regularized controls)."""
        return self.point(y, sigma, mode)["H"]

    def grid(self, Y: np.ndarray, S: np.ndarray | None = None,
             mode: Sequence[int | str] | None = None) -> dict[str, np.ndarray]:
        """`point` at every row of Y with branch signs S (one row each; default: from Y)."""
        Y = np.ascontiguousarray(Y, dtype=float)
        if Y.ndim != 2 or Y.shape[1] != self.ny:
            raise InputError(f"Y must have shape (k, {self.ny}), got {Y.shape}")
        k = len(Y)
        if S is None:
            EV = np.empty((k, self.ne))
            for r in range(k):
                self._core.events_at(self._kd, Y[r], self.p, EV[r])
            S = np.where(EV >= 0.0, 1, -1)
        S = np.ascontiguousarray(S, dtype=np.int64)
        md = self.mode_vector(mode)
        U, H, L = np.empty((k, self.m)), np.empty(k), np.empty(k)
        EV, SW = np.empty((k, self.ne)), np.empty((k, self.m))
        self._core.eval_grid(self._descriptor(md), Y, self.p, S, md, U, H, L, EV, SW)
        return {"u": U, "H": H, "L": L, "e": EV, "phi": SW}

    def field_jacobian(self, y: np.ndarray, u: np.ndarray) -> np.ndarray:
        """dF/dy at fixed u."""
        out = np.empty((self.ny, self.ny))
        self.kernels.field_jac(self.state_costate(y), np.asarray(u, float), self.p, out)
        return out

    def terminal(self, y: np.ndarray, nu: np.ndarray | None = None, gradients: bool = True
                 ) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None]:
        """The terminal conditions at y(t_f) (fixed values, transversality, manifold) and their
        gradients in y and nu (None, None without ``gradients``)."""
        y = self.state_costate(y)
        nnu = self.nnu
        nu = np.zeros(nnu) if nu is None else np.ascontiguousarray(nu, dtype=float)
        rows = len(self.terminal_kinds)
        r, gy, gn = np.empty(rows), np.empty((rows, self.ny)), np.empty((rows, nnu))
        self.kernels.terminal(y, nu, self.p, self.xf, r, gy, gn)
        if not gradients:
            return r, None, None
        return r, gy, gn

    def mayer(self, y: np.ndarray) -> float:
        return float(self.kernels.mayer(self.state_costate(y), self.p))

    # -- integration -----------------------------------------------------------------------------------
    def __call__(self, y0: Sequence[float], t0: float, t1: float, *, jacobian: np.ndarray | None = None,
                 sigma0: Sequence[int] | None = None, mode: Sequence[int | str] | None = None,
                 detect: Sequence[bool] | None = None, t_eval: Sequence[float] | None = None,
                 eval_jacobian: bool = False) -> FlowResult:
        """Integrate from (t0, y0) forward to t1 >= t0.

        Args:
            y0: the state-costate vector (x, lambda), length 2n.
            jacobian: an initial variation Phi0 (2n x k); its image by the flow's derivative,
                saltations included, is returned as ``result.jacobian``.
            sigma0: initial branch signs, one per event (default: the signs at y0).
            mode: per control "standard", "singular" or "regularized" (or their codes).
            detect: per control, whether its events are located (False keeps its branch fixed).
            t_eval: sorted times in [t0, t1] at which y (and with ``eval_jacobian`` Phi) is recorded.
        """
        y0 = self.state_costate(y0, "initial state-costate vector")
        try:
            t0, t1 = float(t0), float(t1)
        except (TypeError, ValueError):
            raise InputError(f"integration times must be numbers, got t0 = {t0!r}, t1 = {t1!r}") from None
        if not (math.isfinite(t0) and math.isfinite(t1)):
            raise InputError(f"integration times must be finite, got t0 = {t0}, t1 = {t1}")
        if t1 < t0:
            raise InputError(f"the flow integrates forward in time: t1 = {t1:g} < t0 = {t0:g}")
        if jacobian is None:
            ncol = 0
            z0 = y0.copy()
        else:
            phi0 = np.asarray(jacobian, dtype=float)
            if phi0.ndim != 2 or phi0.shape[0] != self.ny:
                raise InputError(f"initial variation must be a {self.ny} x k array, got shape {phi0.shape}")
            if not np.all(np.isfinite(phi0)):
                raise InputError(f"initial variation ({phi0.shape[0]} x {phi0.shape[1]}) has non-finite entries")
            ncol = phi0.shape[1]
            z0 = np.concatenate([y0, phi0.ravel()])
        s0 = self._zeros_e if sigma0 is None else self.sigma_vector(sigma0)
        md = self.mode_vector(mode)
        if detect is None:
            det = self._all
        else:
            det = np.asarray(detect, dtype=np.bool_)
            if det.shape != (self.m,):
                raise InputError(f"detect must have one flag per control ({self.m}), got shape {det.shape}")
        if t_eval is None:
            te = self._no_times
        else:
            te = np.ascontiguousarray(t_eval, dtype=float)
            if te.ndim != 1 or not np.all(np.isfinite(te)):
                raise InputError("t_eval must be a 1-d array of finite times")
            if te.size and (te[0] < t0 or te[-1] > t1 or np.any(np.diff(te) < 0)):
                raise InputError(f"t_eval must be sorted and lie in [t0, t1] = [{t0:g}, {t1:g}]")
        if eval_jacobian and ncol == 0:
            raise InputError("eval_jacobian needs an initial variation (jacobian=...)")
        if not math.isfinite(np.add.reduce(y0)):
            return FlowResult(converged=False, reason=STATUS_NAMES[4], status=4, t=t0, y=y0, jacobian=None,
                              sigma_start=s0, sigma_end=s0, nsteps=0, nreject=0)
        kd = self._descriptor(md)
        try:
            (status, t, z, nsteps, nreject, _nev, ev_t, ev_i, ev_slope, ev_group, sigma, y_eval, _,
             sigma_start) = self._core.flow(kd, z0, ncol, t0, t1, self.p, s0, md, det, self.rtol, self.atol, self.hmax,
                                      self.max_events, self.sim_tol, self.nsamp, te, bool(eval_jacobian))
        except ZeroDivisionError:       # u_sing = -A/B with B = 0: the compiled kernels keep Python's semantics
            return FlowResult(converged=False, reason=STATUS_NAMES[5], status=5, t=t0, y=y0, jacobian=None,
                              sigma_start=s0, sigma_end=s0, nsteps=0, nreject=0)
        jac = z[self.ny:].reshape(self.ny, ncol).copy() if ncol else None
        jac_eval = None
        if eval_jacobian:
            jac_eval = y_eval[:, self.ny:].reshape(len(te), self.ny, ncol).copy()
            y_eval = y_eval[:, :self.ny].copy()
        status = int(status)
        # sigma and sigma_start are arrays the kernel allocated for this call: no copies needed
        return FlowResult(converged=status == 0, reason=STATUS_NAMES.get(status, f"status {status}"),
                          status=status, t=float(t), y=z[:self.ny].copy(), jacobian=jac,
                          sigma_start=sigma_start, sigma_end=sigma, nsteps=int(nsteps), nreject=int(nreject),
                          t_eval=te, y_eval=y_eval, jacobian_eval=jac_eval,
                          event_log=(ev_t, ev_i, ev_slope, ev_group, self._event_info))

    # -- singular-arc kernels --------------------------------------------------------------------------
    def singular_order(self, control: int) -> int:
        """The order of control ``control``'s singular arc (0: none derived)."""
        if self.law_kinds[control] != "bang":
            return 0
        return int(self.special_kernels((control,)).SINGULAR_ORDER[control])

    def singular(self, control: int, what: str, y: np.ndarray, u: np.ndarray) -> Any:
        """A singular-arc kernel at (y, u): ``what`` in control, control_grad, junction,
        junction_grad, ab, glc (see `pmp_shoot.problem.codegen`)."""
        q = self.singular_order(control)
        if q == 0:
            raise InputError(f"control {self.problem.control_names[control]} has no singular law")
        fn = getattr(self.special_kernels((control,)), f"singular_{what}_{control}")
        y = self.state_costate(y)
        u = np.ascontiguousarray(u, dtype=float)
        shapes = {"control_grad": (self.ny,), "junction": (2 * q,), "junction_grad": (2 * q, self.ny), "ab": (2,)}
        # u_sing = -A/B is undefined where B = 0 (the compiled kernel raises ZeroDivisionError): NaN there
        if what in shapes:
            out = np.empty(shapes[what])
            try:
                fn(y, u, self.p, out)
            except ZeroDivisionError:
                out.fill(np.nan)
            return out
        try:
            return float(fn(y, u, self.p))
        except ZeroDivisionError:
            return float("nan")
