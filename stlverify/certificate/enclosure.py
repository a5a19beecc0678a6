"""The law's enclosure over a box: every factor of its Jacobian, and the plant's velocity.

Over the box ``Z = {x : |x_j - c_j| <= d_j} x [t_lo, t_hi]`` the Jacobian of
``u(x, t) = -eps(xi) (g(x) K)^T grad rho(x)`` in ``z = (x, t)`` is (docs/concepts.md, "The certifier")::

    J_x = -[ eps'(xi)/gamma * v grad_rho^T + eps * (g^T hess_rho + C) ],  v = (g K)^T grad rho,
    J_t = -(gamma'/gamma) * v / (1 + xi),              C[:, j] = (d(g K)/dx_j)^T grad rho.

Every factor is enclosed soundly in floating point (:mod:`stlverify.core.intervals`):

1. each predicate's value, gradient and Hessian by its own enclosure; ``rho`` by the
   monotonicity of the soft-min in each ``h_i`` (``rho`` in ``[softmin(h_lo), softmin(h_hi)]``);
   this proves ``-1 < xi < 0`` on all of ``Z`` or the box is refused (:class:`NoBox`);
2. the scalar factors in closed form from the ``xi`` range (``eps`` increasing, ``eps'`` convex
   with minimum 4 at -1/2, ``1/(1+xi)`` decreasing, ``gamma'/gamma`` monotone in t);
3. soft-max weights from the differences ``h_j - h_i``; ``grad rho`` and ``hess rho`` in
   interval arithmetic, the Hessian's covariance term entry by entry
   (:func:`_hessian_covariance`); ``g`` and ``dg/dx`` from the plant's enclosures;
4. ``J`` in interval arithmetic, and ``L_z`` its exact interval inf-norm (max row sum of
   magnitudes), so ``||u(z) - u(z')||_inf <= L_z ||z - z'||_inf`` on the convex box.

This module is the numpy reference; :mod:`stlverify.certificate._kernel` is its compiled
twin, which :func:`enclose_law` uses where it supports the law.  Both rules stand on it: the
paper's threshold (:mod:`stlverify.certificate.threshold`) and the first-order pieces
(:mod:`stlverify.certificate.path`).
"""

from __future__ import annotations

import enum
import functools
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..control.law import PhaseLaw
from ..core.errors import DomainError
from ..core.intervals import (Interval, point_matmul, row_sum_max_up, scalar_add, scalar_div, scalar_down, scalar_exp,
                             scalar_log, scalar_mul, scalar_up)
from ..logic.predicates import Affine
from ..logic.semantics import SoftMin

__all__ = ["BoxFailure", "NoBox", "LawEnclosure", "enclose_law", "enclose_refined", "velocity_bound", "speed_bound",
           "compiled_law", "kernel_module", "point_magnitudes"]

Array = NDArray[np.float64]


class BoxFailure(enum.Enum):
    """Why a box around the state has no certificate (the :class:`NoBox`'s message gives the
    numbers)."""

    GAMMA_NOT_POSITIVE = "gamma is not positive on the box"
    XI_MAY_REACH_ZERO = "xi may reach 0 on the box"
    XI_MAY_REACH_MINUS_ONE = "xi may reach -1 on the box"
    NEAR_AN_EDGE = "xi may come within the guard of a funnel edge on the box"
    KINK = "a predicate's kink lies in the box"
    UNBOUNDED = "an enclosure is unbounded on the box"
    OVERFLOW = "the predicted motion overflows a double"
    REMAINDER = "the first-order remainder exceeds its share of delta_u"
    DOMAIN = "an expression of the plant or a predicate is not defined on the box"
    OUTSIDE_DOMAIN = "the box leaves the plant's declared domain"
    TOO_SHORT = "the piece would be shorter than the resolution of time"


@dataclass(frozen=True, slots=True)
class NoBox:
    """A box that cannot be certified: the value an enclosure or a piece returns instead.

    Parameters
    ----------
    failure : BoxFailure
        Which kind, for callers to decide on.
    message : str
        Why, with the numbers, for people.
    """

    failure: BoxFailure
    message: str

    def __str__(self) -> str:
        return self.message


