"""Certified Lipschitz bounds of the control law, the triggering threshold and Zeno bounds.

Over the trigger box ``Z = {x : |x_j - x_ij| <= d_j} x [t_i, t_i + d_t]`` the Jacobian of
``u(x, t) = -k eps(xi) g(x)^T grad rho(x)`` in ``z = (x, t)`` is (docs/concepts.md, "The certifier")::

    J_x = -k [ eps'(xi)/gamma * v grad_rho^T + eps * (g^T hess_rho + C) ],  v = g^T grad rho,
    J_t = -k * (gamma'/gamma) * v / (1 + xi),              C[:, j] = (dg/dx_j)^T grad rho.

Every factor is enclosed soundly in floating point (:mod:`stlverify.core.intervals`):

1. each predicate's value, gradient and Hessian by its own enclosure; ``rho`` by the
   monotonicity of the soft-min in each ``h_i`` (``rho`` in ``[softmin(h_lo), softmin(h_hi)]``);
   this proves ``-1 < xi < 0`` on all of ``Z`` or the box is refused;
2. the scalar factors in closed form from the ``xi`` range (``eps`` increasing, ``eps'`` convex
   with minimum 4 at -1/2, ``1/(1+xi)`` decreasing, ``gamma'/gamma`` monotone in t);
3. soft-max weights from the differences ``h_j - h_i``; ``grad rho`` and ``hess rho`` (pairwise
   form) in interval arithmetic; ``g`` and ``dg/dx`` from the plant's enclosures;
4. ``J`` in interval arithmetic, and ``L_z`` its exact interval inf-norm (max row sum of
   magnitudes), so ``||u(z) - u(z')||_inf <= L_z ||z - z'||_inf`` on the convex box.

:func:`certify` then searches the box size for the largest certified
``delta_i = min(delta_u / L_z, d_x, d_t)`` (``L_z`` is non-decreasing in the box), or, with
``aniso=True``, per-component thresholds ``delta_ij`` proportional to each component's speed
bound with ``sum_j mag(J_kj) delta_ij + mag(J_kt) delta_it <= delta_u`` for every row ``k``.
It never returns an uncertified number: where no box can be certified it raises
:class:`CertificationError` saying why.
"""

from __future__ import annotations

import dataclasses
import enum
import functools
import hashlib
import json
import math
import time
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..control.law import PhaseLaw
from ..core.errors import CertificationError, DomainError, OutsideFunnelError, RefusalReason, StlVerifyError
from ..core.validation import check_count
from ..core.intervals import (Interval, point_matmul, row_sum_max_up, scalar_add, scalar_div, scalar_down, scalar_exp,
                             scalar_log, scalar_mul, scalar_up)
from ..logic.predicates import Affine
from ..logic.semantics import SoftMin

__all__ = ["LawEnclosure", "Certificate", "Verdict", "enclose_law", "certify", "verify",
           "parse_certificate", "speed_bound", "velocity_bound", "zeno_bound", "CERT_SCHEMA", "enclose_refined", "BoxFailure", "NoBox"]

Array = NDArray[np.float64]
CERT_SCHEMA = 1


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
    return rho, grad, out - _hessian_covariance(w, grads) * eta, shared, float(eta)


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
def _hessian_covariance(w: Interval, grads: Interval) -> Interval:
    """``C = sum_{i<j} w_i w_j (g_i - g_j)(g_i - g_j)^T``, entry by entry, as the compiled
    kernel's ``_covariance``.  Where no leaf reads both ``a`` and ``b``, each pair adding to
    ``C_ab`` has one leaf reading ``a`` and the other ``b``, so ``C_ab = -(grad rho)_a (grad
    rho)_b`` (one product of sums: by subdistributivity no wider than the pairs' sum); the
    other entries are :func:`_shared_entry`'s."""
    reads = _nonzero(grads)  # (N, n)
    grad = (w[:, None] * grads).sum(axis=0)
    c = -(grad[:, None] * grad[None, :])
    lo, hi = c.lo.copy(), c.hi.copy()
    both = (reads.T.astype(np.int64) @ reads.astype(np.int64)) > 0
    for a, b in zip(*np.nonzero(np.triu(both))):
        e = _shared_entry(w, grads, reads, int(a), int(b))
        lo[a, b] = lo[b, a] = e.lo
        hi[a, b] = hi[b, a] = e.hi
    return Interval._new(lo, hi)


