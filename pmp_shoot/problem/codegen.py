"""Numeric kernels of a problem, printed as Python source for numba (one module per problem).

`kernel_source` prints everything the compiled integrator and the solvers call, from the
derivation of one `Problem` (`pmp_shoot.problem.derivation`, `pmp_shoot.problem.singular`):

- sizes NX, NY = 2 NX, NU, NE (events), NP (parameters + the regularization's eps, last), NNU;
- the state-costate field F(y, u) = (dH/dlambda, -dH/dx), dF/dy (dense, and a sparse product
  with a variation matrix), dF/du; L (H is lambda . F[:n] - L, in ``point_ptr``); the switching
  functions dH/du;
- the events (switching functions of bang controls, saturation functions of smooth ones), their
  gradients, and ``set_controls`` -- the maximizing control as a function of y and of the
  integrator's branch signs sigma (one per event) and modes (standard, singular, regularized);
- ``control_jacobian``: the part of the closed-loop dF/dy that comes from controls that vary
  with y (smooth interior, singular and regularized controls);
- the singular controls u_i_sing = -A/B with their junction functions and GLC coefficient, and
  the regularized laws with their penalties, for every bang control that has them;
- the terminal conditions (transversality included) and their gradients in y and nu;
- for bang-bang problems, the arc kernels of the arc-duration problem (SSC, sensitivities):
  the field on an arc with sign vector s, in z = (state [, cost state], parameters), with its
  first and second derivatives.

The integrator template (`pmp_shoot.flow._integrator`) reaches all of these as globals of the
same module, which `pmp_shoot.flow.compiled` writes to disk and numba caches.
"""

from __future__ import annotations

import re
from collections.abc import Collection
from typing import Any

import sympy as sp
from sympy.printing.pycode import pycode

from . import kernel_calls, tape
from .derivation import Derivation
from .singular import SingularArc, SingularArcError, analyze, regularized_law

#: control modes of the integrator (one per control)
MODE_STANDARD, MODE_SINGULAR, MODE_REGULARIZED = 0, 1, 2
#: event kinds
EVENT_SWITCH, EVENT_LOWER, EVENT_UPPER, EVENT_ON = 0, 1, 2, 3
#: a singular derivative larger than this (sympy operation count) ends the search for an order
_MAX_OPS = 40000

HEADER_IMPORTS = ("from numba.extending import intrinsic\n"
                  "from pmp_shoot.flow import _tape\n"
                  "from math import (acos, acosh, asin, asinh, atan, atan2, atanh, copysign, cos, cosh, erf, exp, "
                  "expm1, floor, hypot, inf, log, log1p, pi, sin, sinh, sqrt, tan, tanh)  # noqa: F401")


def numeric_symbols(d: Derivation) -> dict[sp.Symbol, sp.Symbol]:
    """Problem symbols -> symbols that print as array elements y[i], u[i], p[i], nu[i]."""
    mapping: dict[sp.Symbol, sp.Symbol] = {}
    for i, s in enumerate(d.y):
        mapping[s] = sp.Symbol(f"y[{i}]", real=True)
    for i, s in enumerate(d.u):
        mapping[s] = sp.Symbol(f"u[{i}]", real=True)
    for i, s in enumerate(d.p):
        mapping[s] = sp.Symbol(f"p[{i}]", real=True)
    mapping[d.eps] = sp.Symbol(f"p[{len(d.p)}]", real=True)
    for i, s in enumerate(d.nu):
        mapping[s] = sp.Symbol(f"nu[{i}]", real=True)
    return mapping


def _code(e: sp.Expr) -> str:
    if e == sp.oo:
        return "inf"
    if e == -sp.oo:
        return "-inf"
    return pycode(e, fully_qualified_modules=False)


def body(assignments: list[tuple[str, sp.Expr]], mapping: dict, indent: str = "    ") -> str:
    """Python statements ``target = expr`` with common subexpressions shared."""
    exprs = [sp.sympify(e).xreplace(mapping) for _, e in assignments]
    if not exprs:
        return indent + "pass\n"
    subs, reduced = sp.cse(exprs, symbols=sp.numbered_symbols("_c"))
    lines = [f"{indent}{s} = {_code(e)}" for s, e in subs]
    lines += [f"{indent}{target} = {_code(e)}" for (target, _), e in zip(assignments, reduced)]
    return "\n".join(lines) + "\n"


