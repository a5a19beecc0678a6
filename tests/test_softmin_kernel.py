"""The compiled soft-min (:mod:`stlverify.logic._softmin`) against numpy's and the closed forms.

The two are not equal to the bit (numpy's ``exp`` and ``log`` use the CPU's vector unit, its
products BLAS; the module docstring says why), so they are held to each other within
``_ULPS`` ulps of the magnitudes that enter each result: ``S``, the largest ``|h_i|`` plus
the largest sum ``|M||x| + |c|`` (squared for a squared ball) of a leaf, for ``rho``; and,
for ``grad rho``, ``(1 + eta S)`` times ``sum_i |grad h_i|`` (a weight's relative error is
``eta`` times the error of ``h_i - min h``).
"""

import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from stlverify.logic.formula import AffineExpr, And, StateSpace, Term
from stlverify.logic.predicates import Affine, Ball, Band, SquaredBall
from stlverify.logic.semantics import SoftMin

_ULPS = 4  # 2,000 draws measured at most 0.91 ulps of S for rho, 0.002 for the gradient
_EPS = float(np.finfo(float).eps)
SPACE = StateSpace.from_dims({"p": 2, "q": 2, "r": 1})
P, Q, R = SPACE.components
N = SPACE.dim

finite = st.floats(-50, 50, allow_nan=False, allow_infinity=False)
coef = st.sampled_from([1.0, -1.0, 0.5, 2.0, -3.25, 1e-3])


@st.composite
def vector_expr(draw):
    """A 2-vector expression: ``a p``, ``a q`` or ``a p + b q``, plus an offset."""
    terms = draw(st.sampled_from([(P,), (Q,), (P, Q)]))
    return AffineExpr(tuple(Term(draw(coef), c) for c in terms), tuple(draw(finite) for _ in range(2)), N)


@st.composite
def scalar_expr(draw):
    picks = draw(st.lists(st.sampled_from([(P, 0), (P, 1), (Q, 0), (Q, 1), (R, None)]), min_size=1, max_size=3,
                          unique=True))
    return AffineExpr(tuple(Term(draw(coef), c, i) for c, i in picks), (draw(finite),), N)


leaf = st.one_of(
    st.builds(Affine, scalar_expr()),
    st.builds(Band, scalar_expr(), st.floats(0.1, 10)),
    st.builds(Ball, vector_expr(), st.floats(0.1, 10)),
    st.builds(SquaredBall, vector_expr(), st.floats(0.1, 100)))


def _soft_min(leaves, eta):
    return SoftMin(leaves[0] if len(leaves) == 1 else And(tuple(leaves)), eta, compiled=True)


def _scales(rho, x):
    """``S`` per point, and ``sum_i |grad h_i|`` per point and component."""
    s = np.zeros(x.shape[0])
    gsum = np.zeros(x.shape)
    for p in rho.leaves:
        m = p.expr.matrix
        mag = np.abs(x) @ np.abs(m).T + np.abs(p.expr.shift)
        size = np.sum(mag * mag, axis=1) if isinstance(p, SquaredBall) else np.max(mag, axis=1) * m.shape[0]
        s = np.maximum(s, np.abs(p.value(x)) + size + getattr(p, "radius", getattr(p, "radius_sq", 0.0)))
        gsum += np.abs(p.gradient(x))
    return 1.0 + s, gsum


@settings(max_examples=150, deadline=None)
@given(leaves=st.lists(leaf, min_size=1, max_size=5), eta=st.sampled_from([0.5, 1.0, 2.0, 10.0]),
       points=st.lists(st.lists(finite, min_size=N, max_size=N), min_size=1, max_size=8))
def test_the_compiled_soft_min_agrees_with_numpy(leaves, eta, points):
    rho = _soft_min(leaves, eta)
    x = np.array(points)
    value, grad = rho.value_and_gradient(x)
    assert isinstance(rho._packed, tuple)  # the compiled path ran
    ref_value, ref_grad = rho.value_and_gradient_reference(x)
    s, gsum = _scales(rho, x)
    assert np.all(np.abs(value - ref_value) <= _ULPS * _EPS * s), (value, ref_value)
    assert np.all(np.abs(grad - ref_grad) <= _ULPS * _EPS * (1.0 + eta * s)[:, None] * (gsum + 1e-300)), (grad, ref_grad)
    np.testing.assert_array_equal(rho.value(x), value)
    np.testing.assert_array_equal(rho.gradient(x), grad)
    # one point, shape (n,): a 0-d value and an (n,) gradient, as numpy's
    v0, g0 = rho.value_and_gradient(x[0])
    assert np.shape(v0) == () and g0.shape == (N,)
    assert float(v0) == float(value[0]) and np.array_equal(g0, grad[0])


