"""The regularized problem of a bang control, shot by multiple shooting (the chattering treatment).

A bang control u_i whose singular arc has order q = 2 (the underwater vehicle's u3, the paper's
Section IV) cannot be part of a finite bang-singular extremal when it jumps at the junctions: the
optimal control chatters there (McDanell and Powers).  Instead of a finite structure we solve the
regularized problems

    minimize  J_eps = g(x(t_f)) + int_0^{t_f} (L + eps psi(u_i)) dt,     eps > 0,

(same dynamics, bounds and boundary data) whose maximizer is continuous and C-infinity
(`pmp_shoot.problem.singular.regularized_law`): with c, b the centre and half-width of
[lo_i, hi_i] and v = phi_i / (2 eps),

    u_i = c + v / sqrt(1 + (v/b)^2),     psi(u) = 2 b^2 (1 - sqrt(1 - ((u - c)/b)^2)),

for any bounds, asymmetric ones included (u in [0, u_max]); the other controls keep their own
laws (bang controls switch at events).  The normalization is the package's: lambda_0 = -1,
H_eps = H - eps psi(u_i) = lambda . f - L - eps psi, and H_eps = 0 for a free t_f (for the
vehicle: lambda . F - eps psi = 1).  No new flow is needed: `HamiltonianFlow.with_eps` and the
control's mode "regularized" (`regularized_arc`).

Sandwich (minimum time): every regularized solution is admissible for the original problem and
conversely, so for the global minimizers t_f* <= t_f(eps) <= J_eps <= t_f* + eps int psi(u*) and
t_f(eps) - t_f* = o(eps) (envelope theorem); the limit is estimated by fitting
t_f(eps) = t_f* + C eps^r on the last members of a geometric sequence (`extrapolate`).

`RegularizedShooting` is THE multiple shooting (`pmp_shoot.shooting.formulations.MultipleShooting`
on THE assembly) with the regularized control mode and a sparse Jacobian for many nodes: the
regularized singular arcs are stiff (the closed loop phi_i^(2q) = A + B u_i(phi_i/(2 eps)) grows
like exp((|B|/(2 eps))^(1/(2q)) t)), so the shooting segments must shrink like eps^(1/(2q))
(`default_nodes`) and gather on the interior arcs (`adapted_fractions`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from ..errors import InputError
from ..flow.flow import HamiltonianFlow
from ..problem.codegen import MODE_REGULARIZED, MODE_STANDARD
from ..shooting.assembly import ArcMode
from ..shooting.formulations import MultipleShooting
from ..shooting.newton import RESIDUAL_TOL, NewtonOptions, NewtonReport, newton

#: systems with more unknowns than this get a sparse Jacobian
SPARSE_ABOVE = 400


def control_index(problem, control: int | str) -> int:
    """The index of ``control`` (a name or an index) in ``problem``; InputError otherwise."""
    names = problem.control_names
    if isinstance(control, str):
        if control not in names:
            raise InputError(f"problem {problem.name} has no control '{control}' (controls: {', '.join(names)})")
        return names.index(control)
    i = int(control)
    if not 0 <= i < len(names):
        raise InputError(f"control index {i} out of range for problem {problem.name}")
    return i


def regularized_arc(flow: HamiltonianFlow, control: int) -> ArcMode:
    """Control ``control`` in mode "regularized" (its switching events not located: its law is
    continuous), the other controls standard with every event located."""
    m = flow.m
    return ArcMode(mode=tuple(MODE_REGULARIZED if j == control else MODE_STANDARD for j in range(m)),
                   detect=tuple(j != control for j in range(m)))


def interval(flow: HamiltonianFlow, control: int) -> tuple[float, float]:
    """(c, b): centre and half-width of the control's interval [lo, hi]."""
    lo, hi = float(flow.lo[control]), float(flow.hi[control])
    return 0.5 * (lo + hi), 0.5 * (hi - lo)


def stiffness_exponent(flow: HamiltonianFlow, control: int) -> float:
    """1/(2q), q the order of the control's singular arc (2 when none is derived): the segment
    length of the regularized problem must shrink like eps^(1/(2q))."""
    q = flow.singular_order(control) or 2
    return 1.0 / (2.0 * q)


