"""The kernels the compiled integrator calls, as source templates (`pmp_shoot.problem.codegen`
appends them to a problem's generated kernels).

The integrator (`pmp_shoot.flow._integrator`) reaches a problem through the descriptor of
`pmp_shoot.flow._kernels`: the native addresses of ``aug_field_ptr`` (the controls, the field and
the variational equations in one call), ``events_ptr``, ``events_grad_ptr``, ``control_bounds_ptr``
and ``point_ptr``, each taking data pointers and viewing them as arrays of the problem's sizes
(views without reference counts), with the generated kernels they call inlined into them; the
``_special`` variants carry the singular and regularized modes.
"""

#: the integrator's right-hand side, in the kernel module so that the control law, the field and
#: the variational equations are one call from the integrator (compiled together, inlined)
FIELD_CALLS = '''@njit(cache=True)
def aug_field{sfx}(z, p, sigma, mode, lo, hi, ncol, u, J, Bu, du, out):
    """Right-hand side of the augmented system z = (y, Phi), Phi row-major NY x ncol: the
    controls, the field, and Phi' = (dF/dy + dF/du du/dy) Phi (sparse when no control varies)."""
    set_controls{sfx}(z, p, sigma, mode, lo, hi, u)
    field(z, u, p, out)
    if ncol == 0:
        return
    if not controls_vary{sfx}(sigma, mode):
        field_jac_apply(z, u, p, z, ncol, out)
        return
    field_jac(z, u, p, J)
    control_jacobian{sfx}(z, u, p, sigma, mode, J, Bu, du)
    for r in range(NY):
        for c in range(ncol):
            out[NY + r * ncol + c] = 0.0
        for k in range(NY):
            jrk = J[r, k]
            if jrk != 0.0:
                base = NY + k * ncol
                for c in range(ncol):
                    out[NY + r * ncol + c] += jrk * z[base + c]


'''

SPECIAL_POINTER_WRAPPER = '''@njit(cache=True)
def aug_field_ptr_special(z, p, sigma, mode, lo, hi, ncol, u, J, Bu, du, out):
    nz = NY * (1 + ncol)
    aug_field_special(carray(z, nz), carray(p, NP), carray(sigma, NE), carray(mode, NU), carray(lo, NU),
                      carray(hi, NU), ncol, carray(u, NU), carray(J, (NY, NY)), carray(Bu, (NY, NU)), carray(du, NY),
                      carray(out, nz))


'''

#: the rest of what the integrator's ``eval_point`` needs, in one kernel (``{sfx}`` and ``{penalty}``:
#: the special instance adds the regularization penalty of the regularized controls)
POINT = '''@njit(cache=True)
def point_ptr{sfx}(y, p, mode, u, f, ev, sw, hl):
    """At y, with the controls u and the field f already set (the integrator's ``aug_field``): the
    events ev, the switching functions sw, and (H, L) into hl{doc}."""
    ya, pa, ua, md, fa = carray(y, NY), carray(p, NP), carray(u, NU), carray(mode, NU), carray(f, NY)
    events(ya, pa, carray(ev, NE))
    switching(ya, ua, pa, carray(sw, NU))
    pen = 0.0
{penalty}    lag = lagrangian(ya, ua, pa)
    h = -lag
    for i in range(NX):                  # H = lambda . f - L, f = dH/dlambda = F[:n]
        h += ya[NX + i] * fa[i]
    out = carray(hl, 2)
    out[0] = h - pen
    out[1] = lag + pen


'''
#: the penalty lines of the special ``point`` (eps = p[NP - 1])
POINT_PENALTY = '''    for i in range(NU):
        if md[i] == 2:
            pen += pa[NP - 1] * penalty(i, ua, pa)
'''
POINT_PENALTY_DOC = (", both with the regularization\n    penalty where a control is regularized (H - eps psi, "
                     "L + eps psi; eps = p[NP - 1])")


#: the standard right-hand side where no control varies with y in its standard law (bang and
#: saturated values only): the variational equations are the sparse product alone (a problem of bang
#: controls compiles neither the dense dF/dy nor the control Jacobian)
FIELD_CALLS_CONSTANT = '''@njit(cache=True)
def aug_field(z, p, sigma, mode, lo, hi, ncol, u, J, Bu, du, out):
    """Right-hand side of the augmented system z = (y, Phi), Phi row-major NY x ncol: the
    controls, the field, and Phi' = dF/dy Phi (no control varies with y in its standard law)."""
    set_controls(z, p, sigma, mode, lo, hi, u)
    field(z, u, p, out)
    if ncol > 0:
        field_jac_apply(z, u, p, z, ncol, out)


'''

#: the kernels the compiled integrator calls (`pmp_shoot.flow._kernels`), taking data pointers and
#: viewing them as arrays of the problem's sizes (views without reference counts)
POINTER_WRAPPERS = '''@njit(cache=True)
def aug_field_ptr(z, p, sigma, mode, lo, hi, ncol, u, J, Bu, du, out):
    nz = NY * (1 + ncol)
    aug_field(carray(z, nz), carray(p, NP), carray(sigma, NE), carray(mode, NU), carray(lo, NU), carray(hi, NU),
              ncol, carray(u, NU), carray(J, (NY, NY)), carray(Bu, (NY, NU)), carray(du, NY), carray(out, nz))


@njit(cache=True)
def events_ptr(y, p, out):
    events(carray(y, NY), carray(p, NP), carray(out, NE))


@njit(cache=True)
def events_grad_ptr(y, p, out):
    events_grad(carray(y, NY), carray(p, NP), carray(out, (NE, NY)))


@njit(cache=True)
def control_bounds_ptr(p, lo, hi):
    control_bounds(carray(p, NP), carray(lo, NU), carray(hi, NU))


'''
