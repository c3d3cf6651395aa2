"""Parametric sensitivities of a bang-bang extremal from the KKT system of the arc problem.

Along the lines of Kim and Maurer (2003) (the paper's reference [11]): if the KKT point
(xi*, nu*) of the arc problem satisfies the SSC (`pmp_shoot.ssc`), it is a differentiable function
of a model parameter q, and differentiating the KKT equations

    1 + S(xi, q)^T nu = 0,      c(xi, q) = w(t_f; xi, q) - w_f(q) = 0

gives the linear system

    [ L_xixi  S^T ] [ dxi/dq ]     [ L_xiq ]          L_xiq = sum_a nu_a d2 w_a / dxi dq,
    [ S       0   ] [ dnu/dq ] = - [ c_q   ],         c_q   = dw(t_f)/dq - dw_f/dq,

with every derivative exact (the second-order variational equations of `pmp_shoot.arcs` carry q
as an extra variable).  Then dt_k/dq = sum_{j<=k} dxi_j/dq and dt_f/dq = sum dxi/dq, which must
also equal the envelope value dL/dq = nu . c_q (checked and reported).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from .arcs import ArcError, ArcProblem, ArcSolution


@dataclass
class Sensitivities:
    """Derivatives of the durations, switching times, t_f and multipliers w.r.t. parameters."""

    parameters: tuple[str, ...]
    dxi: np.ndarray        # N x r
    dnu: np.ndarray        # n x r
    envelope: np.ndarray   # r: nu . c_q, must equal dt_f/dq

    @property
    def dt(self) -> np.ndarray:
        """d t_k / dq for the arc boundaries t_1..t_{N-1}, N-1 x r."""
        return np.cumsum(self.dxi, axis=0)[:-1]

    @property
    def dtf(self) -> np.ndarray:
        return np.sum(self.dxi, axis=0)

    def to_dict(self) -> dict:
        out = {}
        for j, name in enumerate(self.parameters):
            out[name] = {"dtf": float(self.dtf[j]), "dt": [float(v) for v in self.dt[:, j]],
                         "dxi": [float(v) for v in self.dxi[:, j]],
                         "dnu": [float(v) for v in self.dnu[:, j]],
                         "envelope_dtf": float(self.envelope[j])}
        return out


def kkt_sensitivities(problem: ArcProblem, sol: ArcSolution) -> Sensitivities:
    """Solve the differentiated KKT system at ``sol`` for the problem's ``sensitivity`` parameters."""
    if not problem.sensitivity:
        raise ArcError("the arc problem carries no sensitivity parameters")
    N, n = problem.N, problem.n
    ev = problem.evaluate(sol.xi, order=2, with_parameters=True)
    if not ev.ok:
        raise ArcError("arc integration failed while computing sensitivities")
    nu = sol.nu
    L2 = np.einsum("a,aij->ij", nu, ev.T)
    H = 0.5 * (L2[:N, :N] + L2[:N, :N].T)
    Sx = ev.S[:, :N]
    cq = ev.S[:, N:] - problem.dwf
    K = np.zeros((N + n, N + n))
    K[:N, :N] = H
    K[:N, N:] = Sx.T
    K[N:, :N] = Sx
    rhs = -np.vstack([L2[:N, N:], cq])
    d = scipy.linalg.solve(K, rhs)
    return Sensitivities(problem.sensitivity, d[:N], d[N:], nu @ cq)


def finite_difference_check(problem: ArcProblem, sol: ArcSolution, sens: Sensitivities,
                            steps: Sequence[float] | None = None, tol: float = 1e-12) -> dict:
    """Central differences of re-solved KKT points at q +- h, against the KKT sensitivities.

    Each re-solve is `ArcProblem.solve` at the perturbed parameter from (xi*, nu*).  h defaults
    to 1e-4 max(1, |q|).  Returns per parameter the step, max|dt_fd - dt| over the switching
    times and t_f, and the finite-difference values.
    """
    out = {}
    for j, name in enumerate(sens.parameters):
        q = problem.values[name]
        h = (steps[j] if steps is not None else 1e-4 * max(1.0, abs(q)))
        sols = []
        for sgn in (+1, -1):
            sub = problem.with_parameters({name: q + sgn * h})
            s = sub.solve(sol.xi, sol.nu, tol=tol)
            if not s.converged:
                raise ArcError(f"re-solve at {name} = {q + sgn * h:g} did not converge: {s.reason}")
            sols.append(s)
        dxi = (sols[0].xi - sols[1].xi) / (2 * h)
        dt_fd = np.concatenate([np.cumsum(dxi)[:-1], [np.sum(dxi)]])
        dt = np.concatenate([sens.dt[:, j], [sens.dtf[j]]])
        out[name] = {"step": h, "max_abs_error_dt": float(np.max(np.abs(dt_fd - dt))),
                     "dtf_fd": float(dt_fd[-1]), "dt_fd": [float(v) for v in dt_fd[:-1]]}
    return out
