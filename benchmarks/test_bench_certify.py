"""Speed of one certification on the paper's 9-state system, per tier.

    pytest benchmarks/test_bench_certify.py --benchmark-enable --benchmark-only

Each benchmark certifies at the state of the paper-phase-1 trajectory at t = 20 s.
"""

import pytest

from stlverify.certificate.threshold import BoxSearch, certify

from .paper_phase1 import scenario

STATE = 25  # t = 20 s


@pytest.mark.benchmark(group="certify-9-state")
@pytest.mark.parametrize("aniso", [False, True], ids=["iso", "aniso"])
def test_certify_default_tier(benchmark, aniso):
    spec, law, times, states = scenario()
    cert = benchmark(certify, law, states[STATE], float(times[STATE]), delta_u=50.0, aniso=aniso)
    assert cert.delta > 0


@pytest.mark.benchmark(group="certify-9-state")
def test_certify_bisection_tier(benchmark):
    spec, law, times, states = scenario()
    cert = benchmark(certify, law, states[STATE], float(times[STATE]), delta_u=50.0, search=BoxSearch(splits=8))
    assert cert.delta > 0
