"""What the maximum principle derives from a problem statement (sympy), and nothing else.

The one sign convention of pmp_shoot, used everywhere: **normal extremals, lambda_0 = -1**,

    H(x, lambda, u) = lambda . f(x, u) - L(x, u),       maximized over the admissible u,
    x' = dH/dlambda = f,     lambda' = -dH/dx.

(For the underwater vehicle, L = 1: H = lambda . (f(w) + G(w) u) - 1, so H = 0 is the paper's
lambda . F = 1.)  From the statement `derive` obtains

- the **control law** of every control (a `pmp_shoot.problem.laws.ControlLaw` class:
  `Bang`, `Smooth`, `DeadZone` for an L1 cost, `BallLaw` for a Euclidean ball, or a user's):
  *bang* where H is affine in u_j: u_j = upper if phi_j > 0, lower if phi_j < 0, with the
  switching function phi_j = dH/du_j (free of u_j), events at its zeros;
  *smooth* where H is strictly concave in u_j: the maximizer u_j = clip(w_j(x, lambda), lower,
  upper) with w_j solving dH/du_j = 0, events where w_j crosses a bound (saturated arcs);
  singular arcs of a bang control (phi_j = 0 on an interval) are derived in
  `pmp_shoot.problem.singular`;
- the **events** (`Event`): the functions of y = (x, lambda) whose zeros change a control's
  branch -- phi_j for a bang control, w_j - lower_j and w_j - upper_j for a smooth one;
- the **transversality conditions**: x_i(0) free gives lambda_i(0) = 0; x_i(t_f) free gives
  lambda_i(t_f) = lambda_0 dg/dx_i + sum_k nu_k dpsi_k/dx_i = -dg/dx_i + nu . dpsi/dx_i; a terminal
  manifold psi(x(t_f)) = 0 adds the multipliers nu as unknowns; a free t_f gives H = 0 (H is
  constant along an extremal of an autonomous problem, so it is imposed at t = 0);
- the **shooting system** these define: unknowns (the initial unknowns -- lambda_i(0) where x_i(0)
  is fixed, x_i(0) where it is free --, t_f if free, nu), equations (the terminal conditions, psi,
  H = 0 if t_f is free): square by construction; `derive` refuses statements whose system is
  degenerate in a way that can be seen from the statement (a free component nothing depends on,
  nothing to reach, a constant cost).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import cached_property
from typing import Any, Literal, TypeVar

import sympy as sp

from ..errors import ProblemError
from .algebra import expand
from .laws import BallLaw, Bang, ControlLaw, DeadZone, Event, Smooth, is_law_class, registered_law
from .statement import Problem

__all__ = ["ControlLaw", "Derivation", "Event", "TerminalCondition", "derive", "once_per_problem"]

@dataclass(frozen=True)
class TerminalCondition:
    """One equation at t_f: ``expr`` in (x, lambda, nu, p) must vanish."""

    kind: Literal["fixed", "transversality", "manifold"]
    index: int
    expr: sp.Expr
    label: str


def _costate(rhs: sp.Expr) -> sp.Expr:
    """A costate equation's right-hand side, -dH/dx_k, in the shorter of its expanded and
    simplified forms -- simplified only where it has no trigonometric or hyperbolic function:
    sympy's trigsimp of the vehicle's six equations is most of its derivation (0.8 s) and shortens
    none of them, while rational right-hand sides do shrink (singular_tracking: 13 -> 8)."""
    e = expand(rhs)
    if rhs.has(sp.functions.elementary.trigonometric.TrigonometricFunction,
               sp.functions.elementary.hyperbolic.HyperbolicFunction):
        return e
    s = sp.simplify(rhs)
    return s if sp.count_ops(s) < sp.count_ops(e) else e


class Derivation:
    """The Hamiltonian system of a `Problem` and everything derived from it (symbolic)."""

    def __init__(self, problem: Problem) -> None:
        self.problem = problem
        n = problem.n
        self.x = problem.states
        self.lam = tuple(sp.Symbol(f"lambda{i + 1}", real=True) for i in range(n))
        self.u = tuple(c.symbol for c in problem.controls)
        self.p = problem.parameters
        self.eps = sp.Symbol("eps_reg", real=True, positive=True)
        self.nu = tuple(sp.Symbol(f"nu{k + 1}", real=True) for k in range(len(problem.terminal_manifold)))
        self.smooth_lagrange, self.l1_terms, self.norm_terms = self._split_cost()
        drift = sum(lk * fk for lk, fk in zip(self.lam, problem.dynamics))
        self.hamiltonian = expand(drift - problem.lagrange)
        #: H without the L1 and norm terms of the cost (the part the switching functions come from)
        self.smooth_hamiltonian = expand(drift - self.smooth_lagrange)
        self.state_equations = tuple(problem.dynamics)
        self.costate_equations = tuple(_costate(-sp.diff(self.smooth_hamiltonian, xk)) for xk in self.x)
        rough = [xk for xk, e in zip(self.x, self.costate_equations) if e.has(sp.DiracDelta)]
        if rough:
            raise ProblemError(f"{problem.name}: H is not differentiable in {rough[0]} (dH/d{rough[0]} holds a "
                               "Dirac delta: a sign, Heaviside or step of the state in the dynamics or the cost); "
                               "the costate equations need smooth functions of the state")
        #: d2H/du2 of the smooth controls where it depends on y (checked along extremals), else None
        self.legendre_hessian: sp.Matrix | None = None
        self.laws = self._control_laws()
        self.events = tuple(e for law in self.laws for e in law.events())
        self.terminal = self._terminal_conditions()
        self._check_shooting_system()

    # -- views ---------------------------------------------------------------------------------
    @property
    def y(self) -> tuple[sp.Symbol, ...]:
        """y = (x, lambda), the state-costate vector."""
        return self.x + self.lam

    @property
    def field(self) -> tuple[sp.Expr, ...]:
        """F(y, u) = (dH/dlambda, -dH/dx)."""
        return self.state_equations + self.costate_equations

    @property
    def switching_functions(self) -> tuple[sp.Expr, ...]:
        """dH/du_j for every control (the switching function of a bang control)."""
        return tuple(law.switching for law in self.laws)

    def lie_derivative(self, expr: sp.Expr, substitutions: dict | None = None) -> sp.Expr:
        """d/dt of ``expr(y, u)`` along the flow with u held constant: grad_y(expr) . F(y, u)."""
        field = self.field
        if substitutions:
            field = tuple(sp.sympify(e).xreplace(substitutions) for e in field)
        return expand(sum(sp.diff(expr, yi) * fi for yi, fi in zip(self.y, field)))

    @cached_property
    def smooth_substitutions(self) -> dict[sp.Symbol, sp.Expr]:
        """u_j -> w_j(y) for the smooth controls (their law on interior arcs)."""
        return {self.u[law.index]: law.unconstrained for law in self.laws if law.kind == "smooth"}

    # -- the cost's non-smooth terms ----------------------------------------------------------------
    def _split_cost(self) -> tuple[sp.Expr, dict[int, sp.Expr], dict[int, sp.Expr]]:
        """L = L_smooth + sum_j c_j |u_j| + sum_B c_B ||u_B||: (L_smooth, {j: c_j}, {ball: c_B}).
        The weights must be free of the states and controls; other non-smooth terms are refused."""
        pr = self.problem
        us = set(self.u)
        balls = {frozenset(b.symbols): k for k, b in enumerate(pr.balls)}
        smooth, l1, norms = sp.Integer(0), {}, {}
        for term in sp.Add.make_args(expand(pr.lagrange)):
            coeff, rest = term.as_independent(*us, *self.x)
            if isinstance(rest, sp.Abs) and rest.args[0] in us:
                j = self.u.index(rest.args[0])
                l1[j] = l1.get(j, 0) + coeff
                continue
            if isinstance(rest, sp.Pow) and rest.exp == sp.Rational(1, 2):
                squares = sp.Add.make_args(expand(rest.base))
                syms = [sq.base for sq in squares if isinstance(sq, sp.Pow) and sq.exp == 2 and sq.base in us]
                if len(syms) == len(squares) and frozenset(syms) in balls:
                    k = balls[frozenset(syms)]
                    norms[k] = norms.get(k, 0) + coeff
                    continue
            if term.has(sp.Abs) and term.free_symbols & us:
                raise ProblemError(f"{pr.name}: the cost term {term} is not smooth in the controls: an L1 cost is "
                                   "c*Abs(u) with c free of the states and controls")
            smooth += term
        for j, c in l1.items():
            if self.problem.controls[j].law_name == "ball":
                raise ProblemError(f"{pr.name}: |{self.u[j]}| in the cost of a ball control: use the norm "
                                   "sqrt(u1**2 + u2**2 + ...) of the whole ball")
            if sp.sympify(c).is_number and float(c) <= 0:
                raise ProblemError(f"{pr.name}: the L1 weight of |{self.u[j]}| must be > 0, got {c}")
        return smooth, {j: sp.sympify(c) for j, c in l1.items()}, {k: sp.sympify(c) for k, c in norms.items()}

    # -- control laws ------------------------------------------------------------------------------
    def _bounds(self, j: int) -> tuple[sp.Expr, sp.Expr]:
        c = self.problem.controls[j]
        return (sp.sympify(c.lower) if c.lower is not None else -sp.oo,
                sp.sympify(c.upper) if c.upper is not None else sp.oo)

    def _control_laws(self) -> tuple[ControlLaw, ...]:
        pr = self.problem
        H = self.smooth_hamiltonian
        laws: list[ControlLaw | None] = [None] * pr.m
        for k, ball in enumerate(pr.balls):
            for j, law in self._ball_laws(k, ball).items():
                laws[j] = law
        smooth: list[int] = []
        for j, c in enumerate(pr.controls):
            if laws[j] is not None:
                continue
            uj = c.symbol
            declared = c.law if is_law_class(c.law) else registered_law(c.law) if c.law != "auto" else None
            if declared is not None and declared not in (Bang, Smooth, DeadZone):
                laws[j] = declared.derive(self, j)
                continue
            d2 = sp.simplify(sp.diff(H, uj, 2))
            lo, hi = self._bounds(j)
            affine = d2 == 0
            if declared is Bang and (not affine or j in self.l1_terms):
                dl = sp.simplify(sp.diff(self.smooth_lagrange, uj, 2))
                where = "the cost L" if dl != 0 or j in self.l1_terms else "the dynamics"
                raise ProblemError(f"{pr.name}: control {c.name} is declared bang, but {where} depend(s) "
                                   f"on it nonlinearly (d2H/d{c.name}2 = {d2}): a bang control must "
                                   "enter H affinely")
            if declared is Smooth and affine:
                raise ProblemError(f"{pr.name}: control {c.name} is declared smooth, but H is affine in it: "
                                   "there is no interior maximizer (declare it bang, or add a cost in it)")
            if j in self.l1_terms and not affine:
                raise ProblemError(f"{pr.name}: control {c.name} has an L1 cost and H is not affine in it otherwise "
                                   f"(d2H/d{c.name}2 = {d2}): only L1 costs on control-affine problems are supported")
            if affine:
                if lo == -sp.oo or hi == sp.oo:
                    side = "below" if lo == -sp.oo else "above"
                    raise ProblemError(f"{pr.name}: H is affine in {c.name}, which is unbounded {side}: "
                                       "H has no maximum (give both bounds, or a cost that is strictly "
                                       f"convex in {c.name})")
                for k, other in enumerate(pr.controls):
                    if k != j and sp.simplify(sp.diff(H, uj, other.symbol)) != 0:
                        raise ProblemError(f"{pr.name}: H has a product of the controls {c.name} and "
                                           f"{other.name}: a bang control must enter H affinely and alone")
                phi = sp.simplify(sp.diff(H, uj))
                if j in self.l1_terms:
                    laws[j] = self._dead_zone(j, phi, lo, hi)
                else:
                    laws[j] = Bang(j, c.name, phi, lo, hi, y=self.y, own_events=(Event(j, "switch", phi),))
            else:
                smooth.append(j)
        if smooth:
            self._smooth_laws(smooth, laws)
        return tuple(laws)  # type: ignore[arg-type]

    def _dead_zone(self, j: int, phi: sp.Expr, lo: sp.Expr, hi: sp.Expr) -> DeadZone:
        pr = self.problem
        c = self.l1_terms[j]
        vals = {s: pr.defaults[str(s)] for s in self.p}
        if not (float(lo.subs(vals)) < 0 < float(hi.subs(vals))):
            raise ProblemError(f"{pr.name}: the L1 cost of {self.u[j]} needs bounds lower < 0 < upper "
                               f"(got [{lo}, {hi}]; for {self.u[j]} >= 0 write the cost as c*{self.u[j]})")
        events = (Event(j, "upper", expand(phi - c)), Event(j, "lower", expand(phi + c)))
        return DeadZone(j, pr.control_names[j], phi, lo, hi, y=self.y, own_events=events, weight=c)

    def _ball_laws(self, k: int, ball) -> dict[int, BallLaw]:
        """The laws of the components of ball ``k`` (`pmp_shoot.problem.laws.BallLaw`)."""
        pr = self.problem
        H = self.smooth_hamiltonian
        idx = [self.u.index(s) for s in ball.symbols]
        us = list(ball.symbols)
        radius = sp.sympify(ball.radius)
        others = [s for s in self.u if s not in us]
        for a in us:
            for b in others:
                if sp.simplify(sp.diff(H, a, b)) != 0:
                    raise ProblemError(f"{pr.name}: H has a product of the ball control {a} and the control {b}: "
                                       "not supported")
        hess = sp.Matrix(len(us), len(us), lambda r, c: sp.simplify(sp.diff(H, us[r], us[c])))
        weight = self.norm_terms.get(k)
        names = ", ".join(map(str, us))
        if all(e == 0 for e in hess):
            phi = tuple(sp.simplify(sp.diff(H, a)) for a in us)
            mode = "norm" if weight is not None else "direction"
            events = (Event(idx[0], "on", sp.sqrt(sum(g ** 2 for g in phi)) - weight),) if weight is not None else ()
            group = phi
        else:
            if weight is not None:
                raise ProblemError(f"{pr.name}: a norm cost on the ball ({names}) with a quadratic cost as well: "
                                   "not supported")
            a0 = hess[0, 0]
            if any(e.has(*us) for e in hess) or hess != a0 * sp.eye(len(us)) or (a0.free_symbols & set(self.y)):
                raise ProblemError(f"{pr.name}: on the ball ({names}) H must be affine in the controls or "
                                   f"isotropic quadratic with a constant weight (d2H/du2 = {list(hess)})")
            if sp.sympify(a0).subs({s: pr.defaults[str(s)] for s in self.p}).is_nonnegative:
                raise ProblemError(f"{pr.name}: on the ball ({names}) H must be concave: d2H/du2 = {a0} * Id")
            phi = tuple(sp.simplify(sp.diff(H, a).subs({b: 0 for b in us})) for a in us)
            group = tuple(sp.simplify(-g / a0) for g in phi)           # the unconstrained maximizer w
            mode = "energy"
            events = (Event(idx[0], "upper", sp.sqrt(sum(w ** 2 for w in group)) - radius),)
        out = {}
        for pos, j in enumerate(idx):
            lo, hi = self._bounds(j)
            out[j] = BallLaw(j, pr.control_names[j], sp.simplify(sp.diff(H, us[pos])), lo, hi,
                             unconstrained=group[pos], y=self.y, own_events=events if pos == 0 else (),
                             group=group, group_events=events, position=pos, radius=radius, mode=mode,
                             weight=weight if weight is not None else sp.Integer(0), symbols=tuple(us))
        return out

    def _smooth_laws(self, smooth: list[int], laws: list) -> None:
        pr = self.problem
        H = self.smooth_hamiltonian
        us = [self.u[j] for j in smooth]
        bang = [self.u[j] for j in range(pr.m) if j not in smooth]
        for a in us:
            for b in bang:
                if sp.simplify(sp.diff(H, a, b)) != 0:
                    raise ProblemError(f"{pr.name}: H has a product of the smooth control {a} and the bang "
                                       f"control {b}: not supported (the maximizer would switch with {b})")
        hess = sp.Matrix(len(us), len(us), lambda r, c: sp.simplify(sp.diff(H, us[r], us[c])))
        if any(e.has(*us) for e in hess):
            raise ProblemError(f"{pr.name}: H is not quadratic in the smooth control(s) "
                               f"{', '.join(map(str, us))} (d2H/du2 = {list(hess)} depends on them): "
                               "only quadratic dependence (a closed-form maximizer) is supported")
        depends = set().union(*(e.free_symbols for e in hess)) & set(self.y)
        bounded = [j for j in smooth if pr.controls[j].lower is not None or pr.controls[j].upper is not None]
        if bounded and len(us) > 1 and any(hess[r, c] != 0 for r in range(len(us))
                                           for c in range(len(us)) if r != c):
            raise ProblemError(f"{pr.name}: bounded smooth controls coupled in H (d2H/du2 = {list(hess)}): "
                               "clipping each control is not the maximizer; not supported")
        if depends:
            # strict concavity depends on the state or costate (e.g. on a costate that transversality
            # fixes): the Legendre condition is checked along the extremal, not here
            if len(us) > 1 and any(hess[r, c] != 0 for r in range(len(us)) for c in range(len(us)) if r != c):
                raise ProblemError(f"{pr.name}: d2H/du2 = {list(hess)} depends on {sorted(map(str, depends))} and "
                                   "couples the smooth controls: not supported")
            self._smooth_hessian = None
            self.legendre_hessian = hess
        else:
            # strict concavity: the Hessian, free of y, must be negative definite for the defaults
            # (its parameter dependence is checked again at the values in use: `concavity_reason`)
            self._smooth_hessian = hess
            self.legendre_hessian = None
            reason = self.concavity_reason(pr.defaults)
            if reason:
                raise ProblemError(f"{pr.name}: {reason}")
        grad = [sp.diff(H, a) for a in us]
        sol = sp.solve(grad, us, dict=True)
        if len(sol) != 1 or any(a not in sol[0] for a in us):
            raise ProblemError(f"{pr.name}: cannot solve dH/du = 0 for {', '.join(map(str, us))}")
        for r, (j, a) in enumerate(zip(smooth, us)):
            c = pr.controls[j]
            lo, hi = self._bounds(j)
            w = sp.simplify(sol[0][a])
            events = []
            if lo != -sp.oo:
                events.append(Event(j, "lower", expand(w - lo)))
            if hi != sp.oo:
                events.append(Event(j, "upper", expand(w - hi)))
            laws[j] = Smooth(j, c.name, sp.simplify(sp.diff(H, a)), lo, hi, w, y=self.y, own_events=tuple(events),
                             hessian=hess[r, r] if depends else None)

    def concavity_reason(self, values) -> str | None:
        """None if H is strictly concave in the smooth controls at parameter ``values`` (a Hessian
        that depends on y is checked along the extremal instead)."""
        hess = getattr(self, "_smooth_hessian", None)
        if hess is None:
            return None
        num = hess.subs({s: values[str(s)] for s in self.p})
        try:
            import numpy as np

            eig = np.linalg.eigvalsh(np.array(num.tolist(), dtype=float))
        except (TypeError, ValueError):
            return f"d2H/du2 = {list(hess)} is not a number at these parameters"
        if not eig.max() < 0:
            return (f"H must be strictly concave in the smooth controls: d2H/du2 has eigenvalue "
                    f"{eig.max():g} >= 0 (a cost strictly convex in u, e.g. u^2/2, is needed)")
        return None

    # -- events --------------------------------------------------------------------------------
    def event_indices(self, control: int) -> tuple[int, ...]:
        """The indices of the events of one control."""
        return tuple(k for k, e in enumerate(self.events) if e.control == control)

    # -- transversality -------------------------------------------------------------------------
    def _terminal_conditions(self) -> tuple[TerminalCondition, ...]:
        pr = self.problem
        out: list[TerminalCondition] = []
        for i, (xi, li) in enumerate(zip(self.x, self.lam)):
            if pr.final[i] is not None:
                out.append(TerminalCondition("fixed", i, xi - pr.final[i], f"{xi}(t_f) = {pr.final[i]}"))
            else:
                rhs = -sp.diff(pr.mayer, xi) + sum(nk * sp.diff(psi, xi) for nk, psi
                                                   in zip(self.nu, pr.terminal_manifold))
                out.append(TerminalCondition("transversality", i, expand(li - rhs),
                                             f"{li}(t_f) = {sp.sstr(rhs)}"))
        for k, psi in enumerate(pr.terminal_manifold):
            out.append(TerminalCondition("manifold", k, psi, f"psi{k + 1} = {sp.sstr(psi)} = 0"))
        return tuple(out)

    def _check_shooting_system(self) -> None:
        pr = self.problem
        if pr.lagrange == 0 and pr.mayer == 0:
            raise ProblemError(f"{pr.name}: the cost is zero (no Lagrange and no Mayer term): "
                               "every admissible control is optimal")
        if not pr.tf_free and not (pr.lagrange.free_symbols & (set(self.x) | set(self.u))) \
                and not (pr.mayer.free_symbols & set(self.x)):
            raise ProblemError(f"{pr.name}: with a fixed final time the cost {pr.lagrange} * t_f is constant: "
                               "nothing to optimize (minimum time needs final_time=free)")
        if pr.tf_free and all(pr.final_free) and not pr.terminal_manifold and pr.mayer == 0:
            raise ProblemError(f"{pr.name}: free final time with a free final state and no Mayer term: "
                               "nothing to reach (t_f = 0 is optimal); fix a final value or add a target")
        involved = set().union(*(e.free_symbols for e in (*pr.dynamics, pr.lagrange, pr.mayer,
                                                           *pr.terminal_manifold)))
        for i, xi in enumerate(self.x):
            if pr.initial[i] is None and pr.final[i] is None and xi not in involved:
                raise ProblemError(f"{pr.name}: {xi} is free at both ends and nothing depends on it: "
                                   f"{xi}(0) is not determined (the shooting system is underdetermined); "
                                   "fix one of its boundary values")

    # -- counts ----------------------------------------------------------------------------------
    @property
    def unknown_labels(self) -> list[str]:
        """Names of the simple-shooting unknowns: initial unknowns, t_f (if free), nu."""
        pr = self.problem
        out = [f"{xi}(0)" if pr.initial[i] is None else f"{li}(0)"
               for i, (xi, li) in enumerate(zip(self.x, self.lam))]
        if pr.tf_free:
            out.append("t_f")
        return out + [str(v) for v in self.nu]

    @property
    def equation_labels(self) -> list[str]:
        """Names of the simple-shooting equations."""
        out = [c.label for c in self.terminal]
        if self.problem.tf_free:
            out.append("H(0) = 0")
        return out


_T = TypeVar("_T")


def once_per_problem(cache: dict[int, tuple[Problem, Any]], problem: Problem, build: Callable[[Problem], _T]) -> _T:
    """``build(problem)``, computed once per problem object and kept in ``cache`` (keyed by identity,
    the problem itself kept with it so that a recycled id never returns another problem's value)."""
    hit = cache.get(id(problem))
    if hit is not None and hit[0] is problem:
        return hit[1]
    value = build(problem)
    cache[id(problem)] = (problem, value)
    return value


_CACHE: dict[int, tuple[Problem, Derivation]] = {}


def derive(problem: Problem) -> Derivation:
    """The derivation of ``problem``, computed once per problem object."""
    return once_per_problem(_CACHE, problem, Derivation)