def straight_line(name: str, args: str, assignments: list[tuple[str, sp.Expr]], mapping: dict,
                  returns: str | None = None) -> tuple[str, str]:
    """(module-level prelude, function body) computing ``assignments`` in the function ``name``
    of arguments ``args``: a large formula as a tape (`pmp_shoot.problem.tape`: compiled past
    numba's front end, `pmp_shoot.flow._tape`), a small one or one the tape cannot express as
    Python statements.  With ``returns`` the body ends by returning that target."""
    names = [a.strip() for a in args.split(",")]
    code = tape.tape([(tg, sp.sympify(e).xreplace(mapping)) for tg, e in assignments], names, returns)
    if code is None:
        text = body(assignments, mapping) if assignments else ""
        return "", text + (f"    return {returns}\n" if returns else "")
    call = f"_tape_{name}({args})"
    return tape_prelude(name, args, code, returns is not None), f"    return {call}\n" if returns else f"    {call}\n"


def tape_prelude(name: str, args: str, code: tuple, returns: bool) -> str:
    """The module-level tape ``_TAPE_<name>`` and its intrinsic ``_tape_<name>(args)``."""
    return (f"_TAPE_{name} = {code!r}\n\n\n@intrinsic\ndef _tape_{name}(typingctx, {args}):\n"
            f"    return _tape.typed(_TAPE_{name}, {returns}, {args})\n\n\n")


def function(name: str, args: str, assignments: list[tuple[str, sp.Expr]], mapping: dict,
             doc: str, returns: str | None = None, zero: str | None = None) -> str:
    """An njit-compiled function computing ``assignments`` (``zero``: an array zeroed first)."""
    text = f"@njit(cache=True)\ndef {name}({args}):\n    \"\"\"{doc}\"\"\"\n"
    if zero:
        text += f"    {zero}[:] = 0.0\n"
        assignments = [(t, e) for t, e in assignments if sp.sympify(e) != 0]
        if not assignments and not returns:
            return text + "\n\n"
    elif not assignments and not returns:
        return text + "    pass\n\n\n"
    prelude, code = straight_line(name, args, assignments, mapping, returns)
    if prelude:         # a tape: inlined into its callers (numba compiles no function of its own for it)
        text = text.replace("@njit(cache=True)\n", '@njit(cache=True, inline="always")\n', 1)
    return prelude + text + code + "\n\n"


def _dispatch(name: str, args: str, cases: dict[int, str], default: str, doc: str) -> str:
    """``name(i, args)`` calling ``name_<i>(args)`` for the indices in ``cases``."""
    text = f"@njit(cache=True)\ndef {name}(i, {args}):\n    \"\"\"{doc}\"\"\"\n"
    for i, call in cases.items():
        text += f"    if i == {i}:\n        return {call}\n"
    return text + f"    return {default}\n\n\n"


def singular_arcs(d: Derivation, only: Collection[int] | None = None) -> dict[int, SingularArc]:
    """The singular arcs of the bang controls (of those in ``only``) that have one of order <= 4
    (others omitted)."""
    out = {}
    for law in d.laws:
        if law.kind != "bang" or (only is not None and law.index not in only):
            continue
        try:
            arc = analyze(d, law.index)
        except SingularArcError:
            continue
        if sp.count_ops(arc.A) + sp.count_ops(arc.B) > _MAX_OPS:
            continue
        out[law.index] = arc
    return out


