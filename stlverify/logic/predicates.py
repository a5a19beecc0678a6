"""Predicates ``h(x) >= 0``: value, gradient, Hessian and interval enclosures.

Every predicate is a function of an affine image ``y = M x + c`` of the state
(:class:`~stlverify.logic.formula.AffineExpr`), so the chain rule is written once here:
``grad h = M^T dh/dy`` and ``hess h = M^T d2h/dy2 M``.  Each kind supplies only its
scalar profile in ``y``.

=================  ======================================  =========  ==================
kind               ``h``                                   concave    C^1
=================  ======================================  =========  ==================
affine             ``y``  (dim 1)                          yes        yes
ball / distance    ``r - ||y||``                           yes        not where ``y = 0``
squared ball       ``r2 - ||y||^2``                        yes        yes
band               ``r - |y|`` (dim 1)                     yes        not where ``y = 0``
expression         ``L - R`` of two scalar expressions     if proven  where abs's argument is not 0
=================  ======================================  =========  ==================

"distance" is a ball whose ``y`` is the difference of two named sub-vectors.  An expression
predicate's ``y`` is the coordinates its expression reads (:class:`Selection`), and its
profile is compiled from the expression (:mod:`stlverify.symbolic`); whether it is concave
is decided for a spec, on its plant's domain (:mod:`stlverify.control.concavity`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray

from .formula import AffineExpr, And, Formula, format_number
from ..core.intervals import Interval, point_matmul
from ..symbolic import tree as ex
from ..symbolic.codegen import predicate_bundle
from ..symbolic.model import Model

__all__ = ["Predicate", "Affine", "Ball", "SquaredBall", "Band", "ExprPredicate", "Selection", "Enclosure"]


@dataclass(frozen=True, slots=True)
class Enclosure:
    """Interval enclosures of ``h``, ``grad h`` (shape (n,)) and ``hess h`` (shape (n, n))
    over a box.  Unbounded entries are ``+-inf`` (the box meets a kink)."""

    value: Interval
    gradient: Interval
    hessian: Interval


def _transposed(a: Interval) -> Interval:
    return Interval(a.lo.T, a.hi.T)


class Predicate(Formula):
    """A leaf ``h(x) >= 0`` with ``h`` a function of ``y = expr(x)``."""

    __slots__ = ()
    kind_name: ClassVar[str] = "predicate"
    concave: ClassVar[bool] = True
    expr: AffineExpr

    # -- the scalar profile, filled in by each kind -----------------------------------
    def _h(self, y: NDArray[np.float64]) -> NDArray[np.float64]:
        raise NotImplementedError  # pragma: no cover

    def _dh(self, y: NDArray[np.float64]) -> NDArray[np.float64]:
        raise NotImplementedError  # pragma: no cover

    def _d2h(self, y: NDArray[np.float64]) -> NDArray[np.float64]:
        raise NotImplementedError  # pragma: no cover

    def _enclose_y(self, y: Interval) -> tuple[Interval, Interval, Interval]:
        raise NotImplementedError  # pragma: no cover

    # -- the chain rule, once ----------------------------------------------------------
    @property
    def kind(self) -> str:
        return self.kind_name

    def value(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        """``h(x)`` for ``x`` of shape ``(..., n)``; result shape ``(...)``."""
        return self._h(self.expr(np.asarray(x, dtype=float)))

    def gradient(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        """``grad h(x)``, shape ``(..., n)`` (a subgradient at kinks)."""
        return self._dh(self.expr(np.asarray(x, dtype=float))) @ self.expr.matrix

    def hessian(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        """``hess h(x)``, shape ``(..., n, n)`` (zero curvature assumed at kinks)."""
        m = self.expr.matrix
        return np.einsum("ai,...ab,bj->...ij", m, self._d2h(self.expr(np.asarray(x, dtype=float))), m)

    def enclose(self, box: Interval) -> Enclosure:
        """Outward-rounded enclosures of value, gradient and Hessian over ``box``."""
        m = self.expr.matrix
        y = point_matmul(m, box) + self.expr.shift
        v, dy, d2y = self._enclose_y(y)
        grad = point_matmul(m.T, dy)
        left = point_matmul(m.T, d2y)  # M^T D, shape (n, d)
        hess = _transposed(point_matmul(m.T, _transposed(left)))  # (M^T (M^T D)^T)^T = M^T D M
        return Enclosure(v, grad, hess)

    def gradient_scale(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        """How strongly ``h`` responds to each state component near ``x``: ``||dh/dy||``
        at ``x`` times the column norms of ``M``, shape (n,).  It bounds ``|dh/dx_j|`` at
        ``x`` and, for every kind whose profile has a unit slope (all but the squared ball),
        everywhere; the balanced gain sizes each component's metric by it."""
        slope = float(self._slope(self.expr(np.asarray(x, dtype=float))))
        return slope * np.linalg.norm(self.expr.matrix, axis=0)

    def _slope(self, y: NDArray[np.float64]) -> float:
        """``||dh/dy||`` at ``y``, or its bound: 1 for unit-slope profiles."""
        return 1.0

    @property
    def nonsmooth(self) -> str | None:
        """Where ``h`` is not C^1, in words, or ``None`` if it is C^1 everywhere."""
        return None

    def smooth_equivalent(self) -> Formula:
        """A C^1 formula with the same satisfaction set ``{h >= 0}``."""
        return self

    def negated(self) -> "Predicate | None":
        """The predicate ``-h >= 0`` if it stays in the fragment (affine only)."""
        return None

    def _cmp_text(self) -> str:
        raise NotImplementedError  # pragma: no cover

    def _text(self, parent_prec: int) -> str:
        s = self._cmp_text()
        return f"({s})" if parent_prec >= 3 else s


