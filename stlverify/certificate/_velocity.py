"""A compiled (numba) enclosure of the plant's velocity under a held input.

Both certificates need ``x' = f(x) + g(x) u_hat + w`` enclosed over a box once per update
or more: the threshold rule's speed bound (its Zeno bound and its look-ahead) and every
piece of a first-order certificate.  The plants' own enclosures
(:meth:`~stlverify.control.plants.Plant.enclose_velocity`) build a dozen interval arrays for
it, 100 to 250 microseconds on these sizes; this module computes it in one compiled call
for the plants the law kernel supports (single integrators, linear plants, omnidirectional
robots, alone or stacked) and returns ``None`` for the rest, which then use the plant's.

The compiled function itself, ``_velocity``, lives in :mod:`stlverify.certificate._kernel`,
whose fused threshold certificate (``_certify``) calls it; this module flattens the plant
into its arguments.  Rounding is the kernel's: every product and sum is widened outward by
one ulp, sums one term at a time, and ``cos``/``sin`` by the kernel's interval
trigonometry.  The result is sound, and tighter than or equal to the plant's own
up to those few ulps; ``tests/test_velocity.py`` checks it against sampled velocities
and the plant's enclosure.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Any

import numpy as np

from ._kernel import _velocity
from ..control.plants import (ExpressionPlant, LinearDrift, Omnidirectional, Plant, SingleIntegrator, Stack,
                              _expression_block_arrays)

__all__ = ["VelocityBlocks", "velocity_blocks", "enclose_velocity"]


@dataclass(frozen=True, slots=True, eq=False)
class VelocityBlocks:
    """A plant flattened into the arrays :func:`_velocity` reads: one block per agent, with
    its kind (0: ``A x + B u``, 1: the robot's ``Rot(x3) (M u)``, 2: an expression agent's
    generated ``f + g u``), its offsets in ``x`` and
    ``u``, its sizes, its drift ``A`` (zero where there is none) and its input matrix (``B``,
    or the robot's ``M``)."""

    kind: np.ndarray
    xoff: np.ndarray
    uoff: np.ndarray
    nb: np.ndarray
    mb: np.ndarray
    drift: np.ndarray  # (blocks, size, size)
    inmap: np.ndarray  # (blocks, size, size)
    expressions: tuple  # the expression agents' (stlverify.control.plants._expression_block_arrays)

    @property
    def arrays(self) -> tuple[Any, ...]:
        """The blocks as ``_velocity`` takes them, after the box, the input and the noise."""
        return self.kind, self.xoff, self.uoff, self.nb, self.mb, self.drift, self.inmap, self.expressions


def _agent_block(a: Plant) -> tuple[int, np.ndarray, np.ndarray] | None:
    if isinstance(a, SingleIntegrator):
        return 0, np.zeros((a.n, a.n)), np.eye(a.n)
    if isinstance(a, LinearDrift):
        return 0, a.A, a.B
    if isinstance(a, Omnidirectional):
        return 1, np.zeros((3, 3)), a.base
    if isinstance(a, ExpressionPlant):
        return 2, np.zeros((a.n, a.n)), np.zeros((a.n, a.m))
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
    return VelocityBlocks(col(0), col(1), col(2), col(3), col(4), drift, inmap, _expression_block_arrays(agents))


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
                     np.ascontiguousarray(u, dtype=float), float(noise_bound), *vb.arrays)
