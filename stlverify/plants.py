"""Plant models ``x' = f(x) + g(x) u + w``.

Each model gives ``f``, ``g``, their Jacobians (``jac_f`` of shape (n, n) and ``dg_dx`` of
shape (n, m, n) with ``dg_dx[i, k, j] = d g_ik / d x_j``), outward-rounded interval
enclosures of ``f``, ``g`` and ``dg_dx`` over a box, and a lower bound on
``lambda_min(g(x) g(x)^T)`` over all ``x`` for the paper's Assumption 1.

Models: :class:`SingleIntegrator`, :class:`LinearDrift`, :class:`Omnidirectional` (the
paper's three-wheeled robot), :class:`Unicycle` (for contrast: it fails Assumption 1), and
:class:`Stack`, which puts agents side by side (block-diagonal ``g``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import ClassVar, Sequence

import numpy as np
from numpy.typing import NDArray

from .errors import PlantError
from .intervals import Interval, point_matmul

__all__ = ["Plant", "SingleIntegrator", "LinearDrift", "Omnidirectional", "Unicycle", "Stack",
           "check_assumption1"]

Array = NDArray[np.float64]


class Plant:
    """Base class of plant models; ``n`` states, ``m`` inputs."""

    name: ClassVar[str] = "plant"
    n: int
    m: int

    def f(self, x: Array) -> Array:
        """Drift ``f(x)``, shape (n,)."""
        return np.zeros(self.n)

    def g(self, x: Array) -> Array:
        """Input matrix ``g(x)``, shape (n, m)."""
        raise NotImplementedError  # pragma: no cover

    def jac_f(self, x: Array) -> Array:
        return np.zeros((self.n, self.n))

    def dg_dx(self, x: Array) -> Array:
        return np.zeros((self.n, self.m, self.n))

    def f_many(self, xs: Array) -> Array:
        """``f`` at each row of ``xs`` (N, n): shape (N, n)."""
        return np.stack([self.f(x) for x in xs]) if len(xs) else np.zeros((0, self.n))

    def g_many(self, xs: Array) -> Array:
        """``g`` at each row of ``xs`` (N, n): shape (N, n, m)."""
        return np.stack([self.g(x) for x in xs]) if len(xs) else np.zeros((0, self.n, self.m))

    def enclose_f(self, box: Interval) -> Interval:
        return Interval.point(np.zeros(self.n))

    def enclose_g(self, box: Interval) -> Interval:
        raise NotImplementedError  # pragma: no cover

    def enclose_dg_dx(self, box: Interval) -> Interval:
        return Interval.point(np.zeros((self.n, self.m, self.n)))

    def enclose_g_dg(self, box: Interval) -> tuple[Interval, Interval]:
        """``(enclose_g(box), enclose_dg_dx(box))``; models override it to share work."""
        return self.enclose_g(box), self.enclose_dg_dx(box)

    def gram_lambda_min(self) -> float:
        """A lower bound of ``lambda_min(g(x) g(x)^T)`` valid for every ``x``."""
        raise NotImplementedError  # pragma: no cover

    def why_singular(self) -> str:
        return "g(x) g(x)^T is singular"

    def describe(self) -> str:
        return f"{self.name} (n={self.n}, m={self.m})"


def _lambda_min_gram(g: Array) -> float:
    if g.shape[1] < g.shape[0]:
        return 0.0
    return float(np.linalg.eigvalsh(g @ g.T).min())


@dataclass(frozen=True, slots=True)
class SingleIntegrator(Plant):
    """``x' = u`` (``g = I``), any dimension."""

    n: int
    name: ClassVar[str] = "single_integrator"

    @property
    def m(self) -> int:  # type: ignore[override]
        return self.n

    def g(self, x: Array) -> Array:
        return np.eye(self.n)

    def f_many(self, xs: Array) -> Array:
        return np.zeros_like(xs)

    def g_many(self, xs: Array) -> Array:
        return np.broadcast_to(np.eye(self.n), (len(xs), self.n, self.n)).copy()

    def enclose_g(self, box: Interval) -> Interval:
        return Interval.point(np.eye(self.n))

    def gram_lambda_min(self) -> float:
        return 1.0


