"""Generated code: symbolic derivatives against finite differences, refusals, and the cache."""

import subprocess
import sys
import textwrap
from fractions import Fraction

import mpmath
import numpy as np
import pytest
from hypothesis import example, given, strategies as st

from stlverify import StateSpace, parse
from stlverify.core.errors import DomainError
from stlverify.core.intervals import Interval
from stlverify.logic.predicates import ExprPredicate
from stlverify.symbolic import tree as ex
from stlverify.testing.expression_strategies import expression_trees

XY = StateSpace.from_dims({"x": 1, "y": 1})


def _mp_h(pred, point):
    return ex.evaluate(pred.h, [mpmath.mpf(float(v)) for v in point], ex.mpmath_backend())


@given(h=expression_trees(variables=2, max_leaves=7),
       point=st.lists(st.floats(-2.0, 2.0), min_size=2, max_size=2))
@example(h=ex.call("abs", ex.BinOp("*", ex.Var(0, "y0"), ex.Var(1, "y1"))),
         point=[4.679621547165373e-50, 9.193911068365569e-116])  # 4.3e-165 from the kink (the dev profile's draw)
def test_symbolic_gradients_and_hessians_equal_finite_differences(h, point):
    pred = ExprPredicate(h, ex.number(0), True, 2)
    x = np.array(point)
    # mpmath's difference quotients at 50 digits step about 1e-50: next to a kink of abs they
    # straddle it and are no derivative (found: abs(y0*y1) at (4.7e-50, 9.2e-116), one entry 3.6e4
    # against 0), so the reference's precision follows the point's distance to the nearest kink
    with mpmath.workdps(50):
        gaps = [abs(ex.evaluate(n.arg, [mpmath.mpf(float(v)) for v in x], ex.mpmath_backend()))
                for n in pred.h.walk() if isinstance(n, ex.Call) and n.fn == "abs"]
        near = min((g for g in gaps if mpmath.isfinite(g) and g != 0), default=mpmath.mpf(1))
    digits = 50 + max(0, int(-mpmath.log10(near)) - 30) if near < mpmath.mpf(10) ** -30 else 50
    with mpmath.workdps(digits):
        value = _mp_h(pred, x)
        if not mpmath.isfinite(value) or mpmath.im(value) != 0:
            return  # outside the expression's domain at this point: nothing to differentiate
        grad = [mpmath.diff(lambda *v: ex.evaluate(pred.h, list(v), ex.mpmath_backend()), list(map(mpmath.mpf, x)),
                            tuple(int(k == j) for k in range(2))) for j in range(2)]
        hess = [[mpmath.diff(lambda *v: ex.evaluate(pred.h, list(v), ex.mpmath_backend()),
                             list(map(mpmath.mpf, x)), tuple(int(k == i) + int(k == j) for k in range(2)))
                 for j in range(2)] for i in range(2)]
    if any(not mpmath.isfinite(g) or abs(g) > 1e12 for g in grad + [c for r in hess for c in r]):
        return  # next to a kink or a pole of a derivative
    got_v, got_g, got_h = float(pred.value(x)), pred.gradient(x), pred.hessian(x)
    assert got_v == pytest.approx(float(value), rel=1e-12, abs=1e-12)
    assert np.allclose(got_g, [float(g) for g in grad], rtol=1e-9, atol=1e-9)
    reference = np.array([[float(c) for c in r] for r in hess])
    with mpmath.workdps(50):
        kink = any(n.fn == "abs" and ex.evaluate(n.arg, [mpmath.mpf(float(v)) for v in x], ex.mpmath_backend()) == 0
                   for n in pred.h.walk() if isinstance(n, ex.Call))
    if kink:
        # on a kink of abs the point Hessian is a convention (sign(0) = 0), not a derivative:
        # the derivative exists there only where the composition is smooth (|1 - cos(y)| at
        # 0), which no rewrite decides in general.  The enclosure the certificates use must
        # still hold it, on the box that is the point itself
        e = pred.enclose(Interval(x, x)).hessian
        assert np.all(e.lo <= reference + 1e-7) and np.all(reference - 1e-7 <= e.hi), (str(h), x)
        return
    assert np.allclose(got_h, reference, rtol=1e-7, atol=1e-7), (str(h), x)


