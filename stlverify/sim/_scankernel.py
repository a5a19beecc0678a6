"""Compiled (numba) twins of the two questions the closed loop's scan asks of every chunk.

:func:`stlverify.sim.loop._locate` marches a hold over chunks of up to 65 grid points and
asks, per chunk: where does the state first leave the funnel (``min(1 + xi, -xi) <= 0``),
and where can the threshold rule's certified look-ahead first not prove a step safe
(``|x - x_i| + speed h <= delta`` fails)?  In numpy each answer takes about ten calls on
small arrays; here each is one call that makes the same float operations in the same
order, element by element, so the answers are numpy's to the bit:

* the margin is ``min(1 + xi, -xi)`` with ``xi = (rho - rho_max) / gamma``, ``rho`` from
  the compiled soft-min (:mod:`stlverify.logic._softmin`, the same function the law's
  ``rho.value`` calls) and ``gamma`` computed by the caller in numpy (the funnel's own
  :meth:`~stlverify.control.funnel.Funnel.gamma`); a margin that is not finite counts as
  outside, as :func:`~stlverify.sim.loop._funnel_margin` has it;
* the look-ahead is the threshold condition's ``_safe``: elementwise, no sums.

``tests/test_scankernel.py`` compares both with the numpy code on chunks of real runs.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..logic._softmin import evaluate

__all__ = ["first_outside", "first_unsafe_box"]


@njit(cache=True)
def first_outside(xs: np.ndarray, gamma: np.ndarray, rho_max: float, kinds: np.ndarray, dims: np.ndarray,
                  mats: np.ndarray, shifts: np.ndarray, params: np.ndarray, eta: float) -> int:
    """The first row of ``xs`` (N, n) whose funnel margin ``min(1 + xi, -xi)`` is not a
    positive finite number, ``-1`` if none; ``gamma`` (N,) is the funnel's width at each
    row's time, the rest the soft-min's arrays and ``rho_max``."""
    rho, _ = evaluate(xs, kinds, dims, mats, shifts, params, eta, False)
    for i in range(rho.size):
        xi = (rho[i] - rho_max) / gamma[i]
        a, b = 1.0 + xi, -xi
        m = b if (b < a or math.isnan(b)) else a  # np.minimum: NaN propagates
        if not (math.isfinite(m) and m > 0):
            return i
    return -1


@njit(cache=True)
def first_unsafe_box(ts: np.ndarray, xs: np.ndarray, x0: np.ndarray, delta_x: np.ndarray,
                     speed: np.ndarray) -> int:
    """The first step ``[ts[j], ts[j + 1]]`` from ``xs[j]`` where ``|x - x0| + speed h <=
    delta_x`` fails in some component (``h = ts[j + 1] - ts[j]``), ``-1`` if none."""
    n = x0.size
    for j in range(ts.size - 1):
        h = ts[j + 1] - ts[j]
        for c in range(n):
            if not (abs(xs[j, c] - x0[c]) + speed[c] * h <= delta_x[c]):
                return j
    return -1
