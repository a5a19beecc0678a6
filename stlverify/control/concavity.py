"""Is a predicate concave? Proven for an expression predicate on its plant's domain, or not.

The law ``u = -eps K g^T grad rho`` keeps the funnel because a concave ``rho`` has no
stationary point below its maximum (paper Assumption 4.1): ``grad rho`` vanishes only where
``rho = rho_opt``.  The built-in predicates are concave by their kind.  An expression
predicate ``h >= 0`` is concave when one of two sufficient tests passes:

* **DCP**: ``h``, written with cvxpy atoms (:func:`dcp_form`), is concave by cvxpy's
  disciplined convex programming rules (sufficient, not necessary: ``-x^4 - y^4`` is concave
  and DCP, ``log(x) - x`` too, but ``cos(x)`` is not DCP on any interval);
* **Hessian**: an outward-rounded enclosure of ``hess h`` over the domain is negative
  semidefinite by Gershgorin's theorem (``H_ii + sum_j |H_ij| <= 0`` for every row of the
  enclosure, so every symmetric matrix in it has eigenvalues ``<= 0``), the domain bisected
  along the coordinates ``h`` reads (:data:`HESSIAN_BOXES` boxes at most) where a box fails;
  it decides ``cos(x) > 0.5`` on ``|x| <= 1`` and forward kinematics on joint limits.

A predicate that passes neither is *not proven concave*.  The spec may still be used for
control when ``rho_opt`` is bounded another way: :func:`rho_bound` maximises ``rho`` over a
bounded domain by interval branch and bound and reports the best point found (a value
``rho`` attains, which is what the funnel design needs: ``rho_max`` below it) and a certified
upper bound with the gap between them.  What still holds then and what does not is in
``docs/expressions.md``: every certificate (``delta_i``, ``tau_i``, ``||u - u_hat|| <= delta_u``)
is sound as before, since none of them uses concavity; the paper's guarantee that the
continuous law keeps the funnel does not, and each run's funnel is checked instead.
"""

from __future__ import annotations

import enum
import heapq
import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..core.intervals import Interval, sum_up
from ..logic.predicates import ExprPredicate, Predicate
from ..logic.semantics import SoftMin
from ..symbolic import tree as ex
from ..symbolic.model import box_text

__all__ = ["Proof", "Concavity", "prove_concave", "dcp_form", "hessian_nsd", "Bound", "rho_bound", "HESSIAN_BOXES",
           "BRANCH_BOXES"]

Array = NDArray[np.float64]

#: boxes the Hessian test may bisect the domain into
HESSIAN_BOXES = 2048
#: boxes the branch and bound of rho_opt may examine
BRANCH_BOXES = 20_000


class Proof(enum.Enum):
    """How a predicate's concavity was established."""

    KIND = "concave by its kind"
    DCP = "concave by cvxpy's DCP rules"
    HESSIAN = "concave on the domain: its Hessian's enclosure is negative semidefinite there"
    NONE = "not proven concave"


@dataclass(frozen=True, slots=True)
class Concavity:
    """A predicate's concavity and why: ``detail`` says where the Hessian test failed, or
    cvxpy's reading, when it is not proven."""

    predicate: Predicate
    proof: Proof
    detail: str = ""

    @property
    def proven(self) -> bool:
        return self.proof is not Proof.NONE


def dcp_form(node: ex.Node, x: Any, lo: Array | None = None, hi: Array | None = None) -> Any:
    """The cvxpy expression of a tree over the variable ``x`` (shape (n,)), or
    :class:`ValueError` where a node has no DCP atom.

    cvxpy reads ``power(a, p)`` for an odd ``p >= 3`` on ``a >= 0`` only, and ``power(a, p)``
    for ``p < 0`` and ``inv_pos(a)`` on ``a > 0`` only, where the real ``a^p`` and ``c / a``
    are defined (and not concave) on the other side too: ``1 - x^3`` reads as concave.  Such a
    node is used only where an outward-rounded enclosure of ``a`` over the box ``[lo, hi]``
    (mpmath's interval arithmetic) lies inside cvxpy's domain, and raises ValueError otherwise
    or without a box.

    Parameters
    ----------
    node : Node
        An expression tree whose coordinates index ``x``.
    x : cvxpy.Variable
        The state.
    lo, hi : ndarray, shape (n,), optional
        The box the reading is for (the plant's domain); infinite bounds allowed.
    """
    return _cvx(node, x, None if lo is None or hi is None else (np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)))