def test_closed_forms():
    x = np.array([[1.0, 2.0, 0.0, 0.0, 0.5]])
    # one leaf: rho is h itself (exp(0) = 1, log 1 = 0, exactly)
    aff = Affine(AffineExpr((Term(2.0, P, 0), Term(-1.0, R)), (0.25,), N))
    one = SoftMin(aff, 3.0, compiled=True)
    assert float(one.value(x)[0]) == 2.0 * 1.0 - 0.5 + 0.25
    np.testing.assert_array_equal(one.gradient(x)[0], [2.0, 0.0, 0.0, 0.0, -1.0])
    # two equal leaves: rho = h - ln 2 / eta, gradient the average
    ball = Ball(AffineExpr((Term(1.0, P),), (-1.0, -2.0), N), 3.0)  # centre (1, 2): h = 3 at x
    sq = SquaredBall(AffineExpr((Term(1.0, P),), (-1.0, 0.0), N), 7.0)  # h = 7 - 4 = 3
    two = SoftMin(And((ball, sq)), 2.0, compiled=True)
    assert math.isclose(float(two.value(x)[0]), 3.0 - math.log(2.0) / 2.0, rel_tol=0, abs_tol=4 * _EPS)
    g = two.gradient(x)[0]  # the ball's gradient at its centre is 0 (the kink), the squared ball's (0, -4)
    np.testing.assert_allclose(g, [0.0, -2.0, 0.0, 0.0, 0.0], rtol=0, atol=4 * _EPS)
    band = Band(AffineExpr((Term(1.0, Q, 1),), (0.0,), N), 1.0)  # |q1| < 1 at q1 = 0: sign(0) = 0
    np.testing.assert_array_equal(SoftMin(band, 1.0, compiled=True).gradient(x)[0], np.zeros(N))


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_special_values_follow_numpy(bad):
    leaves = (Ball(AffineExpr((Term(1.0, P),), (0.0, 0.0), N), 2.0),
              Band(AffineExpr((Term(1.0, R),), (0.0,), N), 1.0),
              Affine(AffineExpr((Term(1.0, Q, 0),), (1.0,), N)))
    rho = SoftMin(And(leaves), 1.0, compiled=True)
    # the last row: the ball's h is -inf (1e200 squared) while the others stay finite, so
    # min h = -inf without a NaN in the leaves: numpy gives NaN there too (-inf - -inf)
    x = np.array([[0.5, 0.5, 0.1, 0.2, 0.3], [bad, 0.5, 0.1, 0.2, 0.3], [0.5, 0.5, bad, 0.2, 0.3],
                  [1e200, 0.5, 0.1, 0.2, 0.3]])
    value, grad = rho.value_and_gradient(x)
    with np.errstate(invalid="ignore"):  # numpy's matmul warns on inf * 0
        ref_value, ref_grad = rho.value_and_gradient_reference(x)
    assert np.isnan(value[3]) and np.isnan(grad[3]).all()
    np.testing.assert_array_equal(np.isnan(value), np.isnan(ref_value))
    np.testing.assert_array_equal(np.isnan(grad), np.isnan(ref_grad))
    both = ~np.isnan(value)
    np.testing.assert_allclose(value[both], ref_value[both], rtol=1e-15)


def test_numpy_is_the_default_and_other_leaves_fall_back_to_it():
    ball = Ball(AffineExpr((Term(1.0, P),), (0.0, 0.0), N), 2.0)
    x = np.array([[0.5, 0.5, 0.0, 0.0, 0.0]])
    plain = SoftMin(ball, 1.0)
    assert not plain.compiled
    np.testing.assert_array_equal(plain.value(x), plain.value_reference(x))

    class Other(Ball):  # a leaf kind the compiled twin does not know
        __slots__ = ()

    other = SoftMin(Other(ball.expr, 2.0), 1.0, compiled=True)
    np.testing.assert_array_equal(other.value(x), other.value_reference(x))
    assert not other.compiled


def test_a_state_of_the_wrong_size_is_refused_as_numpy_refuses_it():
    ball = Ball(AffineExpr((Term(1.0, P),), (0.0, 0.0), N), 2.0)
    rho = SoftMin(ball, 1.0, compiled=True)
    for width in (N - 1, N + 1):
        with pytest.raises(ValueError):
            rho.value_reference(np.ones((1, width)))
        with pytest.raises(ValueError, match=f"states of {N} components"):
            rho.value(np.ones((1, width)))
