"""The statement of an optimal-control problem, like mathematics, and nothing else.

A `Problem` states, once and symbolically (sympy),

    minimize   g(x(t_f)) + int_0^{t_f} L(x, u) dt
    subject to x' = f(x, u),   u_j in [lower_j, upper_j] (each side may be absent),
               x_i(0) = x0_i or free,   x_i(t_f) = xf_i or free,   psi(x(t_f)) = 0,
               t_f fixed or free,
               g(x[, t]) <= 0 (state constraints),  c(x, u[, t]) <= 0 (mixed constraints),

with named parameters, their default values and the conditions they must satisfy.  Minimum time
is L = 1 with t_f free.  The controls may also form a Euclidean ball (`Ball`), and L may hold
L1 terms c |u_j| and norm terms c ||u_B|| of a ball's controls.  The time ``t`` (`TIME`) may
appear in the dynamics and the costs: the problem then carries the clock as its last state
(t' = 1, t(0) = 0, t(t_f) free), whose costate lambda_t gives the non-autonomous conditions
(H + lambda_t is constant; a free t_f gives H(t_f) = 0 through lambda_t(t_f) = 0).
Everything a solver needs -- the Hamiltonian, the control laws, the costate equations, the
transversality conditions, Jacobians, singular controls -- is derived from this statement
(`pmp_shoot.problem.derivation`), never typed in.

The statement is checked here for what can be checked without deriving anything (sizes, symbols,
bounds, boundary values); `pmp_shoot.problem.derivation` checks the rest (the control laws, the
shooting system) and raises `ProblemError` with one line.
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np
import sympy as sp

from ..errors import ProblemError
from .constraints import PathConstraint, constraint_symbols, parse_constraints, violated_at_fixed_ends, with_message
from .laws import is_law_class, registered_law
from .modeldata import ModelData

#: the time symbol of explicitly time-dependent problems (``from pmp_shoot import t``)
TIME = sp.Symbol("t", real=True)

#: parameter magnitudes outside [_TINY, _HUGE] are refused where the problem divides by them
_TINY, _HUGE = 1e-100, 1e100


class Free:
    """A free boundary value or a free final time, with an optional guess.

    Use the module-level `free` as a value (``final=[0, free]``) or call it for a guess
    (``final_time=free(guess=2.0)``).
    """

    def __init__(self, guess: float | None = None) -> None:
        self.guess = None if guess is None else float(guess)

    def __call__(self, guess: float | None = None) -> Free:
        return Free(guess)

    def __repr__(self) -> str:
        return "free" if self.guess is None else f"free(guess={self.guess!r})"


free = Free()


@dataclass(frozen=True)
class Control:
    """One control u_j with its admissible interval and, optionally, the law it must follow.

    ``lower``/``upper``: numbers or expressions in the parameters; None for an unbounded side.
    ``law``: ``"auto"`` (derived: bang where H is affine in u_j, bang-off-bang with an L1 cost,
    smooth where H is strictly concave in it), the name of a registered law (``"bang"``,
    ``"smooth"``, ...: then the derivation checks that it holds), or a law class
    (`pmp_shoot.problem.laws.ControlLaw`).
    """

    symbol: sp.Symbol
    lower: Any = None
    upper: Any = None
    law: str = "auto"

    def __post_init__(self) -> None:
        if not isinstance(self.symbol, sp.Symbol):
            raise ProblemError(f"a control must be a sympy Symbol, got {self.symbol!r}")
        if not (is_law_class(self.law) or self.law == "auto"
                or (isinstance(self.law, str) and registered_law(self.law) is not None)):
            raise ProblemError(f"control {self.symbol}: law must be 'auto', a registered law name or a law "
                               f"class, got {self.law!r}")

    @property
    def name(self) -> str:
        return str(self.symbol)

    @property
    def law_name(self) -> str:
        """The law as text (a class by its kind)."""
        return self.law.kind if is_law_class(self.law) else str(self.law)


@dataclass(frozen=True)
class Ball:
    """A Euclidean ball of controls: ||(u_1, ..., u_k)|| <= radius (k >= 2 symbols).

    In ``Problem(controls=...)`` a ball stands for its k controls (each bounded by the radius in
    the box the transcription uses).  The radius is a number or an expression in the parameters.
    """

    symbols: tuple[sp.Symbol, ...]
    radius: Any = 1

    def __post_init__(self) -> None:
        syms = tuple(self.symbols)
        if len(syms) < 2 or not all(isinstance(s, sp.Symbol) for s in syms):
            raise ProblemError(f"a Ball needs two or more sympy Symbols, got {self.symbols!r}")
        object.__setattr__(self, "symbols", syms)

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(str(s) for s in self.symbols)


def _expr(value: Any, what: str) -> sp.Expr:
    try:
        e = sp.sympify(value)
    except (sp.SympifyError, TypeError) as exc:
        raise ProblemError(f"{what}: not an expression ({exc})") from None
    logic = (sp.core.relational.Relational, sp.logic.boolalg.BooleanFunction, sp.logic.boolalg.BooleanAtom)
    if not isinstance(e, sp.Expr) or isinstance(e, logic):
        raise ProblemError(f"{what}: not an expression, got {value!r}")
    return e


def _condition(item: Any) -> tuple[sp.Basic, str]:
    rel, msg = with_message(item, "parameter condition")
    rel = sp.sympify(rel)
    if not isinstance(rel, (sp.core.relational.Relational, sp.logic.boolalg.Boolean)):
        raise ProblemError(f"a parameter condition must be a relation such as b > 0, got {item!r}")
    return rel, msg


class Problem:
    """An optimal-control problem, stated symbolically (see the module docstring).

    Args:
        name: identifier (JSON files, cache names).
        states: the state symbols x (length n).
        controls: `Control` objects, or bare symbols (unbounded, law derived).
        dynamics: f(x, u), n expressions.
        lagrange: L(x, u) (default 0); 1 with a free t_f is minimum time.
        mayer: g(x(t_f)) (default 0), an expression in the states.
        final_time: a number or parameter expression (fixed t_f), or `free` / ``free(guess=...)``.
        initial, final: the boundary values, a sequence of n entries (number, parameter
            expression or `free`) or a mapping state -> value (states not listed are free).
        terminal_manifold: expressions psi_k(x) with psi(x(t_f)) = 0 (only free final components).
        parameters: mapping parameter symbol (or name) -> default value.
        conditions: relations the parameters must satisfy (``b > 0``), each optionally paired
            with a one-line message: ``(sp.Ne(m1, m3), "m1 = m3 makes the drift degenerate")``.
        aliases: extra names for parameters (``{"inertia": "I"}``), for options and JSON.
        state_constraints, mixed_constraints: path constraints g(x[, t]) <= 0 and c(x, u[, t]) <= 0
            as relations (``x1 <= l``) or (relation, message) pairs (`pmp_shoot.problem.constraints`:
            their order is derived, ill-posed ones are refused).
        description, reference: one line each, for reports.
        data: what the model declares besides its mathematics (`ModelData`: shipped starts, known
            extremals, command-line flags for parameters, ...).
    """

    def __init__(self, *, name: str, states: Sequence[sp.Symbol], controls: Sequence[Control | sp.Symbol],
                 dynamics: Sequence[Any], final_time: Any, initial: Sequence[Any] | Mapping,
                 final: Sequence[Any] | Mapping, lagrange: Any = 0, mayer: Any = 0,
                 terminal_manifold: Sequence[Any] = (), parameters: Mapping[Any, float] | None = None,
                 conditions: Iterable[Any] = (), aliases: Mapping[str, str] | None = None,
                 description: str = "", reference: str = "", data: ModelData | None = None,
                 state_constraints: Iterable[Any] = (), mixed_constraints: Iterable[Any] = ()) -> None:
        if not isinstance(name, str) or not name.isidentifier():
            raise ProblemError(f"problem name must be an identifier, got {name!r}")
        self.name = name
        self.description = description
        self.reference = reference
        self.states = tuple(states)
        if not self.states or not all(isinstance(s, sp.Symbol) for s in self.states):
            raise ProblemError(f"{name}: states must be a non-empty sequence of sympy Symbols")
        expanded: list[Control] = []
        balls: list[Ball] = []
        for c in controls:
            if isinstance(c, Ball):
                balls.append(c)
                expanded += [Control(s, -sp.sympify(c.radius), sp.sympify(c.radius), law="ball") for s in c.symbols]
            else:
                expanded.append(c if isinstance(c, Control) else Control(c))
        self.controls = tuple(expanded)
        self.balls = tuple(balls)
        for c in self.controls:
            if c.law == "ball" and not any(c.symbol in b.symbols for b in balls):
                raise ProblemError(f"{name}: control {c.name}: the law 'ball' is stated with Ball((u1, u2, ...), r)")
        if not self.controls:
            raise ProblemError(f"{name}: at least one control is needed")
        n = len(self.states)
        if len(dynamics) != n:
            raise ProblemError(f"{name}: dynamics has {len(dynamics)} components, there are {n} states")
        self.dynamics = tuple(_expr(e, f"{name}: dynamics of {s}") for e, s in zip(dynamics, self.states))
        self.lagrange = _expr(lagrange, f"{name}: Lagrange cost")
        self.mayer = _expr(mayer, f"{name}: Mayer cost")
        self.terminal_manifold = tuple(_expr(e, f"{name}: terminal manifold") for e in terminal_manifold)
        # parameters
        params: dict[sp.Symbol, float] = {}
        for key, value in (parameters or {}).items():
            sym = key if isinstance(key, sp.Symbol) else sp.Symbol(str(key), real=True)
            try:
                v = float(value)
            except (TypeError, ValueError):
                raise ProblemError(f"{name}: default of parameter {sym} must be a number, got {value!r}") from None
            if not math.isfinite(v):
                raise ProblemError(f"{name}: default of parameter {sym} must be finite, got {value!r}")
            params[sym] = v
        self.parameters = tuple(params)
        self.defaults = {str(s): v for s, v in params.items()}
        self.conditions = tuple(_condition(c) for c in conditions)
        self.aliases = dict(aliases or {})
        # final time
        if isinstance(final_time, Free):
            self.tf_free, self.tf_guess, self.final_time = True, final_time.guess, None
        else:
            self.tf_free, self.tf_guess = False, None
            self.final_time = _expr(final_time, f"{name}: final time")
        # boundary values
        self.initial, self.initial_guess = self._boundary(initial, "initial")
        self.final, self.final_guess = self._boundary(final, "final")
        items = (tuple(state_constraints), tuple(mixed_constraints))
        self.time_dependent = self._add_clock(constraint_symbols(items[0] + items[1]))
        self._check_symbols()
        self.path_constraints: tuple[PathConstraint, ...] = parse_constraints(
            *items, name=name, states=self.states, dynamics=self.dynamics,
            controls=[c.symbol for c in self.controls], allowed=set(self.parameters) | {TIME})
        if data is not None and not isinstance(data, ModelData):
            raise ProblemError(f"{name}: data must be a pmp_shoot.ModelData, got {type(data).__name__}")
        self.data = data if data is not None else ModelData()
        self.data.check(self)

    # -- construction helpers ----------------------------------------------------------------
    def _boundary(self, values: Sequence[Any] | Mapping, which: str
                  ) -> tuple[tuple[sp.Expr | None, ...], tuple[float | None, ...]]:
        n = len(self.states)
        if isinstance(values, Mapping):
            by_name = {str(s): i for i, s in enumerate(self.states)}
            entries: list[Any] = [free] * n
            for key, v in values.items():
                k = str(key)
                if k not in by_name:
                    raise ProblemError(f"{self.name}: {which} value given for '{k}', which is not a state")
                entries[by_name[k]] = v
        else:
            entries = list(values)
            if len(entries) != n:
                raise ProblemError(f"{self.name}: {which} values have {len(entries)} entries, "
                                   f"there are {n} states")
        exprs: list[sp.Expr | None] = []
        guesses: list[float | None] = []
        for s, v in zip(self.states, entries):
            if isinstance(v, Free):
                exprs.append(None)
                guesses.append(v.guess)
            else:
                e = _expr(v, f"{self.name}: {which} value of {s}")
                if e.free_symbols & set(self.states):
                    raise ProblemError(f"{self.name}: {which} value of {s} depends on the states")
                exprs.append(e)
                guesses.append(None)
        return tuple(exprs), tuple(guesses)

    def _add_clock(self, also: set[sp.Symbol]) -> bool:
        """With ``t`` in the dynamics, the costs or the path constraints (``also``): the clock as the
        last state (t' = 1, t(0) = 0, t(t_f) free).  True if added."""
        if TIME in self.states:
            raise ProblemError(f"{self.name}: the name t is the time (pmp_shoot.t); do not declare it as a state")
        used = set().union(*(e.free_symbols for e in (*self.dynamics, self.lagrange, self.mayer,
                                                       *self.terminal_manifold))) | also
        if TIME not in used:
            return False
        if any(c.symbol == TIME for c in self.controls) or TIME in self.parameters:
            raise ProblemError(f"{self.name}: the name t is the time (pmp_shoot.t); rename the control or parameter")
        self.states = (*self.states, TIME)
        self.dynamics = (*self.dynamics, sp.Integer(1))
        self.initial, self.initial_guess = (*self.initial, sp.Integer(0)), (*self.initial_guess, None)
        self.final, self.final_guess = (*self.final, None), (*self.final_guess, None)
        return True

    def _check_symbols(self) -> None:
        x, u, p = set(self.states), {c.symbol for c in self.controls}, set(self.parameters)
        names = [str(s) for s in (*self.states, *u, *self.parameters)]
        dup = sorted({a for a in names if names.count(a) > 1})
        if dup:
            raise ProblemError(f"{self.name}: the names {dup} are used twice (states, controls, parameters)")
        if any(nm.startswith("lambda") and nm[6:].isdigit() for nm in names):
            raise ProblemError(f"{self.name}: names lambda1, lambda2, ... are reserved for the costates")
        allowed = {"dynamics": x | u | p, "Lagrange cost": x | u | p, "Mayer cost": x | p,
                   "terminal manifold": x | p, "bounds": p, "boundary values": p, "final time": p}
        groups = {"dynamics": self.dynamics, "Lagrange cost": (self.lagrange,), "Mayer cost": (self.mayer,),
                  "terminal manifold": self.terminal_manifold,
                  "bounds": tuple(_expr(b, "bound") for c in self.controls for b in (c.lower, c.upper)
                                  if b is not None),
                  "boundary values": tuple(e for e in (*self.initial, *self.final) if e is not None),
                  "final time": (self.final_time,) if self.final_time is not None else ()}
        for what, exprs in groups.items():
            for e in exprs:
                extra = e.free_symbols - allowed[what]
                if what == "bounds" and TIME in extra:
                    raise ProblemError(f"{self.name}: control bounds that depend on t (or on the state) are "
                                       "not supported yet; write u = b(t) v with constant bounds on v")
                if extra:
                    bad = ", ".join(sorted(str(s) for s in extra))
                    raise ProblemError(f"{self.name}: the {what} use {bad}, which is not "
                                       + ("a state, control or parameter" if what in ("dynamics", "Lagrange cost")
                                          else "allowed there (declare parameters in parameters=...)"))
        for c in self.controls:
            if c.lower is not None and c.upper is not None:
                lo, hi = _expr(c.lower, "bound"), _expr(c.upper, "bound")
                if lo.is_number and hi.is_number and not float(lo) < float(hi):
                    raise ProblemError(f"{self.name}: bounds of {c.name} must satisfy lower < upper, "
                                       f"got [{lo}, {hi}]")
        for k, e in enumerate(self.terminal_manifold):
            fixed = [str(s) for i, s in enumerate(self.states) if self.final[i] is not None and e.has(s)]
            if fixed:
                raise ProblemError(f"{self.name}: terminal manifold psi_{k + 1} involves {', '.join(fixed)}, "
                                   "whose final value is fixed: leave those components free")

    # -- sizes and names -----------------------------------------------------------------------
    @property
    def n(self) -> int:
        """Number of states."""
        return len(self.states)

    @property
    def m(self) -> int:
        """Number of controls."""
        return len(self.controls)

    @cached_property
    def state_names(self) -> tuple[str, ...]:
        return tuple(str(s) for s in self.states)

    @cached_property
    def control_names(self) -> tuple[str, ...]:
        return tuple(c.name for c in self.controls)

    @cached_property
    def parameter_names(self) -> tuple[str, ...]:
        return tuple(str(s) for s in self.parameters)

    @property
    def state_constraints(self) -> tuple[PathConstraint, ...]:
        """The state constraints g(x[, t]) <= 0, with their derived orders."""
        return tuple(c for c in self.path_constraints if c.kind == "state")

    @property
    def mixed_constraints(self) -> tuple[PathConstraint, ...]:
        """The mixed constraints c(x, u[, t]) <= 0."""
        return tuple(c for c in self.path_constraints if c.kind == "mixed")

    @property
    def minimum_time(self) -> bool:
        """L = 1, g = 0, t_f free: the cost is t_f."""
        return bool(self.tf_free and self.lagrange == 1 and self.mayer == 0)

    @property
    def initial_free(self) -> tuple[bool, ...]:
        return tuple(e is None for e in self.initial)

    @property
    def final_free(self) -> tuple[bool, ...]:
        return tuple(e is None for e in self.final)

    def fingerprint(self, structure: bool = False) -> str:
        """A hash of everything that defines the problem (boundary values and defaults included).

        With ``structure``, of what shapes its derived system only (the compile cache's key,
        `pmp_shoot.flow.compiled`): without the name, the stated conditions on the parameters,
        the boundary values and a fixed t_f -- numbers the solvers take at run time -- but with
        which boundary components are fixed and whether t_f is free."""
        if structure:
            ends = ([e is None for e in self.initial], [e is None for e in self.final])
            head: tuple = ()
        else:
            ends = ([sp.srepr(e) for e in self.initial], [sp.srepr(e) for e in self.final])
            head = (self.name, sp.srepr(self.final_time), [(sp.srepr(r), m) for r, m in self.conditions])
        text = repr((head, [sp.srepr(s) for s in self.states],
                     [(sp.srepr(c.symbol), sp.srepr(sp.sympify(c.lower)), sp.srepr(sp.sympify(c.upper)), c.law_name)
                      for c in self.controls], [(b.names, sp.srepr(sp.sympify(b.radius))) for b in self.balls],
                     [sp.srepr(e) for e in self.dynamics], sp.srepr(self.lagrange), sp.srepr(self.mayer),
                     [sp.srepr(e) for e in self.terminal_manifold],
                     [sp.srepr(s) for s in self.parameters], sorted(self.defaults.items()),
                     self.tf_free, ends, [(c.kind, sp.srepr(c.expr)) for c in self.path_constraints]))
        return hashlib.sha256(text.encode()).hexdigest()[:16]

    def __repr__(self) -> str:
        return f"Problem({self.name!r}, n={self.n}, m={self.m})"

    # -- parameters -------------------------------------------------------------------------
    def canonical(self, key: str) -> str:
        """The parameter name behind an alias (``inertia`` -> ``I``); ProblemError if unknown."""
        name = self.aliases.get(key, key)
        if name not in self.defaults:
            known = ", ".join(self.parameter_names) or "none"
            raise ProblemError(f"unknown parameter '{key}' for problem {self.name} (known: {known})")
        return name

    def parameter_values(self, overrides: Mapping[str, Any] | None = None) -> dict[str, float]:
        """The default parameters updated by ``overrides`` (aliases allowed), validated.

        Checked: numbers, finite, every stated condition, magnitudes where the problem divides by
        a parameter, non-empty control intervals.  Two names of one parameter with different
        values (``I`` and ``inertia``) are refused.
        """
        values = dict(self.defaults)
        given: dict[str, tuple[str, float]] = {}
        for key, value in (overrides or {}).items():
            if value is None:
                continue
            name = self.canonical(str(key))
            if isinstance(value, bool):
                raise ProblemError(f"parameter {key} must be a number, got {value!r}")
            try:
                v = float(value)
            except (TypeError, ValueError):
                raise ProblemError(f"parameter {key} must be a number, got {value!r}") from None
            if not math.isfinite(v):
                raise ProblemError(f"parameter {key} must be finite, got {value!r}")
            if name in given and given[name][1] != v:
                raise ProblemError(f"parameter {name} given twice with different values: "
                                   f"{given[name][0]} = {given[name][1]:g} and {key} = {v:g}")
            given[name] = (str(key), v)
            values[name] = v
        self.check_values(values)
        return values

    def check_values(self, values: Mapping[str, float]) -> None:
        """ProblemError (one line) unless ``values`` satisfy the problem's conditions."""
        subs = dict(zip(self.parameters, (values[n] for n in self.parameter_names)))
        fast = self._conditions_fn
        quick = fast(*[float(values[n]) for n in self.parameter_names]) if fast is not None else None
        for k, (rel, msg) in enumerate(self.conditions):
            if quick is not None and quick[k] is True:   # decided by the compiled conditions
                continue
            try:
                ok = bool(rel.subs(subs))
            except TypeError:
                raise ProblemError(f"{self.name}: condition {rel} cannot be decided at these parameters") from None
            if not ok:
                shown = ", ".join(f"{s} = {values[str(s)]:g}" for s in sorted(rel.free_symbols, key=str)
                                  if str(s) in values)
                raise ProblemError(msg and f"{msg} ({shown})" or f"parameter condition {rel} fails ({shown})")
        for name in self._divisors:
            v = abs(values[name])
            if not _TINY <= v <= _HUGE:
                raise ProblemError(f"parameter {name} = {values[name]:g} is out of range: the problem "
                                   f"divides by it (|{name}| must lie in [{_TINY:g}, {_HUGE:g}])")
        lo, hi = self._bounds_fn(*[values[n] for n in self.parameter_names])
        for j, c in enumerate(self.controls):
            if not lo[j] < hi[j]:
                raise ProblemError(f"bounds of {c.name} must satisfy lower < upper, got [{lo[j]:g}, {hi[j]:g}]")
        tf = None
        if self.final_time is not None:
            try:
                tf = float(self.final_time.subs(subs))
            except TypeError:
                tf = math.nan
            if not (math.isfinite(tf) and tf > 0):
                raise ProblemError(f"{self.name}: the final time t_f = {tf:g} must be a finite number > 0")
        if self.path_constraints:
            why = violated_at_fixed_ends(self.path_constraints, self.states, self.initial, self.final, subs, TIME, tf)
            if why:
                raise ProblemError(f"{self.name}: {why}")

    @cached_property
    def _conditions_fn(self) -> Callable[..., list] | None:
        """The conditions as one lambdified function of the parameters (``check_values`` asks sympy
        only about a condition this does not find plainly true); None if they cannot be lambdified."""
        if not self.conditions:
            return None
        try:
            f = sp.lambdify(self.parameters, [rel for rel, _ in self.conditions], modules="math")
        except Exception:  # noqa: BLE001 - any condition sympy cannot print: the exact path only
            return None

        def decide(*p: float) -> list[bool | None] | None:
            try:
                return [True if v is True or v is np.True_ else None for v in f(*p)]
            except Exception:  # noqa: BLE001 - undecidable numerically: the exact path decides
                return None
        return decide

    @cached_property
    def _divisors(self) -> tuple[str, ...]:
        """Parameters that appear in a denominator of the statement's expressions."""
        out: set[str] = set()
        exprs = [*self.dynamics, self.lagrange, self.mayer, *self.terminal_manifold,
                 *(e for e in (*self.initial, *self.final) if e is not None)]
        exprs += [_expr(b, "bound") for c in self.controls for b in (c.lower, c.upper) if b is not None]
        for e in exprs:
            for term in sp.preorder_traversal(e):
                if isinstance(term, sp.Pow) and term.exp.is_negative:
                    out |= {str(s) for s in term.base.free_symbols if s in self.parameters}
        return tuple(sorted(out))

    @cached_property
    def _bounds_fn(self) -> Callable[..., tuple[list[float], list[float]]]:
        lo = [_expr(c.lower, "bound") if c.lower is not None else -sp.oo for c in self.controls]
        hi = [_expr(c.upper, "bound") if c.upper is not None else sp.oo for c in self.controls]
        f = sp.lambdify(self.parameters, [lo, hi], modules="math")
        return lambda *p: tuple(f(*p))

    @cached_property
    def _boundary_fn(self) -> Callable[..., list]:
        nan = sp.nan
        exprs = [[e if e is not None else nan for e in self.initial],
                 [e if e is not None else nan for e in self.final],
                 [self.final_time if self.final_time is not None else nan]]
        return sp.lambdify(self.parameters, exprs, modules="math")

    def numeric(self, values: Mapping[str, float]) -> NumericData:
        """The numbers the solvers need at parameter values (already validated)."""
        p = np.array([float(values[nm]) for nm in self.parameter_names], dtype=float)
        x0, xf, tf = self._boundary_fn(*p)
        lo, hi = self._bounds_fn(*p)
        return NumericData(p=p, x0=np.array(x0, float), xf=np.array(xf, float),
                           lo=np.array(lo, float), hi=np.array(hi, float), tf=float(tf[0]))


@dataclass(frozen=True)
class NumericData:
    """A problem's numbers at parameter values: p, x(0), x(t_f) (nan where free), bounds, t_f.

    ``tf`` is nan when the final time is free; ``lo``/``hi`` are -inf/inf on unbounded sides.
    """

    p: np.ndarray
    x0: np.ndarray
    xf: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    tf: float
