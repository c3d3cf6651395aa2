"""Second-order sufficient conditions (SSC) for a bang-bang extremal.

The test of Agrachev, Stefani and Zezza (2002) and Maurer and Osmolovskii (2003, 2004), in the
finite-dimensional form of Kaya and Noakes' arc-duration problem (the paper's Section IV,
`pmp_shoot.analysis.arcs`):

1. the Hessian of the Lagrangian (N x N) must be positive definite on the kernel of the Jacobian
   of the constraints (the terminal constraints, and sum xi = T for a fixed final time): with an
   orthonormal kernel basis Z (SVD), the projected Hessian Z^T Lag'' Z -- (N - rows) x (N - rows),
   4 x 4 for the vehicle at I = 2 (the paper: "the Hessian is a 10x10-matrix while the Jacobian
   is 6x10 ... the projected Hessian is a (4x4)-matrix") -- must have positive eigenvalues;
2. the strict bang-bang property: phi_j(t) != 0 except at the switching times of u_j, and at each
   switching time phi_j' != 0 with the sign of the jump (D^k(H) = phi_j'(t_k) [u_j]_k > 0);
3. the theorem in its usual form assumes that different controls do not switch at the same
   instant: simultaneous switches are flagged, and `split_switch_test` checks the variations that
   separate them (a zero-length arc inserted between the two switches, in either order).

The eigenvalues depend on the variables and on the kernel basis (the inertia does not:
Sylvester's law).  They are reported for the arc durations xi_k and for the switching times
t_k = xi_1 + .. + xi_k (k = 1..N, t_N = t_f), both with orthonormal kernel bases.

The whole verification of one extremal (what ``pmp-shoot verify`` runs) is
`pmp_shoot.analysis.verify`.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg

from ..flow.flow import HamiltonianFlow
from ..results import Result
from .arcs import ArcProblem, ArcSolution

BASIS = ("orthonormal basis of ker(dc/dv) from the SVD (scipy.linalg.null_space), "
         "v = durations xi_k or switching times t_k = xi_1+..+xi_k (k = 1..N, t_N = t_f)")


def durations_to_times(N: int) -> np.ndarray:
    """The matrix D with xi = D t (t = (t_1, .., t_{N-1}, t_f)): 1 on the diagonal, -1 below."""
    return np.eye(N) - np.eye(N, k=-1)


def projected_hessian(hessian: np.ndarray, jacobian: np.ndarray,
                      basis: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(Z^T H Z, Z) with Z an orthonormal basis of ker(jacobian) (SVD) unless ``basis`` is given."""
    Z = scipy.linalg.null_space(jacobian) if basis is None else np.asarray(basis, float)
    Hp = Z.T @ hessian @ Z
    return 0.5 * (Hp + Hp.T), Z


def elimination_eigenvalues(hessian: np.ndarray, jacobian: np.ndarray, cond_max: float = 1e10
                            ) -> list[tuple[tuple[int, ...], float]]:
    """The smallest eigenvalue of the reduced Hessian Z^T H Z in every elimination basis of the
    constraints A w = 0 (A = ``jacobian``, r x N of rank r): for each choice of r basic
    variables B with A_B well conditioned (cond <= ``cond_max``), Z = [-A_B^{-1} A_F; I] in the
    order of the variables (the free ones F as coordinates, as a textbook projection by
    elimination does).  Returns ((basic indices), smallest eigenvalue) per basis.

    The signs agree in every basis (Sylvester's law of inertia: positive definiteness on
    ker A does not depend on the basis), the values do not -- the reason a published smallest
    eigenvalue is only comparable with the basis it was computed in."""
    H = np.asarray(hessian, float)
    A = np.atleast_2d(np.asarray(jacobian, float))
    r, N = A.shape
    out = []
    for basic in itertools.combinations(range(N), r):
        AB = A[:, basic]
        if np.linalg.cond(AB) > cond_max:
            continue
        free = [j for j in range(N) if j not in basic]
        Z = np.zeros((N, N - r))
        Z[list(basic)] = -np.linalg.solve(AB, A[:, free])
        Z[free] = np.eye(N - r)
        Hr = Z.T @ H @ Z
        out.append((tuple(basic), float(np.linalg.eigvalsh(0.5 * (Hr + Hr.T))[0])))
    return out


