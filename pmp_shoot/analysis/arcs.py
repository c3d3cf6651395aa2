"""The arc-duration problem (Kaya and Noakes) of a fixed bang-bang structure, and its KKT point.

For a bang-bang structure -- the sign vector s^k of the controls on each of the N arcs,
u_j = upper_j on arc k if s^k_j > 0 else lower_j -- the optimal-control problem becomes the
finite-dimensional problem of the paper's Section IV (problem (PM2) of Kaya and Noakes) in the
arc durations xi = (xi_1, .., xi_N):

    minimize   J(xi) = g(x(t_f)) + c(t_f) + L0 sum_k xi_k
    subject to C(xi) = (x_i(t_f) - xf_i for the fixed final components, psi(x(t_f))) = 0,
               sum_k xi_k = T                      (only when the final time T is fixed),

with x' = f(x, u^k) on the k-th arc.  c is the running cost state c' = L(x, u) when L is not a
constant (the compiled arc kernels carry it: ``ARC_COST``); a constant L = L0 (minimum time:
L0 = 1, g = 0) contributes L0 t_f.  Free final components impose nothing: only the fixed rows
and the manifold rows have multipliers.  Its Lagrangian is (the sign convention of pmp_shoot's
arc problem)

    Lag(xi, nu, mu) = J(xi) + nu . C(xi) + mu (sum xi - T),

and stationarity dLag/dxi_k = 0 says that mu = H on every arc (H = lambda . f - L, lambda_0 = -1;
mu = 0 for a free t_f) with the costate of the maximum principle

    lambda(t_f) = -(dg/dx + dC/dx^T nu)       (minimum time, fixed final state: lambda(t_f) = -nu).

Exact derivatives: `ArcProblem.evaluate` integrates the arc state w = (x [, c]), its first
variations S = dw/dv and second variations T = d2w/dv2 with respect to v = (xi, q) -- the
durations and, for parametric sensitivities, selected parameters q -- by the compiled arc sweep
(`pmp_shoot.flow._arc_sweep`, generated kernels ``arc_field``, ``arc_field_z``, ``arc_field_zz``).
The KKT system is solved by the one Newton (`pmp_shoot.shooting.newton`) with the residual
measured relative to the size of its terms and the durations kept >= 0.

Limits: bang-bang problems only (every control bang); x(0) fixed (a free initial component
would be one more variable of the arc problem, not supported); one structure (the arcs'
signs) fixed -- a duration that shrinks to 0 is reported, not removed.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import sympy as sp

from ..errors import ShootingError, StructureError
from ..flow.flow import HamiltonianFlow
from ..problem.derivation import once_per_problem
from ..problem.statement import Problem
from ..results import Result
from ..shooting.newton import NewtonOptions, newton
from ..solution.extremal import Extremal
from ..solution.structure import Structure

STATUS_NEGATIVE_DURATION = 5
SWEEP_STATUS = {0: "ok", 2: "step size too small", 3: "too many steps", 4: "non-finite values",
                STATUS_NEGATIVE_DURATION: "negative arc duration"}


# ----------------------------------------------------------------------------------------------
# The boundary data of the arc problem: g, C, x0(p), T(p) and their derivatives
# ----------------------------------------------------------------------------------------------

class ArcBoundary:
    """The objective's Mayer term g, the terminal constraints C, x(0) and T as functions of
    (x, p), with the derivatives the KKT system and the sensitivities need (lambdified once)."""

    def __init__(self, problem: Problem) -> None:
        x, p = list(problem.states), list(problem.parameters)
        self.n, self.np = len(x), len(p)
        rows, labels = [], []
        for i, xi in enumerate(x):
            if problem.final[i] is not None:
                rows.append(xi - problem.final[i])
                labels.append(f"{xi}(t_f) = {problem.final[i]}")
        for k, psi in enumerate(problem.terminal_manifold):
            rows.append(psi)
            labels.append(f"psi{k + 1} = {sp.sstr(psi)} = 0")
        self.rows = len(rows)
        self.labels = tuple(labels)
        g = problem.mayer
        args = x + p

        def lam(e):
            return sp.lambdify(args, e, modules="numpy")

        self._g = lam(g)
        self._g_x = lam([sp.diff(g, a) for a in x])
        self._g_xx = lam([[sp.diff(g, a, b) for b in x] for a in x])
        self._g_p = lam([sp.diff(g, q) for q in p])
        self._g_xp = lam([[sp.diff(g, a, q) for q in p] for a in x])
        self._c = lam(rows)
        self._c_x = lam([[sp.diff(r, a) for a in x] for r in rows])
        self._c_xx = lam([[[sp.diff(r, a, b) for b in x] for a in x] for r in rows])
        self._c_p = lam([[sp.diff(r, q) for q in p] for r in rows])
        self._c_xp = lam([[[sp.diff(r, a, q) for q in p] for a in x] for r in rows])
        x0 = [sp.sympify(e) for e in problem.initial]
        self._x0_p = sp.lambdify(p, [[sp.diff(e, q) for q in p] for e in x0], modules="numpy")
        self._x0_pp = sp.lambdify(p, [[[sp.diff(e, a, b) for b in p] for a in p] for e in x0], modules="numpy")
        T = problem.final_time if problem.final_time is not None else sp.Integer(0)
        self._T_p = sp.lambdify(p, [sp.diff(T, q) for q in p], modules="numpy")

    def at(self, x: np.ndarray, pv: np.ndarray) -> dict[str, Any]:
        """Every quantity at (x, p) as float arrays of fixed shapes."""
        a = (*[float(v) for v in x], *[float(v) for v in pv])
        n, npar, r = self.n, self.np, self.rows

        def arr(fn, shape):
            return np.array(fn(*a), dtype=float).reshape(shape)

        return {"g": float(self._g(*a)), "g_x": arr(self._g_x, (n,)), "g_xx": arr(self._g_xx, (n, n)),
                "g_p": arr(self._g_p, (npar,)), "g_xp": arr(self._g_xp, (n, npar)),
                "c": arr(self._c, (r,)), "c_x": arr(self._c_x, (r, n)), "c_xx": arr(self._c_xx, (r, n, n)),
                "c_p": arr(self._c_p, (r, npar)), "c_xp": arr(self._c_xp, (r, n, npar))}

    def initial_derivatives(self, pv: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(dx0/dp, d2x0/dp2) at p."""
        a = [float(v) for v in pv]
        return (np.array(self._x0_p(*a), float).reshape(self.n, self.np),
                np.array(self._x0_pp(*a), float).reshape(self.n, self.np, self.np))

    def final_time_gradient(self, pv: np.ndarray) -> np.ndarray:
        """dT/dp (zeros for a free final time)."""
        return np.array(self._T_p(*[float(v) for v in pv]), float).reshape(self.np)


