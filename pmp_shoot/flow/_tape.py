"""Straight-line kernels compiled from a tape: LLVM IR emitted directly, past numba's front end.

A generated kernel is mostly one straight-line formula: the common subexpressions of sympy's
`cse` followed by the assignments to the output arrays.  Printed as Python and compiled by numba,
every operation goes through numba's bytecode analysis, type inference (each ``*`` and ``+``
resolved among all the overloads of the operator, numpy's included) and lowering -- about a
millisecond per operation: 8 s for the 5000 operations of the vehicle's d u3_sing/dy, while LLVM
needs a fraction of a second for the code itself.  Here such a formula is written in the
generated module as a *tape* (plain tuples, `pmp_shoot.problem.tape` prints it) and `kernel`
turns it into a numba intrinsic whose code generation emits one LLVM instruction per operation.
The jitted kernel that calls the intrinsic is as small as a function can be, and numba caches it
like any other.

Semantics are numba's: additions, products and negations are IEEE operations in the tape's order;
a division by zero raises ZeroDivisionError through numba's
error model (u_sing = -A/B at B = 0); integer powers are products by binary exponentiation;
general powers and the functions of `math` are numba's own implementations
(``context.get_function``), so NaN and infinities behave as in the Python route.

The tape is a tuple of instructions; instruction i's value is referred to by i:

    ("a", k, (i, j, ...))   element (i, j, ...) of argument k (an array)
    ("c", x)                the float constant x
    ("+", i, j, ...)        sum (left to right)
    ("*", i, j, ...)        product (left to right)
    ("-", i)                negation
    ("/", i, j)             value i / value j (ZeroDivisionError at 0)
    ("powi", i, n)          value i to the integer power n > 0
    ("pow", i, j)           value i to the power value j (numba's float pow)
    ("f", name, i, ...)     math.<name>(values)
    ("s", k, (i, ...), i)   store value i into element (i, ...) of argument k
    ("r", i)                return value i (the kernel returns a float)
    ("vareq", kz, kn, ko, ny, rows)
                            the variational product: for c < argument kn (an integer), for each
                            row r, element ny + r kn + c of argument ko is the sum over the pairs
                            (j, i) of rows[r] of value i times element ny + j kn + c of argument kz
                            (Phi' = dF/dy Phi with the nonzero entries of dF/dy in registers)
"""

from __future__ import annotations

import math
import operator
from typing import Any

from llvmlite import ir
from numba import types
from numba.core import cgutils

_F64 = ir.DoubleType()


def _powi(builder: ir.IRBuilder, x: ir.Value, n: int) -> ir.Value:
    """x ** n for an integer n > 0 by binary exponentiation (numba's int_power does the same)."""
    result = None
    base = x
    while n:
        if n & 1:
            result = base if result is None else builder.fmul(result, base)
        n >>= 1
        if n:
            base = builder.fmul(base, base)
    return result


def _divide(context: Any, builder: ir.IRBuilder, x: ir.Value, y: ir.Value) -> ir.Value:
    """x / y, with numba's error model at y = 0 (ZeroDivisionError under the Python model)."""
    with cgutils.if_zero(builder, y):
        context.error_model.fp_zero_division(builder, ("division by zero",))
    return builder.fdiv(x, y)


def _variational(context: Any, builder: ir.IRBuilder, argtypes: tuple, args: tuple, arrays: list,
                 values: list, operands: tuple) -> None:
    """The ``vareq`` instruction: a loop over the columns of Phi, the rows unrolled."""
    kz, kn, ko, ny, rows = operands
    i64 = ir.IntType(64)
    ncol = context.cast(builder, args[kn], argtypes[kn], types.int64)

    def at(k: int, index: ir.Value) -> ir.Value:
        ary = arrays[k]
        return cgutils.get_item_pointer2(context, builder, data=ary.data, shape=cgutils.unpack_tuple(
            builder, ary.shape, 1), strides=cgutils.unpack_tuple(builder, ary.strides, 1),
            layout=argtypes[k].layout, inds=[index])

    with cgutils.for_range(builder, ncol) as loop:
        c = loop.index
        for r, pairs in enumerate(rows):
            acc = None
            for j, i in pairs:
                zj = builder.load(at(kz, builder.add(builder.add(ir.Constant(i64, ny), builder.mul(
                    ir.Constant(i64, j), ncol)), c)))
                term = builder.fmul(values[i], zj)
                acc = term if acc is None else builder.fadd(acc, term)
            target = at(ko, builder.add(builder.add(ir.Constant(i64, ny), builder.mul(ir.Constant(i64, r), ncol)), c))
            builder.store(ir.Constant(_F64, 0.0) if acc is None else acc, target)