@dataclass(kw_only=True)
class SSCReport(Result):
    """The projected Hessian in both parametrizations, and whether it is positive definite.

    ``converged``: the test could be carried out (finite matrices); ``positive_definite``: its
    verdict; ``reason``: one line."""

    eigenvalues_durations: list[float]
    eigenvalues_switching_times: list[float]
    positive_definite: bool
    kernel_dimension: int
    hessian_shape: tuple[int, int]
    jacobian_shape: tuple[int, int]
    jacobian_rank: int
    basis: str = BASIS
    hessian_eigenvalues: list[float] = field(default_factory=list)


def second_order_test(sol: ArcSolution, tol: float = 0.0) -> SSCReport:
    """Projected Hessian eigenvalues of a KKT point, in durations and in switching times.

    ``positive_definite`` is min eigenvalue > tol in both (they must agree by Sylvester's law).
    A kernel of dimension 0 (as many constraints as arcs) is positive definite vacuously.
    """
    H, J = np.asarray(sol.hessian, float), np.asarray(sol.jacobian, float)
    N = H.shape[0]
    if not (np.all(np.isfinite(H)) and np.all(np.isfinite(J))):
        return SSCReport(converged=False, reason="non-finite Hessian or Jacobian", eigenvalues_durations=[],
                         eigenvalues_switching_times=[], positive_definite=False, kernel_dimension=0,
                         hessian_shape=tuple(H.shape), jacobian_shape=tuple(J.shape), jacobian_rank=0)
    D = durations_to_times(N)
    Hd, _ = projected_hessian(H, J)
    Ht, _ = projected_hessian(D.T @ H @ D, J @ D)
    ed = np.linalg.eigvalsh(Hd) if Hd.size else np.empty(0)
    et = np.linalg.eigvalsh(Ht) if Ht.size else np.empty(0)
    pd = bool((ed.size == 0 or ed[0] > tol) and (et.size == 0 or et[0] > tol))
    k = int(Hd.shape[0])
    if k == 0:
        why = "kernel of the constraints' Jacobian is {0}: positive definite vacuously"
    else:
        why = (f"projected Hessian {k}x{k} {'positive definite' if pd else 'NOT positive definite'}: min eig "
               f"{ed[0]:.4g} (durations), {et[0]:.4g} (switching times)")
    return SSCReport(converged=True, reason=why, eigenvalues_durations=[float(v) for v in ed],
                     eigenvalues_switching_times=[float(v) for v in et], positive_definite=pd,
                     kernel_dimension=k, hessian_shape=tuple(H.shape), jacobian_shape=tuple(J.shape),
                     jacobian_rank=int(np.linalg.matrix_rank(J)),
                     hessian_eigenvalues=[float(v) for v in np.linalg.eigvalsh(H)])


def simultaneous_switches(signs: np.ndarray, xi: np.ndarray, controls: Sequence[str]) -> list[dict]:
    """Arc boundaries where more than one control changes: [{t, boundary, controls}]."""
    t = np.cumsum(xi)
    out = []
    for k in range(len(signs) - 1):
        changed = np.flatnonzero(signs[k] != signs[k + 1])
        if len(changed) > 1:
            out.append({"t": float(t[k]), "boundary": k + 1, "controls": [controls[i] for i in changed]})
    return out