_BOUNDARY: dict[int, tuple[Problem, ArcBoundary]] = {}


def arc_boundary(problem: Problem) -> ArcBoundary:
    """The `ArcBoundary` of ``problem``, built once per problem object."""
    return once_per_problem(_BOUNDARY, problem, ArcBoundary)


# ----------------------------------------------------------------------------------------------
# Results
# ----------------------------------------------------------------------------------------------

@dataclass
class ArcEvaluation:
    """w(t_f; xi) (states, then the cost state if any), its first and second derivatives with
    respect to v = (xi, q), and w at the arc boundaries."""

    status: int
    w_end: np.ndarray
    S: np.ndarray | None          # NA x M
    T: np.ndarray | None          # NA x M x M
    nodes: np.ndarray             # (N+1) x NA
    nsteps: int

    @property
    def ok(self) -> bool:
        return self.status == 0


@dataclass(kw_only=True)
class ArcSolution(Result):
    """A KKT point of the arc problem and the matrices of its second-order test."""

    xi: np.ndarray                      # durations
    nu: np.ndarray                      # multipliers of the terminal constraints C = 0
    mu: float | None                    # multiplier of sum xi = T (fixed t_f; = H), None if t_f is free
    cost: float
    state_tf: np.ndarray                # x(t_f)
    costate_tf: np.ndarray              # lambda(t_f) = -(dg/dx + dC/dx^T nu)
    kkt_residual: float                 # max |KKT residual| (unscaled)
    scaled_residual: float              # the Newton's measure (stationarity rows relative to their terms)
    constraint_residual: float
    stationarity_residual: float
    hessian: np.ndarray                 # d2 Lag / dxi2 (N x N)
    jacobian: np.ndarray                # d(C, sum xi)/dxi ((r [+1]) x N)
    history: list[float] = field(default_factory=list)
    iterations: int = 0
    seconds: float = 0.0
    nodes: np.ndarray = field(default_factory=lambda: np.empty((0, 0)))

    @property
    def tf(self) -> float:
        return float(np.sum(self.xi))

    @property
    def switching_times(self) -> np.ndarray:
        """Arc boundaries t_1 .. t_{N-1} (t_k = xi_1 + ... + xi_k)."""
        return np.cumsum(self.xi)[:-1]


