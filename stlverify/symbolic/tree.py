"""Scalar expression trees: what a user's plant and predicate expressions parse into.

A tree is made of frozen nodes: exact rational numbers (:class:`Num`), the constant ``pi``
(:class:`Pi`), state coordinates (:class:`Var`), the four operations, powers and the calls
of :data:`FUNCTIONS`.  The constructors :func:`add`, :func:`sub`, :func:`mul`, :func:`div`,
:func:`neg`, :func:`power` and :func:`call` fold operations on two exact numbers at once
(``2*3`` is ``6``, ``1/3`` the rational one third, never a float), so a tree has one form
per text and ``str(tree)`` prints text that parses back to the same tree.

Nothing here evaluates anything: the trees are turned into sympy expressions for their
derivatives (:meth:`Node.to_sympy`) and into compiled point and interval code from there
(:mod:`stlverify.symbolic.codegen`).  :func:`shape` splits a tree into its structure, with
every number but an integer exponent replaced by a numbered slot, and the slots' values:
trees that differ only in their numbers (two goals, two wheel radii) share compiled code.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction
from typing import Any, Callable, Iterator

__all__ = ["Node", "Num", "Pi", "Var", "Neg", "BinOp", "Pow", "Call", "FUNCTIONS", "add", "sub", "mul", "div",
           "neg", "power", "call", "number", "shape", "Shape", "decimal_text", "enclose_fraction"]

#: the functions an expression may call
FUNCTIONS = ("sin", "cos", "tan", "exp", "log", "sqrt", "tanh", "atan", "abs")

# precedence when printing: sums 1, products 2, unary minus 3, powers 4, atoms 5
_SUM, _PRODUCT, _UNARY, _POWER, _ATOM = 1, 2, 3, 4, 5


class Node:
    """Base of the expression nodes (frozen dataclasses)."""

    __slots__ = ()

    @property
    def children(self) -> tuple["Node", ...]:
        return ()

    def walk(self) -> Iterator["Node"]:
        """This node and every node below it, depth first, left to right."""
        yield self
        for c in self.children:
            yield from c.walk()

    def variables(self) -> tuple[int, ...]:
        """The state coordinates the tree reads, sorted."""
        return tuple(sorted({n.index for n in self.walk() if isinstance(n, Var)}))

    @property
    def constant(self) -> bool:
        """Whether the tree reads no state coordinate."""
        return not any(isinstance(n, Var) for n in self.walk())

    def _text(self) -> tuple[str, int]:
        raise NotImplementedError  # pragma: no cover - every node overrides it

    def __str__(self) -> str:
        return self._text()[0]

    def to_sympy(self, var: Callable[["Var"], Any], num: Callable[["Num"], Any]) -> Any:
        """The sympy expression of the tree, with ``var(node)`` for each coordinate and
        ``num(node)`` for each number (an exact ``Rational``, or a symbol standing for it)."""
        raise NotImplementedError  # pragma: no cover


def decimal_text(value: Fraction) -> str | None:
    """The shortest exact decimal text of ``value`` (``"0.25"``, ``"-3"``), or ``None`` if
    its decimal expansion does not terminate (a denominator other than 2^a 5^b).

    Parameters
    ----------
    value : Fraction
        The exact number.
    """
    q = value.denominator
    twos = fives = 0
    while q % 2 == 0:
        q //= 2
        twos += 1
    while q % 5 == 0:
        q //= 5
        fives += 1
    if q != 1:
        return None
    digits = max(twos, fives)
    scaled = value * 10**digits
    assert scaled.denominator == 1
    sign = "-" if scaled < 0 else ""
    text = str(abs(scaled.numerator)).rjust(digits + 1, "0")
    if digits == 0:
        return sign + text
    return f"{sign}{text[:-digits]}.{text[-digits:]}"


@dataclass(frozen=True, slots=True)
class Num(Node):
    """An exact rational number."""

    value: Fraction

    def _text(self) -> tuple[str, int]:
        text = decimal_text(self.value)
        if text is None:  # prints as a quotient, which folds back to this number
            v = self.value
            return f"({v.numerator}/{v.denominator})", _ATOM
        return text, (_UNARY if self.value < 0 else _ATOM)

    def to_sympy(self, var: Callable[["Var"], Any], num: Callable[["Num"], Any]) -> Any:
        return num(self)


@dataclass(frozen=True, slots=True)
class Pi(Node):
    """The constant pi (enclosed between two floats where it becomes one)."""

    def _text(self) -> tuple[str, int]:
        return "pi", _ATOM

    def to_sympy(self, var: Callable[["Var"], Any], num: Callable[["Num"], Any]) -> Any:
        import sympy

        return sympy.pi


@dataclass(frozen=True, slots=True)
class Var(Node):
    """A state coordinate: ``index`` in the state (or in an agent's own state), ``name`` as
    written (``x``, ``p1[0]``)."""

    index: int
    name: str

    def _text(self) -> tuple[str, int]:
        return self.name, _ATOM

    def to_sympy(self, var: Callable[["Var"], Any], num: Callable[["Num"], Any]) -> Any:
        return var(self)


@dataclass(frozen=True, slots=True)
class Neg(Node):
    arg: Node

    @property
    def children(self) -> tuple[Node, ...]:
        return (self.arg,)

    def _text(self) -> tuple[str, int]:
        text, prec = self.arg._text()
        return "-" + (text if prec > _UNARY else f"({text})"), _UNARY

    def to_sympy(self, var: Callable[["Var"], Any], num: Callable[["Num"], Any]) -> Any:
        return -self.arg.to_sympy(var, num)


@dataclass(frozen=True, slots=True)
class BinOp(Node):
    """``left op right`` for ``op`` one of ``+ - * /``."""

    op: str
    left: Node
    right: Node

    @property
    def children(self) -> tuple[Node, ...]:
        return (self.left, self.right)

    def _text(self) -> tuple[str, int]:
        prec = _SUM if self.op in "+-" else _PRODUCT
        lt, lp = self.left._text()
        rt, rp = self.right._text()
        left = lt if lp >= prec and not (lp == _UNARY and prec == _PRODUCT) else f"({lt})"
        # the right operand of - and / binds tighter than a left one: a - (b + c), a / (b * c)
        right_ok = rp > prec if self.op in "-/" else rp >= prec
        right = rt if right_ok and rp != _UNARY else f"({rt})"
        sep = f" {self.op} " if prec == _SUM else self.op
        return f"{left}{sep}{right}", prec

    def to_sympy(self, var: Callable[["Var"], Any], num: Callable[["Num"], Any]) -> Any:
        a, b = self.left.to_sympy(var, num), self.right.to_sympy(var, num)
        if self.op == "+":
            return a + b
        if self.op == "-":
            return a - b
        if self.op == "*":
            return a * b
        return a / b


@dataclass(frozen=True, slots=True)
class Pow(Node):
    """``base ^ exponent``; an integer exponent is part of the tree's shape, any other a number."""

    base: Node
    exponent: Node

    @property
    def children(self) -> tuple[Node, ...]:
        return (self.base, self.exponent)

    def _text(self) -> tuple[str, int]:
        bt, bp = self.base._text()
        et, ep = self.exponent._text()
        base = bt if bp == _ATOM else f"({bt})"
        exponent = et if ep >= _UNARY else f"({et})"  # right-associative: a^b^c is a^(b^c)
        return f"{base}^{exponent}", _POWER

    def to_sympy(self, var: Callable[["Var"], Any], num: Callable[["Num"], Any]) -> Any:
        import sympy

        base = self.base.to_sympy(var, num)  # the base first: numbers are met in the order shape() numbers them
        if isinstance(self.exponent, Num) and self.exponent.value.denominator == 1:
            return base ** sympy.Integer(self.exponent.value.numerator)  # an integer exponent stays literal
        return base ** self.exponent.to_sympy(var, num)


@dataclass(frozen=True, slots=True)
class Call(Node):
    """``fn(arg)`` for ``fn`` in :data:`FUNCTIONS`."""

    fn: str
    arg: Node

    @property
    def children(self) -> tuple[Node, ...]:
        return (self.arg,)

    def _text(self) -> tuple[str, int]:
        return f"{self.fn}({self.arg})", _ATOM

    def to_sympy(self, var: Callable[["Var"], Any], num: Callable[["Num"], Any]) -> Any:
        import sympy

        a = self.arg.to_sympy(var, num)
        fn = {"sin": sympy.sin, "cos": sympy.cos, "tan": sympy.tan, "exp": sympy.exp, "log": sympy.log,
              "sqrt": sympy.sqrt, "tanh": sympy.tanh, "atan": sympy.atan, "abs": sympy.Abs}[self.fn]
        return fn(a)


# -- constructors that fold exact numbers -------------------------------------------------------------
def number(value: Fraction | int) -> Num:
    """The exact number ``value``.

    Parameters
    ----------
    value : Fraction or int
        The number.
    """
    return Num(Fraction(value))


def _nums(a: Node, b: Node) -> tuple[Fraction, Fraction] | None:
    return (a.value, b.value) if isinstance(a, Num) and isinstance(b, Num) else None


def add(a: Node, b: Node) -> Node:
    """``a + b``, folded when both are numbers.

    Parameters
    ----------
    a, b : Node
        The operands.
    """
    got = _nums(a, b)
    return Num(got[0] + got[1]) if got else BinOp("+", a, b)


def sub(a: Node, b: Node) -> Node:
    """``a - b``, folded when both are numbers.

    Parameters
    ----------
    a, b : Node
        The operands.
    """
    got = _nums(a, b)
    return Num(got[0] - got[1]) if got else BinOp("-", a, b)


def mul(a: Node, b: Node) -> Node:
    """``a * b``, folded when both are numbers.

    Parameters
    ----------
    a, b : Node
        The operands.
    """
    got = _nums(a, b)
    return Num(got[0] * got[1]) if got else BinOp("*", a, b)


def div(a: Node, b: Node) -> Node:
    """``a / b``; two numbers fold unless ``b`` is 0 (then the quotient stays, and its
    enclosure is refused where it is evaluated).

    Parameters
    ----------
    a, b : Node
        The dividend and the divisor.
    """
    got = _nums(a, b)
    return Num(got[0] / got[1]) if got and got[1] != 0 else BinOp("/", a, b)


def neg(a: Node) -> Node:
    """``-a``, folded for a number.

    Parameters
    ----------
    a : Node
        The operand.
    """
    return Num(-a.value) if isinstance(a, Num) else Neg(a)


#: an exact power of two numbers is folded only while its result stays this small
_FOLD_DIGITS = 64


def power(a: Node, b: Node) -> Node:
    """``a ^ b``; folded for an exact number raised to a small integer.

    Parameters
    ----------
    a, b : Node
        The base and the exponent.
    """
    got = _nums(a, b)
    if got and got[1].denominator == 1 and abs(got[1].numerator) <= _FOLD_DIGITS and not (got[0] == 0 and got[1] < 0):
        base, k = got[0], got[1].numerator
        if max(len(str(base.numerator)), len(str(base.denominator))) * abs(k) <= 4 * _FOLD_DIGITS:
            return Num(base**k)
    return Pow(a, b)


def call(fn: str, a: Node) -> Node:
    """``fn(a)`` for a function of :data:`FUNCTIONS` (``abs`` of a number folds).

    Parameters
    ----------
    fn : str
        The function's name.
    a : Node
        Its argument.
    """
    if fn not in FUNCTIONS:  # pragma: no cover - the parser only builds known calls
        raise ValueError(f"unknown function {fn!r}")
    if fn == "abs" and isinstance(a, Num):
        return Num(abs(a.value))
    return Call(fn, a)


# -- shape and slots ---------------------------------------------------------------------------------
@dataclass(frozen=True, slots=True)
class Shape:
    """A tree's structure and its numbers: ``text`` prints the structure with ``$k`` for the
    k-th coordinate the tree reads (in :meth:`Node.variables` order) and ``#j`` for the j-th
    number slot; ``slots`` are the slots' exact values, in the order they are numbered."""

    text: str
    slots: tuple[Fraction, ...]
    variables: tuple[int, ...]


def shape(trees: tuple[Node, ...], variables: tuple[int, ...] | None = None) -> Shape:
    """The common shape of ``trees`` (read in order): every number a slot, but an integer
    exponent, which stays literal (it decides the algebra); the coordinates numbered by
    their place in ``variables`` (default: those the trees read, sorted).

    Parameters
    ----------
    trees : tuple of Node
        The expressions, in a fixed order (a model's outputs).
    variables : tuple of int, optional
        The coordinates, in the order the compiled code takes them.
    """
    if variables is None:
        variables = tuple(sorted({i for t in trees for i in t.variables()}))
    place = {v: k for k, v in enumerate(variables)}
    slots: list[Fraction] = []

    def text(node: Node) -> str:
        match node:
            case Num(value=v):
                slots.append(v)
                return f"#{len(slots) - 1}"
            case Pi():
                return "pi"
            case Var(index=i):
                return f"${place[i]}"
            case Neg(arg=a):
                return f"(-{text(a)})"
            case BinOp(op=op, left=a, right=b):
                return f"({text(a)}{op}{text(b)})"
            case Pow(base=a, exponent=Num(value=v)) if v.denominator == 1:
                return f"({text(a)}^{v.numerator})"
            case Pow(base=a, exponent=e):
                return f"({text(a)}^{text(e)})"
            case Call(fn=fn, arg=a):
                return f"{fn}({text(a)})"
        raise TypeError(f"unknown expression node {type(node).__name__}")  # pragma: no cover

    body = ";".join(text(t) for t in trees)
    return Shape(body, tuple(slots), tuple(variables))


def enclose_fraction(value: Fraction) -> tuple[float, float]:
    """The two floats around the exact ``value`` (equal when it is one).

    Parameters
    ----------
    value : Fraction
        An exact rational number within the range of a double.
    """
    nearest = float(value)  # correctly rounded
    if Fraction(nearest) == value:
        return nearest, nearest
    if Fraction(nearest) < value:
        return nearest, math.nextafter(nearest, math.inf)
    return math.nextafter(nearest, -math.inf), nearest
