"""Plant models ``x' = f(x) + g(x) u + w``.

Each model gives ``f``, ``g``, their Jacobians (``jac_f`` of shape (n, n) and ``dg_dx`` of
shape (n, m, n) with ``dg_dx[i, k, j] = d g_ik / d x_j``), outward-rounded interval
enclosures of ``f``, ``g`` and ``dg_dx`` over a box, and a lower bound on
``lambda_min(g(x) g(x)^T)`` over all ``x`` for the paper's Assumption 1.

Models: :class:`SingleIntegrator`, :class:`LinearDrift`, :class:`Omnidirectional` (the
paper's three-wheeled robot), :class:`Unicycle` (for contrast: it fails Assumption 1),
:class:`~stlverify.control.expression_plant.ExpressionPlant` (a user's own ``f`` and ``g``
written as expressions, with every derivative, enclosure and flow compiled from them, in its
own module), and :class:`Stack`, which puts agents
side by side (block-diagonal ``g``).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field
from typing import Any, Callable, ClassVar, Sequence

import numpy as np
from numpy.typing import NDArray

from ..core.series import PHI_SERIES
from ..core.errors import PlantError
from ..core.intervals import Interval, point_matmul, scalar_trig

__all__ = ["Plant", "SingleIntegrator", "LinearDrift", "Omnidirectional", "Unicycle", "Stack",
           "check_assumption1"]

Array = NDArray[np.float64]

#: the most entries of ``g`` one batch of :meth:`Plant.g_transpose_times` builds
_ROWS_CHUNK = 1 << 21


class Plant:
    """Base class of plant models; ``n`` states, ``m`` inputs."""

    name: ClassVar[str] = "plant"
    #: whether the model is a user's expressions (:class:`~stlverify.control.expression_plant.ExpressionPlant`):
    #: a :class:`Stack` of such agents integrates them in one compiled flow
    #: (:meth:`~stlverify.control.expression_plant.ExpressionPlant.held_together`) and encloses
    #: ``g K`` agent by agent, which their generated code does more tightly than ``g`` times ``K``
    expressions: ClassVar[bool] = False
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

    def agent_blocks(self) -> tuple[tuple[slice, slice], ...]:
        """Each agent's ``(states, inputs)``: the agent's inputs move its states alone
        (``g`` is block-diagonal over the agents).  One agent, the whole plant, unless the
        plant is a :class:`Stack`."""
        return ((slice(0, self.n), slice(0, self.m)),)

    def g_transpose_times(self, xs: Array, vs: Array, absolute: bool = False) -> Array:
        """``g(x)^T v`` (or ``|g(x)|^T v``) at each row of ``xs`` (N, n) with its ``vs`` (N, n):
        shape (N, m), in chunks of rows (the (N, n, m) ``g`` of a team's whole trace is
        gigabytes), each row's floats as in one call."""
        if not len(xs):
            return np.zeros((0, self.m))
        step = max(1, _ROWS_CHUNK // (self.n * self.m))
        parts = []
        for i in range(0, len(xs), step):
            g = self.g_many(xs[i:i + step])
            parts.append(np.einsum("kim,ki->km", np.abs(g) if absolute else g, vs[i:i + step]))
        return np.concatenate(parts)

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

    def enclose_velocity(self, box: Interval, u: Array) -> Interval:
        """An enclosure (n,) of ``f(x) + g(x) u`` over ``box`` for a point input ``u``."""
        return self.enclose_f(box) + (self.enclose_g(box) * Interval.point(u)[None, :]).sum(axis=1)

    def enclose_input_map(self, box: Interval, gain: Array) -> tuple[Interval, Interval]:
        """Enclosures of ``g K`` (n, m) and ``d(g K)/dx`` (n, m, n) over ``box`` for a point
        matrix ``K`` (m, m): the law's input map and its derivative."""
        g, dg = self.enclose_g_dg(box)
        n, m = g.shape
        gk = point_matmul(gain.T, Interval(g.lo.T, g.hi.T))  # (K^T g^T) = (g K)^T
        dlo = np.moveaxis(dg.lo, 1, 0).reshape(m, n * n)  # (m, n*n): column (i, j)
        dhi = np.moveaxis(dg.hi, 1, 0).reshape(m, n * n)
        dk = point_matmul(gain.T, Interval(dlo, dhi))
        return (Interval(gk.lo.T, gk.hi.T),
                Interval(np.moveaxis(dk.lo.reshape(m, n, n), 0, 1), np.moveaxis(dk.hi.reshape(m, n, n), 0, 1)))

    def gram_lambda_min(self) -> float:
        """A lower bound of ``lambda_min(g(x) g(x)^T)`` valid for every ``x``."""
        raise NotImplementedError  # pragma: no cover

    def held_flow(self, x0: Array, u: Array, w: Array, s: Array) -> Array | None:
        """The exact state under a held input: ``x(s)`` of ``x' = f(x) + g(x) u + w`` from
        ``x(0) = x0`` with ``u`` (m,) and the disturbance ``w`` (n,) constant, at the elapsed
        times ``s`` (N,); shape (N, n).  ``None`` where the model has no closed form (the
        simulator then integrates numerically)."""
        flow = self.held(x0, u, w)
        return None if flow is None else flow(np.asarray(s, dtype=float))

    def held(self, x0: Array, u: Array, w: Array, *, compiled: bool = False) -> Callable[[Array], Array] | None:
        """:meth:`held_flow` as a function of the elapsed times alone, ``s (N,) -> (N, n)``,
        with everything that does not depend on ``s`` computed once (the simulator evaluates
        one hold at many times); ``None`` where the model has no closed form.  ``compiled``:
        evaluate the same closed form with :mod:`stlverify.control._flows` (numba) where it
        has one, as the certified runs do."""
        return None

    def balanced_gain(self, p: Array, x: Array) -> Array:
        """A constant symmetric positive definite ``K`` (m, m) with ``g(x) K g(x)^T = diag(p)``
        at the state ``x`` (for a constant ``g``, at every state).  Raises
        :class:`PlantError` if the model is not fully actuated there."""
        return _constant_balanced_gain(self.g(np.asarray(x, dtype=float)), np.asarray(p, dtype=float),
                                       self.describe())

    def why_singular(self) -> str:
        return "g(x) g(x)^T is singular"

    def describe(self) -> str:
        return f"{self.name} (n={self.n}, m={self.m})"

    @property
    def domain(self) -> tuple[Array, Array] | None:
        """The box ``(lo, hi)`` (n,) on which the model's assumptions were checked, outside
        of which nothing is certified; ``None``: every state (the built-in models)."""
        return None


def _constant_balanced_gain(b: Array, p: Array, what: str) -> Array:
    """``K`` with ``b K b^T = diag(p)`` for a constant ``b`` (n, m) of full row rank:
    ``b^+ diag(p) b^+T``, plus the projector on ``b``'s null space (which ``b`` does not
    see) scaled to the mean of ``p`` so that ``K`` is positive definite when ``m > n``."""
    n, m = b.shape
    if m < n or np.linalg.matrix_rank(b) < n:
        raise PlantError(f"the {what} plant has no constant balanced gain: its input matrix (rank "
                         f"{np.linalg.matrix_rank(b)}, {m} inputs) does not reach all {n} states")
    pinv = np.linalg.pinv(b)
    k = pinv @ np.diag(p) @ pinv.T
    if m > n:
        k = k + float(np.mean(p)) * (np.eye(m) - pinv @ b)
    return 0.5 * (k + k.T)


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

    def held(self, x0: Array, u: Array, w: Array, *, compiled: bool = False) -> Callable[[Array], Array]:
        if compiled:
            flows = _flows()
            return flows.CompiledFlow(flows.INTEGRATOR, x0, u + w, w)
        start, v = x0[None, :], (u + w)[None, :]
        return lambda s: start + s[:, None] * v

    def balanced_gain(self, p: Array, x: Array) -> Array:
        return np.diag(np.asarray(p, dtype=float))


@dataclass(frozen=True, slots=True, eq=False)
class LinearDrift(Plant):
    """``x' = A x + B u`` (``A`` (n, n), ``B`` (n, m))."""

    A: Array
    B: Array
    name: ClassVar[str] = "linear"
    _eig: Any = field(init=False, repr=False, default=None)  # A's eigendecomposition, once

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
        object.__setattr__(self, "_eig", _eigen(a))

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

    def held(self, x0: Array, u: Array, w: Array, *, compiled: bool = False) -> Callable[[Array], Array]:
        """``x(s) = e^(A s) x0 + (int_0^s e^(A r) dr) c`` with ``c = B u + w``: through the
        eigenvectors of ``A`` when they are well conditioned (``compiled``: by
        :func:`stlverify.control._flows.held_states`), otherwise through the exponential of
        ``M = [[A, c], [0, 0]]`` (:class:`_SeriesFlow`)."""
        c = self.B @ u + w
        eig = self._eig
        if eig is None:
            n = self.n
            aug = np.zeros((n + 1, n + 1))
            aug[:n, :n], aug[:n, n] = self.A, c
            return _SeriesFlow(aug, x0)
        lam, vec, inv = eig
        a, b = inv @ x0.astype(complex), inv @ c.astype(complex)
        if compiled:
            flows = _flows()
            return flows.CompiledFlow(flows.EIGEN, x0, c, w, lam, vec, a, b)
        start = x0[None, :]

        def flow(s: Array) -> Array:
            z = lam[None, :] * s[:, None]
            small = np.abs(z) < PHI_SERIES  # phi by its series there (a subnormal z overflows the quotient)
            with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
                phi = np.expm1(z) / np.where(small, 1.0, z)
            zs = z[small]
            phi[small] = 1.0 + zs * (0.5 + zs * (1.0 / 6.0 + zs * (1.0 / 24.0)))
            y = np.exp(z) * a[None, :] + phi * s[:, None] * b[None, :]
            out = np.real(y @ vec.T)
            out[s == 0.0] = start  # the start exactly
            return out
        return flow

    def why_singular(self) -> str:
        return (f"B B^T is singular (B has rank {np.linalg.matrix_rank(self.B)} for {self.n} states): "
                "every state needs an independent input direction")


#: ``A``'s eigenvector matrix is used for the held flow only below this condition number,
#: so the flow's relative error stays near ``1e-12``; otherwise the matrix exponential.
EIGEN_COND_MAX = 1e4
#: ... and only if it reproduces ``A``: ``max |V diag(lam) V^-1 - A|`` at most this times
#: ``max |A|`` (correct decompositions with ``cond(V) <= 1e4``, n from 2 to 12, were measured
#: within 1.1e-12; rejecting one only costs speed, the exponential is exact too)
EIGEN_RESIDUAL_MAX = 1e-10


def _eigen(a: Array) -> tuple[Array, Array, Array] | None:
    """``A``'s eigen-decomposition, or ``None`` where it is ill-conditioned or wrong.

    LAPACK's ``geev`` can return a wrong decomposition with a perfectly conditioned
    eigenvector matrix: for ``A = [[0, 1.1e-308], [-0.22, -0.11]]`` (a subnormal entry, drawn
    by the always-task suite) it gives the eigenvector ``(1, 0)`` for the eigenvalue 0, so the
    held flow ignored ``A[1, 0] x_0`` and the state moved faster than the certified speed
    bound (counterexamples/certified-etc-always/a3f97210b7ddfb2c).  The residual check sends
    such a matrix to the matrix exponential."""
    lam, vec = np.linalg.eig(a)
    if not np.all(np.isfinite(vec)) or np.linalg.cond(vec) > EIGEN_COND_MAX:
        return None
    inv = np.linalg.inv(vec)
    residual = float(np.abs(vec @ (lam[:, None] * inv) - a).max())
    if not residual <= EIGEN_RESIDUAL_MAX * max(float(np.abs(a).max()), np.finfo(float).tiny):
        return None
    return lam, vec, inv


class _SeriesFlow:
    """``x(s)``, the first ``n`` entries of ``e^(M s) (x0, 1)``, for any ``M`` (a Jordan block
    has no eigenvector basis): the Taylor series about the anchor ``s_j = j / ||M||_1`` below
    ``s``, where ``||M (s - s_j)||_1 <= 1`` makes :data:`SERIES_TERMS` terms exact to double
    precision (the remainder is below ``e / 19!``, 2e-17, of the anchor's state).  The
    anchors' states come from ``scipy.linalg.expm`` once each; the series coefficients
    ``M^k y_j / k!`` are computed once per anchor, so each evaluation is one matrix product."""

    def __init__(self, aug: Array, x0: Array) -> None:
        self.aug, self.n = aug, x0.size
        norm = float(np.abs(aug).sum(axis=0).max())
        self.step = 1.0 / norm if norm > 0 else math.inf
        self.powers = np.arange(SERIES_TERMS + 1)
        self.coef: dict[int, Array] = {0: self._coefficients(np.append(x0, 1.0))}

    def _coefficients(self, y: Array) -> Array:
        out = np.empty((SERIES_TERMS + 1, y.size))
        out[0] = y
        for k in range(1, SERIES_TERMS + 1):
            out[k] = (self.aug @ out[k - 1]) / k
        return out

    def _anchor(self, j: int) -> Array:
        if j not in self.coef:
            from scipy.linalg import expm

            self.coef[j] = self._coefficients(expm(self.aug * (j * self.step)) @ self.coef[0][0])
        return self.coef[j]

    def __call__(self, s: Array) -> Array:
        j = np.floor(s / self.step).astype(np.int64) if math.isfinite(self.step) else np.zeros(s.size, np.int64)
        if s.size and j[0] == j[-1] and (j == j[0]).all():  # the usual scan chunk: one anchor
            return self._series(int(j[0]), s)
        out = np.empty((s.size, self.n))
        for a in np.unique(j).tolist():
            sel = j == a
            out[sel] = self._series(a, s[sel])
        return out

    def _series(self, a: int, s: Array) -> Array:
        """The states at the times ``s`` (all past anchor ``a``) from that anchor's series."""
        ds = s - a * self.step if a else s
        return ((ds[:, None] ** self.powers[None, :]) @ self._anchor(a))[:, :self.n]


#: terms of :class:`_SeriesFlow`'s Taylor series
SERIES_TERMS = 18


@functools.lru_cache(maxsize=1)
def _flows() -> Any:
    """:mod:`stlverify.control._flows` (numba), imported on first use so that it stays out of
    start-up; cached afterwards (an import statement costs about 1.4 us, once an update)."""
    from . import _flows as module

    return module


def _rotation(theta: float) -> Array:
    c, s = math.cos(theta), math.sin(theta)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _team_flow(bases: Array, x0: Array, u: Array, w: Array, compiled: bool = False) -> Callable[[Array], Array]:
    """The held flows of ``A`` omnidirectional robots at once, as a function of the elapsed
    times ``s`` (N,) -> (N, A, 3): bases (A, 3, 3), states, inputs and disturbances (A, 3);
    ``compiled``: by :func:`stlverify.control._flows.held_states`, as a
    :class:`~stlverify.control._flows.CompiledFlow` whose states are (N, 3 A), with the body
    velocities ``M u`` from :func:`~stlverify.control._flows.body_velocities` (summed in
    order; ``einsum``'s SIMD sums can differ by an ulp)."""
    if compiled:  # (N, n) rather than (N, A, 3): the callers reshape it to that anyway
        flows = _flows()
        return flows.CompiledFlow(flows.TEAM, x0, flows.body_velocities(bases, u.ravel()), w)
    v = np.einsum("aij,aj->ai", bases, u)
    rate = (v[:, 2] + w[:, 2])[None, :]
    p1, p2, th = x0[None, :, 0], x0[None, :, 1], x0[None, :, 2]
    v1, v2, w1, w2 = v[None, :, 0], v[None, :, 1], w[None, :, 0], w[None, :, 1]

    def flow(s: Array) -> Array:
        sc_ = s[:, None]
        half = 0.5 * rate * sc_
        sc = sc_ * np.sinc(half / math.pi)
        mid = th + half
        c, sn = sc * np.cos(mid), sc * np.sin(mid)
        out = np.empty((s.size, x0.shape[0], 3))
        out[..., 0] = p1 + c * v1 - sn * v2 + w1 * sc_
        out[..., 1] = p2 + sn * v1 + c * v2 + w2 * sc_
        out[..., 2] = th + rate * sc_
        return out
    return flow


def _imul(alo: Array, ahi: Array, blo: Array, bhi: Array) -> tuple[Array, Array]:
    """Outward-rounded interval products, elementwise on arrays."""
    p = np.stack([alo * blo, alo * bhi, ahi * blo, ahi * bhi])
    return np.nextafter(p.min(axis=0), -np.inf), np.nextafter(p.max(axis=0), np.inf)


def _team_velocity(bases: Array, lo: Array, hi: Array, u: Array) -> tuple[Array, Array]:
    """Enclosures (A, 3) of ``Rot(x3) (M u)`` for ``A`` robots over their boxes ``[lo, hi]``
    (A, 3): the body velocity ``M u`` is a point up to its rounding (bounded by
    ``4 eps |M| |u|``), and only the heading's cosine and sine are intervals."""
    v = np.einsum("aij,aj->ai", bases, u)
    err = 4.0 * float(np.finfo(float).eps) * np.einsum("aij,aj->ai", np.abs(bases), np.abs(u)) + 1e-300
    vlo, vhi = np.nextafter(v - err, -np.inf), np.nextafter(v + err, np.inf)
    c_lo, c_hi, s_lo, s_hi = np.array([scalar_trig(a, b, 0.0) + scalar_trig(a, b, 0.5 * math.pi)
                                       for a, b in zip(lo[:, 2].tolist(), hi[:, 2].tolist())]).T
    a_lo, a_hi = _imul(c_lo, c_hi, vlo[:, 0], vhi[:, 0])
    b_lo, b_hi = _imul(-s_hi, -s_lo, vlo[:, 1], vhi[:, 1])
    e_lo, e_hi = _imul(s_lo, s_hi, vlo[:, 0], vhi[:, 0])
    f_lo, f_hi = _imul(c_lo, c_hi, vlo[:, 1], vhi[:, 1])
    out_lo = np.column_stack([np.nextafter(a_lo + b_lo, -np.inf), np.nextafter(e_lo + f_lo, -np.inf), vlo[:, 2]])
    out_hi = np.column_stack([np.nextafter(a_hi + b_hi, np.inf), np.nextafter(e_hi + f_hi, np.inf), vhi[:, 2]])
    return out_lo, out_hi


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

    def enclose_velocity(self, box: Interval, u: Array) -> Interval:
        """``Rot(x3) (M u)`` (:func:`_team_velocity`)."""
        lo, hi = _team_velocity(self.base[None], box.lo[None], box.hi[None], u[None])
        return Interval._new(lo[0], hi[0])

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

    def held(self, x0: Array, u: Array, w: Array, *, compiled: bool = False) -> Callable[[Array], Array]:
        """The heading turns at the constant rate ``Omega = (M u)_3 + w_3``; the position
        integrates the rotated body velocity: ``int_0^s Rot(th0 + Omega r) dr v =
        s [[C, -S], [S, C]] v`` with ``C + i S = exp(i (th0 + Omega s / 2)) sinc(Omega s / 2)``,
        which has no cancellation as ``Omega -> 0`` (:func:`_team_flow`)."""
        team = _team_flow(self.base[None], x0[None], u[None], w[None], compiled)
        return team if compiled else lambda s: team(s)[:, 0, :]

    def balanced_gain(self, p: Array, x: Array) -> Array:
        """``K = M^-1 Rot(x3)^T diag(p) Rot(x3) M^-T``, so that ``g K g^T = diag(p)`` at the
        heading ``x3``; at another heading ``th`` it is ``Rot(th - x3) diag(p) Rot(th - x3)^T``,
        which is ``diag(p)`` again when ``p_1 = p_2`` (the rotation commutes with a metric
        equal on both position axes)."""
        rot = _rotation(float(np.asarray(x, dtype=float)[2]))
        inv = np.linalg.inv(self.base)
        k = inv @ rot.T @ np.diag(np.asarray(p, dtype=float)) @ rot @ inv.T
        return 0.5 * (k + k.T)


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


@functools.lru_cache(maxsize=64)
def _robot_bases(stack: "Stack") -> Array | None:
    """:meth:`Stack._robots`, once per plant."""
    if all(isinstance(a, Omnidirectional) for a in stack.agents):
        bases = np.stack([a.base for a in stack.agents])  # type: ignore[attr-defined]
        bases.flags.writeable = False
        return bases
    return None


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

    def agent_blocks(self) -> tuple[tuple[slice, slice], ...]:
        return tuple((sx, su) for sx, su, _ in self._slices())

    def g_transpose_times(self, xs: Array, vs: Array, absolute: bool = False) -> Array:
        # agent by agent: g is block-diagonal, so this costs the agents' blocks, not n x m
        if not len(xs):
            return np.zeros((0, self.m))
        return np.concatenate([a.g_transpose_times(xs[:, sx], vs[:, sx], absolute) for sx, _, a in self._slices()],
                              axis=1)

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

    def _robots(self) -> Array | None:
        """The robots' bases (A, 3, 3) if every agent is an omnidirectional robot: their
        flows and velocities are then computed for the whole team at once (stacked once per
        plant, read-only)."""
        return _robot_bases(self)

    def enclose_velocity(self, box: Interval, u: Array) -> Interval:
        bases = self._robots()
        if bases is not None:
            lo, hi = _team_velocity(bases, box.lo.reshape(-1, 3), box.hi.reshape(-1, 3), u.reshape(-1, 3))
            return Interval._new(lo.ravel(), hi.ravel())
        parts = [a.enclose_velocity(box[sx], u[su]) for sx, su, a in self._slices()]
        return Interval(np.concatenate([p.lo for p in parts]), np.concatenate([p.hi for p in parts]))

    def enclose_input_map(self, box: Interval, gain: Array) -> tuple[Interval, Interval]:
        """Agent by agent where an agent is an expression plant (which encloses ``g K`` more
        tightly than ``g`` times ``K``) and ``K`` is block-diagonal over the agents, else from
        the whole ``g``."""
        slices = self._slices()
        inside = np.zeros(gain.shape, dtype=bool)
        for _, su, _ in slices:
            inside[su, su] = True
        if np.any(gain[~inside] != 0.0) or not any(a.expressions for a in self.agents):
            return Plant.enclose_input_map(self, box, gain)
        parts = [(sx, su, *a.enclose_input_map(box[sx], gain[su, su])) for sx, su, a in slices]
        return (self._block((self.n, self.m), [((sx, su), g) for sx, su, g, _ in parts]),
                self._block((self.n, self.m, self.n), [((sx, su, sx), dg) for sx, su, _, dg in parts]))

    def enclose_g_dg(self, box: Interval) -> tuple[Interval, Interval]:
        parts = [(sx, su, *a.enclose_g_dg(box[sx])) for sx, su, a in self._slices()]
        return (self._block((self.n, self.m), [((sx, su), g) for sx, su, g, _ in parts]),
                self._block((self.n, self.m, self.n), [((sx, su, sx), dg) for sx, su, _, dg in parts]))

    def gram_lambda_min(self) -> float:
        return min(a.gram_lambda_min() for a in self.agents)

    def held(self, x0: Array, u: Array, w: Array, *, compiled: bool = False) -> Callable[[Array], Array] | None:
        bases = self._robots()
        if bases is not None:
            team = _team_flow(bases, x0.reshape(-1, 3), u.reshape(-1, 3), w.reshape(-1, 3), compiled)
            return team if compiled else lambda s: team(s).reshape(s.size, -1)
        if all(a.expressions for a in self.agents):  # one integration for the whole team
            return type(self.agents[0]).held_together(tuple((a, sx.start, su.start) for sx, su, a in self._slices()),
                                                      x0, u, w)
        parts = []
        for sx, su, a in self._slices():
            part = a.held(x0[sx], u[su], w[sx], compiled=compiled)
            if part is None:
                return None
            parts.append(part)
        return lambda s: np.concatenate([p(s) for p in parts], axis=1)

    def balanced_gain(self, p: Array, x: Array) -> Array:
        out = np.zeros((self.m, self.m))
        xa = np.asarray(x, dtype=float)
        for sx, su, a in self._slices():
            out[su, su] = a.balanced_gain(np.asarray(p, dtype=float)[sx], xa[sx])
        return out

    def why_singular(self) -> str:
        bad = [f"agent {i + 1} ({a.name}): {a.why_singular()}" for i, a in enumerate(self.agents)
               if a.gram_lambda_min() <= 0]
        return "; ".join(bad)

    def describe(self) -> str:
        return " + ".join(a.describe() for a in self.agents)

    @property
    def domain(self) -> tuple[Array, Array] | None:
        if all(a.domain is None for a in self.agents):
            return None
        n = [(a.domain or (np.full(a.n, -np.inf), np.full(a.n, np.inf))) for a in self.agents]
        return np.concatenate([d[0] for d in n]), np.concatenate([d[1] for d in n])


def check_assumption1(plant: Plant, *, tol: float = 1e-12) -> float:
    """Return ``lambda_min`` of ``g g^T`` or raise :class:`PlantError` saying why it fails.

    Parameters
    ----------
    plant : Plant
        The plant model; its :meth:`Plant.gram_lambda_min` is the bound tested.
    tol : float
        Assumption 1 holds when that lower bound of ``lambda_min(g(x) g(x)^T)`` over all
        ``x`` is strictly greater than ``tol`` (absolute, in the units of ``g g^T``).

    Returns
    -------
    float
        The lower bound ``plant.gram_lambda_min()``.
    """
    lam = plant.gram_lambda_min()
    if not lam > tol:
        raise PlantError(f"Assumption 1 fails for the {plant.describe()} plant: {plant.why_singular()}")
    return lam