def kernel_source(d: Derivation, special: Collection[int] = ()) -> str:
    """Python source of the problem's numba kernels (see the module docstring).

    Without ``special``, the kernels of the standard control laws only: no singular-arc analysis
    (the derivatives of the switching functions up to order 8 and the formulas they give are
    most of a large problem's derivation); with ``special`` (control indices) also the singular
    controls of those controls, their junction functions and GLC, and the branch kernels in
    which those controls may be singular or regularized (the others keep their standard law)."""
    special = tuple(sorted(int(i) for i in special))
    pr = d.problem
    mp = numeric_symbols(d)
    n, m = pr.n, pr.m
    ny = 2 * n
    ne = len(d.events)
    y = d.y
    F = sp.Matrix(d.field)
    J = F.jacobian(sp.Matrix(y))
    B = F.jacobian(sp.Matrix(d.u))
    ev = sp.Matrix([e.function for e in d.events]) if ne else sp.zeros(0, 1)
    G = ev.jacobian(sp.Matrix(y)) if ne else sp.zeros(0, ny)
    deps = sorted({i for i, yi in enumerate(y) if any(e.function.has(yi) for e in d.events)})
    kind_code = {"switch": EVENT_SWITCH, "lower": EVENT_LOWER, "upper": EVENT_UPPER, "on": EVENT_ON}
    cevents = [[-1, -1] for _ in range(m)]
    for k, e in enumerate(d.events):
        slot = 1 if e.kind == "upper" else 0
        cevents[e.control][slot] = k
    arcs = singular_arcs(d, special) if special else {}
    orders = [arcs[i].order if i in arcs else 0 for i in range(m)]
    nnu = len(d.nu)
    parts = [
        f"NX = {n}\nNY = {ny}\nNU = {m}\nNE = {ne}\nNP = {len(d.p) + 1}\nNNU = {nnu}\n"
        f"EVENT_CONTROL = np.array({[e.control for e in d.events] or [0]}, dtype=np.int64)\n"
        f"EVENT_KIND = np.array({[kind_code[e.kind] for e in d.events] or [0]}, dtype=np.int64)\n"
        f"CONTROL_KIND = np.array({[0 if law.kind == 'bang' else 1 for law in d.laws]}, dtype=np.int64)\n"
        f"CONTROL_EVENTS = np.array({cevents}, dtype=np.int64)\n"
        + (f"SINGULAR_ORDER = np.array({orders}, dtype=np.int64)\n" if special else "") +
        f"EVENT_DEPS = np.array({deps or [0]}, dtype=np.int64)  # y entries the events read\n"
        f"LAW_KINDS = {tuple(law.kind for law in d.laws)!r}\n"
        f"EVENT_KINDS = {tuple(e.kind for e in d.events)!r}\n"
        f"TERMINAL_KINDS = {tuple(c.kind for c in d.terminal)!r}\n"
        f"TERMINAL_LABELS = {tuple(c.label for c in d.terminal)!r}  # fixed values: filled by the flow\n"
        f"TERMINAL_INDEX = {tuple(c.index for c in d.terminal)!r}\n"
        f"SMOOTH_CONTROLS = {tuple(law.index for law in d.laws if law.kind == 'smooth')!r}\n"
        f"CONTROL_BRANCHES = {_branch_table(d)!r}\n"
        f"LEGENDRE_CONTROLS = {tuple(law.index for law in d.laws if law.legendre_hessian is not None)!r}\n\n\n"]
    parts.append(function("field", "y, u, p, out", [(f"out[{i}]", F[i]) for i in range(ny)], mp,
                          "State-costate field F(y, u) = (dH/dlambda, -dH/dx)."))
    parts.append(function("field_jac", "y, u, p, out",
                          [(f"out[{i}, {j}]", J[i, j]) for i in range(ny) for j in range(ny)], mp,
                          "dF/dy at fixed u."))
    parts.append(_field_jac_apply(J, mp))
    parts.append(function("field_du", "y, u, p, out",
                          [(f"out[{i}, {j}]", B[i, j]) for i in range(ny) for j in range(m)], mp,
                          "dF/du."))
    parts.append(function("lagrangian", "y, u, p", [("v", pr.lagrange)], mp,
                          "The Lagrange integrand L(x, u).", returns="v"))
    parts.append(function("mayer", "y, p", [("v", pr.mayer)], mp, "The Mayer term g(x).", returns="v"))
    parts.append(function("switching", "y, u, p, out",
                          [(f"out[{j}]", d.laws[j].switching) for j in range(m)], mp,
                          "dH/du_j (the switching function of a bang control)."))
    parts.append(function("events", "y, p, out", [(f"out[{k}]", ev[k]) for k in range(ne)], mp,
                          "The event functions (their signs select the control branches)."))
    parts.append(function("events_grad", "y, p, out",
                          [(f"out[{k}, {j}]", G[k, j]) for k in range(ne) for j in range(ny)], mp,
                          "Gradients of the event functions.", zero="out"))
    parts.append(function("control_bounds", "p, lo, hi",
                          [(f"lo[{j}]", d.laws[j].lower) for j in range(m)]
                          + [(f"hi[{j}]", d.laws[j].upper) for j in range(m)], mp,
                          "Control bounds (-inf/inf where unbounded)."))
    hess = getattr(d, "_smooth_hessian", None)
    parts.append(function("smooth_hessian", "p, out",
                          [] if hess is None else [(f"out[{r}, {c}]", hess[r, c]) for r in range(hess.rows)
                                                   for c in range(hess.cols)], mp,
                          "d2H/du2 in the smooth controls (independent of y; must be negative definite)."))
    leg = [law.legendre_hessian for law in d.laws if law.legendre_hessian is not None]
    parts.append(function("legendre_hessian", "y, p, out", [(f"out[{r}]", e) for r, e in enumerate(leg)], mp,
                          "d2H/du_j2 of the smooth controls whose concavity depends on y (< 0 required)."))
    parts += _control_laws(d, mp, arcs, special)
    if special:
        parts += _singular(d, mp, arcs)
    parts += _terminal(d, mp)
    if all(law.kind == "bang" for law in d.laws):
        parts.append(arc_kernel_source(d))
    return _inlined("".join(parts))