@dataclass(frozen=True, slots=True)
class Affine(Predicate):
    """``expr >= 0`` with a scalar affine ``expr``."""

    expr: AffineExpr
    kind_name: ClassVar[str] = "affine"

    def _h(self, y: NDArray[np.float64]) -> NDArray[np.float64]:
        return y[..., 0]

    def _dh(self, y: NDArray[np.float64]) -> NDArray[np.float64]:
        return np.ones_like(y)

    def _d2h(self, y: NDArray[np.float64]) -> NDArray[np.float64]:
        return np.zeros(y.shape + (1,))

    def _enclose_y(self, y: Interval) -> tuple[Interval, Interval, Interval]:
        return y[0], Interval.point(np.ones(1)), Interval.point(np.zeros((1, 1)))

    def negated(self) -> "Affine":
        return Affine(self.expr.negated())

    def _cmp_text(self) -> str:
        return f"{self.expr} >= 0"


@dataclass(frozen=True, slots=True)
class Ball(Predicate):
    """``||expr|| < radius``: ``h = radius - ||y||`` (Euclidean norm)."""

    expr: AffineExpr
    radius: float
    kind_name: ClassVar[str] = "ball"

    @property
    def kind(self) -> str:
        comps = {t.component.name for t in self.expr.terms}
        return "distance" if len(comps) == 2 and not any(self.expr.offset) else "ball"

    def _h(self, y: NDArray[np.float64]) -> NDArray[np.float64]:
        return self.radius - np.linalg.norm(y, axis=-1)

    def _dh(self, y: NDArray[np.float64]) -> NDArray[np.float64]:
        nrm = np.linalg.norm(y, axis=-1, keepdims=True)
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(nrm > 0, -y / nrm, 0.0)

    def _d2h(self, y: NDArray[np.float64]) -> NDArray[np.float64]:
        nrm = np.linalg.norm(y, axis=-1)[..., None, None]
        eye = np.eye(y.shape[-1])
        with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
            u = y[..., :, None] / nrm  # unit vector first: nrm**3 would underflow near the centre
            h = -(eye - u * np.swapaxes(u, -1, -2)) / nrm
        return np.where(nrm > 0, h, 0.0)

    def _enclose_y(self, y: Interval) -> tuple[Interval, Interval, Interval]:
        norm = y.sqr().sum().sqrt()
        unit = (y / norm).intersect(Interval(-1.0, 1.0))
        value = Interval.point(self.radius) - norm
        d = y.shape[0]
        diag = np.eye(d, dtype=bool)
        uu = Interval(unit.lo[:, None], unit.hi[:, None]) * Interval(unit.lo[None, :], unit.hi[None, :])
        sq = unit.sqr()  # u_i^2 is tighter than u_i * u_i on the diagonal
        uu = Interval(np.where(diag, sq.lo[:, None], uu.lo), np.where(diag, sq.hi[:, None], uu.hi))
        hess = -((Interval.point(np.eye(d)) - uu) * norm.reciprocal())
        return value, -unit, hess

    @property
    def nonsmooth(self) -> str | None:
        return f"at {self.expr} = 0, the centre, where the norm has no gradient"

    def smooth_equivalent(self) -> Formula:
        return SquaredBall(self.expr, self.radius**2)

    def _cmp_text(self) -> str:
        return f"norm({self.expr}) < {format_number(self.radius)}"


