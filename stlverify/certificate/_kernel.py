"""A compiled (numba) twin of :func:`stlverify.certificate.enclosure.enclose_law`.

The numpy implementation in :mod:`stlverify.certificate.threshold` is the reference: readable, and the
one every test of the bound was first written against.  This module computes the same
enclosure with scalar interval arithmetic in one compiled function, because the numpy
version spends its time in about 150 calls on tiny arrays per bound.  Rounding: every
operation is widened outward with ``nextafter`` (one ulp for ``+ - * / sqrt``,
``TRANSCENDENTAL_ULPS`` ulps for ``exp log sin cos``), sums are accumulated one rounded
addition at a time, so no a-posteriori error term is needed.

The threshold rule's search over box sizes runs here too (:func:`search`): each of its up
to 24 enclosures costs about 40 microseconds of Python around 20 of kernel when called from
:func:`stlverify.certificate.threshold._search_scale`, and next to a funnel edge every
update uses all 24.  The compiled loop makes the same decisions from the same floats (its
row sums are numpy's pairwise sums, :func:`_numpy_sum`).

Supported: the four predicate kinds, and plants made of single integrators, linear plants
(constant ``g``) and omnidirectional robots, alone or stacked.  :func:`compile_law` returns
``None`` for anything else and the caller falls back to numpy.

The mutation tests plant faults in a patched copy of this file
(``properties/kernel_mutants.py``), so the kernel carries no switch for them.
"""

from __future__ import annotations

import enum
import functools
import math
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np
from numba import njit

from ..control.law import PhaseLaw
from ..core import _rounding as _rounding_module
from ..core._numba_cache import depend_on
from ..core._rounding import _HUGE, _dn, _exp, _log_pt, _mul, _pmul, _recip, _sqr, _trig, _up
from ..core.intervals import TRANSCENDENTAL_ULPS, Interval, point_matmul
from ..control.plants import LinearDrift, Omnidirectional, Plant, SingleIntegrator, Stack
from ..control.expression_plant import ExpressionPlant, _expression_block_arrays
from ..logic import _softmin as _softmin_module
from ..logic._softmin import AFFINE, BALL, BAND, EXPRESSION, SQUARED_BALL, pack
from ..logic._softmin import evaluate as _rho_at
from ..logic import semantics as _semantics_module
from ..logic.predicates import Affine, Ball, Band, ExprPredicate, SquaredBall
from ..symbolic._calls import call_interval, call_point

__all__ = ["CompiledLaw", "compile_law", "enclose", "search", "certify_point", "FusedCertificate", "ensure_compiled",
           "KernelStatus", "KernelResult", "VelocityBlocks", "velocity_blocks"]


class KernelStatus(enum.IntEnum):
    """How the compiled kernel ended (it returns the integer; :func:`enclose` this enum)."""

    OK = 0
    XI_MAY_REACH_ZERO = 1  # rho can reach rho_max on the box
    XI_MAY_REACH_MINUS_ONE = 2  # xi can reach -1 on the box
    KINK = 3  # a predicate's kink lies in the box: hess rho unbounded
    GAMMA_NOT_POSITIVE = 4
    DOMAIN = 5  # an expression (a predicate's or the plant's) is not defined on the box
    OUTSIDE_DOMAIN = 6  # the box leaves the plant's declared domain


class KernelResult(NamedTuple):
    """The kernel's enclosure of the law's factors over a box, by name (lo/hi pairs)."""

    status: KernelStatus
    rho_lo: float
    rho_hi: float
    grad_lo: np.ndarray  # (n,)
    grad_hi: np.ndarray
    hess_lo: np.ndarray  # (n, n)
    hess_hi: np.ndarray
    jac_lo: np.ndarray  # (m, n + 1)
    jac_hi: np.ndarray
    scalars: np.ndarray  # (12,): lo, hi of xi, gamma, eps, eps', 1 / (1 + xi), gamma' / gamma
    g_lo: np.ndarray  # (n, m): g K
    g_hi: np.ndarray
    dg_lo: np.ndarray  # (n, m, largest agent): d(g K)_ic / dx_(col_off[c] + q), :func:`_input_map`
    dg_hi: np.ndarray

_K = float(TRANSCENDENTAL_ULPS)
_EPS = float(np.finfo(float).eps)
_INF = math.inf


@njit(cache=True)
def _softmin_bound(h: np.ndarray, eta: float, upper: bool) -> float:
    m = h.min()
    slo, shi = 0.0, 0.0
    for v in h:
        dlo, dhi = _pmul(-eta, _dn(v - m), _up(v - m))
        elo, ehi = _exp(dlo, dhi)
        slo, shi = _dn(slo + elo), _up(shi + ehi)
    llo, lhi = _log_pt(slo, True), _log_pt(shi, False)
    ilo, ihi = _recip(eta, eta)
    qlo, qhi = _mul(llo, lhi, ilo, ihi)
    return _up(m - qlo) if upper else _dn(m - qhi)


@njit(cache=True)
def _supports(n, dims, mats):
    """Each leaf's support: the coordinates its affine map reads, ``sup[k, :ns[k]]`` in
    increasing order (a team's predicate reads one robot or two, so the leaves' gradients
    and Hessians are kept on their supports, not over the whole state)."""
    nl = dims.size
    ns = np.zeros(nl, dtype=np.int64)
    for k in range(nl):
        for j in range(n):
            for r in range(dims[k]):
                if mats[k, r, j] != 0.0:
                    ns[k] += 1
                    break
    width = 1
    for k in range(nl):
        width = max(width, ns[k])
    sup = np.zeros((nl, width), dtype=np.int64)
    for k in range(nl):
        q = 0
        for j in range(n):
            for r in range(dims[k]):
                if mats[k, r, j] != 0.0:
                    sup[k, q] = j
                    q += 1
                    break
    return ns, sup


@njit(cache=True)
def _leaf_bounds(blo, bhi, kinds, dims, mats, shifts, params, ex):
    """Each leaf predicate's value, gradient and Hessian over the box [blo, bhi], the last
    two on the leaf's support (:func:`_supports`): ``g[k, a]`` is the derivative along
    coordinate ``sup[k, a]``.  The status is 0, or :attr:`KernelStatus.DOMAIN` where an
    expression leaf is not defined on the box."""
    n = blo.size
    nl = kinds.size
    ns, sup = _supports(n, dims, mats)
    width = sup.shape[1]
    h_lo = np.empty(nl)
    h_hi = np.empty(nl)
    g_lo = np.zeros((nl, width))
    g_hi = np.zeros((nl, width))
    H_lo = np.zeros((nl, width, width))
    H_hi = np.zeros((nl, width, width))
    ylo = np.empty(mats.shape[1])
    yhi = np.empty(mats.shape[1])
    dylo = np.empty(mats.shape[1])
    dyhi = np.empty(mats.shape[1])
    d2lo = np.zeros((mats.shape[1], mats.shape[1]))
    d2hi = np.zeros((mats.shape[1], mats.shape[1]))
    for k in range(nl):
        d = dims[k]
        for r in range(d):
            lo, hi = shifts[k, r], shifts[k, r]
            for q in range(ns[k]):
                j = sup[k, q]
                a = mats[k, r, j]
                if a != 0.0:
                    plo, phi = _pmul(a, blo[j], bhi[j])
                    lo, hi = _dn(lo + plo), _up(hi + phi)
            ylo[r], yhi[r] = lo, hi
        for r in range(d):
            for s in range(d):
                d2lo[r, s] = 0.0
                d2hi[r, s] = 0.0
        kind = kinds[k]
        if kind == 4:  # an expression of its coordinates y (one-hot rows: y is the box itself)
            for r in range(d):
                for q in range(ns[k]):
                    j = sup[k, q]
                    if mats[k, r, j] != 0.0:
                        ylo[r], yhi[r] = blo[j], bhi[j]
            width_e = 1 + d + d * (d + 1) // 2  # its h, dh/dy and the upper triangle of d2h/dy2
            elo, ehi = np.empty(width_e), np.empty(width_e)
            status = call_interval(ex[0][k, 1], ylo[:d], yhi[:d], ex[2][k], ex[3][k], elo, ehi)
            if status != 0:
                return 5, h_lo, h_hi, g_lo, g_hi, H_lo, H_hi, ns, sup
            h_lo[k], h_hi[k] = elo[0], ehi[0]
            q = 1 + d
            for r in range(d):
                dylo[r], dyhi[r] = elo[1 + r], ehi[1 + r]
                for c in range(r, d):
                    d2lo[r, c], d2hi[r, c] = elo[q], ehi[q]
                    d2lo[c, r], d2hi[c, r] = elo[q], ehi[q]
                    q += 1
        elif kind == 0:  # affine
            h_lo[k], h_hi[k] = ylo[0], yhi[0]
            dylo[0], dyhi[0] = 1.0, 1.0
        elif kind == 2:  # squared ball
            slo, shi = 0.0, 0.0
            for r in range(d):
                qlo, qhi = _sqr(ylo[r], yhi[r])
                slo, shi = _dn(slo + qlo), _up(shi + qhi)
                dylo[r], dyhi[r] = _pmul(-2.0, ylo[r], yhi[r])
                d2lo[r, r], d2hi[r, r] = -2.0, -2.0
            h_lo[k], h_hi[k] = _dn(params[k] - shi), _up(params[k] - slo)
        elif kind == 3:  # band
            slo, shi = ylo[0], yhi[0]
            if slo <= 0.0 <= shi:
                alo, ahi = 0.0, max(-slo, shi)
                dylo[0], dyhi[0] = -1.0, 1.0
                d2lo[0, 0], d2hi[0, 0] = -_INF, _INF
            else:
                alo, ahi = min(abs(slo), abs(shi)), max(abs(slo), abs(shi))
                sgn = -1.0 if shi < 0.0 else 1.0
                dylo[0], dyhi[0] = -sgn, -sgn
            h_lo[k], h_hi[k] = _dn(params[k] - ahi), _up(params[k] - alo)
        else:  # ball
            slo, shi = 0.0, 0.0
            for r in range(d):
                qlo, qhi = _sqr(ylo[r], yhi[r])
                slo, shi = _dn(slo + qlo), _up(shi + qhi)
            nlo = max(_dn(math.sqrt(max(slo, 0.0))), 0.0)
            nhi = _up(math.sqrt(max(shi, 0.0)))
            h_lo[k], h_hi[k] = _dn(params[k] - nhi), _up(params[k] - nlo)
            rlo, rhi = _recip(nlo, nhi)
            for r in range(d):
                ulo, uhi = _mul(ylo[r], yhi[r], rlo, rhi)
                ulo, uhi = max(ulo, -1.0), min(uhi, 1.0)
                dylo[r], dyhi[r] = -uhi, -ulo
            for r in range(d):
                for s in range(d):
                    ulo_r, uhi_r = -dyhi[r], -dylo[r]
                    if r == s:
                        plo, phi = _sqr(ulo_r, uhi_r)
                        plo, phi = _dn(1.0 - phi), _up(1.0 - plo)
                    else:
                        ulo_s, uhi_s = -dyhi[s], -dylo[s]
                        plo, phi = _mul(ulo_r, uhi_r, ulo_s, uhi_s)
                        plo, phi = -phi, -plo
                    qlo, qhi = _mul(plo, phi, rlo, rhi)
                    d2lo[r, s], d2hi[r, s] = -qhi, -qlo
        # chain rule on the support: grad = M^T dy, hess = M^T D M
        for q in range(ns[k]):
            j = sup[k, q]
            lo, hi = 0.0, 0.0
            for r in range(d):
                a = mats[k, r, j]
                if a != 0.0:
                    plo, phi = _pmul(a, dylo[r], dyhi[r])
                    lo, hi = _dn(lo + plo), _up(hi + phi)
            g_lo[k, q], g_hi[k, q] = lo, hi
        if kind != 0:
            for qi in range(ns[k]):
                i = sup[k, qi]
                for qj in range(ns[k]):
                    j = sup[k, qj]
                    lo, hi = 0.0, 0.0
                    for r in range(d):
                        a = mats[k, r, i]
                        if a == 0.0:
                            continue
                        for s in range(d):
                            b = mats[k, s, j]
                            if b == 0.0:
                                continue
                            ab = a * b  # rounded: enclose it by one ulp either way
                            plo, phi = _mul(_dn(ab), _up(ab), d2lo[r, s], d2hi[r, s])
                            lo, hi = _dn(lo + plo), _up(hi + phi)
                    H_lo[k, qi, qj], H_hi[k, qi, qj] = lo, hi
    return 0, h_lo, h_hi, g_lo, g_hi, H_lo, H_hi, ns, sup


