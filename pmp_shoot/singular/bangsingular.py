"""Solving a bang-singular arc sequence (`pmp_shoot.shooting.bangsingular.BangSingularShooting`) by THE
Newton: damped Newton for a square system (order-1 arcs), least squares with the residual floor
reported by group of equations, the rank and |J^T S| for an over-determined one (order-2 arcs:
no finite structure exists, the control chatters)."""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.linalg

from ..errors import ShootingError
from ..results import Result
from ..shooting.arcspec import ArcSpec, parse_structure
from ..shooting.bangsingular import BangSingularShooting
from ..shooting.newton import RESIDUAL_TOL, NewtonOptions, NewtonReport, newton

__all__ = ["ArcSpec", "BangSingularResult", "BangSingularShooting", "arcs_json", "parse_structure", "solve_structure",
           "structure_newton"]


# ---------------------------------------------------------------------------------------------
# solving: THE Newton, square or least squares
# ---------------------------------------------------------------------------------------------

@dataclass(kw_only=True)
class BangSingularResult(Result):
    """Outcome of `solve_structure`: the system's counts and what THE Newton reached.

    ``residual_norm``: |S| at ``z`` (~0 for a square or consistent system, the least-squares
    floor otherwise); ``gradient_norm``: |J^T S| (~0 at a local minimum of |S|^2); ``rank``: the
    numerical rank of J (relative tolerance ``rank_tol``)."""

    SCHEMA = "pmp_shoot.bang_singular_shooting/1"

    method: str
    residual_norm: float
    gradient_norm: float
    equations: int
    unknowns: int
    rank: int
    rank_tol: float
    singular_values: list[float]
    condition_number: float
    groups: dict[str, float]
    boundary_residuals: list[dict]
    tf: float
    times: list[float]
    costate0: list[float]
    iterations: int
    seconds: float
    history: list[float] = field(default_factory=list)
    counts: dict = field(default_factory=dict)
    checks: dict = field(default_factory=dict)
    z: np.ndarray = field(default_factory=lambda: np.empty(0), metadata={"json": False})
    report: NewtonReport | None = field(default=None, metadata={"json": False})

    def to_dict(self, shoot: BangSingularShooting | None = None) -> dict[str, Any]:
        """The JSON record; with ``shoot`` also the arcs, the node values and the structure."""
        d = super().to_dict()
        if shoot is not None and self.z.size:
            d["arcs"] = arcs_json(shoot, self.z)
            d["node_values"] = [[float(x) for x in y] for y in shoot.node_values(self.z)]
            d["structure"] = [dict(zip(shoot.names, a.kinds), nodes=a.nodes) for a in shoot.arcs]
        return d


def arcs_json(shoot: BangSingularShooting, z: np.ndarray) -> list[dict]:
    """The arcs as JSON records (singular: {"kind": "singular", "control", "order", "t0", "t1", ...})."""
    b = np.concatenate([[0.0], shoot.times(z)])
    out = []
    for k, a in enumerate(shoot.arcs):
        rec = {"t0": float(b[k]), "t1": float(b[k + 1]), "controls": dict(zip(shoot.names, a.kinds))}
        if a.singular is not None:
            out.append({"kind": "singular", "control": shoot.names[a.singular],
                        "order": shoot.flow.singular_order(a.singular), **rec})
        else:
            out.append({"kind": "bang", **rec})
    return out


def structure_newton(shoot: BangSingularShooting, tol: float = RESIDUAL_TOL, max_nfev: int = 200) -> NewtonOptions:
    """THE Newton's options: damped Newton (least squares as fallback) for a square system,
    trust-region reflective least squares with Gauss-Newton polish for an over-determined one."""
    if shoot.size == shoot.unknowns:
        return NewtonOptions(tol=tol, max_iter=40, globalization="line-search", armijo=1e-4, max_halvings=10,
                             fallback=True, polish=8, max_nfev=max_nfev)
    return NewtonOptions(tol=tol, globalization="trust-region", trust_method="trf", max_nfev=max_nfev, polish=8)


def solve_structure(shoot: BangSingularShooting, z0: np.ndarray, *, tol: float = RESIDUAL_TOL, max_nfev: int = 200,
                    rank_tol: float = 1e-10, inspect: bool = True, samples: int = 101) -> BangSingularResult:
    """THE Newton on the bang-singular system from z0 (`structure_newton`); the counts, rank,
    residual groups and, with ``inspect``, the checks along the result.  Never raises for
    non-convergence."""
    start = time.perf_counter()
    rep = newton(lambda z: shoot(z, jacobian=True), np.asarray(z0, float), structure_newton(shoot, tol, max_nfev))
    z = rep.z
    times = shoot.times(z)
    y0 = shoot.initial_point(z)
    try:
        r, J = shoot(z, jacobian=True)
    except ShootingError as exc:
        return BangSingularResult(
            converged=False, reason=rep.reason if not np.isfinite(rep.residual_norm) else str(exc), method=rep.method,
            residual_norm=float(rep.residual_norm), gradient_norm=float("inf"), equations=shoot.size,
            unknowns=shoot.unknowns, rank=0, rank_tol=rank_tol, singular_values=[], condition_number=float("inf"),
            groups={}, boundary_residuals=[], tf=float(times[-1]), times=[float(t) for t in times],
            costate0=[float(v) for v in y0[shoot.n:]], iterations=int(rep.iterations),
            seconds=time.perf_counter() - start, history=list(rep.history), counts=shoot.counts, z=z, report=rep)
    s = scipy.linalg.svdvals(J)
    rank = int(np.sum(s > rank_tol * s[0])) if s.size and s[0] > 0 else 0
    return BangSingularResult(
        converged=bool(rep.converged), reason=rep.reason, method=rep.method, residual_norm=float(np.linalg.norm(r)),
        gradient_norm=float(np.linalg.norm(J.T @ r)), equations=shoot.size, unknowns=shoot.unknowns, rank=rank,
        rank_tol=rank_tol, singular_values=[float(v) for v in (s[:3].tolist() + s[-5:].tolist())],
        condition_number=float(s[0] / s[-1]) if s[-1] > 0 else float("inf"), groups=shoot.groups(r),
        boundary_residuals=shoot.residual_table(r), tf=float(times[-1]), times=[float(t) for t in times],
        costate0=[float(v) for v in y0[shoot.n:]], iterations=int(rep.iterations),
        seconds=time.perf_counter() - start, history=list(rep.history), counts=shoot.counts,
        checks=shoot.inspect(z, samples) if inspect else {}, z=z, report=rep)
