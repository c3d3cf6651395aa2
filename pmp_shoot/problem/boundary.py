"""Boundary arcs of path constraints: the boundary control, the closed-loop problem, the junctions.

On a boundary arc of a state constraint g(x) <= 0 of order q the state stays on
g = g' = ... = g^(q-1) = 0 and the control solves g^(q)(x, u) = 0; on a boundary arc of a mixed
constraint c(x, u) <= 0 it solves c(x, u) = 0.  The constraint must determine one control u_j
(the one its top derivative depends on): u_j = u_b(x[, other controls]).

**The arc's flow** (the indirect form of Bryson, Denham and Dreyfus 1963; Hartl, Sethi and
Vickson 1995, section 3) is the Hamiltonian flow of the *closed-loop problem*: the same states,
costs and ends with u_j replaced by u_b(x),

    H_b(x, lambda, u_other) = H(x, lambda, u_b(x, u_other), u_other),
    lambda' = -dH_b/dx = -H_x - H_u du_b/dx = -H_x + eta d g^(q)/dx,   eta = H_u / g^(q)_u,

the costate equation of the Lagrangian H - eta g^(q) (for a mixed constraint, eta = nu of
H_u - nu c_u = 0: the closed-loop costate *is* the costate of the mixed constraint's
Lagrangian, the usual convention).  `closed_loop_problem` states it as a `Problem`, so the
compiled flow of THE integrator runs it: u_j stays a control of it, unbounded, with the running
cost L + (u_j - u_b)^2 / 2 and no place in the dynamics, so that its maximizer is u_b(x) (the
flow reports the boundary control) and the costate field at that maximizer is -dH_b/dx exactly.

**Junctions** in this form (`Junctions`): at the entry of a boundary arc of order q the
tangency conditions N(x) = (g, ..., g^(q-1)) = 0 and a costate jump along their gradients,
lambda(t+) = lambda(t-) + sum_k pi_k grad g^(k) (q multipliers pi_k, unknowns of the
shooting); H continuous at the entry and at the exit, written in its regular form per law of the
determined control (a smooth control: u_j continuous; a bang control: its switching function
zero, H being affine in it).  At the exit the costate is continuous.  A touch point (q >= 2,
contact without an arc) imposes g = g' = 0 with one jump along grad g.  Mixed constraints have
no tangency conditions and no jumps.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import sympy as sp

from ..errors import ProblemError
from .constraints import PathConstraint
from .statement import TIME, Control, Problem, free

_CACHE: dict[tuple[int, int], tuple[Problem, BoundaryArc]] = {}


@dataclass(frozen=True)
class BoundaryArc:
    """The boundary arc of path constraint ``index`` of ``problem`` (module docstring).

    ``control``: the index of the determined control; ``law``: u_b as an expression of the
    states (and the other controls, the parameters); ``tangency``: g, ..., g^(q-1) (empty for a
    mixed constraint); ``closed_loop``: the problem whose flow runs on the arc."""

    problem: Problem
    index: int
    constraint: PathConstraint
    control: int
    law: sp.Expr
    tangency: tuple[sp.Expr, ...]
    closed_loop: Problem

    @property
    def order(self) -> int:
        return self.constraint.order

    @property
    def jumps(self) -> int:
        """The costate-jump multipliers at the entry (q; 0 for a mixed constraint)."""
        return len(self.tangency)


def _determined_control(problem: Problem, c: PathConstraint) -> int:
    nz = [j for j, d in enumerate(c.control_gradient) if d != 0]
    names = problem.control_names
    if len(nz) != 1:
        raise ProblemError(f"{problem.name}: on a boundary arc of {c.text} the constraint's "
                           f"{'derivative of order ' + str(c.order) if c.kind == 'state' else 'expression'} involves "
                           f"the controls {', '.join(names[j] for j in nz)}: which one it determines is not unique "
                           "(boundary arcs that determine one control are supported)")
    return nz[0]


def _boundary_law(problem: Problem, c: PathConstraint, j: int) -> sp.Expr:
    u = problem.controls[j].symbol
    top = c.derivatives[-1]
    sols = sp.solve(sp.Eq(top, 0), u, dict=False)
    if len(sols) != 1:
        raise ProblemError(f"{problem.name}: {c.text}: the boundary control {u} solving "
                           f"{'g^(' + str(c.order) + ')' if c.kind == 'state' else 'c'} = 0 is not unique "
                           f"({len(sols)} solutions)")
    return sp.simplify(sols[0])


def closed_loop_problem(problem: Problem, c: PathConstraint, j: int, law: sp.Expr, index: int) -> Problem:
    """The problem whose Hamiltonian flow is the flow on a boundary arc (module docstring)."""
    clock = bool(problem.time_dependent)
    n = problem.n - (1 if clock else 0)
    states = problem.states[:n]
    u = problem.controls[j].symbol
    subs = {u: law}
    dynamics = [sp.sympify(f).xreplace(subs) for f in problem.dynamics[:n]]
    lagrange = sp.sympify(problem.lagrange).xreplace(subs) + (u - law) ** 2 / 2

    def ends(values: Sequence[Any], guesses: Sequence[Any]) -> list[Any]:
        return [free(guess=g) if v is None else v for v, g in zip(values[:n], guesses[:n])]

    controls = [Control(u) if k == j else c_ for k, c_ in enumerate(problem.controls)]
    out = Problem(name=f"{problem.name}_boundary_{index + 1}", states=states, controls=controls,
                  dynamics=dynamics, lagrange=lagrange, mayer=problem.mayer,
                  final_time=free(guess=problem.tf_guess) if problem.tf_free else problem.final_time,
                  initial=ends(problem.initial, problem.initial_guess), final=ends(problem.final, problem.final_guess),
                  terminal_manifold=problem.terminal_manifold,
                  parameters={s: problem.defaults[str(s)] for s in problem.parameters},
                  description=f"{problem.name} on the boundary of {c.text}")
    if out.n != problem.n:
        raise ProblemError(f"{problem.name}: {c.text}: its boundary control {law} does not depend on t while the "
                           "problem does only through its constraints; boundary arcs of such problems are not "
                           "supported yet")
    return out


def boundary_arc(problem: Problem, index: int) -> BoundaryArc:
    """The `BoundaryArc` of path constraint ``index`` of ``problem``, derived once per problem
    (ProblemError in one line where it cannot be: the determined control not unique, g^(q) = 0
    not solvable for it)."""
    cons = problem.path_constraints
    if not 0 <= index < len(cons):
        raise ProblemError(f"{problem.name}: no path constraint {index + 1} (it has {len(cons)})")
    hit = _CACHE.get((id(problem), index))
    if hit is not None and hit[0] is problem:
        return hit[1]
    c = cons[index]
    j = _determined_control(problem, c)
    law = _boundary_law(problem, c, j)
    if TIME in law.free_symbols and not problem.time_dependent:     # pragma: no cover - t is a state then
        raise ProblemError(f"{problem.name}: {c.text}: the boundary control depends on t")
    tangency = tuple(c.derivatives[:-1]) if c.kind == "state" else ()
    arc = BoundaryArc(problem, index, c, j, law, tangency, closed_loop_problem(problem, c, j, law, index))
    _CACHE[(id(problem), index)] = (problem, arc)
    return arc


def multiplier_series(arc: BoundaryArc) -> tuple[sp.Expr, ...] | None:
    """eta, eta', ..., eta^(q) along the boundary arc's flow, as expressions of y = (x, lambda) of
    the indirect form (for a mixed constraint just (nu,)); None where the other controls enter
    them (their values are not functions of y alone here).

    eta = H_u / (d g^(q) / du_j) at u_j = u_b.  They give the direct-adjoining multipliers
    (Hartl, Sethi and Vickson 1995, section 4; derived in docs/method.md): on the arc
    lambda_direct = lambda + sum_k c_k grad g^(k) with c_{q-1-m} = (-1)^(m+1) eta^(m), and
    mu = (-1)^q eta^(q) >= 0; at the entry the jump nu = pi_0 + c_0(t+), at the exit
    nu = -c_0(t-), both >= 0."""
    from .derivation import derive

    d = derive(arc.problem)
    dc = derive(arc.closed_loop)
    j = arc.control
    u = d.u[j]
    eta = sp.simplify((d.laws[j].switching / arc.constraint.control_gradient[j]).subs(u, arc.law))
    others = set(d.u) - {u}
    if eta.free_symbols & others:
        return None
    if arc.constraint.kind == "mixed":
        return (eta,)
    law = dc.laws[j].unconstrained
    field = [sp.sympify(f).subs(dc.u[j], law) for f in dc.field]
    if any(f.free_symbols & others for f in field):
        return None
    series = [eta]
    for _ in range(arc.order):
        series.append(sp.simplify(sum(sp.diff(series[-1], yi) * fi for yi, fi in zip(dc.y, field))))
    return tuple(series)