def emit(context: Any, builder: ir.IRBuilder, argtypes: tuple, args: tuple, tape: tuple) -> ir.Value | None:
    """The LLVM instructions of ``tape`` (see the module docstring) on the arrays ``args``."""
    arrays = [context.make_array(t)(context, builder, a) if isinstance(t, types.Array) else None
              for t, a in zip(argtypes, args)]
    f64 = types.float64

    def element(k: int, index: tuple) -> ir.Value:
        t, ary = argtypes[k], arrays[k]
        inds = [ir.Constant(ir.IntType(64), i) for i in index]
        return cgutils.get_item_pointer2(context, builder, data=ary.data, shape=cgutils.unpack_tuple(
            builder, ary.shape, t.ndim), strides=cgutils.unpack_tuple(builder, ary.strides, t.ndim),
            layout=t.layout, inds=inds)

    values: list[ir.Value | None] = []
    result = None
    functions: dict[tuple[str, int], Any] = {}
    for ins in tape:
        op = ins[0]
        v = None
        if op == "a":
            v = builder.load(element(ins[1], ins[2]))
        elif op == "c":
            v = ir.Constant(_F64, float(ins[1]))
        elif op == "+":
            v = values[ins[1]]
            for i in ins[2:]:
                v = builder.fadd(v, values[i])
        elif op == "*":
            v = values[ins[1]]
            for i in ins[2:]:
                v = builder.fmul(v, values[i])
        elif op == "-":
            v = builder.fneg(values[ins[1]])
        elif op == "/":
            v = _divide(context, builder, values[ins[1]], values[ins[2]])
        elif op == "powi":
            v = _powi(builder, values[ins[1]], int(ins[2]))
        elif op == "pow":
            impl = functions.get(("**", 2))
            if impl is None:
                impl = functions[("**", 2)] = context.get_function(operator.pow, f64(f64, f64))
            v = impl(builder, [values[ins[1]], values[ins[2]]])
        elif op == "f":
            key = (ins[1], len(ins) - 2)
            impl = functions.get(key)
            if impl is None:
                impl = functions[key] = context.get_function(getattr(math, ins[1]), f64(*([f64] * key[1])))
            v = impl(builder, [values[i] for i in ins[2:]])
        elif op == "s":
            builder.store(values[ins[3]], element(ins[1], ins[2]))
        elif op == "r":
            result = values[ins[1]]
        elif op == "vareq":
            _variational(context, builder, argtypes, args, arrays, values, ins[1:])
        else:
            raise ValueError(f"unknown tape instruction {ins!r}")
        values.append(v)
    return result


def typed(tape: tuple, returns: bool, *args: Any) -> tuple:
    """The (signature, codegen) pair of a numba intrinsic computing ``tape`` on its arguments
    (arrays; the tape's argument numbers are their positions), returning a float if ``returns``
    (the tape ends with an ``r``).  The generated module defines the intrinsic with its named
    arguments (numba folds arguments by the typing function's signature) and returns this."""
    sig = (types.float64 if returns else types.none)(*args)

    def codegen(context: Any, builder: ir.IRBuilder, signature: Any, llargs: tuple) -> ir.Value:
        v = emit(context, builder, signature.args, llargs, tape)
        return v if returns else context.get_dummy_value()

    return sig, codegen
