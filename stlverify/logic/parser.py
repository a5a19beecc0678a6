"""The text syntax of formulas.

Grammar (whitespace and ``# comments`` are ignored; keywords in quotes)::

    formula    := or
    or         := and   (("|" | "or")  and)*
    and        := until (("&" | "and") until)*
    until      := unary ( ("U" | "until") interval unary )?
    unary      := ("!" | "not") unary
                | ("F" | "eventually") interval unary
                | ("G" | "always") interval unary
                | atom
    atom       := "true" | NAME_OF_DEFINITION | "(" formula ")" | comparison
    interval   := "[" number "," number "]"            # 0 <= a <= b; b may be "inf"
    comparison := expr ("<" | "<=" | ">" | ">=") expr
    expr       := term (("+" | "-") term)*
    term       := factor (("*" | "/") factor)*
    factor     := "-" factor | power
    power      := primary [("^" | "**") factor]       # right-associative
    primary    := number ["deg"] | NAME ["[" int "]"] | "pi" | "[" number ("," number)* "]"
                | "norm" "(" expr ")" | "abs" "(" expr ")" | "deg" "(" expr ")"
                | FUNCTION "(" expr ")" | "(" expr ")"
    FUNCTION   := "sin" | "cos" | "tan" | "exp" | "log" | "sqrt" | "tanh" | "atan"

Comparisons become predicates:

* affine ``L >= R`` (or ``<``, ``<=``, ``>``) with scalar sides: ``h = L - R`` (or ``R - L``);
* ``norm(v) < r``: ball (``h = r - ||v||``); ``norm(v - w) < r`` with two components is a
  distance predicate; ``norm(v)^2 < r2``: squared ball; ``abs(s) < r``: band;
* ``norm(v) > r`` and ``abs(s) > r`` are the negations ``!(norm(v) < r)``, ``!(abs(s) < r)``;
* any other comparison of two scalar expressions (products of the state, powers, the
  functions above, ``abs`` inside a sum) is an expression predicate
  (:class:`~stlverify.logic.predicates.ExprPredicate`): ``3 - exp(-x) - y > 0``,
  ``(x - 2)^2 + (y - 1)^2 < 1``.  Its numbers are exact (``0.1`` is one tenth) until
  compiled code encloses them between two floats.

Strict and non-strict comparisons have the same robustness and print as ``<`` / ``>=``.
``45deg`` is ``45 * pi / 180`` and ``deg(e)`` is ``e * 180 / pi``.  Nothing is evaluated as
Python: the text is read by this grammar alone.
"""

from __future__ import annotations

import math
import re
import sys
from dataclasses import dataclass
from fractions import Fraction
from typing import Callable, Mapping

from ..core.errors import ParseError
from .formula import (
    AffineExpr, Always, And, Bounds, Component, Eventually, Formula, Not, Or, StateSpace,
    Term, TrueFormula, Until,
)
from .predicates import Affine, Ball, Band, ExprPredicate, SquaredBall
from ..symbolic import tree as ex

__all__ = ["parse", "parse_expression"]

_TOKEN = re.compile(
    r"""
    (?P<ws>\s+|\#[^\n]*)
  | (?P<num>(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?(?:deg(?![A-Za-z0-9_]))?)
  | (?P<name>[A-Za-z_][A-Za-z0-9_]*)
  | (?P<op><=|>=|&&|\|\||\*\*|[()\[\],&|!<>+\-*/^])
    """,
    re.VERBOSE,
)

_WORD_OPS = {"and": "&", "or": "|", "not": "!", "eventually": "F", "always": "G", "until": "U",
             "&&": "&", "||": "|", "**": "^"}


@dataclass(frozen=True, slots=True)
class _Tok:
    kind: str  # "num", "name", "op", "end"
    text: str
    pos: int


