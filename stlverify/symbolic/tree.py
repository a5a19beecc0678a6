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
           "neg", "power", "call", "number", "shape", "Shape", "decimal_text", "enclose_fraction", "evaluate",
           "mpmath_backend", "substitute", "parameters", "from_sympy", "real_functions", "slot_key"]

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
    """An exact rational number; ``name`` is the parameter it came from (``R``), if any: a
    named number prints as its name, is never folded into another, and can be given another
    value (:func:`substitute`)."""

    value: Fraction
    name: str = ""

    def _text(self) -> tuple[str, int]:
        if self.name:
            return self.name, _ATOM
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
        # the grammar is left-associative: a right operand of the same precedence keeps its
        # parentheses, a + (b + c), a * (b * c), a - (b + c) (in floats none of them is associative)
        right = rt if rp > prec and rp != _UNARY else f"({rt})"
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

        e = self.exponent
        even = isinstance(e, Num) and not e.name and e.value.denominator == 1 and e.value.numerator % 2 == 0
        if even and isinstance(self.base, Call) and self.base.fn == "abs":
            # |u|^k = u^k for even k, and u^k is smooth where |u| has a kink: through RealSign
            # the second derivative of |u|^2 would read sign(0)^2 = 0 at u = 0, not 2
            base = self.base.arg.to_sympy(var, num)
        else:
            base = self.base.to_sympy(var, num)  # the base first: numbers are met in the order shape() numbers them
        if isinstance(e, Num) and not e.name and e.value.denominator == 1:
            return base ** sympy.Integer(e.value.numerator)  # an integer exponent stays literal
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
        if self.fn == "abs" and (a.is_nonnegative or a.is_nonpositive):
            # |u| of a u of one sign (y^2, exp(y)) is u or -u: smooth where sign(u) would read
            # sign(0) = 0 at u's zeros and lose the curvature there (d2/dy2 |y^2| is 2 at y = 0)
            return a if a.is_nonnegative else -a
        fn = {"sin": sympy.sin, "cos": sympy.cos, "tan": sympy.tan, "exp": sympy.exp, "log": sympy.log,
              "sqrt": sympy.sqrt, "tanh": sympy.tanh, "atan": sympy.atan, "abs": real_functions()[0]}[self.fn]
        return fn(a)


_REAL: tuple[Any, Any] | None = None


def real_functions() -> tuple[Any, Any]:
    """``(RealAbs, RealSign)``: sympy functions of a real argument, whatever sympy can prove
    of it.  sympy's own ``Abs`` of an argument it cannot prove real (``log(c + x^2)`` with a
    number slot ``c``, which could be negative) differentiates into complex parts (``re``,
    ``atan2``, unevaluated derivatives); the expressions here are real wherever they are
    defined (the generated code refuses the rest), so ``abs`` is ``RealAbs`` with
    ``d/du RealAbs(u) = RealSign(u)`` and ``d/du RealSign(u) = 2 DiracDelta(u)``."""
    global _REAL
    if _REAL is None:
        import sympy

        class RealAbs(sympy.Function):
            is_real = True
            is_extended_nonnegative = True

            def fdiff(self, argindex: int = 1) -> Any:
                return RealSign(self.args[0])

        class RealSign(sympy.Function):
            is_real = True

            def fdiff(self, argindex: int = 1) -> Any:
                return 2 * sympy.DiracDelta(self.args[0])

        _REAL = (RealAbs, RealSign)
    return _REAL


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
    """Both operands' values where both are unnamed numbers (a parameter stays itself)."""
    if isinstance(a, Num) and isinstance(b, Num) and not a.name and not b.name:
        return a.value, b.value
    return None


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
    """``-a``, folded for an unnamed number.

    Parameters
    ----------
    a : Node
        The operand.
    """
    return Num(-a.value) if isinstance(a, Num) and not a.name else Neg(a)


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
    if fn == "abs" and isinstance(a, Num) and not a.name:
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


