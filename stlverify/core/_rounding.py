"""Scalar interval arithmetic in compiled code (numba), rounded outward one operation at a time.

Each function takes and returns the bounds of intervals as pairs of floats, ``(lo, hi)``,
and returns an enclosure of the exact result:

* ``+ - * /`` and ``sqrt`` are correctly rounded by IEEE 754, so widening each bound by one
  ulp (:func:`_dn`, :func:`_up`) contains the exact value;
* ``exp log sin cos tan tanh atan`` and ``pow`` come from the C library (through LLVM), which
  is not correctly rounded: each result is widened by ``TRANSCENDENTAL_ULPS`` ulps of its
  magnitude (:mod:`stlverify.core.intervals` documents the bound) before the one-ulp step;
* ``sin`` and ``cos`` reach their crests where the interval, padded by 4 ulps of its
  bounds, contains ``pi/2 + k pi`` computed in floats: the padding covers the distance
  between ``math.pi`` and pi times ``|k|`` and the rounding of the crest's location, so a
  crest is never missed (a crest found that is not there only widens the result); ``tan``
  refuses an interval that may contain one of its poles in the same way.

Infinite bounds stand for unbounded intervals: a zero bound times an infinite one counts
as 0 (the exact product of 0 and any real number).  The closed-loop kernels
(:mod:`stlverify.certificate._kernel`) and the code generated for a user's expressions
(:mod:`stlverify.symbolic.codegen`) both call these, so one planted fault reaches both.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numba import njit, types
from numba.extending import intrinsic

from .intervals import TRANSCENDENTAL_ULPS

__all__: list[str] = []

_K = float(TRANSCENDENTAL_ULPS)
_EPS = float(np.finfo(float).eps)
_INF = math.inf
#: a lower bound of any value whose evaluation within the ulp bound overflowed to inf: the
#: true value is at least the largest double over ``1 + _K _EPS``, rounded down generously
_HUGE = float(np.finfo(float).max) * (1.0 - 4.0 * _K * _EPS)
#: the floats just below and above pi, and pi/2 rounded up
PI_LO = math.pi  # math.pi = 3.141592653589793116 < pi
PI_HI = math.nextafter(math.pi, math.inf)
HALF_PI_HI = math.nextafter(0.5 * math.pi, math.inf)


@intrinsic
def _as_bits(typingctx: Any, x: Any) -> Any:
    """The float64 ``x``'s 64 bits as an int64 (a bit cast, no conversion)."""
    def codegen(context: Any, builder: Any, sig: Any, args: Any) -> Any:
        return builder.bitcast(args[0], context.get_value_type(types.int64))
    return types.int64(types.float64), codegen


@intrinsic
def _from_bits(typingctx: Any, i: Any) -> Any:
    """The float64 whose 64 bits are the int64 ``i``."""
    def codegen(context: Any, builder: Any, sig: Any, args: Any) -> Any:
        return builder.bitcast(args[0], context.get_value_type(types.float64))
    return types.float64(types.int64), codegen


# ``np.nextafter`` towards -inf and +inf, to the bit, inline: numba's ``np.nextafter`` is a
# call into the C library that cannot be inlined (12 ns against 2 measured here), and every
# operation is rounded outward with one.  For a finite nonzero x the neighbour is the next
# integer of its bits, away from or towards zero by its sign; 0 and -0 step to the smallest
# subnormal; NaN stays NaN and an infinity towards itself stays (tests/test_rounding.py
# compares both with numpy's on every class of float).
@njit(cache=True, inline="always")
def _dn(x: float) -> float:
    if x != x or x == -_INF:
        return x
    if x == 0.0:
        return -5e-324
    i = _as_bits(x)
    return _from_bits(i - 1 if x > 0.0 else i + 1)


@njit(cache=True, inline="always")
def _up(x: float) -> float:
    if x != x or x == _INF:
        return x
    if x == 0.0:
        return 5e-324
    i = _as_bits(x)
    return _from_bits(i + 1 if x > 0.0 else i - 1)


@njit(cache=True, inline="always")
def _pad_dn(v: float) -> float:
    """A transcendental function's result ``v`` rounded down by its ulp bound (an overflow
    to inf only says the value is huge: ``v - K eps v`` would be NaN there)."""
    if v == _INF:
        return _HUGE
    return _dn(v - _K * _EPS * abs(v) - 1e-300)


@njit(cache=True, inline="always")
def _pad_up(v: float) -> float:
    if v == -_INF:
        return -_HUGE
    return _up(v + _K * _EPS * abs(v) + 1e-300)


@njit(cache=True)
def _add(alo: float, ahi: float, blo: float, bhi: float) -> tuple[float, float]:
    return _dn(alo + blo), _up(ahi + bhi)


@njit(cache=True)
def _sub(alo: float, ahi: float, blo: float, bhi: float) -> tuple[float, float]:
    return _dn(alo - bhi), _up(ahi - blo)


