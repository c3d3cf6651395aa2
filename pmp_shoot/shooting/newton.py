"""The one Newton method of pmp_shoot, for every system S(z) = 0 it solves.

`newton(fun, z0, options)` solves S(z) = 0 (square) or minimizes |S(z)|^2 (more equations than
unknowns) with the exact Jacobian, ``fun(z) -> (S, dS/dz)`` raising `ShootingError` where S is not
defined.  One algorithm, with its globalization chosen by `NewtonOptions`:

- ``"line-search"`` (default): Newton steps (lstsq for an over-determined or singular system)
  with backtracking -- the step is halved while S is undefined, the trial point not admissible
  (``accept``), or the merit |S| (``norm``) does not decrease by the Armijo factor;
- ``"trust-region"``: scipy.optimize.least_squares (``trust_method``: dogbox, trf or lm) with the
  exact Jacobian, from z0; the robust choice far from a solution;
- ``"none"``: plain Newton steps that fail fast (a continuation corrector must converge quickly
  or the step was too long): stop when |S| does not contract by ``contraction``.

When the chosen method stops without converging and ``fallback`` is set, a least-squares
trust-region solve (Levenberg-Marquardt for square systems, trf otherwise) continues from the
best point.  Then up to ``polish`` plain Newton (Gauss-Newton) steps are kept while they reduce
|S| (to the rounding floor).  With ``scale`` the test is relative: |S| <= tol scale(z), the scale
being the magnitude of the quantities the residual is made of (the shooting formulations pass
the largest state or costate at the nodes, `Formulation.residual_scale`); the report says the
tolerance used.  Non-convergence is a reported result (`NewtonReport`: reason and the history of |S|),
never an exception.  ``sparse`` solves the Newton steps with a sparse LU (large multiple-shooting
systems).
"""

from __future__ import annotations

import dataclasses
import math
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg
import scipy.optimize

from ..errors import ShootingError
from ..results import Result

Fun = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]
GLOBALIZATIONS = ("line-search", "trust-region", "none")
#: the default residual tolerance of shooting (|S| <= tol): the one place this default is written
RESIDUAL_TOL = 1e-10
#: the largest residual tolerance a solve accepts (a larger |S| does not make an extremal)
MAX_TOL = 1e-3
#: above this many unknowns a dense trust-region step (O(n^3)) gives way to Newton with a sparse LU
#: (the multiple-shooting Jacobian is block-bidiagonal): 999 segments of a 2-state problem, 4000
#: unknowns, took minutes per dense step
LARGE_SYSTEM = 800


@dataclass(frozen=True)
class NewtonOptions:
    """Options of `newton` (see the module docstring)."""

    tol: float = RESIDUAL_TOL
    max_iter: int = 30
    globalization: str = "line-search"
    trust_method: str = "dogbox"
    max_nfev: int = 300
    fallback: bool = False
    polish: int = 6
    contraction: float = 0.9
    armijo: float = 0.0
    max_halvings: int = 12
    norm: Callable[[np.ndarray, np.ndarray], float] | None = None
    accept: Callable[[np.ndarray], bool] | None = None
    sparse: bool = False
    scale: Callable[[np.ndarray], float] | None = None

    def tolerance(self, z: np.ndarray) -> float:
        """The residual tolerance at z: ``tol`` times the problem's scale there (``scale(z)``, at
        least 1: the magnitude of the states and costates the residual is made of, so that its
        rounding floor stays below the test), or ``tol`` itself without ``scale``."""
        if self.scale is None:
            return self.tol
        try:
            s = float(self.scale(z))
        except (ArithmeticError, ValueError, ShootingError):
            s = 1.0
        return self.tol * (s if math.isfinite(s) and s > 1.0 else 1.0)

    def __post_init__(self) -> None:
        if self.globalization not in GLOBALIZATIONS:
            raise ValueError(f"globalization must be one of {GLOBALIZATIONS}, got {self.globalization!r}")
        if not (math.isfinite(self.tol) and self.tol > 0):
            raise ValueError(f"tol must be a finite number > 0, got {self.tol}")


@dataclass(kw_only=True)
class NewtonReport(Result):
    """Outcome of `newton`: the point reached, |S| there and on the way, and the statistics."""

    SCHEMA = "pmp_shoot.newton/1"

    z: np.ndarray
    residual_norm: float
    history: list[float] = field(default_factory=list)
    iterations: int = 0
    evaluations: int = 0
    condition_number: float = float("nan")
    seconds: float = 0.0
    method: str = ""
    gradient_norm: float = float("nan")
    tolerance: float = float("nan")
    scale: float = 1.0