@pytest.mark.parametrize("text, box, operation, argument", [
    ("1/x > 1", ([-1.0, 0.0], [1.0, 1.0]), "division", "x"),
    ("log(x) > y", ([-0.5, 0.0], [1.0, 1.0]), "log", "x"),
    ("sqrt(x) > y", ([-0.5, 0.0], [1.0, 1.0]), "sqrt", "x"),
    ("tan(x) > y", ([1.0, 0.0], [2.0, 1.0]), "tan", "x"),
    ("x^0.5 > y", ([-1.0, 0.0], [1.0, 1.0]), "power", "x"),
])
def test_an_expression_not_defined_on_a_box_is_refused_naming_the_operation(text, box, operation, argument):
    pred = parse(text, XY)
    with pytest.raises(DomainError) as info:
        pred.enclose(Interval(*box))
    assert info.value.operation == operation and info.value.argument == argument, str(info.value)
    assert "x in [" in str(info.value) and str(pred) in str(info.value)


def test_the_derivative_of_sqrt_at_zero_is_refused_where_the_value_is_not():
    pred = parse("sqrt(x) + y > 0", XY)
    status, _, _ = pred.model.interval(np.array([0.0, 1.0]), np.array([1.0, 2.0]))
    assert status != 0  # sqrt(0) is defined, its derivative 1 / (2 sqrt(x)) is not
    op = pred.model.functions().operations["interval"][status - 1]
    assert op.kind == "division"


def test_models_that_differ_only_in_their_numbers_share_one_module():
    a, b = parse("(x - 2)^2 + (y - 3)^2 < 1", XY), parse("(x - 0.5)^2 + (y - 7)^2 < 9", XY)
    assert a.model.bundle.key == b.model.bundle.key
    assert a.model.functions() is b.model.functions()
    assert not np.array_equal(a.model.slots, b.model.slots)
    c = parse("(x - 2)^3 + (y - 3)^2 < 1", XY)  # an integer exponent is part of the shape
    assert c.model.bundle.key != a.model.bundle.key


def test_a_number_that_is_not_a_double_is_enclosed_between_two():
    p = parse("x*y + 0.1 > y", XY)
    assert p.model.slots_lo[-1] < Fraction(1, 10) < p.model.slots_hi[-1]
    q = parse("x*y + 0.5 > y", XY)
    assert q.model.slots_lo[-1] == q.model.slots_hi[-1] == 0.5


def test_a_cached_module_loads_in_a_new_process_without_sympy_or_a_compile(tmp_path):
    script = textwrap.dedent("""
        import sys, time
        from stlverify import StateSpace, parse
        p = parse("3 - exp(-x) - y/(1 + x^2) > 0", StateSpace.from_dims({"x": 1, "y": 1}))
        t = time.perf_counter()
        p.value([[1.0, 2.0]]); p.enclose(__import__("stlverify").Interval([0.9, 1.9], [1.1, 2.1]))
        print(round(time.perf_counter() - t, 3), "sympy" in sys.modules)
    """)
    env = {**__import__("os").environ, "STLVERIFY_CACHE_DIR": str(tmp_path)}
    first = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, env=env)
    second = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, env=env)
    assert first.returncode == 0 and second.returncode == 0, first.stderr + second.stderr
    t1, sympy1 = first.stdout.split()
    t2, sympy2 = second.stdout.split()
    assert sympy1 == "True" and sympy2 == "False"  # derived the first time only
    assert len(list((tmp_path / "expressions").glob("predicate_*.py"))) == 1
    print(f"first {t1} s, second {t2} s")  # timed by benchmarks/test_bench_expressions.py, not here
