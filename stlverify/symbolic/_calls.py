"""Calls from compiled code into the functions generated for a user's expressions.

The generated functions (:mod:`stlverify.symbolic.codegen`) are numba ``cfunc``\\ s with two
C signatures::

    void point(double *x, double *c, double *out)              # floats at a point
    int64 interval(double *lo, double *hi, double *clo, double *chi,
                   double *out_lo, double *out_hi)             # enclosures over a box

``x`` (or ``lo, hi``) are the expression's coordinates, ``c`` (or ``clo, chi``) its numbers
(:func:`stlverify.symbolic.tree.shape`), ``out`` its outputs; ``interval`` returns 0, or
the 1-based number of the operation whose argument left its domain on the box.  The
compiled kernels take a generated function by its address, an ``int64``, and call it
through :func:`call_point` and :func:`call_interval`: a kernel compiled once (and cached
on disk) serves every model, and a model compiles only its own functions.  Passing the
function itself (a numba dispatcher) would make its type part of every caller's type,
which numba neither caches across processes nor shares between models.

An address is only ever one of the generated functions, which the process keeps loaded
for its lifetime (:mod:`stlverify.symbolic.compiled`), and arrays are passed as pointers to
their data: each must be C-contiguous, of float64, and as long as the generated function
reads or writes (its callers here size them from the bundle's widths).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.extending import intrinsic

__all__ = ["call_point", "call_interval", "point_rows", "interval_once"]


def _data(context: Any, builder: Any, ty: Any, value: Any) -> Any:
    """The ``double *`` of an array argument's data."""
    return context.make_array(ty)(context, builder, value).data


@intrinsic
def call_point(typingctx: Any, addr: Any, x: Any, c: Any, out: Any) -> Any:
    """``point(x, c, out)`` for the generated function at ``addr``."""
    sig = types.void(types.int64, x, c, out)

    def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
        dbl = ir.DoubleType().as_pointer()
        fnty = ir.FunctionType(ir.VoidType(), [dbl, dbl, dbl])
        fn = builder.inttoptr(args[0], fnty.as_pointer())
        builder.call(fn, [_data(context, builder, t, v) for t, v in zip(signature.args[1:], args[1:])])
        return context.get_dummy_value()

    return sig, codegen


@intrinsic
def call_interval(typingctx: Any, addr: Any, lo: Any, hi: Any, clo: Any, chi: Any, out_lo: Any, out_hi: Any) -> Any:
    """``interval(lo, hi, clo, chi, out_lo, out_hi)`` for the generated function at
    ``addr``; its status (0, or the operation that left its domain)."""
    sig = types.int64(types.int64, lo, hi, clo, chi, out_lo, out_hi)

    def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
        dbl = ir.DoubleType().as_pointer()
        fnty = ir.FunctionType(ir.IntType(64), [dbl] * 6)
        fn = builder.inttoptr(args[0], fnty.as_pointer())
        return builder.call(fn, [_data(context, builder, t, v) for t, v in zip(signature.args[1:], args[1:])])

    return sig, codegen


@njit(cache=True)
def point_rows(addr: int, xs: np.ndarray, c: np.ndarray, width: int) -> np.ndarray:
    """The generated point function at ``addr`` at every row of ``xs`` (N, k): shape (N, width)."""
    out = np.empty((xs.shape[0], width))
    row = np.empty(xs.shape[1])
    res = np.empty(width)
    for p in range(xs.shape[0]):
        for j in range(xs.shape[1]):
            row[j] = xs[p, j]
        call_point(addr, row, c, res)
        for j in range(width):
            out[p, j] = res[j]
    return out


@njit(cache=True)
def interval_once(addr: int, lo: np.ndarray, hi: np.ndarray, clo: np.ndarray, chi: np.ndarray,
                  width: int) -> tuple[int, np.ndarray, np.ndarray]:
    """The generated interval function at ``addr`` over the box ``[lo, hi]``: its status and
    the outputs' bounds (width,)."""
    out_lo, out_hi = np.empty(width), np.empty(width)
    status = call_interval(addr, lo, hi, clo, chi, out_lo, out_hi)
    return status, out_lo, out_hi