def _constant(node: ex.Node) -> float | None:
    """The float of a tree that reads no coordinate (numbers, pi, functions of them)."""
    if not node.constant:
        return None
    return float(ex.evaluate(node, (), ex.mpmath_backend()))


def _lowest(node: ex.Node, box: tuple[Array, Array] | None) -> float:
    """A lower bound of ``node`` over the box (-inf without one, or where mpmath's interval
    arithmetic lacks a function of it)."""
    if box is None:
        return -math.inf
    import mpmath

    iv = mpmath.iv
    backend: dict[str, Any] = {fn: getattr(iv, fn) for fn in ("exp", "log", "sqrt", "sin", "cos", "tan")}
    backend.update(number=lambda v: iv.mpf(v.numerator) / v.denominator, pi=lambda: +iv.pi, abs=abs,
                   pow=lambda a, b: a ** b)
    values = [iv.mpf([float(a), float(b)]) for a, b in zip(*box)]
    try:
        got = ex.evaluate(node, values, backend)
        low = float(got.a)
    except (KeyError, ValueError, ZeroDivisionError, ArithmeticError):
        return -math.inf
    return low if math.isfinite(low) or low == math.inf else -math.inf


def _on_domain(node: ex.Node, arg: ex.Node, box: tuple[Array, Array] | None, strict: bool) -> None:
    low = _lowest(arg, box)
    if not (low > 0.0 or (low >= 0.0 and not strict)):
        where = "on the domain" if box is not None else "without a domain"
        raise ValueError(f"{node}: cvxpy reads it for {arg} {'>' if strict else '>='} 0 only, which is not "
                         f"shown {where}")


def _cvx(node: ex.Node, x: Any, box: tuple[Array, Array] | None) -> Any:
    import cvxpy as cp

    c = _constant(node)
    if c is not None:
        return cp.Constant(c)
    match node:
        case ex.Var(index=i):
            return x[i]
        case ex.Neg(arg=a):
            return -_cvx(a, x, box)
        case ex.BinOp(op="+", left=a, right=b):
            return _cvx(a, x, box) + _cvx(b, x, box)
        case ex.BinOp(op="-", left=a, right=b):
            return _cvx(a, x, box) - _cvx(b, x, box)
        case ex.BinOp(op="*", left=a, right=b):
            ca, cb = _constant(a), _constant(b)
            if ca is None and cb is None:
                raise ValueError(f"{node}: a product of two expressions of the state has no DCP form")
            return ca * _cvx(b, x, box) if ca is not None else cb * _cvx(a, x, box)
        case ex.BinOp(op="/", left=a, right=b):
            cb = _constant(b)
            if cb is not None:
                return _cvx(a, x, box) / cb
            ca = _constant(a)
            if ca is None:
                raise ValueError(f"{node}: a quotient of two expressions of the state has no DCP form")
            _on_domain(node, b, box, strict=True)
            return ca * cp.inv_pos(_cvx(b, x, box))
        case ex.Pow(base=a, exponent=b):
            p = _constant(b)
            if p is None:
                raise ValueError(f"{node}: a power with a state-dependent exponent has no DCP form")
            if p < 0 or (p > 1 and p == int(p) and int(p) % 2 == 1):
                _on_domain(node, a, box, strict=p < 0)
            return cp.power(_cvx(a, x, box), p) if p != 2 else cp.square(_cvx(a, x, box))
        case ex.Call(fn=fn, arg=a):
            atoms = {"exp": cp.exp, "log": cp.log, "sqrt": cp.sqrt, "abs": cp.abs}
            if fn not in atoms:
                raise ValueError(f"{node}: {fn} of an expression of the state has no DCP form")
            return atoms[fn](_cvx(a, x, box))
    raise ValueError(f"{node}: no DCP form")  # pragma: no cover