@dataclass(frozen=True, slots=True, eq=False)
class LinearDrift(Plant):
    """``x' = A x + B u`` (``A`` (n, n), ``B`` (n, m))."""

    A: Array
    B: Array
    name: ClassVar[str] = "linear"

    def __post_init__(self) -> None:
        a = np.asarray(self.A, dtype=float)
        b = np.asarray(self.B, dtype=float)
        if a.ndim != 2 or a.shape[0] != a.shape[1]:
            raise PlantError(f"linear plant: A must be a square matrix, got shape {a.shape}")
        if b.ndim != 2 or b.shape[0] != a.shape[0]:
            raise PlantError(f"linear plant: B must have {a.shape[0]} rows (one per state), got shape {b.shape}")
        if not (np.all(np.isfinite(a)) and np.all(np.isfinite(b))):
            raise PlantError("linear plant: A and B must be finite")
        object.__setattr__(self, "A", a)
        object.__setattr__(self, "B", b)

    @property
    def n(self) -> int:  # type: ignore[override]
        return int(self.A.shape[0])

    @property
    def m(self) -> int:  # type: ignore[override]
        return int(self.B.shape[1])

    def f(self, x: Array) -> Array:
        return self.A @ x

    def jac_f(self, x: Array) -> Array:
        return self.A.copy()

    def g(self, x: Array) -> Array:
        return self.B.copy()

    def f_many(self, xs: Array) -> Array:
        return xs @ self.A.T

    def g_many(self, xs: Array) -> Array:
        return np.broadcast_to(self.B, (len(xs),) + self.B.shape).copy()

    def enclose_f(self, box: Interval) -> Interval:
        return point_matmul(self.A, box)

    def enclose_g(self, box: Interval) -> Interval:
        return Interval.point(self.B)

    def gram_lambda_min(self) -> float:
        return _lambda_min_gram(self.B)

    def why_singular(self) -> str:
        return (f"B B^T is singular (B has rank {np.linalg.matrix_rank(self.B)} for {self.n} states): "
                "every state needs an independent input direction")


def _rotation(theta: float) -> Array:
    c, s = math.cos(theta), math.sin(theta)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _interval_times_point(a: Interval, b: Array) -> Interval:
    """``a @ b`` for an interval matrix ``a`` and a float matrix ``b``."""
    t = point_matmul(b.T, Interval(a.lo.T, a.hi.T))
    return Interval(t.lo.T, t.hi.T)