def _xi_reaches_zero(rho_max: float, rho_hi: float) -> NoBox:
    return NoBox(BoxFailure.XI_MAY_REACH_ZERO,
                 f"rho can reach rho_max = {rho_max:g} on the box (rho <= {rho_hi:.6g}): xi may reach 0")


def _xi_reaches_minus_one(xi_lo: float) -> NoBox:
    return NoBox(BoxFailure.XI_MAY_REACH_MINUS_ONE,
                 f"xi can reach -1 on the box (xi >= {xi_lo:.6g}): the state may touch the funnel's lower edge")


_GAMMA = NoBox(BoxFailure.GAMMA_NOT_POSITIVE, "gamma is not positive on the box")
_UNBOUNDED = NoBox(BoxFailure.UNBOUNDED, "the Jacobian enclosure is unbounded on the box")


# -- enclosures ------------------------------------------------------------------------------
def _softmin_enclosure(h: Array, eta: float) -> Interval:
    """Sound enclosure of ``-(1/eta) ln sum exp(-eta h_i)`` at the point ``h``."""
    m = float(np.min(h))
    s = ((Interval.point(h) - m) * (-eta)).exp().sum()
    return Interval.point(m) - s.log() / Interval.point(eta)


@functools.lru_cache(maxsize=64)
def _leaf_plan(rho: SoftMin) -> tuple[Array, Array, Array, tuple[int, ...]]:
    """Affine leaves stacked once (their enclosure is one matrix product); the rest by index."""
    aff = [i for i, p in enumerate(rho.leaves) if isinstance(p, Affine)]
    others = tuple(i for i in range(len(rho.leaves)) if i not in aff)
    n = rho.leaves[0].expr.n
    mat = np.array([rho.leaves[i].expr.matrix[0] for i in aff]).reshape(len(aff), n)
    shift = np.array([rho.leaves[i].expr.shift[0] for i in aff])
    return np.array(aff, dtype=np.intp), mat, shift, others


def _leaf_enclosures(rho: SoftMin, box: Interval) -> tuple[Interval, Interval, Interval]:
    """Values (N,), gradients (N, n) and Hessians (N, n, n) of every leaf over ``box``."""
    aff, mat, shift, others = _leaf_plan(rho)
    n_leaves, n = len(rho.leaves), box.shape[0]
    h_lo, h_hi = np.empty(n_leaves), np.empty(n_leaves)
    g_lo, g_hi = np.empty((n_leaves, n)), np.empty((n_leaves, n))
    hs_lo, hs_hi = np.zeros((n_leaves, n, n)), np.zeros((n_leaves, n, n))
    if aff.size:
        y = point_matmul(mat, box) + shift
        h_lo[aff], h_hi[aff] = y.lo, y.hi
        g_lo[aff], g_hi[aff] = mat, mat
    for i in others:
        e = rho.leaves[i].enclose(box)
        h_lo[i], h_hi[i] = e.value.lo, e.value.hi
        g_lo[i], g_hi[i] = e.gradient.lo, e.gradient.hi
        hs_lo[i], hs_hi[i] = e.hessian.lo, e.hessian.hi
    return Interval._new(h_lo, h_hi), Interval._new(g_lo, g_hi), Interval._new(hs_lo, hs_hi)


def _rho_enclosures(law: PhaseLaw, box: Interval) -> tuple[Interval, Interval, Interval, Array, float]:
    """``rho``, ``grad rho`` and ``hess rho`` over ``box``; ``shared[a, b]``, whether some leaf
    may depend on both ``a`` and ``b``; and ``rank_one``: outside the shared entries,
    ``hess rho = rank_one grad rho grad rho^T`` (``eta``, or 0 for a single leaf)."""
    eta = law.rho.eta
    h, grads, hess = _leaf_enclosures(law.rho, box)
    rho = Interval(_softmin_enclosure(h.lo, eta).lo, _softmin_enclosure(h.hi, eta).hi)
    n_leaves = h.shape[0]
    support = _nonzero(grads) | _nonzero(hess).any(axis=2)  # (N, n)
    shared = (support.T.astype(np.int64) @ support.astype(np.int64)) > 0
    if n_leaves == 1:
        return rho, grads[0], hess[0], shared, 0.0
    w = _weights(h, eta)
    grad = (w[:, None] * grads).sum(axis=0)
    out = (w[:, None, None] * hess).sum(axis=0)
    return rho, grad, out - _hessian_covariance(w, grads, grad, shared) * eta, shared, float(eta)


