"""Expressions at the edges of their readings: where cvxpy's atoms have a narrower domain than
the real function, where a float overflows, where sympy would simplify a domain check away,
where names collide with constants, and where numbers or exponents are extreme.  Each case
is one a review found mishandled; each test states the true answer it checks against."""

import math
import os
import stat

import mpmath
import numpy as np
import pytest

from stlverify import ParseError, StateSpace, parse
from stlverify.control import concavity
from stlverify.control.concavity import Proof, prove_concave
from stlverify.control.expression_plant import ExpressionPlant
from stlverify.core import _rounding as r
from stlverify.core.errors import DomainError
from stlverify.core.intervals import Interval
from stlverify.logic.parser import parse_expression
from stlverify.logic.semantics import leaves
from stlverify.symbolic import compiled
from stlverify.symbolic import tree as ex

XY = StateSpace.from_dims({"x": 1, "y": 1})


def _leaf(text: str):
    return leaves(parse(text, XY))[0]


@pytest.mark.parametrize("text", ["1 - x^3 > 0", "1 - 2/x > 0", "2 - x^(-1) > 0"])
def test_odd_and_negative_powers_are_dcp_only_where_cvxpy_reads_them_as_the_real_function(text):
    # cvxpy reads x^3 and 1/x for x > 0 only; on x < 0 the real 1 - x^3 and 1 - 2/x are
    # convex (second derivatives -6x and -4/x^3 are positive there), so no proof may hold
    positive = prove_concave(_leaf(text), np.array([0.5, -2.0]), np.array([2.0, 2.0]))
    assert positive.proof is Proof.DCP
    negative = prove_concave(_leaf(text), np.array([-2.0, -2.0]), np.array([-0.5, 2.0]))
    assert negative.proof is Proof.NONE and "x" in negative.detail


def test_an_even_power_needs_no_domain_for_its_dcp_form():
    assert prove_concave(_leaf("3 - x^6 > 0"), np.full(2, -np.inf), np.full(2, np.inf)).proof is Proof.DCP


def test_a_power_odd_on_a_domain_reaching_zero_is_read_on_its_closed_half_line():
    # x^3 is convex on x >= 0 (cvxpy's reading is the real function there, 0 included)
    assert prove_concave(_leaf("1 - x^3 > 0"), np.array([0.0, 0.0]), np.array([1.0, 1.0])).proof is Proof.DCP
    # 1/x is not defined at 0: a domain that reaches it has no DCP reading, and the Hessian's
    # enclosure refuses the division by name
    with pytest.raises(DomainError, match="divisor x may be 0"):
        prove_concave(_leaf("1 - 2/x > 0"), np.array([0.0, 0.0]), np.array([1.0, 1.0]))


def test_a_symmetric_hessian_search_with_equal_bounds_decides_without_comparing_boxes():
    # 1 - x^4 + x^2/10 - y^2 is not concave near x = 0 (h_xx = 0.2 - 12 x^2 > 0): the branch
    # and bound splits a symmetric box into halves with equal bounds, whose tie once made heapq
    # compare the boxes' arrays
    got = prove_concave(_leaf("1 - x^4 + x^2/10 - y^2 > 0"), np.array([-1.0, -1.0]), np.array([1.0, 1.0]))
    assert got.proof is Proof.NONE and "Gershgorin" in got.detail


def test_an_overflowing_exponential_encloses_by_the_largest_double_not_nan():
    lo, hi = r._exp(1000.0, 1001.0)
    assert lo == r._HUGE and hi == math.inf
    plant = ExpressionPlant.from_expressions({"y": 1}, inputs=1, f=["(atan(exp(710)) - 2)*y^2"], g=[["1"]])
    e = plant.enclose_f(Interval(np.array([1.0]), np.array([1.0])))
    mpmath.mp.dps = 40
    true = mpmath.atan(mpmath.exp(710)) - 2
    assert np.isfinite(e.lo[0]) and np.isfinite(e.hi[0])
    assert e.lo[0] <= true <= e.hi[0] and e.hi[0] - e.lo[0] < 1e-13


def test_a_product_with_an_undefined_operand_is_everything_not_nan():
    assert r._mul(math.nan, math.nan, 1.0, 2.0) == (-math.inf, math.inf)
    lo, hi = r._mul(0.0, 0.0, -math.inf, math.inf)  # 0 times any real is 0: outward by a subnormal
    assert lo <= 0.0 <= hi and hi - lo < 1e-300


@pytest.mark.parametrize("f", ["sqrt(x)^2", "exp(log(x))", "log(x)/log(x)"])
def test_a_domain_check_survives_the_simplification_that_would_remove_it(f):
    # sympy turns sqrt(x)^2 into x and exp(log(x)) into x: on x < 0 neither is defined
    plant = ExpressionPlant.from_expressions({"x": 1}, inputs=1, f=[f], g=[["1"]], domain={"x": [-2, -1]})
    with pytest.raises(DomainError, match="may be"):
        plant.enclose_f(Interval(np.array([-2.0]), np.array([-1.0])))
    plant = ExpressionPlant.from_expressions({"x": 1}, inputs=1, f=[f], g=[["1"]], domain={"x": [1, 2]})
    e = plant.enclose_f(Interval(np.array([1.5]), np.array([1.5])))
    assert e.lo[0] <= (1.0 if f.startswith("log(x)/") else 1.5) <= e.hi[0]


