"""The Heun NLP of a problem on one grid, solved by IPOPT (casadi's Opti-free `nlpsol`).

Variables: the states X (n x (N+1)), the controls U (m x N, or m x (N+1) nodal) and, for a free
t_f, one step h_k per cell with h_{k+1} = h_k (t_f = sum h_k; a single t_f variable would couple
every cell in the Lagrangian's Hessian and make casadi's set-up quadratic in N).  For a fixed
t_f, h = t_f / N is a number.  The NLP is

    minimize   g(x_N) + sum_k ell_k  [+ smoothing sum_k sum_i ((u_{k+1,i} - u_{k,i}) / w_i)^2]
    subject to x_{k+1} - Phi(x_k, u_k(, u_{k+1}), h_k) = 0     (k = 0..N-1, `pmp_shoot.direct.heun`),
               x_0 = x(0) and x_N = x(t_f) on the fixed components, psi(x_N) = 0,
               lo <= u <= hi (IPOPT bounds; +-inf where a side is unbounded),
               c(x_k, u_k) <= 0 (the laws' control constraints, the mixed constraints; each control point),
               g(x_k) <= 0 (the state constraints, k = 0..N),
               1e-6/N <= h_k <= t_f_max/N (free t_f; on every step or on h_0 alone, `step_bounds`),

with w_i the width of u_i's interval (1 if unbounded).  For a constant L (minimum time) the
running cost is L sum_k h_k, exactly.  IPOPT has the exact Hessian (casadi's algorithmic
differentiation) and MUMPS.  Its return status is reported as it is, never raised.  A warm start
(an initial point with multipliers) keeps the point where it is (no push off the bounds) and
starts the barrier parameter small; the bound multipliers of u come from the dH/du estimates
(lam_x(u_j) = sigma_j omega_j, `pmp_shoot.direct.costates`).
"""

from __future__ import annotations

import ctypes
import os
import sys
import time
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TextIO

import numpy as np

from ..errors import InputError
from ..problem.statement import Problem
from .costates import costate_estimates
from .data import InitialGuess, Transcription, generic_guess, interpolate_guess
from .heun import HeunFunctions, heun_functions, scheme_offset
from .kkt import NLPLayout, constraint_jacobian, lagrangian_hessian

STEP_BOUNDS = ("auto", "all", "first")
DERIVATIVES = ("cells", "casadi")
_BLAS: dict[str, bool] = {}


def limit_blas_threads(ca: Any) -> None:
    """Put casadi's bundled OpenBLAS (MUMPS's BLAS) on one thread, unless OPENBLAS_NUM_THREADS is
    set: on the KKT systems of a transcription its threads only spin (the vehicle at I = 0.12,
    N = 2000: 2 s instead of 29 s of system time, 28.6 s instead of 34.1 s wall; N = 10^4, the
    default chain: 11 s instead of 79 s of system time).

    The wheel ships the library as three separate files (``.so``, ``.so.0``, ``.so.0.3``, not
    symlinks), each its own instance once loaded: the call must reach the copy MUMPS is linked
    to, so it goes to every copy already mapped into the process (called after the IPOPT plugin
    is loaded), and to the soname copy ``.so.0`` if none is.
    """
    if _BLAS or "OPENBLAS_NUM_THREADS" in os.environ:
        return
    folder = Path(ca.__file__).parent
    try:
        mapped = {line.split()[-1] for line in Path("/proc/self/maps").read_text().splitlines() if "/" in line}
    except OSError:
        mapped = set()
    copies = sorted(folder.glob("libcasadi-tp-openblas.so*"))
    loaded = [p for p in copies if str(p) in mapped or str(p.resolve()) in mapped] or \
        [p for p in copies if p.name.endswith(".so.0")]
    for path in loaded:
        try:
            ctypes.CDLL(str(path)).openblas_set_num_threads(1)
        except (OSError, AttributeError):
            continue
        _BLAS["done"] = True


