"""Singular-arc control formulas and the regularized control laws, derived from a problem.

A bang control u_i is *singular* on an interval where its switching function phi_i = dH/du_i
vanishes identically.  Differentiating phi_i along the Hamiltonian flow, the other bang controls
held constant (they are constant between switches) and the smooth controls at their interior law,

    phi_i^(k+1) = grad_y(phi_i^(k)) . F(y, u),          y = (x, lambda),

u_i appears first with a nonzero coefficient in an even derivative 2q,

    phi_i^(2q) = A(y, u_j) + B(y, u_j) u_i           (q: the order of the singular arc),

so that on the arc u_i = u_i_sing = -A/B and y stays on phi_i = phi_i' = ... = phi_i^(2q-1) = 0
(the junction conditions at its entry).  The coefficients of u_i in the odd derivatives below 2q
vanish identically (checked, not assumed).  Generalized Legendre-Clebsch condition (Kelley,
Kopp, Moyer; for the maximum principle, H maximized, lambda_0 = -1):

    (-1)^q d/du_i [ d^(2q)/dt^(2q) phi_i ] = (-1)^q B <= 0          (strengthened: < 0).

For the underwater vehicle u3 first appears in d^4 phi_3/dt^4: order q = 2, and d^2 phi_3/dt^2
holds (lambda4 u2 / m1 - lambda5 u1 / m3) / I, whence the paper's Proposition 4.1.

The *regularization* of a bang control (the chattering treatment, McDanell and Powers): adding
eps psi(u_i) to L, with the penalty on u_i in [lo, hi], c = (lo + hi)/2, b = (hi - lo)/2,

    psi(u) = 2 b^2 (1 - sqrt(1 - ((u - c)/b)^2))      (= (u - c)^2 + ... near c),

makes the maximizer continuous and C-infinity:

    u_i = c + v / sqrt(1 + (v/b)^2),       v = phi_i / (2 eps),

equal to c + v to O(v^3) and within b^3/(2 v^2) of the bound for |v| >> b; for symmetric bounds
(c = 0, b = hi) it is the vehicle's u3 = v / sqrt(1 + (v/b)^2).  eps is not a problem parameter:
the compiled kernels read it from one extra slot at the end of the parameter vector.
"""

from __future__ import annotations

import math
import random
from dataclasses import dataclass
from functools import cached_property

import sympy as sp

from ..errors import ProblemError
from .algebra import expand
from .derivation import Derivation


class SingularArcError(ProblemError):
    """The control has no singular arc of order <= the search limit (one-line reason)."""


@dataclass(frozen=True)
class SingularArc:
    """The derived singular-arc data of bang control ``control`` (index).

    ``derivatives``: phi_i, phi_i', ..., phi_i^(2q) in y and the control symbols (the other
    controls are the constant bang values); ``A``, ``B``: phi_i^(2q) = A + B u_i.
    """

    derivation: Derivation
    control: int
    derivatives: tuple[sp.Expr, ...]
    order: int
    A: sp.Expr
    B: sp.Expr

    @property
    def name(self) -> str:
        return self.derivation.problem.control_names[self.control]

    @property
    def junction_conditions(self) -> tuple[sp.Expr, ...]:
        """phi_i, ..., phi_i^(2q-1): all vanish along the arc (and at its entry)."""
        return self.derivatives[: 2 * self.order]

    @property
    def legendre_clebsch(self) -> sp.Expr:
        """(-1)^q B: <= 0 for the maximum principle (< 0 strengthened)."""
        return (-1) ** self.order * self.B

    @cached_property
    def control_law(self) -> sp.Expr:
        """u_i_sing = -A/B, in y and the other controls' symbols."""
        return -self.A / self.B

    def substituted(self, expr: sp.Expr) -> sp.Expr:
        """``expr`` with u_i replaced by u_i_sing."""
        return sp.sympify(expr).xreplace({self.derivation.u[self.control]: self.control_law})