def _field_jac_apply(J: sp.Matrix, mp: dict) -> str:
    """``field_jac_apply``: the variational right-hand side dF/dy Phi with the nonzero entries of
    dF/dy computed once per call (a tape with its column loop, else Python)."""
    ny = J.rows
    nonzero = [(i, j) for i in range(ny) for j in range(ny) if J[i, j] != 0]
    assignments = [(f"j_{i}_{j}", J[i, j]) for i, j in nonzero]
    rows = [[(j, f"j_{i}_{j}") for (r, j) in nonzero if r == i] for i in range(ny)]
    args = "y, u, p, z, ncol, out"
    text = (f"@njit(cache=True)\ndef field_jac_apply({args}):\n"
            "    \"\"\"Variational right-hand side dF/dy . Phi into out[NY:] (fixed u, sparse).\"\"\"\n")
    code = tape.tape([(tg, sp.sympify(e).xreplace(mp)) for tg, e in assignments], [a.strip() for a in args.split(",")],
                     variational=("z", "ncol", "out", ny, rows))
    if code is not None:
        return tape_prelude("field_jac_apply", args, code, False) + text + f"    _tape_field_jac_apply({args})\n\n\n"
    text += body(assignments, mp)
    text += "    for c in range(ncol):\n"
    for i in range(ny):
        terms = [f"j_{i}_{j} * z[{ny} + {j} * ncol + c]" for j, _ in rows[i]]
        text += f"        out[{ny} + {i} * ncol + c] = {' + '.join(terms) if terms else '0.0'}\n"
    return text + "\n\n"


#: the kernels inlined (numba IR) into the pointer wrappers the integrator calls: one call per
#: right-hand side, and the wrappers' array views need no reference counts
_INLINED = ("field", "set_controls", "set_controls_special",
            "aug_field", "aug_field_special", "field_jac_apply", "controls_vary", "controls_vary_special", "events",
            "events_grad", "control_bounds", "lagrangian", "switching", "penalty", "arc_field",
            "arc_field_z", "arc_field_zz", "field_jac", "field_du", "control_jacobian", r"control_\d+_\d+",
            r"control_grad_\d+_\d+", "control_jacobian_special", "add_outer", "add_outer_special",
            r"regularized_control_\d+", r"regularized_control_grad_\d+", r"penalty_\d+", r"singular_control_\d+",
            r"singular_control_grad_\d+")


def _inlined(source: str) -> str:
    pattern = re.compile(r"^@njit\(cache=True\)\ndef (" + "|".join(_INLINED) + r")\(", re.M)
    return pattern.sub(lambda m: f'@njit(cache=True, inline="always")\ndef {m.group(1)}(', source)


def branch_plan(d: Derivation) -> list[list[tuple[tuple[tuple[int, int], ...], Any, str, bool]]]:
    """Per control, its law's branches as (conditions, value, arc kind, varies): conditions are
    (event index, sign) pairs that must all hold (sign * sigma_k > 0), ``value`` is "lower",
    "upper", a number or an expression in (y, p), ``varies`` whether the value depends on y."""
    plan = []
    for law in d.laws:
        rows = []
        for br in law.branches():
            conds = tuple((d.events.index(e), int(sg)) for e, sg in br.when)
            value = br.value
            if not isinstance(value, str):
                value = sp.sympify(value)
                if value.is_number:
                    value = float(value)
            rows.append((conds, value, br.arc, not law.is_constant(br.value)))
        plan.append(rows)
    return plan


def _branch_table(d: Derivation) -> tuple:
    """`branch_plan` as plain data for the flow: per control, (conditions, value, arc kind,
    varies) with value "lower", "upper", a number, or None where it is a feedback."""
    return tuple(tuple((conds, value if isinstance(value, (str, float)) else None, arc, varies)
                       for conds, value, arc, varies in rows) for rows in branch_plan(d))


def _cond(conds: tuple[tuple[int, int], ...], sigma: str) -> str:
    """The test that every (event, sign) pair holds, on scalars ``s_k`` or on ``sigma[k]``."""
    def one(k: int, sg: int) -> str:
        v = f"s_{k}" if sigma == "s" else f"sigma[{k}]"
        return f"{v} > 0" if sg > 0 else f"{v} < 0"
    return " and ".join(one(k, sg) for k, sg in conds)


