import numpy as np
import pytest
from hypothesis import given, strategies as st

from stlverify.core.errors import SpecError
from stlverify.sim.noise import PiecewiseConstant, Sinusoids, WorstCase, ZeroNoise, noise_from_spec
from stlverify.control.spec import NoiseSpec


@given(st.integers(1, 4), st.floats(0.0, 5.0), st.floats(0.05, 3.0), st.integers(0, 10), st.floats(0, 30))
def test_seeded_piecewise_constant_respects_its_bound_and_jumps_only_at_knots(n, bound, hold, seed, t):
    w = PiecewiseConstant.seeded(n, bound, hold=hold, horizon=20.0, seed=seed)
    v = w(t, np.zeros(n))
    assert v.shape == (n,) and np.all(np.abs(v) <= bound)
    k = np.searchsorted(w.times, t, side="right") - 1
    np.testing.assert_array_equal(v, w.values[k])
    bps = w.breakpoints(0.0, 20.0)
    assert np.all((bps > 0) & (bps < 20)) and np.allclose(np.diff(bps), hold)


def test_piecewise_constant_is_reproducible_from_its_seed():
    a = PiecewiseConstant.seeded(3, 0.5, hold=1.0, horizon=10, seed=4)
    b = PiecewiseConstant.seeded(3, 0.5, hold=1.0, horizon=10, seed=4)
    np.testing.assert_array_equal(a.values, b.values)


def test_explicit_knots_are_checked():
    with pytest.raises(SpecError, match="a knot value exceeds the bound W = 0.1"):
        PiecewiseConstant(np.array([0.0, 1.0]), np.array([[0.05], [0.2]]), 0.1)
    with pytest.raises(SpecError, match="knot times must be strictly increasing"):
        PiecewiseConstant(np.array([1.0, 1.0]), np.array([[0.0], [0.0]]), 0.1)


@given(st.integers(1, 3), st.floats(0.0, 4.0), st.lists(st.floats(0.1, 10.0), min_size=1, max_size=4),
       st.integers(0, 5), st.floats(-100, 100))
def test_sinusoids_never_exceed_the_bound(n, bound, freqs, seed, t):
    w = Sinusoids.seeded(n, bound, freqs, seed=seed)
    assert np.all(np.abs(w(t, np.zeros(n))) <= bound)


def test_worst_case_pushes_against_the_gradient_with_full_bound():
    w = WorstCase(lambda x: np.array([2.0, -0.5, 0.0]), 3, 0.3)
    np.testing.assert_array_equal(w(0.0, np.zeros(3)), [-0.3, 0.3, -0.0])
    # it maximises -grad . w over the inf-ball of radius W: -grad . w = W ||grad||_1
    g = np.array([2.0, -0.5, 0.0])
    assert -g @ w(0.0, np.zeros(3)) == pytest.approx(0.3 * np.abs(g).sum())


def test_noise_from_spec_builds_each_kind():
    assert isinstance(noise_from_spec(NoiseSpec(), 2, horizon=5), ZeroNoise)
    pc = noise_from_spec(NoiseSpec("piecewise_constant", 0.2, 3, 0.5), 2, horizon=5)
    assert isinstance(pc, PiecewiseConstant) and pc.values.shape == (10, 2)
    sn = noise_from_spec(NoiseSpec("sinusoids", 0.2, 1, 1.0, (1.0, 3.0)), 2, horizon=5)
    assert isinstance(sn, Sinusoids)
    with pytest.raises(SpecError, match="worst-case noise needs the gradient"):
        noise_from_spec(NoiseSpec("worst_case", 0.2), 2, horizon=5)
