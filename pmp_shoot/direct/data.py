"""The data of a transcription: the solved grid (`Transcription`), initial points of the NLP
(`InitialGuess`: generic, from a control law, carried from another grid), and the JSON form.

A `Transcription` holds the discrete states, controls and the costate estimates of one grid
(`pmp_shoot.direct.costates`); controls live on the cells (``control_scheme`` "cell": u_k on
[t_k, t_{k+1})) or at the grid points ("nodal": u_k at t_k), see `pmp_shoot.direct.heun`.  For
the structure detection a nodal control is the piecewise-constant control on the dual cells
[t_j - h/2, t_j + h/2] clipped to [0, t_f] (`Transcription.control_edges`), whose lengths are the
trapezoidal weights with which the scheme integrates it.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np
import sympy as sp

from ..errors import GuessError
from ..problem.derivation import derive
from ..problem.statement import Problem
from ..results import Result
from .heun import heun_functions, integrate_controls, scheme_offset

#: IPOPT statuses whose point satisfies the constraints (the second is not optimal)
FEASIBLE = ("Solve_Succeeded", "Solved_To_Acceptable_Level")


@dataclass(kw_only=True)
class Transcription(Result):
    """A solved (or failed) Heun transcription on one grid, with its costate estimates.

    ``converged`` is True only for IPOPT's ``Solve_Succeeded`` (``success``, the old key);
    ``feasible`` also for ``Solved_To_Acceptable_Level``.  ``states`` (N+1, n) at t_k = k t_f/N;
    ``controls`` (N, m) on the cells or (N+1, m) at the grid points; ``costates`` (N+1, n) the
    estimates of lambda(t_k); ``switching`` the estimates of dH/du at the control points
    (``control_times``); ``hamiltonian`` (N,) the discrete H (about 0 for a free t_f);
    ``multipliers`` (N, n) the defect multipliers mu_k; ``nu`` the estimate of the terminal
    manifold's multipliers; ``cost`` g(x_N) + sum ell_k (without the smoothing term);
    ``history`` one entry per solve of the mesh refinement; ``cost_bias`` a bound, per unit of
    time, of L minus the running cost minimized (the smoothing of L1 and norm costs);
    ``state_constraint_multipliers`` (N+1, number of state constraints) IPOPT's multipliers w_k >= 0
    of g(x_k) <= 0 and ``mixed_constraint_multipliers`` (control points, number of mixed ones) those
    of c(x_k, u_k) <= 0 (empty without them; `pmp_shoot.direct.junctions` reads them).
    """

    SCHEMA: ClassVar[str] = "pmp_shoot.transcription/2"

    model: str
    parameters: dict[str, float]
    grid: int
    tf: float
    status: str
    iterations: int
    seconds: float
    t: np.ndarray
    states: np.ndarray
    controls: np.ndarray
    costates: np.ndarray
    switching: np.ndarray
    hamiltonian: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    constraint_violation: float
    cost: float = math.nan
    tf_free: bool = True
    multipliers: np.ndarray = field(default_factory=lambda: np.empty((0, 0)))
    nu: np.ndarray = field(default_factory=lambda: np.empty(0))
    history: list[dict] = field(default_factory=list)
    control_scheme: str = "cell"
    smoothing: float = 0.0
    cost_bias: float = 0.0
    state_constraint_multipliers: np.ndarray = field(default_factory=lambda: np.empty((0, 0)))
    mixed_constraint_multipliers: np.ndarray = field(default_factory=lambda: np.empty((0, 0)))
    problem: Any = field(default=None, repr=False, compare=False, metadata={"json": False})

    @property
    def success(self) -> bool:
        return self.status == "Solve_Succeeded"

    @property
    def feasible(self) -> bool:
        return self.status in FEASIBLE

    @property
    def h(self) -> float:
        return self.tf / self.grid

    @property
    def costate0(self) -> np.ndarray:
        return self.costates[0]

    @property
    def state0(self) -> np.ndarray:
        return self.states[0]

    @property
    def nodal(self) -> bool:
        return self.control_scheme == "nodal"

    @property
    def cell_midpoints(self) -> np.ndarray:
        return 0.5 * (self.t[:-1] + self.t[1:])

    @property
    def control_times(self) -> np.ndarray:
        """Where the control values and their dH/du estimates live: grid times or cell midpoints."""
        return self.t.copy() if self.nodal else self.cell_midpoints

    @property
    def control_edges(self) -> np.ndarray:
        """Edges of the cells on which the controls are piecewise constant: the grid ("cell"),
        or the dual cells [t_j - h/2, t_j + h/2] clipped to [0, t_f] ("nodal")."""
        return np.r_[self.t[0], self.cell_midpoints, self.t[-1]] if self.nodal else self.t

    def control_points(self) -> np.ndarray:
        """y = (x, lambda) at the control points: the grid rows (nodal), the average of the two
        ends of each cell (cell controls)."""
        Y = np.hstack([np.asarray(self.states, float), np.asarray(self.costates, float)])
        return Y if self.nodal else 0.5 * (Y[:-1] + Y[1:])

    def summary(self) -> dict[str, Any]:
        """The JSON-able record without the grid arrays (the old keys, and the new ones)."""
        ham = np.asarray(self.hamiltonian)
        return {"converged": bool(self.converged), "reason": self.reason, "model": self.model,
                "parameters": dict(self.parameters), "grid": int(self.grid), "control_scheme": self.control_scheme,
                "tf": float(self.tf), "tf_free": bool(self.tf_free), "cost": float(self.cost),
                "status": self.status, "success": bool(self.success), "iterations": int(self.iterations),
                "seconds": float(self.seconds), "constraint_violation": float(self.constraint_violation),
                "costate0": [float(v) for v in self.costate0], "state0": [float(v) for v in self.state0],
                "nu": [float(v) for v in self.nu], "smoothing": float(self.smoothing),
                "cost_bias": float(self.cost_bias),
                "hamiltonian_range": [float(ham.min()), float(ham.max())] if ham.size else [],
                "history": list(self.history), **self._constrained()}

    def _constrained(self) -> dict[str, Any]:
        """``path_constraints``: the boundary arcs and touch points of a problem with path
        constraints (`pmp_shoot.direct.junctions`), nothing without them."""
        if self.problem is None or not getattr(self.problem, "path_constraints", ()) \
                or self.state_constraint_multipliers.size + self.mixed_constraint_multipliers.size == 0:
            return {}
        from .junctions import constrained_structure

        return {"path_constraints": [c.to_dict() for c in constrained_structure(self)]}

    def to_dict(self, structure: Mapping | None = None, arrays: bool = False, digits: int = 10,
                switching: bool = True) -> dict[str, Any]:
        """The JSON record; with ``arrays`` the grid data, one list per column: ``controls``
        {name: values at the control points}, ``states``, ``costates`` {name: N+1 values at
        t_k = k t_f/N}, ``switching`` {control: dH/du estimates} (left out unless
        ``switching``: `from_dict` then recomputes dH/du from the states and costates)."""
        d: dict[str, Any] = {"schema": self.SCHEMA, **self.summary()}
        d["method"] = ("Heun, controls at the grid points (u_k, u_{k+1} in the two stages), " if self.nodal
                       else "Heun, piecewise-constant controls, ") + "IPOPT (casadi, MUMPS, exact Hessian)"
        if structure is not None:
            d["structure"] = dict(structure)
        if arrays:
            pr = self.problem
            fmt = _formatter(digits)
            d["arrays"] = {
                "controls": {c: fmt(self.controls[:, i]) for i, c in enumerate(pr.control_names)},
                "states": {s: fmt(self.states[:, j]) for j, s in enumerate(pr.state_names)},
                "costates": {f"lambda{j + 1}": fmt(self.costates[:, j]) for j in range(pr.n)}}
            if switching:
                d["arrays"]["switching"] = {c: fmt(self.switching[:, i]) for i, c in enumerate(pr.control_names)}
        return d


def _formatter(digits: int) -> Callable[[np.ndarray], list]:
    return lambda a: [float(f"{v:.{digits}g}") for v in np.ravel(a)]


def switching_estimate(problem: Problem, values: Mapping[str, float], X: np.ndarray, Lam: np.ndarray,
                       U: np.ndarray) -> np.ndarray:
    """dH/du at the rows of (X, Lam, U) from the derivation's expressions (numpy, no kernels)."""
    d = derive(problem)
    subs = {s: float(values[str(s)]) for s in problem.parameters}
    fn = sp.lambdify([*d.x, *d.lam, *d.u], [sp.sympify(e).subs(subs) for e in d.switching_functions], "numpy")
    cols = fn(*X.T, *Lam.T, *U.T)
    return np.column_stack([np.broadcast_to(np.asarray(c, float), (len(U),)) for c in cols])