@pytest.mark.parametrize("name", ["pi"])
def test_a_component_or_parameter_named_like_a_constant_is_itself(name):
    space = StateSpace.from_dims({name: 1, "y": 1})
    tree = parse_expression(f"{name} + y", space)
    assert isinstance(tree.left, ex.Var) and tree.left.index == 0
    named = parse_expression("pi*y", XY, params={"pi": 3}).left
    assert isinstance(named, ex.Num) and named.name == "pi" and named.value == 3


def test_sqrt_and_powers_below_one_are_kinks_as_abs_is():
    assert "sqrt" in _leaf("1 - sqrt(x^2 + y^2) > 0").nonsmooth
    assert "power below 1" in _leaf("2 - x^(1/3) - y > 0").nonsmooth
    assert "abs" in _leaf("1 - abs(x) - y^2 > 0").nonsmooth
    assert _leaf("1 - x^2 - y^2 > 0").nonsmooth is None
    assert _leaf("1 - x^(3/2) - y > 0").nonsmooth is None  # C^1 at 0: its derivative is 0 there


@pytest.mark.parametrize("text", ["x/pi", "sin(x*pi/180) > 0.5", "y*x/7 > 1", "x/(-3) + y^2 < 1", "2*pi*x - y^3 > 0",
                                  "sin(x/(2*pi)) > 0"])
def test_printing_a_parsed_expression_and_parsing_it_again_gives_the_same_tree(text):
    if ">" in text or "<" in text:
        f = parse(text, XY)
        assert parse(str(f), XY) == f
        assert str(parse(str(f), XY)) == str(f)
    else:
        t = parse_expression(text, XY)
        assert parse_expression(str(t), XY) == t


def test_a_huge_integer_power_costs_its_bits_not_its_value():
    # binary powering: x^(10^12) in about 80 interval products; linear in n it would not end
    lo, hi = r._point_power(0.9999999, 10 ** 12)
    assert -1e-300 < lo <= 0.0 < hi < 1e-300  # 0.9999999^(1e12) = exp(-1e5) underflows: [-tiny, tiny]
    lo, hi = r._point_power(1.0000001, 1001)
    true = mpmath.mpf(1.0000001) ** 1001
    assert lo <= true <= hi and hi - lo < 1e-12


@pytest.mark.parametrize("text", ["10^400*x + y^2 > 0", "1e200*1e200*x^2 < 1", "x^2 + 2^2000 > 3"])
def test_a_number_beyond_a_double_is_a_located_error_not_an_overflow(text):
    with pytest.raises(ParseError, match="beyond the range of a double"):
        parse(text, XY)


@pytest.mark.parametrize("text", ["1e200*1e200*x > 0", "norm(p - [1, 2]) < 1e200*1e200"])
def test_an_affine_or_norm_predicate_beyond_a_double_is_a_located_error(text):
    with pytest.raises(ParseError, match="beyond the range of a double"):
        parse(text, StateSpace.from_dims({"x": 1, "p": 2}))


def test_the_gershgorin_rows_are_summed_rounded_up():
    # one large and many tiny off-diagonal entries: summed to nearest the tiny ones vanish
    row = np.array([[0.0] + [1.0] + [1e-17] * 8])
    assert concavity.sum_up(row, axis=1)[0] > 1.0


def test_the_fallback_cache_folder_is_private_and_a_foreign_one_is_not_used(tmp_path, monkeypatch):
    shared = tmp_path / "shared"
    shared.mkdir()
    monkeypatch.setattr(compiled.tempfile, "gettempdir", lambda: str(shared))
    compiled._private_temp.cache_clear()
    try:
        mine = compiled._private_temp()
        assert mine.parent == shared and not os.lstat(mine).st_mode & 0o077
        compiled._private_temp.cache_clear()
        os.chmod(mine, 0o777)  # as if someone else had made it writable for all
        other = compiled._private_temp()
        assert other != mine and stat.S_IMODE(os.lstat(other).st_mode) == 0o700
    finally:
        compiled._private_temp.cache_clear()


def test_a_huge_exponent_predicate_encloses_its_value():
    # 1 - x^(10^8) on x in [0.5, 0.6]: x^(10^8) underflows, so the value is 1 less a tiny amount
    e = _leaf("1 - x^100000000 > 0").enclose(Interval(np.array([0.5, 0.0]), np.array([0.6, 0.0])))
    assert 1.0 - 1e-15 < e.value.lo < 1.0 <= e.value.hi < 1.0 + 1e-15
    # the power itself: positive, so its upper end must be too, however far below a double
    lo, hi = r._ipow(0.5, 0.6, 10 ** 8)
    assert lo <= 0.0 < hi
    # and where it does not underflow its enclosure holds the exact ends, tightly:
    # x in [1 - 1e-7, 1 + 1e-7], n = 10^7 spans about [1/e, e]
    lo, hi = r._ipow(1.0 - 1e-7, 1.0 + 1e-7, 10 ** 7)
    with mpmath.workdps(50):
        true_lo = mpmath.mpf(1.0 - 1e-7) ** (10 ** 7)
        true_hi = mpmath.mpf(1.0 + 1e-7) ** (10 ** 7)
    assert lo <= true_lo and true_hi <= hi
    # each squaring's rounding is raised to the remaining power, so the relative width is
    # about n ulps (1e7 * 2.2e-16 = 2.2e-9): a few times that, not more
    assert (float(true_lo) - lo) / float(true_lo) < 4e-9 and (hi - float(true_hi)) / float(true_hi) < 4e-9
