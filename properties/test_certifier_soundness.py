"""Soundness of certified thresholds and first-order certificates, judged by sampling the law.

On random plants (single integrators, linear plants, omnidirectional robots), formulas,
funnels, gains (scalar, per input, SPD matrices, balanced) and states: difference quotients
of u on the certified box never exceed L_z (and never exceed the row-wise bounds), and
||u(z) - u_hat||_inf <= delta_u at random points and every vertex of the trigger region
(10^4 pairs per case); and every first-order certificate's claim
|u_k(z) - u_hat_k| <= |d + J (z - a)|_k + (W |z - a|)_k holds at points of every piece's box
(uniform, and on the segments from each anchor to the box's corners).
"""

import pytest
from hypothesis import assume, HealthCheck, event, given, settings

from stlverify.certificate.threshold import BoxSearch, certify
from stlverify.core.errors import CertificationError
from stlverify.certificate.recheck import check_certificate, check_path_certificate
from stlverify.certificate.path import certify_path
from stlverify.testing.strategies import law_cases

PAIRS = 10_000


def certificate_holds(case, *, aniso, **tier):
    """Certify at the case's state with the search settings ``tier`` (:class:`BoxSearch`'s
    fields) and recheck the certificate by sampling; ``None`` where it refused."""
    try:
        cert = certify(case.law, case.x, case.t, delta_u=case.delta_u, aniso=aniso, noise_bound=case.noise_bound,
                       search=BoxSearch(**tier))
    except CertificationError:
        event("refused")
        assume(False)  # a refusal claims nothing; Hypothesis fails the test if most draws end here
    event("certified")
    return check_certificate(case.law, cert, delta_u=case.delta_u, pairs=PAIRS)


TIERS = {"iso": dict(aniso=False), "aniso": dict(aniso=True),
         "iso-split2-tangent": dict(aniso=False, splits=2, tangent=True),  # the numpy reference engine
         "iso-numpy": dict(aniso=False, engine="numpy")}


@pytest.mark.parametrize("tier", sorted(TIERS))
@settings(suppress_health_check=[HealthCheck.too_slow])  # examples: the profile
@given(case=law_cases())
def test_certified_threshold_is_sound(case, tier):
    r = certificate_holds(case, **TIERS[tier])
    assert r.max_quotient <= r.lipschitz, r
    assert r.max_row_excess <= 0.0, r
    assert r.max_deviation <= r.delta_u, r


@pytest.mark.parametrize("pieces", [1, 64], ids=["etc-linear", "etc-path"])
@settings(suppress_health_check=[HealthCheck.too_slow])  # examples: the profile
@given(case=law_cases())
def test_first_order_certificate_is_sound(case, pieces):
    try:
        cert = certify_path(case.law, case.x, case.t, delta_u=case.delta_u, t_end=case.law.funnel.t_star,
                            noise_bound=case.noise_bound, max_pieces=pieces)
    except CertificationError:
        event("refused")
        assume(False)  # a refusal claims nothing; Hypothesis fails the test if most draws end here
    event(f"certified, {len(cert.pieces)} piece(s)" if len(cert.pieces) < 4 else "certified, 4 or more pieces")
    r = check_path_certificate(case.law, cert, points=4000)
    assert r.max_excess <= 0.0, r
    assert r.max_deviation <= r.delta_u, r
    assert cert.tau > 0