def _tokenize(text: str) -> list[_Tok]:
    toks: list[_Tok] = []
    pos = 0
    while pos < len(text):
        m = _TOKEN.match(text, pos)
        if m is None:
            raise ParseError(f"unexpected character {text[pos]!r}", text, pos)
        kind = m.lastgroup or "ws"
        if kind != "ws":
            word = m.group()
            if kind in ("name", "op") and word in _WORD_OPS:
                toks.append(_Tok("op", _WORD_OPS[word], pos))
            elif kind == "name" and word in ("F", "G", "U"):
                toks.append(_Tok("op", word, pos))
            else:
                toks.append(_Tok(kind, word, pos))
        pos = m.end()
    toks.append(_Tok("end", "", len(text)))
    return toks


# -- expression values during parsing ---------------------------------------------------
@dataclass(frozen=True, slots=True)
class _Lin:
    """A vector affine expression: {(component, index): coef} and an offset; ``tree`` is
    the same expression as an exact scalar tree (:mod:`stlverify.symbolic.tree`) when it has
    one coordinate, ``None`` for a vector."""

    coefs: tuple[tuple[tuple[Component, int | None], float], ...]
    offset: tuple[float, ...]
    tree: ex.Node | None = None

    @property
    def dim(self) -> int:
        return len(self.offset)

    @property
    def constant(self) -> bool:
        return all(c == 0.0 for _, c in self.coefs)

    def scaled(self, k: float, tree: ex.Node | None) -> "_Lin":
        """This expression times ``k``, whose exact tree (the product or quotient as written,
        so that printing and parsing it again gives the same tree) is ``tree``."""
        return _Lin(tuple((key, c * k) for key, c in self.coefs), tuple(o * k for o in self.offset), tree)

    def plus(self, other: "_Lin", sign: float = 1.0) -> "_Lin":
        merged: dict[tuple[Component, int | None], float] = dict(self.coefs)
        for key, c in other.coefs:
            merged[key] = merged.get(key, 0.0) + sign * c
        tree = None
        if self.tree is not None and other.tree is not None:
            tree = ex.add(self.tree, other.tree) if sign > 0 else ex.sub(self.tree, other.tree)
        return _Lin(tuple(merged.items()), tuple(a + sign * b for a, b in zip(self.offset, other.offset)), tree)

    def negated(self) -> "_Lin":
        return _Lin(tuple((key, -c) for key, c in self.coefs), tuple(-o for o in self.offset),
                    ex.neg(self.tree) if self.tree is not None else None)

    def degrees(self) -> "_Lin":
        """``deg(self)``: this expression (in radians) times ``180 / pi``."""
        k = 180.0 / math.pi
        tree = ex.div(ex.mul(self.tree, ex.number(180)), ex.Pi()) if self.tree is not None else None
        return _Lin(tuple((key, c * k) for key, c in self.coefs), tuple(o * k for o in self.offset), tree)

    def to_expr(self, n: int) -> AffineExpr:
        terms = tuple(Term(c, comp, idx) for (comp, idx), c in self.coefs if c != 0.0)
        return AffineExpr(terms, tuple(o + 0.0 for o in self.offset), n)


#: the largest finite double, as an exact number
_LARGEST = Fraction(sys.float_info.max)


def _exact(op: Callable[[ex.Node, ex.Node], ex.Node], v: _Lin, w: _Lin) -> ex.Node | None:
    """``op(v, w)`` on the exact trees, where both have one."""
    return op(v.tree, w.tree) if v.tree is not None and w.tree is not None else None


@dataclass(frozen=True, slots=True)
class _Norm:
    inner: _Lin
    squared: bool = False


@dataclass(frozen=True, slots=True)
class _Abs:
    inner: _Lin


@dataclass(frozen=True, slots=True)
class _Tree:
    """A scalar expression that is not of the affine, norm or abs forms: an exact tree."""

    node: ex.Node


_Val = _Lin | _Norm | _Abs | _Tree

#: the functions of the expression syntax besides ``abs`` (which is also the band's form)
_CALLS = tuple(f for f in ex.FUNCTIONS if f != "abs")
#: the names that denote the constant pi
_PI = "pi"