@njit(cache=True)
def _shifted_exp(h: float, m: float, scale: float) -> tuple[float, float]:
    """``exp(scale (h - m))`` enclosed, ``h - m`` rounded outward."""
    lo, hi = _pmul(scale, _dn(h - m), _up(h - m))
    return _exp(lo, hi)


@njit(cache=True)
def _weights(h_lo, h_hi, eta, w_lo, w_hi):
    """The soft-max weights ``w_i = 1 / (1 + sum_{j != i} exp(-eta (h_j - h_i)))`` over the
    leaves' bounds, into ``w_lo, w_hi``, in time linear in the leaves: the sum's ends are
    ``exp(eta h_i^lo) sum_{j != i} exp(-eta h_j^hi)`` and ``exp(eta h_i^hi) sum_{j != i}
    exp(-eta h_j^lo)`` (the pairwise differences' ends, factored), each sum shifted by the
    smallest end so that no term exceeds 1, and the own term taken out of the whole sum.  A
    lower end past a double is capped at the largest one (it stays a lower bound)."""
    nl = h_lo.shape[0]
    m_hi, m_lo = h_hi[0], h_lo[0]
    for i in range(nl):
        m_hi, m_lo = min(m_hi, h_hi[i]), min(m_lo, h_lo[i])
    a_lo, c_hi = 0.0, 0.0  # sum_j exp(-eta (h_j^hi - m_hi)) from below, sum_j exp(-eta (h_j^lo - m_lo)) from above
    for j in range(nl):
        a_lo = _dn(a_lo + _shifted_exp(h_hi[j], m_hi, -eta)[0])
        c_hi = _up(c_hi + _shifted_exp(h_lo[j], m_lo, -eta)[1])
    for i in range(nl):
        others_lo = max(_dn(a_lo - _shifted_exp(h_hi[i], m_hi, -eta)[1]), 0.0)
        others_hi = max(_up(c_hi - _shifted_exp(h_lo[i], m_lo, -eta)[0]), 0.0)
        s_lo = min(_dn(_shifted_exp(h_lo[i], m_hi, eta)[0] * others_lo), _HUGE)
        s_hi = _up(_shifted_exp(h_hi[i], m_lo, eta)[1] * others_hi) if others_hi > 0.0 else 0.0
        lo, hi = _recip(_dn(1.0 + s_lo), _up(1.0 + s_hi))
        w_lo[i], w_hi[i] = max(lo, 0.0), min(hi, 1.0)


@njit(cache=True)
def _shared(n, ns, sup):
    """``shared[a, b]``: whether some leaf's support holds both ``a`` and ``b`` (every other
    entry of the soft-min's Hessian is rank one, :func:`_covariance`)."""
    shared = np.zeros((n, n), dtype=np.bool_)
    for k in range(ns.size):
        for p in range(ns[k]):
            for q in range(ns[k]):
                shared[sup[k, p], sup[k, q]] = True
    return shared


@njit(cache=True)
def _readers(g_lo, g_hi, n, ns, sup):
    """The leaves that read each coordinate: ``leaf[start[a]:start[a + 1]]`` (in increasing
    order) are those whose gradient along ``a`` is not exactly zero, ``pos`` its place in
    the leaf's support."""
    nl = g_lo.shape[0]
    start = np.zeros(n + 1, dtype=np.int64)
    for i in range(nl):
        for q in range(ns[i]):
            if g_lo[i, q] != 0.0 or g_hi[i, q] != 0.0:
                start[sup[i, q] + 1] += 1
    for a in range(n):
        start[a + 1] += start[a]
    leaf = np.empty(start[n], dtype=np.int64)
    pos = np.empty(start[n], dtype=np.int64)
    fill = start[:n].copy()
    for i in range(nl):
        for q in range(ns[i]):
            if g_lo[i, q] != 0.0 or g_hi[i, q] != 0.0:
                a = sup[i, q]
                leaf[fill[a]], pos[fill[a]] = i, q
                fill[a] += 1
    return start, leaf, pos


@njit(cache=True)
def _shared_entry(a, b, start, leaf, pos, w_lo, w_hi, g_lo, g_hi, w_all, ids, ga, gb, cls):
    """Entry ``(a, b)`` of the covariance ``C = sum_{i<j} w_i w_j (g_i - g_j)(g_i - g_j)^T``
    where some leaf reads both coordinates (:func:`_covariance`), from the leaves that read
    ``a`` or ``b`` (``U``; every other pair has ``(g_i - g_j)_a (g_i - g_j)_b = 0``).  With
    ``X`` the leaves of ``U`` that read both, ``Y_a``, ``Y_b`` those that read one, and ``Z``
    every other leaf, a pair contributes only as:

    - one leaf ``i`` of ``X`` and one of ``Z``: ``w_i w_j g_ia g_ib``, summed as
      ``w_i g_ia g_ib sum_Z w_j`` (``sum_Z w`` from the ends of the whole sum less ``U``'s);
    - both in ``U``, one of them in ``X``: ``w_i w_j (g_ia - g_ja)(g_ib - g_jb)``, pair by pair;
    - one in ``Y_a``, one in ``Y_b``: ``-w_i g_ia w_j g_jb``, summed as
      ``-(sum_{Y_a} w_i g_ia)(sum_{Y_b} w_j g_jb)``.

    Returns the entry's ``(lo, hi)``; on the diagonal it is a sum of squares, not negative."""
    # U, merged from the two sorted reader lists; cls: 1 reads a, 2 reads b, 3 both
    u, p, q = 0, start[a], start[b]
    pe, qe = start[a + 1], start[b + 1]
    if a == b:
        q = qe
    while p < pe or q < qe:
        if q >= qe or (p < pe and leaf[p] < leaf[q]):
            i = leaf[p]
            ids[u], cls[u] = i, 1
            ga[u, 0], ga[u, 1], gb[u, 0], gb[u, 1] = g_lo[i, pos[p]], g_hi[i, pos[p]], 0.0, 0.0
            p += 1
        elif p >= pe or leaf[q] < leaf[p]:
            i = leaf[q]
            ids[u], cls[u] = i, 2
            ga[u, 0], ga[u, 1], gb[u, 0], gb[u, 1] = 0.0, 0.0, g_lo[i, pos[q]], g_hi[i, pos[q]]
            q += 1
        else:
            i = leaf[p]
            ids[u], cls[u] = i, 3
            ga[u, 0], ga[u, 1], gb[u, 0], gb[u, 1] = g_lo[i, pos[p]], g_hi[i, pos[p]], g_lo[i, pos[q]], g_hi[i, pos[q]]
            p += 1
            q += 1
        if a == b:
            cls[u] = 3
            gb[u, 0], gb[u, 1] = ga[u, 0], ga[u, 1]
        u += 1
    # sum_Z w: the whole sum's ends less U's (U's lower ends rounded up, its upper ends down)
    ul, uh = 0.0, 0.0
    for x in range(u):
        ul, uh = _up(ul + w_lo[ids[x]]), _dn(uh + w_hi[ids[x]])
    zlo, zhi = max(_dn(w_all[0] - ul), 0.0), max(_up(w_all[1] - uh), 0.0)
    clo, chi = 0.0, 0.0
    yalo, yahi, yblo, ybhi = 0.0, 0.0, 0.0, 0.0
    for x in range(u):
        i = ids[x]
        if cls[x] == 3:  # with Z
            if a == b:
                plo, phi = _sqr(ga[x, 0], ga[x, 1])
            else:
                plo, phi = _mul(ga[x, 0], ga[x, 1], gb[x, 0], gb[x, 1])
            plo, phi = _mul(plo, phi, w_lo[i], w_hi[i])
            plo, phi = _mul(plo, phi, zlo, zhi)
            clo, chi = _dn(clo + plo), _up(chi + phi)
        elif cls[x] == 1:
            plo, phi = _mul(w_lo[i], w_hi[i], ga[x, 0], ga[x, 1])
            yalo, yahi = _dn(yalo + plo), _up(yahi + phi)
        else:
            plo, phi = _mul(w_lo[i], w_hi[i], gb[x, 0], gb[x, 1])
            yblo, ybhi = _dn(yblo + plo), _up(ybhi + phi)
        for y in range(x + 1, u):  # pairs within U with a leaf of X
            if cls[x] != 3 and cls[y] != 3:
                continue
            j = ids[y]
            dalo, dahi = _difference(ga[x, 0], ga[x, 1], ga[y, 0], ga[y, 1])
            if a == b:
                plo, phi = _sqr(dalo, dahi)
            else:
                dblo, dbhi = _difference(gb[x, 0], gb[x, 1], gb[y, 0], gb[y, 1])
                plo, phi = _mul(dalo, dahi, dblo, dbhi)
            wlo, whi = _mul(w_lo[i], w_hi[i], w_lo[j], w_hi[j])
            plo, phi = _mul(wlo, whi, plo, phi)
            clo, chi = _dn(clo + plo), _up(chi + phi)
    if a != b and (yalo != 0.0 or yahi != 0.0) and (yblo != 0.0 or ybhi != 0.0):
        plo, phi = _mul(yalo, yahi, yblo, ybhi)
        clo, chi = _dn(clo - phi), _up(chi - plo)
    if a == b:
        clo = max(clo, 0.0)
    return clo, chi