def _dcp_concave(pred: ExprPredicate, lo: Array, hi: Array) -> tuple[bool, str]:
    import cvxpy as cp

    x = cp.Variable(pred.n)
    try:
        form = dcp_form(pred.h, x, lo, hi)
    except (ValueError, TypeError, ArithmeticError) as e:  # cvxpy rejects some atoms' arguments (a negative power)
        return False, str(e)
    if form.is_concave():
        return True, "DCP"
    return False, f"cvxpy reads h = {pred.h} as {form.curvature.lower()}"


def hessian_nsd(pred: ExprPredicate, lo: Array, hi: Array, *, boxes: int = HESSIAN_BOXES) -> tuple[bool, str]:
    """Whether ``hess h`` is negative semidefinite on the box ``[lo, hi]`` (the predicate's
    state), proven by Gershgorin's theorem on its enclosures over sub-boxes; else where not.

    Parameters
    ----------
    pred : ExprPredicate
        The predicate.
    lo, hi : ndarray, shape (n,)
        The box (the plant's domain); infinite bounds allowed, but an unbounded coordinate
        that the Hessian depends on cannot be bisected.
    boxes : int
        How many sub-boxes the test may examine.
    """
    sel = list(pred.expr.indices)
    k = len(sel)
    names = pred.model.names

    def worst(blo: Array, bhi: Array) -> float:
        e = pred.enclose(Interval(_box(lo, blo, sel), _box(hi, bhi, sel)))
        h = e.hessian
        h_lo, h_hi = h.lo[np.ix_(sel, sel)], h.hi[np.ix_(sel, sel)]
        mag = np.maximum(np.abs(h_lo), np.abs(h_hi))
        np.fill_diagonal(mag, 0.0)
        off = sum_up(mag, axis=1)  # rounded up: a sum to nearest could drop a small entry's mass
        rows = [math.nextafter(float(h_hi[i, i]) + float(off[i]), math.inf) for i in range(k)]
        return max(rows) if np.all(np.isfinite(rows)) else math.inf

    # the serial number breaks ties between equal bounds before heapq compares the arrays
    queue = [(-worst(lo[sel], hi[sel]), 0, lo[sel].copy(), hi[sel].copy())]
    seen = 1
    while queue:
        w, _, blo, bhi = heapq.heappop(queue)
        if -w <= 0.0:
            continue
        widths = np.where(np.isfinite(bhi - blo), bhi - blo, 0.0)
        j = int(np.argmax(widths))
        if seen >= boxes or widths[j] <= 1e-12 * max(1.0, abs(blo[j]) + abs(bhi[j])):
            return False, (f"its Hessian could not be shown negative semidefinite on the box "
                           f"{box_text(names, blo, bhi)} (a Gershgorin row reaches {-w:.3g})")
        mid = 0.5 * (blo[j] + bhi[j])
        for a, b in ((blo, np.where(np.arange(k) == j, mid, bhi)), (np.where(np.arange(k) == j, mid, blo), bhi)):
            heapq.heappush(queue, (-worst(a, b), seen, a, b))
            seen += 1
    return True, ""


def _box(full: Array, part: Array, sel: list[int]) -> Array:
    """A state box's bound with the predicate's coordinates ``sel`` at ``part`` (the others,
    which it does not read, at 0)."""
    out = np.zeros(len(full))
    out[sel] = part
    return out


def prove_concave(pred: Predicate, lo: Array, hi: Array) -> Concavity:
    """The predicate's concavity on the box ``[lo, hi]``: by its kind for the built-in
    predicates, else by DCP, else by its Hessian (module doc).

    Parameters
    ----------
    pred : Predicate
        A leaf of a control formula.
    lo, hi : ndarray, shape (n,)
        The plant's domain (infinite where unbounded).
    """
    if not isinstance(pred, ExprPredicate):
        return Concavity(pred, Proof.KIND)
    ok, why = _dcp_concave(pred, np.asarray(lo, dtype=float), np.asarray(hi, dtype=float))
    if ok:
        return Concavity(pred, Proof.DCP)
    ok, where = hessian_nsd(pred, np.asarray(lo, dtype=float), np.asarray(hi, dtype=float))
    if ok:
        return Concavity(pred, Proof.HESSIAN)
    return Concavity(pred, Proof.NONE, f"{why}; {where}")


