"""A compiled (numba) twin of :meth:`stlverify.certificate.pieces.PathCertificate.safe`.

The closed loop asks a first-order certificate "can the rule fire within ``h`` of this
measured ``(t, x)``?" at every step of its scan and at 66 look-aheads of the Zeno bound: a
few hundred questions per update, each answered in numpy by about 40 calls on arrays of 1
to 4 elements.  This module answers them with the same arithmetic, one float operation at
a time, in the order numpy performs it (its sums are numpy's pairwise sums of a contiguous
row, which the reference uses for that reason: ``einsum``'s order depends on the CPU's
vector unit), so the two give the same answer to the bit (``tests/test_pathkernel.py``
compares them on certificates of real runs, and on a query whose bound lies within an ulp
of the threshold).  No rounding
mode is involved: ``safe`` compares float terms with the threshold exactly as the numpy
version does, and the certificate's soundness rests on the enclosures inside its pieces.

The numpy method stays the reference (:meth:`~stlverify.certificate.pieces.PathCertificate.safe_reference`).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ..core._numba_cache import depend_on
from ..logic import _softmin as _softmin_module
from . import _kernel as _kernel_module
from ._kernel import _numpy_sum

__all__ = ["reach_safe", "terms"]


@njit(cache=True)
def _piece_of(s0: np.ndarray, t: float) -> int:
    """``clip(searchsorted(s0, t, side="right") - 1, 0, len(s0) - 1)``."""
    k = np.searchsorted(s0, t, side="right") - 1
    return min(max(k, 0), s0.size - 1)


@njit(cache=True)
def _term_max(jac: np.ndarray, w: np.ndarray, dlo: np.ndarray, dhi: np.ndarray, lo: np.ndarray,
              hi: np.ndarray) -> float:
    """``max_k (|centre_k| + radius_k + (W far)_k)`` of one piece over ``z - a`` in
    ``[lo, hi]`` (``PathCertificate._terms``), its three sums numpy's pairwise sums of the
    same products (:func:`~stlverify.certificate._kernel._numpy_sum`)."""
    m, nz = jac.shape
    pc, pr, pf = np.empty(nz), np.empty(nz), np.empty(nz)
    best = -np.inf
    for k in range(m):
        for j in range(nz):
            pc[j] = jac[k, j] * (0.5 * (lo[j] + hi[j]))
            pr[j] = abs(jac[k, j]) * (0.5 * (hi[j] - lo[j]))
            pf[j] = w[k, j] * max(abs(lo[j]), abs(hi[j]))
        centre = _numpy_sum(pc) + 0.5 * (dlo[k] + dhi[k])
        radius = _numpy_sum(pr) + 0.5 * (dhi[k] - dlo[k])
        term = abs(centre) + radius + _numpy_sum(pf)
        if term > best or np.isnan(term):
            best = term
    return best


@njit(cache=True)
def terms(k: np.ndarray, lo: np.ndarray, hi: np.ndarray, jac: np.ndarray, w: np.ndarray, dlo: np.ndarray,
          dhi: np.ndarray) -> np.ndarray:
    """``PathCertificate._terms_reference``: the bound (N, m) of piece ``k[q]`` over ``z - a``
    in ``[lo[q], hi[q]]``, the same float operations in the same order (each sum numpy's
    pairwise sum of the same products), without gathering an ``(m, n + 1)`` matrix per point."""
    nq, nz = lo.shape
    m = jac.shape[1]
    out = np.empty((nq, m))
    pc, pr, pf = np.empty(nz), np.empty(nz), np.empty(nz)
    for q in range(nq):
        p = k[q]
        for r in range(m):
            for j in range(nz):
                pc[j] = jac[p, r, j] * (0.5 * (lo[q, j] + hi[q, j]))
                pr[j] = abs(jac[p, r, j]) * (0.5 * (hi[q, j] - lo[q, j]))
                pf[j] = w[p, r, j] * max(abs(lo[q, j]), abs(hi[q, j]))
            centre = _numpy_sum(pc) + 0.5 * (dlo[p, r] + dhi[p, r])
            radius = _numpy_sum(pr) + 0.5 * (dhi[p, r] - dlo[p, r])
            out[q, r] = abs(centre) + radius + _numpy_sum(pf)
    return out


@njit(cache=True)
def reach_safe(ts: np.ndarray, xs: np.ndarray, hs: np.ndarray, s0: np.ndarray, s1: np.ndarray,
               vlo: np.ndarray, vhi: np.ndarray, blo: np.ndarray, bhi: np.ndarray, anchor: np.ndarray,
               jac: np.ndarray, w: np.ndarray, dlo: np.ndarray, dhi: np.ndarray, horizon: float,
               threshold: float) -> np.ndarray:
    """``PathCertificate.safe`` on the certificate's stacked pieces: for each ``(ts[q],
    xs[q])``, whether the rule cannot fire within ``hs[q]``.

    Parameters
    ----------
    ts, xs, hs : ndarray, shapes (N,), (N, n), (N,)
        The measured times and states, and the look-ahead of each.
    s0, s1 : ndarray, shape (P,)
        The pieces' time ranges.
    vlo, vhi : ndarray, shape (P, n)
        Each piece's enclosure of ``x'``.
    blo, bhi, anchor : ndarray, shape (P, n + 1)
        Each piece's box in ``z`` and its anchor.
    jac, w : ndarray, shape (P, m, n + 1)
        Each piece's ``J`` and ``W``.
    dlo, dhi : ndarray, shape (P, m)
        Each piece's enclosure of ``u(a) - u_hat``.
    horizon, threshold : float
        The certificate's horizon and the bound at which its rule fires.

    Returns
    -------
    ndarray of bool, shape (N,)
    """
    nq, n = xs.shape
    out = np.zeros(nq, dtype=np.bool_)
    lo = np.empty(n + 1)
    hi = np.empty(n + 1)
    rvlo = np.empty(n)
    rvhi = np.empty(n)
    for q in range(nq):
        t, h = ts[q], hs[q]
        end = t + h
        if not end <= horizon:
            continue
        k0 = _piece_of(s0, t)
        k1 = _piece_of(s0, min(end, horizon))
        good = True
        for k in range(k0, max(k1, k0) + 1):
            for i in range(n):  # the hull of the velocities passed through
                if k == k0:
                    rvlo[i], rvhi[i] = vlo[k, i], vhi[k, i]
                else:
                    rvlo[i], rvhi[i] = min(rvlo[i], vlo[k, i]), max(rvhi[i], vhi[k, i])
            ea = max(s0[k] - t, 0.0)
            eb = max(min(s1[k], end) - t, ea)
            for i in range(n):
                rlo = min(ea * rvlo[i], eb * rvlo[i])
                rhi = max(ea * rvhi[i], eb * rvhi[i])
                x = xs[q, i]
                if not (x + rlo >= blo[k, i] and x + rhi <= bhi[k, i]):
                    good = False
                dx = x - anchor[k, i]
                lo[i], hi[i] = dx + rlo, dx + rhi
            dt = t - anchor[k, n]
            lo[n], hi[n] = dt + ea, dt + eb
            if not good or not _term_max(jac[k], w[k], dlo[k], dhi[k], lo, hi) <= threshold:
                good = False
                break
        out[q] = good
    return out


# numba's cache of this module's compiled functions also depends on the files they call into
depend_on(globals(), _kernel_module, _softmin_module)
