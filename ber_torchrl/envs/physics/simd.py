"""Four float64 SIMD lanes as a numba value, for kernels that must stay bit-exact.

LLVM vectorises a loop only after proving, at run time, that its arrays do not overlap; in
the shape loops of :mod:`fused_shape` (many rows, a few lanes each) those checks cost more than
the arithmetic. :data:`vec4` is an LLVM ``<4 x double>`` held in registers, so a loop over the
body can carry four stage times at once. Its arithmetic is strict IEEE (``+``, ``-``, ``*``,
``/`` lane by lane, no fast-math flags), and :func:`fma` rounds once, on floats or lanes alike:
the kernel states every fused multiply-add it wants.
"""

from __future__ import annotations

import operator

from llvmlite import ir
from numba import types
from numba.core import cgutils
from numba.extending import intrinsic, models, overload, register_model

_VECTOR = ir.VectorType(ir.DoubleType(), 4)
_INT32 = ir.IntType(32)


class Vec4(types.Type):
    """Four float64 lanes; made by :func:`load` or :func:`pack`, read by :func:`lane`."""

    def __init__(self) -> None:
        super().__init__(name="vec4")


vec4 = Vec4()


@register_model(Vec4)
class _Vec4Model(models.PrimitiveModel):
    def __init__(self, dmm, fe_type):
        super().__init__(dmm, fe_type, _VECTOR)


def _lanes(builder, ty, value):
    """``value`` as ``<4 x double>``: a float is broadcast (a float32 first made exact)."""
    if ty == vec4:
        return value
    if ty != types.float64:
        value = builder.fpext(value, ir.DoubleType())
    undef = ir.Constant(_VECTOR, ir.Undefined)
    first = builder.insert_element(undef, value, ir.Constant(_INT32, 0))
    return builder.shuffle_vector(first, undef, ir.Constant(ir.VectorType(_INT32, 4), [0] * 4))


def _mixes(*tys) -> bool:
    """Lanes and floats, at least one of them lanes."""
    return vec4 in tys and all(t == vec4 or isinstance(t, types.Float) for t in tys)


@intrinsic
def fma(typingctx, a, b, c):
    """a·b + c rounded once (``llvm.fma``): on float32s, on floats, or lane by lane."""
    if all(t == types.float32 for t in (a, b, c)):
        sig, vector = types.float32(a, b, c), False
    elif all(isinstance(t, types.Float) for t in (a, b, c)):
        sig, vector = types.float64(types.float64, types.float64, types.float64), False
    elif _mixes(a, b, c):
        sig, vector = vec4(a, b, c), True
    else:
        return None

    def codegen(context, builder, signature, args):
        if not vector:
            return builder.fma(*args)
        operands = [_lanes(builder, t, v) for t, v in zip(signature.args, args, strict=True)]
        fn = cgutils.get_or_insert_function(
            builder.module, ir.FunctionType(_VECTOR, [_VECTOR] * 3), "llvm.fma.v4f64"
        )
        return builder.call(fn, operands)

    return sig, codegen


def _binary(op, instruction: str) -> None:
    @intrinsic
    def impl(typingctx, a, b):
        def codegen(context, builder, signature, args):
            x, y = (_lanes(builder, t, v) for t, v in zip(signature.args, args, strict=True))
            return getattr(builder, instruction)(x, y)

        return vec4(a, b), codegen

    @overload(op)
    def _lanewise(a, b):
        if _mixes(a, b):
            return lambda a, b: impl(a, b)


for _op, _instruction in (
    (operator.add, "fadd"),
    (operator.sub, "fsub"),
    (operator.mul, "fmul"),
    (operator.truediv, "fdiv"),
):
    _binary(_op, _instruction)


@intrinsic
def _negate(typingctx, a):
    def codegen(context, builder, signature, args):
        return builder.fneg(args[0])

    return vec4(vec4), codegen


@overload(operator.neg)
def _negative(a):
    if a == vec4:
        return lambda a: _negate(a)


@intrinsic
def sqrt(typingctx, v):
    """The square root of each lane (``llvm.sqrt``, correctly rounded)."""

    def codegen(context, builder, signature, args):
        fn = cgutils.get_or_insert_function(
            builder.module, ir.FunctionType(_VECTOR, [_VECTOR]), "llvm.sqrt.v4f64"
        )
        return builder.call(fn, args)

    return vec4(vec4), codegen


@intrinsic
def pack(typingctx, a, b, c, d):
    """The lanes (a, b, c, d)."""

    def codegen(context, builder, signature, args):
        out = ir.Constant(_VECTOR, ir.Undefined)
        for i, value in enumerate(args):
            out = builder.insert_element(out, value, ir.Constant(_INT32, i))
        return out

    return vec4(types.float64, types.float64, types.float64, types.float64), codegen


@intrinsic
def splat(typingctx, x):
    """``x`` in every lane."""

    def codegen(context, builder, signature, args):
        return _lanes(builder, signature.args[0], args[0])

    return vec4(types.float64), codegen


@intrinsic
def lane(typingctx, v, i):
    """Lane ``i`` of ``v``."""

    def codegen(context, builder, signature, args):
        return builder.extract_element(args[0], builder.trunc(args[1], _INT32))

    return types.float64(vec4, i), codegen


def _address(context, builder, aryty, array, index):
    """The ``<4 x double>*`` at ``array[index]`` (the lanes run along the last axis)."""
    array = context.make_array(aryty)(context, builder, array)
    indices = cgutils.unpack_tuple(builder, index, aryty.ndim)
    item = cgutils.get_item_pointer(context, builder, aryty, array, indices, wraparound=False)
    return builder.bitcast(item, _VECTOR.as_pointer())


@intrinsic
def load(typingctx, array, index):
    """``array[index]`` and the three items after it on the last axis (C-contiguous float64)."""
    if array.dtype != types.float64:
        return None

    def codegen(context, builder, signature, args):
        return builder.load(_address(context, builder, signature.args[0], *args), align=8)

    return vec4(array, index), codegen


@intrinsic
def store(typingctx, array, index, v):
    """Write ``v`` (lanes, or a float broadcast) to ``array[index]`` and the three after it."""
    if array.dtype != types.float64:
        return None

    def codegen(context, builder, signature, args):
        value = _lanes(builder, signature.args[2], args[2])
        builder.store(value, _address(context, builder, signature.args[0], *args[:2]), align=8)
        return context.get_dummy_value()

    return types.none(array, index, v), codegen


@intrinsic
def sum_lanes(typingctx, v):
    """(v_0 + v_2) + (v_1 + v_3): how LLVM reduces a 4-lane sum."""

    def codegen(context, builder, signature, args):
        lane_at = [builder.extract_element(args[0], ir.Constant(_INT32, i)) for i in range(4)]
        return builder.fadd(
            builder.fadd(lane_at[0], lane_at[2]), builder.fadd(lane_at[1], lane_at[3])
        )

    return types.float64(vec4), codegen
