"""Expressions: the grammar's exact trees, their text, and nothing evaluated as Python."""

import builtins
import subprocess
import sys
from fractions import Fraction
from pathlib import Path

import pytest
from hypothesis import assume, given

import sympy
from stlverify import ParseError, StateSpace, parse
from stlverify.logic.predicates import Affine, Ball, Band, ExprPredicate, SquaredBall
from stlverify.logic.parser import parse_expression
from stlverify.symbolic import tree as ex
from stlverify.testing.expression_strategies import expression_trees

XY = StateSpace.from_dims({"x": 1, "y": 1})
Y01 = StateSpace.from_dims({"y0": 1, "y1": 1})


def test_numbers_are_exact_and_fold_before_they_become_floats():
    assert parse_expression("0.1 + 0.2", XY) == ex.Num(Fraction(3, 10))
    assert parse_expression("1/3*3", XY) == ex.Num(Fraction(1))
    assert parse_expression("2^-2 + x", XY) == ex.add(ex.Num(Fraction(1, 4)), ex.Var(0, "x"))
    assert parse_expression("45deg", XY).constant


def test_a_parameter_keeps_its_name_and_is_never_folded():
    t = parse_expression("2*R + R/4", XY, params={"R": Fraction(1, 50)})
    assert str(t) == "2*R + R/4"  # as written: printed, it parses back to the same tree
    assert ex.parameters(t) == {"R": Fraction(1, 50)}
    assert ex.parameters(ex.substitute(t, {"R": Fraction(3)})) == {"R": Fraction(3)}


@pytest.mark.parametrize("text, kind", [
    ("x + 2*y < 3", Affine), ("norm(x - 1) < 2", Ball), ("norm(x)^2 < 4", SquaredBall), ("abs(y - 1) < 2", Band),
    ("(x - 2)^2 + (y - 1)^2 < 1", ExprPredicate), ("3 - exp(-x) - y > 0", ExprPredicate),
    ("x*y > 1", ExprPredicate), ("abs(x) + y < 1", ExprPredicate), ("abs(x) < y", ExprPredicate),
    ("sin(x) ** 2 < 0.5", ExprPredicate), ("x^3 > y", ExprPredicate),
])
def test_comparisons_keep_their_built_in_kinds_and_the_rest_are_expressions(text, kind):
    f = parse(text, XY)
    leaf = f.child if type(f).__name__ == "Not" else f
    assert isinstance(leaf, kind), (text, type(leaf).__name__)


@given(expression_trees(variables=2, max_leaves=10))
def test_every_predicate_the_parser_builds_prints_text_that_parses_back_to_it(tree):
    for rel in (">", "<"):
        try:
            pred = parse(f"{tree} {rel} (1/3)", Y01)  # an affine tree gives an Affine, the rest expressions
        except ParseError as e:  # y0 - y0: affine and constant, refused as a predicate
            assume("constants only" not in str(e))
            raise
        again = parse(str(pred), Y01)
        assert again == pred, (str(pred), str(again))


def test_the_predicate_is_left_minus_right_for_greater_and_the_reverse_for_less():
    p = parse("x^2 > y", XY)
    assert float(p.value([2.0, 1.0])) == 3.0
    q = parse("x^2 < y", XY)
    assert float(q.value([2.0, 1.0])) == -3.0 and q.negated() == p


@pytest.mark.parametrize("text, message", [
    ("x * foo > 1", "unknown name 'foo'"),
    ("sin x > 0", "unknown name 'sin'"),
    ("p * x > 1", "2-vector inside an expression"),
    ("x / 0 > 1", "division by zero"),
    ("x ^ > 1", "expected a number"),
])
def test_bad_expressions_are_located_errors(text, message):
    space = StateSpace.from_dims({"x": 1, "p": 2})
    with pytest.raises(ParseError) as info:
        parse(text, space)
    assert message in str(info.value) and "^" in str(info.value), str(info.value)