def step_bounds(problem: Problem, steps: str = "auto") -> str:
    """Which steps of a free t_f carry the bounds 1e-6/N <= h_k <= t_f_max/N: "all" or "first"
    (h_0 alone; the others equal it by the equality rows).

    Bounding every step puts N barrier terms -mu log(h_k - 1e-6/N) in IPOPT's objective, whose
    pull on t_f is N mu / t_f: against a minimum-time objective (gradient L = 1 in every h_k) it
    is harmless, and it is the formulation with which the underwater vehicle's published
    transcription results were found (the branch a start lands on depends on the barrier's path),
    so "auto" keeps it there; against a Bolza cost it dominates early iterations (the lunar landing
    needs thousands of iterations, or fails, against ~15 with h_0 alone), so "auto" bounds h_0
    alone for every problem that is not minimum time.
    """
    if steps not in STEP_BOUNDS:
        raise InputError(f"steps must be one of {STEP_BOUNDS}, got {steps!r}")
    if steps != "auto":
        return steps
    return "all" if problem.minimum_time else "first"


class _Progress:
    """IPOPT iteration callback printing a line every ``every`` iterations to ``stream``."""

    def __init__(self, label: str, every: int, stream: TextIO, tf_slice: slice | None) -> None:
        self.label, self.every, self.stream, self.tf_slice = label, every, stream, tf_slice
        self.count = 0
        self.start = time.perf_counter()

    def make(self, nx: int, ng: int) -> Any:
        import casadi as ca  # optional heavy dependency: only the direct method needs it

        outer = self

        class _Callback(ca.Callback):
            def __init__(self) -> None:
                ca.Callback.__init__(self)
                self.construct("progress", {"enable_fd": False})

            def get_n_in(self) -> int:
                return ca.nlpsol_n_out()

            def get_n_out(self) -> int:
                return 1

            def get_name_in(self, i: int) -> str:
                return ca.nlpsol_out(i)

            def get_name_out(self, i: int) -> str:
                return "ret"

            def get_sparsity_in(self, i: int):
                name = ca.nlpsol_out(i)
                if name == "f":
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
                    f = float(arg[ca.nlpsol_out().index("f")])
                    tf = ""
                    if outer.tf_slice is not None:
                        xv = np.asarray(arg[ca.nlpsol_out().index("x")]).ravel()
                        tf = f"t_f = {float(np.sum(xv[outer.tf_slice])):.8f}, "
                    outer.stream.write(f"  [{outer.label}] iter {outer.count}: {tf}objective = {f:.10g}, "
                                       f"max defect = {np.max(np.abs(g)) if g.size else 0:.1e}, "
                                       f"{time.perf_counter() - outer.start:.1f} s\n")
                    outer.stream.flush()
                return [0]

        return _Callback()


#: the smallest t_f the NLP admits (its steps are bounded below by TF_MIN / N)
TF_MIN = 1e-6


def _bounds(problem: Problem, data, N: int, nU: int, tf_max: float | None, which: str
            ) -> tuple[np.ndarray, np.ndarray]:
    n = problem.n
    lbX = np.full((n, N + 1), -np.inf)
    ubX = np.full((n, N + 1), np.inf)
    fixed0, fixedf = ~np.isnan(data.x0), ~np.isnan(data.xf)
    lbX[fixed0, 0] = ubX[fixed0, 0] = data.x0[fixed0]
    lbX[fixedf, -1] = ubX[fixedf, -1] = data.xf[fixedf]
    lbU = np.tile(data.lo[:, None], (1, nU))
    ubU = np.tile(data.hi[:, None], (1, nU))
    parts_lo = [lbX.ravel(order="F"), lbU.ravel(order="F")]
    parts_hi = [ubX.ravel(order="F"), ubU.ravel(order="F")]
    if problem.tf_free:
        h_lo = np.full(N, TF_MIN / N)
        h_hi = np.full(N, np.inf if tf_max is None else float(tf_max) / N)
        if which == "first":
            h_lo[1:], h_hi[1:] = -np.inf, np.inf
        parts_lo.append(h_lo)
        parts_hi.append(h_hi)
    return np.concatenate(parts_lo), np.concatenate(parts_hi)