def _nonzero(iv: Interval) -> Array:
    """Where an enclosure is not exactly zero."""
    return (iv.lo != 0.0) | (iv.hi != 0.0)


def _weights(h: Interval, eta: float) -> Interval:
    """Soft-max weights ``w_i = 1 / sum_j exp(-eta (h_j - h_i))``, increasing in each difference."""
    n_leaves = h.shape[0]
    eye = np.eye(n_leaves, dtype=bool)
    diff = Interval(h.lo[None, :] - h.hi[:, None], h.hi[None, :] - h.lo[:, None]) + 0.0  # rounds outward
    diff = Interval(np.where(eye, 0.0, diff.lo), np.where(eye, 0.0, diff.hi))
    return (diff * (-eta)).exp().sum(axis=1).reciprocal().intersect(Interval(0.0, 1.0))


def _rho_range(law: PhaseLaw, box: Interval, rho: Interval, grad: Interval) -> Interval:
    """Tighten the monotone soft-min range of rho with two first-order bounds at the centre.

    Concavity: ``rho(x) <= rho(c) + grad rho(c) . (x - c)``, so the upper bound is
    ``rho(c) + |grad rho(c)| . r``; the mean-value form gives the lower bound
    ``rho(c) - sup |grad rho| . r``.  ``rho(c)`` and ``grad rho(c)`` are enclosed on the point
    box ``c``.  The monotone bound uses every leaf's extreme at once, which is loose when
    leaves move against each other (the two halves of a split band); these are not.
    """
    c = Interval.point(box.mid)
    r = Interval.point(box.rad)
    hc, gc_leaves, _ = _leaf_enclosures(law.rho, c)
    eta = law.rho.eta
    rc = Interval(_softmin_enclosure(hc.lo, eta).lo, _softmin_enclosure(hc.hi, eta).hi)
    if hc.shape[0] == 1:
        gc = gc_leaves[0]
    else:
        gc = (_weights(hc, eta)[:, None] * gc_leaves).sum(axis=0)
    upper = (rc + (Interval.point(gc.mag) * r).sum()).hi
    lower = (rc - (Interval.point(grad.mag) * r).sum()).lo
    return Interval(max(float(rho.lo), float(lower)), min(float(rho.hi), float(upper)))


# The terms of J and of hess rho, each a function named after what it is (the mutation
# tests replace them one at a time, from outside).
def _hessian_covariance(w: Interval, grads: Interval, grad: Interval, shared: Array) -> Interval:
    """``C = sum_{i<j} w_i w_j (g_i - g_j)(g_i - g_j)^T``, entry by entry, as the compiled
    kernel's ``_covariance``, from the weights, the leaves' gradients, ``grad rho = sum_i w_i
    g_i`` and ``shared`` (:func:`_rho_enclosures`).  Where no leaf depends on both ``a`` and
    ``b``, each pair adding to ``C_ab`` has one leaf reading ``a`` and the other ``b``, so
    ``C_ab = -(grad rho)_a (grad rho)_b`` (one product of sums: by subdistributivity no
    wider than the pairs' sum); the shared entries are :func:`_shared_entry`'s."""
    reads = _nonzero(grads)  # (N, n)
    c = -(grad[:, None] * grad[None, :])
    lo, hi = c.lo.copy(), c.hi.copy()
    for a, b in zip(*np.nonzero(np.triu(shared))):
        e = _shared_entry(w, grads, reads, int(a), int(b))
        lo[a, b] = lo[b, a] = e.lo
        hi[a, b] = hi[b, a] = e.hi
    return Interval._new(lo, hi)