@njit(cache=True)
def _mul(alo: float, ahi: float, blo: float, bhi: float) -> tuple[float, float]:
    p1, p2, p3, p4 = alo * blo, alo * bhi, ahi * blo, ahi * bhi
    if p1 != p1 or p2 != p2 or p3 != p3 or p4 != p4:
        if alo != alo or ahi != ahi or blo != blo or bhi != bhi:
            return -_INF, _INF  # an operand that is not a number encloses nothing: the whole line
    # a NaN product of numbers is 0 * inf, whose limit over the intervals is 0
    if p1 != p1:
        p1 = 0.0
    if p2 != p2:
        p2 = 0.0
    if p3 != p3:
        p3 = 0.0
    if p4 != p4:
        p4 = 0.0
    return _dn(min(min(p1, p2), min(p3, p4))), _up(max(max(p1, p2), max(p3, p4)))


@njit(cache=True)
def _pmul(a: float, blo: float, bhi: float) -> tuple[float, float]:
    """Point times interval."""
    if a != a or blo != blo or bhi != bhi:
        return -_INF, _INF
    if a >= 0.0:
        lo, hi = a * blo, a * bhi
    else:
        lo, hi = a * bhi, a * blo
    if lo != lo:
        lo = 0.0
    if hi != hi:
        hi = 0.0
    return _dn(lo), _up(hi)


@njit(cache=True)
def _sqr(alo: float, ahi: float) -> tuple[float, float]:
    a, b = alo * alo, ahi * ahi
    if alo <= 0.0 <= ahi:
        return 0.0, _up(max(a, b))
    return max(_dn(min(a, b)), 0.0), _up(max(a, b))


@njit(cache=True)
def _recip(alo: float, ahi: float) -> tuple[float, float]:
    if alo <= 0.0 <= ahi:
        return -_INF, _INF
    return _dn(1.0 / ahi), _up(1.0 / alo)


@njit(cache=True)
def _div(alo: float, ahi: float, blo: float, bhi: float) -> tuple[float, float]:
    """``a / b``; ``(-inf, inf)`` where ``b`` contains 0 (generated code refuses that first)."""
    rlo, rhi = _recip(blo, bhi)
    return _mul(alo, ahi, rlo, rhi)


@njit(cache=True)
def _exp(alo: float, ahi: float) -> tuple[float, float]:
    lo, hi = math.exp(alo), math.exp(ahi)
    lo = _HUGE if lo == _INF else max(_dn(lo - _K * _EPS * lo), 0.0)
    hi = _up(hi + _K * _EPS * hi)
    return lo, hi


@njit(cache=True)
def _log_pt(x: float, down: bool) -> float:
    if x <= 0.0:
        return -_INF
    v = math.log(x)
    m = _K * _EPS * abs(v) + 1e-300
    return _dn(v - m) if down else _up(v + m)


@njit(cache=True)
def _log(alo: float, ahi: float) -> tuple[float, float]:
    """``log`` of ``[alo, ahi]``; ``-inf`` below where ``alo <= 0`` (generated code refuses that first)."""
    return _log_pt(alo, True), _log_pt(ahi, False)


@njit(cache=True)
def _sqrt(alo: float, ahi: float) -> tuple[float, float]:
    """``sqrt`` of the non-negative part of ``[alo, ahi]`` (correctly rounded: one ulp)."""
    return max(_dn(math.sqrt(max(alo, 0.0))), 0.0), _up(math.sqrt(max(ahi, 0.0)))


@njit(cache=True)
def _trig(lo: float, hi: float, peak: float) -> tuple[float, float]:
    """cos (peak 0) or sin (peak pi/2) over [lo, hi], as intervals._periodic."""
    two_pi = 2.0 * math.pi
    pad = 4.0 * _EPS * max(abs(lo), abs(hi)) + 1e-300
    plo, phi = lo - pad, hi + pad
    if phi - plo >= two_pi:
        return -1.0, 1.0
    if peak == 0.0:
        a, b = math.cos(lo), math.cos(hi)
    else:
        a, b = math.sin(lo), math.sin(hi)
    vlo, vhi = min(a, b), max(a, b)
    vlo = max(_dn(vlo - _K * _EPS * max(abs(vlo), 1e-300) - 1e-300), -1.0)
    vhi = min(_up(vhi + _K * _EPS * max(abs(vhi), 1e-300) + 1e-300), 1.0)
    k_max = math.ceil((plo - peak) / two_pi)
    if peak + k_max * two_pi <= phi:
        vhi = 1.0
    k_min = math.ceil((plo - peak - math.pi) / two_pi)
    if peak + math.pi + k_min * two_pi <= phi:
        vlo = -1.0
    return vlo, vhi


@njit(cache=True)
def _sin(alo: float, ahi: float) -> tuple[float, float]:
    return _trig(alo, ahi, 0.5 * math.pi)


@njit(cache=True)
def _cos(alo: float, ahi: float) -> tuple[float, float]:
    return _trig(alo, ahi, 0.0)