class RegularizedShooting(MultipleShooting):
    """Multiple shooting of the problem regularized in control ``control`` at ``flow.eps``.

    Unknowns and equations are those of `MultipleShooting` (initial unknowns, t_f if free, nu,
    node values; continuity, terminal conditions, H_eps(y(0)) = 0 if t_f is free).  The
    Jacobian is exact (the variational equations through the regularized law, saltations at the
    other controls' switches), a scipy.sparse matrix when ``sparse`` (default: above
    `SPARSE_ABOVE` unknowns).
    """

    def __init__(self, flow: HamiltonianFlow, control: int | str, fractions: Sequence[float] = (0.0, 1.0), *,
                 sparse: bool | None = None) -> None:
        i = control_index(flow.problem, control)
        if flow.law_kinds[i] != "bang":
            raise InputError(f"control {flow.problem.control_names[i]} is smooth: only bang controls are regularized")
        if not flow.eps > 0:
            raise InputError("the regularized problem needs eps > 0 (HamiltonianFlow.with_eps)")
        super().__init__(flow, fractions, regularized_arc(flow, i))
        self.control = i
        self.sparse = self.unknowns > SPARSE_ABOVE if sparse is None else bool(sparse)

    @property
    def eps(self) -> float:
        return float(self.flow.eps)

    @property
    def control_name(self) -> str:
        return self.flow.problem.control_names[self.control]

    def __call__(self, z: np.ndarray, jacobian: bool = False):
        ev = self.assembly.evaluate(z, self._pieces, jacobian=jacobian, sparse=self.sparse and jacobian)
        return (ev.residual, ev.jacobian) if jacobian else ev.residual

    def with_flow(self, flow: HamiltonianFlow) -> RegularizedShooting:
        """The same nodes for another flow of the problem (other eps or parameters)."""
        return RegularizedShooting(flow, self.control, self.fractions)

    def with_fractions(self, fractions: Sequence[float]) -> RegularizedShooting:
        return RegularizedShooting(self.flow, self.control, fractions)

    def member_vector(self, costate0: Sequence[float], tf: float | None, node_values: Sequence[Sequence[float]],
                      state0: Sequence[float] | None = None, nu: Sequence[float] | None = None) -> np.ndarray:
        """z from lambda(0) (and x(0) where it is free), t_f, the node values and nu."""
        fl = self.flow
        x0 = np.where(np.isnan(fl.x0), 0.0, fl.x0) if state0 is None else np.asarray(state0, float)
        y0 = np.concatenate([x0, np.asarray(costate0, float)])
        if y0.shape != (fl.ny,):
            raise InputError(f"lambda(0) must have {fl.n} entries, got {len(costate0)}")
        return self.vector(y0, tf, nu, [np.asarray(v, float) for v in node_values])

    def states_at(self, z: np.ndarray, times: np.ndarray) -> np.ndarray:
        """y(t) at sorted ``times`` in [0, t_f], each segment integrated from its node (nan where
        an integration fails)."""
        times = np.asarray(times, float)
        out = np.full((len(times), self.flow.ny), np.nan)
        segs = self.segments(z)
        for k, sg in enumerate(segs):
            last = k == len(segs) - 1
            mask = (times >= sg.t0) & ((times < sg.t1) | (last & (times <= sg.t1 + 1e-12)))
            if not np.any(mask):
                continue
            a = sg.arc
            r = self.flow(sg.y0, 0.0, sg.t1 - sg.t0, t_eval=np.clip(times[mask] - sg.t0, 0.0, sg.t1 - sg.t0),
                          sigma0=a.sigma0, mode=a.mode, detect=a.detect)
            if r.converged:
                out[mask] = r.y_eval
        return out

    def refined(self, z: np.ndarray, fractions: Sequence[float]) -> tuple[RegularizedShooting, np.ndarray]:
        """The same solution on other node fractions (node values by integration)."""
        new = self.with_fractions(fractions)
        tf = self.tf(z)
        inner = new.fractions[1:-1] * tf
        ys = self.states_at(z, inner) if len(inner) else np.empty((0, self.flow.ny))
        return new, new.vector(self.initial_point(z), tf if self.flow.problem.tf_free else None, self.nu(z), list(ys))


def node_fractions(count: int, weights: np.ndarray | None = None) -> np.ndarray:
    """``count`` segments: uniform, or equidistributing a density ``weights`` sampled uniformly
    on [0, 1]."""
    if weights is None:
        return np.linspace(0.0, 1.0, count + 1)
    w = np.asarray(weights, float)
    s = np.linspace(0.0, 1.0, len(w))
    cdf = np.concatenate([[0.0], np.cumsum(0.5 * (w[1:] + w[:-1]) * np.diff(s))])
    cdf /= cdf[-1]
    fr = np.interp(np.linspace(0.0, 1.0, count + 1), cdf, s)
    fr[0], fr[-1] = 0.0, 1.0
    return fr


def interior_mask(flow: HamiltonianFlow, control: int, Y: np.ndarray, eps: float) -> np.ndarray:
    """Rows of Y where the regularized law of ``control`` is interior: |phi_i / (2 eps)| < b
    (|u_i - c| < b / sqrt(2)), the stiff part of the regularized problem."""
    _, b = interval(flow, control)
    ok = np.all(np.isfinite(Y), axis=1)
    phi = np.full(len(Y), np.inf)
    if np.any(ok):
        phi[ok] = flow.grid(Y[ok])["phi"][:, control]
    return np.abs(phi) / (2.0 * eps) < b


def adapted_fractions(shoot: RegularizedShooting, z: np.ndarray, count: int, *, eps: float | None = None,
                      npoints: int = 4001) -> np.ndarray:
    """``count`` node fractions concentrated where the regularized control is interior: density 1
    on saturated arcs, 1 + 0.3 eps^(-1/(2q)) on interior ones (smoothed so that the junctions'
    neighbourhoods get nodes too)."""
    fl = shoot.flow
    eps = shoot.eps if eps is None else float(eps)
    t = np.linspace(0.0, shoot.tf(z), npoints)
    inside = interior_mask(fl, shoot.control, shoot.states_at(z, t), eps)
    dens = 1.0 + (0.3 * eps ** -stiffness_exponent(fl, shoot.control)) * inside.astype(float)
    ker = np.ones(41) / 41.0
    return node_fractions(count, np.convolve(dens, ker, mode="same"))