def _shared_entry(w: Interval, grads: Interval, reads: Array, a: int, b: int) -> Interval:
    """``C_ab`` where some leaf reads both ``a`` and ``b``, from the leaves ``U`` that read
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
def _compiled(law: PhaseLaw) -> Any:
    from ._kernel import compile_law

    return compile_law(law)


@functools.lru_cache(maxsize=64)
def _funnel_json(law: PhaseLaw) -> dict[str, float]:
    """``law.funnel_json()``, once per law (each certificate stores its own copy)."""
    return law.funnel_json()


@functools.lru_cache(maxsize=1)
def _kernel_module() -> Any:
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
        compiled = _compiled(law)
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


# -- the certificate -----------------------------------------------------------------------------
@dataclass(frozen=True, slots=True, eq=False)
class Certificate:
    """A certified threshold at ``z_i = (x_i, t_i)`` and everything needed to recheck it."""

    spec_sha256: str
    phase: int
    x: Array
    t: float
    box_lo: Array  # the certified box in x
    box_hi: Array
    t_hi: float  # the certified box in t is [t, t_hi]
    u_hat: Array
    lipschitz: float
    delta: float  # isotropic threshold (the min over components for aniso)
    delta_x: Array  # per-component thresholds (all equal to delta if isotropic)
    delta_t: float
    speed: Array  # v_ij: bounds of |x_j'| over the trigger region
    tau: float
    noise_bound: float
    seconds: float
    funnel: dict[str, float]
    design_state: Array
    #: the box's enclosure, or the function that computes it on first use (the compiled
    #: certificate needs only ``row_mag``; the enclosure is for the report)
    _enclosure: "LawEnclosure | Callable[[], LawEnclosure]" = field(repr=False)
    row_mag: Array = field(repr=False, default_factory=lambda: np.zeros((0, 0)))  # refined |J| bounds
    splits: int = 0
    tangent: bool = False
    aniso: bool = False  # one threshold per component (beyond the paper), else the paper's one

    @property
    def enclosure(self) -> LawEnclosure:
        """Every intermediate bound over the certified box (:class:`LawEnclosure`)."""
        got = self._enclosure
        if not isinstance(got, LawEnclosure):
            got = got()
            object.__setattr__(self, "_enclosure", got)
        return got

    def __reduce__(self) -> tuple[Any, ...]:
        self.enclosure  # computed first: the function that computes it on demand does not pickle
        return self.__class__, tuple(getattr(self, f.name) for f in dataclasses.fields(self))

    @property
    def method(self) -> str:
        """How it was certified, for people and the file: ``iso-interval``, ``aniso-interval-split2``..."""
        return (("aniso" if self.aniso else "iso") + "-interval" + (f"-split{self.splits}" if self.splits else "")
                + ("-tangent" if self.tangent else ""))

    def to_json(self) -> dict[str, Any]:
        return {
            "schema": CERT_SCHEMA,
            "kind": "stlverify-certificate",
            "spec_sha256": self.spec_sha256,
            "phase": self.phase,
            "z": {"x": self.x.tolist(), "t": self.t},
            "box": {"x_lo": self.box_lo.tolist(), "x_hi": self.box_hi.tolist(), "t_lo": self.t, "t_hi": self.t_hi},
            "u_hat": self.u_hat.tolist(),
            "lipschitz": self.lipschitz,
            "delta": self.delta,
            "delta_x": self.delta_x.tolist(),
            "delta_t": self.delta_t,
            "speed": self.speed.tolist(),
            "tau": self.tau,
            "noise_bound": self.noise_bound,
            "method": self.method,
            "seconds": self.seconds,
            "funnel": self.funnel,
            "design_state": self.design_state.tolist(),
            "bounds": self.enclosure.to_json(),
            "row_mag": self.row_mag.tolist(),
            "splits": self.splits,
            "tangent": self.tangent,
        }

    def dumps(self) -> str:
        return json.dumps(self.to_json(), indent=1)

    def digest(self) -> str:
        return hashlib.sha256(self.dumps().encode()).hexdigest()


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


def _point_magnitudes(law: PhaseLaw, x: Array, t: float, engine: str) -> Array:
    """``|J(z_i)|`` (m, n + 1), or an enclosure of it on the point box from the kernel.

    Either gives the search an upper end ``delta_u / L(z_i)`` of its bracket: enclosures are
    inclusion-isotone, so every box's ``L`` is at least the point box's.
    """
    if engine != "numpy":
        compiled = _compiled(law)
        if compiled is not None:
            from ._kernel import KernelStatus, enclose

            r = enclose(law, compiled, x, x, t, t)  # only |J| is needed: no LawEnclosure is built
            mag = _row_magnitudes(r) if r.status is KernelStatus.OK else None
            if mag is not None:
                return mag
    return np.abs(law.jacobian(x, t))


def zeno_bound(delta_x: Array, delta_t: float, speed: Array) -> float:
    """``tau_i = min(delta_t, min_j delta_j / v_j)``, rounded down: no trigger comes sooner.

    With one threshold ``delta`` for all components this is the paper's Lemma 2 bound
    ``delta min(1, 1 / v)`` with ``v = max_j v_j``.

    Parameters
    ----------
    delta_x : ndarray, shape (n,)
        The per-component thresholds ``delta_j``, in the state's units.
    delta_t : float
        The threshold in time, in seconds.
    speed : ndarray, shape (n,)
        Bounds ``v_j`` of ``|x_j'|`` over the trigger region (:func:`speed_bound`); a
        component with ``v_j = 0`` sets no limit.
    """
    with np.errstate(divide="ignore", over="ignore"):
        per_comp = np.where(speed > 0, delta_x / np.maximum(speed, 1e-300), np.inf)
    return math.nextafter(float(min(delta_t, float(per_comp.min()))), 0.0)


def _box(x: Array, d: Array) -> Interval:
    return Interval.around(x, d)


DEFAULT_SPLITS = 0
_THRESHOLD_MARGIN = 64 * np.finfo(float).eps
#: :func:`certify`'s default search settings (``max_evals``, ``rel_tol``), which the closed
#: loop's compiled update (:func:`stlverify.sim.loop._fused_update`) uses too
_MAX_EVALS, _REL_TOL = 24, 0.05


def certify(law: PhaseLaw, x: ArrayLike, t: float, *, delta_u: float, aniso: bool = False,
            noise_bound: float = 0.0, spec_sha256: str = "", phase: int = 1,
            design_state: ArrayLike | None = None, splits: int = DEFAULT_SPLITS, max_evals: int = _MAX_EVALS,
            rel_tol: float = _REL_TOL, scale_hint: float | None = None, tangent: bool = False,
            engine: str = "auto") -> Certificate:
    """The largest certified threshold at ``(x, t)`` that the box search finds.

    Parameters
    ----------
    law : PhaseLaw
    x : array_like, shape (n,)
    t : float
        Absolute time.
    delta_u : float
        The bound ``||u - u_hat||_inf <= delta_u`` to certify.
    aniso : bool
        Per-component thresholds (beyond the paper) instead of the paper's single one.
    noise_bound : float
        ``W`` with ``||w||_inf <= W``, for the Zeno bound.
    spec_sha256 : str
        The spec's digest, stored in the certificate so that :func:`verify` can tell it was
        made for that spec.
    phase : int
        The index (from 1) of the phase ``law`` belongs to, stored in the certificate.
    design_state : array_like, shape (n,), optional
        The state the phase's funnel was designed from (the spec's initial state for phase 1,
        the state at the switch for a later one), stored so that a recheck can design the
        same law again; ``x`` if not given.
    splits : int
        Bisections of the box per evaluation (the tighter, slower tier; 0 by default, see
        docs/benchmarks.md for the measured trade-off).
    max_evals : int
        The most scales the search evaluates (each one box, enclosed with ``splits``
        bisections).
    rel_tol : float
        The search stops once the best certified scale is within this fraction of the upper
        end of its bracket.
    scale_hint : float, optional
        Where to start the box search, e.g. the previous trigger's scale in a closed loop.
    tangent : bool
        The tangent bound on rho of :func:`enclose_law` for every box (numpy only, so it
        also sets the engine of the point evaluation to numpy).
    engine : {"auto", "numpy", "kernel"}
        The enclosure's implementation, as in :func:`enclose_law`.

    Raises
    ------
    CertificationError
        Outside the funnel, or where no positive box can be certified.
    """
    law_kernel = _compiled(law) if engine != "numpy" and not tangent else None
    kernel = _kernel_module() if law_kernel is not None else None  # JIT compilation is start-up, not certification
    check_count("max_evals", max_evals)
    started = time.perf_counter()
    xa = np.asarray(x, dtype=float)
    n = xa.size

    evaluate = functools.partial(_enclose_box, law, xa, t, splits, tangent, engine)

    def refused(reason: NoBox | None) -> CertificationError:
        return CertificationError(f"no box around the state at t = {t:g} can be certified: {reason}",
                                  RefusalReason.NO_BOX)

    def certificate(u_hat: Array, scale: float, box_scale: float, weights: Array, thresholds: Array,
                    box: tuple[Array, Array], mag: Array, speed: Array, lipschitz: float, tau: float,
                    enclosure: "LawEnclosure | Callable[[], LawEnclosure]") -> Certificate:
        return _certificate(law, xa, t, spec_sha256, phase, design_state, noise_bound, splits, tangent, aniso, started,
                            u_hat, scale, box_scale, weights, thresholds, box, mag, speed, lipschitz, tau, enclosure)

    compiled = law_kernel if splits <= 0 else None
    if compiled is not None:
        fused = kernel.certify_point(law, compiled, xa, float(t), delta_u, noise_bound, aniso, scale_hint, max_evals,
                                     rel_tol, _THRESHOLD_MARGIN)
        if fused is not None:  # the whole certificate in one compiled call; the report's enclosure on demand
            if not fused.found:
                raise refused(evaluate(fused.failed_at, fused.weights))  # type: ignore[arg-type]
            return _from_fused(law, xa, t, fused, spec_sha256, phase, design_state, noise_bound, splits, tangent,
                               aniso, engine, started)
    u_hat = _u_at_the_point(law, xa, float(t))
    j0 = _point_magnitudes(law, xa, float(t), "numpy" if tangent else engine)
    if not np.all(np.isfinite(j0)):
        raise _not_finite(t)
    weights, c0 = _search_weights(law, xa, u_hat, j0, delta_u, noise_bound, aniso)
    at = lambda c: evaluate(c, weights)  # noqa: E731
    if compiled is not None:
        best, reason = _compiled_search(law, compiled, xa, t, weights, c0, delta_u, scale_hint, max_evals, rel_tol, at)
    else:
        best, reason = _search_scale(at, weights, c0, delta_u, scale_hint, max_evals, rel_tol)
    if best is None:
        raise refused(reason)
    scale, box_scale, enc, mag = best
    thresholds = scale * weights
    speed = speed_bound(law, _box(xa, thresholds[:n]), u_hat, noise_bound)
    box = _box(xa, (box_scale * weights)[:n])
    return certificate(u_hat, scale, box_scale, weights, thresholds, (box.lo, box.hi), mag, speed,
                       row_sum_max_up(mag), zeno_bound(thresholds[:n], float(thresholds[n]), speed), enc)


def _certificate(law: PhaseLaw, xa: Array, t: float, spec_sha256: str, phase: int, design_state: ArrayLike | None,
                 noise_bound: float, splits: int, tangent: bool, aniso: bool, started: float, u_hat: Array,
                 scale: float, box_scale: float, weights: Array, thresholds: Array, box: tuple[Array, Array],
                 mag: Array, speed: Array, lipschitz: float, tau: float,
                 enclosure: "LawEnclosure | Callable[[], LawEnclosure]") -> Certificate:
    """The :class:`Certificate` of a search's result at ``(xa, t)``, ``started`` being when
    its certification started (``time.perf_counter``)."""
    n = xa.size
    # positionally, in the order of _CERTIFICATE_FIELDS (keywords cost 2 us more, at every update
    # of a closed loop; tests/test_certify.py holds that tuple to the class's fields)
    return Certificate(spec_sha256, phase, xa.copy(), float(t), box[0], box[1], float(t + box_scale * weights[n]),
                       u_hat, lipschitz, float(thresholds.min()) if aniso else float(scale), thresholds[:n].copy(),
                       float(thresholds[n]), speed, tau, float(noise_bound), time.perf_counter() - started,
                       dict(_funnel_json(law)), np.asarray(design_state if design_state is not None else xa, dtype=float),
                       enclosure, mag, splits, tangent, aniso)


#: :class:`Certificate`'s fields in the order :func:`_certificate` passes them
_CERTIFICATE_FIELDS = ("spec_sha256", "phase", "x", "t", "box_lo", "box_hi", "t_hi", "u_hat", "lipschitz", "delta",
                       "delta_x", "delta_t", "speed", "tau", "noise_bound", "seconds", "funnel", "design_state",
                       "_enclosure", "row_mag", "splits", "tangent", "aniso")


def _from_fused(law: PhaseLaw, xa: Array, t: float, fused: Any, spec_sha256: str, phase: int,
                design_state: ArrayLike | None, noise_bound: float, splits: int, tangent: bool, aniso: bool,
                engine: str, started: float) -> Certificate:
    """The certificate from the compiled call's result ``fused`` (a
    :class:`~stlverify.certificate._kernel.FusedCertificate` that found a box); its report's
    enclosure is computed on first use."""
    w = fused.weights
    enclosure = functools.partial(_enclosure_at, law, xa, t, splits, tangent, engine, fused.box_scale, w)
    return _certificate(law, xa, t, spec_sha256, phase, design_state, noise_bound, splits, tangent, aniso, started,
                        fused.u_hat, fused.scale, fused.box_scale, w, fused.thresholds, (fused.box_lo, fused.box_hi),
                        fused.row_mag, fused.speed, fused.lipschitz, fused.tau, enclosure)


def _fused_certificate(law: PhaseLaw, x: Array, t: float, fused: Any, noise_bound: float, aniso: bool,
                       started: float) -> Certificate:
    """:func:`certify`'s certificate from the compiled call's result ``fused``, with the
    closed loop's arguments (no spec digest, phase 1, no bisections, the default engine);
    for the closed loop's compiled update (:func:`stlverify.sim.loop._fused_update`), which
    certifies and scans in one call.  Its ``seconds`` include that call's scan."""
    return _from_fused(law, x, t, fused, "", 1, None, noise_bound, 0, False, aniso, "auto", started)