@njit(cache=True)
def _difference(alo, ahi, blo, bhi):
    """``[a] - [b]`` rounded outward, exact where either is exactly zero."""
    if blo == 0.0 and bhi == 0.0:
        return alo, ahi
    if alo == 0.0 and ahi == 0.0:
        return -bhi, -blo
    return _dn(alo - bhi), _up(ahi - blo)


@njit(cache=True)
def _covariance(w_lo, w_hi, g_lo, g_hi, gr_lo, gr_hi, eta, n, ns, sup, shared, hs_lo, hs_hi):
    """Subtract ``eta C`` from ``hs``, ``C = sum_{i<j} w_i w_j (g_i - g_j)(g_i - g_j)^T`` the
    covariance term of the soft-min's Hessian, entry by entry in time linear in the entries.

    Where no leaf's support holds both ``a`` and ``b`` (``shared``, :func:`_shared`), every pair with ``(g_i - g_j)_a (g_i - g_j)_b
    != 0`` has one leaf reading ``a`` and the other ``b``, so ``C_ab = -(sum_{i reads a} w_i
    g_ia)(sum_{j reads b} w_j g_jb) = -(grad rho)_a (grad rho)_b``: one product, and by
    subdistributivity no wider than the sum of the pairs' products.  On a team nearly every
    entry is of this kind (a predicate reads one robot or two); the others are
    :func:`_shared_entry`'s."""
    nl = g_lo.shape[0]
    start, leaf, pos = _readers(g_lo, g_hi, n, ns, sup)
    w_all = np.zeros(2)
    for i in range(nl):
        w_all[0], w_all[1] = _dn(w_all[0] + w_lo[i]), _up(w_all[1] + w_hi[i])
    most = 1
    for a in range(n):
        most = max(most, start[a + 1] - start[a])
    ids, cls = np.empty(2 * most, dtype=np.int64), np.empty(2 * most, dtype=np.int64)
    ga, gb = np.empty((2 * most, 2)), np.empty((2 * most, 2))
    for a in range(n):
        for b in range(a, n):
            if shared[a, b]:
                clo, chi = _shared_entry(a, b, start, leaf, pos, w_lo, w_hi, g_lo, g_hi, w_all, ids, ga, gb, cls)
            else:
                plo, phi = _mul(gr_lo[a], gr_hi[a], gr_lo[b], gr_hi[b])
                clo, chi = -phi, -plo
            if clo == 0.0 and chi == 0.0:
                continue
            elo, ehi = _pmul(eta, clo, chi)
            hs_lo[a, b], hs_hi[a, b] = _dn(hs_lo[a, b] - ehi), _up(hs_hi[a, b] - elo)
            if b != a:
                hs_lo[b, a], hs_hi[b, a] = _dn(hs_lo[b, a] - ehi), _up(hs_hi[b, a] - elo)


@njit(cache=True)
def _softmin(h_lo, h_hi, g_lo, g_hi, H_lo, H_hi, kinds, eta, n, ns, sup, shared):
    """rho, grad rho and hess rho of the soft-min over the leaves' bounds (gradients and
    Hessians on the leaves' supports, :func:`_leaf_bounds`).  Each sum runs over the terms
    that are not exactly zero: a leaf adds to the coordinates it reads, and a pair of leaves
    to the union of their supports.  Also returns ``rank_one``: outside the ``shared``
    entries, ``hess rho = rank_one grad rho grad rho^T`` (``eta`` with the covariance term,
    0 for a single leaf), which :func:`_jacobian` uses."""
    nl = g_lo.shape[0]
    rank_one = 0.0
    # rho range by soft-min monotonicity
    rho_lo = _softmin_bound(h_lo, eta, False)
    rho_hi = _softmin_bound(h_hi, eta, True)
    # weights, grad rho, hess rho
    w_lo = np.empty(nl)
    w_hi = np.empty(nl)
    if nl == 1:
        w_lo[0], w_hi[0] = 1.0, 1.0
    else:
        _weights(h_lo, h_hi, eta, w_lo, w_hi)
    gr_lo = np.zeros(n)
    gr_hi = np.zeros(n)
    hs_lo = np.zeros((n, n))
    hs_hi = np.zeros((n, n))
    for i in range(nl):
        for qa in range(ns[i]):
            j = sup[i, qa]
            plo, phi = _mul(w_lo[i], w_hi[i], g_lo[i, qa], g_hi[i, qa])
            gr_lo[j], gr_hi[j] = _dn(gr_lo[j] + plo), _up(gr_hi[j] + phi)
            if kinds[i] == 0:
                continue  # affine leaves have no curvature
            for qb in range(ns[i]):
                q = sup[i, qb]
                if H_lo[i, qa, qb] == 0.0 and H_hi[i, qa, qb] == 0.0:
                    continue
                plo, phi = _mul(w_lo[i], w_hi[i], H_lo[i, qa, qb], H_hi[i, qa, qb])
                hs_lo[j, q], hs_hi[j, q] = _dn(hs_lo[j, q] + plo), _up(hs_hi[j, q] + phi)
    if nl > 1:  # the covariance term of the soft-min's Hessian, sum_{i<j} w_i w_j (g_i - g_j)(g_i - g_j)^T
        _covariance(w_lo, w_hi, g_lo, g_hi, gr_lo, gr_hi, eta, n, ns, sup, shared, hs_lo, hs_hi)
        rank_one = eta
    return rho_lo, rho_hi, gr_lo, gr_hi, hs_lo, hs_hi, rank_one


@njit(cache=True)
def _funnel_factors(rho_lo, rho_hi, t_lo, t_hi, funnel):
    """The scalar factors over the box (as the threshold certificate's _scalar_factors):
    the status (0, or the kernel's failure code) and lo/hi of xi, gamma, eps, eps',
    1 / (1 + xi) and gamma' / gamma."""
    _, rho_max, gamma0, gamma_inf, decay, start = funnel
    sp_lo, sp_hi = _dn(gamma0 - gamma_inf), _up(gamma0 - gamma_inf)
    tau0, tau1 = t_lo - start, t_hi - start
    e0lo, e0hi = _pmul(-decay, tau0, tau0)
    e0lo, e0hi = _exp(e0lo, e0hi)
    ex0lo, ex0hi = _mul(sp_lo, sp_hi, e0lo, e0hi)
    e1lo, e1hi = _pmul(-decay, tau1, tau1)
    e1lo, e1hi = _exp(e1lo, e1hi)
    ex1lo, ex1hi = _mul(sp_lo, sp_hi, e1lo, e1hi)
    g0lo, g0hi = _dn(ex0lo + gamma_inf), _up(ex0hi + gamma_inf)
    g1lo, g1hi = _dn(ex1lo + gamma_inf), _up(ex1hi + gamma_inf)
    gmlo, gmhi = min(g0lo, g1lo), max(g0hi, g1hi)
    scal = np.zeros(12)
    if not gmlo > 0.0:
        return 4, scal
    elo_, ehi_ = _dn(rho_lo - rho_max), _up(rho_hi - rho_max)
    if not ehi_ < 0.0:
        return 1, scal
    rglo, rghi = _recip(gmlo, gmhi)
    xlo, xhi = _mul(elo_, ehi_, rglo, rghi)
    if not xlo > -1.0:
        scal[0] = xlo
        return 2, scal
    oplo, ophi = _dn(xlo + 1.0), _up(xhi + 1.0)
    eps_lo = _dn(_log_pt(oplo, True) - _log_pt(-xlo, False))
    eps_hi = _up(_log_pt(ophi, False) - _log_pt(-xhi, True))
    qalo, qahi = _mul(_dn(xlo + 1.0), _up(xlo + 1.0), -xlo, -xlo)
    qblo, qbhi = _mul(_dn(xhi + 1.0), _up(xhi + 1.0), -xhi, -xhi)
    q_lo = min(qalo, qblo)
    q_hi = 0.25 if xlo <= -0.5 <= xhi else max(qahi, qbhi)
    de_lo, de_hi = _recip(q_lo, q_hi)
    in_lo, in_hi = _recip(oplo, ophi)
    d0lo, d0hi = _pmul(-decay, ex0lo, ex0hi)
    r0lo, r0hi = _recip(g0lo, g0hi)
    d0lo, d0hi = _mul(d0lo, d0hi, r0lo, r0hi)
    d1lo, d1hi = _pmul(-decay, ex1lo, ex1hi)
    r1lo, r1hi = _recip(g1lo, g1hi)
    d1lo, d1hi = _mul(d1lo, d1hi, r1lo, r1hi)
    dl_lo, dl_hi = min(d0lo, d1lo), max(d0hi, d1hi)
    scal[0], scal[1], scal[2], scal[3], scal[4], scal[5] = xlo, xhi, gmlo, gmhi, eps_lo, eps_hi
    scal[6], scal[7], scal[8], scal[9], scal[10], scal[11] = de_lo, de_hi, in_lo, in_hi, dl_lo, dl_hi
    return 0, scal


