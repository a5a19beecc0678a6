"""The generated code's enclosures contain the exact values: arb balls of the same expressions.

For a random expression ``h`` (:func:`stlverify.testing.expression_strategies.expression_trees`) and
random boxes, the generated interval function (``h``, its gradient and its Hessian) must
contain, at the box's corners, centre and random points inside it, the arb balls
(:mod:`stlverify.testing.oracles`, 200 bits) of ``h`` and of sympy's derivatives of ``h``
with exact numbers, evaluated by walking sympy's tree (no generated code, no printer of
ours).  A box where the function reports that an operation left its domain is counted,
and must name one of the operations that can (never a NaN in what it returns).  Each
example is a new tree, a new module to compile, so the examples are fewer than the
profile's and each holds 30 boxes: the ``thorough`` profile checks 333 trees, 10^4 boxes.
"""

import numpy as np
import sympy
from hypothesis import given, settings, strategies as st

from stlverify.logic.predicates import ExprPredicate
from stlverify.symbolic.tree import number
from stlverify.testing.oracles import ARB_BITS, arb_sympy, arb_tree, verdict
from stlverify.testing.expression_strategies import expression_trees

TREES = max(8, settings().max_examples // 6)
BOXES = 30

boxes = st.lists(st.tuples(st.lists(st.floats(-2.0, 2.0), min_size=2, max_size=2),
                           st.lists(st.integers(-7, 0), min_size=2, max_size=2)), min_size=BOXES, max_size=BOXES)


def _exact_outputs(pred):
    """``h``, its gradient and its Hessian's upper triangle over the coordinates it reads,
    as sympy expressions with exact numbers: what the generated function's outputs are."""
    idx = pred.expr.indices
    ys = sympy.symbols(f"y0:{len(idx)}", real=True)
    place = {v: k for k, v in enumerate(idx)}
    e = pred.h.to_sympy(lambda v: ys[place[v.index]],
                        lambda num: sympy.Rational(num.value.numerator, num.value.denominator))
    grad = [sympy.diff(e, y) for y in ys]
    hess = [sympy.diff(grad[i], ys[j]) for i in range(len(ys)) for j in range(i, len(ys))]
    return ys, [*grad, *hess]


def test_generated_enclosures_contain_the_arb_values():
    counts = {"boxes": 0, "refused": 0, "values": 0, "undecided": 0}

    @settings(max_examples=TREES)
    @given(h=expression_trees(variables=2, max_leaves=7), drawn=boxes)
    def enclosures_contain_arb(h, drawn):
        pred = ExprPredicate(h, number(0), True, 2)
        ys, derivatives = _exact_outputs(pred)
        idx = list(pred.expr.indices)
        rng = np.random.default_rng(len(str(h)))
        ops = pred.model.functions().operations["interval"]
        for centre, exponent in drawn:
            c, r = np.array(centre), 10.0 ** np.array(exponent, dtype=float)
            lo, hi = c - r, c + r
            status, olo, ohi = pred.model.interval(lo[idx], hi[idx])
            counts["boxes"] += 1
            if status != 0:
                counts["refused"] += 1
                assert status == len(ops) + 1 or ops[status - 1].kind in ("division", "sqrt", "log", "tan", "power")
                continue
            assert not (np.any(np.isnan(olo)) or np.any(np.isnan(ohi)))
            points = [[lo[0], lo[1]], [lo[0], hi[1]], [hi[0], lo[1]], [hi[0], hi[1]], list(c)]
            points += [list(lo + (hi - lo) * rng.uniform(0, 1, 2)) for _ in range(3)]
            for x in points:
                values = {ys[k]: x[i] for k, i in enumerate(idx)}
                exact = [lambda bits, x=x: arb_tree(pred.h, x, bits)]
                exact += [lambda bits, d=d, values=values: arb_sympy(d, values, bits) for d in derivatives]
                for q, ball_at in enumerate(exact):
                    if not ball_at(ARB_BITS).is_finite():
                        continue  # a derivative's pole at the point itself: nothing to contain
                    found = verdict(olo[q], ohi[q], ball_at)
                    assert found != "out", (
                        f"output {q} of h = {pred.h} on [{lo.tolist()}, {hi.tolist()}]: [{olo[q]!r}, {ohi[q]!r}] "
                        f"misses {ball_at(ARB_BITS)} at {x}")
                    counts["values" if found == "in" else "undecided"] += 1

    enclosures_contain_arb()
    # a suite that only refused would pass without checking anything
    assert counts["refused"] <= 0.5 * counts["boxes"], counts
    assert counts["values"] >= 10 * (counts["boxes"] - counts["refused"]) > 0, counts
    assert counts["undecided"] <= 0.01 * counts["values"], counts