@dataclass(frozen=True, slots=True, eq=False)
class Omnidirectional(Plant):
    """The paper's three-wheeled omnidirectional robot, state ``(x1, x2, heading)``.

    ``g(x) = Rot(x3) (B^T)^{-1} R`` with ``B = [[0, cos(pi/6), -cos(pi/6)],
    [-1, sin(pi/6), sin(pi/6)], [L, L, L]]``; ``L`` body radius, ``R`` wheel radius (metres).
    """

    L: float = 0.2
    R: float = 0.02
    base: Array = field(init=False, repr=False)
    name: ClassVar[str] = "omnidirectional"
    n: ClassVar[int] = 3  # type: ignore[misc]
    m: ClassVar[int] = 3  # type: ignore[misc]

    def __post_init__(self) -> None:
        for key, v in (("L", self.L), ("R", self.R)):
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise PlantError(f"omnidirectional plant: {key} = {v!r} must be a positive length in metres")
        c, s = math.cos(math.pi / 6), math.sin(math.pi / 6)
        b = np.array([[0.0, c, -c], [-1.0, s, s], [self.L, self.L, self.L]])
        object.__setattr__(self, "base", np.linalg.inv(b.T) * self.R)

    def g(self, x: Array) -> Array:
        return _rotation(float(x[2])) @ self.base

    def f_many(self, xs: Array) -> Array:
        return np.zeros_like(xs)

    def g_many(self, xs: Array) -> Array:
        c, s = np.cos(xs[:, 2]), np.sin(xs[:, 2])
        rot = np.zeros((len(xs), 3, 3))
        rot[:, 0, 0], rot[:, 0, 1], rot[:, 1, 0], rot[:, 1, 1], rot[:, 2, 2] = c, -s, s, c, 1.0
        return rot @ self.base

    def dg_dx(self, x: Array) -> Array:
        c, s = math.cos(float(x[2])), math.sin(float(x[2]))
        drot = np.array([[-s, -c, 0.0], [c, -s, 0.0], [0.0, 0.0, 0.0]])
        out = np.zeros((3, 3, 3))
        out[:, :, 2] = drot @ self.base
        return out

    def enclose_g(self, box: Interval) -> Interval:
        return self._g_from(box[2].cos(), box[2].sin())

    def enclose_g_dg(self, box: Interval) -> tuple[Interval, Interval]:
        c, s = box[2].cos(), box[2].sin()
        return self._g_from(c, s), self._dg_from(c, s)

    def _g_from(self, c: Interval, s: Interval) -> Interval:
        lo = np.array([[c.lo, -s.hi, 0.0], [s.lo, c.lo, 0.0], [0.0, 0.0, 1.0]], dtype=float)
        hi = np.array([[c.hi, -s.lo, 0.0], [s.hi, c.hi, 0.0], [0.0, 0.0, 1.0]], dtype=float)
        return _interval_times_point(Interval(lo, hi), self.base)

    def enclose_dg_dx(self, box: Interval) -> Interval:
        th = box[2]
        return self._dg_from(th.cos(), th.sin())

    def _dg_from(self, c: Interval, s: Interval) -> Interval:
        zero = Interval.point(0.0)
        rows = [[-s, -c, zero], [c, -s, zero], [zero, zero, zero]]
        drot = Interval(np.array([[e.lo for e in r] for r in rows], dtype=float),
                        np.array([[e.hi for e in r] for r in rows], dtype=float))
        block = _interval_times_point(drot, self.base)
        lo = np.zeros((3, 3, 3))
        hi = np.zeros((3, 3, 3))
        lo[:, :, 2], hi[:, :, 2] = block.lo, block.hi
        return Interval(lo, hi)

    def gram_lambda_min(self) -> float:
        # Rot(x3) is orthogonal, so g g^T = Rot (M M^T) Rot^T has the eigenvalues of M M^T.
        return _lambda_min_gram(self.base)


@dataclass(frozen=True, slots=True)
class Unicycle(Plant):
    """``x1' = v cos x3, x2' = v sin x3, x3' = omega``: two inputs for three states."""

    name: ClassVar[str] = "unicycle"
    n: ClassVar[int] = 3  # type: ignore[misc]
    m: ClassVar[int] = 2  # type: ignore[misc]

    def g(self, x: Array) -> Array:
        c, s = math.cos(float(x[2])), math.sin(float(x[2]))
        return np.array([[c, 0.0], [s, 0.0], [0.0, 1.0]])

    def dg_dx(self, x: Array) -> Array:
        c, s = math.cos(float(x[2])), math.sin(float(x[2]))
        out = np.zeros((3, 2, 3))
        out[0, 0, 2], out[1, 0, 2] = -s, c
        return out

    def enclose_g(self, box: Interval) -> Interval:
        c, s = box[2].cos(), box[2].sin()
        return Interval(np.array([[c.lo, 0.0], [s.lo, 0.0], [0.0, 1.0]], dtype=float),
                        np.array([[c.hi, 0.0], [s.hi, 0.0], [0.0, 1.0]], dtype=float))

    def enclose_dg_dx(self, box: Interval) -> Interval:
        c, s = box[2].cos(), box[2].sin()
        lo, hi = np.zeros((3, 2, 3)), np.zeros((3, 2, 3))
        lo[0, 0, 2], hi[0, 0, 2] = -s.hi, -s.lo
        lo[1, 0, 2], hi[1, 0, 2] = c.lo, c.hi
        return Interval(lo, hi)

    def gram_lambda_min(self) -> float:
        return 0.0

    def why_singular(self) -> str:
        return ("the unicycle has 2 inputs for 3 states, so g(x) g(x)^T (3 x 3, rank 2) is singular at every x: "
                "it cannot move sideways (nonholonomic). Use the omnidirectional robot, or a single integrator "
                "for the position only")


