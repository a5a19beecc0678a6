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
    expr       := ["-"] term (("+" | "-") term)*
    term       := factor (("*" | "/") factor)*         # one side of * must be constant
    factor     := "-" factor | primary ["^" "2"]        # ^2 only after norm(...)
    primary    := number ["deg"] | NAME ["[" int "]"] | "[" number ("," number)* "]"
                | "norm" "(" expr ")" | "abs" "(" expr ")" | "deg" "(" expr ")"
                | "(" expr ")"

Comparisons become predicates:

* affine ``L >= R`` (or ``<``, ``<=``, ``>``) with scalar sides: ``h = L - R`` (or ``R - L``);
* ``norm(v) < r``: ball (``h = r - ||v||``); ``norm(v - w) < r`` with two components is a
  distance predicate; ``norm(v)^2 < r2``: squared ball; ``abs(s) < r``: band;
* ``norm(v) > r`` and ``abs(s) > r`` are the negations ``!(norm(v) < r)``, ``!(abs(s) < r)``.

Strict and non-strict comparisons have the same robustness and print as ``<`` / ``>=``.
``45deg`` is ``45 * pi / 180`` and ``deg(e)`` is ``e * 180 / pi``.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from typing import Callable, Mapping

from ..core.errors import ParseError
from .formula import (
    AffineExpr, Always, And, Bounds, Component, Eventually, Formula, Not, Or, StateSpace,
    Term, TrueFormula, Until,
)
from .predicates import Affine, Ball, Band, SquaredBall

__all__ = ["parse"]

_TOKEN = re.compile(
    r"""
    (?P<ws>\s+|\#[^\n]*)
  | (?P<num>(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?(?:deg(?![A-Za-z0-9_]))?)
  | (?P<name>[A-Za-z_][A-Za-z0-9_]*)
  | (?P<op><=|>=|&&|\|\||[()\[\],&|!<>+\-*/^])
    """,
    re.VERBOSE,
)

_WORD_OPS = {"and": "&", "or": "|", "not": "!", "eventually": "F", "always": "G", "until": "U",
             "&&": "&", "||": "|"}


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
    """A vector affine expression: {(component, index): coef} and an offset."""

    coefs: tuple[tuple[tuple[Component, int | None], float], ...]
    offset: tuple[float, ...]

    @property
    def dim(self) -> int:
        return len(self.offset)

    @property
    def constant(self) -> bool:
        return all(c == 0.0 for _, c in self.coefs)

    def scaled(self, k: float) -> "_Lin":
        return _Lin(tuple((key, c * k) for key, c in self.coefs), tuple(o * k for o in self.offset))

    def plus(self, other: "_Lin") -> "_Lin":
        merged: dict[tuple[Component, int | None], float] = dict(self.coefs)
        for key, c in other.coefs:
            merged[key] = merged.get(key, 0.0) + c
        return _Lin(tuple(merged.items()), tuple(a + b for a, b in zip(self.offset, other.offset)))

    def to_expr(self, n: int) -> AffineExpr:
        terms = tuple(Term(c, comp, idx) for (comp, idx), c in self.coefs if c != 0.0)
        return AffineExpr(terms, tuple(o + 0.0 for o in self.offset), n)


@dataclass(frozen=True, slots=True)
class _Norm:
    inner: _Lin
    squared: bool = False


@dataclass(frozen=True, slots=True)
class _Abs:
    inner: _Lin


_Val = _Lin | _Norm | _Abs