@njit(cache=True)
def _input_map(blo, bhi, blocks):
    """g K (n, m) and its derivative over the box, block by block; the status is 0, or
    :attr:`KernelStatus.DOMAIN` where an expression block is not defined there.

    Column ``c`` of ``g K`` depends only on its agent's coordinates, from ``col_off[c]``, so
    the derivative is kept on them: ``D[i, c, q] = d(g K)_ic / dx_(col_off[c] + q)`` with
    ``q`` below the agent's size (shape (n, m, largest agent), where the whole ``(n, m, n)``
    would be 382 MB for 96 robots)."""
    bkind, boff, uoff, bn, bm, bmat_lo, bmat_hi, m_total, bex = (blocks[0], blocks[1], blocks[2], blocks[3],
                                                                  blocks[4], blocks[5], blocks[6], blocks[7],
                                                                  blocks[8])
    n = blo.size
    m = m_total
    width = 1
    for bi in range(bkind.size):
        width = max(width, bn[bi])
    G_lo = np.zeros((n, m))
    G_hi = np.zeros((n, m))
    D_lo = np.zeros((n, m, width))
    D_hi = np.zeros((n, m, width))
    col_off = np.zeros(m, dtype=np.int64)
    col_n = np.zeros(m, dtype=np.int64)
    for bi in range(bkind.size):
        for c in range(bm[bi]):
            col_off[uoff[bi] + c] = boff[bi]
            col_n[uoff[bi] + c] = bn[bi]
    for bi in range(bkind.size):
        o, u, nb, mb = boff[bi], uoff[bi], bn[bi], bm[bi]
        if bkind[bi] == 2:  # an expression agent: column c of g K is g times column c of K (:func:`_gu`)
            elo, ehi, kcol = np.empty(bex[4][bi]), np.empty(bex[4][bi]), np.empty(mb)
            for c in range(mb):
                for j in range(mb):
                    kcol[j] = bex[5][bi, j, c]
                status = _gu(bex[0][bi, 1], bex[2][bi], bex[3][bi], blo[o:o + nb], bhi[o:o + nb], kcol, elo, ehi)
                if status != 0:
                    return 5, G_lo, G_hi, D_lo, D_hi, col_off, col_n
                for r in range(nb):
                    G_lo[o + r, u + c], G_hi[o + r, u + c] = elo[nb + r], ehi[nb + r]
                    for q in range(nb):
                        e = 2 * nb + nb * nb + r * nb + q
                        D_lo[o + r, u + c, q], D_hi[o + r, u + c, q] = elo[e], ehi[e]
        elif bkind[bi] == 0:
            for r in range(nb):
                for c in range(mb):
                    G_lo[o + r, u + c] = bmat_lo[bi, r, c]
                    G_hi[o + r, u + c] = bmat_hi[bi, r, c]
        else:  # omnidirectional: Rot(th) base K, th = x[o + 2]
            clo, chi = _trig(blo[o + 2], bhi[o + 2], 0.0)
            slo, shi = _trig(blo[o + 2], bhi[o + 2], 0.5 * math.pi)
            for c in range(3):
                b0l, b1l, b2l = bmat_lo[bi, 0, c], bmat_lo[bi, 1, c], bmat_lo[bi, 2, c]
                b0h, b1h, b2h = bmat_hi[bi, 0, c], bmat_hi[bi, 1, c], bmat_hi[bi, 2, c]
                # row 0: c b0 - s b1 ; row 1: s b0 + c b1 ; row 2: b2
                p1lo, p1hi = _mul(b0l, b0h, clo, chi)
                p2lo, p2hi = _mul(-b1h, -b1l, slo, shi)
                G_lo[o, u + c], G_hi[o, u + c] = _dn(p1lo + p2lo), _up(p1hi + p2hi)
                p1lo, p1hi = _mul(b0l, b0h, slo, shi)
                p2lo, p2hi = _mul(b1l, b1h, clo, chi)
                G_lo[o + 1, u + c], G_hi[o + 1, u + c] = _dn(p1lo + p2lo), _up(p1hi + p2hi)
                G_lo[o + 2, u + c], G_hi[o + 2, u + c] = b2l, b2h
                # d/dth: row 0: -s b0 - c b1 ; row 1: c b0 - s b1
                p1lo, p1hi = _mul(-b0h, -b0l, slo, shi)
                p2lo, p2hi = _mul(-b1h, -b1l, clo, chi)
                D_lo[o, u + c, 2], D_hi[o, u + c, 2] = _dn(p1lo + p2lo), _up(p1hi + p2hi)
                p1lo, p1hi = _mul(b0l, b0h, clo, chi)
                p2lo, p2hi = _mul(-b1h, -b1l, slo, shi)
                D_lo[o + 1, u + c, 2], D_hi[o + 1, u + c, 2] = _dn(p1lo + p2lo), _up(p1hi + p2hi)
    return 0, G_lo, G_hi, D_lo, D_hi, col_off, col_n


@njit(cache=True)
def _jacobian(gr_lo, gr_hi, hs_lo, hs_hi, G_lo, G_hi, D_lo, D_hi, col_off, col_n, scal, shared, rank_one):
    """J = du/dz (m, n + 1) from the factors: -(eps'/gamma) v grad^T - eps (g^T H + C), and
    the time column -(gamma'/gamma) v / (1 + xi).  Column ``kk`` of ``g K`` is nonzero only
    on its agent's rows ``col_off[kk] ..`` (the gain is block-diagonal over the agents), so
    each sum over the state runs over those rows: ``m n`` times the agent's size, not ``m n^2``.

    Where no leaf's support joins coordinate ``j`` to the agent's (``shared``), ``H`` is
    ``rank_one grad grad^T`` on the agent's rows (:func:`_softmin`) and ``C`` is zero, so
    ``J_kj = -(eps'/gamma + rank_one eps) v_k grad_j``: one product, and by subdistributivity
    no wider than the sum of the terms.  On a team that is nearly every entry."""
    n, m = G_lo.shape
    eps_lo, eps_hi, de_lo, de_hi = scal[4], scal[5], scal[6], scal[7]
    in_lo, in_hi, dl_lo, dl_hi = scal[8], scal[9], scal[10], scal[11]
    rglo, rghi = _recip(scal[2], scal[3])
    J_lo = np.zeros((m, n + 1))
    J_hi = np.zeros((m, n + 1))
    a_lo, a_hi = _mul(de_lo, de_hi, rglo, rghi)  # eps'(xi) / gamma
    rlo, rhi = _pmul(rank_one, eps_lo, eps_hi)
    b_lo, b_hi = _dn(a_lo + rlo), _up(a_hi + rhi)  # eps'/gamma + rank_one eps
    near = np.zeros(n, dtype=np.bool_)  # the coordinates a leaf joins to the agent's
    agent = -1
    for kk in range(m):
        r0, r1 = col_off[kk], col_off[kk] + col_n[kk]
        if r0 != agent:
            agent = r0
            for j in range(n):
                near[j] = r0 <= j < r1
                for i in range(r0, r1):
                    near[j] = near[j] or shared[i, j]
        vlo, vhi = 0.0, 0.0
        for i in range(r0, r1):
            plo, phi = _mul(G_lo[i, kk], G_hi[i, kk], gr_lo[i], gr_hi[i])
            vlo, vhi = _dn(vlo + plo), _up(vhi + phi)
        clo, chi = _mul(b_lo, b_hi, vlo, vhi)
        for j in range(n):
            if not near[j]:
                plo, phi = _mul(clo, chi, gr_lo[j], gr_hi[j])
                J_lo[kk, j], J_hi[kk, j] = -phi, -plo
                continue
            tlo, thi = 0.0, 0.0  # (g^T H + C)_kj
            q = j - r0  # j's place in the agent, if it is the agent's
            for i in range(r0, r1):
                if G_lo[i, kk] != 0.0 or G_hi[i, kk] != 0.0:
                    plo, phi = _mul(G_lo[i, kk], G_hi[i, kk], hs_lo[i, j], hs_hi[i, j])
                    tlo, thi = _dn(tlo + plo), _up(thi + phi)
                if 0 <= q < col_n[kk] and (D_lo[i, kk, q] != 0.0 or D_hi[i, kk, q] != 0.0):  # the dg/dx term
                    plo, phi = _mul(D_lo[i, kk, q], D_hi[i, kk, q], gr_lo[i], gr_hi[i])
                    tlo, thi = _dn(tlo + plo), _up(thi + phi)
            p1lo, p1hi = _mul(vlo, vhi, gr_lo[j], gr_hi[j])
            p1lo, p1hi = _mul(a_lo, a_hi, p1lo, p1hi)
            p2lo, p2hi = _mul(eps_lo, eps_hi, tlo, thi)
            slo, shi = _dn(p1lo + p2lo), _up(p1hi + p2hi)
            J_lo[kk, j], J_hi[kk, j] = -shi, -slo
        plo, phi = _mul(dl_lo, dl_hi, vlo, vhi)
        plo, phi = _mul(plo, phi, in_lo, in_hi)
        J_lo[kk, n], J_hi[kk, n] = -phi, -plo  # the time column
    return J_lo, J_hi


