"""Straight-line formulas as tapes: the data `pmp_shoot.flow._tape` compiles past numba's front end.

`tape` turns the assignments of a kernel (targets such as ``out[3]``, ``gy[1, 2]`` or the returned
scalar ``v``; expressions in the array-element symbols ``y[i]``, ``p[k]``, ... of
`pmp_shoot.problem.codegen.numeric_symbols`) into the instruction tuple documented in
`pmp_shoot.flow._tape`, after sympy's common-subexpression elimination.  It returns None when a
formula holds something the tape does not express (a Piecewise, a comparison, a function outside
`FUNCTIONS`): that kernel is then printed as Python, as before.
"""

from __future__ import annotations

import re

import sympy as sp

#: sympy functions -> the `math` function of the same meaning
FUNCTIONS = {sp.sin: "sin", sp.cos: "cos", sp.tan: "tan", sp.asin: "asin", sp.acos: "acos", sp.atan: "atan",
             sp.atan2: "atan2", sp.sinh: "sinh", sp.cosh: "cosh", sp.tanh: "tanh", sp.asinh: "asinh",
             sp.acosh: "acosh", sp.atanh: "atanh", sp.exp: "exp", sp.log: "log", sp.Abs: "fabs", sp.erf: "erf"}
#: a kernel with fewer operations than this is printed as Python (numba's front end is fast enough)
MIN_OPS = 60
_ELEMENT = re.compile(r"^(\w+)\[([\d, ]+)\]$")


class _Unsupported(Exception):
    pass


def _element(name: str, args: dict[str, int]) -> tuple[int, tuple[int, ...]]:
    m = _ELEMENT.match(name)
    if m is None or m.group(1) not in args:
        raise _Unsupported(name)
    return args[m.group(1)], tuple(int(i) for i in m.group(2).split(","))


def _denominator(e: sp.Basic) -> bool:
    """A factor printed below the fraction bar: a negative integer power."""
    return bool(e.is_Pow and e.args[1].is_Integer and e.args[1] < 0)


class _Printer:
    def __init__(self, args: dict[str, int]) -> None:
        self.args = args
        self.code: list[tuple] = []
        self.memo: dict[sp.Basic, int] = {}
        self.names: dict[sp.Symbol, int] = {}

    def push(self, ins: tuple) -> int:
        self.code.append(ins)
        return len(self.code) - 1

    def const(self, x: float) -> int:
        key = sp.Float(x)
        if key not in self.memo:
            self.memo[key] = self.push(("c", float(x)))
        return self.memo[key]

    def product(self, parts: list[int]) -> int:
        return parts[0] if len(parts) == 1 else self.push(("*", *parts))

    def value(self, e: sp.Basic) -> int:
        hit = self.memo.get(e)
        if hit is not None:
            return hit
        v = self._value(e)
        self.memo[e] = v
        return v

    def _value(self, e: sp.Basic) -> int:
        if e.is_Symbol:
            if e in self.names:
                return self.names[e]
            k, index = _element(e.name, self.args)
            return self.push(("a", k, index))
        if e.is_Number or e in (sp.pi, sp.E):
            if e in (sp.oo, -sp.oo, sp.zoo, sp.nan) or not e.is_real:
                raise _Unsupported(e)
            return self.const(float(e))
        if e.is_Add:
            return self.push(("+", *(self.value(a) for a in e.args)))
        if e.is_Mul:
            coeff, rest = e.as_coeff_mul()
            num = [self.value(a) for a in rest if not _denominator(a)]
            den = [self.value(1 / a) for a in rest if _denominator(a)]
            if coeff not in (1, -1):
                num.insert(0, self.const(float(coeff)))
            v = self.product(num) if num else self.const(1.0)
            if den:
                v = self.push(("/", v, self.product(den)))
            return self.push(("-", v)) if coeff == -1 else v
        if e.is_Pow:
            base, ex = e.args
            b = self.value(base)
            if ex.is_Integer:
                n = int(ex)
                if n < 0:
                    return self.push(("/", self.const(1.0), self.value(base ** -n)))
                return self.push(("powi", b, n)) if n else self.const(1.0)
            if ex == sp.S.Half:
                return self.push(("f", "sqrt", b))
            if ex == -sp.S.Half:
                return self.push(("/", self.const(1.0), self.push(("f", "sqrt", b))))
            return self.push(("pow", b, self.value(ex)))
        if isinstance(e, sp.Function) and e.func in FUNCTIONS:
            return self.push(("f", FUNCTIONS[e.func], *(self.value(a) for a in e.args)))
        raise _Unsupported(type(e).__name__)


def tape(assignments: list[tuple[str, sp.Expr]], args: list[str], returns: str | None = None,
         variational: tuple | None = None) -> tuple | None:
    """The tape of ``assignments`` (already in array-element symbols) for a kernel whose
    arguments are named ``args``; ``returns``: the target that is returned.  A target that is a
    plain name (``j_0_2``) is a local value, read by ``variational`` = (z, ncol, out, ny, rows):
    argument names and, per row, the (column, local name) pairs of the product (the ``vareq``
    instruction of `pmp_shoot.flow._tape`; a kernel with it is a tape whatever its size).  None if
    a formula cannot be expressed or the kernel is small (`MIN_OPS`)."""
    exprs = [sp.sympify(e) for _, e in assignments]
    if variational is None and sum(sp.count_ops(e) for e in exprs) < MIN_OPS:
        return None
    subs, reduced = sp.cse(exprs, symbols=sp.numbered_symbols("_c"))
    printer = _Printer({name: k for k, name in enumerate(args)})
    local: dict[str, int] = {}
    try:
        for s, e in subs:
            printer.names[s] = printer.value(e)
        for (target, _), e in zip(assignments, reduced):
            v = printer.value(e)
            if target == returns:
                printer.push(("r", v))
            elif target.isidentifier():
                local[target] = v
            else:
                k, index = _element(target, printer.args)
                printer.push(("s", k, index, v))
    except _Unsupported:
        return None
    if variational is not None:
        z, ncol, out, ny, rows = variational
        printer.push(("vareq", printer.args[z], printer.args[ncol], printer.args[out], ny,
                      tuple(tuple((j, local[name]) for j, name in row) for row in rows)))
    return tuple(printer.code)
