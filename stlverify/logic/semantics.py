"""Robust semantics: exact space robustness on sampled traces, and the smooth soft-min.

Exact robustness follows Donze and Maler (paper Definition 2) on a sampled signal, with
the convention of rtamt's discrete-time offline monitor for windows that run past the end
of the trace: the window is cut at the last sample, and an empty window gives ``-inf``
for ``F`` and ``+inf`` for ``G``.  Each temporal operator costs O(N) on a uniform grid (van
Herk / Gil-Werman sliding min/max) and O(N log N) on a non-uniform one (sparse table).
``U`` is O(N w) in the window length w (monitoring only).

Smooth robustness (paper Assumption 2) replaces a conjunction of non-temporal formulas by
``rho = -(1/eta) ln sum_i exp(-eta h_i)`` over its flattened leaves, computed after
subtracting ``min h`` so nothing overflows.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..core.errors import FragmentError, TraceError
from .formula import Always, And, Bounds, Eventually, Formula, Not, Or, TrueFormula, Until
from .predicates import Predicate

__all__ = ["Signal", "robustness", "SoftMin", "leaves", "time_tolerance"]


@dataclass(frozen=True, slots=True, eq=False)
class Signal:
    """A sampled signal: strictly increasing ``times`` (shape (N,)) and ``states`` (N, n)."""

    times: NDArray[np.float64]
    states: NDArray[np.float64]

    def __init__(self, times: ArrayLike, states: ArrayLike) -> None:
        t = np.asarray(times, dtype=float)
        x = np.asarray(states, dtype=float)
        if x.ndim == 1:
            x = x[:, None]
        if t.ndim != 1 or t.size == 0:
            raise TraceError(f"times must be a non-empty 1-d array, got shape {t.shape}")
        if x.ndim != 2 or x.shape[0] != t.size:
            raise TraceError(f"states must have shape ({t.size}, n) to match the {t.size} times, got {x.shape}")
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(x))):
            raise TraceError("the trace holds NaN or infinite values; every sample must be a finite number")
        if t.size > 1 and not np.all(np.diff(t) > 0):
            k = int(np.argmin(np.diff(t) > 0)) + 1
            raise TraceError(f"times must be strictly increasing; sample {k} (t = {float(t[k])!r}) does not follow t = {float(t[k - 1])!r}")
        object.__setattr__(self, "times", t)
        object.__setattr__(self, "states", x)

    def __len__(self) -> int:
        return int(self.times.size)


# -- windows -------------------------------------------------------------------------------
def _uniform_step(t: NDArray[np.float64]) -> float | None:
    if t.size < 2:
        return 1.0
    dt = (t[-1] - t[0]) / (t.size - 1)
    if np.max(np.abs(np.diff(t) - dt)) <= 1e-9 * max(1.0, abs(dt)):
        return float(dt)
    return None


def _sliding(v: NDArray[np.float64], w: int, op: np.ufunc, ident: float) -> NDArray[np.float64]:
    """``out[i] = op(v[i : i + w])`` with ``v`` padded by ``ident`` (van Herk / Gil-Werman)."""
    n = v.size
    if w <= 1:
        return v.copy()
    w = min(w, n)
    if w == n:
        return op.accumulate(v[::-1])[::-1]
    total = -(-(n + w - 1) // w) * w
    pad = np.full(total, ident)
    pad[:n] = v
    blocks = pad.reshape(-1, w)
    prefix = op.accumulate(blocks, axis=1).ravel()
    suffix = op.accumulate(blocks[:, ::-1], axis=1)[:, ::-1].ravel()
    return op(suffix[:n], prefix[w - 1 : w - 1 + n])


def time_tolerance(t: NDArray[np.float64]) -> float:
    """Window ends within this of a sample time reach it (absorbs ``0.1 * 3 != 0.3``).

    Parameters
    ----------
    t : ndarray, shape (N,)
        The trace's sample times, ``N >= 1``.

    Returns
    -------
    float
        ``1e-9 * max(1, max |t|)``, in the unit of ``t``.
    """
    return 1e-9 * max(1.0, float(np.max(np.abs(t))))


def _window_indices(t: NDArray[np.float64], bounds: Bounds) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
    tol = time_tolerance(t)
    lo = np.searchsorted(t, t + bounds.a - tol, side="left")
    hi = np.searchsorted(t, t + bounds.b + tol, side="right") if math.isfinite(bounds.b) else np.full(t.size, t.size)
    return lo, hi  # window is [lo, hi), possibly empty


def _window_reduce(v: NDArray[np.float64], t: NDArray[np.float64], bounds: Bounds,
                   op: np.ufunc, ident: float) -> NDArray[np.float64]:
    n = v.size
    dt = _uniform_step(t)
    if dt is not None:
        tol = time_tolerance(t) / dt
        ka = int(math.ceil(bounds.a / dt - tol))
        kb = n if not math.isfinite(bounds.b) else int(math.floor(bounds.b / dt + tol))
        if kb < ka:  # no sample falls in any window, e.g. [1,1] on a grid of step 2
            return np.full(n, ident)
        shifted = np.full(n, ident)
        if ka < n:
            shifted[: n - ka] = v[ka:]
        return _sliding(shifted, kb - ka + 1, op, ident)
    lo, hi = _window_indices(t, bounds)
    return _sparse_reduce(v, lo, hi, op, ident)


def _sparse_reduce(v: NDArray[np.float64], lo: NDArray[np.intp], hi: NDArray[np.intp],
                   op: np.ufunc, ident: float) -> NDArray[np.float64]:
    """``op`` over ``v[lo_i : hi_i]`` for every i, by a sparse table (O(N log N))."""
    n = v.size
    table = [v]
    span = 1
    while 2 * span <= n:
        prev = table[-1]
        table.append(op(prev[:-span], prev[span:]))
        span *= 2
    length = hi - lo
    out = np.full(n, ident)
    ok = length > 0
    k = np.zeros(n, dtype=np.intp)
    k[ok] = np.floor(np.log2(length[ok])).astype(np.intp)
    for level in np.unique(k[ok]):
        sel = ok & (k == level)
        row = table[level]
        out[sel] = op(row[lo[sel]], row[hi[sel] - (1 << level)])
    return out


# -- exact robustness ------------------------------------------------------------------------
def robustness(formula: Formula, signal: Signal, *, eta: float | None = None) -> NDArray[np.float64]:
    """Space robustness of ``formula`` at every sample of ``signal``.

    Parameters
    ----------
    formula : Formula
    signal : Signal
        States of shape (N, n), n the dimension the formula's predicates were built for.
    eta : float, optional
        If given, conjunctions of non-temporal formulas are evaluated with the smooth
        soft-min of paper Assumption 2 (the "smooth" robustness the controller uses).

    Returns
    -------
    ndarray, shape (N,)
    """
    n = _formula_dim(formula)
    if n is not None and signal.states.shape[1] != n:
        raise TraceError(f"the formula is over {n} state coordinates but the trace has {signal.states.shape[1]}")
    return _rob(formula, signal, eta)


def _formula_dim(formula: Formula) -> int | None:
    for node in formula.walk():
        if isinstance(node, Predicate):
            return node.expr.n
    return None


def _rob(f: Formula, s: Signal, eta: float | None) -> NDArray[np.float64]:
    if eta is not None and isinstance(f, And) and not f.is_temporal:
        return SoftMin(f, eta).value(s.states)
    match f:
        case Predicate():
            return f.value(s.states)
        case TrueFormula():
            return np.full(len(s), np.inf)
        case Not(child=c):
            return -_rob(c, s, eta)
        case And(args=args):
            return np.minimum.reduce([_rob(a, s, eta) for a in args])
        case Or(args=args):
            return np.maximum.reduce([_rob(a, s, eta) for a in args])
        case Eventually(bounds=b, child=c):
            return _window_reduce(_rob(c, s, eta), s.times, b, np.maximum, -np.inf)
        case Always(bounds=b, child=c):
            return _window_reduce(_rob(c, s, eta), s.times, b, np.minimum, np.inf)
        case Until(left=l, bounds=b, right=r):
            return _until(_rob(l, s, eta), _rob(r, s, eta), s.times, b)
    raise TypeError(f"unknown formula node {type(f).__name__}")  # pragma: no cover


def _until(left: NDArray[np.float64], right: NDArray[np.float64], t: NDArray[np.float64],
           bounds: Bounds) -> NDArray[np.float64]:
    """``max_{t' in [t+a, t+b]} min(right(t'), min_{t'' in [t, t')} left(t''))``.

    The left operand must hold on ``[t, t')``, excluding ``t'`` itself: the discrete-time
    convention of rtamt, against which it is tested.
    """
    n = left.size
    lo, hi = _window_indices(t, bounds)
    out = np.full(n, -np.inf)
    run = _sparse_reduce(left, np.arange(n), lo, np.minimum, np.inf)  # min of left on [i, lo_i)
    width = int(np.max(hi - lo)) if n else 0
    for k in range(max(width, 0)):
        j = lo + k
        live = j < hi
        jj = np.minimum(j, n - 1)
        out = np.maximum(out, np.where(live, np.minimum(right[jj], run), -np.inf))
        run = np.where(live, np.minimum(run, left[jj]), run)
    return out


# -- smooth robustness ------------------------------------------------------------------------
def leaves(psi: Formula) -> tuple[Predicate, ...]:
    """The predicates of a non-temporal fragment formula, conjunctions flattened.

    ``!affine`` becomes the negated affine predicate; ``true`` contributes nothing.

    Parameters
    ----------
    psi : Formula
        A formula built from predicates, ``true``, ``&`` and ``!`` (``!!f`` is read as ``f``).

    Returns
    -------
    tuple of Predicate
        The predicates in the order they appear, left to right.

    Raises
    ------
    FragmentError
        For ``|``, temporal operators, or ``!`` of a non-affine predicate.
    """
    out: list[Predicate] = []

    def visit(f: Formula) -> None:
        match f:
            case Predicate():
                out.append(f)
            case TrueFormula():
                pass
            case And(args=args):
                for a in args:
                    visit(a)
            case Not(child=Not(child=c)):
                visit(c)
            case Not(child=Predicate() as p):
                neg = p.negated()
                if neg is None:
                    raise FragmentError(
                        f"'{f}' negates a {p.kind} predicate: -h is convex, not concave, "
                        "so the control law cannot use it (Assumption 4.1). Only affine predicates may be negated; "
                        "monitoring still accepts it")
                out.append(neg)
            case Not():
                raise FragmentError(f"'{f}': negation is allowed only on predicates (paper eq. (3)); "
                                    "push it inward or rewrite the formula")
            case Or():
                raise FragmentError(f"'{f}': disjunction is outside the control fragment (paper eq. (3)); "
                                    "it can be monitored but not controlled")
            case _:
                raise FragmentError(f"'{f}': temporal operators cannot appear inside a non-temporal formula psi")

    visit(psi)
    return tuple(out)




class SoftMin:
    """Smooth robustness ``rho(x) = -(1/eta) ln sum_i exp(-eta h_i(x))`` of a formula psi.

    It under-approximates the minimum: ``min h - ln(N)/eta <= rho <= min h``.

    Parameters
    ----------
    psi : Formula
        A non-temporal formula of the fragment (flattened by :func:`leaves`).
    eta : float
        Smoothing parameter, ``eta > 0``.
    compiled : bool
        Evaluate :meth:`value` and :meth:`gradient` with the compiled twin
        (:mod:`stlverify.logic._softmin`, within an ulp or so of numpy, several times faster on
        the closed loop's small batches) where every leaf is of the five predicate kinds, and
        with numpy otherwise.  It loads numba (about 0.8 s in a fresh process), so only runs
        that certify, and load the compiled certifier anyway, ask for it; numpy, the
        default, is the reference.
    """

    __slots__ = ("psi", "eta", "leaves", "_packed", "_support")

    def __init__(self, psi: Formula, eta: float, *, compiled: bool = False) -> None:
        if not (isinstance(eta, (int, float)) and math.isfinite(eta) and eta > 0):
            raise FragmentError(f"eta = {eta!r}: the smoothing parameter must be a positive number (Assumption 2)")
        self.psi = psi
        self.eta = float(eta)
        self.leaves = leaves(psi)
        if not self.leaves:
            raise FragmentError(f"'{psi}' has no predicates: there is nothing to control")
        self._packed: tuple | bool | None = None if compiled else False  # the compiled arrays; False: numpy
        self._support: list[tuple[NDArray[np.intp], NDArray[np.float64]]] | None = None

    def __reduce__(self) -> tuple:
        # the compiled arrays hold this process's function addresses: another process packs its own
        return _softmin_of, (self.psi, self.eta, self.compiled)

    @property
    def compiled(self) -> bool:
        """Whether :meth:`value` and :meth:`gradient` use the compiled twin (asked for, and no
        leaf outside the five kinds found so far)."""
        return self._packed is not False

    def compiled_arrays(self) -> tuple | None:
        """The leaves as the compiled evaluation takes them (:func:`stlverify.logic._softmin.pack`),
        for compiled code that evaluates rho itself; ``None`` where :attr:`compiled` is false."""
        if self._packed is None:
            from . import _softmin

            self._packed = _softmin.pack(self.leaves) or False
        return None if self._packed is False else self._packed

    # -- the compiled evaluation (:mod:`stlverify.logic._softmin`), numpy where it lacks a leaf --
    def _compiled(self, x: NDArray[np.float64], want_grad: bool) -> tuple[NDArray[np.float64], NDArray[np.float64]] | None:
        packed = self.compiled_arrays()
        if packed is None:
            return None
        from ._softmin import evaluate

        n = x.shape[-1] if x.ndim else 0
        if n != packed[2].shape[2]:  # numba reads past the arrays where numpy's matmul raises
            raise ValueError(f"rho takes states of {packed[2].shape[2]} components, got an array of shape {x.shape}")
        rows = np.ascontiguousarray(x.reshape(-1, n))
        value, grad = evaluate(rows, *packed, self.eta, want_grad)
        return value.reshape(x.shape[:-1]), grad.reshape(x.shape) if want_grad else grad

    def value(self, x: ArrayLike) -> NDArray[np.float64]:
        """``rho(x)`` for ``x`` of shape ``(..., n)``; result ``(...)``."""
        xa = np.asarray(x, dtype=float)
        got = self._compiled(xa, False)
        return got[0] if got is not None else self.value_reference(xa)

    def value_and_gradient(self, x: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """``(value(x), gradient(x))`` with the leaves and weights evaluated once."""
        xa = np.asarray(x, dtype=float)
        got = self._compiled(xa, True)
        return got if got is not None else self.value_and_gradient_reference(xa)

    def gradient(self, x: ArrayLike) -> NDArray[np.float64]:
        """``grad rho = sum_i w_i grad h_i``, shape ``(..., n)``."""
        return self.value_and_gradient(x)[1]

    # -- the numpy reference --------------------------------------------------------------
    def _h(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        return np.stack([p.value(x) for p in self.leaves], axis=-1)

    def _sums(self, h: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """Shifted exponentials (overflow-free), their sum and the soft-min."""
        hmin = h.min(axis=-1, keepdims=True)
        e = np.exp(-self.eta * (h - hmin))
        s = e.sum(axis=-1, keepdims=True)
        return e, s, (hmin - np.log(s) / self.eta)[..., 0]

    def _weights(self, h: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        e, s, value = self._sums(h)
        return e / s, value

    def value_reference(self, x: ArrayLike) -> NDArray[np.float64]:
        """:meth:`value` in numpy, the reference the compiled evaluation is tested against."""
        return self._sums(self._h(np.asarray(x, dtype=float)))[2]

    def value_and_gradient_reference(self, x: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """:meth:`value_and_gradient` in numpy (the reference)."""
        xa = np.asarray(x, dtype=float)
        w, value = self._weights(self._h(xa))
        grads = np.stack([p.gradient(xa) for p in self.leaves], axis=-2)
        return value, np.einsum("...i,...ij->...j", w, grads)

    def exact(self, x: ArrayLike) -> NDArray[np.float64]:
        """``min_i h_i(x)``, the exact (non-smooth) robustness of psi."""
        return self._h(np.asarray(x, dtype=float)).min(axis=-1)

    def hessian(self, x: ArrayLike) -> NDArray[np.float64]:
        """``sum w_i H_i - eta sum_{i<j} w_i w_j (g_i - g_j)(g_i - g_j)^T``, shape ``(..., n, n)``.

        With ``sum w_i = 1`` the pair sum is ``sum w_i g_i g_i^T - gbar gbar^T``, ``gbar = sum
        w_i g_i`` (expand the square and sum over ordered pairs), and each ``H_i = M_i^T D_i
        M_i`` and ``g_i g_i^T`` lives on the coordinates ``M_i`` reads.  So the cost is the sum
        of those blocks plus one ``n x n`` outer product, not ``#predicates^2 n^2``: a team's
        predicates each read one or two robots.  (A point value for the solvers and the
        predictor; the certificates' enclosures are the kernels'.)"""
        xa = np.asarray(x, dtype=float)
        w, _ = self._weights(self._h(xa))
        n = xa.shape[-1]
        out = np.zeros(xa.shape[:-1] + (n, n))
        gbar = np.zeros(xa.shape)
        for i, (p, (cols, m)) in enumerate(zip(self.leaves, self._supports())):
            y = p.expr(xa)
            g = np.einsum("...a,ai->...i", p._dh(y), m)  # the gradient on the support
            block = np.einsum("ai,...ab,bj->...ij", m, p._d2h(y), m) - self.eta * g[..., :, None] * g[..., None, :]
            wi = w[..., i]
            out[..., cols[:, None], cols[None, :]] += wi[..., None, None] * block
            gbar[..., cols] += wi[..., None] * g
        return out + self.eta * gbar[..., :, None] * gbar[..., None, :]

    def _supports(self) -> list[tuple[NDArray[np.intp], NDArray[np.float64]]]:
        """Per leaf, the coordinates its affine map reads and the map's columns there."""
        if self._support is None:
            self._support = [(cols, p.expr.matrix[:, cols]) for p in self.leaves
                             for cols in (np.flatnonzero(np.any(p.expr.matrix != 0.0, axis=0)),)]
        return self._support


def _softmin_of(psi: Formula, eta: float, compiled: bool) -> SoftMin:
    return SoftMin(psi, eta, compiled=compiled)