def test_sympy_expressions_become_the_same_trees_node_by_node():
    th, r = sympy.symbols("th R", real=True)
    got = ex.from_sympy(2 * r * sympy.sin(th) / 3 + sympy.Rational(1, 10), {"th": (0, "th")}, {"R": Fraction(1, 50)})
    assert ex.evaluate(got, [0.5], ex.mpmath_backend()) == pytest.approx(2 * 0.02 * 0.479425538604203 / 3 + 0.1)
    with pytest.raises(ValueError, match="neither a state coordinate"):
        ex.from_sympy(sympy.Symbol("z"), {"th": (0, "th")})
    with pytest.raises(ValueError, match="no counterpart"):
        ex.from_sympy(sympy.gamma(th), {"th": (0, "th")})


SPEC = '''
[[system.plant]]
model = "expression"
components = {{ x = 1 }}
inputs = 1
g = [["{g}"]]
domain = {{ x = [0.5, 4] }}

[task]
formula = "F[0,5] ((x - 2)^2 < 1)"

[controller]
gain = 1.0
delta_u = 1.0

[initial]
x = 1.0
'''


def test_loading_a_spec_hands_no_user_text_to_eval_exec_or_sympify(monkeypatch):
    # sympy and the import machinery call these for their own purposes; what must never
    # reach them is the spec's text
    user = "0.5*sin(x)^2"

    def guarded(original):
        def call(*args, **kwargs):
            if any(isinstance(a, str) and ("sin(x)" in a or user in a) for a in args):
                raise AssertionError(f"user text reached {original.__name__}: {args[0]!r}")
            return original(*args, **kwargs)
        return call

    from stlverify import assess, loads_spec

    spec_text = SPEC.format(g=f"1 + {user}")
    monkeypatch.setattr(builtins, "eval", guarded(builtins.eval))
    monkeypatch.setattr(builtins, "exec", guarded(builtins.exec))
    monkeypatch.setattr(sympy, "sympify", guarded(sympy.sympify))
    monkeypatch.setattr(sys.modules["sympy.core.sympify"], "sympify", guarded(sys.modules["sympy.core.sympify"].sympify))
    spec = loads_spec(spec_text)
    assess(spec)
    assert spec.plant.g([1.0])[0, 0] == pytest.approx(1 + 0.5 * 0.7080734182735712)


def test_a_spec_whose_expression_is_python_code_is_refused_without_running_it(tmp_path):
    marker = tmp_path / "ran"
    path = tmp_path / "evil.toml"
    path.write_text(SPEC.format(g=f"__import__('os').system('touch {marker}')").replace("'", "'"))
    out = subprocess.run([sys.executable, "-m", "stlverify", "spec", str(path)], capture_output=True, text=True)
    assert out.returncode == 2 and "Traceback" not in out.stderr, out.stderr
    assert "g[0][0]" in out.stderr and "unexpected character" in out.stderr
    assert not marker.exists()
    # the name alone, without quotes, is an unknown name, and nothing runs either
    path.write_text(SPEC.format(g="__import__"))
    out = subprocess.run([sys.executable, "-m", "stlverify", "spec", str(path)], capture_output=True, text=True)
    assert out.returncode == 2 and "unknown name '__import__'" in out.stderr and not marker.exists()


def test_a_division_by_an_expression_that_may_be_zero_on_the_domain_is_refused(tmp_path):
    path = tmp_path / "recip.toml"
    path.write_text(SPEC.format(g="1/(x - 1)"))
    out = subprocess.run([sys.executable, "-m", "stlverify", "spec", str(path)], capture_output=True, text=True)
    assert out.returncode == 2 and "Traceback" not in out.stderr, out.stderr
    assert "g[0][0] = 1/(x - 1)" in out.stderr and "the divisor -1 + x may be 0" in out.stderr, out.stderr
    assert "x in [0.5, 4]" in out.stderr, out.stderr
    assert "domain" in out.stderr  # the fix
    # the same model on a domain that keeps x - 1 away from 0 is accepted
    path.write_text(SPEC.format(g="1/(x - 1)").replace("[0.5, 4]", "[1.5, 4]").replace("x = 1.0", "x = 1.6"))
    out = subprocess.run([sys.executable, "-m", "stlverify", "spec", str(path)], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
