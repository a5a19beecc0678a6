"""Independent evaluations of expressions: python-flint's arb balls.

An arb ball is a midpoint and a radius whose arithmetic is rigorous (the exact result of
every operation lies in the ball it returns) at a chosen precision; at 200 bits a ball of
an expression at a point is, for our purposes, its exact value with a certified error far
below a double's ulp.  The generated interval code (:mod:`stlverify.symbolic.codegen`) must
enclose these balls; :func:`check_plant <stlverify.testing.plantcheck.check_plant>` and the
enclosure suites compare against them.

python-flint is in the test extra; importing this module without it raises ImportError.
"""

from __future__ import annotations

from typing import Any, Callable, Sequence

import flint

from ..symbolic import tree as ex

__all__ = ["arb_backend", "arb_tree", "arb_sympy", "ARB_BITS", "within", "verdict", "PRECISIONS"]

#: the working precision of the oracle, in bits
ARB_BITS = 200


def arb_backend() -> dict[str, Any]:
    """:func:`stlverify.symbolic.tree.evaluate`'s operations on arb balls."""
    return {
        "number": lambda v: flint.arb(v.numerator) / v.denominator, "pi": flint.arb.pi,
        "pow": lambda a, b: a ** b if isinstance(b, int) else flint.arb(a) ** b,
        "sin": lambda a: flint.arb(a).sin(), "cos": lambda a: flint.arb(a).cos(), "tan": lambda a: flint.arb(a).tan(),
        "exp": lambda a: flint.arb(a).exp(), "log": lambda a: flint.arb(a).log(), "sqrt": lambda a: flint.arb(a).sqrt(),
        "tanh": lambda a: flint.arb(a).tanh(), "atan": lambda a: flint.arb(a).atan(), "abs": lambda a: abs(flint.arb(a)),
    }


def arb_tree(node: ex.Node, point: Sequence[float], bits: int = ARB_BITS) -> Any:
    """The arb ball of a tree at a point (coordinate ``i`` is ``point[i]``, a double taken exactly).

    Parameters
    ----------
    node : Node
        The tree.
    point : sequence of float
        The coordinates, by index.
    bits : int
        The working precision.
    """
    with flint.ctx.workprec(bits):
        return ex.evaluate(node, [flint.arb(float(v)) for v in point], arb_backend())


def arb_sympy(expr: Any, values: dict[Any, Any], bits: int = ARB_BITS) -> Any:
    """The arb ball of a sympy expression (its symbols given by ``values``, as arbs or
    doubles), walking sympy's tree: an evaluation that shares no code with the generated
    functions' printers and interval arithmetic.

    Parameters
    ----------
    expr : sympy.Expr
        The expression.
    values : dict of sympy.Symbol to number
        Every free symbol's value.
    bits : int
        The working precision.
    """
    import sympy

    fns = {"sin": "sin", "cos": "cos", "tan": "tan", "exp": "exp", "log": "log", "tanh": "tanh", "atan": "atan"}

    def walk(e: Any) -> Any:
        if e in values:
            return flint.arb(values[e]) if not isinstance(values[e], flint.arb) else values[e]
        if e is sympy.pi:
            return flint.arb.pi()
        if e.is_Rational:
            return flint.arb(int(e.p)) / int(e.q)
        if e.is_NumberSymbol or e.is_Number:
            return flint.arb(str(sympy.N(e, 80)))
        if e.is_Add:
            out = walk(e.args[0])
            for a in e.args[1:]:
                out = out + walk(a)
            return out
        if e.is_Mul:
            out = walk(e.args[0])
            for a in e.args[1:]:
                out = out * walk(a)
            return out
        if e.is_Pow:
            b, p = e.args
            if p.is_Integer:
                return walk(b) ** int(p)
            return walk(b) ** walk(p)
        name = type(e).__name__
        if name in fns:
            return getattr(walk(e.args[0]), fns[name])()
        if name in ("Abs", "RealAbs"):
            return abs(walk(e.args[0]))
        if name in ("sign", "RealSign"):
            v = walk(e.args[0])
            if v > 0:
                return flint.arb(1)
            if v < 0:
                return flint.arb(-1)
            if v.is_exact() and v == 0:
                return flint.arb(0)  # sign(0) = 0, as sympy and numpy take it
            return flint.arb(0, 1)  # the ball [-1, 1]: sign about 0, undecided
        if name == "DiracDelta":
            v = walk(e.args[0])
            return flint.arb(0) if (v > 0 or v < 0) else flint.arb(0, flint.arb("inf"))
        raise TypeError(f"no arb form for {name} in {e}")

    with flint.ctx.workprec(bits):
        return walk(expr)


def within(lo: float, hi: float, ball: Any, bits: int = ARB_BITS) -> bool:
    """Whether the arb ball lies in the interval ``[lo, hi]`` of doubles, compared exactly:
    the ball's ends are taken at ``bits`` (at a double's they would be rounded outward, past
    a bound that is exact).

    Parameters
    ----------
    lo, hi : float
        The interval.
    ball : arb
        The ball.
    bits : int
        The precision of the comparison.
    """
    with flint.ctx.workprec(bits):
        return bool(flint.arb(float(lo)) <= ball.lower()) and bool(ball.upper() <= flint.arb(float(hi)))


#: the precisions :func:`verdict` tries, in bits
PRECISIONS = (ARB_BITS, 800, 3200)


def verdict(lo: float, hi: float, ball_at: Callable[[int], Any]) -> str:
    """``"in"`` if the exact value lies in ``[lo, hi]``, ``"out"`` if it does not, ``"undecided"``
    if even at the last of :data:`PRECISIONS` its ball straddles a bound (a value within
    ``1e-900`` of an exact bound, as ``-cos(1e-104)`` next to ``-1``).

    Parameters
    ----------
    lo, hi : float
        The interval.
    ball_at : callable
        The exact value's ball at a precision in bits.
    """
    for bits in PRECISIONS:
        ball = ball_at(bits)
        if within(lo, hi, ball, bits):
            return "in"
        with flint.ctx.workprec(bits):
            if ball.upper() < flint.arb(float(lo)) or ball.lower() > flint.arb(float(hi)):
                return "out"
    return "undecided"