def _enclose_box(law: PhaseLaw, xa: Array, t: float, splits: int, tangent: bool, engine: str, c: float,
                 weights: Array) -> "tuple[LawEnclosure, Array] | NoBox":
    """The enclosure of the box ``xa +- c w[:n]`` x ``[t, t + c w[n]]`` (:func:`certify`'s
    search evaluates its scales with it)."""
    n = xa.size
    d = c * weights
    box = _box(xa, d[:n])
    return enclose_refined(law, box.lo, box.hi, t, t + d[n], splits=splits, weights=weights, tangent=tangent,
                           engine=engine)


def _enclosure_at(law: PhaseLaw, xa: Array, t: float, splits: int, tangent: bool, engine: str, c: float,
                  weights: Array) -> LawEnclosure:
    """The enclosure of the box of scale ``c`` that a compiled certificate certified."""
    return _enclosed(_enclose_box(law, xa, t, splits, tangent, engine, c, weights))


def _enclosed(got: "tuple[LawEnclosure, Array] | NoBox") -> LawEnclosure:
    """The enclosure of a box the compiled search certified (a :class:`NoBox` there would be
    the two implementations disagreeing)."""
    if isinstance(got, NoBox):  # pragma: no cover - the kernel and this module disagree
        raise RuntimeError(f"the compiled certificate's box fails when enclosed again: {got}")
    return got[0]