class _Parser:
    def __init__(self, text: str, space: StateSpace, definitions: Mapping[str, Formula],
                 params: Mapping[str, Fraction] | None = None) -> None:
        self.text = text
        self.space = space
        self.defs = definitions
        self.params = params or {}
        self.toks = _tokenize(text)
        self.i = 0

    # -- helpers ------------------------------------------------------------------------
    @property
    def tok(self) -> _Tok:
        return self.toks[self.i]

    def error(self, message: str, tok: _Tok | None = None) -> ParseError:
        t = tok or self.tok
        return ParseError(message, self.text, t.pos)

    def found(self) -> str:
        t = self.tok
        return "end of text" if t.kind == "end" else repr(t.text)

    def accept(self, text: str) -> bool:
        if self.tok.kind == "op" and self.tok.text == text:
            self.i += 1
            return True
        return False

    def expect(self, text: str, what: str) -> _Tok:
        t = self.tok
        if not self.accept(text):
            raise self.error(f"expected {what}, found {self.found()}")
        return t

    def number(self, *, allow_inf: bool = False) -> float:
        t = self.tok
        sign = 1.0
        if self.accept("-"):
            sign = -1.0
        t2 = self.tok
        if t2.kind == "num":
            self.i += 1
            return sign * self.num(t2)
        if allow_inf and t2.kind == "name" and t2.text == "inf":
            self.i += 1
            return sign * math.inf
        raise self.error(f"expected a number, found {self.found()}", t)

    def num(self, t: _Tok) -> float:
        try:
            return _num_value(t.text)
        except ValueError:
            raise self.error(f"the number {t.text} is too large for a double; use a smaller value", t) from None

    # -- formulas -----------------------------------------------------------------------
    def parse(self) -> Formula:
        if self.tok.kind == "end":
            raise self.error("empty formula: write a formula such as F[0,10](x >= 1)")
        f = self.or_()
        if self.tok.kind != "end":
            raise self.error(f"unexpected {self.found()} after a complete formula; join formulas with & or |")
        return f

    def _nary(self, op: str, sub: Callable[[], Formula], node: type) -> Formula:
        first = sub()
        args = [first]
        while self.accept(op):
            args.append(sub())
        return first if len(args) == 1 else node(tuple(args))

    def or_(self) -> Formula:
        return self._nary("|", self.and_, Or)

    def and_(self) -> Formula:
        return self._nary("&", self.until, And)

    def until(self) -> Formula:
        left = self.unary()
        if self.accept("U"):
            bounds = self.interval("U")
            right = self.unary()
            if self.tok.kind == "op" and self.tok.text == "U":
                raise self.error("until is not associative: add parentheses, e.g. (a U[0,1] b) U[0,1] c")
            return Until(left, bounds, right)
        return left

    def unary(self) -> Formula:
        if self.accept("!"):
            return Not(self.unary())
        for op, node in (("F", Eventually), ("G", Always)):
            if self.accept(op):
                bounds = self.interval(op)
                return node(bounds, self.unary())
        return self.atom()

    def interval(self, op: str) -> Bounds:
        start = self.tok
        self.expect("[", f"a time interval [a,b] after {op}")
        a = self.number(allow_inf=True)
        self.expect(",", "',' between the interval's bounds")
        b = self.number(allow_inf=True)
        self.expect("]", "']' closing the time interval")
        if not math.isfinite(a) or a < 0:
            raise self.error(f"interval [{a:g},{b:g}] starts at {a:g}; the lower bound must be finite and >= 0", start)
        if b < a:
            raise self.error(f"interval [{a:g},{b:g}] has b < a; write [{b:g},{a:g}] or fix the bounds", start)
        return Bounds(a, b)

    def atom(self) -> Formula:
        t = self.tok
        if t.kind == "name" and t.text == "true":
            self.i += 1
            return TrueFormula()
        if t.kind == "name" and t.text in self.defs:
            self.i += 1
            return self.defs[t.text]
        if t.kind == "op" and t.text == "(":
            start = self.i
            try:
                return self.comparison()
            except ParseError as first:
                cmp_stop = self.i
                self.i = start + 1
                try:
                    f = self.or_()
                    self.expect(")", "')' closing the parenthesis")
                    return f
                except ParseError as second:
                    raise first if first.position > second.position or cmp_stop > self.i else second
        return self.comparison()

    def comparison(self) -> Formula:
        start = self.tok
        left = self.expr()
        rel = self.tok
        if not (rel.kind == "op" and rel.text in ("<", "<=", ">", ">=")):
            if isinstance(left, _Lin) and not left.constant:
                raise self.error(f"expected a comparison (<, <=, >, >=) after the expression, found {self.found()}")
            raise self.error(f"expected a formula, found {start.text!r}" if start.kind != "end"
                             else "expected a formula, found end of text", start)
        self.i += 1
        right = self.expr()
        return self.predicate(left, rel, right, start)

    def predicate(self, left: _Val, rel: _Tok, right: _Val, start: _Tok) -> Formula:
        greater = rel.text in (">", ">=")
        n = self.space.dim
        if isinstance(left, _Lin) and isinstance(right, _Lin):
            if left.dim != right.dim:
                raise self.error(f"dimension mismatch: {left.dim} and {right.dim} components on either side of "
                                 f"{rel.text!r}; compare one coordinate such as p[0], or norm(...)", rel)
            diff = left.plus(right, -1.0) if greater else right.plus(left, -1.0)
            if diff.dim != 1:
                raise self.error(
                    f"comparison of {diff.dim}-vectors: compare norm(...) of a vector or one coordinate such as p[0]", rel)
            if diff.constant:
                raise self.error("comparison of constants only: a predicate must depend on the state", start)
            if not all(math.isfinite(c) for _, c in diff.coefs) or not all(math.isfinite(o) for o in diff.offset):
                raise self.error("a coefficient of this affine predicate is beyond the range of a double (as written "
                                 "or multiplied out); scale the predicate", start)
            return Affine(diff.to_expr(n))
        if isinstance(left, _Tree) or isinstance(right, _Tree) or self._abs_against_state(left, right):
            return self.expression_predicate(left, rel, right, start)
        # norm / abs on one side, a constant on the other
        if isinstance(left, _Lin):
            left, right, greater = right, left, not greater
        assert isinstance(left, (_Norm, _Abs))  # the other side is known non-linear here
        if not (isinstance(right, _Lin) and right.constant and right.dim == 1):
            raise self.error(
                "norm(...) must stand alone on one side of a comparison, "
                "against a constant, e.g. norm(p - [1,2]) < 3", rel)
        bound = right.offset[0]
        if not math.isfinite(bound):
            raise self.error("the bound of this predicate is beyond the range of a double (as written or "
                             "multiplied out); write a finite number", rel)
        if bound <= 0:
            raise self.error(f"the radius {bound:g} must be positive: no state satisfies a comparison against it", rel)
        if isinstance(left, _Norm):
            pred: Formula = (SquaredBall(left.inner.to_expr(n), bound) if left.squared
                             else Ball(left.inner.to_expr(n), bound))
        else:
            if left.inner.dim != 1:
                raise self.error("abs(...) takes a scalar; use norm(...) for vectors", start)
            pred = Band(left.inner.to_expr(n), bound)
        return Not(pred) if greater else pred

    @staticmethod
    def _abs_against_state(left: _Val, right: _Val) -> bool:
        """``abs(s) REL e`` with a state-dependent scalar ``e`` (either way round): not a band,
        an expression predicate."""
        for a, b in ((left, right), (right, left)):
            if isinstance(a, _Abs) and a.inner.dim == 1 and isinstance(b, _Lin) and b.dim == 1 and not b.constant:
                return True
        return False

    def expression_predicate(self, left: _Val, rel: _Tok, right: _Val, start: _Tok) -> Formula:
        """``L REL R`` of two scalar expressions, one of them not affine."""
        lt, rt = self.in_range(self.tree_of(left, rel), start), self.in_range(self.tree_of(right, rel), start)
        if lt.constant and rt.constant:
            raise self.error("comparison of constants only: a predicate must depend on the state", start)
        return ExprPredicate(lt, rt, rel.text in (">", ">="), self.space.dim)

    def in_range(self, node: ex.Node, at: _Tok) -> ex.Node:
        """``node``, or a located error where a number in it (as written, or folded from the
        numbers as written) is beyond the range of a double."""
        for n in node.walk():
            if isinstance(n, ex.Num) and abs(n.value) > _LARGEST:
                digits = len(str(abs(n.value.numerator) // n.value.denominator)) - 1
                raise self.error(f"a number of about 1e{digits} (as written or multiplied out) is beyond the range "
                                 "of a double; scale the expression", at)
            if isinstance(n, ex.Pow) and n.constant:  # a power too long to fold, as 10^400
                import mpmath

                try:
                    value = abs(ex.evaluate(n, (), ex.mpmath_backend()))
                except (ArithmeticError, ValueError):  # as 0^(-1): the enclosures refuse it where it is used
                    continue
                if mpmath.isfinite(value) and value > float(_LARGEST):
                    raise self.error(f"the number {n} is about 1e{int(mpmath.floor(mpmath.log10(value)))}, beyond the "
                                     "range of a double; scale the expression", at)
        return node

    def tree_of(self, v: _Val, at: _Tok) -> ex.Node:
        """The exact scalar tree of a value, or a located error saying why it has none."""
        if isinstance(v, _Tree):
            return v.node
        if isinstance(v, _Abs):
            return ex.call("abs", self.tree_of(v.inner, at))
        if isinstance(v, _Norm):
            raise self.error("norm(...) may only stand alone against a constant (a ball); inside an expression "
                             "write the sum of squares, e.g. sqrt((x - 1)^2 + (y - 2)^2)", at)
        if v.tree is None:
            raise self.error(f"a {v.dim}-vector inside an expression: expressions are scalar; index the component, "
                             "e.g. p[0], or compare norm(...) of the vector", at)
        return v.tree

    # -- expressions ----------------------------------------------------------------------
    def expr(self) -> _Val:
        v = self.term()
        while self.tok.kind == "op" and self.tok.text in ("+", "-"):
            op = self.tok
            self.i += 1
            w = self.term()
            v = self.add(v, w, op, -1.0 if op.text == "-" else 1.0)
        return v

    def add(self, v: _Val, w: _Val, op: _Tok, sign: float) -> _Val:
        if isinstance(v, _Lin) and isinstance(w, _Lin):
            if v.dim != w.dim:
                raise self.error(f"dimension mismatch: {v.dim} and {w.dim} components on either side of {op.text!r}", op)
            return v.plus(w, sign)
        a, b = self.tree_of(v, op), self.tree_of(w, op)
        return _Tree(ex.add(a, b) if sign > 0 else ex.sub(a, b))

    def term(self) -> _Val:
        v = self.factor()
        while self.tok.kind == "op" and self.tok.text in ("*", "/"):
            op = self.tok
            self.i += 1
            w = self.factor()
            v = self.product(v, w, op)
        return v

    def product(self, v: _Val, w: _Val, op: _Tok) -> _Val:
        """``v * w`` or ``v / w``: affine while one side is a scalar constant (a division by
        a constant), an expression otherwise."""
        if any(isinstance(a, _Norm) and isinstance(b, _Lin) and b.constant for a, b in ((v, w), (w, v))):
            raise self.error("norm(...) cannot be scaled; scale the radius instead", op)
        if isinstance(v, _Lin) and isinstance(w, _Lin):
            if op.text == "/":
                if w.constant and w.dim == 1:
                    if w.offset[0] == 0.0:
                        raise self.error("division by zero", op)
                    return v.scaled(1.0 / w.offset[0], _exact(ex.div, v, w))
            elif v.constant and v.dim == 1:
                return w.scaled(v.offset[0], _exact(ex.mul, v, w))
            elif w.constant and w.dim == 1:
                return v.scaled(w.offset[0], _exact(ex.mul, v, w))
        a, b = self.tree_of(v, op), self.tree_of(w, op)
        if op.text == "/" and isinstance(b, ex.Num) and b.value == 0:
            raise self.error("division by zero", op)
        return _Tree(ex.mul(a, b) if op.text == "*" else ex.div(a, b))

    def factor(self) -> _Val:
        if self.accept("-"):
            minus = self.toks[self.i - 1]
            v = self.factor()
            if isinstance(v, _Lin):
                return v.negated()
            if isinstance(v, _Norm):
                raise self.error("-norm(...) is not supported: move it to the other side", minus)
            return _Tree(ex.neg(self.tree_of(v, minus)))
        return self.power()

    def power(self) -> _Val:
        v = self.primary()
        if not (self.tok.kind == "op" and self.tok.text == "^"):
            return v
        op = self.tok
        self.i += 1
        p = self.tok
        if isinstance(v, _Norm) and not v.squared and p.kind == "num" and p.text in ("2", "2.0", "2."):
            self.i += 1  # norm(v)^2: the squared ball
            if self.tok.kind == "op" and self.tok.text == "^":
                raise self.error("norm(...)^2 cannot be raised again", self.tok)
            return _Norm(v.inner, squared=True)
        exponent = self.factor()
        base = self.tree_of(v, op)
        return _Tree(ex.power(base, self.tree_of(exponent, op)))

    def exact(self, t: _Tok) -> ex.Node:
        """The exact tree of a number token (``45deg`` is ``45 * pi / 180``)."""
        if t.text.endswith("deg"):
            return ex.div(ex.mul(ex.Num(Fraction(t.text[:-3])), ex.Pi()), ex.number(180))
        return ex.Num(Fraction(t.text))

    def primary(self) -> _Val:
        t = self.tok
        if t.kind == "num":
            self.i += 1
            return _Lin((), (self.num(t),), self.exact(t))
        if t.kind == "op" and t.text == "[":
            self.i += 1
            vals = [self.number()]
            while self.accept(","):
                vals.append(self.number())
            self.expect("]", "']' closing the vector")
            return _Lin((), tuple(vals))  # a vector of numbers: no scalar tree, even of one entry
        if t.kind == "op" and t.text == "(":
            self.i += 1
            v = self.expr()
            self.expect(")", "')' closing the parenthesis")
            return v
        if t.kind == "name" and t.text in ("norm", "abs", "deg"):
            self.i += 1
            self.expect("(", f"'(' after {t.text}")
            inner = self.expr()
            self.expect(")", f"')' closing {t.text}(...)")
            if isinstance(inner, _Tree) or (isinstance(inner, _Abs) and t.text != "norm"):
                if t.text == "norm":
                    raise self.error("norm(...) must contain an affine expression", t)
                node = self.tree_of(inner, t)
                if t.text == "abs":
                    return _Tree(ex.call("abs", node))
                return _Tree(ex.div(ex.mul(node, ex.number(180)), ex.Pi()))
            if not isinstance(inner, _Lin):
                raise self.error(f"{t.text}(...) must contain an affine expression", t)
            if t.text == "norm":
                return _Norm(inner)
            if t.text == "abs":
                return _Abs(inner)
            return inner.degrees()
        if t.kind == "name" and t.text in _CALLS and self.toks[self.i + 1].kind == "op" and self.toks[self.i + 1].text == "(":
            self.i += 1
            self.expect("(", f"'(' after {t.text}")
            inner = self.expr()
            self.expect(")", f"')' closing {t.text}(...)")
            return _Tree(ex.call(t.text, self.tree_of(inner, t)))
        if t.kind == "name" and t.text == _PI and t.text not in self.params and t.text not in self.space:
            self.i += 1  # the constant, unless a parameter or a state component has the name
            return _Lin((), (math.pi,), ex.Pi())
        if t.kind == "name" and t.text in self.params:
            self.i += 1
            value = self.params[t.text]
            return _Lin((), (float(value),), ex.Num(value, t.text))
        if t.kind == "name":
            if t.text not in self.space:
                known = ", ".join(self.space.names)
                defs = f"; definitions: {', '.join(self.defs)}" if self.defs else ""
                params = f"; parameters: {', '.join(self.params)}" if self.params else ""
                hint = f"; {t.text}(...) is a function: write it with its argument" if t.text in _CALLS else ""
                raise self.error(f"unknown name {t.text!r}; the state has {known}{defs}{params}{hint}")
            comp = self.space[t.text]
            self.i += 1
            if self.accept("["):
                it = self.tok
                if it.kind != "num" or not it.text.isdigit():
                    raise self.error("expected a coordinate index (0, 1, ...)", it)
                idx = int(it.text)
                if idx >= comp.dim:
                    raise self.error(f"index {idx} out of range: {comp.name} has {comp.dim} coordinate(s), 0 to {comp.dim - 1}", it)
                self.i += 1
                self.expect("]", "']' closing the index")
                return _Lin((((comp, idx), 1.0),), (0.0,), ex.Var(comp.start + idx, f"{comp.name}[{idx}]"))
            tree = ex.Var(comp.start, comp.name) if comp.dim == 1 else None
            return _Lin((((comp, None), 1.0),), (0.0,) * comp.dim, tree)
        raise self.error(f"expected a number, a state component or norm/abs(...), found {self.found()}")


def _num_value(text: str) -> float:
    v = float(text[:-3]) * math.pi / 180.0 if text.endswith("deg") else float(text)
    if not math.isfinite(v):
        raise ValueError(text)
    return v


def parse(text: str, space: StateSpace, *, definitions: Mapping[str, Formula] | None = None,
          where: str = "") -> Formula:
    """Parse formula text over the named components of ``space``.

    Parameters
    ----------
    text : str
        Formula in the syntax documented in this module.
    space : StateSpace
        The named state components the text may refer to.
    definitions : mapping of str to Formula, optional
        Named sub-formulas that the text may use as atoms.
    where : str, optional
        Where the text came from, prefixed to error messages.

    Raises
    ------
    ParseError
        With line, column and a caret under the offending token.
    """
    if not isinstance(text, str):
        raise ParseError(f"a formula must be text, got {type(text).__name__}", "", 0, where=where)
    try:
        return _Parser(text, space, definitions or {}).parse()
    except ParseError as e:
        raise e.located(where) if where else e
    except RecursionError:
        raise ParseError("formula nested too deeply", text, 0, where=where) from None


def parse_expression(text: str, space: StateSpace, *, params: Mapping[str, Fraction] | None = None,
                     where: str = "") -> ex.Node:
    """Parse one scalar expression (a plant's ``f`` or ``g`` entry) into an exact tree.

    The syntax is the ``expr`` rule of this module's grammar: numbers, the names of
    ``space``'s components (``p1[0]``, ``th1``), ``pi``, the names of ``params``, ``+ - * /``,
    ``^`` and ``**``, and the functions ``sin cos tan exp log sqrt tanh atan abs``.  Nothing
    is evaluated: the text is read by the grammar alone.

    Parameters
    ----------
    text : str
        The expression.
    space : StateSpace
        The components the expression may read; a coordinate's ``Var.index`` is its index
        in this space.
    params : mapping of str to Fraction, optional
        Named constants, exact.
    where : str, optional
        Where the text came from, prefixed to error messages.

    Raises
    ------
    ParseError
        With line, column and a caret under the offending token.
    """
    if not isinstance(text, str):
        raise ParseError(f"an expression must be text, got {type(text).__name__}", "", 0, where=where)
    clash = sorted(set(params or {}) & set(space.names))
    if clash:
        raise ParseError(f"the parameter name(s) {', '.join(clash)} are also state components; rename them",
                         text, 0, where=where)
    try:
        parser = _Parser(text, space, {}, params)
        if parser.tok.kind == "end":
            raise parser.error("empty expression: write a number or an expression such as 0.5*cos(th)")
        start = parser.tok
        v = parser.expr()
        if parser.tok.kind != "end":
            raise parser.error(f"unexpected {parser.found()} after a complete expression")
        return parser.in_range(parser.tree_of(v, start), start)
    except ParseError as e:
        raise e.located(where) if where else e
    except RecursionError:
        raise ParseError("expression nested too deeply", text, 0, where=where) from None