@dataclass
class HeunNLP:
    """The Heun NLP of one grid as casadi MX expressions (module docstring): the variables ``x``
    (vertcat of the symbols ``X``, ``U`` and, free t_f, the steps ``H``), the ``objective`` (the
    ``cost`` plus the smoothing term), the constraints ``g``; ``layout`` says where everything
    lives, ``weights`` are the smoothing term's c_i (None without it)."""

    fns: HeunFunctions
    layout: NLPLayout
    x: Any
    X: Any
    U: Any
    H: Any
    cost: Any
    objective: Any
    g: Any
    weights: np.ndarray | None
    h_fixed: float | None

    def hessian(self) -> Any:
        """IPOPT's ``hess_lag``, assembled cell by cell (`pmp_shoot.direct.kkt`)."""
        return lagrangian_hessian(self.fns, self.layout, self.x, self.X, self.U, self.H,
                                  smoothing_weights=self.weights, h_fixed=self.h_fixed)

    def jacobian(self) -> Any:
        """IPOPT's ``jac_g``, assembled cell by cell (`pmp_shoot.direct.kkt`)."""
        return constraint_jacobian(self.fns, self.layout, self.x, self.X, self.U, self.H, self.g,
                                   h_fixed=self.h_fixed)

    def casadi_derivatives(self) -> tuple[Any, Any]:
        """The same two functions by casadi's algorithmic differentiation of the whole NLP (what
        IPOPT gets with ``derivatives="casadi"``): the reference the cell-by-cell ones are
        checked and timed against."""
        import casadi as ca  # optional heavy dependency: only the direct method needs it

        lam_f, lam_g, p = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", self.layout.ng), ca.MX.sym("p", 0)
        hess = ca.triu(ca.hessian(lam_f * self.objective + ca.dot(lam_g, self.g), self.x)[0])
        return (ca.Function("hess_lag", [self.x, p, lam_f, lam_g], [hess]),
                ca.Function("jac_g", [self.x, p], [self.g, ca.jacobian(self.g, self.x)]))


def heun_nlp(fns: HeunFunctions, data: Any, grid: int, controls: str, smoothing: float = 0.0) -> HeunNLP:
    """The Heun NLP on ``grid`` cells for the problem of ``fns`` with numeric data ``data``
    (`Problem.numeric`): ``controls`` "cell" or "nodal", the ``smoothing`` weight (>= 0)."""
    import casadi as ca  # optional heavy dependency: only the direct method needs it

    nodal = scheme_offset(controls)
    n, m, N = fns.n, fns.m, int(grid)
    nU = N + nodal
    tf_free = bool(np.isnan(data.tf))
    step = fns.stepper(controls).map(N)
    X = ca.MX.sym("X", n, N + 1)
    U = ca.MX.sym("U", m, nU)
    Hs = None
    if tf_free:
        Hs = ca.MX.sym("h", 1, N)
        hrow = Hs
        tf_expr = ca.sum2(Hs)
    else:
        hrow = ca.DM(np.full((1, N), data.tf / N))
        tf_expr = ca.DM(data.tf)
    x_next, ell = step(X[:, :-1], U[:, :-1], U[:, 1:], hrow) if nodal else step(X[:, :-1], U, hrow)
    defects = X[:, 1:] - x_next
    const = fns.lagrange_constant
    running = ca.sum2(ell) if const is None else (tf_expr if const == 1.0 else const * tf_expr)
    cost = running + fns.mayer(X[:, -1])
    objective = cost
    weights = None
    if smoothing > 0 and nU > 1:
        widths = np.where(np.isfinite(data.hi - data.lo), data.hi - data.lo, 1.0)
        weights = smoothing / widths ** 2
        dU = U[:, 1:] - U[:, :-1]
        objective = cost + ca.sum2(ca.sum1(dU * dU * ca.repmat(ca.DM(weights), 1, nU - 1)))
    x = ca.vertcat(*([ca.vec(X), ca.vec(U)] + ([ca.vec(Hs)] if tf_free else [])))
    cons = [ca.vec(defects)] + ([ca.vec(Hs[:, 1:] - Hs[:, :-1])] if tf_free and N > 1 else [])
    if fns.r:
        cons.append(fns.manifold(X[:, -1]))
    if fns.path is not None:        # c(x_k, u_k) <= 0 at every control point (the laws', the mixed ones)
        cons.append(ca.vec(fns.path.map(nU)(X[:, :nU], U)))
    if fns.state_path is not None:  # the state constraints g(x_k) <= 0 at every grid point
        cons.append(ca.vec(fns.state_path.map(N + 1)(X)))
    return HeunNLP(fns, NLPLayout(n, m, N, nodal, tf_free, fns.r), x, X, U, Hs, cost, objective, ca.vertcat(*cons),
                   weights, None if tf_free else float(data.tf) / N)