def _not_finite(t: float) -> CertificationError:
    return CertificationError(f"the law or its Jacobian is not finite at t = {t:g} (eps saturated or a kink)",
                              RefusalReason.NOT_FINITE)


def _u_at_the_point(law: PhaseLaw, x: Array, t: float) -> Array:
    """``u_hat = u(x, t)``; :class:`CertificationError` where it is undefined (outside the
    funnel) or not finite."""
    try:
        u_hat = law.u(x, t)
    except OutsideFunnelError as e:
        raise CertificationError(f"cannot certify at t = {t:g}: {e}", RefusalReason.OUTSIDE_FUNNEL) from None
    if not np.all(np.isfinite(u_hat)):
        raise _not_finite(t)
    return u_hat


def _search_weights(law: PhaseLaw, x: Array, u_hat: Array, j0: Array, delta_u: float, noise_bound: float,
                    aniso: bool) -> tuple[Array, float]:
    """The box's shape ``w`` (n + 1,), its half-widths being ``c w``, and the search's upper
    end ``c0 = delta_u / L`` at the point: all ones for the paper's single threshold."""
    n = x.size
    l0 = float(np.abs(j0).sum(axis=1).max())
    s0 = delta_u / l0 if l0 > 0 else 1.0
    if not aniso:
        return np.ones(n + 1), s0
    # weights: how fast each component moves, over a box of the isotropic scale
    w = speed_bound(law, _box(x, np.full(n, s0)), u_hat, noise_bound)
    # d_j = c v_j and d_t = c make every component reach its threshold at the same time c
    # (time moves at speed 1); the floor keeps a still component's threshold positive
    w = np.append(np.maximum(w, 1e-6 * max(float(w.max()), 1.0)), 1.0)
    weights = w / w.max()
    # with d_j = c w_j, row k needs c * sum_j M_kj w_j <= delta_u; start at the point value
    return weights, delta_u / max(float((np.abs(j0) * weights).sum(axis=1).max()), 1e-300)


