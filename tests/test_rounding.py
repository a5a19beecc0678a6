"""The compiled interval primitives (``core/_rounding.py``) enclose the exact results.

The exact results come from python-flint's arb balls at 200 bits: a primitive's interval
must contain the whole ball of the function over the ball of its arguments' end points and
of points inside (the function's range on the interval is then checked at those points,
and at its crests and poles where the primitive must find them by reasoning, not by
sampling).
"""

import math

import flint
import numpy as np
import pytest
from hypothesis import given, strategies as st

from stlverify.core import _rounding as r
from stlverify.testing.oracles import verdict

finite = st.floats(-50, 50, allow_nan=False, allow_infinity=False)


def interval(lo_hi):
    a, b = lo_hi
    return (a, b) if a <= b else (b, a)


def _contains(lo: float, hi: float, exact, *args) -> bool:
    """Whether the exact value ``exact(*arbs)`` lies in ``[lo, hi]``, decided at the oracle's
    precision and refined where its ball straddles an exact bound (cos of a subnormal is
    1 - 1e-568, next to the bound 1)."""
    def ball_at(bits):
        with flint.ctx.workprec(bits):
            return exact(*(flint.arb(float(a)) for a in args))

    return verdict(lo, hi, ball_at) != "out"


def _points(lo: float, hi: float):
    return [lo, hi, 0.5 * (lo + hi), lo + 0.25 * (hi - lo), lo + 0.75 * (hi - lo)]


UNARY = [
    ("exp", r._exp, lambda a: a.exp(), lambda lo, hi: hi < 700),
    ("sin", r._sin, lambda a: a.sin(), lambda lo, hi: True),
    ("cos", r._cos, lambda a: a.cos(), lambda lo, hi: True),
    ("tanh", r._tanh, lambda a: a.tanh(), lambda lo, hi: True),
    ("atan", r._atan, lambda a: a.atan(), lambda lo, hi: True),
    ("abs", r._abs, lambda a: abs(a), lambda lo, hi: True),
    ("sqr", r._sqr, lambda a: a * a, lambda lo, hi: True),
    ("sqrt", r._sqrt, lambda a: a.sqrt(), lambda lo, hi: lo >= 0),
    ("log", r._log, lambda a: a.log(), lambda lo, hi: lo > 0),
    ("tan", r._tan, lambda a: a.tan(), lambda lo, hi: not r._tan_pole(lo, hi)),
]


@pytest.mark.parametrize("name, prim, exact, valid", UNARY, ids=[u[0] for u in UNARY])
@given(bounds=st.tuples(finite, finite))
def test_each_unary_primitive_contains_the_exact_values(name, prim, exact, valid, bounds):
    lo, hi = interval(bounds)
    if not valid(lo, hi):
        return
    got_lo, got_hi = prim(lo, hi)
    assert got_lo <= got_hi
    for x in _points(lo, hi):
        assert _contains(got_lo, got_hi, exact, x), (name, lo, hi, x, got_lo, got_hi)


@pytest.mark.parametrize("op, prim", [("+", r._add), ("-", r._sub), ("*", r._mul), ("/", r._div)])
@given(a=st.tuples(finite, finite), b=st.tuples(finite, finite))
def test_each_binary_primitive_contains_the_exact_values(op, prim, a, b):
    (alo, ahi), (blo, bhi) = interval(a), interval(b)
    if op == "/" and blo <= 0.0 <= bhi:
        return  # generated code refuses such a divisor before it divides (tests/test_codegen.py)
    lo, hi = prim(alo, ahi, blo, bhi)
    exact = {"+": lambda u, v: u + v, "-": lambda u, v: u - v, "*": lambda u, v: u * v, "/": lambda u, v: u / v}[op]
    for x in _points(alo, ahi):
        for y in _points(blo, bhi):
            assert _contains(lo, hi, exact, x, y), (op, a, b, x, y, lo, hi)


@given(bounds=st.tuples(finite, finite), n=st.integers(0, 9))
def test_integer_powers_contain_the_exact_values_and_are_non_negative_when_even(bounds, n):
    lo, hi = interval(bounds)
    got_lo, got_hi = r._ipow(lo, hi, n)
    for x in _points(lo, hi) + ([0.0] if lo <= 0 <= hi else []):
        assert _contains(got_lo, got_hi, lambda u: u ** n, x), (lo, hi, n, x)
    if n % 2 == 0:
        assert got_lo >= 0.0


@given(base=st.tuples(st.floats(0.0, 20.0), st.floats(0.0, 20.0)), expo=st.tuples(st.floats(0.05, 3.0), st.floats(0.05, 3.0)))
def test_real_powers_contain_the_exact_values_at_the_corners_and_inside(base, expo):
    (alo, ahi), (clo, chi) = interval(base), interval(expo)
    lo, hi = r._rpow(alo, ahi, clo, chi)
    for x in _points(alo, ahi):
        for c in _points(clo, chi):
            assert _contains(lo, hi, lambda u, w: u ** w if u > 0 else flint.arb(0), x, c), (base, expo, x, c)


def test_sine_and_cosine_reach_their_crests_inside_a_box_whatever_the_samples():
    # a box whose ends both round well below 1 still holds the crest pi/2 of sin: the
    # primitive must find it from pi's enclosure, not from the end points
    assert r._sin(1.5, 1.6)[1] == 1.0
    assert r._sin(-1.6, -1.5)[0] == -1.0
    assert r._cos(-0.1, 0.1)[1] == 1.0
    assert r._cos(3.1, 3.2)[0] == -1.0
    for k in range(-40, 41):  # far crests, where k 2 pi in floats drifts from the true one
        crest = math.pi / 2 + 2 * math.pi * k
        assert r._sin(crest - 1e-9 * max(1, abs(crest)), crest + 1e-9 * max(1, abs(crest)))[1] == 1.0
    # and a box without a crest is not widened to it
    assert r._sin(0.1, 0.2)[1] < 0.2


def test_tan_pole_is_found_on_every_branch_and_only_there():
    for k in range(-20, 21):
        pole = math.pi / 2 + k * math.pi
        assert r._tan_pole(pole - 1e-7, pole + 1e-7)
        assert not r._tan_pole(pole + 1e-3, pole + math.pi - 1e-3)
    assert r._tan_pole(-math.inf, 0.0)


def test_outward_steps_match_numpys_nextafter_on_every_class_of_float():
    xs = np.array([0.0, -0.0, 5e-324, -5e-324, 2.2250738585072014e-308, 1.0, -1.0, 1.7976931348623157e308,
                   -1.7976931348623157e308, math.inf, -math.inf, 0.1, -3.5e-200])
    for x in xs:
        assert r._dn(float(x)) == np.nextafter(x, -np.inf) or (math.isnan(r._dn(float(x))) and math.isnan(x))
        assert r._up(float(x)) == np.nextafter(x, np.inf)
    assert math.isnan(r._dn(math.nan)) and math.isnan(r._up(math.nan))


def test_delta_and_sign_bound_the_derivatives_of_abs():
    assert r._sign(0.5, 2.0) == (1.0, 1.0) and r._sign(-2.0, -0.1) == (-1.0, -1.0)
    # at 0 itself, both one-sided derivatives: d2/dy2 |1 - cos y| at 0 is sign * u'' = 1
    assert r._sign(-1.0, 1.0) == (-1.0, 1.0) and r._sign(0.0, 0.0) == (-1.0, 1.0)
    assert r._delta(0.1, 1.0) == (0.0, 0.0)
    assert r._delta(-1.0, 1.0) == (-math.inf, math.inf)