def slot_key(node: Num) -> tuple[str, Fraction]:
    """Which slot a number takes: a parameter one per name, any other number one per value,
    so every occurrence of ``R`` (or of ``3``) is one symbol for sympy, which can then take
    it out as a common factor (``R/(3 L) (u0 + u1 + u2)``).

    Parameters
    ----------
    node : Num
        The number.
    """
    return (node.name, Fraction(0)) if node.name else ("", node.value)


def shape(trees: tuple[Node, ...], variables: tuple[int, ...] | None = None) -> Shape:
    """The common shape of ``trees`` (read in order): every number a slot (one per parameter
    name, one per value for the rest, :func:`slot_key`), but an integer exponent, which stays
    literal (it decides the algebra); the coordinates numbered by their place in
    ``variables`` (default: those the trees read, sorted).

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
    keys: dict[tuple[str, Fraction], int] = {}

    def text(node: Node) -> str:
        match node:
            case Num():
                k = keys.setdefault(slot_key(node), len(keys))
                if k == len(slots):
                    slots.append(node.value)
                return f"#{k}"
            case Pi():
                return "pi"
            case Var(index=i):
                return f"${place[i]}"
            case Neg(arg=a):
                return f"(-{text(a)})"
            case BinOp(op=op, left=a, right=b):
                return f"({text(a)}{op}{text(b)})"
            case Pow(base=a, exponent=Num(value=v, name="")) if v.denominator == 1:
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


def evaluate(node: Node, values: Any, backend: dict[str, Callable[..., Any]]) -> Any:
    """The tree's value in another number system: ``values[i]`` for coordinate ``i``, and
    ``backend`` for the rest: ``"number"`` (a Fraction to a number), ``"pi"`` (no argument),
    ``"pow"`` and each name of :data:`FUNCTIONS`.  With mpmath (:func:`mpmath_backend`) it is
    the high-precision reference of the certificate recheck; with python-flint's arb balls
    the tests' oracle of the generated enclosures.

    Parameters
    ----------
    node : Node
        The tree.
    values : indexable
        The coordinates' values, by index.
    backend : dict of str to callable
        The number system's operations.
    """
    match node:
        case Num(value=v):
            return backend["number"](v)
        case Pi():
            return backend["pi"]()
        case Var(index=i):
            return values[i]
        case Neg(arg=a):
            return -evaluate(a, values, backend)
        case BinOp(op=op, left=a, right=b):
            u, w = evaluate(a, values, backend), evaluate(b, values, backend)
            if op == "+":
                return u + w
            if op == "-":
                return u - w
            return u * w if op == "*" else u / w
        case Pow(base=a, exponent=Num(value=v)) if v.denominator == 1:
            return backend["pow"](evaluate(a, values, backend), int(v.numerator))
        case Pow(base=a, exponent=b):
            return backend["pow"](evaluate(a, values, backend), evaluate(b, values, backend))
        case Call(fn=fn, arg=a):
            return backend[fn](evaluate(a, values, backend))
    raise TypeError(f"unknown expression node {type(node).__name__}")  # pragma: no cover


def mpmath_backend() -> dict[str, Callable[..., Any]]:
    """:func:`evaluate`'s operations in mpmath, at its current precision."""
    import mpmath

    out: dict[str, Callable[..., Any]] = {fn: getattr(mpmath, fn) for fn in FUNCTIONS if fn != "abs"}
    out.update(number=lambda v: mpmath.mpf(v.numerator) / v.denominator, pi=lambda: +mpmath.pi,
               abs=abs, pow=lambda a, b: a ** b)
    return out


def parameters(node: Node) -> dict[str, Fraction]:
    """The named numbers (parameters) of a tree and their values.

    Parameters
    ----------
    node : Node
        The tree.
    """
    return {n.name: n.value for n in node.walk() if isinstance(n, Num) and n.name}