def _compiled_search(law: PhaseLaw, compiled: Any, x: Array, t: float, weights: Array, c0: float, delta_u: float,
                     scale_hint: float | None, max_evals: int, rel_tol: float,
                     evaluate: Callable[[float], "tuple[LawEnclosure, Array] | NoBox"]
                     ) -> tuple[tuple[float, float, LawEnclosure, Array] | None, NoBox | None]:
    """:func:`_search_scale`'s answer from its compiled twin
    (:func:`stlverify.certificate._kernel.search`), which runs the same search on the
    kernel's enclosures without leaving compiled code; the chosen box (or, when none could
    be certified, the last that failed) is then enclosed once more here, for the
    certificate's factors or the failure's reason.  :func:`_search_scale` runs where the
    compiled search declines (a row of ``J`` longer than numpy's pairwise block)."""
    from . import _kernel

    got = _kernel.search(law, compiled, x, t, weights, c0, delta_u, scale_hint, max_evals, rel_tol,
                         _THRESHOLD_MARGIN)
    if got is None:
        return _search_scale(evaluate, weights, c0, delta_u, scale_hint, max_evals, rel_tol)
    found, scale, c, failed_at = got[:4]
    if not found:
        reason = evaluate(failed_at)
        if not isinstance(reason, NoBox):  # pragma: no cover - the two searches disagree
            raise RuntimeError(f"the compiled search failed the box of scale {failed_at!r}, which encloses")
        return None, reason
    enc = evaluate(c)
    if isinstance(enc, NoBox):  # pragma: no cover - the two searches disagree
        raise RuntimeError(f"the compiled search certified the box of scale {c!r}, which fails: {enc}")
    return (scale, c, *enc), None


