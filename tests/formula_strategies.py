"""Hypothesis strategies for random formulas and traces, used by the core tests.

(The public, validating factories of ``stlverify.strategies`` are a later issue; these
build the same kinds of objects directly from the formula tree.)
"""

from __future__ import annotations

import math

import numpy as np
from hypothesis import strategies as st

from stlverify.formula import (
    AffineExpr, Always, And, Bounds, Eventually, Formula, Not, Or, StateSpace, Term, Until,
)
from stlverify.predicates import Affine, Ball, Band, SquaredBall

SPACE = StateSpace.from_dims({"a": 1, "b": 1, "p": 2})

coef = st.one_of(st.sampled_from([1.0, -1.0, 2.0, 0.5]), st.floats(-3, 3, allow_nan=False).filter(lambda c: abs(c) > 1e-3))
offset = st.floats(-5, 5, allow_nan=False)
radius = st.floats(0.1, 6, allow_nan=False)


@st.composite
def scalar_expr(draw: st.DrawFn, space: StateSpace = SPACE) -> AffineExpr:
    refs = [(c, None) for c in space.components if c.dim == 1] + \
           [(c, i) for c in space.components if c.dim > 1 for i in range(c.dim)]
    picks = draw(st.lists(st.sampled_from(refs), min_size=1, max_size=3, unique=True))
    terms = tuple(Term(draw(coef), c, i) for c, i in picks)
    return AffineExpr(terms, (draw(offset),), space.dim)


@st.composite
def vector_expr(draw: st.DrawFn, space: StateSpace = SPACE) -> AffineExpr:
    vec = [c for c in space.components if c.dim > 1]
    if not vec or draw(st.booleans()):
        return draw(scalar_expr(space))
    c = draw(st.sampled_from(vec))
    off = tuple(draw(st.lists(offset, min_size=c.dim, max_size=c.dim)))
    return AffineExpr((Term(1.0, c),), off, space.dim)


def predicates(space: StateSpace = SPACE) -> st.SearchStrategy[Formula]:
    return st.one_of(
        scalar_expr(space).map(Affine),
        st.builds(Band, scalar_expr(space), radius),
        st.builds(Ball, vector_expr(space), radius),
        st.builds(SquaredBall, vector_expr(space), radius),
    )


bounds = st.tuples(st.integers(0, 6), st.integers(0, 6)).map(lambda ab: Bounds(float(min(ab)), float(max(ab))))


def formulas(space: StateSpace = SPACE, *, max_leaves: int = 6, until: bool = True) -> st.SearchStrategy[Formula]:
    def extend(children: st.SearchStrategy[Formula]) -> st.SearchStrategy[Formula]:
        options = [
            children.map(Not),
            st.lists(children, min_size=2, max_size=3).map(lambda xs: And(tuple(xs))),
            st.lists(children, min_size=2, max_size=3).map(lambda xs: Or(tuple(xs))),
            st.builds(Eventually, bounds, children),
            st.builds(Always, bounds, children),
        ]
        if until:
            options.append(st.builds(Until, children, bounds, children))
        return st.one_of(*options)

    return st.recursive(predicates(space), extend, max_leaves=max_leaves)


def traces(space: StateSpace = SPACE, *, min_len: int = 1, max_len: int = 40) -> st.SearchStrategy[np.ndarray]:
    return st.integers(min_len, max_len).flatmap(
        lambda n: st.lists(st.lists(st.floats(-8, 8, allow_nan=False, width=32), min_size=space.dim, max_size=space.dim),
                           min_size=n, max_size=n)).map(lambda rows: np.asarray(rows, dtype=float))


# -- translation to rtamt's syntax (one variable per state coordinate) -------------------
def rtamt_vars(space: StateSpace = SPACE) -> list[str]:
    return [lab.replace("[", "_").replace("]", "") for lab in space.labels()]


def _rt_num(x: float) -> str:
    return f"({x!r})"


def _rt_affine_rows(expr: AffineExpr, names: list[str]) -> list[str]:
    rows = []
    for k in range(expr.dim):
        parts = [_rt_num(float(expr.shift[k]))]
        for j, c in enumerate(expr.matrix[k]):
            if c != 0.0:
                parts.append(f"{_rt_num(float(c))}*{names[j]}")
        rows.append("(" + " + ".join(parts) + ")")
    return rows


def to_rtamt(f: Formula, space: StateSpace = SPACE) -> str:
    names = rtamt_vars(space)
    b = lambda bd: f"[{int(bd.a)},{int(bd.b)}]"  # noqa: E731
    match f:
        case Affine():
            return f"({_rt_affine_rows(f.expr, names)[0]} >= 0)"
        case Band():
            return f"({_rt_num(f.radius)} - abs({_rt_affine_rows(f.expr, names)[0]}) >= 0)"
        case Ball():
            sq = " + ".join(f"pow({r}, 2)" for r in _rt_affine_rows(f.expr, names))
            return f"({_rt_num(f.radius)} - sqrt({sq}) >= 0)"
        case SquaredBall():
            sq = " + ".join(f"pow({r}, 2)" for r in _rt_affine_rows(f.expr, names))
            return f"({_rt_num(f.radius_sq)} - ({sq}) >= 0)"
        case Not(child=c):
            return f"(not {to_rtamt(c, space)})"
        case And(args=args):
            return "(" + " and ".join(to_rtamt(a, space) for a in args) + ")"
        case Or(args=args):
            return "(" + " or ".join(to_rtamt(a, space) for a in args) + ")"
        case Eventually(bounds=bd, child=c):
            return f"(eventually{b(bd)} {to_rtamt(c, space)})"
        case Always(bounds=bd, child=c):
            return f"(always{b(bd)} {to_rtamt(c, space)})"
        case Until(left=l, bounds=bd, right=r):
            return f"({to_rtamt(l, space)} until{b(bd)} {to_rtamt(r, space)})"
    raise TypeError(type(f))


def rtamt_robustness(f: Formula, states: np.ndarray, space: StateSpace = SPACE) -> np.ndarray:
    import rtamt

    spec = rtamt.StlDiscreteTimeOfflineSpecification()
    names = rtamt_vars(space)
    for v in names:
        spec.declare_var(v, "float")
    spec.spec = to_rtamt(f, space)
    spec.parse()
    data = {"time": list(range(states.shape[0]))}
    for j, v in enumerate(names):
        data[v] = [float(x) for x in states[:, j]]
    return np.array([v for _, v in spec.evaluate(data)], dtype=float)


def same_robustness(a: np.ndarray, b: np.ndarray, tol: float = 1e-9) -> float:
    """Max abs difference, with equal infinities counted as 0 (and unequal as inf)."""
    both_inf = np.isinf(a) & np.isinf(b) & (np.sign(a) == np.sign(b))
    with np.errstate(invalid="ignore"):
        diff = np.where(both_inf, 0.0, np.abs(a - b))
    return float(np.max(diff)) if diff.size else 0.0


__all__ = ["SPACE", "formulas", "predicates", "traces", "rtamt_robustness", "same_robustness", "to_rtamt", "math"]
