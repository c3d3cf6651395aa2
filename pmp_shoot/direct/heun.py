"""Heun's method for any problem, as casadi functions built from the statement's sympy expressions.

The paper (Section IV) discretizes on a uniform grid t_k = k h, h = t_f / N, k = 0..N, with
Heun's method (the explicit trapezoidal rule).  For a `Problem` x' = f(x, u), J = g(x(t_f)) +
int L(x, u) dt, the running cost is one more state c' = L(x, u), c(0) = 0, integrated by the same
scheme, so that the discrete cost is g(x_N) + c_N:

- **cell controls** (``"cell"``): one control value u_k per cell [t_k, t_{k+1}),

      k1 = f(x_k, u_k),  k2 = f(x_k + h k1, u_k),
      x_{k+1} = x_k + h/2 (k1 + k2),   c_{k+1} = c_k + h/2 (L(x_k, u_k) + L(x_k + h k1, u_k));

- **nodal controls** (``"nodal"``): N + 1 values u_k at the grid times, u_k in the first stage and
  u_{k+1} in the second (the trapezoidal rule for the control, common in AMPL models),

      k1 = f(x_k, u_k),  k2 = f(x_k + h k1, u_{k+1}),   c likewise.

The increment of c is called ell_k (the cell's quadrature of L).  Every expression is the
problem's own (`sympy.lambdify` onto casadi symbols at fixed parameter values): nothing is
retyped.  casadi is imported where it is used (an optional dependency of pmp_shoot).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import sympy as sp

from ..errors import InputError
from ..problem.derivation import derive
from ..problem.statement import Problem

CONTROL_SCHEMES = ("cell", "nodal")

#: sympy function names -> casadi functions, for ``sympy.lambdify``
_CASADI_FUNCTIONS: dict[str, Any] = {}


def scheme_offset(controls: str) -> int:
    """1 for controls at the grid points ("nodal": N + 1 values), 0 for one per cell ("cell")."""
    if controls not in CONTROL_SCHEMES:
        raise InputError(f"controls must be one of {CONTROL_SCHEMES}, got {controls!r}")
    return int(controls == "nodal")


def _casadi_namespace() -> dict[str, Any]:
    import casadi as ca  # optional heavy dependency: only the direct method needs it

    if not _CASADI_FUNCTIONS:
        names = ("sin", "cos", "tan", "exp", "log", "sqrt", "sinh", "cosh", "tanh", "atan", "asin", "acos",
                 "atan2", "fabs", "floor", "ceil", "fmin", "fmax")
        _CASADI_FUNCTIONS.update({n: getattr(ca, n) for n in names})
        _CASADI_FUNCTIONS.update({"Abs": ca.fabs, "abs": ca.fabs, "Min": ca.fmin, "Max": ca.fmax, "sign": ca.sign,
                                  "pi": math.pi, "E": math.e, "Pow": lambda a, b: a ** b})
    return _CASADI_FUNCTIONS


def _to_casadi(exprs: Sequence[sp.Expr], args: Sequence[sp.Symbol], symbols: Sequence[Any]) -> list:
    """The sympy expressions ``exprs`` in ``args`` as casadi SX expressions of ``symbols``."""
    import casadi as ca  # optional heavy dependency: only the direct method needs it

    if not exprs:
        return []
    fun = sp.lambdify(list(args), list(exprs), modules=[_casadi_namespace()])
    out = fun(*symbols)
    return [v if isinstance(v, ca.SX) else ca.SX(float(v)) for v in out]


@dataclass
class HeunFunctions:
    """The casadi functions of one problem at fixed parameter values.

    ``F(x, u)`` the dynamics, ``L(x, u)`` the running cost, ``mayer(x)`` g, ``manifold(x)`` psi
    (r rows), ``step(x, u, h) -> (x_next, ell)`` (cell controls) and ``step_nodal(x, u0, u1, h)
    -> (x_next, ell)`` (nodal controls); ``lagrange_constant`` is L when it is a number (then ell
    = L h and the cost state is not needed), else None; ``control_jacobian(x, u)`` is df/du
    (n x m, for the default t_f guess); ``path(x, u)`` the constraints c(x, u) <= 0 at a control
    point: those the control laws need beyond the box bounds (a Euclidean ball's ||u_B||^2 - r^2),
    then the statement's mixed constraints (``path_rows`` in all; None if there are none);
    ``state_path(x)`` the statement's state constraints g(x) <= 0 (``state_rows``; None if none),
    imposed at every grid point; ``cost_bias`` a bound, per unit of time, of L minus the running
    cost the NLP minimizes (the laws' smoothing of non-smooth costs, `ControlLaw.transcription_bias`).
    """

    n: int
    m: int
    r: int
    F: Any
    L: Any
    mayer: Any
    manifold: Any
    step: Any
    step_nodal: Any
    control_jacobian: Any
    lagrange_constant: float | None
    path: Any = None
    path_rows: int = 0
    cost_bias: float = 0.0
    state_path: Any = None
    state_rows: int = 0

    def stepper(self, controls: str) -> Any:
        return self.step_nodal if scheme_offset(controls) else self.step


def heun_functions(problem: Problem, values: Mapping[str, float]) -> HeunFunctions:
    """The casadi functions of `HeunFunctions` for ``problem`` at parameter ``values``."""
    import casadi as ca  # optional heavy dependency: only the direct method needs it

    n, m = problem.n, problem.m
    subs = {s: float(values[str(s)]) for s in problem.parameters}
    us = [c.symbol for c in problem.controls]
    args = [*problem.states, *us]
    x = ca.SX.sym("x", n)
    u = ca.SX.sym("u", m)
    xs = [x[k] for k in range(n)]
    uu = [u[i] for i in range(m)]
    dyn = [sp.sympify(e).subs(subs) for e in problem.dynamics]
    laws = derive(problem).laws
    data = problem.numeric(values)
    lagrange = sp.sympify(problem.lagrange)
    bias = 0.0
    for j, law in enumerate(laws):      # each law's treatment of a non-smooth cost in the NLP
        width = float(data.hi[j] - data.lo[j]) if np.isfinite(data.hi[j] - data.lo[j]) else 1.0
        lagrange = law.transcription_cost(lagrange, width)
        bias += float(sp.sympify(law.transcription_bias(width)).subs(subs))
    lag = lagrange.subs(subs)
    path_exprs = [sp.sympify(c).subs(subs) for law in laws for c in law.transcription_constraints()]
    path_exprs += [c.expr.subs(subs) for c in problem.mixed_constraints]
    state_exprs = [c.expr.subs(subs) for c in problem.state_constraints]
    F = ca.Function("F", [x, u], [ca.vertcat(*_to_casadi(dyn, args, xs + uu))], ["x", "u"], ["f"])
    L = ca.Function("L", [x, u], [_to_casadi([lag], args, xs + uu)[0]], ["x", "u"], ["L"])
    g = _to_casadi([sp.sympify(problem.mayer).subs(subs)], problem.states, xs)[0]
    mayer = ca.Function("g", [x], [g], ["x"], ["g"])
    psi = _to_casadi([sp.sympify(e).subs(subs) for e in problem.terminal_manifold], problem.states, xs)
    manifold = ca.Function("psi", [x], [ca.vertcat(*psi) if psi else ca.SX(0, 1)], ["x"], ["psi"])
    fx = F(x, u)
    jac_u = ca.Function("dfdu", [x, u], [ca.jacobian(fx, u)], ["x", "u"], ["dfdu"])
    const = float(lag) if lag.is_number else None
    h = ca.SX.sym("h")
    u1 = ca.SX.sym("u1", m)
    k1 = F(x, u)
    xa = x + h * k1

    def ell(l1, l2):
        return h * const if const is not None else h / 2 * (l1 + l2)

    k2 = F(xa, u)
    step = ca.Function("heun", [x, u, h], [x + h / 2 * (k1 + k2), ell(L(x, u), L(xa, u))],
                       ["x", "u", "h"], ["x_next", "ell"])
    k2n = F(xa, u1)
    step_nodal = ca.Function("heun_nodal", [x, u, u1, h], [x + h / 2 * (k1 + k2n), ell(L(x, u), L(xa, u1))],
                             ["x", "u0", "u1", "h"], ["x_next", "ell"])
    path = state_path = None
    if path_exprs:
        path = ca.Function("path", [x, u], [ca.vertcat(*_to_casadi(path_exprs, args, xs + uu))], ["x", "u"], ["c"])
    if state_exprs:
        state_path = ca.Function("state_path", [x], [ca.vertcat(*_to_casadi(state_exprs, problem.states, xs))],
                                 ["x"], ["g"])
    return HeunFunctions(n, m, len(psi), F, L, mayer, manifold, step, step_nodal, jac_u, const, path, len(path_exprs),
                         bias, state_path, len(state_exprs))


def integrate_controls(fns: HeunFunctions, x0: np.ndarray, U: np.ndarray, h: float, controls: str
                       ) -> tuple[np.ndarray, float]:
    """States (N+1, n) of the Heun scheme from x0 under the controls U ((N, m) on the cells or
    (N+1, m) at the grid points), and the running cost c_N."""
    nodal = scheme_offset(controls)
    N = U.shape[0] - nodal
    X = np.empty((N + 1, fns.n))
    X[0] = x0
    cost = 0.0
    for k in range(N):
        if nodal:
            xn, el = fns.step_nodal(X[k], U[k], U[k + 1], h)
        else:
            xn, el = fns.step(X[k], U[k], h)
        X[k + 1] = np.asarray(xn).ravel()
        cost += float(el)
    return X, cost