@dataclass(frozen=True, slots=True)
class SquaredBall(Predicate):
    """``||expr||^2 < radius_sq``: ``h = radius_sq - ||y||^2``."""

    expr: AffineExpr
    radius_sq: float
    kind_name: ClassVar[str] = "squared ball"

    def _h(self, y: NDArray[np.float64]) -> NDArray[np.float64]:
        return self.radius_sq - np.sum(y * y, axis=-1)

    def _dh(self, y: NDArray[np.float64]) -> NDArray[np.float64]:
        return -2.0 * y

    def _d2h(self, y: NDArray[np.float64]) -> NDArray[np.float64]:
        return np.broadcast_to(-2.0 * np.eye(y.shape[-1]), y.shape + (y.shape[-1],)).copy()

    def _slope(self, y: NDArray[np.float64]) -> float:
        return 2.0 * float(np.linalg.norm(y))

    def _enclose_y(self, y: Interval) -> tuple[Interval, Interval, Interval]:
        d = y.shape[0]
        return (Interval.point(self.radius_sq) - y.sqr().sum(), y * -2.0,
                Interval.point(-2.0 * np.eye(d)))

    def _cmp_text(self) -> str:
        return f"norm({self.expr})^2 < {format_number(self.radius_sq)}"


@dataclass(frozen=True, slots=True)
class Band(Predicate):
    """``|expr| < radius`` with a scalar ``expr``: ``h = radius - |y|``."""

    expr: AffineExpr
    radius: float
    kind_name: ClassVar[str] = "band"

    def _h(self, y: NDArray[np.float64]) -> NDArray[np.float64]:
        return self.radius - np.abs(y[..., 0])

    def _dh(self, y: NDArray[np.float64]) -> NDArray[np.float64]:
        return -np.sign(y)

    def _d2h(self, y: NDArray[np.float64]) -> NDArray[np.float64]:
        return np.zeros(y.shape + (1,))

    def _enclose_y(self, y: Interval) -> tuple[Interval, Interval, Interval]:
        s = y[0]
        value = Interval.point(self.radius) - s.abs()
        kink = bool(s.lo <= 0 <= s.hi)
        if kink:
            # the box meets |y| = 0: h has no derivative there, so no finite Hessian bound
            return value, Interval(-1.0 * np.ones(1), np.ones(1)), Interval(-np.inf * np.ones((1, 1)), np.inf)
        sign = -1.0 if s.hi < 0 else 1.0
        return value, Interval.point(np.array([-sign])), Interval.point(np.zeros((1, 1)))

    @property
    def nonsmooth(self) -> str | None:
        return f"at {self.expr} = 0, the middle of the band, where abs has no derivative"

    def smooth_equivalent(self) -> Formula:
        up = AffineExpr(self.expr.negated().terms, (self.radius - self.expr.offset[0],), self.expr.n)
        down = AffineExpr(self.expr.terms, (self.radius + self.expr.offset[0],), self.expr.n)
        return And((Affine(up), Affine(down)))

    def _cmp_text(self) -> str:
        return f"abs({self.expr}) < {format_number(self.radius)}"


