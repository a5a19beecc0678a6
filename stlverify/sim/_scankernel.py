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

:func:`held_chunk` asks the look-ahead's question of a threshold hold under a compiled held
flow (:class:`~stlverify.control._flows.CompiledFlow`) together with the two steps before
it, in one call: the chunk's grid (:func:`stlverify.sim.loop._grid`'s floats) and the states
there (:func:`~stlverify.control._flows.held_states`).  It calls ``held_states`` in another
file, so after an edit of ``control/_flows.py`` numba's cache of this file can be stale
(numba checks only the caller's own file): clear the ``__pycache__`` folders, or set
``NUMBA_CACHE_DIR`` to a new folder.

``tests/test_scankernel.py`` compares them with the numpy code.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ..control._flows import held_states

__all__ = ["first_unsafe_box", "held_chunk"]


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


@njit(cache=True)
def held_chunk(t: float, h: float, stop: float, steps: int, cut: float, kind: int, fx0: np.ndarray, v: np.ndarray,
               w: np.ndarray, lam: np.ndarray, vec: np.ndarray, a: np.ndarray, b: np.ndarray, x0: np.ndarray,
               delta_x: np.ndarray, speed: np.ndarray) -> tuple[np.ndarray, np.ndarray, int]:
    """One chunk of the scan of a threshold hold: the grid ``min(t + h k, stop)`` for
    ``k = 0 .. steps`` without repeated points, the states there under the held flow
    (``kind, fx0 .. b``, a :class:`~stlverify.control._flows.CompiledFlow`'s data, at the
    elapsed times ``ts - cut``), and :func:`first_unsafe_box` of them (``-1`` if none)."""
    ts = np.empty(steps + 1)
    count, last = 0, 0.0
    for k in range(steps + 1):
        y = t + h * float(k)
        y = y if y <= stop else stop  # np.minimum(.., stop) of a non-decreasing grid
        if k == 0 or y > last:
            ts[count] = y
            count += 1
        last = y
    ts = ts[:count]
    xs = held_states(ts - cut, kind, fx0, v, w, lam, vec, a, b)
    return ts, xs, first_unsafe_box(ts, xs, x0, delta_x, speed)
