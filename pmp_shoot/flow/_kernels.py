"""The problem's kernels as runtime data for the problem-independent integrator.

The compiled integrator (`pmp_shoot.flow._integrator`, `_dense_events`, `_arc_sweep`) is compiled
once per installation and cached by numba; it reaches a problem's own kernels (the generated
``field``, ``events``, ``set_controls``, ... of `pmp_shoot.problem.codegen`) through a
*descriptor*: one int64 array holding the problem's sizes, the native addresses of its compiled
kernels and its event tables.  Each kernel is compiled for one fixed signature (`FLOW_KERNELS`,
`ARC_KERNELS`: its arrays as data pointers), and its address is called from the integrator through
numba's own calling convention (`_caller`): exceptions raised in a kernel (a ZeroDivisionError in
u_sing = -A/B) propagate as they did when the kernels were globals of one module.

Why addresses and not the dispatchers themselves: a jitted function passed as an argument is typed
by its identity (one compile of the integrator per problem, numbakit-ode issues #5, #12), and a
first-class function argument is unboxed through Python at every call (tens of microseconds per
kernel); an int64 array is typed by its dtype and passed for free.

The descriptor of the flow (`flow_descriptor`):

    kd[0:5]   NY, NU, NE, NP, NDEP (the number of y entries the events read)
    kd[5:10]  addresses of the kernels in `FLOW_KERNELS` order
    kd[10:10 + NE]              EVENT_CONTROL (the control of each event)
    kd[10 + NE:10 + NE + NDEP]  EVENT_DEPS (the y entries the events read)

and of the arc sweep (`arc_descriptor`): NA, NPA, then the addresses of `ARC_KERNELS`.
"""

from __future__ import annotations

import warnings
from types import ModuleType

import numpy as np
from numba import types
from numba.core import cgutils
from numba.core.errors import NumbaExperimentalFeatureWarning
from numba.extending import intrinsic

P = types.CPointer(types.float64)
PI = types.CPointer(types.int64)

#: the flow's kernels and their signatures: every array crosses the call as a data pointer (the
#: generated ``<name>_ptr`` wrappers view them as arrays again, `pmp_shoot.problem.codegen`)
FLOW_KERNELS: dict[str, types.FunctionType] = {
    "aug_field": types.FunctionType(types.none(P, P, PI, PI, P, P, types.int64, P, P, P, P, P)),
    "events": types.FunctionType(types.none(P, P, P)),
    "events_grad": types.FunctionType(types.none(P, P, P)),
    "control_bounds": types.FunctionType(types.none(P, P, P)),
    "point": types.FunctionType(types.none(P, P, PI, P, P, P, P, P)),
}
#: the arc sweep's kernels (bang-bang problems)
ARC_KERNELS: dict[str, types.FunctionType] = {
    "arc_field": types.FunctionType(types.none(P, P, P, P)),
    "arc_field_z": types.FunctionType(types.none(P, P, P, P)),
    "arc_field_zz": types.FunctionType(types.none(P, P, P, P)),
}
#: the kernels whose special instance (singular and regularized modes) has the suffix _special
#: (``point``: the regularization penalty in H and L)
BRANCH_KERNELS = ("aug_field", "point")

SLOT_NY, SLOT_NU, SLOT_NE, SLOT_NP, SLOT_NDEP = 0, 1, 2, 3, 4
_FIRST = 5
SLOT = {name: _FIRST + i for i, name in enumerate(FLOW_KERNELS)}
#: where EVENT_CONTROL starts (EVENT_DEPS follows it)
SLOT_TABLES = _FIRST + len(FLOW_KERNELS)
ARC_SLOT_NA, ARC_SLOT_NPA = 0, 1
ARC_SLOT = {name: 2 + i for i, name in enumerate(ARC_KERNELS)}


def _caller(fty: types.FunctionType):
    """An intrinsic ``call(addr, args)`` calling the compiled kernel at the int64 address ``addr``
    with the tuple ``args`` through numba's calling convention, an exception raised in the kernel
    propagating to the caller -- what a numba first-class function call does on its jit address,
    without the fallback through Python that numba emits beside every such call."""
    sig = fty.signature

    @intrinsic
    def call(typingctx, addr, args):
        if tuple(args) != tuple(sig.args):
            raise TypeError(f"kernel arguments {args} do not match {sig}")

        def codegen(context, builder, isig, llargs):
            fnty = context.call_conv.get_function_type(sig.return_type, sig.args)
            fn = builder.inttoptr(llargs[0], fnty.as_pointer())
            values = [builder.extract_value(llargs[1], i) for i in range(len(sig.args))]
            status, res = context.call_conv.call_function(builder, fn, sig.return_type, sig.args, values)
            with cgutils.if_unlikely(builder, status.is_error):
                context.call_conv.return_status_propagate(builder, status)
            return res
        return sig.return_type(types.int64, args), codegen
    return call