def split_switch_test(problem: ArcProblem, sol: ArcSolution) -> list[dict]:
    """SSC for the variations that separate a simultaneous switch.

    At a boundary where controls i and j switch together, insert a zero-length arc on which only
    i has switched (then only j): the arc problem in N + 1 durations has the same KKT point with
    xi_new = 0, and its gradient there vanishes (phi_i = phi_j = 0 at the switch), so the
    projected Hessian on the kernel of the constraints (dimension N + 1 - rows) tests the
    separated switches too.  Reported for every pair order; only two-control coincidences are
    split.
    """
    signs, xi = problem.signs, sol.xi
    names = problem.problem.control_names
    mu = sol.mu if sol.mu is not None else 0.0
    out = []
    for k in range(len(signs) - 1):
        changed = np.flatnonzero(signs[k] != signs[k + 1])
        if len(changed) != 2:
            continue
        for first in changed:
            mid = signs[k].copy()
            mid[first] = signs[k + 1][first]
            sub = problem.with_signs(np.vstack([signs[:k + 1], mid, signs[k + 1:]]))
            new_xi = np.concatenate([xi[:k + 1], [0.0], xi[k + 1:]])
            r, K, ev, tm = sub.kkt(new_xi, sol.nu, mu)
            M = len(new_xi)
            part = ArcSolution(converged=True, reason="", xi=new_xi, nu=sol.nu, mu=sol.mu, cost=sol.cost,
                               state_tf=sol.state_tf, costate_tf=sol.costate_tf,
                               kkt_residual=float(np.max(np.abs(r))), scaled_residual=sub.measure(r, ev, tm),
                               constraint_residual=0.0, stationarity_residual=0.0, hessian=K[:M, :M],
                               jacobian=tm["A"])
            rep = second_order_test(part)
            out.append({"boundary": k + 1, "t": float(np.sum(xi[:k + 1])), "first": names[first],
                        "kkt_residual": float(np.max(np.abs(r))), "gradient_of_inserted_arc": float(r[k + 1]),
                        "eigenvalues_durations": rep.eigenvalues_durations,
                        "eigenvalues_switching_times": rep.eigenvalues_switching_times,
                        "positive_definite": rep.positive_definite})
    return out


def _sigma(flow: HamiltonianFlow, control_signs: np.ndarray) -> np.ndarray:
    """Branch signs per event of a bang-bang problem from the signs per control."""
    return np.array([int(control_signs[c]) for c in flow.event_control], dtype=np.int64)


