"""Compiled (numba) twins of the two questions the closed loop's scan asks of every chunk.

:func:`stlverify.sim.loop._locate` marches a hold over chunks of up to 65 grid points and
asks, per chunk: where does the state first leave the funnel (``min(1 + xi, -xi) <= 0``),
and where can the threshold rule's certified look-ahead first not prove a step safe
(``|x - x_i| + speed h <= delta`` fails)?  In numpy each answer takes about ten calls on
small arrays; here each is one call that makes the same float operations in the same
order, element by element, so the answers are numpy's to the bit:

* the margin: :func:`stlverify.logic._softmin.first_outside`, which lives beside the
  soft-min it evaluates because numba's cache notices a change to a called function only
  in the caller's own file;
* the look-ahead (:func:`first_unsafe_box`) is the threshold condition's ``_safe``:
  elementwise, no sums.

``tests/test_scankernel.py`` compares both with the numpy code.
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["first_unsafe_box"]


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
