"""A compiled (numba) enclosure of the plant's velocity under a held input.

Both certificates need ``x' = f(x) + g(x) u_hat + w`` enclosed over a box once per update
or more: the threshold rule's speed bound (its Zeno bound and its look-ahead) and every
piece of a first-order certificate.  The plants' own enclosures
(:meth:`~stlverify.control.plants.Plant.enclose_velocity`) build a dozen interval arrays for
it, 100 to 250 microseconds on these sizes; this module computes it in one compiled call
for the plants the law kernel supports (single integrators, linear plants, omnidirectional
robots, alone or stacked) and returns ``None`` for the rest, which then use the plant's.

Rounding is the kernel's (:mod:`stlverify.certificate._kernel`): every product and sum
is widened outward by one ulp, sums one term at a time, and ``cos``/``sin`` by the kernel's
interval trigonometry.  The result is sound, and tighter than or equal to the plant's own
up to those few ulps; ``tests/test_velocity.py`` checks it against sampled velocities
and the plant's enclosure.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from ._kernel import _dn, _mul, _pmul, _trig, _up
from ..control.plants import LinearDrift, Omnidirectional, Plant, SingleIntegrator, Stack

__all__ = ["VelocityBlocks", "velocity_blocks", "enclose_velocity"]


@dataclass(frozen=True, slots=True, eq=False)
class VelocityBlocks:
    """A plant flattened into the arrays :func:`_velocity` reads: one block per agent, with
    its kind (0: ``A x + B u``, 1: the robot's ``Rot(x3) (M u)``), its offsets in ``x`` and
    ``u``, its sizes, its drift ``A`` (zero where there is none) and its input matrix (``B``,
    or the robot's ``M``)."""

    kind: np.ndarray
    xoff: np.ndarray
    uoff: np.ndarray
    nb: np.ndarray
    mb: np.ndarray
    drift: np.ndarray  # (blocks, size, size)
    inmap: np.ndarray  # (blocks, size, size)


def _agent_block(a: Plant) -> tuple[int, np.ndarray, np.ndarray] | None:
    if isinstance(a, SingleIntegrator):
        return 0, np.zeros((a.n, a.n)), np.eye(a.n)
    if isinstance(a, LinearDrift):
        return 0, a.A, a.B
    if isinstance(a, Omnidirectional):
        return 1, np.zeros((3, 3)), a.base
    return None


@functools.lru_cache(maxsize=64)
def velocity_blocks(plant: Plant) -> VelocityBlocks | None:
    """The compiled enclosure's arrays for ``plant``, or ``None`` where it has an agent the
    compiled enclosure lacks.

    Parameters
    ----------
    plant : Plant
        The plant, alone or a :class:`~stlverify.control.plants.Stack` of agents.
    """
    agents = plant.agents if isinstance(plant, Stack) else (plant,)
    rows = []
    o = u = 0
    for a in agents:
        got = _agent_block(a)
        if got is None:
            return None
        rows.append((got[0], o, u, a.n, a.m, got[1], got[2]))
        o, u = o + a.n, u + a.m
    size = max(max(r[3], r[4]) for r in rows)
    drift, inmap = np.zeros((len(rows), size, size)), np.zeros((len(rows), size, size))
    for i, r in enumerate(rows):
        drift[i, : r[3], : r[3]] = r[5]
        inmap[i, : r[6].shape[0], : r[6].shape[1]] = r[6]
    col = lambda j: np.array([r[j] for r in rows], dtype=np.int64)  # noqa: E731
    return VelocityBlocks(col(0), col(1), col(2), col(3), col(4), drift, inmap)


@njit(cache=True)
def _point_sum(mat: np.ndarray, b: int, r: int, u: np.ndarray, uo: int, mb: int) -> tuple[float, float]:
    """``sum_c mat[b, r, c] u[uo + c]`` enclosed, one rounded term at a time."""
    lo, hi = 0.0, 0.0
    for c in range(mb):
        plo, phi = _pmul(mat[b, r, c], u[uo + c], u[uo + c])
        lo, hi = _dn(lo + plo), _up(hi + phi)
    return lo, hi


@njit(cache=True)
def _velocity(blo, bhi, u, noise, kind, xoff, uoff, nb, mb, drift, inmap):
    """Enclosure ``(lo, hi)`` (n,) of ``f(x) + g(x) u + w`` over the box ``[blo, bhi]``
    and ``|w_i| <= noise``."""
    n = blo.size
    lo = np.zeros(n)
    hi = np.zeros(n)
    for b in range(kind.size):
        o, uo, k, m = xoff[b], uoff[b], nb[b], mb[b]
        if kind[b] == 0:
            for r in range(k):
                vlo, vhi = _point_sum(inmap, b, r, u, uo, m)
                for j in range(k):
                    a = drift[b, r, j]
                    if a != 0.0:
                        plo, phi = _pmul(a, blo[o + j], bhi[o + j])
                        vlo, vhi = _dn(vlo + plo), _up(vhi + phi)
                lo[o + r], hi[o + r] = vlo, vhi
        else:  # Rot(th) (M u): the body velocity is a point up to rounding, th = x[o + 2]
            v0lo, v0hi = _point_sum(inmap, b, 0, u, uo, 3)
            v1lo, v1hi = _point_sum(inmap, b, 1, u, uo, 3)
            v2lo, v2hi = _point_sum(inmap, b, 2, u, uo, 3)
            clo, chi = _trig(blo[o + 2], bhi[o + 2], 0.0)
            slo, shi = _trig(blo[o + 2], bhi[o + 2], 0.5 * math.pi)
            p1lo, p1hi = _mul(clo, chi, v0lo, v0hi)
            p2lo, p2hi = _mul(-shi, -slo, v1lo, v1hi)
            lo[o], hi[o] = _dn(p1lo + p2lo), _up(p1hi + p2hi)
            p1lo, p1hi = _mul(slo, shi, v0lo, v0hi)
            p2lo, p2hi = _mul(clo, chi, v1lo, v1hi)
            lo[o + 1], hi[o + 1] = _dn(p1lo + p2lo), _up(p1hi + p2hi)
            lo[o + 2], hi[o + 2] = v2lo, v2hi
    if noise > 0.0:
        for i in range(n):
            lo[i], hi[i] = _dn(lo[i] - noise), _up(hi[i] + noise)
    return lo, hi


def enclose_velocity(plant: Plant, lo: np.ndarray, hi: np.ndarray, u: np.ndarray,
                     noise_bound: float = 0.0) -> tuple[np.ndarray, np.ndarray] | None:
    """An enclosure ``(lo, hi)`` (n,) of ``x' = f(x) + g(x) u + w`` over the box ``[lo, hi]``
    and ``||w||_inf <= noise_bound``, or ``None`` where the plant is not supported.

    Parameters
    ----------
    plant : Plant
        The plant.
    lo, hi : ndarray, shape (n,)
        The box.
    u : ndarray, shape (m,)
        The held input.
    noise_bound : float
        ``W``.
    """
    vb = velocity_blocks(plant)
    if vb is None:
        return None
    return _velocity(np.ascontiguousarray(lo, dtype=float), np.ascontiguousarray(hi, dtype=float),
                     np.ascontiguousarray(u, dtype=float), float(noise_bound), vb.kind, vb.xoff, vb.uoff, vb.nb, vb.mb,
                     vb.drift, vb.inmap)