def default_nodes(eps: float, base: int = 20, eps_ref: float = 1e-2, exponent: float = 0.25) -> int:
    """Shooting segments at eps: ``base`` at ``eps_ref``, growing like (eps_ref/eps)^exponent
    (``exponent`` = 1/(2q), `stiffness_exponent`; 1/4 for the vehicle's order-2 u3)."""
    return max(int(base), int(round(base * (eps_ref / eps) ** exponent)))


def eps_sequence(eps_start: float, eps_min: float, per_decade: int = 4) -> list[float]:
    """Geometric eps values from ``eps_start`` down to ``eps_min`` (``per_decade`` a decade)."""
    if not (eps_start > 0 and eps_min > 0):
        raise InputError(f"eps values must be > 0, got {eps_start:g} and {eps_min:g}")
    k = int(round(per_decade * math.log10(eps_start / eps_min)))
    return [eps_start * 10.0 ** (-j / per_decade) for j in range(max(k, 0) + 1)]


def member_newton(shoot: RegularizedShooting, tol: float = RESIDUAL_TOL, max_iter: int = 40) -> NewtonOptions:
    """THE Newton's options for a regularized member: damped Newton with the exact (sparse)
    Jacobian, least squares as a fallback on small systems, a few polish steps."""
    small = shoot.unknowns <= 600
    return NewtonOptions(tol=tol, max_iter=max_iter, globalization="line-search", sparse=shoot.sparse,
                         armijo=1e-4, max_halvings=8, polish=3, fallback=small, max_nfev=60)


def solve_member(shoot: RegularizedShooting, z0: np.ndarray, tol: float = RESIDUAL_TOL, max_iter: int = 40
                 ) -> NewtonReport:
    """Newton on the regularized shooting function from z0 (a report, never an exception)."""
    return newton(lambda z: shoot(z, jacobian=True), np.asarray(z0, float), member_newton(shoot, tol, max_iter))


def _rate(e3: np.ndarray, f3: np.ndarray) -> float | None:
    """r > 0 with (f1 - f0)/(f2 - f1) = (e1^r - e0^r)/(e2^r - e1^r) (None if there is none); for a
    geometric sequence r = log(d2/d1) / log(e1/e0)."""
    d1, d2 = f3[1] - f3[0], f3[2] - f3[1]
    if d1 == 0 or d2 / d1 <= 0:
        return None
    q1, q2 = e3[1] / e3[0], e3[2] / e3[1]
    if abs(math.log(q1) - math.log(q2)) <= 1e-9 * abs(math.log(q1)):
        r = math.log(d2 / d1) / math.log(q1)
        return r if r > 0 else None
    # general spacing: g(r) = (q2^r - 1) q1^r / (q1^r - 1) - d2/d1, monotone in r > 0
    target = d2 / d1

    def g(r: float) -> float:
        return (q2 ** r - 1.0) * q1 ** r / (q1 ** r - 1.0) - target

    lo, hi = 1e-6, 20.0
    if g(lo) * g(hi) > 0:
        return None
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if g(lo) * g(mid) <= 0:
            hi = mid
        else:
            lo = mid
    return 0.5 * (lo + hi)


def extrapolate(eps: Sequence[float], tf: Sequence[float]) -> dict:
    """The limit of t_f(eps) (or of a cost) as eps -> 0 from the last three members: the fit
    t_f = L + C eps^r through them (r from the ratio of successive differences, `_rate`), with the
    error estimate |L - L'|, L' the same fit on the three members before (with only three, the
    size of the last correction), and at least a tenth of the last correction."""
    e = np.asarray(eps, float)
    f = np.asarray(tf, float)
    order = np.argsort(-e)
    e, f = e[order], f[order]
    if len(e) < 3:
        return {"limit": float(f[-1]) if len(f) else math.nan,
                "error_estimate": float(abs(f[-1] - f[0])) if len(f) > 1 else math.nan,
                "rate": None, "method": "last member"}

    def fit(e3: np.ndarray, f3: np.ndarray) -> tuple[float, float | None]:
        rate = _rate(e3, f3)
        if rate is None:
            return float(f3[2]), None
        s = (e3[2] / e3[1]) ** rate
        return float(f3[2] - (f3[2] - f3[1]) * s / (s - 1.0)), float(rate)

    limit, rate = fit(e[-3:], f[-3:])
    err = abs(limit - fit(e[-4:-1], f[-4:-1])[0]) if len(e) >= 4 else abs(limit - f[-1])
    err = max(err, abs(limit - f[-1]) * 0.1)
    return {"limit": limit, "error_estimate": float(err), "rate": rate,
            "method": "fit t_f = L + C eps^r on the last 3 members; error = |L - L'| with L' from the "
                      "3 members before"}
