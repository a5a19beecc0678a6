import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from scipy.optimize import minimize

from stlverify.convex import rho_opt, superlevel_bounds
from stlverify.formula import StateSpace
from stlverify.parser import parse
from stlverify.semantics import SoftMin

SP = StateSpace.from_dims({"p": 2, "a": 1})


def test_rho_opt_of_one_ball_is_its_radius_at_its_centre():
    o = rho_opt(SoftMin(parse("norm(p - [3, -1])^2 < 4 & abs(a - 2) < 1", SP), 5.0))
    # both maxima are attained together: h = (4, 1), rho = -(1/5) ln(e^-20 + e^-5)
    assert o.value == pytest.approx(-math.log(math.exp(-20) + math.exp(-5)) / 5, abs=1e-6)
    np.testing.assert_allclose(o.argmax, [3, -1, 2], atol=1e-5)


def test_rho_opt_of_two_competing_half_planes_has_a_closed_form():
    sp = StateSpace.from_dims({"x": 1})
    # h1 = x, h2 = 2 - x: the soft-min peaks at x = 1 with rho = 1 - ln(2)/eta
    for eta in (0.5, 1.0, 7.0):
        o = rho_opt(SoftMin(parse("x >= 0 & 2 - x >= 0", sp), eta))
        assert o.value == pytest.approx(1 - math.log(2) / eta, abs=1e-7)


@settings(max_examples=15)
@given(st.lists(st.tuples(st.floats(-5, 5), st.floats(-5, 5), st.floats(1, 6)), min_size=1, max_size=4),
       st.floats(0.3, 3))
def test_rho_opt_agrees_with_a_local_optimiser(balls, eta):
    text = " & ".join(f"norm(p - [{x!r}, {y!r}])^2 < {r!r}" for x, y, r in balls) + " & abs(a) < 1"
    rho = SoftMin(parse(text, SP), eta)
    o = rho_opt(rho)
    res = minimize(lambda z: -float(rho.value(z)), x0=np.zeros(3), jac=lambda z: -rho.gradient(z), method="BFGS")
    assert o.value >= -res.fun - 1e-6  # the convex program finds the global optimum
    assert o.value <= -res.fun + 1e-5


def test_superlevel_set_of_a_ball_is_its_bounding_box():
    lo, hi = superlevel_bounds(SoftMin(parse("norm(p - [1, 2])^2 < 9 & abs(a) < 1", SP), 100.0))
    np.testing.assert_allclose(lo, [-2, -1, -1], atol=2e-2)
    np.testing.assert_allclose(hi, [4, 5, 1], atol=2e-2)


def test_superlevel_set_unbounded_in_an_unconstrained_direction():
    lo, hi = superlevel_bounds(SoftMin(parse("norm(p - [1, 2]) < 3", SP), 1.0))
    assert math.isinf(lo[2]) and math.isinf(hi[2])
    assert math.isfinite(lo[0]) and math.isfinite(hi[1])


def test_unbounded_rho_is_reported_as_infinite_rho_opt():
    o = rho_opt(SoftMin(parse("a >= 0", SP), 1.0))
    assert o.value == math.inf
