"""State and mixed path constraints of a statement: parsed, their order derived, checked.

A state constraint g(x[, t]) <= 0 and a mixed constraint c(x, u[, t]) <= 0 are stated as
relations (``x1 <= l``, ``x2 >= -v_max``, ``u1 + x2 <= 1``) or as an expression meant ``<= 0``,
each optionally paired with a one-line message: ``(x1 <= l, "the wall")``.  A relation
``a <= b`` is kept as g = a - b <= 0 (``a >= b`` as b - a <= 0; strict and non-strict alike).

The **order** q of a state constraint is the number of time derivatives along the dynamics,
g^(k) = (d/dt)^k g(x) with x' = f(x, u), until a control appears:

    g^(1) = g_x f,   ...,   g^(q) = d/dt g^(q-1) depends on u.

On a boundary arc (g = 0 on an interval) g = g' = ... = g^(q) = 0, and the boundary control
solves g^(q)(x, u) = 0 (Bryson, Denham and Dreyfus 1963; Hartl, Sethi and Vickson 1995,
section 2; the direct-adjoining convention used by the references: the costates may jump at the
junctions).  A mixed constraint is *regular* when dc/du does not vanish identically; its
boundary control solves c(x, u) = 0.

What is refused here, in one line: a relation that is not an inequality, a state constraint in
which a control appears (it is mixed), a mixed one in which none does (it is a state
constraint), a state constraint whose order cannot be derived (no control appears in n + 1
derivatives, or a derivative vanishes identically), an irregular mixed constraint, and, at given
parameter values, a constraint violated at a fixed end point (`violated_at_fixed_ends`).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import sympy as sp

from ..errors import ProblemError
from .algebra import expand


@dataclass(frozen=True)
class PathConstraint:
    """One path constraint ``expr <= 0`` as stated (``text`` is the user's relation, for reports).

    ``kind`` is "state" or "mixed"; ``order`` the order q of a state constraint (0 for a mixed
    one); ``derivatives`` g, g', ..., g^(q) (state: g^(q) holds the controls), or (c,) for a mixed
    one; ``control_gradient`` dg^(q)/du (state) or dc/du (mixed), one entry per control.
    """

    expr: sp.Expr
    text: str
    message: str
    kind: str
    order: int
    derivatives: tuple[sp.Expr, ...]
    control_gradient: tuple[sp.Expr, ...]

    def describe(self) -> str:
        """One line: the relation, its kind and order, the message."""
        what = f"state constraint of order {self.order}" if self.kind == "state" else "mixed constraint"
        return f"{self.text} ({what}{': ' + self.message if self.message else ''})"


def with_message(item: Any, what: str) -> tuple[Any, str]:
    """(relation, message) of a stated ``relation`` or ``(relation, "message")`` (parameter
    conditions, path constraints); ProblemError naming ``what`` for any other tuple."""
    if isinstance(item, tuple):
        if len(item) != 2 or not isinstance(item[1], str):
            raise ProblemError(f"a {what} is a relation or (relation, message), got {item!r}")
        return item[0], item[1]
    return item, ""


def _split(item: Any, what: str) -> tuple[sp.Expr, str, str]:
    """(g with g <= 0, the stated text, the message) of one item."""
    rel, msg = with_message(item, what)
    try:
        e = sp.sympify(rel)
    except (sp.SympifyError, TypeError) as exc:
        raise ProblemError(f"{what} {rel!r}: not a relation or expression ({exc})") from None
    if isinstance(e, (sp.LessThan, sp.StrictLessThan)):
        g = e.lhs - e.rhs
    elif isinstance(e, (sp.GreaterThan, sp.StrictGreaterThan)):
        g = e.rhs - e.lhs
    elif isinstance(e, (sp.core.relational.Relational, sp.logic.boolalg.Boolean)):
        raise ProblemError(f"{what} {rel}: state an inequality (g <= 0, a <= b or a >= b)")
    elif isinstance(e, sp.Expr):
        g = e
    else:
        raise ProblemError(f"{what} {rel!r}: not a relation or expression")
    return expand(g), str(rel if isinstance(e, sp.core.relational.Relational) else f"{e} <= 0"), msg


def _order(g: sp.Expr, name: str, text: str, states: Sequence[sp.Symbol], dynamics: Sequence[sp.Expr],
           controls: Sequence[sp.Symbol]) -> tuple[int, tuple[sp.Expr, ...]]:
    """The order q of g(x) <= 0 along x' = f(x, u) and g, g', ..., g^(q) (module docstring)."""
    derivs = [g]
    u = set(controls)
    for q in range(1, len(states) + 2):
        d = expand(sum(sp.diff(derivs[-1], s) * f for s, f in zip(states, dynamics)))
        derivs.append(d)
        if d.free_symbols & u:
            return q, tuple(derivs)
        if d == 0:
            raise ProblemError(f"{name}: state constraint {text}: its derivative of order {q} along the dynamics "
                               "vanishes identically (no control can act on it): its order cannot be derived")
    raise ProblemError(f"{name}: state constraint {text}: no control appears in {len(states) + 1} derivatives "
                       "along the dynamics: its order cannot be derived")


def parse_constraints(state_items: Iterable[Any], mixed_items: Iterable[Any], *, name: str,
                      states: Sequence[sp.Symbol], dynamics: Sequence[sp.Expr], controls: Sequence[sp.Symbol],
                      allowed: set[sp.Symbol]) -> tuple[PathConstraint, ...]:
    """The statement's path constraints, state ones first (module docstring: what is refused).
    ``allowed``: the symbols a constraint may use besides states and controls (parameters, t)."""
    out: list[PathConstraint] = []
    x, u = set(states), set(controls)
    for kind, items in (("state", state_items), ("mixed", mixed_items)):
        for item in items:
            g, text, msg = _split(item, f"{name}: {kind} constraint")
            extra = g.free_symbols - x - u - allowed
            if extra:
                bad = ", ".join(sorted(map(str, extra)))
                raise ProblemError(f"{name}: {kind} constraint {text} uses {bad}, which is not a state, control, "
                                   "parameter or t")
            if not g.free_symbols & x and kind == "state":
                raise ProblemError(f"{name}: state constraint {text} involves no state")
            if kind == "state":
                if g.free_symbols & u:
                    raise ProblemError(f"{name}: state constraint {text} involves a control: state it in "
                                       "mixed_constraints")
                q, derivs = _order(g, name, text, states, dynamics, controls)
                top = derivs[-1]
            else:
                if not g.free_symbols & u:
                    raise ProblemError(f"{name}: mixed constraint {text} involves no control: state it in "
                                       "state_constraints")
                q, derivs, top = 0, (g,), g
            grad = tuple(sp.simplify(sp.diff(top, c)) for c in controls)
            if kind == "mixed" and all(d == 0 for d in grad):
                raise ProblemError(f"{name}: mixed constraint {text} is not regular (dc/du = 0)")
            out.append(PathConstraint(expr=g, text=text, message=msg, kind=kind, order=q,
                                      derivatives=derivs, control_gradient=grad))
    return tuple(out)


def violated_at_fixed_ends(constraints: Sequence[PathConstraint], states: Sequence[sp.Symbol],
                           initial: Sequence[sp.Expr | None], final: Sequence[sp.Expr | None],
                           subs: Mapping[sp.Symbol, float], time: sp.Symbol, tf: float | None) -> str | None:
    """The one-line reason if a state constraint is violated (g > 0) at an end point where every
    symbol it involves is fixed (the states' boundary values, t = 0 and a fixed t_f), at the
    parameter values ``subs``; else None."""
    for which, values, t_end in (("initial", initial, 0.0), ("final", final, tf)):
        at = {s: sp.sympify(v).subs(subs) for s, v in zip(states, values) if v is not None}
        if t_end is not None:
            at.setdefault(time, sp.Float(t_end))
        for c in constraints:
            value = c.expr.subs(subs).subs(at) if c.kind == "state" else None
            if value is not None and value.is_number and float(value) > 0:
                return f"the state constraint {c.text} is violated at the fixed {which} point (g = {float(value):.6g})"
    return None


def constraint_symbols(items: Iterable[Any]) -> set[sp.Symbol]:
    """The symbols the stated items use (before they are parsed; unparsable items give none:
    `parse_constraints` refuses them with their reason)."""
    out: set[sp.Symbol] = set()
    for item in items:
        rel = item[0] if isinstance(item, tuple) and item else item
        try:
            out |= sp.sympify(rel).free_symbols
        except (sp.SympifyError, TypeError, AttributeError):
            continue
    return out


def require_no_path_constraints(problem: Any, what: str) -> None:
    """InputError (one line) if ``problem`` states path constraints: ``what`` (a command or
    function) does not take them yet; `pmp_shoot.solve` checks them along its extremal."""
    from ..errors import InputError

    cons = getattr(problem, "path_constraints", ())
    if cons:
        raise InputError(f"{what} does not take state or mixed constraints yet ({problem.name}: {cons[0].text}); "
                         "solve checks them along the extremal it finds")


def constraint_values(problem: Any, constraint: PathConstraint, x: Any, u: Any,
                      values: Mapping[str, float]) -> Any:
    """g(x_k[, t_k]) or c(x_k, u_k[, t_k]) at the rows of ``x`` (k, n; the clock, if any, is its
    last column) and ``u`` (k, m), at the parameter ``values`` (name -> value): shape (k,)."""
    import numpy as np

    args = [*problem.states, *(c.symbol for c in problem.controls), *problem.parameters]
    f = sp.lambdify(args, constraint.expr, modules="numpy")
    x, u = np.atleast_2d(np.asarray(x, float)), np.atleast_2d(np.asarray(u, float))
    p = [float(values[name]) for name in problem.parameter_names]
    return np.broadcast_to(np.asarray(f(*x.T, *u.T, *p), float), (x.shape[0],)).copy()
