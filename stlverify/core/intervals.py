"""Outward-rounded interval arithmetic on numpy arrays.

An :class:`Interval` holds two arrays ``lo <= hi`` of any common shape.  Every operation
returns an enclosure that is sound in IEEE double precision:

* correctly rounded operations (``+ - * / sqrt``) are widened by one ulp each way with
  ``nextafter``, which contains the exact result because round-to-nearest is off by at
  most half an ulp;
* sums and dot products of ``k`` terms are widened by the a-posteriori bound
  ``gamma_k * sum |terms| + k * tiny`` (Higham, Accuracy and Stability, 2nd ed., eq. 3.5,
  plus underflow), so the order numpy adds in does not matter;
* ``exp``, ``log``, ``sin`` and ``cos`` are not correctly rounded by libm; they are widened
  by ``TRANSCENDENTAL_ULPS`` ulps, a documented margin well above the error of glibc and
  numpy's SIMD kernels (at most 4 ulp).

The class is deliberately small: the certifier builds its bounds from these operations,
and tests check them against mpmath at higher precision.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Union

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["Interval", "TRANSCENDENTAL_ULPS", "point_matmul", "scalar_add", "scalar_mul", "scalar_div", "scalar_exp",
           "scalar_log", "scalar_trig", "scalar_down", "scalar_up", "sum_up", "row_sum_max_up"]

TRANSCENDENTAL_ULPS = 8
_U = np.finfo(float).eps / 2.0  # unit round-off
_TINY = np.finfo(float).smallest_subnormal
_INF = np.inf

Scalar = Union[float, int]


def _down(x: NDArray[np.float64]) -> NDArray[np.float64]:
    return np.nextafter(x, -_INF)


def _up(x: NDArray[np.float64]) -> NDArray[np.float64]:
    return np.nextafter(x, _INF)


def _down_ulps(x: NDArray[np.float64], k: int) -> NDArray[np.float64]:
    with np.errstate(invalid="ignore", over="ignore"):
        y = x - k * np.spacing(np.abs(x))
    return _down(np.where(np.isfinite(x), y, x))


def _up_ulps(x: NDArray[np.float64], k: int) -> NDArray[np.float64]:
    with np.errstate(invalid="ignore", over="ignore"):
        y = x + k * np.spacing(np.abs(x))
    return _up(np.where(np.isfinite(x), y, x))


def _gamma(k: int) -> float:
    ku = k * _U
    return float(_up(np.float64(ku / (1.0 - ku)))) if k > 0 else 0.0


@dataclass(frozen=True, slots=True, eq=False)
class Interval:
    """An array of closed intervals ``[lo, hi]``.

    Parameters
    ----------
    lo, hi : array_like
        Lower and upper bounds, broadcast to one shape; ``lo <= hi`` elementwise
        (``nan`` is not allowed; infinite bounds are).
    """

    lo: NDArray[np.float64]
    hi: NDArray[np.float64]

    def __init__(self, lo: ArrayLike, hi: ArrayLike | None = None) -> None:
        lo_a = np.asarray(lo, dtype=float)
        hi_a = lo_a if hi is None else np.asarray(hi, dtype=float)
        if lo_a.shape != hi_a.shape:
            lo_a, hi_a = np.broadcast_arrays(lo_a, hi_a)
        object.__setattr__(self, "lo", np.array(lo_a, dtype=float))
        object.__setattr__(self, "hi", np.array(hi_a, dtype=float))

    # -- construction ----------------------------------------------------------
    @classmethod
    def _new(cls, lo: NDArray[np.float64], hi: NDArray[np.float64]) -> "Interval":
        """Internal constructor for arrays already of one shape and dtype float (no copy)."""
        self = object.__new__(cls)
        object.__setattr__(self, "lo", np.asarray(lo))
        object.__setattr__(self, "hi", np.asarray(hi))
        return self

    @classmethod
    def point(cls, x: ArrayLike) -> "Interval":
        """The degenerate interval ``[x, x]``."""
        return cls(x, x)

    @classmethod
    def around(cls, centre: ArrayLike, radius: ArrayLike) -> "Interval":
        """The box ``centre +- radius``, rounded outward."""
        c = np.asarray(centre, dtype=float)
        r = np.asarray(radius, dtype=float)
        return cls._new(_down(c - r), _up(c + r))

    @classmethod
    def hull(cls, *parts: "Interval") -> "Interval":
        """Smallest interval containing all ``parts``."""
        lo = np.minimum.reduce([p.lo for p in parts])
        hi = np.maximum.reduce([p.hi for p in parts])
        return cls(lo, hi)

    # -- inspection ------------------------------------------------------------
    @property
    def shape(self) -> tuple[int, ...]:
        return self.lo.shape

    @property
    def mid(self) -> NDArray[np.float64]:
        return 0.5 * self.lo + 0.5 * self.hi

    @property
    def rad(self) -> NDArray[np.float64]:
        """A radius ``r`` with ``[lo, hi]`` inside ``mid +- r``."""
        m = self.mid
        return _up(np.maximum(self.hi - m, m - self.lo))

    @property
    def mag(self) -> NDArray[np.float64]:
        """Magnitude: the largest ``|x|`` over the interval."""
        return np.maximum(np.abs(self.lo), np.abs(self.hi))

    @property
    def mig(self) -> NDArray[np.float64]:
        """Mignitude: the smallest ``|x|`` over the interval."""
        return np.where((self.lo <= 0) & (self.hi >= 0), 0.0, np.minimum(np.abs(self.lo), np.abs(self.hi)))

    def contains(self, x: ArrayLike) -> NDArray[np.bool_]:
        """Elementwise ``lo <= x <= hi``."""
        xa = np.asarray(x, dtype=float)
        return (self.lo <= xa) & (xa <= self.hi)

    def __getitem__(self, key: object) -> "Interval":
        return Interval._new(self.lo[key], self.hi[key])  # type: ignore[index]

    def __len__(self) -> int:
        return len(self.lo)

    def __repr__(self) -> str:
        return f"Interval(lo={self.lo!r}, hi={self.hi!r})"

    # -- arithmetic --------------------------------------------------------------
    def __neg__(self) -> "Interval":
        return Interval._new(-self.hi, -self.lo)

    def __add__(self, other: "Interval | ArrayLike") -> "Interval":
        o = _as_interval(other)
        return Interval._new(_down(self.lo + o.lo), _up(self.hi + o.hi))

    __radd__ = __add__

    def __sub__(self, other: "Interval | ArrayLike") -> "Interval":
        o = _as_interval(other)
        return Interval._new(_down(self.lo - o.hi), _up(self.hi - o.lo))

    def __rsub__(self, other: "Interval | ArrayLike") -> "Interval":
        return _as_interval(other) - self

    def __mul__(self, other: "Interval | ArrayLike") -> "Interval":
        o = _as_interval(other)
        a, b, c, d = self.lo * o.lo, self.lo * o.hi, self.hi * o.lo, self.hi * o.hi
        lo = np.minimum(np.minimum(a, b), np.minimum(c, d))
        hi = np.maximum(np.maximum(a, b), np.maximum(c, d))
        if np.isnan(lo).any() or np.isnan(hi).any():
            # 0 * inf is nan; the true product of a zero bound with anything finite is 0.
            cands = np.stack(np.broadcast_arrays(a, b, c, d))
            cands = np.where(np.isnan(cands), 0.0, cands)
            lo, hi = cands.min(axis=0), cands.max(axis=0)
        return Interval._new(_down(lo), _up(hi))

    __rmul__ = __mul__

    def reciprocal(self) -> "Interval":
        """``1 / x``; ``[-inf, inf]`` where the interval contains zero."""
        straddles = (self.lo <= 0) & (self.hi >= 0)
        with np.errstate(divide="ignore"):
            lo = np.where(straddles, -_INF, _down(1.0 / self.hi))
            hi = np.where(straddles, _INF, _up(1.0 / self.lo))
        return Interval._new(lo, hi)

    def __truediv__(self, other: "Interval | ArrayLike") -> "Interval":
        return self * _as_interval(other).reciprocal()

    def __rtruediv__(self, other: "Interval | ArrayLike") -> "Interval":
        return _as_interval(other) * self.reciprocal()

    def sqr(self) -> "Interval":
        """``x**2`` (tighter than ``x * x``: no dependency loss)."""
        lo2 = self.lo * self.lo
        hi2 = self.hi * self.hi
        straddles = (self.lo <= 0) & (self.hi >= 0)
        lo = np.where(straddles, 0.0, _down(np.minimum(lo2, hi2)))
        return Interval._new(np.maximum(lo, 0.0), _up(np.maximum(lo2, hi2)))

    def sqrt(self) -> "Interval":
        """Square root of the non-negative part (``lo`` is clipped at 0)."""
        return Interval._new(np.maximum(_down(np.sqrt(np.maximum(self.lo, 0.0))), 0.0),
                        _up(np.sqrt(np.maximum(self.hi, 0.0))))

    def abs(self) -> "Interval":
        return Interval._new(self.mig, self.mag)

    def exp(self) -> "Interval":
        with np.errstate(over="ignore"):
            lo = np.maximum(_down_ulps(np.exp(self.lo), TRANSCENDENTAL_ULPS), 0.0)
            hi = _up_ulps(np.exp(self.hi), TRANSCENDENTAL_ULPS)
        return Interval._new(lo, hi)

    def log(self) -> "Interval":
        """Natural logarithm; ``-inf`` lower bound where ``lo <= 0``."""
        with np.errstate(divide="ignore", invalid="ignore"):
            lo = np.where(self.lo > 0, _down_ulps(np.log(np.maximum(self.lo, _TINY)), TRANSCENDENTAL_ULPS), -_INF)
            hi = np.where(self.hi > 0, _up_ulps(np.log(np.maximum(self.hi, _TINY)), TRANSCENDENTAL_ULPS), -_INF)
        return Interval._new(lo, hi)

    def cos(self) -> "Interval":
        return _periodic(self, np.cos, peak=0.0)

    def sin(self) -> "Interval":
        return _periodic(self, np.sin, peak=np.pi / 2)

    def sum(self, axis: int | None = None) -> "Interval":
        """Sum along ``axis`` with the a-posteriori rounding bound (:func:`sum_up` is its
        upper end alone)."""
        k = self.lo.size if axis is None else self.lo.shape[axis]
        g = _gamma(max(k - 1, 0))
        slo = self.lo.sum(axis=axis)
        shi = self.hi.sum(axis=axis)
        elo = g * np.abs(self.lo).sum(axis=axis) + k * _TINY
        ehi = g * np.abs(self.hi).sum(axis=axis) + k * _TINY
        return Interval._new(_down(slo - _up(elo)), _up(shi + _up(ehi)))

    def intersect(self, other: "Interval | ArrayLike") -> "Interval":
        """Intersection (the caller knows both contain the true value)."""
        o = _as_interval(other)
        return Interval._new(np.maximum(self.lo, o.lo), np.minimum(self.hi, o.hi))


def sum_up(x: NDArray[np.float64], axis: int | None = None) -> NDArray[np.float64]:
    """``Interval(x, x).sum(axis).hi``: an upper bound of the exact sum of the floats ``x``
    along ``axis``, without building the interval or its lower end.

    Parameters
    ----------
    x : ndarray of float
        The terms, of any shape (an ndarray: its ``size`` and ``shape`` are read).
    axis : int or None
        Axis to sum along; ``None`` sums every element.

    Returns
    -------
    ndarray or float
        ``x.sum(axis)`` raised by the a-posteriori rounding bound and one ulp: shape
        ``x.shape`` without ``axis``, a numpy scalar when ``axis`` is ``None``.
    """
    k = x.size if axis is None else x.shape[axis]
    e = _gamma(max(k - 1, 0)) * np.abs(x).sum(axis=axis) + k * _TINY
    return _up(x.sum(axis=axis) + _up(e))


def row_sum_max_up(m: NDArray[np.float64]) -> float:
    """``max_k sum_j m_kj``, rounded up: for the magnitudes ``|J|`` of an interval matrix
    (m, n), an upper bound of its induced infinity norm.

    Parameters
    ----------
    m : ndarray, shape (m, n)
        Non-negative floats (upper bounds of ``|J_kj|``).
    """
    return float(sum_up(np.asarray(m, dtype=float), axis=1).max())


def _as_interval(x: "Interval | ArrayLike") -> Interval:
    if isinstance(x, Interval):
        return x
    a = np.asarray(x, dtype=float)
    return Interval._new(a, a)


def _periodic(x: Interval, fn: "np.ufunc", *, peak: float) -> Interval:
    """Enclosure of ``cos`` (peak 0) or ``sin`` (peak pi/2) over ``x``.

    The function reaches +1 at ``peak + 2 k pi`` and -1 at ``peak + pi + 2 k pi``.  The
    membership tests are done on an interval padded by 4 ulps of its bounds, so a crest
    that floating point puts just outside is still counted (which only widens the result).
    """
    two_pi = 2.0 * np.pi
    with np.errstate(invalid="ignore"):
        pad = 4 * np.spacing(np.maximum(np.abs(x.lo), np.abs(x.hi))) + 1e-300
        lo = x.lo - pad
        hi = x.hi + pad
        wide = ~np.isfinite(lo) | ~np.isfinite(hi) | (hi - lo >= two_pi)
        lo_f = np.where(wide, 0.0, lo)
        hi_f = np.where(wide, 0.0, hi)
        k_max = np.ceil((lo_f - peak) / two_pi)
        has_max = peak + k_max * two_pi <= hi_f
        k_min = np.ceil((lo_f - peak - np.pi) / two_pi)
        has_min = peak + np.pi + k_min * two_pi <= hi_f
        a = fn(np.where(wide, 0.0, x.lo))
        b = fn(np.where(wide, 0.0, x.hi))
    vlo = _down_ulps(np.minimum(a, b), TRANSCENDENTAL_ULPS)
    vhi = _up_ulps(np.maximum(a, b), TRANSCENDENTAL_ULPS)
    vlo = np.where(has_min | wide, -1.0, np.maximum(vlo, -1.0))
    vhi = np.where(has_max | wide, 1.0, np.minimum(vhi, 1.0))
    return Interval._new(vlo, vhi)


def point_matmul(a: ArrayLike, x: Interval) -> Interval:
    """Enclosure of ``a @ x`` for a float matrix ``a`` and an interval vector or matrix.

    Midpoint-radius form: ``a @ mid +- (|a| @ rad + rounding)``, exact up to the rounding
    term for a point matrix, which is the case for every plant and predicate matrix here.

    Parameters
    ----------
    a : array_like, shape (m, k)
    x : Interval, shape (k,) or (k, p)
    """
    am = np.asarray(a, dtype=float)
    k = am.shape[-1]
    lo, hi = x.lo, x.hi
    lo_open, hi_open = ~np.isfinite(lo), ~np.isfinite(hi)
    if lo_open.any() or hi_open.any():
        # A bound that is not finite (infinite, or NaN from an overflow upstream: nothing is
        # known on that side) reaches the output through every non-zero coefficient; the
        # finite bounds are enclosed as usual after the others are set aside.  (Testing
        # ``lo == -inf`` instead missed a lower bound of +inf or NaN, from a predicted state
        # that overflowed, and recursed without end: found by the thorough soundness suite.)
        pos, neg = (am > 0).astype(float), (am < 0).astype(float)
        lo_inf, hi_inf = lo_open.astype(float), hi_open.astype(float)
        out_lo_inf = (pos @ lo_inf + neg @ hi_inf) > 0
        out_hi_inf = (pos @ hi_inf + neg @ lo_inf) > 0
        lo_f = np.where(lo_open, np.where(hi_open, 0.0, hi), lo)
        hi_f = np.where(hi_open, np.where(lo_open, 0.0, lo), hi)
        inner = point_matmul(am, Interval(lo_f, hi_f))
        return Interval._new(np.where(out_lo_inf, -_INF, inner.lo), np.where(out_hi_inf, _INF, inner.hi))
    m = x.mid
    r = x.rad
    centre = am @ m
    absa = np.abs(am)
    radius = absa @ r
    err = _gamma(k + 1) * (absa @ np.abs(m) + radius) + (k + 1) * _TINY
    total = _up(_up(radius) + _up(err))
    return Interval._new(_down(centre - total), _up(centre + total))


# -- scalar intervals: (lo, hi) pairs of Python floats, for the few-scalar hot paths where
# numpy's per-call overhead would dominate.  Rounding as above: one ulp outward per correctly
# rounded operation, TRANSCENDENTAL_ULPS for exp, log, sin and cos.
def scalar_down(v: float) -> float:
    """The next float below ``v`` (``-inf`` stays ``-inf``): one ulp of outward rounding.

    Parameters
    ----------
    v : float
        A correctly rounded result to widen downward.
    """
    return math.nextafter(v, -math.inf)


def scalar_up(v: float) -> float:
    """The next float above ``v`` (``inf`` stays ``inf``): one ulp of outward rounding.

    Parameters
    ----------
    v : float
        A correctly rounded result to widen upward.
    """
    return math.nextafter(v, math.inf)


def scalar_add(a: tuple[float, float], b: tuple[float, float]) -> tuple[float, float]:
    """Enclosure ``(lo, hi)`` of ``a + b``, rounded outward by one ulp each way.

    Parameters
    ----------
    a, b : tuple of float
        Scalar intervals ``(lo, hi)`` with ``lo <= hi``.
    """
    return scalar_down(a[0] + b[0]), scalar_up(a[1] + b[1])


def scalar_mul(a: tuple[float, float], b: tuple[float, float]) -> tuple[float, float]:
    """Enclosure ``(lo, hi)`` of ``a * b``: the extreme products of the bounds, rounded outward by one ulp.

    Parameters
    ----------
    a, b : tuple of float
        Scalar intervals ``(lo, hi)`` with ``lo <= hi``, expected finite: a zero bound times an
        infinite one is a ``nan`` product, and the result then depends on where it falls among
        the four (``Interval.__mul__`` counts it as 0; this does not).
    """
    c = (a[0] * b[0], a[0] * b[1], a[1] * b[0], a[1] * b[1])
    return scalar_down(min(c)), scalar_up(max(c))


def scalar_div(a: tuple[float, float], b: tuple[float, float]) -> tuple[float, float]:
    """Enclosure ``(lo, hi)`` of ``a / b``; ``(-inf, inf)`` when ``b`` contains zero.

    Computed as ``a * [1 / b_hi, 1 / b_lo]`` with the reciprocal rounded outward.

    Parameters
    ----------
    a : tuple of float
        The dividend, a scalar interval ``(lo, hi)`` with ``lo <= hi``.
    b : tuple of float
        The divisor, a scalar interval ``(lo, hi)`` with ``lo <= hi``.
    """
    if b[0] <= 0.0 <= b[1]:
        return -math.inf, math.inf
    return scalar_mul(a, (scalar_down(1.0 / b[1]), scalar_up(1.0 / b[0])))


def scalar_exp(a: tuple[float, float]) -> tuple[float, float]:
    """Enclosure ``(lo, hi)`` of ``exp(a)``, widened by ``TRANSCENDENTAL_ULPS`` ulps each way (``lo >= 0``).

    Parameters
    ----------
    a : tuple of float
        A scalar interval ``(lo, hi)`` with ``lo <= hi``.

    Raises
    ------
    OverflowError
        From :func:`math.exp`, when a finite bound is above about 709.78 (``exp`` of it is
        not a finite float); an infinite upper bound gives ``hi = inf``.
    """
    k = TRANSCENDENTAL_ULPS
    lo, hi = math.exp(a[0]), math.exp(a[1])
    return max(scalar_down(lo - k * math.ulp(lo)), 0.0), scalar_up(hi + k * math.ulp(hi))


def scalar_log(a: tuple[float, float]) -> tuple[float, float]:
    """Enclosure ``(lo, hi)`` of the natural logarithm of ``a``, widened by ``TRANSCENDENTAL_ULPS`` ulps each way.

    A bound ``<= 0`` maps to ``-inf`` (so ``lo = -inf`` where ``a`` reaches zero).

    Parameters
    ----------
    a : tuple of float
        A scalar interval ``(lo, hi)`` with ``lo <= hi``.
    """
    k = TRANSCENDENTAL_ULPS
    lo = math.log(a[0]) if a[0] > 0 else -math.inf
    hi = math.log(a[1]) if a[1] > 0 else -math.inf
    return ((scalar_down(lo - k * math.ulp(lo)) if math.isfinite(lo) else lo),
            (scalar_up(hi + k * math.ulp(hi)) if math.isfinite(hi) else hi))


def scalar_trig(lo: float, hi: float, peak: float) -> tuple[float, float]:
    """``cos`` (``peak = 0``) or ``sin`` (``peak = pi/2``) over ``[lo, hi]``, as :func:`_periodic`.

    Parameters
    ----------
    lo, hi : float
        Bounds of the argument, in radians, ``lo <= hi``.  An infinite bound, or a width of
        about ``2 pi`` or more (measured after padding by a few ulps), gives ``(-1.0, 1.0)``.
    peak : float
        Where the function reaches +1: ``0.0`` selects ``cos``, any other value ``sin``, so
        pass exactly ``0.0`` or ``pi / 2`` (other values would misplace the crests).

    Returns
    -------
    tuple of float
        ``(lo, hi)`` enclosing the function over the interval, within ``[-1, 1]``.
    """
    two_pi = 2.0 * math.pi
    pad = 4.0 * math.ulp(max(abs(lo), abs(hi))) + 1e-300
    plo, phi = lo - pad, hi + pad
    if not (math.isfinite(plo) and math.isfinite(phi)) or phi - plo >= two_pi:
        return -1.0, 1.0
    fn = math.cos if peak == 0.0 else math.sin
    a, b = fn(lo), fn(hi)
    k = TRANSCENDENTAL_ULPS
    vlo, vhi = min(a, b), max(a, b)
    vlo = max(scalar_down(vlo - k * math.ulp(vlo)), -1.0)
    vhi = min(scalar_up(vhi + k * math.ulp(vhi)), 1.0)
    if peak + math.ceil((plo - peak) / two_pi) * two_pi <= phi:
        vhi = 1.0
    if peak + math.pi + math.ceil((plo - peak - math.pi) / two_pi) * two_pi <= phi:
        vlo = -1.0
    return vlo, vhi
