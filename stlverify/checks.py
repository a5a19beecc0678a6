"""Checks that judge results against the guarantees they claim.

For now: :func:`check_certificate`, which tests a certificate of
:mod:`stlverify.certify` by sampling the control law itself (no enclosure involved):
difference quotients of ``u`` on the certified box never exceed ``L_z`` (nor the row-wise
bounds ``sum_j mag(J_kj) |dz_j|``), and ``||u(z) - u_hat||_inf <= delta_u`` at random points
and at every vertex of the trigger region.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .certify import Certificate
from .control import PhaseLaw

__all__ = ["CertificateCheck", "check_certificate"]

Array = NDArray[np.float64]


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

    @property
    def holds(self) -> bool:
        return self.max_quotient <= self.lipschitz and self.max_row_excess <= 0.0 and self.max_deviation <= self.delta_u


def _u(law: PhaseLaw, z: Array) -> Array:
    return law.u_many(z[:, :-1], z[:, -1])


def check_certificate(law: PhaseLaw, cert: Certificate, *, delta_u: float, pairs: int = 10_000,
                      seed: int = 0, max_vertices: int = 4096) -> CertificateCheck:
    """Sample ``u`` on ``cert``'s box and trigger region; see the module docstring.

    Half of the pairs are uniform in the box; the other half are adversarial steps along
    the sign pattern of each row of the pointwise Jacobian (the direction that makes that
    row's change largest to first order).
    """
    rng = np.random.default_rng(seed)
    lo = np.append(cert.box_lo, cert.t)
    hi = np.append(cert.box_hi, cert.t_hi)
    d = lo.size
    half = pairs // 2
    z1 = lo + rng.random((half, d)) * (hi - lo)
    z2 = lo + rng.random((half, d)) * (hi - lo)
    # adversarial: z +- h * sign(J_k(z)) for rows k, h up to the box half-width
    base = lo + rng.random((pairs - half, d)) * (hi - lo)
    mid = 0.5 * (lo + hi)
    jac = law.jacobian(mid[:-1], float(mid[-1]))
    rows = rng.integers(0, jac.shape[0], size=base.shape[0])
    sign = np.sign(jac[rows])
    sign[sign == 0] = 1.0
    h = rng.random((base.shape[0], 1)) * (hi - lo) / 2
    a1 = np.clip(base - h * sign, lo, hi)
    a2 = np.clip(base + h * sign, lo, hi)
    za = np.vstack([z1, a1])
    zb = np.vstack([z2, a2])
    du = np.abs(_u(law, za) - _u(law, zb))
    dz = np.abs(za - zb)
    dzn = dz.max(axis=1)
    ok = dzn > 0
    quotient = float((du.max(axis=1)[ok] / dzn[ok]).max()) if ok.any() else 0.0
    row_bound = dz @ cert.enclosure.row_mag.T  # (P, m)
    excess = float((du - row_bound).max())
    # the trigger region: |x_j - x_ij| <= delta_x_j, t in [t_i, t_i + delta_t]
    rlo = np.append(cert.x - cert.delta_x, cert.t)
    rhi = np.append(cert.x + cert.delta_x, cert.t + cert.delta_t)
    pts = [rlo + rng.random((2000, d)) * (rhi - rlo)]
    if 2 ** d <= max_vertices:
        corners = np.array(list(itertools.product([0.0, 1.0], repeat=d)))
        pts.append(rlo + corners * (rhi - rlo))
    region = np.vstack(pts)
    dev = float(np.abs(_u(law, region) - cert.u_hat).max())
    return CertificateCheck(int(ok.sum()), quotient, cert.lipschitz, excess, dev, delta_u, region.shape[0])