def _negated(conds: tuple[tuple[int, int], ...], sigma: str) -> str:
    if len(conds) == 1:
        return _cond(((conds[0][0], -conds[0][1]),), sigma)
    return f"not ({_cond(conds, sigma)})"


def _active(rows: list, b: int, sigma: str) -> list[str]:
    """The tests under which branch ``b`` is the one taken (its own, and every earlier one failing)."""
    out = [_negated(rows[e][0], sigma) for e in range(b) if rows[e][0]]
    if rows[b][0]:
        out.append(_cond(rows[b][0], sigma))
    return out


def _value_code(i: int, b: int, value: Any, scalars: bool) -> str:
    if value == "upper":
        return f"hi_{i}" if scalars else f"hi[{i}]"
    if value == "lower":
        return f"lo_{i}" if scalars else f"lo[{i}]"
    if isinstance(value, float):
        return repr(value)
    return f"control_{i}_{b}(y, p)"


def _control_laws(d: Derivation, mp: dict, arcs: dict[int, SingularArc], special: tuple[int, ...]) -> list[str]:
    """The laws' branch values with their gradients, set_controls, control_jacobian, the
    regularized laws and the maximum-condition residuals."""
    y = d.y
    out: list[str] = []
    plan = branch_plan(d)
    # the regularized laws of the special controls only (the standard module has no regularized mode)
    reg = {law.index: regularized_law(d, law.index) for law in d.laws if law.kind == "bang" and law.index in special}
    for i, rows in enumerate(plan):
        for b, (_, value, arc, varies) in enumerate(rows):
            if isinstance(value, (str, float)):
                continue
            out.append(function(f"control_{i}_{b}", "y, p", [("v", value)], mp,
                                f"{d.u[i]} on its {arc} branch ({d.laws[i].kind} law).", returns="v"))
            if varies:
                out.append(function(f"control_grad_{i}_{b}", "y, p, out",
                                    [(f"out[{j}]", sp.diff(value, y[j])) for j in range(len(y))], mp,
                                    f"Gradient of {d.u[i]} on its {arc} branch.", zero="out"))
    for i, (law, psi) in reg.items():
        out.append(function(f"regularized_control_{i}", "y, p", [("v", law)], mp,
                            f"Regularized law of {d.u[i]} (eps = p[NP - 1]).", returns="v"))
        out.append(function(f"regularized_control_grad_{i}", "y, p, out",
                            [(f"out[{j}]", sp.diff(law, y[j])) for j in range(len(y))], mp,
                            f"Gradient of the regularized law of {d.u[i]}.", zero="out"))
        out.append(function(f"penalty_{i}", "u, p", [("v", psi)], mp,
                            f"Regularization penalty psi({d.u[i]}).", returns="v"))
    out.append(_dispatch("penalty", "u, p", {i: f"penalty_{i}(u, p)" for i in reg}, "0.0",
                         "psi(u_i) of a regularized control (0 for others)."))
    out.append(function("maximum_violation", "y, u, p, out",
                        [(f"out[{j}]", law.violation(d.u[j])) for j, law in enumerate(d.laws)], mp,
                        "Per control: <= 0 where u maximizes H under its law (> 0: the violation)."))
    out.append("@njit(cache=True)\ndef maximum_violation_grid(Y, U, p, OUT):\n"
               "    \"\"\"`maximum_violation` at every row of Y, U.\"\"\"\n"
               "    for r in range(Y.shape[0]):\n        maximum_violation(Y[r], U[r], p, OUT[r])\n\n\n")
    out += _branch_functions(d, plan, reg, arcs, special=False)
    varies = any(v for rows in plan for (_, _, _, v) in rows)
    standard = kernel_calls.FIELD_CALLS.format(sfx="") if varies else kernel_calls.FIELD_CALLS_CONSTANT
    out += [standard, kernel_calls.POINTER_WRAPPERS, kernel_calls.POINT.format(sfx="", penalty="", doc="")]
    if special:
        out += _branch_functions(d, plan, reg, arcs, special=True)
        out += [kernel_calls.FIELD_CALLS.format(sfx="_special"), kernel_calls.SPECIAL_POINTER_WRAPPER,
                kernel_calls.POINT.format(sfx="_special", penalty=kernel_calls.POINT_PENALTY,
                                          doc=kernel_calls.POINT_PENALTY_DOC)]
    return out