def _hamiltonian_from_arrays(problem: Problem, values: Mapping[str, float], X: np.ndarray, Lam: np.ndarray,
                             U: np.ndarray, h: float, nodal: bool) -> np.ndarray:
    """The discrete H_k = (lambda_k + lambda_{k+1})/2 . (x_{k+1} - x_k)/h - L on cell k, L by the
    trapezoidal rule at the cell's ends (the arrays of a JSON record have no stage values)."""
    subs = {s: float(values[str(s)]) for s in problem.parameters}
    lag = sp.sympify(problem.lagrange).subs(subs)
    flow = np.einsum("ki,ki->k", 0.5 * (Lam[:-1] + Lam[1:]), X[1:] - X[:-1]) / h
    if lag.is_number:
        return flow - float(lag)
    fn = sp.lambdify([*problem.states, *(c.symbol for c in problem.controls)], lag, "numpy")
    u0, u1 = (U[:-1], U[1:]) if nodal else (U, U)
    la = np.broadcast_to(np.asarray(fn(*X[:-1].T, *u0.T), float), (len(X) - 1,))
    lb = np.broadcast_to(np.asarray(fn(*X[1:].T, *u1.T), float), (len(X) - 1,))
    return flow - 0.5 * (la + lb)


def from_dict(d: Mapping[str, Any], problem: Problem) -> Transcription:
    """A `Transcription` of ``problem`` from `Transcription.to_dict(..., arrays=True)` output
    (schemas pmp_shoot.transcription/1 and /2)."""
    schema = str(d.get("schema", "pmp_shoot.transcription/1"))
    kind, _, version = schema.rpartition("/")
    if kind != "pmp_shoot.transcription" or version not in ("1", "2"):
        raise GuessError(f"expected a pmp_shoot.transcription record, got schema {schema!r}")
    if d.get("model") not in (None, problem.name):
        raise GuessError(f"transcription is for model '{d.get('model')}', not '{problem.name}'")
    try:
        arr = d["arrays"]
        U = np.column_stack([arr["controls"][c] for c in problem.control_names]).astype(float)
        X = np.column_stack([arr["states"][s] for s in problem.state_names]).astype(float)
        Lam = np.column_stack([arr["costates"][f"lambda{j + 1}"] for j in range(problem.n)]).astype(float)
        tf = float(d["tf"])
        status = str(d["status"])
    except (KeyError, TypeError, ValueError) as exc:
        raise GuessError(f"malformed transcription record (with arrays): {exc}") from None
    N = X.shape[0] - 1
    scheme = d.get("control_scheme") or ("nodal" if U.shape[0] == N + 1 else "cell")
    nodal = scheme_offset(scheme)
    if U.shape[0] != N + nodal or Lam.shape != X.shape:
        raise GuessError(f"transcription arrays disagree: {X.shape[0]} states, {U.shape[0]} controls ({scheme})")
    values = problem.parameter_values(d.get("parameters"))
    if "switching" in arr:
        S = np.column_stack([arr["switching"][c] for c in problem.control_names]).astype(float)
    else:
        S = switching_estimate(problem, values, X if nodal else X[:-1], Lam if nodal else Lam[1:], U)
    data = problem.numeric(values)
    ham = _hamiltonian_from_arrays(problem, values, X, Lam, U, tf / N, bool(nodal))
    hist = list(d.get("history", []))
    nu = np.asarray(d.get("nu", []), float)
    return Transcription(
        converged=status == "Solve_Succeeded", reason=d.get("reason") or f"IPOPT: {status}", model=problem.name,
        parameters=values, grid=N, tf=tf, status=status, iterations=int(d.get("iterations", 0)),
        seconds=float(d.get("seconds", 0.0)), t=np.linspace(0.0, tf, N + 1), states=X, controls=U, costates=Lam,
        switching=S, hamiltonian=ham, lower=data.lo, upper=data.hi,
        constraint_violation=float(d.get("constraint_violation", 0.0)), cost=float(d.get("cost", tf)),
        tf_free=bool(d.get("tf_free", problem.tf_free)), multipliers=Lam[1:].copy(), nu=nu, history=hist,
        control_scheme=scheme, smoothing=float(d.get("smoothing", 0.0)),
        cost_bias=float(d.get("cost_bias", 0.0)), problem=problem)