def _search_scale(evaluate: Callable[[float], "tuple[LawEnclosure, Array] | NoBox"], weights: Array, c0: float,
                  delta_u: float, scale_hint: float | None, max_evals: int, rel_tol: float
                  ) -> tuple[tuple[float, float, LawEnclosure, Array] | None, NoBox | None]:
    """The largest certified scale the search finds: ``(certified, evaluated scale, enclosure,
    |J|)`` or ``None``, and the last box's failure.

    Each evaluation at scale c brackets the optimum s* (where s = delta_u / L(s)): with
    cap = delta_u / L(c), s* lies between c and cap, because L is non-decreasing in the box.
    The certified value there is min(c, cap); the search stops once it is within ``rel_tol``
    of the bracket."""
    best: tuple[float, float, LawEnclosure, Array] | None = None
    reason: NoBox | None = None
    lo_b, hi_b = 0.0, c0
    c = 0.7 * c0  # L(s) > L0 for every box, so s* < c0
    if scale_hint is not None and 0 < scale_hint < c0:
        c = scale_hint
    prev: tuple[float, float] | None = None  # (log c, g) of the last evaluation, g = log c - log cap
    for _ in range(max_evals):
        got = evaluate(c)
        if isinstance(got, NoBox):
            reason = got
            hi_b = min(hi_b, c)
            c = math.sqrt(lo_b * c) if lo_b > 0 else 0.25 * c
            prev = None
            continue
        enc, mag = got
        load = row_sum_max_up(mag * weights)
        # rounded down, with room for the rounding of the thresholds cap * w_j and of the
        # products M_kj * delta_j when the bound is rechecked
        cap = math.nextafter(delta_u / load * (1.0 - _THRESHOLD_MARGIN), 0.0)
        lo_b, hi_b = max(lo_b, min(c, cap)), min(hi_b, max(c, cap))
        if best is None or min(c, cap) > best[0]:
            best = (min(c, cap), c, enc, mag)
        if best[0] >= (1.0 - rel_tol) * hi_b:
            break
        # secant on g(log s) = log s - log cap(s), kept inside the bracket
        here = (math.log(c), math.log(c) - math.log(cap))
        nxt = math.log(cap)  # the fixed-point step, used until there are two points
        if prev is not None and here[1] != prev[1]:
            nxt = here[0] - here[1] * (here[0] - prev[0]) / (here[1] - prev[1])
        prev = here
        lo_l, hi_l = math.log(max(lo_b, 1e-300)), math.log(hi_b)
        if not (lo_l < nxt < hi_l) or lo_b == 0.0:
            nxt = 0.5 * (lo_l + hi_l) if lo_b > 0 else min(nxt, hi_l)
        c = math.exp(nxt)
    return best, reason


# -- rechecking a certificate ---------------------------------------------------------------------
@dataclass(frozen=True, slots=True)
class Verdict:
    holds: bool
    reasons: tuple[str, ...]


def _arr(data: dict[str, Any], key: str, n: int | None = None) -> Array:
    v = data.get(key)
    try:
        a = np.asarray(v, dtype=float)
    except (TypeError, ValueError):
        raise CertificationError(f"certificate field {key!r} is not a list of numbers") from None
    if a.ndim != 1 or (n is not None and a.size != n) or not np.all(np.isfinite(a)):
        raise CertificationError(f"certificate field {key!r} must hold {n if n is not None else 'some'} finite numbers")
    return a


def _matrix(data: dict[str, Any], key: str, where: str = "", *, finite: bool = True) -> Array:
    """An array of numbers of any shape (an enclosure's bound may be infinite, never NaN)."""
    try:
        a = np.asarray(data.get(key), dtype=float)
    except (TypeError, ValueError):
        raise CertificationError(f"certificate field {where + key!r} is not an array of numbers") from None
    if a.dtype != np.float64 or np.any(np.isnan(a)) or (finite and not np.all(np.isfinite(a))):
        raise CertificationError(f"certificate field {where + key!r} must hold {'finite ' if finite else ''}numbers")
    return a