def _branch_functions(d: Derivation, plan: list, reg: dict, arcs: dict[int, SingularArc], special: bool
                      ) -> list[str]:
    """``set_controls``, ``controls_vary``, ``control_jacobian`` -- with ``special`` the variants
    (suffix ``_special``) that also know the singular and regularized modes.  The integrator is
    instantiated once with each (`pmp_shoot.flow.compiled`), so that a process that only needs
    the standard laws never compiles the large singular ones."""
    sfx = "_special" if special else ""
    reg = reg if special else {}
    arcs = arcs if special else {}
    out: list[str] = []
    out.append(_special_set_controls(d, plan, reg, arcs) if special else _standard_set_controls(d, plan))
    # control_jacobian: J += dF/du_i (x) grad u_i for the controls that vary with y
    text = (f"@njit(cache=True)\ndef control_jacobian{sfx}(y, u, p, sigma, mode, J, Bu, du):\n"
            "    \"\"\"Add to J (dF/dy at fixed u) the terms of the controls that vary with y; False if none.\"\"\"\n"
            "    active = False\n")
    vary_conds = []
    for i, rows in enumerate(plan):
        branches = []
        for b, (_, _, _, varies) in enumerate(rows):
            if varies:
                cond = " and ".join([f"mode[{i}] == {MODE_STANDARD}"] + _active(rows, b, "sigma"))
                branches.append((cond, f"control_grad_{i}_{b}(y, p, du)"))
                vary_conds.append(f"({cond})" if " and " in cond else cond)
        if i in reg:
            branches.append((f"mode[{i}] == {MODE_REGULARIZED}", f"regularized_control_grad_{i}(y, p, du)"))
        if i in arcs:
            branches.append((f"mode[{i}] == {MODE_SINGULAR}", f"singular_control_grad_{i}(y, u, p, du)"))
        if i in reg or i in arcs:
            vary_conds.append(f"mode[{i}] != {MODE_STANDARD}")
        for cond, call in branches:
            text += (f"    if {cond}:\n        if not active:\n            field_du(y, u, p, Bu)\n"
                     f"            active = True\n        {call}\n        add_outer{sfx}(J, Bu, {i}, du)\n")
    out.append(f"@njit(cache=True)\ndef add_outer{sfx}(J, Bu, i, du):\n"
               "    \"\"\"J += dF/du_i (x) du (the closed-loop term of a control that varies with y; one\n"
               "    function for every branch: compiled once).\"\"\"\n"
               "    for r in range(NY):\n        b = Bu[r, i]\n        if b != 0.0:\n"
               "            for c in range(NY):\n                J[r, c] += b * du[c]\n\n\n")
    out.append(text + "    return active\n\n\n")
    text = (f"@njit(cache=True)\ndef controls_vary{sfx}(sigma, mode):\n"
            "    \"\"\"True if some control varies with y on the current branch (not bang, not saturated).\"\"\"\n")
    text += f"    return {' or '.join(vary_conds) if vary_conds else 'False'}\n\n\n"
    out.append(text)
    return out


def _select(i: int, rows: list, scalars: bool, indent: str) -> list[str]:
    """Lines choosing u_i among its branches (the first whose conditions hold)."""
    target = f"u_{i}" if scalars else f"u[{i}]"
    sig = "s" if scalars else "sigma"
    if len(rows) == 1:
        return [f"{indent}{target} = {_value_code(i, 0, rows[0][1], scalars)}"]
    if len(rows) == 2 and len(rows[0][0]) == 1 and all(isinstance(r[1], (str, float)) for r in rows):
        a, b = (_value_code(i, k, rows[k][1], scalars) for k in range(2))
        return [f"{indent}{target} = {a} if {_cond(rows[0][0], sig)} else {b}"]
    lines = []
    for b, (conds, value, _, _) in enumerate(rows):
        code = _value_code(i, b, value, scalars)
        if b == len(rows) - 1:
            lines += [f"{indent}else:", f"{indent}    {target} = {code}"] if b else [f"{indent}{target} = {code}"]
        else:
            lines += [f"{indent}{'if' if b == 0 else 'elif'} {_cond(conds, sig)}:", f"{indent}    {target} = {code}"]
    return lines


def _special_set_controls(d: Derivation, plan: list, reg: dict, arcs: dict[int, SingularArc]) -> str:
    """``set_controls_special``: the standard laws where a control's mode is standard, then the
    regularized laws, then the singular ones (which read the other controls from u)."""
    text = ("@njit(cache=True)\ndef set_controls_special(y, p, sigma, mode, lo, hi, u):\n"
            "    \"\"\"The maximizing controls at y for branch signs sigma and modes mode.\"\"\"\n")
    for i, rows in enumerate(plan):
        text += f"    if mode[{i}] == {MODE_STANDARD}:\n"
        text += "".join(line + "\n" for line in _select(i, rows, False, "        "))
        if i in reg:
            text += f"    elif mode[{i}] == {MODE_REGULARIZED}:\n        u[{i}] = regularized_control_{i}(y, p)\n"
    for i in arcs:
        text += f"    if mode[{i}] == {MODE_SINGULAR}:\n        u[{i}] = singular_control_{i}(y, u, p)\n"
    return text + "\n\n"


