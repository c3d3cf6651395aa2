"""Mangasarian's sufficient condition: on a convex problem a normal extremal is a global minimum.

O. L. Mangasarian, "Sufficient conditions for the optimal control of nonlinear systems", SIAM J.
Control 4 (1966) 139-152 (also Seierstad and Sydsaeter, Optimal Control Theory with Economic
Applications, 1987, Thm. 2.3.1).  With lambda_0 = -1 and H = lambda . f - L maximized, an
extremal whose t_f is fixed is a global minimum when, for every t, (x, u) -> H(x, u, lambda(t), t)
is concave on R^n x U and the end conditions are convex.  The check here is structural, from
the statement alone, and so only sufficient:

- t_f fixed; the control set a box or a Euclidean ball (the shipped laws; a user's law is not
  known to be convex);
- the dynamics affine in (x, u) (their Hessian in (x, u) zero; the time may enter anywhere);
- the running cost convex in (x, u): a smooth part whose Hessian in (x, u) is constant and
  positive semi-definite at the parameters (or zero), plus L1 and norm terms with positive
  weights (convex);
- the Mayer term convex in the same sense; the terminal manifold affine (x(0) and x(t_f) fixed
  or free: convex sets);
- with ``constraints``, every path constraint g(x[, u]) <= 0 convex in the same sense (the theorem with state
  constraints, Seierstad and Sydsaeter 1987, Thm. 5.2.1, also needs the multipliers' signs of
  direct adjoining: the caller checks them along the extremal).

Then H is concave in (x, u) for any lambda (a linear function of (x, u) minus a convex one), so
the maximized Hamiltonian is concave in x and Mangasarian's theorem applies to the extremal as it
was shot (normal by construction).  `mangasarian` says whether these hold and, if not, the first
one that fails (the test then does not apply: it says nothing about optimality).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
import sympy as sp

from ..problem.derivation import derive
from ..problem.statement import TIME, Problem

#: the laws whose control sets are convex (boxes and Euclidean balls)
CONVEX_LAWS = ("bang", "smooth", "l1", "ball")
TEST = "Mangasarian's sufficient condition (a convex problem: global minimum)"


@dataclass(frozen=True)
class Convexity:
    """Whether the problem is convex in Mangasarian's sense (module docstring); ``reason`` says why
    not (or what holds)."""

    applies: bool
    reason: str


def _hessian(expr: sp.Expr, variables: list[sp.Symbol]) -> sp.Matrix:
    return sp.Matrix(len(variables), len(variables), lambda r, c: sp.diff(expr, variables[r], variables[c]))


def _convex_constant(expr: sp.Expr, variables: list[sp.Symbol], values: Mapping[sp.Symbol, float],
                     what: str) -> str | None:
    """None if ``expr``'s Hessian in ``variables`` is constant there and PSD at ``values``; else why not."""
    if not variables:
        return None
    hess = sp.simplify(_hessian(expr, variables))
    if any(e.has(*variables) or e.has(TIME) for e in hess):
        return f"{what} is not quadratic in the states and controls (its Hessian depends on them)"
    num = np.array(hess.subs(values).evalf(), dtype=float)
    if not np.all(np.isfinite(num)):
        return f"the Hessian of {what} is not finite at these parameters"
    if num.size and np.linalg.eigvalsh(0.5 * (num + num.T)).min() < -1e-12 * max(1.0, np.abs(num).max()):
        return f"{what} is not convex in the states and controls (its Hessian has a negative eigenvalue)"
    return None


def mangasarian(problem: Problem, values: Mapping[str, float] | None = None, *,
                constraints: bool = False) -> Convexity:
    """Whether Mangasarian's condition holds for ``problem`` at the parameters ``values`` (with
    ``constraints``: its path constraints convex as well, for an extremal on which they are
    active)."""
    d = derive(problem)
    if problem.tf_free:
        return Convexity(False, "t_f is free (the test needs a fixed t_f)")
    kinds = [law.kind for law in d.laws]
    other = [k for k in kinds if k not in CONVEX_LAWS]
    if other:
        return Convexity(False, f"the control set of the {other[0]} law is not known to be convex")
    vals = problem.parameter_values(values)
    subs = {s: vals[str(s)] for s in problem.parameters}
    xs = [s for s in problem.states if s != TIME]
    us = [c.symbol for c in problem.controls]
    xu = xs + us
    for k, f in enumerate(problem.dynamics):
        if problem.states[k] == TIME:
            continue
        if any(sp.simplify(e) != 0 for e in _hessian(sp.sympify(f), xu)):
            return Convexity(False, f"the dynamics of {problem.states[k]} are not affine in the states and controls")
    if any(c.lower is not None and sp.sympify(c.lower).has(*xs, TIME) for c in problem.controls) \
            or any(c.upper is not None and sp.sympify(c.upper).has(*xs, TIME) for c in problem.controls):
        return Convexity(False, "a control bound depends on the state or the time")
    for j, c in d.l1_terms.items():
        if sp.sympify(c).has(*xs, TIME) or not float(sp.sympify(c).subs(subs)) > 0:
            return Convexity(False, f"the L1 weight of {us[j]} is not a positive constant")
    for c in d.norm_terms.values():
        if sp.sympify(c).has(*xs, TIME) or not float(sp.sympify(c).subs(subs)) > 0:
            return Convexity(False, "the norm cost's weight is not a positive constant")
    why = _convex_constant(sp.sympify(d.smooth_lagrange), xu, subs, "the running cost")
    if why is None:
        why = _convex_constant(sp.sympify(problem.mayer), xs, subs, "the Mayer term")
    if why is not None:
        return Convexity(False, why)
    for e in problem.terminal_manifold:
        if any(sp.simplify(h) != 0 for h in _hessian(sp.sympify(e), xs)):
            return Convexity(False, "the terminal manifold is not affine")
    for c in getattr(problem, "path_constraints", ()) if constraints else ():
        why = _convex_constant(sp.sympify(c.expr), xu, subs, f"the path constraint {c.text}")
        if why is not None:
            return Convexity(False, why)
    return Convexity(True, "t_f fixed; dynamics affine in (x, u); running cost and Mayer term convex; control set "
                           "a box or a ball; affine end conditions: H is concave in (x, u) for every lambda")


__all__ = ["CONVEX_LAWS", "TEST", "Convexity", "mangasarian"]
