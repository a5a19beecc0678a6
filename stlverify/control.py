"""The continuous prescribed-performance law of one phase (paper eq. (14), with a gain).

``u(x, t) = -k eps(xi(x, t)) g(x)^T grad rho(x)`` with ``xi = (rho(x) - rho_max) / gamma(t - start)``.
:class:`PhaseLaw` evaluates it and its Jacobian in ``z = (x, t)`` pointwise; the certifier
bounds the same Jacobian over a box, and tests compare the two.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .errors import StlVerifyError
from .funnel import Funnel
from .plants import Plant
from .semantics import SoftMin

if TYPE_CHECKING:  # pragma: no cover
    from .assess import Assessment

__all__ = ["PhaseLaw", "OutsideFunnelError", "phase_law"]

Array = NDArray[np.float64]


class OutsideFunnelError(StlVerifyError, ValueError):
    """The law is evaluated where ``xi`` is not in (-1, 0): eps is undefined there."""


@dataclass(frozen=True, slots=True, eq=False)
class PhaseLaw:
    """The control law of one phase.

    Parameters
    ----------
    rho : SoftMin
        Smooth robustness of the phase's psi.
    funnel : Funnel
        Its funnel; times are relative to ``start``.
    plant : Plant
    gain : float
        ``k``.
    start : float
        Absolute time at which the phase (and its funnel clock) starts.
    """

    rho: SoftMin
    funnel: Funnel
    plant: Plant
    gain: float
    start: float = 0.0

    def xi(self, x: ArrayLike, t: float) -> float:
        return float(self.funnel.xi(self.rho.value(np.asarray(x, dtype=float)), t - self.start))

    def u(self, x: ArrayLike, t: float) -> Array:
        """``u(x, t)``, shape (m,); raises :class:`OutsideFunnelError` outside the funnel."""
        xa = np.asarray(x, dtype=float)
        xi = self.xi(xa, t)
        if not -1.0 < xi < 0.0:
            raise OutsideFunnelError(f"xi = {xi:.6g} at t = {t:g}: the state is outside the funnel (-1 < xi < 0)")
        return self._u(xa, xi)

    def u_many(self, xs: ArrayLike, ts: ArrayLike) -> Array:
        """``u`` at each row of ``xs`` (N, n) and time of ``ts`` (N,): shape (N, m).

        Rows outside the funnel give NaN (no exception: callers check with :meth:`xi_many`).
        """
        xa = np.asarray(xs, dtype=float)
        xi = self.xi_many(xa, ts)
        with np.errstate(invalid="ignore", divide="ignore"):
            eps = np.where((xi > -1.0) & (xi < 0.0), Funnel.eps(np.clip(xi, -1.0, 0.0)), np.nan)
        v = np.einsum("kim,ki->km", self.plant.g_many(xa), self.rho.gradient(xa))
        return -self.gain * eps[:, None] * v

    def xi_many(self, xs: ArrayLike, ts: ArrayLike) -> Array:
        xa = np.asarray(xs, dtype=float)
        return self.funnel.xi(self.rho.value(xa), np.asarray(ts, dtype=float) - self.start)

    def holding_eps(self, x: ArrayLike, t: float, noise_bound: float = 0.0) -> tuple[float, float]:
        """The ``eps`` the law needs at ``(x, t)`` to keep ``rho`` off each funnel edge.

        ``d rho/dt = grad rho . (f + w) - k eps |v|^2`` with ``v = g^T grad rho`` and
        ``||w||_inf <= W``.  At the upper edge rho must not rise, which needs
        ``eps >= up = (grad rho . f + W ||grad rho||_1) / (k |v|^2)``; at the lower edge it
        must rise at least as fast as the edge, ``-gamma'``, which needs
        ``eps <= low = (grad rho . f - W ||grad rho||_1 + gamma') / (k |v|^2)``.  Returns
        ``(up, low)``; ``(inf, -inf)`` where ``v = 0``.  The theorem lets ``eps`` grow without
        bound at the edges; a double does not (:data:`~stlverify.funnel.EPS_RESOLVABLE`), so a
        demand beyond that bound marks a funnel the law cannot hold in floating point.
        """
        xa = np.asarray(x, dtype=float)
        grad = self.rho.gradient(xa)
        q = self.gain * float(np.sum((self.plant.g(xa).T @ grad) ** 2))
        drift = float(grad @ self.plant.f(xa))
        push = float(noise_bound) * float(np.sum(np.abs(grad)))
        if not q > 0:
            return math.inf, -math.inf
        return (drift + push) / q, (drift - push + float(self.funnel.dgamma(t - self.start))) / q

    def _u(self, x: Array, xi: float) -> Array:
        eps = float(Funnel.eps(xi))
        return -self.gain * eps * (self.plant.g(x).T @ self.rho.gradient(x))

    def jacobian(self, x: ArrayLike, t: float) -> Array:
        """``du/dz`` with ``z = (x, t)``: shape (m, n + 1), the last column ``du/dt``."""
        xa = np.asarray(x, dtype=float)
        tau = t - self.start
        f = self.funnel
        xi = self.xi(xa, t)
        if not -1.0 < xi < 0.0:
            raise OutsideFunnelError(f"xi = {xi:.6g} at t = {t:g}: the state is outside the funnel (-1 < xi < 0)")
        grad = self.rho.gradient(xa)
        hess = self.rho.hessian(xa)
        g = self.plant.g(xa)
        dg = self.plant.dg_dx(xa)  # (n, m, n)
        gamma = float(f.gamma(tau))
        v = g.T @ grad
        c = np.einsum("imj,i->mj", dg, grad)
        eps = float(Funnel.eps(xi))
        deps = float(Funnel.deps(xi))
        jx = -self.gain * (deps / gamma * np.outer(v, grad) + eps * (g.T @ hess + c))
        jt = -self.gain * (float(f.dgamma(tau)) / gamma) * v / (1.0 + xi)
        return np.column_stack([jx, jt])


def phase_law(assessment: "Assessment", k: int, x_start: ArrayLike) -> PhaseLaw:
    """The law of phase ``k`` (1-based), its funnel designed from ``x_start`` at the phase start.

    For phase 1 with the spec's initial state this is the funnel ``stlverify spec`` reports;
    for later phases ``x_start`` is the state at the switching time.
    """
    from .funnel import design

    spec = assessment.spec
    if not 1 <= k <= len(assessment.phases):
        raise StlVerifyError(f"phase {k} does not exist: the task has {len(assessment.phases)} phase(s)")
    rep = assessment.phases[k - 1]
    rho = SoftMin(rep.psi, spec.eta)
    x0 = np.asarray(x_start, dtype=float)
    if x0.shape != (spec.space.dim,):
        raise StlVerifyError(f"the state has {x0.size} values but the spec's state has {spec.space.dim} "
                             f"({', '.join(spec.space.labels())})")
    d = design(rep.phase.op, rep.window[0], rep.window[1], start=rep.start, rho0=float(rho.value(x0)),
               rho_opt=rep.rho_opt, choices=spec.controller.phases[k - 1], where=f"{spec.source}: phase {k}")
    assert d.funnel is not None
    return PhaseLaw(rho, d.funnel, spec.plant, spec.controller.gain, rep.start)