def _shared_entry(w: Interval, grads: Interval, reads: Array, a: int, b: int) -> Interval:
    """``C_ab`` where some leaf may depend on both ``a`` and ``b``, from the leaves ``U`` that read
    either.  With ``X`` those of ``U`` that read both, ``Y_a``, ``Y_b`` those that read one and
    ``Z`` the rest, a pair adds only as: one of ``X`` and one of ``Z`` (``w_i g_ia g_ib sum_Z
    w``), both in ``U`` with one in ``X`` (pair by pair), or one of ``Y_a`` and one of ``Y_b``
    (``-(sum_{Y_a} w g_a)(sum_{Y_b} w g_b)``)."""
    u = np.flatnonzero(reads[:, a] | reads[:, b])
    x = reads[u, a] & reads[u, b]
    ga, gb, wu = grads[u, a], grads[u, b], w[u]
    rest = np.flatnonzero(~(reads[:, a] | reads[:, b]))
    z = w[rest].sum() if rest.size else Interval(0.0)
    own = ga.sqr() if a == b else ga * gb
    total = (wu[x] * own[x] * z).sum()
    iu, ju = np.triu_indices(u.size, k=1)
    keep = x[iu] | x[ju]
    iu, ju = iu[keep], ju[keep]
    if iu.size:
        da = ga[iu] - ga[ju]
        d = da.sqr() if a == b else da * (gb[iu] - gb[ju])
        total = total + (wu[iu] * wu[ju] * d).sum()
    if a != b:
        ya, yb = reads[u, a] & ~x, reads[u, b] & ~x
        if ya.any() and yb.any():
            total = total - (wu[ya] * ga[ya]).sum() * (wu[yb] * gb[yb]).sum()
    return total.intersect(Interval(0.0, np.inf)) if a == b else total


def _dg_term(dg: Interval, grad: Interval) -> Interval:
    """``C[:, j] = (dg/dx_j)^T grad rho``, shape (m, n)."""
    return (dg * grad[:, None, None]).sum(axis=0)


def _time_column(dlog: Interval, v: Interval, inv: Interval) -> Interval:
    """``J_t = -(gamma'/gamma) v / (1 + xi)`` with ``v = (g K)^T grad rho``, shape (m,)."""
    return -(dlog * v * inv)


@dataclass(frozen=True, slots=True, eq=False)
class LawEnclosure:
    """Every intermediate bound over one box, and ``L_z``."""

    rho: Interval
    xi: Interval
    gamma: Interval
    eps: Interval
    deps: Interval
    inv_1p_xi: Interval
    dlog_gamma: Interval
    grad_rho: Interval
    hess_rho: Interval
    g: Interval  # the law's input map g K (n, m), which is g itself for the paper's K = I
    #: its derivative: the whole (n, m, n), or the kernel's ``(values, col_off)`` with
    #: ``values`` (n, m, w) on each column's agent's coordinates from ``col_off[c]`` (:attr:`dg`)
    dg_source: Interval | tuple[Interval, Array]
    jacobian: Interval  # (m, n + 1), last column d/dt
    row_mag: Array  # (m, n + 1): upper bounds of |J_kj| over the box

    @property
    def dg(self) -> Interval:
        """``d(g K)/dx`` over the box, shape (n, m, n) (built from the agents' blocks where the
        kernel kept only those: for a team the whole is mostly zeros)."""
        if isinstance(self.dg_source, Interval):
            return self.dg_source
        values, col_off = self.dg_source
        n, m, w = values.lo.shape
        lo, hi = np.zeros((n, m, n)), np.zeros((n, m, n))
        for c in range(m):
            k = min(w, n - int(col_off[c]))
            lo[:, c, col_off[c]:col_off[c] + k] = values.lo[:, c, :k]
            hi[:, c, col_off[c]:col_off[c] + k] = values.hi[:, c, :k]
        return Interval._new(lo, hi)

    @property
    def lipschitz(self) -> float:
        """``L_z``: exact interval inf-norm, rounded up."""
        return row_sum_max_up(self.row_mag)

    def to_json(self) -> dict[str, Any]:
        out: dict[str, Any] = {}
        for name in ("rho", "xi", "gamma", "eps", "deps", "inv_1p_xi", "dlog_gamma", "grad_rho", "hess_rho",
                     "g", "dg", "jacobian"):
            iv = getattr(self, name)
            out[name] = {"lo": iv.lo.tolist(), "hi": iv.hi.tolist()}
        return out


# Scalar interval helpers on (lo, hi) pairs of Python floats (stlverify.core.intervals): the
# funnel factors are a few scalars, where numpy's per-call overhead would dominate.
_dn, _upf = scalar_down, scalar_up
_s_add, _s_mul, _s_div, _s_exp, _s_log = scalar_add, scalar_mul, scalar_div, scalar_exp, scalar_log


def _iv(a: tuple[float, float]) -> Interval:
    return Interval(a[0], a[1])