def _standard_set_controls(d: Derivation, plan: list) -> str:
    """``set_controls`` of the standard instance: every control by its standard law (the flow
    calls this instance only when all modes are standard, so ``mode`` is not read).

    The body is straight-line on scalars: the arrays are read once at the top, the branches
    select between scalars, and ``u`` is written once per control at the end.  This is not
    cosmetic: the function is inlined into every RK stage, and numba's reference-count pruning
    cannot remove the NRT incref/decref pairs of arrays read or written inside branches (one
    ``if mode[i] == 0: u[i] = hi[i] if sigma[k] > 0 else lo[i]`` per control left six atomic
    refcount operations per call, ~25 % of the vehicle's integration time).  Only a branch value
    that depends on y (a smooth control's interior law, which may be undefined where the
    control saturates) is evaluated inside its branch."""
    text = ("@njit(cache=True)\ndef set_controls(y, p, sigma, mode, lo, hi, u):\n"
            "    \"\"\"The maximizing controls at y for branch signs sigma (all modes standard).\"\"\"\n")
    reads: list[str] = []
    laws: list[str] = []
    for i, rows in enumerate(plan):
        # reads in the order of first use (the bound of a branch, then its event's sign)
        seen: set[str] = set()
        for conds, v, _, _ in rows:
            names = []
            if v == "lower":
                names.append(f"lo_{i} = lo[{i}]")
            elif v == "upper":
                names.append(f"hi_{i} = hi[{i}]")
            names += [f"s_{k} = sigma[{k}]" for k, _ in conds]
            for nm in names:
                if nm not in seen:
                    seen.add(nm)
                    reads.append(nm)
        laws += [line[4:] for line in _select(i, rows, True, "    ")]
    stores = [f"u[{i}] = u_{i}" for i in range(len(plan))]
    body_lines = reads + laws + stores
    text += "".join(f"    {line}\n" for line in body_lines) if body_lines else "    pass\n"
    return text + "\n\n"


def _singular(d: Derivation, mp: dict, arcs: dict[int, SingularArc]) -> list[str]:
    """Singular controls, their gradients, junction functions, (A, B) and GLC per control."""
    y = d.y
    ny = len(y)
    out: list[str] = []
    for i, arc in arcs.items():
        law = arc.control_law
        jc = arc.junction_conditions
        q = arc.order
        out.append(function(f"singular_control_{i}", "y, u, p", [("v", law)], mp,
                            f"u_{i}_sing = -A/B (order {q}); the other controls read from u.", returns="v"))
        out.append(function(f"singular_control_grad_{i}", "y, u, p, out",
                            [(f"out[{j}]", sp.diff(law, y[j])) for j in range(ny)], mp,
                            f"d u_{i}_sing / dy at fixed other controls.", zero="out"))
        out.append(function(f"singular_junction_{i}", "y, u, p, out",
                            [(f"out[{k}]", e) for k, e in enumerate(jc)], mp,
                            f"Junction functions phi_{i}^(k), k = 0..{2 * q - 1}."))
        out.append(function(f"singular_junction_grad_{i}", "y, u, p, out",
                            [(f"out[{k}, {j}]", sp.diff(e, y[j])) for k, e in enumerate(jc) for j in range(ny)],
                            mp, "Gradients of the junction functions.", zero="out"))
        out.append(function(f"singular_ab_{i}", "y, u, p, out", [("out[0]", arc.A), ("out[1]", arc.B)], mp,
                            f"phi_{i}^({2 * q}) = A + B u_{i}: (A, B)."))
        out.append(function(f"singular_glc_{i}", "y, u, p", [("v", arc.legendre_clebsch)], mp,
                            "Generalized Legendre-Clebsch coefficient (-1)^q B (<= 0 required).",
                            returns="v"))
    return out


