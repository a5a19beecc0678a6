"""Soundness of certified thresholds, judged by sampling the law itself.

On random plants (single integrators, linear plants, omnidirectional robots), formulas,
funnels and states: difference quotients of u on the certified box never exceed L_z (and
never exceed the row-wise bounds), and ||u(z) - u_hat||_inf <= delta_u at random points and
every vertex of the trigger region; 10^4 pairs per case.
"""

import pytest
from hypothesis import HealthCheck, given, settings

from stlverify.certify import CertificationError, certify
from stlverify.checks import check_certificate
from stlverify.strategies import law_cases

PAIRS = 10_000


def certificate_holds(case, *, aniso, **tier):
    try:
        cert = certify(case.law, case.x, case.t, delta_u=case.delta_u, aniso=aniso, noise_bound=case.noise_bound,
                       **tier)
    except CertificationError:
        return None  # a refusal is sound by definition; test_refusals covers when it happens
    return check_certificate(case.law, cert, delta_u=case.delta_u, pairs=PAIRS)


TIERS = {"iso": dict(aniso=False), "aniso": dict(aniso=True),
         "iso-split2-tangent": dict(aniso=False, splits=2, tangent=True),  # the numpy reference engine
         "iso-numpy": dict(aniso=False, engine="numpy")}


@pytest.mark.parametrize("tier", sorted(TIERS))
@settings(suppress_health_check=[HealthCheck.too_slow])  # examples: the profile
@given(case=law_cases())
def test_certified_threshold_is_sound(case, tier):
    r = certificate_holds(case, **TIERS[tier])
    if r is not None:
        assert r.max_quotient <= r.lipschitz, r
        assert r.max_row_excess <= 0.0, r
        assert r.max_deviation <= r.delta_u, r
