"""A compiled (numba) evaluation of :class:`~stlverify.logic.semantics.SoftMin` at points.

The closed loop evaluates ``rho`` and ``grad rho`` at every update (the law), at every
point of every scan chunk (the funnel's margin), at the trace's samples and inside the
worst-case noise: tens of thousands of calls per run, each of which the numpy
implementation spends in about ten calls on arrays of 1 to 65 rows (one or two per leaf,
a stack, a min, an exp, a sum, a log, an einsum).  This module computes the same
formulas point by point, leaf by leaf, in one compiled call.

It is not the numpy code to the bit, and cannot be: numpy's ``exp`` and ``log`` on float64
arrays use the CPU's vector unit where it has one (AVX-512 here) and the C library
otherwise, and its small matrix products go through BLAS, whose order of summation and use
of fused multiply-adds vary with the machine.  So numpy's own results already differ
between machines in the last bits.  This module calls the C library's ``exp`` and ``log``
and sums in a fixed order, one rounded operation at a time; ``tests/test_softmin_kernel.py``
holds it to the numpy reference within a few ulps of the terms involved, and to the closed
forms.  Special values follow numpy: a NaN anywhere in a point's leaves gives NaN,
``min h = -inf`` gives NaN (``-inf - -inf``), the norm's kink has gradient 0 and ``sign(0) = 0``.

:func:`first_outside` is the closed loop's funnel watch on a scan chunk in the same call
(it is here, beside :func:`evaluate`, because numba's cache notices a change to a called
function only in the caller's own file).

Supported: the five predicate kinds of :mod:`stlverify.logic.predicates` (the fragment's
leaves); an expression predicate's profile is its generated point function, called by its
address (:mod:`stlverify.symbolic._calls`) on the coordinates it reads.  A formula with
any other leaf is evaluated by numpy.  Imported on first use, so a command that never
evaluates a soft-min never loads numba.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..core._numba_cache import depend_on
from ..symbolic import _calls as _calls_module
from ..symbolic._calls import call_point

__all__ = ["evaluate", "pack", "first_outside", "first_within", "expression_arrays", "NO_EXPRESSIONS"]

#: the leaf kinds, as :func:`evaluate` numbers them
AFFINE, BALL, SQUARED_BALL, BAND, EXPRESSION = 0, 1, 2, 3, 4
#: the columns of an expression leaf's addresses: its value and gradient at a point, and its
#: enclosures over a box (:class:`~stlverify.symbolic.codegen.Bundle`; the point Hessian,
#: which only the numpy reference asks for, is compiled only when it does)
POINT_VG, INTERVAL = 0, 1


def expression_arrays(leaves: tuple) -> tuple[np.ndarray, ...]:
    """The expression leaves' compiled side, one row per leaf (zeros for the others):
    ``(addresses (N, 2) int64 [POINT_VG, INTERVAL], numbers (N, K), their lower and upper
    enclosures (N, K), output width (N,) int64)``.  The addresses are of this process's
    generated functions (compiled here if need be): never store or send them elsewhere.

    Parameters
    ----------
    leaves : tuple of Predicate
        The soft-min's leaves, in order.
    """
    from .predicates import ExprPredicate

    models = [p.model if isinstance(p, ExprPredicate) else None for p in leaves]
    k = max([m.slots.size for m in models if m is not None] + [1])
    addr = np.zeros((len(leaves), 2), dtype=np.int64)
    c, clo, chi = np.zeros((len(leaves), k)), np.zeros((len(leaves), k)), np.zeros((len(leaves), k))
    width = np.zeros(len(leaves), dtype=np.int64)
    for i, m in enumerate(models):
        if m is None:
            continue
        addr[i] = [m.address("point_vg"), m.address("interval")]
        c[i, : m.slots.size], clo[i, : m.slots.size], chi[i, : m.slots.size] = m.slots, m.slots_lo, m.slots_hi
        width[i] = m.functions().widths["interval"]
    return addr, c, clo, chi, width


#: the expression arrays of a soft-min without expression leaves (no function is called)
NO_EXPRESSIONS = (np.zeros((1, 2), dtype=np.int64), np.zeros((1, 1)), np.zeros((1, 1)), np.zeros((1, 1)),
                  np.zeros(1, dtype=np.int64))


def pack(leaves: tuple) -> tuple | None:
    """The leaves as arrays ``(kinds, dims, mats, shifts, params, expressions)``: kind
    numbers, each leaf's ``dim``, its matrix and shift padded to the largest ``dim``, its
    radius (or squared radius), and the expression leaves' compiled side
    (:func:`expression_arrays`); ``None`` if a leaf is of another kind.

    Parameters
    ----------
    leaves : tuple of Predicate
        The soft-min's leaves (:func:`~stlverify.logic.semantics.leaves`), in order.
    """
    from .predicates import Affine, Ball, Band, ExprPredicate, SquaredBall

    kind = {Affine: AFFINE, Ball: BALL, SquaredBall: SQUARED_BALL, Band: BAND, ExprPredicate: EXPRESSION}
    if any(type(p) not in kind for p in leaves):
        return None
    n = leaves[0].expr.n
    dmax = max(p.expr.dim for p in leaves)
    mats, shifts, params = np.zeros((len(leaves), dmax, n)), np.zeros((len(leaves), dmax)), np.zeros(len(leaves))
    for k, p in enumerate(leaves):
        mats[k, : p.expr.dim] = p.expr.matrix
        shifts[k, : p.expr.dim] = p.expr.shift
        params[k] = getattr(p, "radius", getattr(p, "radius_sq", 0.0))
    expressions = expression_arrays(leaves) if any(type(p) is ExprPredicate for p in leaves) else NO_EXPRESSIONS
    return (np.array([kind[type(p)] for p in leaves], dtype=np.int64),
            np.array([p.expr.dim for p in leaves], dtype=np.int64), mats, shifts, params, expressions)


@njit(cache=True, inline="always")
def _leaf(x: np.ndarray, p: int, i: int, kinds: np.ndarray, dims: np.ndarray, mats: np.ndarray,
          shifts: np.ndarray, params: np.ndarray, eaddr: np.ndarray, econst: np.ndarray, y: np.ndarray,
          dh: np.ndarray, want_grad: bool, eout: np.ndarray, cols: np.ndarray, nc: int) -> float:
    """Leaf ``i``'s ``h`` at row ``p`` of ``x``; its gradient into ``dh[i]`` if asked, on the
    columns ``cols[:nc]`` (``eout``: scratch for an expression leaf's outputs).  The columns
    are all of them, or those the leaf's matrix reads: the others add exact zeros to each
    sum, which for a finite row changes no float."""
    d = dims[i]
    for k in range(d):  # y = M x + c
        acc = 0.0
        for q in range(nc):
            j = cols[q]
            acc += x[p, j] * mats[i, k, j]
        y[k] = acc + shifts[i, k]
    kind = kinds[i]
    nrm = 0.0
    if kind == EXPRESSION:  # the generated function: h and dh/dy
        call_point(eaddr[i, POINT_VG], y[:d], econst[i], eout)
        h = eout[0]
    elif kind == AFFINE:
        h = y[0]
    elif kind == BAND:
        h = params[i] - abs(y[0])
    else:
        s = 0.0
        for k in range(d):
            s += y[k] * y[k]
        if kind == BALL:
            nrm = math.sqrt(s)
            h = params[i] - nrm
        else:
            h = params[i] - s
    if want_grad:
        for q in range(nc):  # grad h = M^T dh/dy
            j = cols[q]
            acc = 0.0
            for k in range(d):
                if kind == AFFINE:
                    c = 1.0
                elif kind == EXPRESSION:
                    c = eout[1 + k]
                elif kind == BALL:
                    c = -y[k] / nrm if nrm > 0 else (0.0 if nrm == 0 else math.nan)
                elif kind == SQUARED_BALL:
                    c = -2.0 * y[k]
                else:  # -sign(y), NaN for NaN
                    c = -1.0 if y[0] > 0 else (1.0 if y[0] < 0 else (0.0 if y[0] == 0 else math.nan))
                acc += c * mats[i, k, j]
            dh[i, j] = acc
    return h


@njit(cache=True)
def evaluate(x: np.ndarray, kinds: np.ndarray, dims: np.ndarray, mats: np.ndarray, shifts: np.ndarray,
             params: np.ndarray, ex: tuple, eta: float, want_grad: bool) -> tuple[np.ndarray, np.ndarray]:
    """``rho`` (N,) and, if ``want_grad``, ``grad rho`` (N, n) at the rows of ``x`` (N, n):
    ``rho = min h - ln(sum_i exp(-eta (h_i - min h))) / eta`` and
    ``grad rho = sum_i w_i grad h_i`` with ``w_i = exp(-eta (h_i - min h)) / sum``."""
    npts, n = x.shape
    nl = kinds.size
    rho = np.empty(npts)
    grad = np.zeros((npts, n) if want_grad else (0, n))
    h, e = np.empty(nl), np.empty(nl)
    dh = np.zeros((nl, n))
    y = np.empty(mats.shape[1])
    eout = np.empty(mats.shape[1] + 1)  # an expression leaf's h and dh/dy (its dim is at most the padding)
    eaddr, econst = ex[0], ex[1]
    every = np.arange(n)
    sup = np.zeros((nl, n), dtype=np.int64)  # the columns each leaf's matrix reads
    ns = np.zeros(nl, dtype=np.int64)
    for i in range(nl):
        for j in range(n):
            for k in range(dims[i]):
                if mats[i, k, j] != 0.0:
                    sup[i, ns[i]] = j
                    ns[i] += 1
                    break
    for p in range(npts):
        hmin, nan = math.inf, False
        finite = True  # on a finite row each leaf reads its own columns; else all (NaN and inf times 0)
        for j in range(n):
            if not math.isfinite(x[p, j]):
                finite = False
        for i in range(nl):
            cols, nc = (sup[i], ns[i]) if finite else (every, n)
            h[i] = _leaf(x, p, i, kinds, dims, mats, shifts, params, eaddr, econst, y, dh, want_grad, eout, cols, nc)
            if math.isnan(h[i]):
                nan = True  # numpy's min propagates NaN
            elif h[i] < hmin:
                hmin = h[i]
        if nan:
            rho[p] = math.nan
            if want_grad:
                for j in range(n):  # an explicit loop: a slice assignment costs numba 2 s to compile
                    grad[p, j] = math.nan
            continue
        s = 0.0
        for i in range(nl):
            e[i] = math.exp(-eta * (h[i] - hmin))
            s += e[i]
        rho[p] = hmin - math.log(s) / eta
        if want_grad and finite and math.isfinite(s):  # each leaf adds to its own columns, in the leaves' order
            for i in range(nl):
                wi = e[i] / s
                for q in range(ns[i]):
                    j = sup[i, q]
                    grad[p, j] += wi * dh[i, j]
        elif want_grad:
            for j in range(n):
                acc = 0.0
                for i in range(nl):
                    acc += (e[i] / s) * dh[i, j]
                grad[p, j] = acc
    return rho, grad


@njit(cache=True)
def first_outside(xs: np.ndarray, gamma: np.ndarray, rho_max: float, kinds: np.ndarray, dims: np.ndarray,
                  mats: np.ndarray, shifts: np.ndarray, params: np.ndarray, ex: tuple, eta: float) -> int:
    """The first row of ``xs`` (N, n) whose funnel margin ``min(1 + xi, -xi)`` is not a
    positive finite number, ``-1`` if none: the closed loop's scan
    (:func:`stlverify.sim._march._first_outside`).  ``xi = (rho - rho_max) / gamma`` with
    ``gamma`` (N,) the funnel's width at each row's time, computed by the caller with the
    funnel's own numpy :meth:`~stlverify.control.funnel.Funnel.gamma`, and ``rho`` from
    :func:`evaluate`, so the decisions are numpy's ``_funnel_margin``'s to the bit for the
    same rho."""
    return first_within(xs, gamma, rho_max, kinds, dims, mats, shifts, params, ex, eta, 0.0)


@njit(cache=True)
def first_within(xs: np.ndarray, gamma: np.ndarray, rho_max: float, kinds: np.ndarray, dims: np.ndarray,
                 mats: np.ndarray, shifts: np.ndarray, params: np.ndarray, ex: tuple, eta: float, band: float) -> int:
    """:func:`first_outside` with a band: the first row whose margin is not a finite number
    above ``band`` (``band = 0``: not positive), ``-1`` if none."""
    rho, _ = evaluate(xs, kinds, dims, mats, shifts, params, ex, eta, False)
    for i in range(rho.size):
        xi = (rho[i] - rho_max) / gamma[i]
        a, b = 1.0 + xi, -xi
        m = b if (b < a or math.isnan(b)) else a  # np.minimum: NaN propagates
        if not (math.isfinite(m) and m > band):
            return i
    return -1


# numba's cache of this module's compiled functions also depends on the files they call into
depend_on(globals(), _calls_module)