@dataclass(frozen=True, slots=True)
class Stack(Plant):
    """Agents side by side: block-diagonal ``f`` and ``g`` (paper section V)."""

    agents: tuple[Plant, ...]
    name: ClassVar[str] = "stack"

    @property
    def n(self) -> int:  # type: ignore[override]
        return sum(a.n for a in self.agents)

    @property
    def m(self) -> int:  # type: ignore[override]
        return sum(a.m for a in self.agents)

    def _slices(self) -> list[tuple[slice, slice, Plant]]:
        out, i, k = [], 0, 0
        for a in self.agents:
            out.append((slice(i, i + a.n), slice(k, k + a.m), a))
            i, k = i + a.n, k + a.m
        return out

    def f(self, x: Array) -> Array:
        return np.concatenate([a.f(x[sx]) for sx, _, a in self._slices()])

    def g(self, x: Array) -> Array:
        out = np.zeros((self.n, self.m))
        for sx, su, a in self._slices():
            out[sx, su] = a.g(x[sx])
        return out

    def jac_f(self, x: Array) -> Array:
        out = np.zeros((self.n, self.n))
        for sx, _, a in self._slices():
            out[sx, sx] = a.jac_f(x[sx])
        return out

    def f_many(self, xs: Array) -> Array:
        return np.concatenate([a.f_many(xs[:, sx]) for sx, _, a in self._slices()], axis=1)

    def g_many(self, xs: Array) -> Array:
        out = np.zeros((len(xs), self.n, self.m))
        for sx, su, a in self._slices():
            out[:, sx, su] = a.g_many(xs[:, sx])
        return out

    def dg_dx(self, x: Array) -> Array:
        out = np.zeros((self.n, self.m, self.n))
        for sx, su, a in self._slices():
            out[sx, su, sx] = a.dg_dx(x[sx])
        return out

    def enclose_f(self, box: Interval) -> Interval:
        parts = [a.enclose_f(box[sx]) for sx, _, a in self._slices()]
        return Interval(np.concatenate([p.lo for p in parts]), np.concatenate([p.hi for p in parts]))

    def _block(self, shape: tuple[int, ...], parts: Sequence[tuple[tuple[slice, ...], Interval]]) -> Interval:
        lo, hi = np.zeros(shape), np.zeros(shape)
        for key, p in parts:
            lo[key], hi[key] = p.lo, p.hi
        return Interval(lo, hi)

    def enclose_g(self, box: Interval) -> Interval:
        return self._block((self.n, self.m), [((sx, su), a.enclose_g(box[sx])) for sx, su, a in self._slices()])

    def enclose_dg_dx(self, box: Interval) -> Interval:
        return self._block((self.n, self.m, self.n),
                           [((sx, su, sx), a.enclose_dg_dx(box[sx])) for sx, su, a in self._slices()])

    def enclose_g_dg(self, box: Interval) -> tuple[Interval, Interval]:
        parts = [(sx, su, *a.enclose_g_dg(box[sx])) for sx, su, a in self._slices()]
        return (self._block((self.n, self.m), [((sx, su), g) for sx, su, g, _ in parts]),
                self._block((self.n, self.m, self.n), [((sx, su, sx), dg) for sx, su, _, dg in parts]))

    def gram_lambda_min(self) -> float:
        return min(a.gram_lambda_min() for a in self.agents)

    def why_singular(self) -> str:
        bad = [f"agent {i + 1} ({a.name}): {a.why_singular()}" for i, a in enumerate(self.agents)
               if a.gram_lambda_min() <= 0]
        return "; ".join(bad)

    def describe(self) -> str:
        return " + ".join(a.describe() for a in self.agents)


def check_assumption1(plant: Plant, *, tol: float = 1e-12) -> float:
    """Return ``lambda_min`` of ``g g^T`` or raise :class:`PlantError` saying why it fails."""
    lam = plant.gram_lambda_min()
    if not lam > tol:
        raise PlantError(f"Assumption 1 fails for the {plant.describe()} plant: {plant.why_singular()}")
    return lam


