"""Straight-line kernels compiled from tapes (pmp_shoot.problem.tape -> pmp_shoot.flow._tape) compute
what the formulas say: checked against sympy's own evaluation (lambdify on math), with numba's
semantics at a division by zero (ZeroDivisionError), and formulas the tape cannot express are
printed as Python instead."""

from __future__ import annotations

import importlib.util
import math
import sys

import numpy as np
import pytest
import sympy as sp

from pmp_shoot.problem import codegen, tape

Y = sp.symbols("y0:3", real=True)
P = sp.symbols("p0:2", real=True)
MAPPING = {**{s: sp.Symbol(f"y[{i}]", real=True) for i, s in enumerate(Y)},
           **{s: sp.Symbol(f"p[{i}]", real=True) for i, s in enumerate(P)}}
y0, y1, y2 = Y
p0, p1 = P
#: every kind of tape instruction: sums, products, negation, quotients, integer powers of both
#: signs, square roots and their inverses, a general power, the math functions, pi and E
FORMULAS = [
    y0 * y1 - y2 / (1 + y0 ** 2) + 3 * p0,
    -(y0 + y1) ** 3 / (p1 * y2) + sp.Rational(1, 3) * y1 ** -2,
    sp.sqrt(1 + y0 ** 2) - 1 / sp.sqrt(2 + y1 ** 2) + (1 + y2 ** 2) ** sp.Rational(3, 2),
    sp.sin(y0) * sp.cos(y1) + sp.exp(-y2 ** 2) * sp.log(1 + p0 ** 2) + sp.atan2(y1, y0),
    sp.tanh(y2) + sp.Abs(y0 - y1) + sp.pi * y0 - sp.E * p1 + sp.atan(y1) * sp.asinh(y2),
    (y0 * p0 + y1 * p1) ** 4 - 2 * (y0 * p0 + y1 * p1) ** 2 + sp.cosh(p0) / sp.sinh(1 + p1 ** 2),
]


def _module(tmp_path, name: str, source: str):
    path = tmp_path / f"{name}.py"
    path.write_text("import numpy as np\n" + codegen.HEADER_IMPORTS + "\nfrom numba import njit\n\n" + source)
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


@pytest.fixture
def every_kernel_a_tape(monkeypatch):
    monkeypatch.setattr(tape, "MIN_OPS", 0)


def test_tape_kernels_agree_with_sympy(tmp_path, every_kernel_a_tape):
    assignments = [(f"out[{k}]", e) for k, e in enumerate(FORMULAS)]
    source = codegen.function("kern", "y, p, out", assignments, MAPPING, "test kernel")
    assert "_tape.typed" in source and "sin(" not in source.split("def kern")[1]
    scalar = codegen.function("scal", "y, p", [("v", FORMULAS[3] * FORMULAS[0])], MAPPING, "scalar",
                              returns="v")
    mod = _module(tmp_path, "tape_kernels_a", source + scalar)
    reference = sp.lambdify([Y, P], FORMULAS, modules="math")
    rng = np.random.default_rng(7)
    for _ in range(20):
        y = rng.uniform(0.2, 1.5, 3) * rng.choice([-1, 1], 3)
        p = rng.uniform(0.3, 1.2, 2)
        out = np.zeros(len(FORMULAS))
        mod.kern(y, p, out)
        ref = np.array(reference(y, p))
        np.testing.assert_allclose(out, ref, rtol=1e-14, atol=1e-14)
        assert mod.scal(y, p) == pytest.approx(ref[3] * ref[0], rel=1e-14, abs=1e-14)


def test_a_division_by_zero_raises_as_numba_does(tmp_path, every_kernel_a_tape):
    source = codegen.function("quot", "y, p, out", [("out[0]", (y0 + p0) / (y1 - y2)),
                                                    ("out[1]", 1 / (y1 - y2) ** 2)], MAPPING, "quotient")
    mod = _module(tmp_path, "tape_kernels_b", source)
    out = np.zeros(2)
    mod.quot(np.array([1.0, 3.0, 1.0]), np.array([1.0, 0.0]), out)
    assert out[0] == pytest.approx(1.0) and out[1] == pytest.approx(0.25)
    with pytest.raises(ZeroDivisionError):
        mod.quot(np.array([1.0, 2.0, 2.0]), np.array([1.0, 0.0]), out)


def test_two_dimensional_outputs_and_strided_arrays(tmp_path, every_kernel_a_tape):
    assignments = [(f"out[{i}, {j}]", sp.diff(FORMULAS[i], Y[j])) for i in range(3) for j in range(3)]
    mod = _module(tmp_path, "tape_kernels_c",
                  codegen.function("jac", "y, p, out", assignments, MAPPING, "Jacobian"))
    y = np.array([0.3, -0.7, 1.1])
    p = np.array([0.5, 0.9])
    out = np.zeros((3, 3))
    mod.jac(y, p, out)
    jac = sp.Matrix(FORMULAS[:3]).jacobian(sp.Matrix(Y)).tolist()
    ref = sp.lambdify([Y, P], jac, modules="math")(y, p)
    np.testing.assert_allclose(out, np.asarray(ref, dtype=float), rtol=1e-13, atol=1e-13)
    wide = np.zeros((3, 6))                     # a strided view (every other column) is written through
    mod.jac(y, p, wide[:, ::2])
    np.testing.assert_array_equal(wide[:, ::2], out)
    assert not wide[:, 1::2].any()


def test_what_the_tape_cannot_express_stays_python(every_kernel_a_tape):
    assert tape.tape([("out[0]", sp.Piecewise((y0, y0 > 0), (0, True)).xreplace(MAPPING))], ["y", "out"]) is None
    assert tape.tape([("out[0]", sp.sign(y0).xreplace(MAPPING))], ["y", "out"]) is None
    assert tape.tape([("out[0]", sp.oo * y0)], ["y", "out"]) is None
    source = codegen.function("pw", "y, p, out", [("out[0]", sp.Max(y0, y1))], MAPPING, "max")
    assert "_tape" not in source and "max(" in source.lower()


def test_small_kernels_stay_python():
    assert tape.tape([("out[0]", (y0 + y1).xreplace(MAPPING))], ["y", "out"]) is None
    assert math.isfinite(tape.MIN_OPS) and tape.MIN_OPS > 0


def test_the_singular_analysis_zero_test_is_sound():
    """A coefficient is called nonzero without sympy's simplify only when a random point shows a
    value far from 0 (`pmp_shoot.problem.singular._simplified`); a trigonometric identity that
    vanishes is still found to be 0 (by simplify), and what is not 0 stays its expansion."""
    from pmp_shoot.problem import singular

    a, b = sp.symbols("a b", real=True)
    identity = sp.sin(a + b) ** 2 + sp.cos(a + b) ** 2 - 1
    assert not singular._clearly_nonzero(sp.expand(identity))
    assert singular._simplified(identity) == 0
    assert singular._simplified(sp.sin(a) * sp.cos(b) - sp.cos(a) * sp.sin(b) - sp.sin(a - b)) == 0
    nonzero = a * b + sp.cos(a) ** 2
    assert singular._clearly_nonzero(nonzero) and singular._simplified(nonzero) == sp.expand(nonzero)
    assert singular._simplified(sp.Integer(0)) == 0