@njit(cache=True)
def _kernel(blo, bhi, t_lo, t_hi, leaves, funnel, blocks):
    """The enclosure of the law over ``[blo, bhi] x [t_lo, t_hi]``, stage by stage;
    ``leaves = (kinds, dims, mats, shifts, params)``, ``funnel = (eta, rho_max, gamma0,
    gamma_inf, decay, start)``, ``blocks = (bkind, boff, uoff, bn, bm, bmat_lo, bmat_hi,
    m_total)`` (:class:`CompiledLaw`).  Returns the status code and the factors, as
    :class:`KernelResult` names them."""
    kinds, dims, mats, shifts, params, ex = leaves
    eta = funnel[0]
    n = blo.size
    none2, none3 = np.zeros((1, 1)), np.zeros((1, 1, 1))
    dom_lo, dom_hi = blocks[9]
    outside = False
    for i in range(n):  # nothing is certified outside the plant's domain (where its assumptions were checked)
        if not (blo[i] >= dom_lo[i] and bhi[i] <= dom_hi[i]):
            outside = True
    if outside:
        z = np.zeros(n)
        return 6, 0.0, 0.0, z, z, none2, none2, none2, none2, np.zeros(12), none2, none2, none3, none3
    status, h_lo, h_hi, g_lo, g_hi, H_lo, H_hi, ns, sup = _leaf_bounds(blo, bhi, kinds, dims, mats, shifts, params, ex)
    if status != 0:
        z = np.zeros(n)
        return status, 0.0, 0.0, z, z, none2, none2, none2, none2, np.zeros(12), none2, none2, none3, none3
    shared = _shared(n, ns, sup)
    rho_lo, rho_hi, gr_lo, gr_hi, hs_lo, hs_hi, rank_one = _softmin(h_lo, h_hi, g_lo, g_hi, H_lo, H_hi, kinds, eta, n,
                                                                     ns, sup, shared)
    for a in range(n):
        for b in range(n):
            if not (math.isfinite(hs_lo[a, b]) and math.isfinite(hs_hi[a, b])):
                return 3, rho_lo, rho_hi, gr_lo, gr_hi, hs_lo, hs_hi, none2, none2, np.zeros(12), none2, none2, none3, none3
    status, scal = _funnel_factors(rho_lo, rho_hi, t_lo, t_hi, funnel)
    if status != 0:
        return status, rho_lo, rho_hi, gr_lo, gr_hi, hs_lo, hs_hi, none2, none2, scal, none2, none2, none3, none3
    status, G_lo, G_hi, D_lo, D_hi, col_off, col_n = _input_map(blo, bhi, blocks)
    if status != 0:
        return status, rho_lo, rho_hi, gr_lo, gr_hi, hs_lo, hs_hi, none2, none2, scal, none2, none2, none3, none3
    J_lo, J_hi = _jacobian(gr_lo, gr_hi, hs_lo, hs_hi, G_lo, G_hi, D_lo, D_hi, col_off, col_n, scal, shared, rank_one)
    return 0, rho_lo, rho_hi, gr_lo, gr_hi, hs_lo, hs_hi, J_lo, J_hi, scal, G_lo, G_hi, D_lo, D_hi


@njit(cache=True)
def _numpy_sum(x: np.ndarray) -> float:
    """``np.sum`` of a contiguous row, to the bit: numpy's pairwise summation, which below 8
    terms adds them in order, up to 128 keeps eight partial sums, and beyond splits the row
    in two at a multiple of 8 below its middle (``tests/test_kernel_search.py`` compares the
    two)."""
    k = x.size
    if k > 128:
        half = k // 2
        half -= half % 8
        return _numpy_sum(x[:half]) + _numpy_sum(x[half:])
    if k < 8:
        res = 0.0
        for i in range(k):
            res += x[i]
        return res
    r0, r1, r2, r3, r4, r5, r6, r7 = x[0], x[1], x[2], x[3], x[4], x[5], x[6], x[7]
    i = 8
    while i < k - (k % 8):
        r0 += x[i]
        r1 += x[i + 1]
        r2 += x[i + 2]
        r3 += x[i + 3]
        r4 += x[i + 4]
        r5 += x[i + 5]
        r6 += x[i + 6]
        r7 += x[i + 7]
        i += 8
    res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < k:
        res += x[i]
        i += 1
    return res


@njit(cache=True)
def _weighted_load(J_lo, J_hi, weights, gamma, tiny):
    """``row_sum_max_up(|J| * weights)`` (:mod:`stlverify.core.intervals`) to the bit; NaN
    if ``|J|`` is not finite (the enclosure is unbounded)."""
    m, k = J_lo.shape
    row = np.empty(k)
    load = -_INF
    for a in range(m):
        for j in range(k):
            if not (math.isfinite(J_lo[a, j]) and math.isfinite(J_hi[a, j])):
                return math.nan
            row[j] = max(abs(J_lo[a, j]), abs(J_hi[a, j])) * weights[j]
        total = _numpy_sum(row)
        err = gamma * total + k * tiny  # the terms are >= 0: |row| sums to the same
        up = _up(total + _up(err))
        if up > load:
            load = up
    return load


@njit(cache=True)
def _search(x, t, weights, c0, delta_u, hint, max_evals, rel_tol, margin, gamma, tiny, leaves, funnel, blocks):
    """:func:`stlverify.certificate.threshold._search_scale` over the kernel's enclosures of
    the boxes ``x +- c w[:n]`` x ``[t, t + c w[n]]``, in one compiled loop, with the same
    float operations in the same order.  Returns ``(found, certified scale, evaluated
    scale, scale of the last box that failed (NaN if none), evaluations, |J| over the
    evaluated box (m, n + 1))``; the caller encloses a failed box again for the reason of
    the failure."""
    n = x.size
    lo = np.empty(n)
    hi = np.empty(n)
    best_mag = np.zeros((blocks[7], n + 1))
    found, best_s, best_c, fail_c = False, 0.0, 0.0, math.nan
    lo_b, hi_b = 0.0, c0
    c = 0.7 * c0
    if 0.0 < hint < c0:
        c = hint
    have_prev, prev0, prev1 = False, 0.0, 0.0
    evals = 0
    for _ in range(max_evals):
        evals += 1
        for i in range(n):
            d = c * weights[i]
            lo[i], hi[i] = _dn(x[i] - d), _up(x[i] + d)
        out = _kernel(lo, hi, t, t + c * weights[n], leaves, funnel, blocks)
        load = _weighted_load(out[7], out[8], weights, gamma, tiny) if out[0] == 0 else math.nan
        if math.isnan(load):
            fail_c = c
            hi_b = min(hi_b, c)
            c = math.sqrt(lo_b * c) if lo_b > 0 else 0.25 * c
            have_prev = False
            continue
        cap = np.nextafter(delta_u / load * (1.0 - margin), 0.0)
        lo_b, hi_b = max(lo_b, min(c, cap)), min(hi_b, max(c, cap))
        if not found or min(c, cap) > best_s:
            found, best_s, best_c = True, min(c, cap), c
            _magnitudes(out[7], out[8], best_mag)
        if best_s >= (1.0 - rel_tol) * hi_b:
            break
        here0 = math.log(c)
        here1 = math.log(c) - math.log(cap)
        nxt = math.log(cap)  # the fixed-point step, used until there are two points
        if have_prev and here1 != prev1:
            nxt = here0 - here1 * (here0 - prev0) / (here1 - prev1)
        have_prev, prev0, prev1 = True, here0, here1
        lo_l, hi_l = math.log(max(lo_b, 1e-300)), math.log(hi_b)
        if not (lo_l < nxt < hi_l) or lo_b == 0.0:
            nxt = 0.5 * (lo_l + hi_l) if lo_b > 0 else min(nxt, hi_l)
        c = math.exp(nxt)
    return found, best_s, best_c, fail_c, evals, best_mag


@njit(cache=True)
def _magnitudes(J_lo, J_hi, out):
    """``out = max(|J_lo|, |J_hi|)``, elementwise (``Interval.mag``)."""
    m, k = J_lo.shape
    for a in range(m):
        for j in range(k):
            out[a, j] = max(abs(J_lo[a, j]), abs(J_hi[a, j]))


@njit(cache=True)
def _point_sum(mat: np.ndarray, b: int, r: int, u: np.ndarray, uo: int, mb: int) -> tuple[float, float]:
    """``sum_c mat[b, r, c] u[uo + c]`` enclosed, one rounded term at a time."""
    lo, hi = 0.0, 0.0
    for c in range(mb):
        plo, phi = _pmul(mat[b, r, c], u[uo + c], u[uo + c])
        lo, hi = _dn(lo + plo), _up(hi + phi)
    return lo, hi


@njit(cache=True)
def _gu(addr, consts_lo, consts_hi, blo, bhi, u, out_lo, out_hi):
    """An expression agent's generated ``gu`` over the box ``[blo, bhi]`` (k,) with the point
    ``u`` (m,): ``f``, ``g u`` (grouped by the functions of the state it multiplies,
    :func:`stlverify.symbolic.codegen._grouped_product`), ``df/dx`` and ``d(g u)/dx``; its status."""
    k, m = blo.size, u.size
    zlo, zhi = np.empty(k + m), np.empty(k + m)
    for i in range(k):
        zlo[i], zhi[i] = blo[i], bhi[i]
    for j in range(m):
        zlo[k + j], zhi[k + j] = u[j], u[j]
    return call_interval(addr, zlo, zhi, consts_lo, consts_hi, out_lo, out_hi)