def _scalar_factors(law: PhaseLaw, rho: Interval, tau_lo: float, tau_hi: float) -> tuple[Interval, ...] | NoBox:
    f = law.funnel
    span = (f.gamma0, f.gamma0)
    span = _s_add(span, (-f.gamma_inf, -f.gamma_inf))
    decay = (-f.decay, -f.decay)

    def gamma_at(tau: float) -> tuple[tuple[float, float], tuple[float, float]]:
        ex = _s_mul(span, _s_exp(_s_mul(decay, (tau, tau))))
        return ex, _s_add(ex, (f.gamma_inf, f.gamma_inf))

    (ex0, g0), (ex1, g1) = gamma_at(tau_lo), gamma_at(tau_hi)
    gamma = (min(g0[0], g1[0]), max(g0[1], g1[1]))  # gamma is non-increasing in t
    if not gamma[0] > 0:
        return _GAMMA
    e = _s_add((float(rho.lo), float(rho.hi)), (-f.rho_max, -f.rho_max))
    if not e[1] < 0:
        return _xi_reaches_zero(f.rho_max, float(rho.hi))
    xi = _s_div(e, gamma)
    if not xi[0] > -1:
        return _xi_reaches_minus_one(xi[0])
    one_p = _s_add(xi, (1.0, 1.0))
    neg = (-xi[1], -xi[0])
    lp, ln = _s_log(one_p), _s_log(neg)
    eps = (_dn(lp[0] - ln[1]), _upf(lp[1] - ln[0]))  # eps is increasing: exact range up to rounding
    qa = _s_mul(_s_add((xi[0], xi[0]), (1.0, 1.0)), (-xi[0], -xi[0]))
    qb = _s_mul(_s_add((xi[1], xi[1]), (1.0, 1.0)), (-xi[1], -xi[1]))
    q_lo = min(qa[0], qb[0])  # q = (1 + xi)(-xi) is concave, max 1/4 at -1/2
    q_hi = 0.25 if xi[0] <= -0.5 <= xi[1] else max(qa[1], qb[1])
    deps = _s_div((1.0, 1.0), (q_lo, q_hi))
    inv = _s_div((1.0, 1.0), one_p)
    # gamma'/gamma = -l phi(t), phi = a e^{-lt} / (a e^{-lt} + b) non-increasing in t
    d0 = _s_div(_s_mul(ex0, decay), g0)
    d1 = _s_div(_s_mul(ex1, decay), g1)
    dlog = (min(d0[0], d1[0]), max(d0[1], d1[1]))
    return _iv(xi), _iv(gamma), _iv(eps), _iv(deps), _iv(inv), _iv(dlog)


@functools.lru_cache(maxsize=64)
def compiled_law(law: PhaseLaw) -> Any:
    """The law flattened for the compiled kernel (:func:`stlverify.certificate._kernel.compile_law`),
    once per law, or ``None`` where the kernel does not support its plant or predicates.

    Parameters
    ----------
    law : PhaseLaw
    """
    from ._kernel import compile_law

    return compile_law(law)


@functools.lru_cache(maxsize=1)
def kernel_module() -> Any:
    """:mod:`stlverify.certificate._kernel`, imported and compiled (or loaded from numba's
    cache) on first use, so numba stays out of start-up; cached afterwards (an import
    statement costs about 1.4 us, several times an update)."""
    from . import _kernel

    _kernel.ensure_compiled()
    return _kernel


def _row_magnitudes(r: Any) -> Array | None:
    """``|J|`` (m, n + 1) from the kernel's result ``r`` (``Interval.mag`` of its Jacobian), or
    ``None`` where a magnitude is not finite (the enclosure is unbounded)."""
    mag = np.maximum(np.abs(r.jac_lo), np.abs(r.jac_hi))
    return mag if np.all(np.isfinite(mag)) else None