# ----------------------------------------------------------------------------------------------
# initial points of the NLP

@dataclass
class InitialGuess:
    """Initial point of an NLP: t_f, states (N+1, n), controls (N, m) on the cells or (N+1, m) at
    the grid points (the scheme is read off the shapes), optional multipliers (N, n), dH/du
    estimates (the controls' shape) and terminal multipliers nu."""

    tf: float
    states: np.ndarray
    controls: np.ndarray
    multipliers: np.ndarray | None = None
    switching: np.ndarray | None = None
    nu: np.ndarray | None = None


def control_box(lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(centre, half-width) of each control's interval; an unbounded side counts as one unit
    away from the other bound (or from 0 when both are absent)."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    both = np.isfinite(lo) & np.isfinite(hi)
    with np.errstate(invalid="ignore"):
        one_sided = np.where(np.isfinite(lo), lo + 1.0, np.where(np.isfinite(hi), hi - 1.0, 0.0))
        c = np.where(both, 0.5 * (lo + hi), one_sided)
        w = np.where(both, 0.5 * (hi - lo), 1.0)
    return c, w


def boundary_guess(problem: Problem, values: Mapping[str, float]) -> tuple[np.ndarray, np.ndarray]:
    """x(0) and x(t_f) for a guess: the fixed values, the statement's guesses for free ones, else
    the value at the other end (else 0)."""
    data = problem.numeric(values)
    x0, xf = data.x0.copy(), data.xf.copy()
    for i in range(problem.n):
        if np.isnan(x0[i]):
            g = problem.initial_guess[i]
            x0[i] = g if g is not None else (xf[i] if not np.isnan(xf[i]) else 0.0)
    for i in range(problem.n):
        if np.isnan(xf[i]):
            g = problem.final_guess[i]
            xf[i] = g if g is not None else x0[i]
    return x0, xf


def default_tf_guess(problem: Problem, values: Mapping[str, float]) -> float:
    """A rough free t_f: 2 sqrt(d / a), d the largest |x_f - x_0| over the fixed components, a the
    smallest |df/du_i| max(|lo_i|, |hi_i|) at x_0 (finite bounds; 1 for an unbounded control)."""
    data = problem.numeric(values)
    x0, xf = boundary_guess(problem, values)
    c, _ = control_box(data.lo, data.hi)
    subs = {s: float(values[str(s)]) for s in problem.parameters}
    subs.update({s: float(v) for s, v in zip(problem.states, x0)})
    subs.update({ctl.symbol: float(v) for ctl, v in zip(problem.controls, c)})
    acc = []
    for i, ctl in enumerate(problem.controls):
        g = np.array([float(sp.diff(e, ctl.symbol).subs(subs)) for e in problem.dynamics])
        bound = max(abs(v) for v in (data.lo[i], data.hi[i]) if np.isfinite(v)) if np.any(
            np.isfinite([data.lo[i], data.hi[i]])) else 1.0
        a = float(np.max(np.abs(g))) * bound
        if a > 0:
            acc.append(a)
    fixed = ~(np.isnan(data.x0) | np.isnan(data.xf))
    d = float(np.max(np.abs(xf - x0)[fixed])) if np.any(fixed) else 1.0
    a = min(acc) if acc else 1.0
    return max(1.0, 2.0 * math.sqrt(max(d, 1e-12) / a))


def generic_guess(problem: Problem, values: Mapping[str, float], grid: int, tf: float | None = None,
                  seed: int | None = 0, spread: float = 0.25, controls: str = "cell") -> InitialGuess:
    """A guess that needs nothing from the user.

    States: linear between x(0) and x(t_f) (`boundary_guess`).  Controls: the centre of their
    interval (`control_box`) plus, for an integer ``seed``, a reproducible uniform perturbation of
    +-``spread`` half-widths, clipped to the bounds (the unperturbed guess of the underwater vehicle
    is symmetric, and IPOPT converges from it to the straight-line motion u2 = u3 = 0, a KKT point
    that is not optimal).  t_f: fixed, or ``tf``, or `default_tf_guess`.
    """
    data = problem.numeric(values)
    x0, xf = boundary_guess(problem, values)
    if not problem.tf_free:
        tf = data.tf
    elif tf is None:
        tf = default_tf_guess(problem, values)
    s = np.linspace(0.0, 1.0, grid + 1)[:, None]
    X = (1 - s) * x0[None, :] + s * xf[None, :]
    c, w = control_box(data.lo, data.hi)
    U = np.tile(c, (grid + scheme_offset(controls), 1))
    if seed is not None:
        rng = np.random.default_rng(seed)
        U = np.clip(U + spread * w[None, :] * rng.uniform(-1.0, 1.0, U.shape), data.lo, data.hi)
    return InitialGuess(float(tf), X, U)


def interpolate_guess(tr: Transcription | InitialGuess, grid: int, controls: str = "cell") -> InitialGuess:
    """Carry a solution to another grid (normalized time s = t / t_f) and control scheme.

    States and multipliers are interpolated linearly (mu_k lives at t_{k+1}).  Cell controls onto
    cells are sampled at the new cell midpoints (piecewise constant); onto or from nodal controls
    they are interpolated linearly between the times where they live.  dH/du likewise.
    """
    X, U = np.asarray(tr.states), np.asarray(tr.controls)
    N0 = X.shape[0] - 1
    nodal_src = U.shape[0] == N0 + 1
    nodal = bool(scheme_offset(controls))
    s_old = np.linspace(0.0, 1.0, N0 + 1)
    s_new = np.linspace(0.0, 1.0, grid + 1)

    def interp(at_new: np.ndarray, at_old: np.ndarray, A: np.ndarray) -> np.ndarray:
        return np.column_stack([np.interp(at_new, at_old, A[:, j]) for j in range(A.shape[1])])

    Xn = interp(s_new, s_old, X)
    mid = 0.5 * (s_new[:-1] + s_new[1:])
    idx = np.minimum((mid * N0).astype(int), N0 - 1)
    at_old = s_old if nodal_src else 0.5 * (s_old[:-1] + s_old[1:])
    at_new = s_new if nodal else mid

    def carry(A: np.ndarray) -> np.ndarray:
        return A[idx] if not nodal and not nodal_src else interp(at_new, at_old, A)

    mu = getattr(tr, "multipliers", None)
    mun = interp(s_new[1:], s_old[1:], np.asarray(mu)) if mu is not None and np.size(mu) else None
    sig = getattr(tr, "switching", None)
    sign = carry(np.asarray(sig)) if sig is not None and np.size(sig) and np.shape(sig)[0] == U.shape[0] else None
    nu = getattr(tr, "nu", None)
    return InitialGuess(float(tr.tf), Xn, carry(U), mun, sign, None if nu is None else np.asarray(nu, float))


def controls_guess(problem: Problem, values: Mapping[str, float], grid: int, tf: float,
                   control: Callable[[np.ndarray], np.ndarray], controls: str = "cell") -> InitialGuess:
    """A guess from a control law u(t) (vectorized: (len(t), m)), states by the Heun scheme from
    x(0) (`boundary_guess` for free components); u sampled at the cell midpoints ("cell") or at
    the grid points ("nodal")."""
    nodal = scheme_offset(controls)
    x0, _ = boundary_guess(problem, values)
    t = np.linspace(0.0, tf, grid + 1)
    at = t if nodal else 0.5 * (t[:-1] + t[1:])
    U = np.asarray(control(at), float).reshape(grid + nodal, problem.m)
    X, _ = integrate_controls(heun_functions(problem, values), x0, U, tf / grid, controls)
    return InitialGuess(float(tf), X, U)