@njit(cache=True)
def _expression_velocity(blo, bhi, u, vex, b, k, m, elo, ehi, mlo, mhi, cen, rad, lo, hi, o):
    """``f + g u`` of expression agent ``b`` over its box ``[blo, bhi]`` (k,) into
    ``lo[o:o + k], hi[o:o + k]``, from its generated ``gu`` (:func:`_gu`): the tighter, per
    coordinate, of ``f(B) + (g u)(B)`` and the mean-value form ``v(c) + J_v(B) (B - c)`` with
    ``c`` the box's centre and ``J_v = df/dx + d(g u)/dx``; the whole line where the agent's
    expressions are not defined on the box."""
    if _gu(vex[0][b, 1], vex[2][b], vex[3][b], blo, bhi, u, elo, ehi) != 0:
        for r in range(k):
            lo[o + r], hi[o + r] = -_INF, _INF
        return
    for i in range(k):
        cen[i] = 0.5 * blo[i] + 0.5 * bhi[i]  # a point of the box (rounding only moves it inside)
        if not (blo[i] <= cen[i] <= bhi[i]):
            cen[i] = blo[i]
        rad[i] = max(_up(bhi[i] - cen[i]), _up(cen[i] - blo[i]))
    centred = _gu(vex[0][b, 1], vex[2][b], vex[3][b], cen[:k], cen[:k], u, mlo, mhi) == 0
    for r in range(k):
        vlo, vhi = _dn(elo[r] + elo[k + r]), _up(ehi[r] + ehi[k + r])
        if centred:
            wlo, whi = _dn(mlo[r] + mlo[k + r]), _up(mhi[r] + mhi[k + r])  # v(c) + J_v(B) (B - c)
            for q in range(k):
                jlo = _dn(elo[2 * k + r * k + q] + elo[2 * k + k * k + r * k + q])
                jhi = _up(ehi[2 * k + r * k + q] + ehi[2 * k + k * k + r * k + q])
                plo, phi = _mul(jlo, jhi, -rad[q], rad[q])
                wlo, whi = _dn(wlo + plo), _up(whi + phi)
            vlo, vhi = max(vlo, wlo), min(vhi, whi)
        lo[o + r], hi[o + r] = vlo, vhi


@njit(cache=True)
def _velocity(blo, bhi, u, noise, kind, xoff, uoff, nb, mb, drift, inmap, vex):
    """Enclosure ``(lo, hi)`` (n,) of ``f(x) + g(x) u + w`` over the box ``[blo, bhi]``
    and ``|w_i| <= noise`` (:mod:`stlverify.certificate._velocity` documents it and
    flattens the plant into its arguments); an expression agent that is not defined on
    the box gets the whole line, which nothing can be certified with."""
    n = blo.size
    lo = np.zeros(n)
    hi = np.zeros(n)
    for b in range(kind.size):
        o, uo, k, m = xoff[b], uoff[b], nb[b], mb[b]
        if kind[b] == 2:  # an expression agent: its generated enclosures, in mean-value form
            w = vex[4][b]
            _expression_velocity(blo[o:o + k], bhi[o:o + k], u[uo:uo + m], vex, b, k, m, np.empty(w), np.empty(w),
                                 np.empty(w), np.empty(w), np.empty(k), np.empty(k), lo, hi, o)
        elif kind[b] == 0:
            for r in range(k):
                vlo, vhi = _point_sum(inmap, b, r, u, uo, m)
                for j in range(k):
                    a = drift[b, r, j]
                    if a != 0.0:
                        plo, phi = _pmul(a, blo[o + j], bhi[o + j])
                        vlo, vhi = _dn(vlo + plo), _up(vhi + phi)
                lo[o + r], hi[o + r] = vlo, vhi
        else:  # Rot(th) (M u): the body velocity is a point up to rounding, th = x[o + 2]
            v0lo, v0hi = _point_sum(inmap, b, 0, u, uo, 3)
            v1lo, v1hi = _point_sum(inmap, b, 1, u, uo, 3)
            v2lo, v2hi = _point_sum(inmap, b, 2, u, uo, 3)
            clo, chi = _trig(blo[o + 2], bhi[o + 2], 0.0)
            slo, shi = _trig(blo[o + 2], bhi[o + 2], 0.5 * math.pi)
            p1lo, p1hi = _mul(clo, chi, v0lo, v0hi)
            p2lo, p2hi = _mul(-shi, -slo, v1lo, v1hi)
            lo[o], hi[o] = _dn(p1lo + p2lo), _up(p1hi + p2hi)
            p1lo, p1hi = _mul(slo, shi, v0lo, v0hi)
            p2lo, p2hi = _mul(clo, chi, v1lo, v1hi)
            lo[o + 1], hi[o + 1] = _dn(p1lo + p2lo), _up(p1hi + p2hi)
            lo[o + 2], hi[o + 2] = v2lo, v2hi
    if noise > 0.0:
        for i in range(n):
            lo[i], hi[i] = _dn(lo[i] - noise), _up(hi[i] + noise)
    return lo, hi


@njit(cache=True)
def _nan_max(a: float, b: float) -> float:
    """numpy's ``max`` of two floats: NaN if either is."""
    if a != a or b != b:
        return math.nan
    return a if a >= b else b


@njit(cache=True)
def _speed(x, d, u_hat, noise_bound, velocity):
    """:func:`stlverify.certificate.enclosure.speed_bound` over the box ``x +- d``:
    ``|x'|`` enclosed without the noise, plus ``noise_bound``, rounded up."""
    kind, xoff, uoff, nb, mb, drift, inmap, vex = velocity
    n = x.size
    blo, bhi = np.empty(n), np.empty(n)
    for i in range(n):
        blo[i], bhi[i] = _dn(x[i] - d[i]), _up(x[i] + d[i])
    vlo, vhi = _velocity(blo, bhi, u_hat, 0.0, kind, xoff, uoff, nb, mb, drift, inmap, vex)
    out = np.empty(n)
    for i in range(n):
        out[i] = _up(max(abs(vlo[i]), abs(vhi[i])) + noise_bound)
    return out


@njit(cache=True)
def _certify(x, t, delta_u, noise_bound, aniso, hint, max_evals, rel_tol, margin, gamma, tiny, leaves, funnel,
             blocks, velocity, point_map):
    """:func:`stlverify.certificate.threshold.certify` in one compiled call: ``u_hat``
    (:func:`_point_law`), then, with the numpy code's floats: the point's ``|J|`` (the kernel on the point box), the
    box's shape and the search's upper end (:func:`~stlverify.certificate.threshold._search_weights`),
    the search (:func:`_search`), the speed bound over the thresholds' region and the Zeno
    bound.  Returns ``(status, found, certified scale, evaluated scale, scale of the last box
    that failed, weights (n + 1,), thresholds (n + 1,), |J| (m, n + 1), speed (n,), the
    evaluated box's lo and hi (n,), L_z, tau, u_hat (m,))`` (:class:`FusedCertificate` names
    them); status 1: the kernel cannot enclose the law at the point, 2: ``u_hat`` is not
    defined (outside the funnel) or not finite; the caller takes the numpy path there, which
    says why."""
    n = x.size
    k = n + 1
    ones = np.ones(k)
    mag0 = np.zeros((blocks[7], k))
    none = np.zeros(n)
    status, u_hat = _point_law(x, t, leaves, funnel, blocks, point_map)
    if status != 0:
        return 2, False, 0.0, 0.0, math.nan, ones, ones, mag0, none, none, none, 0.0, 0.0, u_hat
    out = _kernel(x, x, t, t, leaves, funnel, blocks)
    if out[0] != 0:
        return 1, False, 0.0, 0.0, math.nan, ones, ones, mag0, none, none, none, 0.0, 0.0, u_hat
    _magnitudes(out[7], out[8], mag0)
    l0 = -_INF
    for a in range(mag0.shape[0]):
        for j in range(k):
            if not math.isfinite(mag0[a, j]):
                return 1, False, 0.0, 0.0, math.nan, ones, ones, mag0, none, none, none, 0.0, 0.0, u_hat
        l0 = _nan_max(l0, _numpy_sum(mag0[a]))
    s0 = delta_u / l0 if l0 > 0 else 1.0
    weights, c0 = ones, s0
    if aniso:  # the components' speeds over the isotropic box of scale s0, floored, then normalised
        w = _speed(x, np.full(n, s0), u_hat, noise_bound, velocity)
        top = -_INF
        for i in range(n):
            top = _nan_max(top, w[i])
        floor = 1e-6 * (top if not (1.0 > top) else 1.0)
        weights = np.empty(k)
        for i in range(n):
            weights[i] = _nan_max(w[i], floor)
        weights[n] = 1.0
        top = -_INF
        for i in range(k):
            top = _nan_max(top, weights[i])
        for i in range(k):
            weights[i] = weights[i] / top
        row = np.empty(k)
        load = -_INF
        for a in range(mag0.shape[0]):
            for j in range(k):
                row[j] = mag0[a, j] * weights[j]
            load = _nan_max(load, _numpy_sum(row))
        c0 = delta_u / (load if not (1e-300 > load) else 1e-300)
    found, scale, c, fail_c, _, mag = _search(x, t, weights, c0, delta_u, hint, max_evals, rel_tol, margin, gamma,
                                              tiny, leaves, funnel, blocks)
    if not found:
        return 0, False, 0.0, 0.0, fail_c, weights, ones, mag, none, none, none, 0.0, 0.0, u_hat
    thresholds = scale * weights
    speed = _speed(x, thresholds[:n], u_hat, noise_bound, velocity)
    reach = _INF
    for i in range(n):
        r = thresholds[i] / max(speed[i], 1e-300) if speed[i] > 0 else _INF
        reach = r if (r < reach or r != r) and reach == reach else reach
    tau = np.nextafter(reach if reach < thresholds[n] else thresholds[n], 0.0)
    box_lo, box_hi = np.empty(n), np.empty(n)
    for i in range(n):  # Interval.around(x, c w)
        d = c * weights[i]
        box_lo[i], box_hi[i] = _dn(x[i] - d), _up(x[i] + d)
    return (0, True, scale, c, fail_c, weights, thresholds, mag, speed, box_lo, box_hi,
            _weighted_load(mag, mag, ones, gamma, tiny), tau, u_hat)