# -- rho_opt by branch and bound ------------------------------------------------------------------
@dataclass(frozen=True, slots=True)
class Bound:
    """``sup rho`` over a bounded box by branch and bound: ``lower`` is ``rho`` at ``argmax``
    (a value it attains), ``upper`` a certified upper bound, ``boxes`` how many were examined."""

    lower: float
    upper: float
    argmax: Array
    boxes: int

    @property
    def gap(self) -> float:
        return self.upper - self.lower


def _rho_upper(rho: SoftMin, box: Interval) -> float:
    """A sound upper bound of ``rho`` over ``box``: the soft-min is increasing in each
    ``h_i``, so its value at the leaves' upper bounds, rounded up, bounds it."""
    his = np.array([float(p.enclose(box).value.hi) for p in rho.leaves])
    if not np.all(np.isfinite(his)):
        return math.inf
    m = float(his.min())
    s = ((Interval.point(his) - m) * (-rho.eta)).exp().sum()
    return float((Interval.point(m) - s.log() / Interval.point(rho.eta)).hi)


def rho_bound(rho: SoftMin, lo: Array, hi: Array, *, tol: float = 1e-3, boxes: int = BRANCH_BOXES) -> Bound:
    """``sup rho`` over the box ``[lo, hi]`` by interval branch and bound.

    Each box's upper bound is :func:`_rho_upper`; its centre's ``rho`` is a value attained.
    The box with the highest upper bound is split along its widest coordinate until the
    best value found is within ``tol`` of the highest upper bound left, or ``boxes`` boxes
    were examined.

    Parameters
    ----------
    rho : SoftMin
        The smooth robustness.
    lo, hi : ndarray, shape (n,)
        The box: bounded in every coordinate ``rho`` reads (the others are held at 0, or at
        their bound's finite end).
    tol : float
        The gap at which the search stops.
    boxes : int
        The budget of boxes.

    Raises
    ------
    ValueError
        Where a coordinate ``rho`` reads is unbounded.
    """
    n = len(lo)
    reads = np.zeros(n, dtype=bool)
    for p in rho.leaves:
        reads |= np.any(p.expr.matrix != 0.0, axis=0)
    lo, hi = np.asarray(lo, dtype=float).copy(), np.asarray(hi, dtype=float).copy()
    if not (np.all(np.isfinite(lo[reads])) and np.all(np.isfinite(hi[reads]))):
        raise ValueError("rho reads a coordinate the domain leaves unbounded")
    fixed = np.where(np.isfinite(lo), lo, np.where(np.isfinite(hi), hi, 0.0))
    lo[~reads], hi[~reads] = fixed[~reads], fixed[~reads]

    def centre(blo: Array, bhi: Array) -> Array:
        return 0.5 * blo + 0.5 * bhi

    best_x = centre(lo, hi)
    best = float(rho.value(best_x))
    heap = [(-_rho_upper(rho, Interval(lo, hi)), 0, lo, hi)]
    count, serial = 1, 1
    while heap:
        neg_up, _, blo, bhi = heap[0]
        if -neg_up - best <= tol or count >= boxes:
            break
        heapq.heappop(heap)
        j = int(np.argmax(np.where(reads, bhi - blo, -1.0)))
        mid = 0.5 * (blo[j] + bhi[j])
        for a, b in ((blo, np.where(np.arange(n) == j, mid, bhi)), (np.where(np.arange(n) == j, mid, blo), bhi)):
            c = centre(a, b)
            v = float(rho.value(c))
            if v > best:
                best, best_x = v, c
            up = _rho_upper(rho, Interval(a, b))
            count += 1
            if up > best:
                heapq.heappush(heap, (-up, serial, a, b))
                serial += 1
    upper = -heap[0][0] if heap else best
    return Bound(best, max(upper, best), best_x, count)