# ----------------------------------------------------------------------------------------------
# The arc problem
# ----------------------------------------------------------------------------------------------

class ArcProblem:
    """The arc-duration problem of a fixed bang-bang structure (see the module docstring).

    Args:
        flow: the problem's flow at the parameter values (its compiled module holds the arc
            kernels and the sweep).
        signs: N x m array of +-1, the control signs on each arc (u_j = upper_j if +1).
        sensitivity: names (aliases allowed) of parameters q carried as extra variables, for
            the parametric sensitivities (their derivatives are the last columns of S and T).
        rtol, atol, hmax: tolerances and largest step of the DOP853 integration of the augmented
            system (one error norm over w, S and T).
    """

    def __init__(self, flow: HamiltonianFlow, signs: np.ndarray, *, sensitivity: Sequence[str] = (),
                 rtol: float = 1e-12, atol: float = 1e-12, hmax: float = 0.25) -> None:
        pr = flow.problem
        bad = [nm for nm, kind in zip(pr.control_names, flow.law_kinds) if kind != "bang"]
        if bad:
            raise StructureError(f"the arc problem needs bang controls only; {', '.join(bad)} "
                                 f"{'is' if len(bad) == 1 else 'are'} smooth in {pr.name}")
        if any(pr.initial_free):
            free = [s for s, f in zip(pr.state_names, pr.initial_free) if f]
            raise StructureError(f"the arc problem needs a fixed initial state; {', '.join(free)}(0) is free")
        signs = np.asarray(signs, dtype=float)
        if signs.ndim != 2 or signs.shape[1] != pr.m or signs.shape[0] < 1:
            raise StructureError(f"signs must be an N x {pr.m} array, got shape {signs.shape}")
        if not np.all(np.abs(signs) == 1.0):
            raise StructureError("every control sign must be +1 or -1 (bang arcs only)")
        self.flow = flow
        self.problem = pr
        self.signs = np.ascontiguousarray(signs)
        self.kernels = flow.kernels
        self.na = int(self.kernels.NA)
        self.cost_state = bool(self.kernels.ARC_COST)
        self.L0 = 0.0 if self.cost_state else float(pr.lagrange)
        self.tf_fixed = None if pr.tf_free else float(flow.tf_fixed)
        self.rtol, self.atol, self.hmax = float(rtol), float(atol), float(hmax)
        self.sensitivity = tuple(pr.canonical(k) for k in sensitivity)
        self.qidx = np.array([pr.parameter_names.index(k) for k in self.sensitivity], dtype=np.int64)
        self.boundary = arc_boundary(pr)
        self.pv = np.asarray(flow.data.p, float)
        self.w0 = np.concatenate([flow.x0, [0.0] if self.cost_state else []])
        x0_p, x0_pp = self.boundary.initial_derivatives(self.pv)
        r = len(self.qidx)
        self.dw0 = np.zeros((self.na, r))
        self.d2w0 = np.zeros((self.na, r, r))
        self.dw0[:self.n] = x0_p[:, self.qidx]
        self.d2w0[:self.n] = x0_pp[:, self.qidx][:, :, self.qidx]

    @property
    def N(self) -> int:
        """Number of arcs."""
        return self.signs.shape[0]

    @property
    def n(self) -> int:
        """Number of states."""
        return self.problem.n

    @property
    def rows(self) -> int:
        """Number of terminal constraints C (fixed final components, then manifold rows)."""
        return self.boundary.rows

    @property
    def values(self) -> dict[str, float]:
        return self.flow.values

    def with_parameters(self, parameters: dict[str, float]) -> ArcProblem:
        """The same structure and options at other parameter values (same compiled kernels)."""
        return ArcProblem(self.flow.with_parameters(parameters), self.signs, sensitivity=self.sensitivity,
                          rtol=self.rtol, atol=self.atol, hmax=self.hmax)

    def with_signs(self, signs: np.ndarray) -> ArcProblem:
        """Another structure of the same problem at the same parameters."""
        return ArcProblem(self.flow, signs, sensitivity=self.sensitivity, rtol=self.rtol, atol=self.atol,
                          hmax=self.hmax)

    # -- the sweep ----------------------------------------------------------------------------
    def evaluate(self, xi: Sequence[float], order: int = 2, with_parameters: bool = False) -> ArcEvaluation:
        """w(t_f; xi) and (order >= 1) S = dw/dv, (order 2) T = d2w/dv2.

        v = xi, or (xi, q) if ``with_parameters`` (q the ``sensitivity`` parameters)."""
        xi = np.ascontiguousarray(xi, dtype=float)
        if xi.shape != (self.N,):
            raise StructureError(f"need {self.N} durations, got shape {xi.shape}")
        qidx = self.qidx if with_parameters else np.empty(0, dtype=np.int64)
        r = len(qidx)
        M = self.N + r
        na = self.na
        S0 = np.zeros((na, M))
        T0 = np.zeros((na, M, M))
        if r:
            S0[:, self.N:] = self.dw0
            T0[:, self.N:, self.N:] = self.d2w0
        nodes = np.empty((self.N + 1, na))
        status, z, nsteps = self.flow.arc_sweep(self.w0, S0, T0, xi, self.signs, self.flow.p, qidx, int(order),
                                                   self.rtol, self.atol, self.hmax, nodes)
        S = z[na:na + na * M].reshape(na, M).copy() if order >= 1 else None
        T = z[na + na * M:].reshape(na, M, M).copy() if order >= 2 else None
        return ArcEvaluation(int(status), z[:na].copy(), S, T, nodes, int(nsteps))

    # -- objective, constraints and their derivatives at the end of the sweep -----------------
    def terms(self, ev: ArcEvaluation, nu: np.ndarray) -> dict[str, Any]:
        """At w(t_f): J, C and, in the arc state w, J_w, C_w, the adjoint p_w = J_w + C_w^T nu
        (lambda(t_f) = -p_w[:n]) and Lag_ww = J_ww + nu . C_ww (plus the raw boundary data)."""
        n, na, r = self.n, self.na, self.rows
        b = self.boundary.at(ev.w_end[:n], self.pv)
        Jw = np.zeros(na)
        Jw[:n] = b["g_x"]
        Jww = np.zeros((na, na))
        Jww[:n, :n] = b["g_xx"]
        Cw = np.zeros((r, na))
        Cw[:, :n] = b["c_x"]
        Cww = np.zeros((r, na, na))
        Cww[:, :n, :n] = b["c_xx"]
        if self.cost_state:
            Jw[n] = 1.0
        J = b["g"] + (ev.w_end[n] if self.cost_state else 0.0)
        pw = Jw + Cw.T @ nu
        Lww = Jww + np.einsum("r,rab->ab", nu, Cww)
        return {"J": J, "C": b["c"], "Jw": Jw, "Cw": Cw, "pw": pw, "Lww": Lww, "boundary": b}

    def cost(self, xi: np.ndarray, ev: ArcEvaluation) -> float:
        """J = g(x(t_f)) + c(t_f) + L0 t_f."""
        return float(self.terms(ev, np.zeros(self.rows))["J"] + self.L0 * np.sum(xi))

    def _split(self, z: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
        N, r = self.N, self.rows
        mu = float(z[N + r]) if self.tf_fixed is not None else 0.0
        return z[:N], z[N:N + r], mu

    def kkt(self, xi: np.ndarray, nu: np.ndarray, mu: float = 0.0
            ) -> tuple[np.ndarray, np.ndarray, ArcEvaluation, dict[str, Any]]:
        """KKT residual (dLag/dxi, C, [sum xi - T]) and its Jacobian [[Lag'', A^T], [A, 0]]
        (A the Jacobian of the constraints); ShootingError if the sweep fails."""
        xi = np.asarray(xi, float)
        nu = np.asarray(nu, float)
        ev = self.evaluate(xi, order=2)
        if not ev.ok:
            raise ShootingError(f"arc integration failed: {SWEEP_STATUS.get(ev.status, ev.status)}")
        N = self.N
        tm = self.terms(ev, nu)
        S = ev.S
        pw = tm["pw"]
        grad = S.T @ pw + self.L0 + mu
        H = np.einsum("a,aij->ij", pw, ev.T) + S.T @ tm["Lww"] @ S
        H = 0.5 * (H + H.T)
        A = tm["Cw"] @ S
        fixed = self.tf_fixed is not None
        if fixed:
            A = np.vstack([A, np.ones((1, N))])
        c = np.concatenate([tm["C"], [np.sum(xi) - self.tf_fixed] if fixed else []])
        m = A.shape[0]
        K = np.zeros((N + m, N + m))
        K[:N, :N] = H
        K[:N, N:] = A.T
        K[N:, :N] = A
        tm.update(grad=grad, A=A, H=H, mu=mu)
        return np.concatenate([grad, c]), K, ev, tm

    def stationarity_scale(self, ev: ArcEvaluation, tm: dict[str, Any]) -> np.ndarray:
        """The size of the terms of each stationarity row: max(1, |L0| + |mu| + sum_a |p_a S_ak|)."""
        return np.maximum(1.0, abs(self.L0) + abs(tm["mu"]) + np.abs(ev.S).T @ np.abs(tm["pw"]))

    def measure(self, r: np.ndarray, ev: ArcEvaluation, tm: dict[str, Any]) -> float:
        """max over the KKT rows of |r_k| / scale_k (`stationarity_scale` for the stationarity
        rows, 1 for the constraints)."""
        N = self.N
        out = float(np.max(np.abs(r[:N]) / self.stationarity_scale(ev, tm)))
        return max(out, float(np.max(np.abs(r[N:]))) if r.size > N else 0.0)

    def multipliers(self, xi: np.ndarray) -> tuple[np.ndarray, float]:
        """Least-squares (nu, mu) of dLag/dxi = 0 at xi (the first-order multiplier estimate)."""
        ev = self.evaluate(xi, order=1)
        if not ev.ok:
            raise ShootingError(f"arc integration failed: {SWEEP_STATUS.get(ev.status, ev.status)}")
        tm = self.terms(ev, np.zeros(self.rows))
        A = (tm["Cw"] @ ev.S).T
        if self.tf_fixed is not None:
            A = np.hstack([A, np.ones((self.N, 1))])
        rhs = -(ev.S.T @ tm["Jw"] + self.L0)
        sol = np.linalg.lstsq(A, rhs, rcond=None)[0]
        return sol[:self.rows], (float(sol[self.rows]) if self.tf_fixed is not None else 0.0)

    def solve(self, xi0: Sequence[float], nu0: Sequence[float] | None = None, mu0: float | None = None, *,
              tol: float = 1e-12, max_iter: int = 30) -> ArcSolution:
        """The KKT point from (xi0, nu0, mu0) by the one Newton (line search, xi >= 0 kept).

        Residuals are measured relative to their terms (`measure`): a stationarity row by
        max(1, |L0| + |mu| + sum_a |p_a S_ak|) (for the vehicle at I = 0.12 |S| ~ 2e6, so the
        integration's relative error alone leaves an absolute residual ~1e-5 there).  Converged
        when that is <= tol, or below 1e3 tol when Newton stalls (the integration's noise floor,
        reported as such).  ``kkt_residual`` is the unscaled max|r|.
        """
        start = time.perf_counter()
        xi = np.asarray(xi0, float).copy()
        if xi.shape != (self.N,):
            raise StructureError(f"need {self.N} durations, got shape {xi.shape}")
        if nu0 is None:
            nu, mu = self.multipliers(xi)
        else:
            nu = np.asarray(nu0, float).copy()
            mu = 0.0 if mu0 is None else float(mu0)
        z0 = np.concatenate([xi, nu, [mu] if self.tf_fixed is not None else []])
        scales: dict[bytes, float] = {}

        def fun(z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            x, v, m = self._split(z)
            if np.any(x < 0):
                raise ShootingError("negative arc duration")
            r, K, ev, tm = self.kkt(x, v, m)
            if len(scales) > 64:
                scales.clear()
            scales[z.tobytes()] = self.measure(r, ev, tm)
            return r, K

        def norm(z: np.ndarray, r: np.ndarray) -> float:
            key = z.tobytes()
            if key not in scales:
                fun(z)
            return scales[key]

        opts = NewtonOptions(tol=tol, max_iter=max_iter, globalization="line-search", max_halvings=20,
                             polish=2, norm=norm, accept=lambda z: bool(np.all(z[:self.N] >= 0.0)))
        rep = newton(fun, z0, opts)
        xi, nu, mu = self._split(rep.z)
        try:
            r, K, ev, tm = self.kkt(xi, nu, mu)
        except ShootingError as exc:
            raise ShootingError(f"the arc problem cannot be evaluated at the start: {exc}") from None
        res = self.measure(r, ev, tm)
        raw = float(np.max(np.abs(r)))
        converged = res <= tol or res <= 1e3 * tol
        if res <= tol:
            reason = f"converged: max|KKT| = {raw:.1e} (scaled {res:.1e} <= {tol:.0e})"
        elif converged:
            reason = f"converged to the integration's noise floor: max|KKT| = {raw:.1e} (scaled {res:.1e})"
        else:
            reason = f"not converged: max|KKT| = {raw:.1e} (scaled {res:.1e}; {rep.reason})"
        N = self.N
        return ArcSolution(
            converged=bool(converged), reason=reason, xi=xi.copy(), nu=nu.copy(),
            mu=mu if self.tf_fixed is not None else None, cost=float(tm["J"] + self.L0 * np.sum(xi)),
            state_tf=ev.w_end[:self.n].copy(), costate_tf=-tm["pw"][:self.n].copy(), kkt_residual=raw,
            scaled_residual=res, constraint_residual=float(np.max(np.abs(r[N:]))) if r.size > N else 0.0,
            stationarity_residual=float(np.max(np.abs(r[:N]))), hessian=K[:N, :N].copy(), jacobian=tm["A"].copy(),
            history=list(rep.history), iterations=int(rep.iterations), seconds=time.perf_counter() - start,
            nodes=ev.nodes)

    def sign_convention(self) -> str:
        """The Lagrangian and the multipliers' relation to the costate, in words."""
        pr = self.problem
        if pr.minimum_time and not pr.terminal_manifold and not any(pr.final_free):
            return "L = sum(xi) + nu.(x(t_f) - x_f); lambda(t_f) = -nu"
        parts = ["L = J(xi) + nu.C(x(t_f))"]
        if self.tf_fixed is not None:
            parts.append(" + mu (sum(xi) - T)")
        return ("".join(parts) + f", C = ({', '.join(self.boundary.labels)}); "
                "lambda(t_f) = -(dg/dx + dC/dx^T nu)" + ("; mu = H" if self.tf_fixed is not None else ""))


# ----------------------------------------------------------------------------------------------
# The structure of a bang-bang extremal
# ----------------------------------------------------------------------------------------------

def structure_of(ext: Extremal, flow: HamiltonianFlow, tol: float = 1e-9) -> tuple[np.ndarray, np.ndarray]:
    """(signs N x m, durations) of a bang-bang Extremal, from its `Structure`.

    StructureError (one line) if an arc is not bang in every control (a control value that is
    neither bound, or an arc kind other than bang)."""
    names = flow.problem.control_names
    lo, hi = np.asarray(flow.lo, float), np.asarray(flow.hi, float)
    if not ext.arcs:
        raise StructureError("the extremal has no arcs")
    for k, arc in enumerate(ext.arcs):
        if len(arc.u) != len(names):
            raise StructureError(f"arc {k + 1} has {len(arc.u)} control values, the problem has {len(names)}")
        for j, name in enumerate(names):
            kind = (arc.kinds or {}).get(name, "bang")
            v = arc.u[j]
            at = v is not None and (abs(v - hi[j]) <= tol * max(1.0, abs(hi[j]))
                                    or abs(v - lo[j]) <= tol * max(1.0, abs(lo[j])))
            if kind != "bang" or not at:
                shown = kind if kind != "bang" else f"u = {v:g}" if v is not None else "u varies"
                raise StructureError(f"arc {k + 1} is not bang in {name} ({shown}): the arc problem needs a "
                                     "bang-bang extremal")
    if not ext.switching_times and not ext.arcs[0].kinds:
        ext = dataclasses.replace(ext, switching_times={name: [] for name in names})
    st = Structure.from_extremal(ext, bounds={nm: (float(a), float(b)) for nm, a, b in zip(names, lo, hi)})
    signs, xi = [], []
    for t0, t1, kinds in st.joint_arcs():
        signs.append([1.0 if kinds[nm] == "bang+" else -1.0 for nm in names])
        xi.append(float(t1) - float(t0))
    return np.array(signs), np.array(xi)