@dataclass(frozen=True, slots=True)
class Selection:
    """The coordinates ``x[indices]`` of a state of ``n`` coordinates: the ``y`` of an
    expression predicate, with the interface of :class:`~stlverify.logic.formula.AffineExpr`
    (a one-hot ``matrix`` and a zero ``shift``)."""

    indices: tuple[int, ...]
    n: int
    matrix: NDArray[np.float64] = field(init=False, repr=False, compare=False, hash=False)
    shift: NDArray[np.float64] = field(init=False, repr=False, compare=False, hash=False)

    def __post_init__(self) -> None:
        m = np.zeros((len(self.indices), self.n))
        m[np.arange(len(self.indices)), list(self.indices)] = 1.0
        object.__setattr__(self, "matrix", m)
        object.__setattr__(self, "shift", np.zeros(len(self.indices)))

    @property
    def dim(self) -> int:
        return len(self.indices)

    @property
    def offset(self) -> tuple[float, ...]:
        return (0.0,) * len(self.indices)

    def __call__(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        return np.asarray(x, dtype=float)[..., list(self.indices)]


@dataclass(frozen=True, slots=True)
class ExprPredicate(Predicate):
    """``left > right`` (``greater``) or ``left < right`` of two scalar expressions over a
    state of ``n`` coordinates: ``h = left - right`` or ``right - left``.

    Its value, gradient and Hessian at points and their enclosures over boxes come from
    code compiled from ``h`` (:class:`~stlverify.symbolic.model.Model`); a box on which
    ``h`` or a derivative is not defined (a divisor that may be 0, a ``log`` argument that
    may be negative) raises :class:`~stlverify.core.errors.DomainError` naming it.

    Parameters
    ----------
    left, right : Node
        The two sides, exact trees (:mod:`stlverify.symbolic.tree`) whose coordinates are
        indices into the state.
    greater : bool
        The comparison: ``>`` / ``>=`` (``h = left - right``) or ``<`` / ``<=``.
    n : int
        The state's dimension.
    """

    left: ex.Node
    right: ex.Node
    greater: bool
    n: int
    expr: Selection = field(init=False, repr=False, compare=False, hash=False)  # type: ignore[assignment]
    h: ex.Node = field(init=False, repr=False, compare=False, hash=False)
    model: Model = field(init=False, repr=False, compare=False, hash=False)
    kind_name: ClassVar[str] = "expression"

    def __post_init__(self) -> None:
        h = ex.sub(self.left, self.right) if self.greater else ex.sub(self.right, self.left)
        bundle = predicate_bundle(h)
        names = {v.index: v.name for v in h.walk() if isinstance(v, ex.Var)}
        object.__setattr__(self, "h", h)
        object.__setattr__(self, "expr", Selection(bundle.shape.variables, self.n))
        object.__setattr__(self, "model", Model(bundle, (h,), tuple(names[i] for i in bundle.shape.variables)))

    def __reduce__(self) -> tuple[Any, ...]:  # only the defining fields: the rest is derived again
        return ExprPredicate, (self.left, self.right, self.greater, self.n)

    def _rows(self, y: NDArray[np.float64], name: str) -> tuple[NDArray[np.float64], tuple[int, ...]]:
        ya = np.asarray(y, dtype=float)
        return self.model.point(name, ya.reshape(-1, self.expr.dim)), ya.shape[:-1]

    def _h(self, y: NDArray[np.float64]) -> NDArray[np.float64]:
        out, lead = self._rows(y, "point_vg")
        return out[:, 0].reshape(lead)

    def _dh(self, y: NDArray[np.float64]) -> NDArray[np.float64]:
        out, lead = self._rows(y, "point_vg")
        return out[:, 1:].reshape(lead + (self.expr.dim,))

    def _d2h(self, y: NDArray[np.float64]) -> NDArray[np.float64]:
        out, lead = self._rows(y, "point_full")
        k = self.expr.dim
        return _symmetric(out[:, 1 + k:], k).reshape(lead + (k, k))

    def _enclose_y(self, y: Interval) -> tuple[Interval, Interval, Interval]:
        lo, hi = self.model.enclose(y.lo, y.hi, what=f"the predicate {self}")
        k = self.expr.dim
        return (Interval._new(lo[0], hi[0]), Interval._new(lo[1:1 + k], hi[1:1 + k]),
                Interval._new(_symmetric(lo[None, 1 + k:], k)[0], _symmetric(hi[None, 1 + k:], k)[0]))

    def _slope(self, y: NDArray[np.float64]) -> float:
        return float(np.linalg.norm(self._dh(y)))

    @property
    def nonsmooth(self) -> str | None:
        """Where ``h`` may fail to be C^1: where the argument of ``abs`` is 0, and where the
        argument of ``sqrt`` or the base of a power below 1 that is not an integer is 0 (its
        derivative is unbounded there)."""
        kinks: dict[str, str] = {}
        for n in self.h.walk():
            if isinstance(n, ex.Call) and n.fn in ("abs", "sqrt") and not n.arg.constant:
                kinks.setdefault(str(n.arg), n.fn)
            elif (isinstance(n, ex.Pow) and not n.base.constant and isinstance(n.exponent, ex.Num)
                  and n.exponent.value.denominator != 1 and 0 < n.exponent.value < 1):
                kinks.setdefault(str(n.base), "a power below 1")
        if not kinks:
            return None
        return "where " + " or ".join(f"{k} = 0 ({fn} has no derivative there)" for k, fn in sorted(kinks.items()))

    def negated(self) -> "ExprPredicate":
        """The opposite comparison: a predicate again, whose concavity is decided where it is used."""
        return ExprPredicate(self.left, self.right, not self.greater, self.n)

    def _cmp_text(self) -> str:
        return f"{self.left} {'>=' if self.greater else '<'} {self.right}"


def _symmetric(upper: NDArray[np.float64], k: int) -> NDArray[np.float64]:
    """Rows of the upper triangles (i <= j, row by row) as symmetric matrices (N, k, k)."""
    iu, ju = np.triu_indices(k)
    out = np.empty((upper.shape[0], k, k))
    out[:, iu, ju] = upper
    out[:, ju, iu] = upper
    return out