def _num(data: dict[str, Any], key: str) -> float:
    v = data.get(key)
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise CertificationError(f"certificate field {key!r} must be a finite number, got {v!r}")
    return float(v)


def parse_certificate(data: object, n: int) -> dict[str, Any]:
    """Validate the JSON form of a certificate; raise :class:`CertificationError` if malformed.

    Parameters
    ----------
    data : object
        The decoded JSON (an object with ``"kind": "stlverify-certificate"``).
    n : int
        The dimension of the spec's state; every per-component field must have this length.

    Returns
    -------
    dict
        The fields :func:`verify` reads, vectors as arrays.
    """
    if not isinstance(data, dict) or data.get("kind") != "stlverify-certificate":
        raise CertificationError("not an stlverify certificate (no \"kind\": \"stlverify-certificate\")")
    if data.get("schema") != CERT_SCHEMA:
        raise CertificationError(f"certificate schema {data.get('schema')!r} is not the supported {CERT_SCHEMA}")
    for key in ("z", "box", "funnel"):
        if not isinstance(data.get(key), dict):
            raise CertificationError(f"certificate field {key!r} is missing or not an object")
    out = {
        "x": _arr(data["z"], "x", n), "t": _num(data["z"], "t"),
        "box_lo": _arr(data["box"], "x_lo", n), "box_hi": _arr(data["box"], "x_hi", n),
        "t_hi": _num(data["box"], "t_hi"), "u_hat": _arr(data, "u_hat"),
        "lipschitz": _num(data, "lipschitz"), "delta": _num(data, "delta"),
        "delta_x": _arr(data, "delta_x", n), "delta_t": _num(data, "delta_t"), "tau": _num(data, "tau"),
        "noise_bound": _num(data, "noise_bound"), "design_state": _arr(data, "design_state", n),
        "funnel": data["funnel"], "phase": data.get("phase"), "spec_sha256": data.get("spec_sha256"),
        "splits": data.get("splits", 0), "tangent": data.get("tangent", False),
    }
    out["row_mag"] = _matrix(data, "row_mag")
    out["speed"] = _arr(data, "speed", n)
    bounds = data.get("bounds")
    if not isinstance(bounds, dict):
        raise CertificationError("certificate field 'bounds' is missing or not an object")
    out["bounds"] = {}
    for name, iv in bounds.items():
        if not isinstance(iv, dict):
            raise CertificationError(f"certificate field 'bounds.{name}' must be an object with 'lo' and 'hi'")
        out["bounds"][name] = (_matrix(iv, "lo", f"bounds.{name}.", finite=False),
                               _matrix(iv, "hi", f"bounds.{name}.", finite=False))
    if not isinstance(out["tangent"], bool):
        raise CertificationError("certificate field 'tangent' must be true or false")
    if not isinstance(out["splits"], int) or isinstance(out["splits"], bool) or not 0 <= out["splits"] <= 64:
        raise CertificationError("certificate field 'splits' must be an integer from 0 to 64")
    if not isinstance(out["phase"], int) or isinstance(out["phase"], bool):
        raise CertificationError("certificate field 'phase' must be an integer")
    return out


def _weaker(name: str, stored: Array, recomputed: Array, side: str) -> list[str]:
    """Where ``stored`` claims more than ``recomputed`` supports: a lower end above the
    recomputed one (``side="lo"``) or an upper bound below it (``"hi"``); one reason naming
    the first such entry and how many there are."""
    if stored.shape != recomputed.shape:
        return [f"{name} has shape {stored.shape}, the recomputed bound {recomputed.shape}"]
    with np.errstate(invalid="ignore"):
        bad = stored > recomputed if side == "lo" else stored < recomputed
    if not np.any(bad):
        return []
    k = tuple(int(i) for i in np.argwhere(bad)[0])
    index = "".join(f"[{i}]" for i in k)
    word = "above the recomputed lower end" if side == "lo" else "below the recomputed bound"
    more = f" ({int(bad.sum())} entries)" if bad.sum() > 1 else ""
    return [f"{name}{index} = {float(stored[k]):.17g} is {word} {float(recomputed[k]):.17g}{more}"]


