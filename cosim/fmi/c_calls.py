"""FMI C functions called by address from numba code (llvmlite intrinsics).

The compiled closed loop (:mod:`cosim.loop.compiled`) and its Model Exchange step
(:mod:`cosim.fmi.me_kernel`) call the FMU's functions through the C addresses that
:class:`cosim.fmi.native.NativeStepInterface` hands out, with no ctypes in between.
Pointers travel as int64: on x86-64 and AArch64 a pointer argument is passed exactly
as a 64-bit integer, so every pointer is declared i64.
"""

from __future__ import annotations

from llvmlite import ir
from numba import types
from numba.extending import intrinsic

__all__ = [
    "call_completed_step2",
    "call_completed_step3",
    "call_do_step2",
    "call_do_step3",
    "call_hand_back",
    "call_i64x3",
    "call_i64x4",
    "call_i64x5",
    "call_set_time",
    "load_i32",
    "load_u8",
]


def _i64(n):
    return [ir.IntType(64)] * n


@intrinsic
def call_i64x4(typingctx, address, a, b, c, d):
    """int32 f(ptr, ptr, size_t, ptr): fmi2SetReal / fmi2GetReal."""
    sig = types.int32(types.int64, types.int64, types.int64, types.int64, types.int64)

    def codegen(context, builder, signature, args):
        fnty = ir.FunctionType(ir.IntType(32), _i64(4))
        fn = builder.inttoptr(args[0], fnty.as_pointer())
        return builder.call(fn, args[1:])

    return sig, codegen


@intrinsic
def call_i64x5(typingctx, address, a, b, c, d, e):
    """int32 f(ptr, ptr, size_t, ptr, size_t): fmi3SetFloat64 / fmi3GetFloat64."""
    sig = types.int32(types.int64, types.int64, types.int64, types.int64, types.int64, types.int64)

    def codegen(context, builder, signature, args):
        fnty = ir.FunctionType(ir.IntType(32), _i64(5))
        fn = builder.inttoptr(args[0], fnty.as_pointer())
        return builder.call(fn, args[1:])

    return sig, codegen


@intrinsic
def call_do_step2(typingctx, address, instance, t, h):
    """fmi2Status fmi2DoStep(c, t, h, fmi2Boolean noSetFMUStatePriorToCurrentPoint = 1)."""
    sig = types.int32(types.int64, types.int64, types.float64, types.float64)

    def codegen(context, builder, signature, args):
        fnty = ir.FunctionType(ir.IntType(32), [ir.IntType(64), ir.DoubleType(), ir.DoubleType(), ir.IntType(32)])
        fn = builder.inttoptr(args[0], fnty.as_pointer())
        return builder.call(fn, [args[1], args[2], args[3], ir.Constant(ir.IntType(32), 1)])

    return sig, codegen


@intrinsic
def call_do_step3(typingctx, address, instance, t, h, event_needed, terminate, early_return, last_time):
    """fmi3Status fmi3DoStep(inst, t, h, true, bool*, bool*, bool*, double*)."""
    sig = types.int32(
        types.int64, types.int64, types.float64, types.float64, types.int64, types.int64, types.int64, types.int64
    )

    def codegen(context, builder, signature, args):
        i64 = ir.IntType(64)
        f64 = ir.DoubleType()
        fnty = ir.FunctionType(ir.IntType(32), [i64, f64, f64, ir.IntType(8), i64, i64, i64, i64])
        fn = builder.inttoptr(args[0], fnty.as_pointer())
        return builder.call(fn, [args[1], args[2], args[3], ir.Constant(ir.IntType(8), 1), *args[4:]])

    return sig, codegen


@intrinsic
def load_u8(typingctx, address):
    """The byte at ``address`` (a C ``bool``), as int64."""
    sig = types.int64(types.int64)

    def codegen(context, builder, signature, args):
        pointer = builder.inttoptr(args[0], ir.IntType(8).as_pointer())
        return builder.zext(builder.load(pointer), ir.IntType(64))

    return sig, codegen


@intrinsic
def call_i64x3(typingctx, address, a, b, c):
    """int32 f(ptr, ptr, size_t): fmi2SetContinuousStates / fmi2GetDerivatives and
    their FMI 3 namesakes (fmi3GetContinuousStateDerivatives)."""
    sig = types.int32(types.int64, types.int64, types.int64, types.int64)

    def codegen(context, builder, signature, args):
        fnty = ir.FunctionType(ir.IntType(32), _i64(3))
        fn = builder.inttoptr(args[0], fnty.as_pointer())
        return builder.call(fn, args[1:])

    return sig, codegen


@intrinsic
def call_set_time(typingctx, address, instance, t):
    """int32 f(ptr, double): fmi2SetTime / fmi3SetTime."""
    sig = types.int32(types.int64, types.int64, types.float64)

    def codegen(context, builder, signature, args):
        fnty = ir.FunctionType(ir.IntType(32), [ir.IntType(64), ir.DoubleType()])
        fn = builder.inttoptr(args[0], fnty.as_pointer())
        return builder.call(fn, args[1:])

    return sig, codegen


@intrinsic
def call_completed_step2(typingctx, address, instance, enter_event, terminate):
    """fmi2CompletedIntegratorStep(c, fmi2True, fmi2Boolean*, fmi2Boolean*) (fmi2Boolean: int)."""
    sig = types.int32(types.int64, types.int64, types.int64, types.int64)

    def codegen(context, builder, signature, args):
        i64 = ir.IntType(64)
        fnty = ir.FunctionType(ir.IntType(32), [i64, ir.IntType(32), i64, i64])
        fn = builder.inttoptr(args[0], fnty.as_pointer())
        return builder.call(fn, [args[1], ir.Constant(ir.IntType(32), 1), args[2], args[3]])

    return sig, codegen


@intrinsic
def call_completed_step3(typingctx, address, instance, enter_event, terminate):
    """fmi3CompletedIntegratorStep(inst, true, bool*, bool*)."""
    sig = types.int32(types.int64, types.int64, types.int64, types.int64)

    def codegen(context, builder, signature, args):
        i64 = ir.IntType(64)
        fnty = ir.FunctionType(ir.IntType(32), [i64, ir.IntType(8), i64, i64])
        fn = builder.inttoptr(args[0], fnty.as_pointer())
        return builder.call(fn, [args[1], ir.Constant(ir.IntType(8), 1), args[2], args[3]])

    return sig, codegen


@intrinsic
def call_hand_back(typingctx, address, what, status, t, aux):
    """int64 f(int64, int64, double, double): a ctypes callback into Python (the GIL is
    held: numba code called from Python without ``nogil`` keeps it)."""
    sig = types.int64(types.int64, types.int64, types.int64, types.float64, types.float64)

    def codegen(context, builder, signature, args):
        i64, f64 = ir.IntType(64), ir.DoubleType()
        fnty = ir.FunctionType(i64, [i64, i64, f64, f64])
        fn = builder.inttoptr(args[0], fnty.as_pointer())
        return builder.call(fn, args[1:])

    return sig, codegen


@intrinsic
def load_i32(typingctx, address):
    """The int at ``address`` (an ``fmi2Boolean``), as int64."""
    sig = types.int64(types.int64)

    def codegen(context, builder, signature, args):
        pointer = builder.inttoptr(args[0], ir.IntType(32).as_pointer())
        return builder.sext(builder.load(pointer), ir.IntType(64))

    return sig, codegen
