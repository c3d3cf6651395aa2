"""Control laws: how the maximum condition determines each control, one class per law.

A control law is derived from the Hamiltonian of a problem (`pmp_shoot.problem.derivation`,
lambda_0 = -1, H = lambda . f - L maximized over the admissible controls).  Each law gives

- its **events** (`Event`): functions of y = (x, lambda) whose sign selects a branch of the law
  (a bang control's switching function, a smooth control's saturation functions, the edges of an
  L1 dead zone, the thrust switch of a norm cost);
- its **branches** (`Branch`): where each branch holds (signs of its events) and the value of the
  control there (a bound, a constant, or a feedback u_j(y)), with the arc kind it produces.  The
  kernels (`pmp_shoot.problem.codegen`) generate from them the maximizing control, whether the
  control varies with y (its contribution to the closed-loop Jacobian, dF/du (x) grad u_j), and
  the table the flow uses to name arcs;
- its **maximum-condition residual** (`ControlLaw.violation`): an expression in (y, u) that is
  <= 0 where u maximizes H over the law's admissible set (> 0 measures a violation);
- its **treatment in the transcription**: the running cost the NLP minimizes in place of a
  non-smooth one (`transcription_cost`) and the constraints on the controls the NLP needs beyond
  box bounds (`transcription_constraints`, c(u) <= 0).

The laws shipped here: `Bang` (affine in u_j, box bounds), `Smooth` (strictly concave, clipped to
the bounds, possibly strict only where a costate has the right sign: the Legendre condition is
then checked along the extremal), `DeadZone` (an L1 cost c |u_j|: bang-off-bang), and `BallLaw`
(a Euclidean ball ||u_B|| <= r: direction lambda_B/||lambda_B|| when H is affine in u_B, with a
norm cost c ||u_B|| switched on and off by ||phi_B|| - c, or the radially clipped maximizer of
an isotropic energy cost).  Singular arcs of a bang control and their regularization are derived
in `pmp_shoot.problem.singular`.

Adding a law is one class, derived from `ControlLaw`, with a ``derive(derivation, index)``
classmethod, named in a statement with ``Control(u, lo, hi, law=MyLaw)`` or registered by name
with `register_law`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, ClassVar, Literal

import sympy as sp

from ..errors import ProblemError
from .algebra import expand

EventKind = Literal["switch", "lower", "upper", "on"]


@dataclass(frozen=True)
class Event:
    """A function of y whose sign selects a branch of a control law (its zeros are events)."""

    control: int
    kind: str
    function: sp.Expr


@dataclass(frozen=True)
class Branch:
    """One branch of a control's law.

    ``when``: pairs (event, sign): the branch holds where sign * e(y) > 0 for every pair (the
    first branch that holds is taken; the last has ``when == ()``).  ``value``: ``"lower"`` or
    ``"upper"`` (a bound), or an expression in y and the parameters.  ``arc``: the kind of the
    arcs on which the branch holds ("bang", "saturated", "smooth", "off", "sphere").
    """

    when: tuple[tuple[Event, int], ...]
    value: sp.Expr | str
    arc: str


@dataclass(frozen=True)
class ControlLaw:
    """The law of control ``index`` (base class; see the module docstring).

    ``switching`` is dH/du_j of the smooth part of H (free of u_j for affine laws), ``lower`` /
    ``upper`` the bounds (expressions in the parameters, -oo/oo where unbounded),
    ``unconstrained`` the interior feedback w_j(y) where there is one.  ``y`` are the
    state-costate symbols (a branch value is constant when free of them).
    """

    index: int
    name: str
    switching: sp.Expr
    lower: sp.Expr
    upper: sp.Expr
    unconstrained: sp.Expr | None = None
    y: tuple[sp.Symbol, ...] = ()
    own_events: tuple[Event, ...] = field(default=(), repr=False)

    #: the law's name: the kernels' LAW_KINDS, what the layers above read
    kind: ClassVar[str] = ""
    #: the arc kinds the law produces
    arc_kinds: ClassVar[tuple[str, ...]] = ()

    @classmethod
    def derive(cls, d: Any, index: int) -> ControlLaw:
        """The law of control ``index`` from the derivation ``d`` (ProblemError if it does not hold)."""
        raise ProblemError(f"the law {cls.__name__} cannot be derived for control {d.problem.control_names[index]}")

    def events(self) -> tuple[Event, ...]:
        """The events this law owns (a group law lists them on its first control only)."""
        return self.own_events

    def branches(self) -> tuple[Branch, ...]:
        raise NotImplementedError

    def violation(self, u: sp.Symbol) -> sp.Expr:
        """<= 0 where ``u`` (the control's symbol) maximizes H; > 0 measures the violation."""
        raise NotImplementedError

    def transcription_cost(self, lagrange: sp.Expr, width: float) -> sp.Expr:
        """The running cost the transcription minimizes (``lagrange`` unchanged for smooth costs)."""
        return lagrange

    def transcription_constraints(self) -> tuple[sp.Expr, ...]:
        """Constraints c(u) <= 0 the transcription needs beyond the box bounds."""
        return ()

    def transcription_bias(self, width: float) -> sp.Expr:
        """A bound, per unit of time, of L - (the transcription's running cost) (0: the cost is
        transcribed as it is): the room a shot extremal's cost has beside the transcription's."""
        return sp.Integer(0)

    def is_constant(self, value: sp.Expr | str) -> bool:
        return isinstance(value, str) or not (sp.sympify(value).free_symbols & set(self.y))

    @property
    def legendre_hessian(self) -> sp.Expr | None:
        """d2H/du_j2 where it must be checked along the extremal (None: not needed)."""
        return None


def _event(law_index: int, kind: str, expr: sp.Expr) -> Event:
    return Event(law_index, kind, expand(expr))


@dataclass(frozen=True)
class Bang(ControlLaw):
    """H affine in u_j, both bounds finite: u_j = upper where phi_j > 0, lower where phi_j < 0."""

    kind: ClassVar[str] = "bang"
    arc_kinds: ClassVar[tuple[str, ...]] = ("bang", "singular")

    def branches(self) -> tuple[Branch, ...]:
        e = self.own_events[0]
        return (Branch(((e, 1),), "upper", "bang"), Branch((), "lower", "bang"))

    def violation(self, u: sp.Symbol) -> sp.Expr:
        mid = (self.lower + self.upper) / 2
        half = (self.upper - self.lower) / 2
        return -self.switching * (u - mid) / half


@dataclass(frozen=True)
class Smooth(ControlLaw):
    """H strictly concave in u_j: u_j = clip(w_j(y), lower, upper), w_j solving dH/du_j = 0.
    ``hessian``: d2H/du_j2 when it depends on y (then checked along the extremal)."""

    hessian: sp.Expr | None = None
    kind: ClassVar[str] = "smooth"
    arc_kinds: ClassVar[tuple[str, ...]] = ("smooth", "saturated")

    def branches(self) -> tuple[Branch, ...]:
        out = []
        for e in self.own_events:
            if e.kind == "lower":
                out.append(Branch(((e, -1),), "lower", "saturated"))
            elif e.kind == "upper":
                out.append(Branch(((e, 1),), "upper", "saturated"))
        return tuple(out) + (Branch((), self.unconstrained, "smooth"),)

    def violation(self, u: sp.Symbol) -> sp.Expr:
        phi = self.switching
        return sp.Piecewise((-phi, u >= self.upper), (phi, u <= self.lower), (sp.Abs(phi), True))

    @property
    def legendre_hessian(self) -> sp.Expr | None:
        return self.hessian


@dataclass(frozen=True)
class DeadZone(ControlLaw):
    """An L1 cost ``weight`` |u_j| with H otherwise affine in u_j and lower < 0 < upper:
    u_j = upper where phi_j > c, lower where phi_j < -c, 0 in between (bang-off-bang), with
    phi_j = dH/du_j of the rest of H; events phi_j - c and phi_j + c."""

    weight: sp.Expr = sp.Integer(0)
    kind: ClassVar[str] = "l1"
    arc_kinds: ClassVar[tuple[str, ...]] = ("bang", "off")

    def branches(self) -> tuple[Branch, ...]:
        up = next(e for e in self.own_events if e.kind == "upper")
        lo = next(e for e in self.own_events if e.kind == "lower")
        return (Branch(((up, 1),), "upper", "bang"), Branch(((lo, -1),), "lower", "bang"),
                Branch((), sp.Integer(0), "off"))

    def violation(self, u: sp.Symbol) -> sp.Expr:
        phi, c = self.switching, self.weight
        return sp.Piecewise((c - phi, u >= self.upper), (phi + c, u <= self.lower), (sp.Abs(phi) - c, True))

    #: the smoothing of |u| in the transcription, relative to the bounds' width
    SMOOTHING: ClassVar[float] = 1e-4

    def transcription_cost(self, lagrange: sp.Expr, width: float) -> sp.Expr:
        """|u_j| replaced by sqrt(u_j^2 + delta^2) - delta, delta = `SMOOTHING` of the bounds' width:
        a smooth NLP whose solution is within O(delta) of the L1 one (enough for a start)."""
        delta = sp.Float(self.SMOOTHING * width)
        uj = sp.Symbol(self.name, real=True)
        return lagrange.replace(lambda e: isinstance(e, sp.Abs) and e.args[0] == uj,
                                lambda e: sp.sqrt(uj ** 2 + delta ** 2) - delta)

    def transcription_bias(self, width: float) -> sp.Expr:
        """c delta (|u| - sqrt(u^2 + delta^2) + delta lies in [0, delta])."""
        return self.weight * self.SMOOTHING * width


@dataclass(frozen=True)
class BallLaw(ControlLaw):
    """Component ``index`` of a Euclidean-ball control u_B = (u_1..u_k), ||u_B|| <= radius.

    ``mode`` "direction" (H affine in u_B, no norm cost): u_B = r phi_B/||phi_B||, phi_B = dH/du_B
    (undefined where phi_B = 0: the flow reports it); "norm" (H affine plus a norm cost
    c ||u_B||): u_B = r phi_B/||phi_B|| where ||phi_B|| > c, 0 elsewhere; "energy" (H = ... -
    a/2 ||u_B||^2, isotropic): u_B = w, w = phi_B/a, clipped radially to the ball where ||w|| > r.
    ``group``: the switching functions (or w) of all components, ``position``: this one's;
    ``group_events``: the ball's event (thrust on/off, or the saturation ||w|| = r), which every
    component's branches read and only the first component owns.
    """

    group: tuple[sp.Expr, ...] = ()
    group_events: tuple[Event, ...] = ()
    position: int = 0
    radius: sp.Expr = sp.Integer(1)
    mode: str = "direction"
    weight: sp.Expr = sp.Integer(0)
    symbols: tuple[sp.Symbol, ...] = ()
    kind: ClassVar[str] = "ball"
    arc_kinds: ClassVar[tuple[str, ...]] = ("sphere", "off", "smooth")

    def _norm(self) -> sp.Expr:
        return sp.sqrt(sum(g ** 2 for g in self.group))

    def branches(self) -> tuple[Branch, ...]:
        on = self.radius * self.group[self.position] / self._norm()
        if self.mode == "direction":
            return (Branch((), on, "sphere"),)
        e = self.group_events[0]
        if self.mode == "norm":
            return (Branch(((e, 1),), on, "sphere"), Branch((), sp.Integer(0), "off"))
        return (Branch(((e, 1),), on, "sphere"), Branch((), self.group[self.position], "smooth"))

    def violation(self, u: sp.Symbol) -> sp.Expr:
        """The gap between max H over the ball and H at u, per unit of the ball's own scale
        (the whole group's gap, reported on each component)."""
        us = self.symbols
        norm_phi = self._norm()
        if self.mode == "energy":
            # the distance from u to the maximizer, w clipped radially to the ball
            clipped = [sp.Piecewise((wi, norm_phi <= self.radius), (self.radius * wi / norm_phi, True))
                       for wi in self.group]
            return sp.sqrt(sum((ui - ci) ** 2 for ui, ci in zip(us, clipped)))
        dot = sum(ui * gi for ui, gi in zip(us, self.group))
        norm_u = sp.sqrt(sum(ui ** 2 for ui in us))
        if self.mode == "direction":
            return self.radius * norm_phi - dot
        c = self.weight
        best = sp.Max(0, self.radius * (norm_phi - c))
        return best - (dot - c * norm_u)

    #: the smoothing of ||u_B|| in the transcription, relative to the box's width 2 r (a sharper
    #: one makes IPOPT crawl on the coast arcs: 3000 iterations on N = 100 at 1e-4 for the fuel
    #: transfer, 129 on N = 100, 1000 at 1e-3)
    SMOOTHING: ClassVar[float] = 1e-3

    def transcription_cost(self, lagrange: sp.Expr, width: float) -> sp.Expr:
        """||u_B|| replaced by sqrt(||u_B||^2 + delta^2) - delta, delta = `SMOOTHING` of the width."""
        if self.mode != "norm":
            return lagrange
        delta = sp.Float(self.SMOOTHING * width)
        squares = sum(s ** 2 for s in self.symbols)
        return lagrange.replace(lambda e: isinstance(e, sp.Pow) and e.exp == sp.Rational(1, 2)
                                and expand(e.base - squares) == 0,
                                lambda e: sp.sqrt(squares + delta ** 2) - delta)

    def transcription_bias(self, width: float) -> sp.Expr:
        """c delta for the norm cost (counted once, on the ball's first component)."""
        if self.mode != "norm" or self.position != 0:
            return sp.Integer(0)
        return self.weight * self.SMOOTHING * width

    def transcription_constraints(self) -> tuple[sp.Expr, ...]:
        if self.position != 0:
            return ()
        return (sum(s ** 2 for s in self.symbols) - self.radius ** 2,)


#: laws by name (``Control(u, lo, hi, law="name")``); the derivation's own choice is automatic
_REGISTRY: dict[str, type[ControlLaw]] = {}


def register_law(cls: type[ControlLaw], name: str | None = None) -> type[ControlLaw]:
    """Register a law class under ``name`` (default: its ``kind``); usable as a decorator."""
    key = name or cls.kind
    if not key or not key.isidentifier():
        raise ProblemError(f"a law needs an identifier name, got {key!r}")
    _REGISTRY[key] = cls
    return cls


def registered_law(name: str) -> type[ControlLaw] | None:
    """The law class registered under ``name`` (None if there is none)."""
    return _REGISTRY.get(name)


def is_law_class(obj: Any) -> bool:
    return isinstance(obj, type) and issubclass(obj, ControlLaw)


for _cls in (Bang, Smooth, DeadZone, BallLaw):
    register_law(_cls)