def _provenance_reasons(cert_sha256: str, cert_noise: float, cert_funnel: dict[str, Any], law: PhaseLaw,
                        spec_sha256: str, noise_bound: float | None) -> list[str]:
    """What of a certificate's provenance does not match the spec: its digest, the noise it
    assumes, and the funnel it was certified in (every certificate kind records them)."""
    reasons: list[str] = []
    if cert_sha256 != spec_sha256:
        reasons.append("the certificate was made for another spec (sha256 differs)")
    if noise_bound is not None and cert_noise < noise_bound:
        reasons.append(f"the certificate assumes noise up to {cert_noise:g}, less than the spec's {noise_bound:g}")
    mine = law.funnel_json()
    if any(not isinstance(cert_funnel.get(k), (int, float)) or float(cert_funnel[k]) != v for k, v in mine.items()):
        reasons.append("the funnel in the certificate is not the one the spec designs from its design_state")
    return reasons


def verify(cert: dict[str, Any], law: PhaseLaw, *, delta_u: float, spec_sha256: str,
           noise_bound: float | None = None) -> Verdict:
    """Recheck a parsed certificate from the spec's law and the stored box alone.

    The stored bounds are not trusted: the enclosure is recomputed on the stored box, and
    every claim must follow from the recomputed one: each stored enclosure (``bounds``)
    must contain the recomputed one, each stored magnitude (``row_mag``, ``speed``,
    ``lipschitz``) be at least the recomputed one, and ``delta``, the thresholds and
    ``tau`` follow from them.

    Parameters
    ----------
    cert : dict
        The certificate as :func:`parse_certificate` returns it.
    law : PhaseLaw
        The law the spec designs for the certificate's phase from its ``design_state``.
    delta_u : float
        The spec's bound on ``||u - u_hat||_inf``, which the thresholds must respect.
    spec_sha256 : str
        The spec's digest, which must equal the certificate's.
    noise_bound : float, optional
        The spec's ``W``, which the certificate's must cover; not checked if ``None``.

    Returns
    -------
    Verdict
        ``holds``, and a reason for every claim that does not follow.
    """
    reasons = _provenance_reasons(cert["spec_sha256"], cert["noise_bound"], cert["funnel"], law, spec_sha256,
                                  noise_bound)
    x, t = cert["x"], cert["t"]
    lo, hi = cert["box_lo"], cert["box_hi"]
    dx, dt = cert["delta_x"], cert["delta_t"]
    if not (np.all(lo <= x - dx) and np.all(x + dx <= hi) and t + dt <= cert["t_hi"] and np.all(dx > 0) and dt > 0):
        reasons.append("the trigger region is not inside the certified box (or a threshold is not positive)")
    steps = np.append(dx, dt)
    got = enclose_refined(law, lo, hi, t, cert["t_hi"], splits=cert["splits"], weights=steps / steps.max(),
                          tangent=cert["tangent"])
    if isinstance(got, NoBox):
        return Verdict(False, tuple(reasons + [f"the box cannot be certified: {got}"]))
    whole, mag = got
    reasons += _weaker("row_mag", cert["row_mag"], mag, "hi")
    for name, iv in whole.to_json().items():
        if name not in cert["bounds"]:
            reasons.append(f"bounds.{name} is missing")
            continue
        lo_s, hi_s = cert["bounds"][name]
        reasons += _weaker(f"bounds.{name}.lo", lo_s, np.asarray(iv["lo"], dtype=float), "lo")
        reasons += _weaker(f"bounds.{name}.hi", hi_s, np.asarray(iv["hi"], dtype=float), "hi")
    lz = row_sum_max_up(mag)
    if cert["lipschitz"] < lz:
        reasons.append(f"claimed L_z = {cert['lipschitz']:.6g} is below the recomputed bound {lz:.6g}")
    load = row_sum_max_up(mag * steps)
    if not load <= delta_u:
        reasons.append(f"the thresholds allow ||u - u_hat||_inf up to {load:.6g} > delta_u = {delta_u:g}")
    if cert["delta"] > float(min(dx.min(), dt)):
        reasons.append("claimed delta exceeds the per-component thresholds")
    try:
        u_hat = law.u(x, t)
    except OutsideFunnelError as e:
        return Verdict(False, tuple(reasons + [str(e)]))
    if u_hat.shape != cert["u_hat"].shape or not np.allclose(u_hat, cert["u_hat"], rtol=1e-9, atol=1e-12):
        reasons.append("u_hat is not u(x_i, t_i)")
    else:  # the speed bound is of the input the certificate holds: its own u_hat, shown to be u(x_i, t_i)
        u_hat = cert["u_hat"]
    region = Interval.around(x, dx)
    speed = speed_bound(law, region, u_hat, cert["noise_bound"])
    reasons += _weaker("speed", cert["speed"], speed, "hi")
    tau = zeno_bound(dx, dt, speed)
    if cert["tau"] > tau:
        reasons.append(f"claimed tau = {cert['tau']:.6g} exceeds the recomputed Zeno bound {tau:.6g}")
    return Verdict(not reasons, tuple(reasons))