def _clearly_nonzero(e: sp.Expr, points: int = 3) -> bool:
    """True when the expanded ``e`` is far from 0 at one of a few random points (every symbol,
    parameters included, drawn in [-1.5, -0.5] U [0.5, 1.5]): a value that is large against the
    sum of its terms' magnitudes proves that ``e`` is not identically 0.  False decides nothing (a
    domain error, or cancellation: then sympy decides)."""
    free = sorted(e.free_symbols, key=str)
    terms = sp.Add.make_args(e)
    try:
        fn = sp.lambdify(free, list(terms), modules="math")
    except Exception:  # noqa: BLE001 - a function lambdify cannot print: sympy decides
        return False
    rng = random.Random(20261222)
    for _ in range(points):
        point = [rng.choice((-1.0, 1.0)) * rng.uniform(0.5, 1.5) for _ in free]
        try:
            vals = [complex(v) for v in fn(*point)]
        except (ValueError, ZeroDivisionError, OverflowError, TypeError):
            continue
        if any(v.imag for v in vals) or not all(math.isfinite(v.real) for v in vals):
            continue
        total = sum(v.real for v in vals)
        if abs(total) > 1e-6 * sum(abs(v.real) for v in vals):
            return True
    return False


def _simplified(e: sp.Expr) -> sp.Expr:
    """``e`` simplified -- 0 as soon as its expansion is 0 (the zero coefficients of the lower
    derivatives of phi are most of the analysis), the expansion itself when a random point shows
    it is not 0 (sympy's simplify of the vehicle's coefficient B of u3 took 2 s and only shortened
    it), and expanded where simplify's form splits exp(a + b)
    (`pmp_shoot.problem.algebra`)."""
    x = expand(e)
    if x == 0:
        return x
    if _clearly_nonzero(x):
        return x
    s = sp.simplify(e)
    return x if s.has(sp.exp) else s


def analyze(derivation: Derivation, control: int | str, max_order: int = 4) -> SingularArc:
    """Derive the singular arc of bang control ``control`` (index or name).

    SingularArcError if the control is not bang, if u_i does not appear up to the derivative
    2 max_order, or if it appears first in an odd derivative (which the theory excludes).
    """
    key = (control, max_order)
    cache = derivation.__dict__.setdefault("_singular_arcs", {})
    if key in cache:
        return cache[key]
    pr = derivation.problem
    names = pr.control_names
    if isinstance(control, str):
        if control not in names:
            raise SingularArcError(f"problem {pr.name} has no control '{control}' (controls: {', '.join(names)})")
        i = names.index(control)
    else:
        i = int(control)
        if not 0 <= i < pr.m:
            raise SingularArcError(f"control index {i} out of range for problem {pr.name}")
    law = derivation.laws[i]
    if law.kind != "bang":
        raise SingularArcError(f"{names[i]} is a smooth control: singular arcs are arcs of bang controls")
    ui = derivation.u[i]
    subs = derivation.smooth_substitutions
    ders = [expand(law.switching)]
    for k in range(1, 2 * max_order + 1):
        ders.append(derivation.lie_derivative(ders[-1], subs))
        raw = sp.diff(ders[-1], ui)
        coeff = _simplified(raw)
        if coeff != 0:
            if k % 2 == 1:
                raise SingularArcError(f"{names[i]} appears first in the odd derivative {k} of its "
                                       f"switching function (coefficient {coeff})")
            if _simplified(sp.diff(ders[-1], ui, 2)) != 0:
                raise SingularArcError(f"derivative {k} of phi_{names[i]} is not affine in {names[i]}")
            arc = SingularArc(derivation, i, tuple(ders), k // 2, expand(ders[-1].subs(ui, 0)), coeff)
            cache[key] = arc
            return arc
    raise SingularArcError(f"{names[i]} does not appear in the first {2 * max_order} derivatives of its "
                           f"switching function: no singular arc of order <= {max_order}")


def regularized_law(derivation: Derivation, control: int) -> tuple[sp.Expr, sp.Expr]:
    """(u_i(y, eps), psi(u_i)) of the regularization of bang control ``control``.

    u_i = c + v / sqrt(1 + (v/b)^2), v = phi_i/(2 eps); psi(u) = 2 b^2 (1 - sqrt(1 - ((u-c)/b)^2)),
    with c, b the centre and half-width of the control's interval (module docstring).
    """
    law = derivation.laws[control]
    if law.kind != "bang":
        raise ProblemError(f"{law.name} is a smooth control: only bang controls are regularized")
    lo, hi = law.lower, law.upper
    eps = derivation.eps
    v = law.switching / (2 * eps)
    if sp.simplify(lo + hi) == 0:
        c, b = sp.Integer(0), hi
    else:
        c, b = (lo + hi) / 2, (hi - lo) / 2
    u = c + v / sp.sqrt(1 + (v / b) ** 2)
    us = sp.Symbol("_u", real=True)
    psi = 2 * b ** 2 * (1 - sp.sqrt(1 - ((us - c) / b) ** 2))
    return u, psi.xreplace({us: derivation.u[control]})