@njit(cache=True)
def _tan_pole(alo: float, ahi: float) -> bool:
    """Whether ``[alo, ahi]`` may contain a pole ``pi/2 + k pi`` of ``tan`` (padded as
    :func:`_trig` pads a crest), or is not finite."""
    pad = 4.0 * _EPS * max(abs(alo), abs(ahi)) + 1e-300
    plo, phi = alo - pad, ahi + pad
    if not (math.isfinite(plo) and math.isfinite(phi)) or phi - plo >= math.pi:
        return True
    half = 0.5 * math.pi
    k = math.ceil((plo - half) / math.pi)
    return half + k * math.pi <= phi


@njit(cache=True)
def _tan(alo: float, ahi: float) -> tuple[float, float]:
    """``tan`` over an interval between two poles (generated code refuses one with a pole
    first, :func:`_tan_pole`): increasing there."""
    return _pad_dn(math.tan(alo)), _pad_up(math.tan(ahi))


@njit(cache=True)
def _tanh(alo: float, ahi: float) -> tuple[float, float]:
    return max(_pad_dn(math.tanh(alo)), -1.0), min(_pad_up(math.tanh(ahi)), 1.0)


@njit(cache=True)
def _atan(alo: float, ahi: float) -> tuple[float, float]:
    return max(_pad_dn(math.atan(alo)), -HALF_PI_HI), min(_pad_up(math.atan(ahi)), HALF_PI_HI)


@njit(cache=True)
def _abs(alo: float, ahi: float) -> tuple[float, float]:
    if alo <= 0.0 <= ahi:
        return 0.0, max(-alo, ahi)
    return min(abs(alo), abs(ahi)), max(abs(alo), abs(ahi))


@njit(cache=True)
def _sign(alo: float, ahi: float) -> tuple[float, float]:
    """``sign`` (the derivative of ``abs``): ``[-1, 1]`` where the interval meets 0, even
    ``[0, 0]``: at ``u = 0`` it stands for the one-sided derivatives of ``|u|``, and a
    derivative of ``|u(y)|`` that exists there can need either (``d2/dy2 |1 - cos(y)|`` at
    ``y = 0`` is ``sign * u'' = 1``, with ``u(0) = u'(0) = 0``)."""
    if alo > 0.0:
        return 1.0, 1.0
    if ahi < 0.0:
        return -1.0, -1.0
    return -1.0, 1.0


@njit(cache=True)
def _delta(alo: float, ahi: float) -> tuple[float, float]:
    """Dirac's delta (the second derivative of ``abs``, halved): 0 off the kink,
    unbounded on an interval that meets it, which the kernels read as a kink in the box."""
    if alo > 0.0 or ahi < 0.0:
        return 0.0, 0.0
    return -_INF, _INF


@njit(cache=True)
def _point_power(x: float, n: int) -> tuple[float, float]:
    """An enclosure of ``x^n`` (``n >= 1``) by binary powering: about ``2 log2(n)``
    outward-rounded interval products and squares (``x^100000000`` costs 40, not 10^8)."""
    lo, hi = 1.0, 1.0
    blo, bhi = x, x
    k = n
    while True:
        if k & 1:
            lo, hi = _mul(lo, hi, blo, bhi)
        k >>= 1
        if k == 0:
            return lo, hi
        blo, bhi = _sqr(blo, bhi)


@njit(cache=True)
def _ipow(alo: float, ahi: float, n: int) -> tuple[float, float]:
    """``[alo, ahi]^n`` for an integer ``n >= 0``: monotone for odd ``n``; for even ``n`` the
    smaller magnitude gives the lower end, 0 where the interval meets 0."""
    if n == 0:
        return 1.0, 1.0
    if n == 1:
        return alo, ahi
    if n == 2:
        return _sqr(alo, ahi)
    a_lo, a_hi = _point_power(alo, n)
    b_lo, b_hi = _point_power(ahi, n)
    if n % 2 == 1:
        return a_lo, b_hi
    if alo <= 0.0 <= ahi:
        return 0.0, max(a_hi, b_hi)
    if alo > 0.0:
        return max(a_lo, 0.0), b_hi
    return max(b_lo, 0.0), a_hi


@njit(cache=True)
def _rpow(alo: float, ahi: float, clo: float, chi: float) -> tuple[float, float]:
    """``a^c = exp(c log a)`` for ``a >= 0`` and a real ``c`` (``c > 0`` where ``a`` reaches
    0; generated code refuses the rest first).  The function is monotone in ``a`` for each
    ``c`` and in ``c`` for each ``a``, so its extremes over the box are at its corners."""
    v1, v2 = math.pow(alo, clo), math.pow(alo, chi)
    v3, v4 = math.pow(ahi, clo), math.pow(ahi, chi)
    lo = min(min(v1, v2), min(v3, v4))
    hi = max(max(v1, v2), max(v3, v4))
    return max(_pad_dn(lo), 0.0), _pad_up(hi)