class _Counted:
    """``fun`` with a one-point cache, an evaluation counter and the history of |S|."""

    def __init__(self, fun: Fun, norm: Callable[[np.ndarray, np.ndarray], float] | None) -> None:
        self.fun, self.norm_fn = fun, norm
        self.key: bytes | None = None
        self.value: tuple[np.ndarray, np.ndarray] | None = None
        self.evaluations = 0
        self.history: list[float] = []

    def __call__(self, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        key = z.tobytes()
        if key != self.key:
            self.evaluations += 1
            self.key, self.value = None, None
            r, J = self.fun(z)
            self.key, self.value = key, (np.asarray(r, float), J)
            self.history.append(self.measure(z, self.value[0]))
        return self.value

    def measure(self, z: np.ndarray, r: np.ndarray) -> float:
        v = float(self.norm_fn(z, r)) if self.norm_fn else float(np.linalg.norm(r))
        return v if math.isfinite(v) else math.inf

    def merit(self, z: np.ndarray) -> float:
        try:
            return self.measure(z, self(z)[0])
        except ShootingError:
            return math.inf


def _step(J, r: np.ndarray, sparse: bool) -> np.ndarray:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        if sparse:
            import scipy.sparse as sps
            import scipy.sparse.linalg as spla  # optional heavy import: only large systems

            return spla.spsolve(J.tocsc() if hasattr(J, "tocsc") else sps.csc_matrix(J), r)
        if J.shape[0] == J.shape[1]:
            try:
                return scipy.linalg.solve(J, r, check_finite=False)
            except (scipy.linalg.LinAlgError, ValueError):
                pass
        return np.linalg.lstsq(J, r, rcond=None)[0]


def _dense(J) -> np.ndarray:
    return J.toarray() if hasattr(J, "toarray") else np.asarray(J)


def newton(fun: Fun, z0: np.ndarray, options: NewtonOptions | None = None) -> NewtonReport:
    """Solve S(z) = 0 (or least squares) from z0; a `NewtonReport`, never an exception."""
    opt = options or NewtonOptions()
    start = time.perf_counter()
    f = _Counted(fun, opt.norm)
    z = np.asarray(z0, float).copy()
    try:
        r, J = f(z)
    except ShootingError as exc:
        return NewtonReport(converged=False, reason=f"shooting function not defined at the guess: {exc}",
                            z=z, residual_norm=math.inf, evaluations=f.evaluations,
                            seconds=time.perf_counter() - start, method=opt.globalization)
    m, nz = r.size, z.size
    best_z, best = z.copy(), f.measure(z, r)
    iterations = 0
    why = ""
    method = opt.globalization
    if nz > LARGE_SYSTEM and m == nz and (opt.globalization == "trust-region" or opt.fallback):
        opt = dataclasses.replace(opt, globalization="line-search", sparse=True, fallback=False)
        method = f"line-search (sparse LU: {nz} unknowns)"
    if best > opt.tolerance(z):
        if opt.globalization == "trust-region":
            z, it, why = _least_squares(f, z, opt, opt.trust_method)
            iterations += it
        else:
            z, it, why = _newton_steps(f, z, opt)
            iterations += it
        zb, vb = z, f.merit(z)
        if vb < best:
            best_z, best = zb.copy(), vb
        if best > opt.tolerance(best_z) and opt.fallback:
            method += " + least-squares"
            z, it, why2 = _least_squares(f, best_z, opt, "lm" if m == nz else "trf")
            iterations += it
            vb = f.merit(z)
            if vb < best:
                best_z, best = z.copy(), vb
                why = why2
    # polish: plain Newton steps kept while they reduce the merit
    z = best_z
    for _ in range(opt.polish):
        if best <= 1e-13 * max(1.0, opt.tolerance(z) / RESIDUAL_TOL) and m == nz:
            break
        try:
            r, J = f(z)
        except ShootingError:
            break
        trial = z - _step(J, r, opt.sparse)
        if opt.accept is not None and not opt.accept(trial):
            break
        vt = f.merit(trial)
        if not vt < best * (1 - 1e-6):
            break
        z, best = trial, vt
        iterations += 1
    cond, grad = math.nan, math.nan
    try:
        r, J = f(z)
        if not hasattr(J, "toarray") and J.shape[0] * J.shape[1] <= 4_000_000:   # a sparse J stays sparse
            Jd = _dense(J)
            if Jd.size:
                s = scipy.linalg.svdvals(Jd)
                cond = float(s[0] / s[-1]) if s[-1] > 0 else math.inf
        grad = float(np.linalg.norm(J.T @ r))
    except (ShootingError, ValueError, np.linalg.LinAlgError):
        pass
    tol = opt.tolerance(z)
    scaled = f" = {opt.tol:.0e} x scale {tol / opt.tol:.3g}" if tol > opt.tol else ""
    converged = best <= tol
    if converged:
        reason = f"converged: |S| = {best:.2e} <= {tol:.2g}{scaled}" if scaled else \
            f"converged: |S| = {best:.2e} <= {opt.tol:.0e}"
    elif m > nz:
        reason = (f"least-squares floor |S| = {best:.3e} ({m} equations > {nz} unknowns; "
                  f"{why or 'stopped'})")
    else:
        reason = f"not converged: |S| = {best:.2e} > {tol:.2g}{scaled} ({why or 'no progress'})" if scaled else \
            f"not converged: |S| = {best:.2e} > {opt.tol:.0e} ({why or 'no progress'})"
    return NewtonReport(converged=converged, reason=reason, z=z, residual_norm=best, history=f.history,
                        iterations=iterations, evaluations=f.evaluations, condition_number=cond,
                        seconds=time.perf_counter() - start, method=method, gradient_norm=grad, tolerance=tol,
                        scale=tol / opt.tol)


def _newton_steps(f: _Counted, z: np.ndarray, opt: NewtonOptions) -> tuple[np.ndarray, int, str]:
    """Newton iterations with the globalization of ``opt`` ("line-search" or "none")."""
    r, J = f(z)
    nr = f.measure(z, r)
    prev = math.inf
    for k in range(opt.max_iter):
        if nr <= opt.tolerance(z):
            return z, k, ""
        if opt.globalization == "none" and k >= 2 and nr > opt.contraction * prev:
            return z, k, f"Newton not contracting (|S| = {nr:.1e})"
        step = _step(J, r, opt.sparse)
        if not np.all(np.isfinite(step)):
            return z, k, "singular Jacobian"
        alpha = 1.0
        halvings = 0 if opt.globalization == "none" else opt.max_halvings
        for _ in range(halvings + 1):
            trial = z - alpha * step
            ok = opt.accept is None or opt.accept(trial)
            if ok:
                try:
                    rt, Jt = f(trial)
                except ShootingError as exc:
                    if opt.globalization == "none":
                        return z, k + 1, f"shooting function undefined: {exc}"
                    rt = None
                if rt is not None:
                    vt = f.measure(trial, rt)
                    if opt.globalization == "none" or vt < (1 - opt.armijo * alpha) * nr:
                        break
            alpha *= 0.5
        else:
            return z, k + 1, f"no decrease of |S| along the Newton direction (|S| = {nr:.1e})"
        prev = nr
        z, r, J, nr = trial, rt, Jt, vt
    return z, opt.max_iter, "" if nr <= opt.tolerance(z) else f"iteration limit ({opt.max_iter})"


def _least_squares(f: _Counted, z: np.ndarray, opt: NewtonOptions, method: str) -> tuple[np.ndarray, int, str]:
    """scipy.optimize.least_squares with the exact Jacobian from z."""
    size = None

    def fun(x: np.ndarray) -> np.ndarray:
        nonlocal size
        try:
            r = f(x)[0]
            size = r.size
            return r
        except ShootingError:
            return np.full(size or x.size, 1e6)

    def jac(x: np.ndarray) -> np.ndarray:
        try:
            return _dense(f(x)[1])
        except ShootingError:
            return np.eye(size or x.size, x.size)

    fun(z)
    if method == "lm" and (size or 0) < z.size:
        method = "trf"
    scale = "jac" if method != "dogbox" else 1.0
    sol = scipy.optimize.least_squares(fun, z, jac=jac, method=method, xtol=1e-15, ftol=1e-15, gtol=1e-15,
                                       max_nfev=opt.max_nfev, x_scale=scale)
    return sol.x, int(sol.nfev), str(sol.message)