def _kernel_enclosure(law: PhaseLaw, compiled: Any, box: Interval, t_lo: float, t_hi: float) -> LawEnclosure | NoBox:
    from ._kernel import KernelStatus, enclose

    r = enclose(law, compiled, box.lo, box.hi, t_lo, t_hi)
    if r.status is KernelStatus.XI_MAY_REACH_ZERO:
        return _xi_reaches_zero(law.funnel.rho_max, r.rho_hi)
    if r.status is KernelStatus.XI_MAY_REACH_MINUS_ONE:
        return _xi_reaches_minus_one(r.scalars[0])
    if r.status is KernelStatus.KINK:
        return _KINK
    if r.status is KernelStatus.GAMMA_NOT_POSITIVE:
        return _GAMMA
    if r.status is KernelStatus.OUTSIDE_DOMAIN:
        return _outside_domain(law, box)
    if r.status is KernelStatus.DOMAIN:  # the numpy path names the expression and the operation
        with np.errstate(all="ignore"):
            return _enclose_law(law, box, t_lo, t_hi, False)
    mag = _row_magnitudes(r)
    if mag is None:
        return _UNBOUNDED
    jac = Interval._new(r.jac_lo, r.jac_hi)
    iv, sc = Interval._new, r.scalars
    return LawEnclosure(iv(r.rho_lo, r.rho_hi), iv(sc[0], sc[1]), iv(sc[2], sc[3]), iv(sc[4], sc[5]),
                        iv(sc[6], sc[7]), iv(sc[8], sc[9]), iv(sc[10], sc[11]), iv(r.grad_lo, r.grad_hi),
                        iv(r.hess_lo, r.hess_hi), iv(r.g_lo, r.g_hi), (iv(r.dg_lo, r.dg_hi), compiled.col_off), jac,
                        mag)


_KINK = NoBox(BoxFailure.KINK,
              "the box meets a point where a predicate is not twice differentiable (a kink), so hess rho is unbounded")


def enclose_law(law: PhaseLaw, box: Interval, t_lo: float, t_hi: float, *,
                tangent: bool = False, engine: str = "auto") -> LawEnclosure | NoBox:
    """Enclose every factor of ``J`` over ``box x [t_lo, t_hi]`` (absolute times).

    Parameters
    ----------
    law : PhaseLaw
        The law whose Jacobian is enclosed.
    box : Interval, shape (n,)
        The box in x.
    t_lo, t_hi : float
        The box in t: absolute times, in seconds.
    tangent : bool
        Also bound the range of rho at the box centre by concavity (above) and the
        mean-value form (below); measured on the paper's phase 1 it narrows the ``L_z``
        ratio from 1.32 to 1.30 (median) for 26 % more time, so it is off by default.
    engine : {"auto", "numpy", "kernel"}
        ``"numpy"``: the reference implementation in this module; ``"kernel"``: the compiled
        twin in :mod:`stlverify.certificate._kernel`, about 40 times faster, which has no
        tangent bound; ``"auto"``: the kernel where it supports the law and no tangent bound
        is asked for, else numpy.

    Returns
    -------
    LawEnclosure or NoBox
        The enclosure, or a :class:`NoBox` saying why the box cannot be certified (``xi``
        may leave (-1, 0), or a predicate's kink lies in the box).

    Raises
    ------
    ValueError
        For an unknown ``engine``, or ``engine="kernel"`` with a law the kernel does not
        support.
    """
    if engine not in ("auto", "numpy", "kernel"):
        raise ValueError(f"engine={engine!r}: expected 'auto', 'numpy' or 'kernel'")
    if engine != "numpy" and not tangent:
        compiled = compiled_law(law)
        if compiled is not None:
            return _kernel_enclosure(law, compiled, box, t_lo, t_hi)
        if engine == "kernel":
            raise ValueError("the compiled kernel does not support this law's plant or predicates")
    with np.errstate(all="ignore"):
        return _enclose_law(law, box, t_lo, t_hi, tangent)


def _outside_domain(law: PhaseLaw, box: Interval) -> NoBox:
    from ..symbolic.model import box_text

    lo, hi = law.plant.domain  # type: ignore[misc]
    out = np.flatnonzero(~((box.lo >= lo) & (box.hi <= hi)))
    labels = [f"x[{j}]" for j in range(box.shape[0])]
    return NoBox(BoxFailure.OUTSIDE_DOMAIN,
                 "the box leaves the plant's domain, where its assumptions were checked ("
                 + box_text(tuple(labels[j] for j in out), box.lo[out], box.hi[out]) + "; the domain has "
                 + box_text(tuple(labels[j] for j in out), lo[out], hi[out]) + "): widen the domain")