def strict_bang_bang(flow: HamiltonianFlow, costate0: np.ndarray, signs: np.ndarray, xi: np.ndarray,
                     samples_per_arc: int = 400, tol: float = 1e-9,
                     nodes: Sequence[tuple[float, Sequence[float]]] = ()) -> dict:
    """The strict bang-bang property along the extremal of a fixed structure.

    Integrates (x, lambda) from (x0, lambda(0)) arc by arc with the structure's controls (no
    event location), samples phi_j on every arc and reports per control:

    - ``wrong_sign_samples``: interior samples with sigma_j phi_j <= 0 (must be 0);
    - ``min_interior_ratio``: min over interior samples of sigma_j phi_j(t) / min(1, d(t)) with
      d(t) the distance to the nearest switch of u_j (about |phi_j'| near a switch, phi_j far
      from one): nonzero inside the arcs;
    - ``slopes``: phi_j'(t_k) = grad(phi_j) . F at each switch of u_j, and
      D^k(H) = phi_j'(t_k) (u_j^+ - u_j^-), which must be > 0.

    - ``endpoints``: phi_j and phi_j' at t = 0 and t_f: phi_j must not vanish there either (the
      property is on the closed interval [0, t_f]); where phi_j = phi_j' = 0 at an end point
      (relative to max |phi_j|), the end point lies on the order-2 singular surface of u_j, where
      the optimal control may chatter (Fuller's phenomenon); ``chattering`` lists every end point
      where phi_j vanishes, and which of the two it is.

    ``holds`` is all of that with the thresholds tol (ratio, D^k(H) and |phi_j| at the end points
    relative to max |phi_j| > tol).

    ``nodes``: (t_j, y(t_j)) of a multiple shooting solution; the integration restarts from
    y(t_j) at t_j.  Integrated from lambda(0) alone, an error e in lambda(0) reaches phi as
    ~ |Phi(t, 0)| e: for the vehicle at I = 0.12 (|dw(t_f)/dxi| ~ 2e6) phi is off by 3e-4 at the
    last switch, which moves its zero by 1.4e-4 and puts samples next to the switch on the wrong
    side.
    """
    m = flow.m
    names = flow.problem.control_names
    tk = np.concatenate([[0.0], np.cumsum(xi)])
    y = np.concatenate([flow.x0, np.asarray(costate0, float)])
    restarts = sorted((float(t), np.asarray(v, float)) for t, v in nodes if 0.0 < float(t) < tk[-1])
    no_detect = np.zeros(m, dtype=bool)
    sw_times: list[list[float]] = [[] for _ in range(m)]
    for k in range(len(signs) - 1):
        for i in np.flatnonzero(signs[k] != signs[k + 1]):
            sw_times[i].append(float(tk[k + 1]))
    wrong = np.zeros(m, dtype=int)
    ratio = np.full(m, np.inf)
    scale = np.zeros(m)
    ends = [_end_values(flow, y, signs[0])]
    slopes: list[dict] = []
    worst_dh = np.inf
    for k in range(len(signs)):
        a, b = tk[k], tk[k + 1]
        if b <= a:
            continue
        sig = _sigma(flow, signs[k])
        te = np.linspace(a, b, samples_per_arc + 2)[1:-1]
        cuts = [a] + [t for t, _ in restarts if a < t < b] + [b]
        y_eval = []
        for c0, c1 in zip(cuts[:-1], cuts[1:]):
            y = next((v for t, v in restarts if t == c0), y)
            mask = (te > c0) & (te <= c1) if c1 < b else (te > c0)
            r = flow(y, c0, c1, sigma0=sig, detect=no_detect, t_eval=te[mask])
            if r.y_eval.size:
                y_eval.append(r.y_eval)
            y = r.y
        Y = np.vstack(y_eval)
        phi = flow.grid(Y, np.tile(sig, (len(Y), 1)))["phi"]
        scale = np.maximum(scale, np.max(np.abs(phi), axis=0))
        for i in range(m):
            v = signs[k][i] * phi[:, i]
            wrong[i] += int(np.count_nonzero(v <= 0))
            d = np.full(len(te), np.inf)
            for s in sw_times[i]:
                d = np.minimum(d, np.abs(te - s))
            ratio[i] = min(ratio[i], float(np.min(v / np.minimum(1.0, d))))
        if k < len(signs) - 1:
            pt = flow.point(y, sigma=sig)
            grad = flow.event_gradient(y)
            for i in np.flatnonzero(signs[k] != signs[k + 1]):
                e = flow.control_events(int(i))[0]
                slope = float(grad[e] @ pt["f"])
                jump = float((flow.hi[i] - flow.lo[i]) * (signs[k + 1][i] - signs[k][i]) / 2)
                dh = slope * jump
                worst_dh = min(worst_dh, dh)
                slopes.append({"t": float(b), "control": names[i], "phi": float(pt["phi"][i]), "slope": slope,
                               "D_H": dh})
    ends.append(_end_values(flow, y, signs[-1]))
    endpoints, chattering, end_ok = {}, [], True
    for i in range(m):
        s = max(1.0, float(scale[i]))
        entry = {}
        for label, (phi_e, dphi_e) in zip(("t0", "tf"), (ends[0][i], ends[1][i])):
            entry[label] = {"phi": phi_e, "dphi": dphi_e}
            if not abs(phi_e) > tol * s:
                end_ok = False
                flat = not abs(dphi_e) > tol * s
                what = ("an order-2 singular surface: the optimal control may chatter there" if flat
                        else "a zero of phi without a switch: chattering finite approximations end this way")
                chattering.append(f"{names[i]} at {'t = 0' if label == 't0' else 't_f'}: phi = {phi_e:.3g}, "
                                  f"phi' = {dphi_e:.3g} ({what})")
        endpoints[names[i]] = entry
    per_control = {names[i]: {"wrong_sign_samples": int(wrong[i]), "min_interior_ratio": float(ratio[i]),
                              "switches": len(sw_times[i])} for i in range(m)}
    holds = bool(np.all(wrong == 0) and np.all(ratio > tol) and (not slopes or worst_dh > tol) and end_ok)
    return {"holds": holds, "controls": per_control, "switches": slopes, "endpoints": endpoints,
            "chattering": chattering, "min_D_H": float(worst_dh) if slopes else None,
            "samples_per_arc": samples_per_arc, "threshold": tol}


def _end_values(flow: HamiltonianFlow, y: np.ndarray, signs: np.ndarray) -> list[tuple[float, float]]:
    """(phi_j, phi_j') at the point y of an arc with control signs ``signs``, per control."""
    sig = _sigma(flow, signs)
    pt = flow.point(y, sigma=sig)
    grad = flow.event_gradient(y)
    return [(float(pt["phi"][i]), float(grad[flow.control_events(i)[0]] @ pt["f"])) for i in range(flow.m)]

