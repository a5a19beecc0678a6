"""The scan's compiled questions (:mod:`stlverify.sim._scankernel`) give numpy's answers to the bit."""

import dataclasses

import numpy as np
from hypothesis import HealthCheck, assume, given, settings, strategies as st

from stlverify.certificate.threshold import certify
from stlverify.core.errors import CertificationError
from stlverify.logic.semantics import SoftMin
from stlverify.sim import loop
from stlverify.sim.rules import _ThresholdCondition
from stlverify.testing.strategies import law_cases


def _compiled(law):
    return dataclasses.replace(law, rho=SoftMin(law.rho.psi, law.rho.eta, compiled=True))


def _first(mask):
    bad = np.flatnonzero(mask)
    return int(bad[0]) if bad.size else None


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(case=law_cases(max_dim=3), seed=st.integers(0, 2**16), spread=st.sampled_from([1e-3, 0.1, 1.0, 10.0]))
def test_first_outside_is_numpys(case, seed, spread):
    law = _compiled(case.law)
    assert law.rho.compiled_arrays() is not None
    rng = np.random.default_rng(seed)
    ts = case.t + np.sort(rng.uniform(0.0, 2.0, 65))
    xs = case.x + spread * rng.standard_normal((65, case.x.size))
    xs[rng.integers(0, 65)] = np.nan if seed % 3 == 0 else xs[0]
    with np.errstate(invalid="ignore"):
        want = _first(loop._funnel_margin(law, ts, xs) <= 0)
    assert loop._first_outside(law, ts, xs) == want
    # the law's rho in numpy takes the numpy route, with the same decision here
    assert loop._first_outside(case.law, ts, xs) == _first(loop._funnel_margin(case.law, ts, xs) <= 0)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(case=law_cases(max_dim=3), seed=st.integers(0, 2**16))
def test_first_unsafe_box_is_numpys(case, seed):
    try:
        cert = certify(case.law, case.x, case.t, delta_u=case.delta_u, noise_bound=case.noise_bound)
    except CertificationError:
        assume(False)
    cond = _ThresholdCondition(case.x.copy(), cert.delta_x, cert.speed)
    rng = np.random.default_rng(seed)
    span = float(cert.delta_t) * rng.uniform(0.5, 4.0)
    ts = np.sort(case.t + rng.uniform(0.0, span, 65))
    ts[0] = case.t
    ts[1] = ts[2] if seed % 2 else ts[1]  # a zero step
    xs = case.x + cert.delta_x * rng.uniform(-1.2, 1.2, (65, case.x.size)) * rng.uniform(0, 1, (65, 1))
    want = _first(~cond.safe(ts[:-1], xs[:-1], np.diff(ts)))
    assert cond.first_unsafe(ts, xs) == want
    # at the bound itself: a reach that equals delta_x is still safe, one ulp more is not
    j = 3
    h = ts[j + 1] - ts[j]
    xs[j] = cond.x0 + cond.delta_x - cond.speed * h
    assert cond.first_unsafe(ts, xs) == _first(~cond.safe(ts[:-1], xs[:-1], np.diff(ts)))
