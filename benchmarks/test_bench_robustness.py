"""Exact robustness of a formula with F, G and conjunction on a 100,000-sample trace.

stlverify and rtamt's discrete-time offline monitor run in the same session (group
``robustness-100k``); compare their means in the table pytest-benchmark prints.  Run::

    pytest benchmarks/ --benchmark-only --benchmark-group-by=group
"""

import numpy as np
import pytest

from stlverify import Signal, StateSpace, parse, robustness
from stlverify.testing.rtamt_bridge import rtamt_robustness, same_robustness

SPACE = StateSpace.from_dims({"a": 1, "b": 1, "p": 2})
FORMULA = parse("G[0,20](a >= -3 & F[0,10] b >= 0.5) & F[5,50](norm(p - [1, 0]) < 2 & abs(a) < 2)", SPACE)
N = 100_000


@pytest.fixture(scope="module")
def trace():
    rng = np.random.default_rng(7)
    t = np.arange(N, dtype=float)
    x = np.column_stack([2 * np.sin(t / 300) + 0.3 * rng.standard_normal(N), np.cos(t / 50),
                         np.sin(t / 700) + 1, np.cos(t / 900)])
    return x


@pytest.fixture(scope="module")
def reference(trace):
    return rtamt_robustness(FORMULA, trace, SPACE)


def test_values_are_identical(trace, reference):
    ours = robustness(FORMULA, Signal(np.arange(N, dtype=float), trace))
    assert same_robustness(ours, reference) <= 1e-9  # equal infinities at the end count as equal


@pytest.mark.benchmark(group="robustness-100k")
def test_stlverify_exact_robustness(benchmark, trace, reference):
    sig = Signal(np.arange(N, dtype=float), trace)
    out = benchmark(robustness, FORMULA, sig)
    assert same_robustness(out, reference) <= 1e-9


@pytest.mark.benchmark(group="robustness-100k")
def test_rtamt_exact_robustness(benchmark, trace):
    benchmark.pedantic(rtamt_robustness, args=(FORMULA, trace, SPACE), rounds=3, iterations=1)