def substitute(node: Node, values: dict[str, Fraction]) -> Node:
    """The tree with its parameters named in ``values`` given those values (the rest as they are).

    Parameters
    ----------
    node : Node
        The tree.
    values : dict of str to Fraction
        New values by parameter name.
    """
    match node:
        case Num(name=name) if name in values:
            return Num(Fraction(values[name]), name)
        case Neg(arg=a):
            return Neg(substitute(a, values))
        case BinOp(op=op, left=a, right=b):
            return BinOp(op, substitute(a, values), substitute(b, values))
        case Pow(base=a, exponent=b):
            return Pow(substitute(a, values), substitute(b, values))
        case Call(fn=fn, arg=a):
            return Call(fn, substitute(a, values))
    return node


def from_sympy(expr: Any, variables: dict[str, tuple[int, str]], params: dict[str, Fraction] | None = None) -> Node:
    """A tree from a sympy expression, built node by node (nothing is parsed or evaluated as
    text): a symbol is the coordinate ``variables[name] = (index, label)`` or the parameter
    ``params[name]``; Integers and Rationals are exact, a Float is its double's exact value
    (write ``Rational('0.1')`` for a decimal), ``pi`` is pi; ``+ - * / ^``, ``sqrt`` and the
    functions of :data:`FUNCTIONS` (``Abs`` for ``abs``).

    Parameters
    ----------
    expr : sympy.Expr
        The expression.
    variables : dict of str to (int, str)
        The symbols that are coordinates: their index and the label messages print.
    params : dict of str to Fraction, optional
        The symbols that are named constants.

    Raises
    ------
    ValueError
        For a symbol that is neither, or a node with no counterpart here (naming it).
    """
    import sympy

    params = params or {}

    def walk(e: Any) -> Node:
        if isinstance(e, sympy.Symbol):
            if e.name in variables:
                i, label = variables[e.name]
                return Var(i, label)
            if e.name in params:
                return Num(Fraction(params[e.name]), e.name)
            raise ValueError(f"the symbol {e.name!r} is neither a state coordinate ({', '.join(variables)}) "
                             f"nor a parameter{' (' + ', '.join(params) + ')' if params else ''}")
        if e is sympy.pi:
            return Pi()
        if isinstance(e, sympy.Integer):
            return number(int(e))
        if isinstance(e, sympy.Rational):
            return Num(Fraction(int(e.p), int(e.q)))
        if isinstance(e, sympy.Float):
            return Num(Fraction(float(e)))
        if isinstance(e, sympy.Add):
            args = [walk(a) for a in e.args]
            out = args[0]
            for a in args[1:]:
                out = add(out, a)
            return out
        if isinstance(e, sympy.Mul):
            args = list(e.args)
            if args[0] == -1:
                return neg(walk(sympy.Mul(*args[1:])))
            out = walk(args[0])
            for a in args[1:]:
                out = mul(out, walk(a))
            return out
        if isinstance(e, sympy.Pow):
            base, expo = e.args
            if expo == sympy.Rational(1, 2):
                return call("sqrt", walk(base))
            return power(walk(base), walk(expo))
        names = {"sin": "sin", "cos": "cos", "tan": "tan", "exp": "exp", "log": "log", "tanh": "tanh",
                 "atan": "atan", "Abs": "abs", "RealAbs": "abs"}
        fn = type(e).__name__
        if fn in names and len(e.args) == 1:
            return call(names[fn], walk(e.args[0]))
        raise ValueError(f"{e}: a sympy {fn} has no counterpart in stlverify's expressions (they have + - * / ^, "
                         f"{', '.join(FUNCTIONS)})")

    if isinstance(expr, bool) or not isinstance(expr, (int, float, sympy.Basic)):
        raise ValueError(f"expected a sympy expression or a number, got {type(expr).__name__}")
    if isinstance(expr, (int, float)):
        expr = sympy.Integer(expr) if isinstance(expr, int) else sympy.Float(expr)
    return walk(expr)