@njit(cache=True)
def _point_law(x, t, leaves, funnel, blocks, point_map):
    """``u(x, t) = -eps(xi) (g(x) K)^T grad rho(x)`` at a point, as
    :meth:`stlverify.control.law.PhaseLaw.u` computes it: rho and its gradient by the compiled
    soft-min (:func:`stlverify.logic._softmin.evaluate`), ``gamma`` with the C library's
    ``exp``, ``eps = log1p(xi) - log(-xi)``, each block's ``g K`` as a product of points (the
    robot's ``Rot(x3) base``, then ``K``).  Not numpy's to the bit: numpy's ``exp``, ``log``
    and small products round otherwise (``tests/test_kernel_search.py`` holds it to the law's
    ``u`` within the rounding the trace's certificate check allows for two evaluations).
    Returns ``(status, u)``: status 1 where ``xi`` is not in (-1, 0) or ``u`` is not finite."""
    kinds, dims, mats, shifts, params, ex = leaves
    eta, rho_max, gamma0, gamma_inf, decay, start = funnel
    bkind, boff, uoff, bn, bm, bex = blocks[0], blocks[1], blocks[2], blocks[3], blocks[4], blocks[8]
    pbase, pgain = point_map
    n = x.size
    u = np.zeros(blocks[7])
    rho, grad = _rho_at(x.reshape((1, n)), kinds, dims, mats, shifts, params, ex, eta, True)
    gam = (gamma0 - gamma_inf) * math.exp(-decay * (t - start)) + gamma_inf
    xi = (rho[0] - rho_max) / gam
    if not (-1.0 < xi < 0.0):
        return 1, u
    eps = math.log1p(xi) - math.log(-xi)
    g = np.empty((pbase.shape[1], pbase.shape[2]))  # a robot's block is 3 x 3, so the blocks are at least that
    for b in range(bkind.size):
        o, uo, k, mb = boff[b], uoff[b], bn[b], bm[b]
        if bkind[b] == 2:  # an expression agent: its generated f and g at the point
            out = np.empty(bex[4][b])
            call_point(bex[0][b, 0], x[o:o + k], bex[1][b], out)
            for r in range(k):
                for j in range(mb):
                    g[r, j] = out[k + r * mb + j]
        elif bkind[b] == 1:  # the robot: Rot(x3) base
            c, sn = math.cos(x[o + 2]), math.sin(x[o + 2])
            for j in range(3):
                g[0, j] = c * pbase[b, 0, j] + (-sn) * pbase[b, 1, j]
                g[1, j] = sn * pbase[b, 0, j] + c * pbase[b, 1, j]
                g[2, j] = pbase[b, 2, j]
        else:
            for r in range(k):
                for j in range(mb):
                    g[r, j] = pbase[b, r, j]
        for col in range(mb):
            acc = 0.0
            for r in range(k):
                gk = 0.0
                for j in range(mb):
                    gk += g[r, j] * pgain[b, j, col]
                acc += gk * grad[0, o + r]
            u[uo + col] = -eps * acc
    for i in range(u.size):
        if not math.isfinite(u[i]):
            return 1, u
    return 0, u


@dataclass(frozen=True, slots=True, eq=False)
class CompiledLaw:
    """A :class:`PhaseLaw` flattened into the arrays the kernel reads."""

    kinds: np.ndarray
    dims: np.ndarray
    mats: np.ndarray
    shifts: np.ndarray
    params: np.ndarray
    bkind: np.ndarray
    boff: np.ndarray
    uoff: np.ndarray
    bn: np.ndarray
    bm: np.ndarray
    bmat_lo: np.ndarray  # each block's constant factor (B, or the robot's base) times its block of K,
    bmat_hi: np.ndarray  # enclosed: the law's input map is g K
    m: int
    pbase: np.ndarray  # each block's constant factor (B, the robot's base, I) and its block of K, as
    pgain: np.ndarray  # points: the law's u(x, t) at the update (:func:`_point_law`)
    ex: tuple  # the expression leaves' addresses and numbers (stlverify.logic._softmin.expression_arrays)
    bex: tuple  # the expression agents' (_expression_block_arrays), then the blocks of K (pgain)
    domain: tuple[np.ndarray, np.ndarray]  # the plant's domain (lo, hi), every coordinate
    col_off: np.ndarray  # each input's agent's first coordinate (where _input_map keeps d(g K)/dx)

    @property
    def leaves(self) -> tuple[Any, ...]:
        """The predicates, as the kernel takes them."""
        return self.kinds, self.dims, self.mats, self.shifts, self.params, self.ex

    @property
    def blocks(self) -> tuple[Any, ...]:
        """The plant's input map g K, block by block, as the kernel takes it, and its domain."""
        return (self.bkind, self.boff, self.uoff, self.bn, self.bm, self.bmat_lo, self.bmat_hi, int(self.m), self.bex,
                self.domain)

    @property
    def point_map(self) -> tuple[np.ndarray, np.ndarray]:
        """The blocks' constant factors and gains as points, as :func:`_point_law` takes them."""
        return self.pbase, self.pgain



_KIND = {Affine: AFFINE, Ball: BALL, SquaredBall: SQUARED_BALL, Band: BAND,
         ExprPredicate: EXPRESSION}  # 0 to 4: what _leaf_bounds tests


def _blocks(plant: Plant) -> list[tuple[int, int, int, int, int, np.ndarray]] | None:
    agents = plant.agents if isinstance(plant, Stack) else (plant,)
    out = []
    o = u = 0
    for a in agents:
        if isinstance(a, SingleIntegrator):
            out.append((0, o, u, a.n, a.m, np.eye(a.n)))
        elif isinstance(a, LinearDrift):
            out.append((0, o, u, a.n, a.m, a.B))
        elif isinstance(a, Omnidirectional):
            out.append((1, o, u, 3, 3, a.base))
        elif isinstance(a, ExpressionPlant):
            out.append((2, o, u, a.n, a.m, np.zeros((a.n, a.m))))
        else:
            return None
        o, u = o + a.n, u + a.m
    return out


def compile_law(law: PhaseLaw) -> CompiledLaw | None:
    """The kernel's arrays for ``law``, or ``None`` if it has a plant the kernel lacks or a
    gain that couples the inputs of different agents.

    Parameters
    ----------
    law : PhaseLaw
        The law to flatten: its predicates (the leaves of ``rho``), its plant's input map
        and its gain ``K`` become the arrays of the returned :class:`CompiledLaw`.
    """
    blocks = _blocks(law.plant)
    if blocks is None or any(type(p) not in _KIND for p in law.rho.leaves):
        return None
    kmat = law.gain
    inside = np.zeros(kmat.shape, dtype=bool)
    for b in blocks:
        inside[b[2]:b[2] + b[4], b[2]:b[2] + b[4]] = True
    if np.any(kmat[~inside] != 0.0):
        return None
    kinds, dims, mats, shifts, params, ex = pack(law.rho.leaves)  # the soft-min's arrays, numbered as _KIND
    bsize = max(max(b[3], b[4]) for b in blocks)
    bmat_lo, bmat_hi = np.zeros((len(blocks), bsize, bsize)), np.zeros((len(blocks), bsize, bsize))
    pbase, pgain = np.zeros((len(blocks), bsize, bsize)), np.zeros((len(blocks), bsize, bsize))
    for i, b in enumerate(blocks):
        kb = kmat[b[2]:b[2] + b[4], b[2]:b[2] + b[4]]
        pbase[i, : b[5].shape[0], : b[5].shape[1]] = b[5]
        pgain[i, : kb.shape[0], : kb.shape[1]] = kb
        prod = point_matmul(kb.T, Interval.point(b[5].T))  # (base K)^T = K^T base^T, outward rounded
        bmat_lo[i, : b[5].shape[0], : b[5].shape[1]] = prod.lo.T
        bmat_hi[i, : b[5].shape[0], : b[5].shape[1]] = prod.hi.T
    agents = law.plant.agents if isinstance(law.plant, Stack) else (law.plant,)
    bex = (*_expression_block_arrays(agents), pgain)
    n = law.plant.n
    domain = law.plant.domain or (np.full(n, -np.inf), np.full(n, np.inf))
    col_off = np.zeros(law.plant.m, dtype=np.int64)
    for b in blocks:
        col_off[b[2]:b[2] + b[4]] = b[1]
    return CompiledLaw(kinds, dims, mats, shifts, params,
                       np.array([b[0] for b in blocks], dtype=np.int64), np.array([b[1] for b in blocks], dtype=np.int64),
                       np.array([b[2] for b in blocks], dtype=np.int64), np.array([b[3] for b in blocks], dtype=np.int64),
                       np.array([b[4] for b in blocks], dtype=np.int64), bmat_lo, bmat_hi, law.plant.m, pbase, pgain,
                       ex, bex, (np.ascontiguousarray(domain[0], dtype=float), np.ascontiguousarray(domain[1], dtype=float)),
                       col_off)


def enclose(law: PhaseLaw, c: CompiledLaw, lo: np.ndarray, hi: np.ndarray, t_lo: float,
            t_hi: float) -> KernelResult:
    """The compiled enclosure of ``law`` over ``[lo, hi] x [t_lo, t_hi]`` (absolute times).

    Parameters
    ----------
    law : PhaseLaw
    c : CompiledLaw
        ``compile_law(law)``.
    lo, hi : ndarray, shape (n,)
        The box in x.
    t_lo, t_hi : float
        The box in t.
    """
    status, *rest = _kernel(np.ascontiguousarray(lo, dtype=float), np.ascontiguousarray(hi, dtype=float), float(t_lo),
                            float(t_hi), c.leaves, _funnel(law), c.blocks)
    return KernelResult(KernelStatus(status), *rest)


def _funnel(law: PhaseLaw) -> tuple[float, ...]:
    f = law.funnel
    return (float(law.rho.eta), float(f.rho_max), float(f.gamma0), float(f.gamma_inf), float(f.decay),
            float(law.start))


#: the longest row :func:`_numpy_sum` reproduces (numpy's pairwise block)
SEARCH_MAX_COLUMNS = 128


