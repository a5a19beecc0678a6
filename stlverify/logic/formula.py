"""The formula tree: state spaces, affine expressions and STL nodes.

Nodes are frozen dataclasses; rewrites build new trees.  ``str(node)`` prints the text
syntax of :mod:`stlverify.logic.parser` and ``parse(str(f), space) == f`` holds for every tree
the parser can build.  Predicates live in :mod:`stlverify.logic.predicates`; this module holds
what they are built from and the Boolean and temporal combinators above them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import ClassVar, Iterator, Mapping, Sequence

import numpy as np
from numpy.typing import NDArray

from ..core.errors import SpecError

__all__ = [
    "horizon",
    "Component",
    "StateSpace",
    "Term",
    "AffineExpr",
    "Formula",
    "TrueFormula",
    "Not",
    "And",
    "Or",
    "Temporal",
    "Eventually",
    "Always",
    "Until",
    "Bounds",
    "format_number",
]

RESERVED = frozenset(
    {"F", "G", "U", "true", "not", "and", "or", "eventually", "always", "until",
     "norm", "abs", "deg", "inf", "t", "time"}
)


_DEG = 180.0 / math.pi
#: the longest formula text a message quotes whole (:meth:`Formula.brief`)
BRIEF_LIMIT = 100


def format_number(x: float) -> str:
    """Shortest text that parses back to exactly ``x`` (integers without ``.0``).

    Parameters
    ----------
    x : float
        The number to write; ``inf`` and ``-inf`` are written as such, an integral value
        below ``1e15`` in magnitude as an integer, anything else as ``repr(float(x))``.
    """
    if math.isinf(x):
        return "inf" if x > 0 else "-inf"
    if float(x).is_integer() and abs(x) < 1e15:
        return str(int(x))
    return repr(float(x))


@dataclass(frozen=True, slots=True)
class Component:
    """A named block of the state vector: ``x[start : start + dim]``."""

    name: str
    start: int
    dim: int

    @property
    def indices(self) -> range:
        return range(self.start, self.start + self.dim)


@dataclass(frozen=True, slots=True)
class StateSpace:
    """The named components of a state vector, in order.

    Build one with :meth:`from_dims`; look components up with ``space["p1"]``.
    """

    components: tuple[Component, ...]

    @classmethod
    def from_dims(cls, dims: Mapping[str, int] | Sequence[tuple[str, int]], *, where: str = "state") -> "StateSpace":
        items = list(dims.items()) if isinstance(dims, Mapping) else list(dims)
        comps: list[Component] = []
        seen: set[str] = set()
        start = 0
        for name, dim in items:
            if not isinstance(name, str) or not name.isidentifier():
                raise SpecError(f"{where}: component name {name!r} is not an identifier; use letters, digits and '_', starting with a letter")
            if name in RESERVED:
                raise SpecError(f"{where}: component name {name!r} is a reserved word of the formula syntax; rename it")
            if name in seen:
                raise SpecError(f"{where}: component {name!r} is declared twice")
            if isinstance(dim, bool) or not isinstance(dim, int) or dim < 1:
                raise SpecError(f"{where}: component {name!r} has dimension {dim!r}; it must be a positive integer")
            seen.add(name)
            comps.append(Component(name, start, dim))
            start += dim
        if not comps:
            raise SpecError(f"{where}: no state components are declared; name at least one, e.g. {{ x = 1 }}")
        return cls(tuple(comps))

    @property
    def dim(self) -> int:
        last = self.components[-1]
        return last.start + last.dim

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(c.name for c in self.components)

    def __contains__(self, name: object) -> bool:
        return any(c.name == name for c in self.components)

    def __getitem__(self, name: str) -> Component:
        for c in self.components:
            if c.name == name:
                return c
        raise KeyError(name)

    def labels(self) -> list[str]:
        """One label per state coordinate: ``x`` or ``p1[0]``, ``p1[1]``."""
        out: list[str] = []
        for c in self.components:
            out.extend([c.name] if c.dim == 1 else [f"{c.name}[{i}]" for i in range(c.dim)])
        return out

    def pack(self, values: Mapping[str, object], *, where: str = "state") -> NDArray[np.float64]:
        """A state vector from ``{name: value}`` (scalars or lists), checked for shape."""
        x = np.empty(self.dim)
        for c in self.components:
            if c.name not in values:
                raise SpecError(f"{where}: component {c.name!r} is missing; give it {c.dim} value(s)")
            v = np.atleast_1d(np.asarray(values[c.name], dtype=object))
            if v.shape != (c.dim,) or not all(_is_number(e) for e in v):
                raise SpecError(f"{where}.{c.name}: expected {c.dim} number(s), got {values[c.name]!r}")
            x[c.start : c.start + c.dim] = v.astype(float)
        extra = sorted(set(values) - set(self.names))
        if extra:
            raise SpecError(f"{where}: unknown component(s) {', '.join(extra)}; the state has {', '.join(self.names)}")
        return x


def _is_number(v: object) -> bool:
    return isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, bool) and math.isfinite(float(v))  # type: ignore[arg-type]


@dataclass(frozen=True, slots=True)
class Term:
    """``coef * component`` or, with ``index``, ``coef * component[index]``."""

    coef: float
    component: Component
    index: int | None = None

    @property
    def dim(self) -> int:
        return 1 if self.index is not None else self.component.dim

    def __str__(self) -> str:
        ref = self.component.name if self.index is None else f"{self.component.name}[{self.index}]"
        if self.coef == 1.0:
            return ref
        if self.coef == -1.0:
            return f"-{ref}"
        if abs(self.coef) == _DEG:  # deg(x) parses to exactly this coefficient
            return f"{'-' if self.coef < 0 else ''}deg({ref})"
        return f"{format_number(self.coef)}*{ref}"


@dataclass(frozen=True, slots=True)
class AffineExpr:
    """A vector affine function of the state, ``y = M x + offset``, kept symbolic.

    ``terms`` are scaled components (all of the same dimension ``dim``) and ``offset`` a
    constant vector of that dimension; ``n`` is the dimension of the whole state.  The
    matrix ``M`` is derived once and cached (not compared).
    """

    terms: tuple[Term, ...]
    offset: tuple[float, ...]
    n: int
    matrix: NDArray[np.float64] = field(init=False, repr=False, compare=False, hash=False)
    shift: NDArray[np.float64] = field(init=False, repr=False, compare=False, hash=False)

    def __post_init__(self) -> None:
        m = np.zeros((len(self.offset), self.n))
        for t in self.terms:
            if t.index is None:
                for k, j in enumerate(t.component.indices):
                    m[k, j] += t.coef
            else:
                m[0, t.component.start + t.index] += t.coef
        object.__setattr__(self, "matrix", m)
        object.__setattr__(self, "shift", np.asarray(self.offset, dtype=float))

    @property
    def dim(self) -> int:
        return len(self.offset)

    def __call__(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        """``y`` for states ``x`` of shape ``(..., n)``: shape ``(..., dim)``."""
        return x @ self.matrix.T + self.shift

    def negated(self) -> "AffineExpr":
        return AffineExpr(tuple(Term(-t.coef, t.component, t.index) for t in self.terms),
                          tuple(-o for o in self.offset), self.n)

    def __str__(self) -> str:
        parts: list[str] = []
        for t in self.terms:
            s = str(t)
            if not parts:
                parts.append(s)
            elif s.startswith("-"):
                parts.append(f"- {s[1:]}")
            else:
                parts.append(f"+ {s}")
        if any(o != 0.0 for o in self.offset) or not parts:
            if self.dim == 1:
                o = self.offset[0]
                if not parts:
                    parts.append(format_number(o))
                else:
                    parts.append(f"- {format_number(-o)}" if o < 0 else f"+ {format_number(o)}")
            else:
                neg = all(o <= 0 for o in self.offset)
                vals = [-o if neg else o for o in self.offset]
                vec = "[" + ", ".join(format_number(v + 0.0) for v in vals) + "]"
                parts.append(f"- {vec}" if neg else (f"+ {vec}" if parts else vec))
        return " ".join(parts)


@dataclass(frozen=True, slots=True)
class Bounds:
    """A closed time interval ``[a, b]`` of a temporal operator, ``0 <= a <= b``."""

    a: float
    b: float

    def __str__(self) -> str:
        return f"[{format_number(self.a)},{format_number(self.b)}]"


class Formula:
    """Base of every node.  Subclasses are frozen dataclasses."""

    __slots__ = ()

    @property
    def children(self) -> tuple["Formula", ...]:
        return ()

    def walk(self) -> Iterator["Formula"]:
        """This node and all nodes below it, depth first."""
        yield self
        for c in self.children:
            yield from c.walk()

    @property
    def is_temporal(self) -> bool:
        return any(isinstance(n, (Eventually, Always, Until)) for n in self.walk())

    def _text(self, parent_prec: int) -> str:
        raise NotImplementedError  # pragma: no cover - every node overrides it

    # precedence: 1 or, 2 and, 3 until, 4 unary / atoms
    def __str__(self) -> str:
        return self._text(0)

    def brief(self, limit: int = BRIEF_LIMIT) -> str:
        """The formula's text, or where longer than ``limit`` characters its start, cut at a
        space, and how many predicates the whole has: for messages, which a team's
        191-predicate formula would fill."""
        text = str(self)
        if len(text) <= limit:
            return text
        cut = text.rfind(" ", 0, limit)
        count = sum(1 for n in self.walk() if not n.children and not isinstance(n, TrueFormula))
        return f"{text[:cut if cut > 0 else limit]} ... ({count} predicates)"


def _wrap(text: str, prec: int, parent_prec: int) -> str:
    return f"({text})" if prec <= parent_prec and parent_prec > 0 else text


@dataclass(frozen=True, slots=True)
class TrueFormula(Formula):
    """The formula ``true``."""

    def _text(self, parent_prec: int) -> str:
        return "true"


@dataclass(frozen=True, slots=True)
class Not(Formula):
    child: Formula

    @property
    def children(self) -> tuple[Formula, ...]:
        return (self.child,)

    def _text(self, parent_prec: int) -> str:
        return "!" + self.child._text(4)


@dataclass(frozen=True, slots=True)
class And(Formula):
    """n-ary conjunction (the parser flattens ``a & b & c`` into one node)."""

    args: tuple[Formula, ...]

    @property
    def children(self) -> tuple[Formula, ...]:
        return self.args

    def _text(self, parent_prec: int) -> str:
        return _wrap(" & ".join(a._text(2) for a in self.args), 2, parent_prec)


@dataclass(frozen=True, slots=True)
class Or(Formula):
    """n-ary disjunction (monitoring only)."""

    args: tuple[Formula, ...]

    @property
    def children(self) -> tuple[Formula, ...]:
        return self.args

    def _text(self, parent_prec: int) -> str:
        return _wrap(" | ".join(a._text(1) for a in self.args), 1, parent_prec)


@dataclass(frozen=True, slots=True)
class Temporal(Formula):
    """Base of ``F[a,b] child`` and ``G[a,b] child``."""

    bounds: Bounds
    child: Formula
    symbol: ClassVar[str] = "?"

    @property
    def children(self) -> tuple[Formula, ...]:
        return (self.child,)

    def _text(self, parent_prec: int) -> str:
        return f"{self.symbol}{self.bounds} " + self.child._text(4)


@dataclass(frozen=True, slots=True)
class Eventually(Temporal):
    """``F[a,b] child``: robustness is the max over the window."""

    symbol: ClassVar[str] = "F"


@dataclass(frozen=True, slots=True)
class Always(Temporal):
    """``G[a,b] child``: robustness is the min over the window."""

    symbol: ClassVar[str] = "G"


@dataclass(frozen=True, slots=True)
class Until(Formula):
    """``left U[a,b] right`` (monitoring only)."""

    left: Formula
    bounds: Bounds
    right: Formula

    @property
    def children(self) -> tuple[Formula, ...]:
        return (self.left, self.right)

    def _text(self, parent_prec: int) -> str:
        return _wrap(f"{self.left._text(3)} U{self.bounds} {self.right._text(3)}", 3, parent_prec)


def horizon(f: Formula) -> float:
    """How far past the evaluation time the robustness of ``f`` looks: 0 for a formula
    without temporal operators, ``b + horizon(child)`` for ``F[a,b]`` and ``G[a,b]``,
    ``b + max(horizon(left), horizon(right))`` for ``U[a,b]``, the largest of its parts
    otherwise.  A trace from ``t0`` determines ``f`` at ``t0`` only if it reaches
    ``t0 + horizon(f)``.

    Parameters
    ----------
    f : Formula
        Any formula (every operator, ``U`` included, is looked into).

    Returns
    -------
    float
        The horizon, in the time unit of the operators' bounds (``inf`` if an upper bound is
        infinite).
    """
    if isinstance(f, Temporal):
        return f.bounds.b + horizon(f.child)
    if isinstance(f, Until):
        return f.bounds.b + max(horizon(f.left), horizon(f.right))
    return max((horizon(c) for c in f.children), default=0.0)
