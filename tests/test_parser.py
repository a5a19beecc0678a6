import math

import pytest
from hypothesis import given, settings, strategies as st

from stlverify.core.errors import ParseError, StlVerifyError
from stlverify.logic.formula import StateSpace, Always, And, Eventually, Not, Or, Until
from stlverify.logic.parser import parse
from stlverify.logic.predicates import Affine, Ball, Band, SquaredBall

from .formula_strategies import SPACE, formulas

PAPER = StateSpace.from_dims({"p1": 2, "th1": 1, "p3": 2})


@settings(max_examples=300)
@given(formulas())
def test_printing_then_parsing_gives_the_same_tree(f):
    assert parse(str(f), SPACE) == f


@pytest.mark.parametrize("text, kind", [
    ("norm(p1 - [20,30]) < 10", Ball),
    ("norm(p1 - p3) < 30", Ball),
    ("norm(p1 - [20,30])^2 < 100", SquaredBall),
    ("abs(th1 - 45deg) < 5deg", Band),
    ("2*p1[0] + 3 >= th1", Affine),
    ("10 > norm(p1)", Ball),
])
def test_comparisons_become_the_documented_predicates(text, kind):
    assert isinstance(parse(text, PAPER), kind)


def test_the_issue_example_parses_with_degrees_converted():
    f = parse("F[0,50](norm(p1 - [20,30]) < 10 & abs(th1 - 45deg) < 5deg)", PAPER)
    assert isinstance(f, Eventually) and f.bounds.a == 0 and f.bounds.b == 50
    band = f.child.args[1]
    assert band.radius == pytest.approx(5 * math.pi / 180)
    assert band.expr.offset == (-math.pi / 4,)


def test_greater_than_a_norm_is_the_negated_ball():
    f = parse("norm(p1 - p3) > 1", PAPER)
    assert isinstance(f, Not) and isinstance(f.child, Ball)
    assert f.child.kind == "distance"


def test_precedence_not_binds_tightest_then_until_and_or():
    sp = StateSpace.from_dims({"x": 1, "y": 1})
    f = parse("!x >= 0 & y >= 0 | x >= 1 U[0,1] y >= 1", sp)
    assert isinstance(f, Or)
    assert isinstance(f.args[0], And) and isinstance(f.args[0].args[0], Not)
    assert isinstance(f.args[1], Until)


def test_word_operators_and_comments():
    sp = StateSpace.from_dims({"x": 1})
    a = parse("always[0,2] (x >= 0 and not x >= 3)  # stay in [0, 3)\n", sp)
    b = parse("G[0,2](x >= 0 & !(x >= 3))", sp)
    assert a == b and isinstance(a, Always)


def test_affine_terms_are_merged_and_printed_canonically():
    sp = StateSpace.from_dims({"x": 1, "y": 1})
    f = parse("x + x - 3 < y / 2", sp)
    assert str(f) == "0.5*y - 2*x + 3 >= 0"  # h = R - L, terms in order of appearance


@pytest.mark.parametrize("text, message", [
    ("F[0,50](norm(p1 - [20,30]) < 10", "line 1, column 32: expected ')' closing the parenthesis, found end of text\n"
     "    F[0,50](norm(p1 - [20,30]) < 10\n                                   ^"),
    ("F[5,2] th1 > 0", "line 1, column 2: interval [5,2] has b < a; write [2,5] or fix the bounds\n"
     "    F[5,2] th1 > 0\n     ^"),
    ("G[0,1] p2[0] > 0", "line 1, column 8: unknown name 'p2'; the state has p1, th1, p3\n"
     "    G[0,1] p2[0] > 0\n           ^"),
    ("p1 > 0", "line 1, column 4: dimension mismatch: 2 and 1 components on either side of '>'; compare one "
     "coordinate such as p[0], or norm(...)\n    p1 > 0\n       ^"),
    ("p1[2] > 0", "line 1, column 4: index 2 out of range: p1 has 2 coordinate(s), 0 to 1\n    p1[2] > 0\n       ^"),
    ("norm(p1) * th1 > 0", "line 1, column 10: norm(...) may only stand alone against a constant (a ball); inside an "
     "expression write the sum of squares, e.g. sqrt((x - 1)^2 + (y - 2)^2)\n    norm(p1) * th1 > 0\n             ^"),
    ("p1 * th1 > 0", "line 1, column 4: a 2-vector inside an expression: expressions are scalar; index the component, "
     "e.g. p[0], or compare norm(...) of the vector\n    p1 * th1 > 0\n       ^"),
    ("th1 >= 0 &\n  F[0,1] (th1 >= 1", "line 2, column 19: expected ')' closing the parenthesis, found end of text\n"
     "      F[0,1] (th1 >= 1\n                      ^"),
    ("", "line 1, column 1: empty formula: write a formula such as F[0,10](x >= 1)\n    \n    ^"),
    ("th1 $ 2", "line 1, column 5: unexpected character '$'\n    th1 $ 2\n        ^"),
    ("norm(p1) < -1", "line 1, column 10: the radius -1 must be positive: no state satisfies a comparison against it\n"
     "    norm(p1) < -1\n             ^"),
])
def test_parse_errors_carry_line_column_and_caret(text, message):
    with pytest.raises(ParseError) as e:
        parse(text, PAPER)
    assert str(e.value) == message


def test_parse_error_names_where_the_text_came_from():
    with pytest.raises(ParseError) as e:
        parse("F[0,1]", PAPER, where="spec.toml: task.formula")
    assert str(e.value).startswith("spec.toml: task.formula: line 1, column 7: expected a number, a state component")


@settings(max_examples=500)
@given(st.text(alphabet=st.sampled_from(list("pth13[](),.&|!<>=+-*/^ FGU0123456789eainfnormabsdeg_\n#")), max_size=60))
def test_arbitrary_text_raises_only_parse_errors(text):
    try:
        parse(text, PAPER)
    except StlVerifyError:
        pass


@given(st.text(max_size=40))
def test_arbitrary_unicode_raises_only_parse_errors(text):
    try:
        parse(text, PAPER)
    except StlVerifyError:
        pass


def test_deep_nesting_is_a_parse_error_not_a_crash():
    with pytest.raises(ParseError, match="nested too deeply"):
        parse("!" * 5000 + "th1 >= 0", PAPER)


def test_numbers_beyond_double_range_are_parse_errors():
    with pytest.raises(ParseError, match="the number 1e400 is too large for a double"):
        parse("th1 >= 1e400", PAPER)


@pytest.mark.parametrize("text, h", [
    ("x > 0", 0.0), ("!(x > 0) & x < 3", 0.0), ("F[0,4] x > 0", 4.0), ("G[2,3] F[1,5] x > 0", 8.0),
    ("F[0,1] x > 0 | G[0,7] x < 3", 7.0), ("x > 0 U[1,2] G[0,3] x > 1", 5.0), ("G[0,2] x > 0 U[0,1] x > 1", 3.0),
])
def test_horizon_is_how_far_the_robustness_looks_ahead(text, h):
    from stlverify.logic.formula import StateSpace, horizon

    assert horizon(parse(text, StateSpace.from_dims({"x": 1}))) == h
