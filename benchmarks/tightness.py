"""Tightness of L_z along the paper-phase-1 trajectory: L_z / L_sampled at 51 states.

L_sampled is the largest ||J(z)||_inf found at every vertex of the certified box, at 200
random points and by L-BFGS-B from the three best of them: a lower bound on the true
supremum, so the ratios are upper bounds on the overestimation.  Run::

    python -m benchmarks.tightness            # default tier and the bisection tier
    python -m benchmarks.tightness 0 tangent  # the tangent bound on rho
"""

from __future__ import annotations

import itertools
import json
import sys

import numpy as np
from scipy.optimize import minimize

from stlverify.certificate.threshold import BoxSearch, certify

from .paper_phase1 import scenario


def _norm(law, z):
    return float(np.abs(law.jacobian(z[:-1], z[-1])).sum(axis=1).max())


def sampled_sup(law, cert, rng):
    lo = np.append(cert.box_lo, cert.t)
    hi = np.append(cert.box_hi, cert.t_hi)
    corners = lo + np.array(list(itertools.product([0.0, 1.0], repeat=lo.size))) * (hi - lo)
    pts = np.vstack([corners, lo + rng.random((200, lo.size)) * (hi - lo)])
    vals = np.array([_norm(law, z) for z in pts])
    best = float(vals.max())
    for z0 in pts[np.argsort(vals)[-3:]]:
        r = minimize(lambda z: -_norm(law, z), z0, bounds=list(zip(lo, hi)), method="L-BFGS-B",
                     options={"maxiter": 30})
        best = max(best, float(-r.fun))
    return best


def measure(splits: int, seed: int = 0, *, tangent: bool = False) -> dict[str, float]:
    spec, law, times, states = scenario()
    rng = np.random.default_rng(seed)
    ratios, deltas = [], []
    for x, t in zip(states, times):
        cert = certify(law, x, float(t), delta_u=50.0, search=BoxSearch(splits=splits, tangent=tangent))
        ratios.append(cert.lipschitz / sampled_sup(law, cert, rng))
        deltas.append(cert.delta)
    r = np.array(ratios)
    return {"splits": splits, "tangent": tangent, "states": int(r.size), "median": float(np.median(r)), "max": float(r.max()),
            "mean_delta": float(np.mean(deltas))}


if __name__ == "__main__":
    args = sys.argv[1:]
    use_tangent = "tangent" in args
    tiers = [int(a) for a in args if a != "tangent"] or [0, 8]
    for s in tiers:
        print(json.dumps(measure(s, tangent=use_tangent)))