class _Parser:
    def __init__(self, text: str, space: StateSpace, definitions: Mapping[str, Formula]) -> None:
        self.text = text
        self.space = space
        self.defs = definitions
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
            diff = left.plus(right.scaled(-1.0)) if greater else right.plus(left.scaled(-1.0))
            if diff.dim != 1:
                raise self.error(
                    f"comparison of {diff.dim}-vectors: compare norm(...) of a vector or one coordinate such as p[0]", rel)
            if diff.constant:
                raise self.error("comparison of constants only: a predicate must depend on the state", start)
            return Affine(diff.to_expr(n))
        # norm / abs on one side, a constant on the other
        if isinstance(left, _Lin):
            left, right, greater = right, left, not greater
        assert isinstance(left, (_Norm, _Abs))  # the other side is known non-linear here
        if not (isinstance(right, _Lin) and right.constant and right.dim == 1):
            raise self.error(
                "norm(...) and abs(...) must stand alone on one side of a comparison, "
                "against a constant, e.g. norm(p - [1,2]) < 3", rel)
        bound = right.offset[0]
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

    # -- expressions ----------------------------------------------------------------------
    def expr(self) -> _Val:
        v = self.term()
        while self.tok.kind == "op" and self.tok.text in ("+", "-"):
            op = self.tok
            self.i += 1
            w = self.term()
            v = self.add(v, w, op, -1.0 if op.text == "-" else 1.0)
        return v

    def add(self, v: _Val, w: _Val, op: _Tok, sign: float) -> _Lin:
        if not (isinstance(v, _Lin) and isinstance(w, _Lin)):
            raise self.error("norm(...) and abs(...) cannot be added to other terms: "
                             "put them alone on one side of the comparison", op)
        if v.dim != w.dim:
            raise self.error(f"dimension mismatch: {v.dim} and {w.dim} components on either side of {op.text!r}", op)
        return v.plus(w.scaled(sign))

    def term(self) -> _Val:
        v = self.factor()
        while self.tok.kind == "op" and self.tok.text in ("*", "/"):
            op = self.tok
            self.i += 1
            w = self.factor()
            if not (isinstance(v, _Lin) and isinstance(w, _Lin)):
                raise self.error("norm(...) and abs(...) cannot be scaled; scale the radius instead", op)
            if op.text == "/":
                if not (w.constant and w.dim == 1):
                    raise self.error("division by a state-dependent expression is not affine", op)
                if w.offset[0] == 0.0:
                    raise self.error("division by zero", op)
                v = v.scaled(1.0 / w.offset[0])
            elif v.constant and v.dim == 1:
                v = w.scaled(v.offset[0])
            elif w.constant and w.dim == 1:
                v = v.scaled(w.offset[0])
            else:
                raise self.error("product of two non-constant expressions is not affine; "
                                 "predicates must be affine, norm, squared-norm or abs forms", op)
        return v

    def factor(self) -> _Val:
        if self.accept("-"):
            v = self.factor()
            if not isinstance(v, _Lin):
                raise self.error("-norm(...) or -abs(...) is not supported: move it to the other side")
            return v.scaled(-1.0)
        v = self.primary()
        if self.tok.kind == "op" and self.tok.text == "^":
            op = self.tok
            self.i += 1
            p = self.tok
            if not (p.kind == "num" and p.text in ("2", "2.0", "2.")):
                raise self.error("only the power ^2 is supported, after norm(...)", p)
            self.i += 1
            if not (isinstance(v, _Norm) and not v.squared):
                raise self.error("^2 is only allowed after norm(...): a squared ball norm(v)^2 < r2", op)
            v = _Norm(v.inner, squared=True)
        return v

    def primary(self) -> _Val:
        t = self.tok
        if t.kind == "num":
            self.i += 1
            return _Lin((), (self.num(t),))
        if t.kind == "op" and t.text == "[":
            self.i += 1
            vals = [self.number()]
            while self.accept(","):
                vals.append(self.number())
            self.expect("]", "']' closing the vector")
            return _Lin((), tuple(vals))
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
            if not isinstance(inner, _Lin):
                raise self.error(f"{t.text}(...) must contain an affine expression", t)
            if t.text == "norm":
                return _Norm(inner)
            if t.text == "abs":
                return _Abs(inner)
            return inner.scaled(180.0 / math.pi)
        if t.kind == "name":
            if t.text not in self.space:
                known = ", ".join(self.space.names)
                defs = f"; definitions: {', '.join(self.defs)}" if self.defs else ""
                raise self.error(f"unknown name {t.text!r}; the state has {known}{defs}")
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
                return _Lin((((comp, idx), 1.0),), (0.0,))
            return _Lin((((comp, None), 1.0),), (0.0,) * comp.dim)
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
