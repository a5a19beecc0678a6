import numpy as np
from hypothesis import assume, given, settings, strategies as st

from stlverify.logic.formula import StateSpace
from stlverify.core.intervals import Interval
from stlverify.logic.parser import parse
from stlverify.logic.predicates import Ball, Band, SquaredBall

from .formula_strategies import predicates

point = st.lists(st.floats(-6, 6), min_size=4, max_size=4).map(np.array)


def _kink_distance(p, x):
    if isinstance(p, (Ball, Band)):
        return float(np.linalg.norm(p.expr(x)))
    return np.inf


def _fd(fun, x, h=1e-6):
    out = []
    for j in range(x.size):
        e = np.zeros_like(x)
        e[j] = h
        out.append((fun(x + e) - fun(x - e)) / (2 * h))
    return np.stack(out, axis=-1)


@settings(max_examples=300)
@given(predicates(), point)
def test_gradient_and_hessian_match_central_differences(p, x):
    assume(_kink_distance(p, x) > 1e-2)
    np.testing.assert_allclose(p.gradient(x), _fd(lambda z: float(p.value(z)), x), rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(p.hessian(x), _fd(lambda z: p.gradient(z), x), rtol=1e-5, atol=1e-5)


@st.composite
def boxes(draw):
    c = np.array(draw(st.lists(st.floats(-6, 6), min_size=4, max_size=4)))
    r = np.array(draw(st.lists(st.sampled_from([0.0, 1e-12, 1e-6, 0.01, 0.3, 2.0]), min_size=4, max_size=4)))
    return Interval.around(c, r)


@settings(max_examples=300)
@given(predicates(), boxes(), st.data())
def test_enclosures_contain_value_gradient_and_hessian_at_points_of_the_box(p, box, data):
    enc = p.enclose(box)
    pts = [box.lo, box.hi, box.mid]
    for _ in range(5):
        t = np.array(data.draw(st.lists(st.floats(0, 1), min_size=4, max_size=4)))
        pts.append(np.clip(box.lo + t * (box.hi - box.lo), box.lo, box.hi))
    m = p.expr.matrix
    for x in pts:
        # The reference values are computed in floating point themselves, so they carry
        # their own rounding error: about u * (|M|^T |M| / ||y||) for the ball's Hessian
        # (exactly 0 for a 1-d ball, computed as 5e-17).  Containment is checked up to that
        # error; the value enclosure is checked against mpmath in the next test.
        assert enc.value.contains(p.value(x)).all()
        dist = _kink_distance(p, x)
        if dist > 0:
            tol = 1e-13 * (1 + float(np.abs(m).sum() ** 2) / min(dist, 1e300))
            g, h = p.gradient(x), p.hessian(x)
            assert ((enc.gradient.lo - tol <= g) & (g <= enc.gradient.hi + tol)).all()
            assert ((enc.hessian.lo - tol <= h) & (h <= enc.hessian.hi + tol)).all()


@settings(max_examples=200)
@given(predicates(), boxes())
def test_value_enclosure_contains_the_mpmath_value_at_the_box_centre(p, box):
    import mpmath

    mpmath.mp.prec = 200
    x = [mpmath.mpf(float(v)) for v in np.clip(box.mid, box.lo, box.hi)]
    m, c = p.expr.matrix, p.expr.shift
    y = [mpmath.fsum(mpmath.mpf(float(m[k, j])) * x[j] for j in range(len(x))) + mpmath.mpf(float(c[k]))
         for k in range(len(c))]
    nrm2 = mpmath.fsum(v * v for v in y)
    if isinstance(p, Ball):
        exact = mpmath.mpf(p.radius) - mpmath.sqrt(nrm2)
    elif isinstance(p, SquaredBall):
        exact = mpmath.mpf(p.radius_sq) - nrm2
    elif isinstance(p, Band):
        exact = mpmath.mpf(p.radius) - abs(y[0])
    else:
        exact = y[0]
    enc = p.enclose(box).value
    assert mpmath.mpf(float(enc.lo)) <= exact <= mpmath.mpf(float(enc.hi))


def test_band_enclosure_is_unbounded_only_where_the_box_meets_the_kink():
    sp = StateSpace.from_dims({"x": 1})
    band = parse("abs(x - 1) < 2", sp)
    away = band.enclose(Interval(np.array([2.0]), np.array([3.0])))
    assert np.all(np.isfinite(away.hessian.lo)) and np.all(np.abs(away.hessian.mag) < 1e-300)
    assert float(away.gradient.lo[0]) <= -1.0 <= float(away.gradient.hi[0]) < -1.0 + 1e-14
    meets = band.enclose(Interval(np.array([0.5]), np.array([1.5])))
    assert meets.hessian.hi[0, 0] == np.inf


@settings(max_examples=200)
@given(predicates(), point)
def test_smooth_equivalent_has_the_same_satisfaction_set(p, x):
    from stlverify.logic.semantics import SoftMin

    eq = p.smooth_equivalent()
    h = float(p.value(x))
    assume(abs(h) > 1e-6)
    exact_eq = float(SoftMin(eq, 1.0).exact(x))
    assert (h >= 0) == (exact_eq >= 0)


def test_kinds_flag_where_they_are_not_c1():
    sp = StateSpace.from_dims({"p": 2, "q": 2, "a": 1})
    assert parse("norm(p - [1, 2]) < 3", sp).nonsmooth == "at p - [1, 2] = 0, the centre, where the norm has no gradient"
    assert parse("norm(p - q) < 3", sp).kind == "distance"
    assert parse("abs(a) < 1", sp).nonsmooth == "at a = 0, the middle of the band, where abs has no derivative"
    assert parse("norm(p)^2 < 1", sp).nonsmooth is None
    assert parse("a >= 1", sp).nonsmooth is None
    assert isinstance(parse("norm(p - [1, 2]) < 3", sp).smooth_equivalent(), SquaredBall)
