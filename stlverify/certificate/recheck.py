"""Checks that judge results against the guarantees they claim.

For now: :func:`check_certificate`, which tests a certificate of
:mod:`stlverify.certificate.threshold` by sampling the control law itself (no enclosure involved):
difference quotients of ``u`` on the certified box never exceed ``L_z`` (nor the row-wise
bounds ``sum_j mag(J_kj) |dz_j|``), and ``||u(z) - u_hat||_inf <= delta_u`` at random points
and at every vertex of the trigger region.  Sampled differences are credited the
floating-point error of evaluating ``u`` (``_FLOAT_SLACK``), since the bounds are about the
exact law; without that, differences of 1e-18 between near-equal values were reported.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .threshold import Certificate
from ..control.law import PhaseLaw
from .pieces import PathCertificate

__all__ = ["CertificateCheck", "check_certificate", "PathCheck", "check_path_certificate"]

Array = NDArray[np.float64]

#: Relative error allowed for a floating-point evaluation of u (16 ulps; u is a short
#: chain of dot products, exp and log, each accurate to a few ulps).
_FLOAT_SLACK = 16 * np.finfo(float).eps


@dataclass(frozen=True, slots=True)
class CertificateCheck:
    """What sampling found; ``holds`` is the verdict."""

    pairs: int
    max_quotient: float  # max ||du||_inf / ||dz||_inf over the sampled pairs
    lipschitz: float
    max_row_excess: float  # max over pairs and rows of |du_k| - sum_j M_kj |dz_j| (<= 0 if sound)
    max_deviation: float  # max ||u(z) - u_hat||_inf over the trigger region's samples and vertices
    delta_u: float
    region_points: int
    exact_reevaluations: int = 0  # pairs re-evaluated in mpmath because float u was inconclusive

    @property
    def holds(self) -> bool:
        return self.max_quotient <= self.lipschitz and self.max_row_excess <= 0.0 and self.max_deviation <= self.delta_u



def _du_exact(law: PhaseLaw, za: NDArray[np.float64], zb: NDArray[np.float64]) -> NDArray[np.float64]:
    """``|u(za) - u(zb)|`` of the exact law, in mpmath (:mod:`._mpeval`, imported here: only a
    sample that a floating-point bound flags needs it, and mpmath costs a start-up)."""
    from ._mpeval import du_exact

    return du_exact(law, za, zb)


def _u(law: PhaseLaw, z: Array) -> Array:
    return law.u_many(z[:, :-1], z[:, -1])


def _u_scale(law: PhaseLaw, z: Array) -> Array:
    """``(|ln(1+xi)| + |ln(-xi)|) |K| |g|^T sum_i w_i |grad h_i|``: the size of the terms summed
    to get ``u``.

    Rounding errors in ``u`` are relative to this, not to ``|u|``: near the optimum of rho
    the weighted gradients cancel, and near xi = -1/2 the two logarithms of eps cancel, so
    ``u`` is tiny while its absolute error is not.
    """
    xs, ts = z[:, :-1], z[:, -1]
    rho = law.rho
    w, _ = rho._weights(rho._h(xs))
    grads = np.abs(np.stack([p.gradient(xs) for p in rho.leaves], axis=-2))
    size = np.einsum("ki,kij->kj", w, grads)
    with np.errstate(invalid="ignore", divide="ignore"):
        xi = np.clip(law.xi_many(xs, ts), -1.0, 0.0)
        eps = np.abs(np.log1p(xi)) + np.abs(np.log(-xi))
    return eps[:, None] * law.abs_input_map_times(xs, size)


def check_certificate(law: PhaseLaw, cert: Certificate, *, delta_u: float, pairs: int = 10_000,
                      seed: int = 0, max_vertices: int = 4096) -> CertificateCheck:
    """Sample ``u`` on ``cert``'s box and trigger region; see the module docstring.

    Half of the pairs are uniform in the box; the other half are adversarial steps along
    the sign pattern of each row of the pointwise Jacobian (the direction that makes that
    row's change largest to first order).

    Parameters
    ----------
    law : PhaseLaw
        The law the certificate was made for; ``u`` is sampled from it.
    cert : Certificate
        The certificate to test (its box, trigger region, ``u_hat``, ``row_mag`` and
        ``lipschitz``).
    delta_u : float
        The bound ``||u(z) - u_hat||_inf <= delta_u`` that must hold on the trigger region.
    pairs : int
        How many pairs of points to sample in the box for the difference quotients.
    seed : int
        Seed of the random generator (:func:`numpy.random.default_rng`).
    max_vertices : int
        The trigger region's ``2^(n + 1)`` vertices are checked too when there are at most
        this many.
    """
    rng = np.random.default_rng(seed)
    za, zb = _pairs(law, cert, rng, pairs)
    ua, ub = _u(law, za), _u(law, zb)
    # u itself is evaluated in floating point, with a relative error of a few ulps; the
    # bounds are about the exact u, so the sampled differences are credited that error.
    du = np.maximum(np.abs(ua - ub) - _FLOAT_SLACK * (_u_scale(law, za) + _u_scale(law, zb)), 0.0)
    dz = np.abs(za - zb)
    dzn = dz.max(axis=1)
    ok = dzn > 0
    row_bound = dz @ cert.row_mag.T  # (P, m)
    # Double-precision u carries rounding error (near xi = -1/2 eps is tiny and its relative
    # error large), so every sample that exceeds a bound after the float slack is
    # re-evaluated exactly in mpmath; the verdict is about the exact law.
    quot = np.where(ok, du.max(axis=1) / np.maximum(dzn, 1e-300), 0.0)
    over = np.maximum((du - row_bound).max(axis=1) / np.maximum(row_bound.max(axis=1), 1e-300),
                      quot / max(cert.lipschitz, 1e-300) - 1.0)
    flagged = np.flatnonzero(over > 0)
    for i in flagged[np.argsort(-over[flagged])]:  # worst first
        du[i] = _du_exact(law, za[i], zb[i])
        if (du[i] > row_bound[i]).any() or (ok[i] and du[i].max() / dzn[i] > cert.lipschitz):
            break  # a violation of the exact law: the verdict is settled, the rest need not be resolved
    quotient = float((du.max(axis=1)[ok] / dzn[ok]).max()) if ok.any() else 0.0
    excess = float((du - row_bound).max())
    dev, region = _region_deviation(law, cert, rng, delta_u, max_vertices)
    return CertificateCheck(int(ok.sum()), quotient, cert.lipschitz, excess, dev, delta_u, region,
                            int(flagged.size))


def _pairs(law: PhaseLaw, cert: Certificate, rng: np.random.Generator, pairs: int) -> tuple[Array, Array]:
    """The pairs of points of the box :func:`check_certificate` compares: half uniform, half
    adversarial steps ``z +- h sign(J_k)`` along a row's sign pattern (``h`` up to the box's
    half-width)."""
    lo = np.append(cert.box_lo, cert.t)
    hi = np.append(cert.box_hi, cert.t_hi)
    d = lo.size
    half = pairs // 2
    z1 = lo + rng.random((half, d)) * (hi - lo)
    z2 = lo + rng.random((half, d)) * (hi - lo)
    base = lo + rng.random((pairs - half, d)) * (hi - lo)
    mid = 0.5 * (lo + hi)
    jac = law.jacobian(mid[:-1], float(mid[-1]))
    rows = rng.integers(0, jac.shape[0], size=base.shape[0])
    sign = np.sign(jac[rows])
    sign[sign == 0] = 1.0
    h = rng.random((base.shape[0], 1)) * (hi - lo) / 2
    a1 = np.clip(base - h * sign, lo, hi)
    a2 = np.clip(base + h * sign, lo, hi)
    return np.vstack([z1, a1]), np.vstack([z2, a2])


def _region_deviation(law: PhaseLaw, cert: Certificate, rng: np.random.Generator, delta_u: float,
                      max_vertices: int) -> tuple[float, int]:
    """The largest ``||u(z) - u_hat||_inf`` sampled on the trigger region (``|x_j - x_ij| <=
    delta_x_j``, ``t`` in ``[t_i, t_i + delta_t]``: 2,000 points and its vertices), exactly
    where it exceeds ``delta_u`` in floats; and how many points."""
    d = cert.x.size + 1
    rlo = np.append(cert.x - cert.delta_x, cert.t)
    rhi = np.append(cert.x + cert.delta_x, cert.t + cert.delta_t)
    pts = [rlo + rng.random((2000, d)) * (rhi - rlo)]
    if 2 ** d <= max_vertices:
        corners = np.array(list(itertools.product([0.0, 1.0], repeat=d)))
        pts.append(rlo + corners * (rhi - rlo))
    region = np.vstack(pts)
    ur = _u(law, region)
    u_hat_scale = _u_scale(law, np.append(cert.x, cert.t)[None, :])[0]
    devs = np.abs(ur - cert.u_hat) - _FLOAT_SLACK * (_u_scale(law, region) + u_hat_scale)
    z_i = np.append(cert.x, cert.t)
    for i in np.flatnonzero(devs.max(axis=1) > delta_u):
        devs[i] = _du_exact(law, region[i], z_i)
        if devs[i].max() > delta_u:
            break
    return float(devs.max()), region.shape[0]


@dataclass(frozen=True, slots=True)
class PathCheck:
    """What sampling a first-order certificate found; ``holds`` is the verdict."""

    points: int
    max_excess: float  # max over points and inputs of |u_k(z) - u_hat_k| - bound_k(z) (<= 0 if sound)
    max_deviation: float  # max ||u(z) - u_hat||_inf at the points where the bound is below delta_u
    delta_u: float
    exact_reevaluations: int = 0

    @property
    def holds(self) -> bool:
        return self.max_excess <= 0.0 and self.max_deviation <= self.delta_u


def check_path_certificate(law: PhaseLaw, cert: PathCertificate, *, points: int = 4000, seed: int = 0) -> PathCheck:
    """Sample ``u`` in every piece's box: the claim ``|u_k(z) - u_hat_k| <= bound_k(z)`` must
    hold at every point, and ``||u - u_hat||_inf <= delta_u`` wherever the rule would still
    hold (the bound below ``delta_u``).

    Half the points are uniform in the boxes; the other half lie on the segments from each
    anchor to the box's corners (where the remainder term is largest relative to the
    first-order one).  Differences are credited the float error of ``u`` and re-evaluated in
    mpmath where they still exceed, as :func:`check_certificate` does.

    Parameters
    ----------
    law : PhaseLaw
        The law the certificate was made for; ``u`` is sampled from it.
    cert : PathCertificate
        The certificate to test.
    points : int
        How many points to sample in all, shared equally among the pieces (at least 8 per
        piece); a point outside the box of the piece that holds its time, where the claim
        says nothing, is dropped.
    seed : int
        Seed of the random generator (:func:`numpy.random.default_rng`).
    """
    rng = np.random.default_rng(seed)
    per = max(8, points // len(cert.pieces))
    zs, owner = [], []
    for k, p in enumerate(cert.pieces):
        u = p.lo + rng.random((per // 2, p.lo.size)) * (p.hi - p.lo)
        corners = np.where(rng.random((per - per // 2, p.lo.size)) < 0.5, p.lo, p.hi)
        seg = p.anchor + rng.random((corners.shape[0], 1)) * (corners - p.anchor)
        zs.append(np.vstack([u, seg]))
        owner.append(np.full(per, k))
    z = np.vstack(zs)
    ts = np.clip(z[:, -1], cert.t, cert.horizon)
    z[:, -1] = ts
    # each point is judged by the piece whose time span holds it (the claim is read by time)
    bound = cert.bound(ts, z[:, :-1])
    keep = np.all(np.isfinite(bound), axis=1)
    z, bound = z[keep], bound[keep]
    u = _u(law, z)
    slack = _FLOAT_SLACK * (_u_scale(law, z) + _u_scale(law, np.append(cert.x, cert.t)[None, :])[0])
    dev = np.maximum(np.abs(u - cert.u_hat) - slack, 0.0)
    excess = dev - bound
    flagged = np.flatnonzero(excess.max(axis=1) > 0)
    z_i = np.append(cert.x, cert.t)
    for i in flagged[np.argsort(-excess[flagged].max(axis=1))]:
        dev[i] = _du_exact(law, z[i], z_i)
        excess[i] = dev[i] - bound[i]
        if excess[i].max() > 0:
            break  # a violation of the exact law settles the verdict
    holding = bound.max(axis=1) <= cert.delta_u
    return PathCheck(int(z.shape[0]), float(excess.max()) if excess.size else -math.inf,
                     float(dev[holding].max()) if np.any(holding) else 0.0, cert.delta_u, int(flagged.size))
