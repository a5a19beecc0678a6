"""An independent monitor to test stlverify's robust semantics against: the formula
translated into rtamt's STL syntax and evaluated by rtamt (the test extra).

Used by the semantics tests and the robustness benchmark; a suite of yours can use it the
same way (``rtamt_robustness(f, states, space)`` against :func:`stlverify.robustness`).
"""

from __future__ import annotations

import numpy as np

from ..logic.formula import AffineExpr, Always, And, Eventually, Formula, Not, Or, StateSpace, Until
from ..logic.predicates import Affine, Ball, Band, SquaredBall

__all__ = ["rtamt_vars", "to_rtamt", "rtamt_robustness", "same_robustness"]


def rtamt_vars(space: StateSpace) -> list[str]:
    """rtamt's variable names for the state coordinates of ``space`` (``p[0]`` -> ``p_0``).

    Parameters
    ----------
    space : StateSpace
        The state space; one name per coordinate, in the order of :meth:`StateSpace.labels`.
    """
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


def to_rtamt(f: Formula, space: StateSpace) -> str:
    """``f`` in rtamt's discrete-time STL syntax, one variable per state coordinate.

    Parameters
    ----------
    f : Formula
        Any formula of stlverify's syntax whose bounds are whole sample counts.
    space : StateSpace
        The state space its predicates are written over.
    """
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


def rtamt_robustness(f: Formula, states: np.ndarray, space: StateSpace) -> np.ndarray:
    """rtamt's robustness of ``f`` at every sample of ``states`` (time = sample index).

    Parameters
    ----------
    f : Formula
    states : ndarray, shape (N, n)
        The trace, one row per sample.
    space : StateSpace
        The state space of ``f`` and of the columns of ``states``.
    """
    import rtamt  # the test extra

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


def same_robustness(a: np.ndarray, b: np.ndarray) -> float:
    """The largest ``|a - b|``, with equal infinities counted as 0 (and unequal ones as inf).

    Parameters
    ----------
    a, b : ndarray
        Two robustness traces of the same length.
    """
    both_inf = np.isinf(a) & np.isinf(b) & (np.sign(a) == np.sign(b))
    with np.errstate(invalid="ignore"):
        diff = np.where(both_inf, 0.0, np.abs(a - b))
    return float(np.max(diff)) if diff.size else 0.0
