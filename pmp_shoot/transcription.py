"""Direct transcription of the minimum-time problem: Heun's method, IPOPT through casadi.

The paper (Section IV) discretizes the problem on a uniform grid t_k = k h, h = t_f / N,
k = 0..N, with piecewise-constant controls u_k on [t_k, t_{k+1}) and Heun's method

    w_{k+1} = Phi(w_k, u_k, h) = w_k + h/2 (F(w_k, u_k) + F(w_k + h F(w_k, u_k), u_k)),

F(w, u) = f(w) + sum_i g_i(w) u_i, and solves

    minimize t_f   subject to   w_{k+1} - Phi(w_k, u_k, t_f/N) = 0  (k = 0..N-1),
                                w_0 = w0,  w_N = wf,  lo <= u_k <= hi,  t_f > 0.

Here the NLP is built from the model's own sympy expressions (`sympy.lambdify` onto casadi
symbols, nothing retyped) and solved by IPOPT (exact Hessian by casadi's algorithmic
differentiation, MUMPS).  Mesh refinement solves a coarse grid first and interpolates it
(states, controls, multipliers) onto the finer grid as the next initial point.

Costate estimates (our convention: H = lambda . F, lambda_0 = -1, H = 1).  With casadi's
Lagrangian L = t_f + sum_k mu_k . (w_{k+1} - Phi_k) + (bound terms), stationarity gives

    d/dw_k   :  mu_{k-1} = Phi_w(w_k, u_k, h)^T mu_k        (the discrete costate equation)
    d/dt_f   :  sum_k mu_k . dPhi_k/dt_f = 1                 (the discrete H = 1)
    d/du_k   :  lam_x(u_k) = Phi_u(w_k, u_k, h)^T mu_k       (> 0 at the upper bound)

so that, to the order of the discretization (Hager's discrete adjoint of a Runge-Kutta scheme),

    lambda(t_{k+1}) ~ mu_k  (k = 0..N-1),      lambda(t_0) ~ Phi_w(w_0, u_0, h)^T mu_0,
    phi_i on cell k ~ sigma_{k,i} = (Phi_u(w_k, u_k, h)^T mu_k)_i / h,

with no sign flip and no scaling: mu is the costate of the maximum principle with H = 1, and
the discrete switching function sigma_k has the sign of the maximum condition (u_k = hi where
sigma_k > 0).  `tests/test_transcription.py` checks both signs against the shooting extremal.

Controls at the grid points (``controls="nodal"``; the default ``"cell"`` is the scheme above).
The other common way to write Heun in an AMPL model keeps N + 1 control values u_0..u_N at the
grid times and uses u_k in the first stage and u_{k+1} in the second (the trapezoidal rule for
the control):

    w_{k+1} = Phi(w_k, u_k, u_{k+1}, h) = w_k + h/2 (F(w_k, u_k) + F(w_k + h F(w_k, u_k), u_{k+1})).

The state equation for w_k and the t_f equation are as above (with Phi_k = Phi(w_k, u_k, u_{k+1})),
so lambda(t_{k+1}) ~ mu_k and lambda(t_0) ~ Phi_w(w_0, u_0, u_1, h)^T mu_0 again.  A control
value u_j now enters two cells: with A_k = dPhi_k/du_k and B_k = dPhi_k/du_{k+1},

    d/du_j  :  lam_x(u_j) = A_j^T mu_j + B_{j-1}^T mu_{j-1}      (the missing term at j = 0, N)

and A_j^T mu_j ~ (h/2) g^T lambda(t_j) ~ B_{j-1}^T mu_{j-1} (since mu_{j-1} = Phi_w^T mu_j), so

    phi_i(t_j) ~ sigma_{j,i} = lam_x(u_j)_i / omega_j,   omega_j = h (0 < j < N),  h/2 (j = 0, N),

the trapezoidal weight of node j: the estimate of phi_i sits at the grid point t_j (for cell
controls it sits at the cell midpoint), again with no sign flip and no scaling.  For the structure
detection a nodal control is the piecewise-constant control on the dual cells
[t_j - h/2, t_j + h/2] (clipped to [0, t_f]), whose lengths are exactly the weights omega_j: the
control impulse that the switch placement keeps is the one the scheme integrates.
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import sympy as sp

from .model import ControlAffineModel

#: sympy function names -> casadi functions, for ``sympy.lambdify``
_CASADI_FUNCTIONS: dict[str, Any] = {}


def _casadi_namespace() -> dict[str, Any]:
    import casadi as ca

    if not _CASADI_FUNCTIONS:
        names = ("sin", "cos", "tan", "exp", "log", "sqrt", "sinh", "cosh", "tanh", "atan",
                 "asin", "acos", "atan2", "fabs", "floor", "ceil", "fmin", "fmax")
        _CASADI_FUNCTIONS.update({n: getattr(ca, n) for n in names})
        _CASADI_FUNCTIONS.update({"Abs": ca.fabs, "abs": ca.fabs, "Min": ca.fmin, "Max": ca.fmax,
                                  "sign": ca.sign, "pi": math.pi, "E": math.e,
                                  "Pow": lambda a, b: a ** b})
    return _CASADI_FUNCTIONS


def casadi_field(model: ControlAffineModel, parameters: Mapping[str, float]):
    """The casadi Function F(w, u) = f(w) + sum_i g_i(w) u_i at fixed parameter values.

    Built from the model's sympy expressions by ``sympy.lambdify`` with casadi's functions in
    the namespace (no expression is retyped).
    """
    import casadi as ca

    n, m = model.n, model.m
    u_syms = sp.symbols(f"_u0:{m}", real=True)
    subs = {s: float(parameters[str(s)]) for s in model.parameters}
    exprs = []
    for k in range(n):
        e = sp.sympify(model.drift[k]) + sum(sp.sympify(model.control_fields[i][k]) * u_syms[i]
                                             for i in range(m))
        exprs.append(sp.sympify(e).subs(subs))
    fun = sp.lambdify([*model.states, *u_syms], exprs, modules=[_casadi_namespace()])
    w = ca.SX.sym("w", n)
    u = ca.SX.sym("u", m)
    out = fun(*[w[k] for k in range(n)], *[u[i] for i in range(m)])
    out = [ca.SX(v) if not isinstance(v, ca.SX) else v for v in out]
    return ca.Function("F", [w, u], [ca.vertcat(*out)], ["w", "u"], ["F"])


def heun_step(F):
    """casadi Function Phi(w, u, h) = w + h/2 (F(w, u) + F(w + h F(w, u), u)) (the paper's Heun)."""
    import casadi as ca

    w = ca.SX.sym("w", F.size1_in(0))
    u = ca.SX.sym("u", F.size1_in(1))
    h = ca.SX.sym("h")
    k1 = F(w, u)
    k2 = F(w + h * k1, u)
    return ca.Function("Phi", [w, u, h], [w + h / 2 * (k1 + k2)], ["w", "u", "h"], ["w_next"])


def heun_step_nodal(F):
    """casadi Function Phi(w, u0, u1, h) = w + h/2 (F(w, u0) + F(w + h F(w, u0), u1)): Heun with
    the controls at the grid points (u_k in the first stage, u_{k+1} in the second)."""
    import casadi as ca

    w = ca.SX.sym("w", F.size1_in(0))
    u0 = ca.SX.sym("u0", F.size1_in(1))
    u1 = ca.SX.sym("u1", F.size1_in(1))
    h = ca.SX.sym("h")
    k1 = F(w, u0)
    k2 = F(w + h * k1, u1)
    return ca.Function("Phi_nodal", [w, u0, u1, h], [w + h / 2 * (k1 + k2)],
                       ["w", "u0", "u1", "h"], ["w_next"])


CONTROL_SCHEMES = ("cell", "nodal")


def _scheme(controls: str) -> int:
    """1 for controls at the grid points ("nodal"), 0 for one control per cell ("cell")."""
    if controls not in CONTROL_SCHEMES:
        raise ValueError(f"controls must be one of {CONTROL_SCHEMES}, got {controls!r}")
    return int(controls == "nodal")


# ----------------------------------------------------------------------------------------------

@dataclass
class Transcription:
    """A solved (or failed) discretized problem on one grid, with its costate estimates.

    Attributes:
        grid: N, the number of cells; ``t`` the N+1 grid times (t_k = k t_f / N).
        status: IPOPT's return status ("Solve_Succeeded", "Solved_To_Acceptable_Level",
            "Infeasible_Problem_Detected", ...); ``success`` is True only for an optimal solve.
        states: (N+1, n) w_k;  controls: (N, m) u_k on [t_k, t_{k+1}) (``control_scheme``
            "cell"), or (N+1, m) u_k at t_k ("nodal", see the module docstring).
        costates: (N+1, n) lambda estimates at the grid times (see the module docstring).
        switching: sigma, the discrete switching functions: (N, m) on the cells ("cell") or
            (N+1, m) at the grid points ("nodal"); ``control_times`` says where.
        hamiltonian: (N,) the discrete Hamiltonian mu_k . (w_{k+1} - w_k) / h (about 1).
        history: one entry per grid of the mesh refinement (N, status, iterations, t_f, s).
    """

    model: str
    parameters: dict[str, float]
    grid: int
    tf: float
    status: str
    success: bool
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
    multipliers: np.ndarray = field(default_factory=lambda: np.empty(0))
    history: list[dict] = field(default_factory=list)
    control_scheme: str = "cell"

    @property
    def h(self) -> float:
        return self.tf / self.grid

    @property
    def costate0(self) -> np.ndarray:
        return self.costates[0]

    @property
    def cell_midpoints(self) -> np.ndarray:
        return 0.5 * (self.t[:-1] + self.t[1:])

    @property
    def control_times(self) -> np.ndarray:
        """Where the control values and sigma live: cell midpoints ("cell") or grid times."""
        return self.t.copy() if self.control_scheme == "nodal" else self.cell_midpoints

    @property
    def control_edges(self) -> np.ndarray:
        """Edges of the cells on which the controls are piecewise constant: the grid ("cell"),
        or the dual cells [t_j - h/2, t_j + h/2] clipped to [0, t_f] ("nodal")."""
        if self.control_scheme == "nodal":
            return np.r_[self.t[0], self.cell_midpoints, self.t[-1]]
        return self.t

    @property
    def feasible(self) -> bool:
        return self.status in ("Solve_Succeeded", "Solved_To_Acceptable_Level")

    def summary(self) -> dict[str, Any]:
        """The JSON-able record without the grid arrays."""
        return {"model": self.model, "parameters": dict(self.parameters), "grid": self.grid,
                "control_scheme": self.control_scheme,
                "tf": self.tf, "status": self.status, "success": self.success,
                "iterations": self.iterations, "seconds": self.seconds,
                "constraint_violation": self.constraint_violation,
                "costate0": [float(v) for v in self.costate0],
                "hamiltonian_range": [float(np.min(self.hamiltonian)),
                                      float(np.max(self.hamiltonian))]
                if self.hamiltonian.size else [],
                "history": list(self.history)}


@dataclass
class InitialGuess:
    """Initial point of an NLP: t_f, states (N+1, n), controls (N, m) on the cells or (N+1, m)
    at the grid points (the scheme is read off the shapes), optional multipliers (N, n) and
    switching-function estimates (the controls' shape)."""

    tf: float
    states: np.ndarray
    controls: np.ndarray
    multipliers: np.ndarray | None = None
    switching: np.ndarray | None = None


def generic_guess(model: ControlAffineModel, parameters: Mapping[str, float], grid: int,
                  tf: float | None = None, seed: int | None = 0, spread: float = 0.25,
                  controls: str = "cell") -> InitialGuess:
    """A guess that needs nothing from the user.

    States: linear interpolation of w0 and wf.  Controls: the middle of their box, plus (for an
    integer ``seed``) a reproducible pseudo-random perturbation uniform in +-``spread`` times the
    half-width of the box -- the unperturbed guess is symmetric and for the underwater vehicle
    IPOPT then converges to the 2-singular straight-line motion (u2 = u3 = 0, a KKT point that
    the paper shows is not optimal).  t_f: ``tf`` or `default_tf_guess`.  ``controls``: "cell"
    (N control values) or "nodal" (N + 1).
    """
    w0, wf = (np.array(v) for v in model.boundary_states(parameters))
    lo, hi = (np.array(v) for v in model.bounds(parameters))
    if tf is None:
        tf = default_tf_guess(model, parameters)
    s = np.linspace(0.0, 1.0, grid + 1)[:, None]
    W = (1 - s) * w0[None, :] + s * wf[None, :]
    U = np.tile(0.5 * (lo + hi), (grid + _scheme(controls), 1))
    if seed is not None:
        rng = np.random.default_rng(seed)
        U = U + spread * 0.5 * (hi - lo)[None, :] * rng.uniform(-1.0, 1.0, U.shape)
        U = np.clip(U, lo, hi)
    return InitialGuess(float(tf), W, U)


def default_tf_guess(model: ControlAffineModel, parameters: Mapping[str, float]) -> float:
    """A rough t_f: 2 sqrt(d / a), d the largest |wf - w0|, a the smallest |g_i u_i| at w0."""
    w0, wf = (np.array(v) for v in model.boundary_states(parameters))
    lo, hi = (np.array(v) for v in model.bounds(parameters))
    subs = {s: float(parameters[str(s)]) for s in model.parameters}
    subs.update({s: float(v) for s, v in zip(model.states, w0)})
    acc = []
    for i in range(model.m):
        g = np.array([float(sp.sympify(e).subs(subs)) for e in model.control_fields[i]])
        a = float(np.max(np.abs(g))) * max(abs(lo[i]), abs(hi[i]))
        if a > 0:
            acc.append(a)
    d = float(np.max(np.abs(wf - w0))) if w0.size else 1.0
    a = min(acc) if acc else 1.0
    return max(1.0, 2.0 * math.sqrt(max(d, 1e-12) / a))


def interpolate_guess(tr: Transcription | InitialGuess, grid: int, controls: str = "cell"
                      ) -> InitialGuess:
    """Carry a solution to another grid (normalized time s = t / t_f) and control scheme.

    States and multipliers are interpolated linearly.  Cell controls onto cells are sampled at
    the new cell midpoints (piecewise constant); onto or from nodal controls (``controls`` =
    "nodal", or a source with N + 1 control values) they are interpolated linearly between the
    times where they live (grid points, cell midpoints).  The switching estimates likewise.
    """
    W, U = np.asarray(tr.states), np.asarray(tr.controls)
    N0 = W.shape[0] - 1
    nodal_src = U.shape[0] == N0 + 1
    nodal = bool(_scheme(controls))
    s_old = np.linspace(0.0, 1.0, N0 + 1)
    s_new = np.linspace(0.0, 1.0, grid + 1)
    Wn = np.column_stack([np.interp(s_new, s_old, W[:, j]) for j in range(W.shape[1])])
    mid = 0.5 * (s_new[:-1] + s_new[1:])
    idx = np.minimum((mid * N0).astype(int), N0 - 1)
    at_old = s_old if nodal_src else 0.5 * (s_old[:-1] + s_old[1:])
    at_new = s_new if nodal else mid

    def carry(A: np.ndarray) -> np.ndarray:
        if not nodal and not nodal_src:
            return A[idx]
        return np.column_stack([np.interp(at_new, at_old, A[:, j]) for j in range(A.shape[1])])

    Un = carry(U)
    mu = getattr(tr, "multipliers", None)
    mun = None
    if mu is not None and np.size(mu):
        mu = np.asarray(mu)
        # mu_k lives at t_{k+1}: interpolate on those times
        s_mu_old = s_old[1:]
        s_mu_new = s_new[1:]
        mun = np.column_stack([np.interp(s_mu_new, s_mu_old, mu[:, j]) for j in range(mu.shape[1])])
    sig = getattr(tr, "switching", None)
    sign = None
    if sig is not None and np.size(sig) and np.shape(sig)[0] == U.shape[0]:
        sign = carry(np.asarray(sig))
    return InitialGuess(float(tr.tf), Wn, Un, mun, sign)


def controls_guess(model: ControlAffineModel, parameters: Mapping[str, float], grid: int,
                   tf: float, control: Callable[[np.ndarray], np.ndarray], controls: str = "cell"
                   ) -> InitialGuess:
    """A guess from a control law u(t) (vectorized, (len(t), m)): states by Heun on the grid.

    ``controls`` "cell": u sampled at the cell midpoints; "nodal": at the grid points."""
    nodal = _scheme(controls)
    F = casadi_field(model, parameters)
    w0, _ = model.boundary_states(parameters)
    t = np.linspace(0.0, tf, grid + 1)
    at = t if nodal else 0.5 * (t[:-1] + t[1:])
    U = np.asarray(control(at), float).reshape(grid + nodal, model.m)
    W = np.empty((grid + 1, model.n))
    W[0] = w0
    h = tf / grid
    if nodal:
        Phi2 = heun_step_nodal(F)
        for k in range(grid):
            W[k + 1] = np.asarray(Phi2(W[k], U[k], U[k + 1], h)).ravel()
    else:
        Phi = heun_step(F)
        for k in range(grid):
            W[k + 1] = np.asarray(Phi(W[k], U[k], h)).ravel()
    return InitialGuess(float(tf), W, U)


# ----------------------------------------------------------------------------------------------

class _Progress:
    """IPOPT iteration callback printing a line every ``every`` iterations (to ``stream``)."""

    def __init__(self, label: str, every: int, stream) -> None:
        self.label, self.every, self.stream = label, every, stream
        self.count = 0
        self.ncells = 1
        self.start = time.perf_counter()

    def make(self, nx: int, ng: int):
        import casadi as ca

        outer = self

        class _CB(ca.Callback):
            def __init__(self) -> None:
                ca.Callback.__init__(self)
                self.construct("progress", {"enable_fd": False})

            def get_n_in(self):
                return ca.nlpsol_n_out()

            def get_n_out(self):
                return 1

            def get_name_in(self, i):
                return ca.nlpsol_out(i)

            def get_name_out(self, i):
                return "ret"

            def get_sparsity_in(self, i):
                name = ca.nlpsol_out(i)
                if name in ("f",):
                    return ca.Sparsity.scalar()
                if name in ("x", "lam_x"):
                    return ca.Sparsity.dense(nx)
                if name in ("g", "lam_g"):
                    return ca.Sparsity.dense(ng)
                return ca.Sparsity(0, 0)

            def eval(self, arg):
                outer.count += 1
                if outer.every and outer.count % outer.every == 0:
                    g = np.asarray(arg[ca.nlpsol_out().index("g")]).ravel()
                    xv = np.asarray(arg[ca.nlpsol_out().index("x")]).ravel()
                    f = float(np.sum(xv[-outer.ncells:]))
                    outer.stream.write(f"  [{outer.label}] iter {outer.count}: t_f = {f:.8f}, "
                                       f"max defect = {np.max(np.abs(g)) if g.size else 0:.1e}, "
                                       f"{time.perf_counter() - outer.start:.1f} s\n")
                    outer.stream.flush()
                return [0]

        return _CB()


def solve_grid(model: ControlAffineModel, parameters: Mapping[str, float] | None, grid: int,
               guess: InitialGuess | None = None, *, tol: float = 1e-9, max_iter: int = 3000,
               progress: int = 0, stream=None, ipopt_options: Mapping[str, Any] | None = None,
               smoothing: float = 0.0, warm_mu: float = 1e-7, tf_max: float | None = None,
               controls: str = "cell") -> Transcription:
    """Solve the Heun transcription on one grid of N = ``grid`` cells by IPOPT.

    ``controls``: "cell" (the default: one control value per cell, u_k on [t_k, t_{k+1})) or
    "nodal" (N + 1 values at the grid points, u_k and u_{k+1} in Heun's two stages); see the
    module docstring for both and their costate mappings.
    Non-convergence and infeasibility are reported in ``status`` (IPOPT's own return status),
    never raised.  ``progress`` > 0 prints a line every that many IPOPT iterations.
    """
    import casadi as ca

    if grid < 1:
        raise ValueError("grid must be >= 1")
    nodal = _scheme(controls)
    setup_start0 = time.perf_counter()
    values = model.parameter_values(parameters)
    n, m, N = model.n, model.m, int(grid)
    w0, wf = (np.array(v) for v in model.boundary_states(values))
    lo, hi = (np.array(v) for v in model.bounds(values))
    nU = N + nodal                   # number of control values
    if guess is None:
        guess = generic_guess(model, values, N, controls=controls)
    if guess.states.shape != (N + 1, n) or guess.controls.shape != (nU, m):
        guess = interpolate_guess(guess, N, controls=controls)
    F = casadi_field(model, values)
    Phi = heun_step_nodal(F) if nodal else heun_step(F)
    Phi_map = Phi.map(N)

    # the step h_k is a variable of each cell, with h_{k+1} = h_k: t_f = sum h_k enters the
    # Lagrangian's Hessian only in banded blocks (a single t_f variable couples every cell and
    # makes casadi's Hessian colouring, and so the set-up, quadratic in N)
    W = ca.MX.sym("W", n, N + 1)
    U = ca.MX.sym("U", m, nU)
    Hs = ca.MX.sym("h", 1, N)
    if nodal:
        defects = W[:, 1:] - Phi_map(W[:, :-1], U[:, :-1], U[:, 1:], Hs)
    else:
        defects = W[:, 1:] - Phi_map(W[:, :-1], U, Hs)
    x = ca.vertcat(ca.vec(W), ca.vec(U), ca.vec(Hs))
    g = ca.vertcat(ca.vec(defects), ca.vec(Hs[:, 1:] - Hs[:, :-1]))
    tf = ca.sum2(Hs)
    objective = tf
    if smoothing > 0 and nU > 1:
        dU = U[:, 1:] - U[:, :-1]
        scale = np.array([1.0 / max(hi[i] - lo[i], 1e-300) ** 2 for i in range(m)])
        objective = tf + smoothing * ca.sum2(ca.sum1(dU * dU * ca.repmat(ca.DM(scale), 1, nU - 1)))
    nlp = {"x": x, "f": objective, "g": g}

    lbW = np.full((n, N + 1), -np.inf)
    ubW = np.full((n, N + 1), np.inf)
    lbW[:, 0] = ubW[:, 0] = w0
    lbW[:, -1] = ubW[:, -1] = wf
    lbU = np.tile(lo[:, None], (1, nU))
    ubU = np.tile(hi[:, None], (1, nU))
    lbx = np.concatenate([lbW.ravel(order="F"), lbU.ravel(order="F"), np.full(N, 1e-6 / N)])
    h_max = np.inf if tf_max is None else float(tf_max) / N
    ubx = np.concatenate([ubW.ravel(order="F"), ubU.ravel(order="F"), np.full(N, h_max)])
    W_init = np.array(guess.states, float).T
    W_init[:, 0], W_init[:, -1] = w0, wf
    U_init = np.clip(np.array(guess.controls, float).T, lo[:, None], hi[:, None])
    tf0 = guess.tf if tf_max is None else min(guess.tf, float(tf_max))
    x0 = np.concatenate([W_init.ravel(order="F"), U_init.ravel(order="F"), np.full(N, tf0 / N)])

    opts: dict[str, Any] = {
        "ipopt.tol": tol, "ipopt.acceptable_tol": max(tol * 1e3, 1e-6),
        "ipopt.max_iter": int(max_iter), "ipopt.linear_solver": "mumps",
        "ipopt.print_level": 0, "ipopt.sb": "yes", "print_time": False,
        "ipopt.mu_strategy": "adaptive",
    }
    solver_args: dict[str, Any] = {"x0": x0, "lbx": lbx, "ubx": ubx, "lbg": 0.0, "ubg": 0.0}
    if guess.multipliers is not None and np.shape(guess.multipliers) == (N, n):
        # warm start: keep the interpolated point where it is (no push off the bounds) and
        # start the barrier parameter small; bound multipliers of u_k from sigma_k h
        push = 1e-9
        opts.update({"ipopt.warm_start_init_point": "yes", "ipopt.warm_start_bound_push": push,
                     "ipopt.warm_start_bound_frac": push, "ipopt.warm_start_slack_bound_push": push,
                     "ipopt.warm_start_slack_bound_frac": push,
                     "ipopt.warm_start_mult_bound_push": push, "ipopt.mu_init": warm_mu})
        solver_args["lam_g0"] = np.concatenate([np.asarray(guess.multipliers, float).T.ravel(order="F"),
                                                np.zeros(N - 1)])
        if guess.switching is not None and np.shape(guess.switching) == (nU, m):
            weight = np.full(nU, guess.tf / N)          # lam_x(u_j) = sigma_j omega_j
            if nodal:
                weight[[0, -1]] *= 0.5
            lam_u = np.asarray(guess.switching, float).T * weight[None, :]
            solver_args["lam_x0"] = np.concatenate([np.zeros(n * (N + 1)), lam_u.ravel(order="F"),
                                                    np.zeros(N)])
    callback = None
    if progress:
        prog = _Progress(f"N={N}", int(progress), stream or sys.stderr)
        prog.ncells = N
        callback = prog.make(x.size1(), g.size1())
        opts["iteration_callback"] = callback
    opts.update(dict(ipopt_options or {}))
    setup_start = time.perf_counter()
    solver = ca.nlpsol("transcription", "ipopt", nlp, opts)
    start = time.perf_counter()
    setup = start - setup_start
    sol = solver(**solver_args)
    seconds = time.perf_counter() - start
    stats = solver.stats()
    status = str(stats.get("return_status", "unknown"))
    iters = int(stats.get("iter_count", 0))

    xs = np.asarray(sol["x"]).ravel()
    nW = n * (N + 1)
    Wv = xs[:nW].reshape((n, N + 1), order="F").T.copy()
    Uv = xs[nW:nW + m * nU].reshape((m, nU), order="F").T.copy()
    tf_v = float(np.sum(xs[nW + m * nU:]))
    mu = np.asarray(sol["lam_g"]).ravel()[:n * N].reshape((n, N), order="F").T.copy()
    gv = np.asarray(sol["g"]).ravel()
    viol = float(np.max(np.abs(gv))) if gv.size else 0.0
    estimates = costate_estimates_nodal if nodal else costate_estimates
    costates, sigma, ham = estimates(Phi, Wv, Uv, mu, tf_v / N)
    return Transcription(
        model=model.name, parameters=dict(values), grid=N, tf=tf_v, status=status,
        success=status == "Solve_Succeeded", iterations=iters, seconds=seconds,
        t=np.linspace(0.0, tf_v, N + 1), states=Wv, controls=Uv, costates=costates,
        switching=sigma, hamiltonian=ham, lower=lo, upper=hi, constraint_violation=viol,
        multipliers=mu, control_scheme=controls,
        history=[{"grid": N, "status": status, "iterations": iters, "tf": tf_v,
                  "seconds": seconds, "setup_seconds": setup,
                  "total_seconds": time.perf_counter() - setup_start0, "controls": controls}])


def costate_estimates(Phi, W: np.ndarray, U: np.ndarray, mu: np.ndarray, h: float
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """lambda at the grid times, sigma on the cells and the discrete H from the multipliers mu.

    ``mu`` (N, n) are casadi's multipliers of the defects w_{k+1} - Phi(w_k, u_k, h).  Returns
    (lambda (N+1, n), sigma (N, m), H (N,)) with lambda_0 = Phi_w(w_0, u_0)^T mu_0,
    lambda_{k+1} = mu_k, sigma_k = Phi_u(w_k, u_k)^T mu_k / h, H_k = mu_k . (w_{k+1} - w_k) / h.
    """
    import casadi as ca

    N, n = mu.shape
    m = U.shape[1]
    w = ca.SX.sym("w", n)
    u = ca.SX.sym("u", m)
    hs = ca.SX.sym("h")
    out = Phi(w, u, hs)
    jac = ca.Function("heun_jacobians", [w, u, hs], [ca.jacobian(out, w), ca.jacobian(out, u)])
    jmap = jac.map(N)
    Jw, Ju = jmap(W[:-1].T, U.T, ca.repmat(h, 1, N))
    Jw = np.asarray(Jw).reshape(n, N, n).transpose(1, 0, 2)  # (N, n, n): Jw[k] = dPhi_k/dw
    Ju = np.asarray(Ju).reshape(n, N, m).transpose(1, 0, 2)
    lam = np.empty((N + 1, n))
    lam[1:] = mu
    lam[0] = Jw[0].T @ mu[0]
    sigma = np.einsum("kij,ki->kj", Ju, mu) / h
    ham = np.einsum("ki,ki->k", mu, (W[1:] - W[:-1])) / h
    return lam, sigma, ham


def costate_estimates_nodal(Phi, W: np.ndarray, U: np.ndarray, mu: np.ndarray, h: float
                            ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """`costate_estimates` for controls at the grid points (``Phi`` = `heun_step_nodal`).

    ``U`` (N+1, m).  Returns (lambda (N+1, n), sigma (N+1, m), H (N,)) with lambda as for cell
    controls (lambda_0 = Phi_w(w_0, u_0, u_1)^T mu_0, lambda_{k+1} = mu_k) and
    sigma_j = (A_j^T mu_j + B_{j-1}^T mu_{j-1}) / omega_j, A_k = dPhi_k/du_k,
    B_k = dPhi_k/du_{k+1}, omega_j = h inside and h/2 at j = 0, N (the estimate of phi(t_j)).
    """
    import casadi as ca

    N, n = mu.shape
    m = U.shape[1]
    w = ca.SX.sym("w", n)
    u0 = ca.SX.sym("u0", m)
    u1 = ca.SX.sym("u1", m)
    hs = ca.SX.sym("h")
    out = Phi(w, u0, u1, hs)
    jac = ca.Function("heun_nodal_jacobians", [w, u0, u1, hs],
                      [ca.jacobian(out, w), ca.jacobian(out, u0), ca.jacobian(out, u1)])
    Jw, Ja, Jb = jac.map(N)(W[:-1].T, U[:-1].T, U[1:].T, ca.repmat(h, 1, N))
    Jw = np.asarray(Jw).reshape(n, N, n).transpose(1, 0, 2)
    Ja = np.asarray(Ja).reshape(n, N, m).transpose(1, 0, 2)
    Jb = np.asarray(Jb).reshape(n, N, m).transpose(1, 0, 2)
    lam = np.empty((N + 1, n))
    lam[1:] = mu
    lam[0] = Jw[0].T @ mu[0]
    lam_u = np.zeros((N + 1, m))
    lam_u[:-1] += np.einsum("kij,ki->kj", Ja, mu)
    lam_u[1:] += np.einsum("kij,ki->kj", Jb, mu)
    omega = np.full(N + 1, h)
    omega[[0, -1]] = 0.5 * h
    sigma = lam_u / omega[:, None]
    ham = np.einsum("ki,ki->k", mu, (W[1:] - W[:-1])) / h
    return lam, sigma, ham


def solve(model: ControlAffineModel, parameters: Mapping[str, float] | None = None, *,
          grid: int = 1000, guess: InitialGuess | None = None, grids: Sequence[int] | None = None,
          tf_guess: float | None = None, starts: int = 4, seed: int = 0, spread: float = 0.25,
          tol: float = 1e-9, max_iter: int = 3000, smoothing: float = 0.0, progress: int = 0,
          stream=None, verbose: bool = False, tf_max: float | None = None,
          controls: str = "cell") -> Transcription:
    """Mesh refinement: solve on ``grids`` (default `refinement_grids`), each grid from the
    interpolated solution (states, controls and multipliers) of the previous one.

    ``controls``: "cell" (one control value per cell, the default) or "nodal" (controls at the
    grid points), see `solve_grid`.

    The coarsest grid is solved from ``guess`` if given, else from ``starts`` generic guesses
    (seeds ``seed``, ``seed + 1``, ...) and the feasible solution with the smallest t_f is kept
    (Heun transcriptions of the underwater vehicle have several local minima).  Returns the
    finest grid's `Transcription`; ``history`` records every solve, the starts included.
    """
    values = model.parameter_values(parameters)
    nodal = _scheme(controls)
    if grids is None:
        grids = refinement_grids(grid)
    grids = [int(g) for g in grids]
    out = stream or sys.stderr
    history: list[dict] = []

    def say(tr: Transcription, label: str) -> None:
        if verbose:
            out.write(f"{label}grid N = {tr.grid}: {tr.status}, {tr.iterations} iterations, "
                      f"t_f = {tr.tf:.8f}, {tr.seconds:.2f} s\n")
            out.flush()

    N0 = grids[0]
    if guess is not None:
        same = guess.states.shape[0] == N0 + 1 and guess.controls.shape[0] == N0 + nodal
        init = guess if same else interpolate_guess(guess, N0, controls=controls)
        tr = solve_grid(model, values, N0, init, tol=tol, max_iter=max_iter, progress=progress,
                        stream=stream, smoothing=smoothing, tf_max=tf_max, controls=controls)
        say(tr, "")
        history.extend(tr.history)
    else:
        best = None
        for j in range(max(1, int(starts))):
            init = generic_guess(model, values, N0, tf_guess, seed=seed + j, spread=spread,
                                 controls=controls)
            cand = solve_grid(model, values, N0, init, tol=tol, max_iter=max_iter,
                              progress=progress, stream=stream, smoothing=smoothing, tf_max=tf_max,
                              controls=controls)
            cand.history[0]["start"] = seed + j
            history.extend(cand.history)
            say(cand, f"start {seed + j}: ")
            if best is None or (cand.feasible, -cand.tf) > (best.feasible, -best.tf):
                best = cand
        tr = best
    for N in grids[1:]:
        if not tr.feasible:
            break
        tr = solve_grid(model, values, N, interpolate_guess(tr, N, controls=controls), tol=tol,
                        max_iter=max_iter, progress=progress, stream=stream, smoothing=smoothing,
                        tf_max=tf_max, controls=controls)
        say(tr, "")
        history.extend(tr.history)
    tr.history = history
    return tr


def refinement_grids(grid: int) -> list[int]:
    """Coarse-to-fine grids ending at ``grid``: 100, then factors of about 4-5 (e.g. 100, 1000;
    100, 500, 2000, 10000)."""
    grids = [int(grid)]
    while grids[-1] > 150:
        grids.append(max(100, int(round(grids[-1] / 5))) if grids[-1] > 500 else 100)
    grids = sorted(set(grids))
    return grids


# ----------------------------------------------------------------------------------------------
# JSON

TRANSCRIPTION_SCHEMA = "pmp_shoot.transcription/1"


def _fmt(a: np.ndarray, digits: int) -> list:
    return [float(f"{v:.{digits}g}") for v in np.ravel(a)]


def to_dict(tr: Transcription, structure: dict | None = None, arrays: bool = False,
            digits: int = 10, switching: bool = True) -> dict[str, Any]:
    """The JSON record of a transcription; with ``arrays`` the grid data, one list per column:
    ``controls`` {name: [u_k, k = 0..N-1]} (``control_scheme`` "nodal": k = 0..N, at t_k),
    ``states`` and ``costates`` {name: [.., k = 0..N]}, ``switching`` {control: [sigma_k]}
    (uniform grid t_k = k t_f / N; left out if not ``switching``: `from_dict` then recomputes
    phi_i = lambda_{k+1} . g_i(w_k) on the cells, or lambda_k . g_i(w_k) at the grid points)."""
    from .models import get_model

    d = tr.summary()
    d["schema"] = TRANSCRIPTION_SCHEMA
    d["method"] = ("Heun, controls at the grid points (u_k, u_{k+1} in the two stages), "
                   if tr.control_scheme == "nodal" else "Heun, piecewise-constant controls, ") \
        + "IPOPT (casadi, MUMPS, exact Hessian)"
    if structure is not None:
        d["structure"] = structure
    if arrays:
        model = get_model(tr.model)
        d["arrays"] = {
            "controls": {c: _fmt(tr.controls[:, i], digits) for i, c in enumerate(model.controls)},
            "states": {s: _fmt(tr.states[:, j], digits) for j, s in enumerate(model.state_names)},
            "costates": {f"lambda{j + 1}": _fmt(tr.costates[:, j], digits) for j in range(model.n)},
        }
        if switching:
            d["arrays"]["switching"] = {c: _fmt(tr.switching[:, i], digits)
                                        for i, c in enumerate(model.controls)}
    return d


def from_dict(d: Mapping[str, Any]) -> Transcription:
    """A `Transcription` from `to_dict(..., arrays=True)` output."""
    from .models import get_model

    model = get_model(d["model"])
    arr = d["arrays"]
    U = np.column_stack([arr["controls"][c] for c in model.controls])
    W = np.column_stack([arr["states"][s] for s in model.state_names])
    L = np.column_stack([arr["costates"][f"lambda{j + 1}"] for j in range(model.n)])
    N = W.shape[0] - 1
    scheme = d.get("control_scheme") or ("nodal" if U.shape[0] == N + 1 else "cell")
    nodal = _scheme(scheme)
    values = model.parameter_values(d.get("parameters"))
    if "switching" in arr:
        S = np.column_stack([arr["switching"][c] for c in model.controls])
    else:
        subs = {p: float(values[str(p)]) for p in model.parameters}
        S = np.empty((N + nodal, model.m))
        Ws, Ls = (W, L) if nodal else (W[:-1], L[1:])
        for i in range(model.m):
            g = [sp.sympify(e).subs(subs) for e in model.control_fields[i]]
            G = sp.lambdify(model.states, g, "numpy")
            Gv = np.array([np.broadcast_to(np.asarray(v, float), (N + nodal,))
                           for v in G(*Ws.T)]).T
            S[:, i] = np.einsum("kj,kj->k", Ls, Gv)
    tf = float(d["tf"])
    lo, hi = (np.array(v) for v in model.bounds(values))
    ham = np.einsum("ki,ki->k", L[1:], W[1:] - W[:-1]) / (tf / N)
    return Transcription(model=model.name, parameters=values, grid=N, tf=tf, status=d["status"],
                         success=bool(d.get("success")), iterations=int(d.get("iterations", 0)),
                         seconds=float(d.get("seconds", 0.0)), t=np.linspace(0.0, tf, N + 1),
                         states=W, controls=U, costates=L, switching=S, hamiltonian=ham, lower=lo,
                         upper=hi, constraint_violation=float(d.get("constraint_violation", 0.0)),
                         multipliers=L[1:].copy(), history=list(d.get("history", [])),
                         control_scheme=scheme)