def _terminal(d: Derivation, mp: dict) -> list[str]:
    """terminal(y, nu, p, xf, out, gy, gn): the conditions and their gradients.  A fixed final value is read
    from ``xf`` (the final values at the parameters, `Problem.numeric`): run-time data, so that
    editing it does not change the kernels."""
    y, nu = d.y, d.nu
    xf = [sp.Symbol(f"xf[{c.index}]", real=True) for c in d.terminal]
    rows = [y[c.index] - xf[k] if c.kind == "fixed" else c.expr for k, c in enumerate(d.terminal)]
    assignments = [(f"out[{k}]", e) for k, e in enumerate(rows)]
    assignments += [(f"gy[{k}, {j}]", sp.diff(e, y[j])) for k, e in enumerate(rows) for j in range(len(y))]
    assignments += [(f"gn[{k}, {j}]", sp.diff(e, nu[j])) for k, e in enumerate(rows) for j in range(len(nu))]
    text = ("@njit(cache=True)\ndef terminal(y, nu, p, xf, out, gy, gn):\n"
            "    \"\"\"Terminal conditions at t_f (fixed values, transversality, manifold) into out, their\n"
            "    gradients in y and nu into gy and gn (one kernel: one compile).\"\"\"\n"
            "    gy[:] = 0.0\n    gn[:] = 0.0\n")
    prelude, code = straight_line("terminal", "y, nu, p, xf, out, gy, gn",
                                  [(tg, e) for tg, e in assignments if not (tg[0] == "g" and sp.sympify(e) == 0)], mp)
    return [prelude + text + (code or "    pass\n") + "\n\n"]


def arc_kernel_source(d: Derivation) -> str:
    """``arc_field``, ``arc_field_z``, ``arc_field_zz`` of a bang-bang problem.

    On an arc with sign vector s the controls are u_j = (1 + s_j)/2 upper_j + (1 - s_j)/2 lower_j
    (exactly a bound for s_j = +-1, and differentiable in the parameters).  The arc state is
    w = x, with one more component, the running cost c' = L(x, u), when L is not a constant;
    derivatives are taken with respect to z = (w, p) (all parameters; the sweep selects those
    it needs).  NA is the arc state's size and ARC_COST says whether the cost state is there.
    """
    pr = d.problem
    x = list(d.x)
    params = list(d.p)
    s = [sp.Symbol(f"s[{i}]", real=True) for i in range(pr.m)]
    cost_state = not pr.lagrange.is_number
    c = sp.Symbol("_arc_cost", real=True)
    w = x + ([c] if cost_state else [])
    mapping = {wi: sp.Symbol(f"y[{i}]", real=True) for i, wi in enumerate(w)}
    mapping.update({pi: sp.Symbol(f"p[{i}]", real=True) for i, pi in enumerate(params)})
    u = {law.index: (1 + s[law.index]) / 2 * law.upper + (1 - s[law.index]) / 2 * law.lower for law in d.laws}
    sub = {d.u[j]: u[j] for j in range(pr.m)}
    F = [sp.sympify(e).xreplace(sub) for e in pr.dynamics]
    if cost_state:
        F.append(pr.lagrange.xreplace(sub))
    zvars = w + params
    Fz = [[sp.diff(Fa, v) for v in zvars] for Fa in F]
    hess = [(f"out[{a}, {b}, {cc}]", sp.diff(Fz[a][b], zvars[cc]))
            for a in range(len(F)) for b in range(len(zvars)) if Fz[a][b] != 0 for cc in range(len(zvars))]

    def fn(name: str, doc: str, assignments: list, zero: bool) -> str:
        text = f"@njit(cache=True)\ndef {name}(y, s, p, out):\n    \"\"\"{doc}\"\"\"\n"
        if zero:
            text += "    out[:] = 0.0\n"
            assignments = [(t, e) for t, e in assignments if sp.sympify(e) != 0]
        prelude = ""
        if assignments:
            prelude, code = straight_line(name, "y, s, p, out", assignments, mapping)
            text += code
        elif not zero:
            text += "    pass\n"
        return prelude + text + "\n\n"

    head = f"NA = {len(w)}\nNPA = {len(params)}\nARC_COST = {bool(cost_state)}\n\n\n"
    wrappers = "".join(
        f"@njit(cache=True)\ndef {name}_ptr(y, s, p, out):\n"
        f"    {name}(carray(y, NA), carray(s, {pr.m}), carray(p, NPA), carray(out, {shape}))\n\n\n"
        for name, shape in (("arc_field", "NA"), ("arc_field_z", "(NA, NA + NPA)"),
                            ("arc_field_zz", "(NA, NA + NPA, NA + NPA)")))
    return (head + fn("arc_field", "The field on an arc with control signs s (cost state last).",
                      [(f"out[{a}]", F[a]) for a in range(len(F))], False)
            + fn("arc_field_z", "dF/dz, z = (w, p): NA x (NA + NPA).",
                 [(f"out[{a}, {b}]", Fz[a][b]) for a in range(len(F)) for b in range(len(zvars))], True)
            + fn("arc_field_zz", "d2F/dz2, z = (w, p).", hess, True) + wrappers)
