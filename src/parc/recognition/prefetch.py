"""A cache hint for the compiled loops (numba): :func:`prefetch` asks the CPU to load an array entry's cache line.

The bounded recognizer's step (:mod:`parc.recognition.step_kernels`) reads each state's span and rows at scattered
places of tables larger than the cache: a state's loads can only start once its id is read, so the loop is bound by
memory latency unless the loads of the states a few places on are started early. An ordinary load does that too
(its value unused), but it holds its place in the CPU's reorder buffer until its line arrives, which stalls the
loop behind it when the line comes from far; a prefetch instruction (``llvm.prefetch``: ``prefetcht0`` on x86)
retires at once and never faults. It changes no value: only when lines arrive.

Imported only by the compiled loops (numba, the optional ``fast`` extra).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, cast

from llvmlite import ir  # type: ignore[import-untyped,import-not-found,unused-ignore]
from llvmlite.binding import llvm_version_info  # type: ignore[import-untyped,import-not-found,unused-ignore]
from numba import types  # type: ignore[import-untyped,import-not-found,unused-ignore]
from numba.core import cgutils  # type: ignore[import-untyped,import-not-found,unused-ignore]
from numba.extending import intrinsic  # type: ignore[import-untyped,import-not-found,unused-ignore]

__all__ = ["prefetch"]

#: the intrinsic's name: its pointer argument mangled as LLVM reads it (opaque pointers from LLVM 17, typed before)
_NAME = "llvm.prefetch.p0" if llvm_version_info[0] >= 17 else "llvm.prefetch.p0i8"


@intrinsic  # type: ignore[misc]
def _prefetch(typingctx: Any, arr: Any, idx: Any) -> Any:
    """``prefetch(a, i)`` in a compiled function: the cache line of ``a[i]`` (a 1-D array, ``0 <= i < len(a)``;
    no wraparound, no bounds check: the callers clamp ``i``) loaded into every cache level, for reading; returns
    nothing."""
    if not isinstance(arr, types.Array) or arr.ndim != 1 or not isinstance(idx, types.Integer):
        return None
    sig = types.void(arr, idx)

    def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
        aty, ity = signature.args
        ary = context.make_array(aty)(context, builder, args[0])
        i = context.cast(builder, args[1], ity, types.intp)
        ptr = cgutils.get_item_pointer2(  # type: ignore[no-untyped-call,unused-ignore]
            context,
            builder,
            data=ary.data,
            shape=cgutils.unpack_tuple(builder, ary.shape),  # type: ignore[no-untyped-call,unused-ignore]
            strides=cgutils.unpack_tuple(builder, ary.strides),  # type: ignore[no-untyped-call,unused-ignore]
            layout=aty.layout,
            inds=[i],
            wraparound=False,
            boundscheck=False,
        )
        i8p, i32 = ir.IntType(8).as_pointer(), ir.IntType(32)
        fnty = ir.FunctionType(ir.VoidType(), [i8p, i32, i32, i32])
        fn = cgutils.get_or_insert_function(builder.module, fnty, _NAME)  # type: ignore[no-untyped-call,unused-ignore]
        builder.call(fn, [builder.bitcast(ptr, i8p), i32(0), i32(3), i32(1)])  # read, keep in every level, data
        return context.get_dummy_value()

    return sig, codegen


#: :func:`_prefetch` as the compiled code calls it: ``prefetch(a, i)``
prefetch = cast("Callable[[Any, Any], None]", _prefetch)