c_aug_field = _caller(FLOW_KERNELS["aug_field"])
c_events = _caller(FLOW_KERNELS["events"])
c_events_grad = _caller(FLOW_KERNELS["events_grad"])
c_control_bounds = _caller(FLOW_KERNELS["control_bounds"])
c_point = _caller(FLOW_KERNELS["point"])
c_arc_field = _caller(ARC_KERNELS["arc_field"])
c_arc_field_z = _caller(ARC_KERNELS["arc_field_z"])
c_arc_field_zz = _caller(ARC_KERNELS["arc_field_zz"])


@intrinsic
def ptr(typingctx, arr):
    """The data pointer of a C-contiguous array (no reference count taken); other layouts are
    refused when the caller is compiled (a strided view's data pointer is not its elements')."""
    if not (isinstance(arr, types.Array) and arr.layout == "C"):
        raise TypeError(f"ptr needs a C-contiguous array, got {arr}")

    def codegen(context, builder, sig, args):
        return cgutils.create_struct_proxy(arr)(context, builder, value=args[0]).data
    return types.CPointer(arr.dtype)(arr), codegen


@intrinsic
def row(typingctx, arr, i):
    """The pointer to row i of a C-contiguous 2-d array (no view, no reference count taken)."""
    if not (isinstance(arr, types.Array) and arr.layout == "C" and arr.ndim == 2):
        raise TypeError(f"row needs a C-contiguous 2-d array, got {arr}")

    def codegen(context, builder, sig, args):
        a = cgutils.create_struct_proxy(arr)(context, builder, value=args[0])
        ncols = builder.extract_value(a.shape, 1)
        return builder.gep(a.data, [builder.mul(args[1], ncols)])
    return types.CPointer(arr.dtype)(arr, types.intp), codegen


def _address_of(dispatcher, fty: types.FunctionType) -> int:
    """Compile (or load from numba's cache) ``dispatcher`` for ``fty``'s signature; the native
    address of that compilation (numba's calling convention)."""
    sig = fty.signature
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", NumbaExperimentalFeatureWarning)
        dispatcher.compile(sig)
    cres = dispatcher.overloads[sig.args]
    if cres.signature.return_type != sig.return_type:
        raise TypeError(f"kernel {dispatcher.py_func.__name__} returns {cres.signature.return_type}, "
                        f"expected {sig.return_type}")
    return int(cres.library.get_pointer_to_function(cres.fndesc.llvm_func_name))


def flow_descriptor(module: ModuleType, special: ModuleType | None = None) -> np.ndarray:
    """The flow's descriptor of a problem's kernel module (see the module docstring); with
    ``special`` (a module of singular-arc and regularized kernels) the branch kernels of those
    modes from it.  Built once per module (kept on it) and shared by every flow of the problem."""
    cached = module.__dict__.setdefault("_pmp_descriptors", {})
    tag = None if special is None else special.__name__
    if tag in cached:
        return cached[tag]
    ne = int(module.NE)
    deps = np.asarray(module.EVENT_DEPS, dtype=np.int64)
    ndep = len(deps) if ne else 0
    kd = np.zeros(SLOT_TABLES + ne + ndep, dtype=np.int64)
    kd[SLOT_NY], kd[SLOT_NU], kd[SLOT_NE], kd[SLOT_NP], kd[SLOT_NDEP] = (
        int(module.NY), int(module.NU), ne, int(module.NP), ndep)
    for name, fty in FLOW_KERNELS.items():
        if special is not None and name in BRANCH_KERNELS:
            kd[SLOT[name]] = _address_of(getattr(special, name + "_ptr_special"), fty)
        else:
            kd[SLOT[name]] = _address_of(getattr(module, name + "_ptr"), fty)
    kd[SLOT_TABLES:SLOT_TABLES + ne] = np.asarray(module.EVENT_CONTROL, dtype=np.int64)[:ne]
    kd[SLOT_TABLES + ne:] = deps[:ndep]
    cached[tag] = kd
    return kd


def arc_descriptor(module: ModuleType) -> np.ndarray:
    """The arc sweep's descriptor of a bang-bang problem's kernel module (built once per module)."""
    cached = module.__dict__.setdefault("_pmp_descriptors", {})
    if "arc" in cached:
        return cached["arc"]
    ka = np.zeros(2 + len(ARC_KERNELS), dtype=np.int64)
    ka[ARC_SLOT_NA], ka[ARC_SLOT_NPA] = int(module.NA), int(module.NPA)
    for name, fty in ARC_KERNELS.items():
        ka[ARC_SLOT[name]] = _address_of(getattr(module, name + "_ptr"), fty)
    cached["arc"] = ka
    return ka