def search(law: PhaseLaw, c: CompiledLaw, x: np.ndarray, t: float, weights: np.ndarray, c0: float, delta_u: float,
           hint: float | None, max_evals: int, rel_tol: float, margin: float
           ) -> tuple[bool, float, float, float, int, np.ndarray] | None:
    """The threshold search's loop over boxes, compiled (:func:`_search`, whose tuple it
    returns); ``None`` where a row of the Jacobian is longer than :data:`SEARCH_MAX_COLUMNS`.

    Parameters
    ----------
    law : PhaseLaw
    c : CompiledLaw
        ``compile_law(law)``.
    x : ndarray, shape (n,)
        The state of the update.
    t : float
        Its absolute time.
    weights : ndarray, shape (n + 1,)
        The box's shape: its half-widths are ``scale * weights``.
    c0 : float
        The search's upper end, ``delta_u / L`` at the point.
    delta_u : float
        The bound to certify.
    hint : float, optional
        The scale to start at (the previous update's), used when inside ``(0, c0)``.
    max_evals, rel_tol : int, float
        The search's budget and its stopping tolerance.
    margin : float
        The relative room left below ``delta_u / load`` for rounding.
    """
    from ..core.intervals import _TINY, _gamma

    k = x.size + 1
    if k > SEARCH_MAX_COLUMNS:
        return None
    return _search(np.ascontiguousarray(x, dtype=float), float(t), np.ascontiguousarray(weights, dtype=float),
                   float(c0), float(delta_u), float(hint) if hint is not None else -1.0, int(max_evals), float(rel_tol),
                   float(margin), _gamma(k - 1), float(_TINY), c.leaves, _funnel(law), c.blocks)


class FusedCertificate(NamedTuple):
    """What :func:`certify_point` computes of a threshold certificate, by name."""

    found: bool  # a box was certified
    scale: float  # the certified scale: thresholds = scale * weights
    box_scale: float  # the evaluated box's: half-widths box_scale * weights
    failed_at: float  # the scale of the last box that failed (NaN if none)
    weights: np.ndarray  # (n + 1,)
    thresholds: np.ndarray  # (n + 1,): scale * weights, the last for time
    row_mag: np.ndarray  # (m, n + 1): |J| over the evaluated box
    speed: np.ndarray  # (n,): the speed bound over the thresholds' region
    box_lo: np.ndarray  # (n,): the evaluated box, x -+ box_scale * weights[:n] rounded outward
    box_hi: np.ndarray
    lipschitz: float  # L_z = row_sum_max_up(row_mag)
    tau: float  # the Zeno bound
    u_hat: np.ndarray  # (m,): u(x, t), the held input (_point_law)


@dataclass(frozen=True, slots=True, eq=False)
class VelocityBlocks:
    """A plant flattened into the arrays :func:`_velocity` reads (:mod:`stlverify.certificate._velocity` encloses the velocity with them): one block per agent, with
    its kind (0: ``A x + B u``, 1: the robot's ``Rot(x3) (M u)``, 2: an expression agent's
    generated ``f + g u``), its offsets in ``x`` and
    ``u``, its sizes, its drift ``A`` (zero where there is none) and its input matrix (``B``,
    or the robot's ``M``)."""

    kind: np.ndarray
    xoff: np.ndarray
    uoff: np.ndarray
    nb: np.ndarray
    mb: np.ndarray
    drift: np.ndarray  # (blocks, size, size)
    inmap: np.ndarray  # (blocks, size, size)
    expressions: tuple  # the expression agents' (stlverify.control.expression_plant._expression_block_arrays)

    @property
    def arrays(self) -> tuple[Any, ...]:
        """The blocks as ``_velocity`` takes them, after the box, the input and the noise."""
        return self.kind, self.xoff, self.uoff, self.nb, self.mb, self.drift, self.inmap, self.expressions


def _agent_block(a: Plant) -> tuple[int, np.ndarray, np.ndarray] | None:
    if isinstance(a, SingleIntegrator):
        return 0, np.zeros((a.n, a.n)), np.eye(a.n)
    if isinstance(a, LinearDrift):
        return 0, a.A, a.B
    if isinstance(a, Omnidirectional):
        return 1, np.zeros((3, 3)), a.base
    if isinstance(a, ExpressionPlant):
        return 2, np.zeros((a.n, a.n)), np.zeros((a.n, a.m))
    return None


@functools.lru_cache(maxsize=64)
def velocity_blocks(plant: Plant) -> VelocityBlocks | None:
    """The compiled enclosure's arrays for ``plant``, or ``None`` where it has an agent the
    compiled enclosure lacks.

    Parameters
    ----------
    plant : Plant
        The plant, alone or a :class:`~stlverify.control.plants.Stack` of agents.
    """
    agents = plant.agents if isinstance(plant, Stack) else (plant,)
    rows = []
    o = u = 0
    for a in agents:
        got = _agent_block(a)
        if got is None:
            return None
        rows.append((got[0], o, u, a.n, a.m, got[1], got[2]))
        o, u = o + a.n, u + a.m
    size = max(max(r[3], r[4]) for r in rows)
    drift, inmap = np.zeros((len(rows), size, size)), np.zeros((len(rows), size, size))
    for i, r in enumerate(rows):
        drift[i, : r[3], : r[3]] = r[5]
        inmap[i, : r[6].shape[0], : r[6].shape[1]] = r[6]
    col = lambda j: np.array([r[j] for r in rows], dtype=np.int64)  # noqa: E731
    return VelocityBlocks(col(0), col(1), col(2), col(3), col(4), drift, inmap, _expression_block_arrays(agents))


@functools.lru_cache(maxsize=64)
def _fused_arguments(law: PhaseLaw, c: CompiledLaw) -> tuple[Any, ...] | None:
    """:func:`_certify`'s arguments that depend on the law alone (computed once per law):
    the row sums' rounding term and tiny, the leaves, the funnel, the blocks, the plant's
    velocity blocks, the point input map; ``None`` where a row of ``J`` is longer than :data:`SEARCH_MAX_COLUMNS`
    or the plant has no compiled velocity."""
    from ..core.intervals import _TINY, _gamma

    n = law.plant.n
    vb = velocity_blocks(law.plant)
    if n + 1 > SEARCH_MAX_COLUMNS or vb is None:
        return None
    return _gamma(n), float(_TINY), c.leaves, _funnel(law), c.blocks, vb.arrays, c.point_map


def certify_point(law: PhaseLaw, c: CompiledLaw, x: np.ndarray, t: float, delta_u: float, noise_bound: float,
                  aniso: bool, hint: float | None, max_evals: int, rel_tol: float,
                  margin: float) -> FusedCertificate | None:
    """The threshold certificate's numbers at ``(x, t)``, ``u_hat`` included, in one compiled
    call (:func:`_certify`), or ``None`` where the compiled path declines: ``u_hat`` is not
    defined or not finite there, the kernel cannot enclose the law at the point, a row of
    the Jacobian is longer than :data:`SEARCH_MAX_COLUMNS`, or the plant has no compiled
    velocity (the numpy path then certifies, or says why it cannot).

    Parameters
    ----------
    law : PhaseLaw
    c : CompiledLaw
        ``compile_law(law)``.
    x : ndarray, shape (n,)
        The state of the update.
    t : float
        Its absolute time.
    delta_u, noise_bound : float
        The bound to certify, and ``W``.
    aniso : bool
        One threshold per component, else the paper's one.
    hint : float, optional
        The scale to start the search at.
    max_evals, rel_tol, margin
        As for :func:`search`.
    """
    static = _fused_arguments(law, c)
    if static is None:
        return None
    got = _certify(np.ascontiguousarray(x, dtype=float), float(t), float(delta_u), float(noise_bound), bool(aniso),
                   float(hint) if hint is not None else -1.0, int(max_evals), float(rel_tol), float(margin), *static)
    return None if got[0] != 0 else FusedCertificate(*got[1:])


_READY = False


def ensure_compiled() -> None:
    """Compile (or load from numba's cache) the kernel once per process, outside any timing."""
    global _READY
    if _READY:
        return
    from ..logic._softmin import NO_EXPRESSIONS

    i1, o1 = np.zeros(1, dtype=np.int64), np.ones(1, dtype=np.int64)
    leaves = (i1, o1, np.ones((1, 1, 1)), np.zeros((1, 1)), np.zeros(1), NO_EXPRESSIONS)
    bex = _expression_block_arrays((SingleIntegrator(1),))
    blocks = (i1, i1, i1, o1, o1, np.ones((1, 1, 1)), np.ones((1, 1, 1)), 1, (*bex, np.ones((1, 1, 1))),
              (np.full(1, -np.inf), np.full(1, np.inf)))
    funnel = (1.0, 1.0, 2.0, 1.0, 0.0, 0.0)
    _kernel(np.zeros(1), np.ones(1), 0.0, 0.0, leaves, funnel, blocks)
    _search(np.zeros(1), 0.0, np.ones(2), 1.0, 1.0, -1.0, 1, 0.05, 0.0, 0.0, 0.0, leaves, funnel, blocks)
    velocity = (i1, i1, i1, o1, o1, np.zeros((1, 1, 1)), np.ones((1, 1, 1)), bex)
    point_map = (np.ones((1, 1, 1)), np.ones((1, 1, 1)))
    _certify(np.zeros(1), 0.0, 1.0, 0.0, True, -1.0, 1, 0.05, 0.0, 0.0, 0.0, leaves, funnel, blocks, velocity,
             point_map)
    _READY = True


#: The package's own certificate functions, under names no fault plant or test spy replaces
#: (``properties/kernel_mutants.py`` swaps ``_certify`` and the stages it calls): the closed
#: loop's compiled update (:mod:`stlverify.sim._updatekernel`) is compiled from ``CERTIFY``,
#: and runs only while ``_certify`` and ``certify_point`` are still these
#: (:func:`stlverify.sim.loop._general_path_intact`).
CERTIFY = _certify
CERTIFY_POINT = certify_point


# numba's cache of this module's compiled functions also depends on the files they call into
depend_on(globals(), _softmin_module, _rounding_module, _semantics_module)