def _enclose_law(law: PhaseLaw, box: Interval, t_lo: float, t_hi: float, tangent: bool) -> LawEnclosure | NoBox:
    domain = law.plant.domain
    if domain is not None and not (np.all(box.lo >= domain[0]) and np.all(box.hi <= domain[1])):
        return _outside_domain(law, box)
    try:
        return _enclose_law_in(law, box, t_lo, t_hi, tangent)
    except DomainError as e:
        return NoBox(BoxFailure.DOMAIN, str(e))


def _enclose_law_in(law: PhaseLaw, box: Interval, t_lo: float, t_hi: float, tangent: bool) -> LawEnclosure | NoBox:
    rho, grad, hess, shared, rank_one = _rho_enclosures(law, box)
    if tangent:
        rho = _rho_range(law, box, rho, grad)
    sc = _scalar_factors(law, rho, t_lo - law.start, t_hi - law.start)
    if isinstance(sc, NoBox):
        return sc
    xi, gamma, eps, deps, inv, dlog = sc
    if not (np.all(np.isfinite(hess.lo)) and np.all(np.isfinite(hess.hi))):
        return _KINK
    g, dg = law.enclose_input_map(box)  # g K and its derivative: K enters only here
    v = (g * grad[:, None]).sum(axis=0)  # (m,)
    gth = (g[:, :, None] * hess[:, None, :]).sum(axis=0)  # (m, n)
    c = _dg_term(dg, grad)
    jx = -((deps / gamma) * (v[:, None] * grad[None, :]) + eps * (gth + c))
    # where no leaf joins coordinate j to the rows of column k's input, H is rank one there
    # and C zero: J_kj = -(eps'/gamma + rank_one eps) v_k grad_j, as the kernel's _jacobian
    far = ~((_nonzero(g).T.astype(np.int64) @ shared.astype(np.int64)) > 0) & ~_nonzero(dg).any(axis=0)
    if far.any():
        one = -((deps / gamma + eps * rank_one) * (v[:, None] * grad[None, :]))
        jx = Interval._new(np.where(far, one.lo, jx.lo), np.where(far, one.hi, jx.hi))
    jt = _time_column(dlog, v, inv)
    jac = Interval(np.column_stack([jx.lo, jt.lo]), np.column_stack([jx.hi, jt.hi]))
    mag = jac.mag
    if not np.all(np.isfinite(mag)):
        return _UNBOUNDED
    return LawEnclosure(rho, xi, gamma, eps, deps, inv, dlog, grad, hess, g, dg, jac, mag)


def enclose_refined(law: PhaseLaw, lo: Array, hi: Array, t_lo: float, t_hi: float, *, splits: int,
                    weights: Array, tangent: bool = False, engine: str = "auto") -> tuple[LawEnclosure, Array] | NoBox:
    """Enclose over the box, then bisect ``splits`` times where it pays, for tighter magnitudes.

    The box ``[lo, hi] x [t_lo, t_hi]`` is partitioned greedily: the piece with the largest
    weighted load ``max_k sum_j M_kj w_j`` is cut in half along the column whose
    ``width x sum_k M_kj`` is largest.  Every partition gives a sound bound, the elementwise
    max of the pieces' magnitudes, so refining only tightens it.  Returns the enclosure of
    the whole box (for the report) and the refined magnitudes ``(m, n + 1)``, or the
    :class:`NoBox` of the whole box or of the first piece that cannot be certified.

    Parameters
    ----------
    law : PhaseLaw
        The law whose Jacobian is enclosed.
    lo, hi : ndarray, shape (n,)
        The box in x.
    t_lo, t_hi : float
        The box in t: absolute times, in seconds.
    splits : int
        How many bisections to make; 0 or less encloses the whole box only.
    weights : ndarray, shape (n + 1,)
        The weights ``w_j`` of a piece's load ``max_k sum_j M_kj w_j``, one per column of
        ``J`` (the last for t); the callers pass the shape of the threshold box.
    tangent : bool
        Passed to :func:`enclose_law` for every piece.
    engine : {"auto", "numpy", "kernel"}
        Passed to :func:`enclose_law` for every piece.
    """
    whole = enclose_law(law, Interval(lo, hi), t_lo, t_hi, tangent=tangent, engine=engine)
    if isinstance(whole, NoBox) or splits <= 0:
        return whole if isinstance(whole, NoBox) else (whole, whole.row_mag)
    pieces: list[tuple[float, Array, Array, Array]] = []  # (load, lo, hi, row_mag) with t as last coord

    def load(mag: Array) -> float:
        return float((mag * weights).sum(axis=1).max())

    zlo, zhi = np.append(lo, t_lo), np.append(hi, t_hi)
    pieces.append((load(whole.row_mag), zlo, zhi, whole.row_mag))
    for _ in range(splits):
        pieces.sort(key=lambda p: p[0])
        _, plo, phi, pmag = pieces.pop()
        j = int(np.argmax((phi - plo) * pmag.sum(axis=0)))
        cut = 0.5 * (plo[j] + phi[j])
        for a, b in ((plo[j], cut), (cut, phi[j])):
            qlo, qhi = plo.copy(), phi.copy()
            qlo[j], qhi[j] = a, b
            e = enclose_law(law, Interval(qlo[:-1], qhi[:-1]), float(qlo[-1]), float(qhi[-1]), tangent=tangent,
                            engine=engine)
            if isinstance(e, NoBox):
                return e
            pieces.append((load(e.row_mag), qlo, qhi, e.row_mag))
    return whole, np.maximum.reduce([p[3] for p in pieces])