def solve_grid(problem: Problem, values: Mapping[str, float], grid: int, guess: InitialGuess | None = None, *,
               tol: float = 1e-9, max_iter: int = 3000, progress: int = 0, stream: TextIO | None = None,
               ipopt_options: Mapping[str, Any] | None = None, smoothing: float = 0.0, warm_mu: float = 1e-7,
               tf_max: float | None = None, controls: str = "cell", functions: HeunFunctions | None = None,
               steps: str = "auto", derivatives: str = "cells") -> Transcription:
    """Solve the Heun NLP (module docstring) on a grid of N = ``grid`` cells by IPOPT.

    ``guess``: the initial point (default `generic_guess`; carried to this grid if its shapes
    differ).  ``controls``: "cell" or "nodal" (`pmp_shoot.direct.heun`).  ``progress`` > 0 prints
    a line every that many IPOPT iterations.  ``functions``: the problem's `HeunFunctions` at
    ``values`` (built if not given).  ``steps``: which steps h_k carry the bounds (`step_bounds`).
    ``derivatives``: "cells" (the Hessian of the Lagrangian and the constraint Jacobian assembled
    cell by cell, `pmp_shoot.direct.kkt`) or "casadi" (casadi's own, 3-5 times slower to evaluate;
    the same matrices).  The result's ``history`` has this one solve.
    """
    import casadi as ca  # optional heavy dependency: only the direct method needs it

    nodal = scheme_offset(controls)
    if int(grid) < 1:
        raise InputError(f"grid must be >= 1 cell, got {grid}")
    if derivatives not in DERIVATIVES:
        raise InputError(f"derivatives must be one of {DERIVATIVES}, got {derivatives!r}")
    if not (smoothing >= 0 and np.isfinite(smoothing)):
        raise InputError(f"smoothing must be a number >= 0, got {smoothing}")
    setup_start = time.perf_counter()
    n, m, N = problem.n, problem.m, int(grid)
    data = problem.numeric(values)
    nU = N + nodal
    tf_free = bool(problem.tf_free)
    if guess is None:
        guess = generic_guess(problem, values, N, controls=controls)
    if guess.states.shape != (N + 1, n) or guess.controls.shape != (nU, m):
        guess = interpolate_guess(guess, N, controls=controls)
    fns = functions or heun_functions(problem, values)
    nlp = heun_nlp(fns, data, N, controls, smoothing)
    x, g, objective = nlp.x, nlp.g, nlp.objective
    lbx, ubx = _bounds(problem, data, N, nU, tf_max, step_bounds(problem, steps))
    X_init = np.array(guess.states, float).T
    fixed0, fixedf = ~np.isnan(data.x0), ~np.isnan(data.xf)
    X_init[fixed0, 0], X_init[fixedf, -1] = data.x0[fixed0], data.xf[fixedf]
    U_init = np.clip(np.array(guess.controls, float).T, data.lo[:, None], data.hi[:, None])
    x0 = [X_init.ravel(order="F"), U_init.ravel(order="F")]
    if tf_free:
        tf0 = guess.tf if tf_max is None else min(guess.tf, float(tf_max))
        x0.append(np.full(N, tf0 / N))
    opts: dict[str, Any] = {"ipopt.tol": tol, "ipopt.acceptable_tol": max(tol * 1e3, 1e-6),
                            "ipopt.max_iter": int(max_iter), "ipopt.linear_solver": "mumps", "ipopt.print_level": 0,
                            "ipopt.sb": "yes", "print_time": False, "ipopt.mu_strategy": "adaptive"}
    ng_extra = nlp.layout.n_step_rows
    n_path = fns.path_rows * nU + fns.state_rows * (N + 1)
    lbg, ubg = np.zeros(nlp.layout.ng + n_path), np.zeros(nlp.layout.ng + n_path)
    lbg[nlp.layout.ng:] = -np.inf
    args: dict[str, Any] = {"x0": np.concatenate(x0), "lbx": lbx, "ubx": ubx, "lbg": lbg, "ubg": ubg}
    if n_path:
        derivatives = "casadi"      # the cell-by-cell assembly knows the defects, steps and manifold only
    if guess.multipliers is not None and np.shape(guess.multipliers) == (N, n):
        push = 1e-9
        opts.update({"ipopt.warm_start_init_point": "yes", "ipopt.warm_start_bound_push": push,
                     "ipopt.warm_start_bound_frac": push, "ipopt.warm_start_slack_bound_push": push,
                     "ipopt.warm_start_slack_bound_frac": push, "ipopt.warm_start_mult_bound_push": push,
                     "ipopt.mu_init": warm_mu})
        nu0 = np.zeros(fns.r) if guess.nu is None or np.size(guess.nu) != fns.r else -np.asarray(guess.nu, float)
        args["lam_g0"] = np.concatenate([np.asarray(guess.multipliers, float).T.ravel(order="F"),
                                         np.zeros(ng_extra), nu0, np.zeros(n_path)])
        if guess.switching is not None and np.shape(guess.switching) == (nU, m):
            weight = np.full(nU, guess.tf / N)          # lam_x(u_j) = sigma_j omega_j
            if nodal:
                weight[[0, -1]] *= 0.5
            lam_u = np.asarray(guess.switching, float).T * weight[None, :]
            args["lam_x0"] = np.concatenate([np.zeros(n * (N + 1)), lam_u.ravel(order="F"),
                                             np.zeros(N if tf_free else 0)])
    if progress:
        nx = x.size1()
        tf_slice = slice(nx - N, nx) if tf_free else None
        opts["iteration_callback"] = _Progress(f"N={N}", int(progress), stream or sys.stderr, tf_slice).make(
            nx, g.size1())
    if derivatives == "cells":
        opts["hess_lag"], opts["jac_g"] = nlp.hessian(), nlp.jacobian()
    opts.update(dict(ipopt_options or {}))
    solver = ca.nlpsol("transcription", "ipopt", {"x": x, "f": objective, "g": g}, opts)
    limit_blas_threads(ca)
    cost_fn = ca.Function("cost", [x], [nlp.cost])
    start = time.perf_counter()
    sol = solver(**args)
    seconds = time.perf_counter() - start
    stats = solver.stats()
    status = str(stats.get("return_status", "unknown"))
    iters = int(stats.get("iter_count", 0))
    xs = np.asarray(sol["x"]).ravel()
    nX = n * (N + 1)
    Xv = xs[:nX].reshape((n, N + 1), order="F").T.copy()
    Uv = xs[nX:nX + m * nU].reshape((m, nU), order="F").T.copy()
    tf_v = float(np.sum(xs[nX + m * nU:])) if tf_free else float(data.tf)
    lam_g = np.asarray(sol["lam_g"]).ravel()
    mu = lam_g[:n * N].reshape((n, N), order="F").T.copy()
    nu = -lam_g[n * N + ng_extra:nlp.layout.ng].copy()
    law_rows = fns.path_rows - len(problem.mixed_constraints)
    w_path = lam_g[nlp.layout.ng:nlp.layout.ng + fns.path_rows * nU].reshape((fns.path_rows, nU), order="F").T
    w_state = lam_g[nlp.layout.ng + fns.path_rows * nU:].reshape((fns.state_rows, N + 1), order="F").T
    gv = np.asarray(sol["g"]).ravel()
    gv = np.concatenate([gv[:nlp.layout.ng], np.maximum(gv[nlp.layout.ng:], 0.0)])
    viol = float(np.max(np.abs(gv))) if gv.size else 0.0
    costates, sigma, ham = costate_estimates(fns, Xv, Uv, mu, tf_v / N, bool(nodal))
    history = [{"grid": N, "status": status, "iterations": iters, "tf": tf_v, "seconds": seconds,
                "setup_seconds": start - setup_start, "total_seconds": time.perf_counter() - setup_start,
                "controls": controls}]
    return Transcription(
        converged=status == "Solve_Succeeded", reason=f"IPOPT: {status}", model=problem.name,
        parameters=dict(values), grid=N, tf=tf_v, status=status, iterations=iters, seconds=seconds,
        t=np.linspace(0.0, tf_v, N + 1), states=Xv, controls=Uv, costates=costates, switching=sigma,
        hamiltonian=ham, lower=data.lo.copy(), upper=data.hi.copy(), constraint_violation=viol,
        cost=float(cost_fn(xs)), tf_free=tf_free, multipliers=mu, nu=nu, history=history, control_scheme=controls,
        smoothing=float(smoothing), cost_bias=float(fns.cost_bias), state_constraint_multipliers=w_state.copy(),
        mixed_constraint_multipliers=w_path[:, law_rows:].copy(), problem=problem)
