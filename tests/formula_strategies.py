"""Test helpers: the core tests' state space, and the rtamt oracle.

The strategies themselves live in :mod:`stlverify.testing.strategies` (``any_formulas``,
``any_predicates``, ``traces``); these wrappers only bind the tests' state space.
"""

from __future__ import annotations

import numpy as np

from stlverify.testing import strategies as S
from stlverify.logic.formula import AffineExpr, Always, And, Eventually, Formula, Not, Or, StateSpace, Until
from stlverify.logic.predicates import Affine, Ball, Band, SquaredBall

SPACE = StateSpace.from_dims({"a": 1, "b": 1, "p": 2})


def predicates(space: StateSpace = SPACE):
    return S.any_predicates(space)


def formulas(space: StateSpace = SPACE, *, max_leaves: int = 6, until: bool = True):
    return S.any_formulas(space, max_leaves=max_leaves, until=until)


def traces(space: StateSpace = SPACE, *, min_len: int = 1, max_len: int = 40):
    return S.traces(space, min_len=min_len, max_len=max_len)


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


__all__ = ["SPACE", "formulas", "predicates", "traces", "rtamt_robustness", "same_robustness", "to_rtamt"]