def velocity_bound(law: PhaseLaw, box: Interval, u_hat: Array, noise_bound: float) -> Interval:
    """An enclosure (n,) of ``x' = f(x) + g(x) u_hat + w`` over ``box`` and ``||w||_inf <= W``:
    the compiled one (:mod:`stlverify.certificate._velocity`) where the plant is supported,
    else the plant's own.

    Parameters
    ----------
    law : PhaseLaw
        The law whose plant gives ``f`` and ``g``.
    box : Interval, shape (n,)
        The states.
    u_hat : ndarray, shape (m,)
        The held input.
    noise_bound : float
        ``W``: every component of the enclosure is widened by ``[-W, W]``.
    """
    from ._velocity import enclose_velocity

    got = enclose_velocity(law.plant, box.lo, box.hi, u_hat, noise_bound)
    if got is not None:
        return Interval._new(*got)
    xdot = law.plant.enclose_velocity(box, u_hat)
    return xdot + Interval(-noise_bound, noise_bound) if noise_bound else xdot  # adding 0 is exact


def speed_bound(law: PhaseLaw, box: Interval, u_hat: Array, noise_bound: float) -> Array:
    """``v_j >= sup |f_j(x) + (g(x) u_hat)_j| + W`` over ``box`` (the trigger region), from
    the same velocity enclosure as :func:`velocity_bound` (for the robot ``Rot(x3) (M u)``,
    whose heading alone is an interval; it used to be ``g(box) u``, which encloses every
    entry of ``g`` on its own and is looser).

    Parameters
    ----------
    law, box, u_hat, noise_bound
        As for :func:`velocity_bound` (``box`` is usually the trigger region
        ``|x_j - x_ij| <= delta_j``).

    Returns
    -------
    ndarray, shape (n,)
        The bounds ``v_j``, rounded up.
    """
    return np.nextafter(velocity_bound(law, box, u_hat, 0.0).mag + noise_bound, np.inf)  # rounded up


def point_magnitudes(law: PhaseLaw, x: Array, t: float, engine: str) -> Array:
    """``|J(z_i)|`` (m, n + 1), or an enclosure of it on the point box from the kernel.

    Either gives the search an upper end ``delta_u / L(z_i)`` of its bracket: enclosures are
    inclusion-isotone, so every box's ``L`` is at least the point box's.

    Parameters
    ----------
    law : PhaseLaw
    x : ndarray, shape (n,)
        The point.
    t : float
        Absolute time.
    engine : {"auto", "numpy", "kernel"}
        As for :func:`enclose_law`: ``"numpy"`` takes the law's own Jacobian at the point.
    """
    if engine != "numpy":
        compiled = compiled_law(law)
        if compiled is not None:
            from ._kernel import KernelStatus, enclose

            r = enclose(law, compiled, x, x, t, t)  # only |J| is needed: no LawEnclosure is built
            mag = _row_magnitudes(r) if r.status is KernelStatus.OK else None
            if mag is not None:
                return mag
    return np.abs(law.jacobian(x, t))
