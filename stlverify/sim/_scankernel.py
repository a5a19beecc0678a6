"""Compiled (numba) twins of the two questions the closed loop's scan asks of every chunk.

:func:`stlverify.sim._march._locate` marches a hold over chunks of up to 65 grid points and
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
it, in one call: the chunk's grid (:func:`stlverify.sim._march._grid`'s floats) and the states
there (:func:`~stlverify.control._flows.held_states`).  It calls ``held_states`` in another
file, which numba compiles into this file's cache entries: they are keyed by the sources of
``control/_flows.py`` and ``logic/_softmin.py`` too
(:func:`stlverify.core._numba_cache.depend_on`).

:func:`locate_held` runs the whole scan of a threshold hold that way (the march, its
refinement, the funnel watch), as :func:`stlverify.sim._march._locate` does, as long as the
funnel's margin stays above a band (:data:`stlverify.sim._march.WATCH_BAND`): its width
``gamma`` comes from the C library's ``exp``, not numpy's (which uses AVX-512 here), so
the margin can differ from numpy's by a few ulps, and where it comes within the band of an
edge the scan hands the chunk back to the numpy code, which decides it.  Away from an
edge both say "inside", so the hold ends where the numpy scan ends it, to the bit.

``tests/test_scankernel.py`` compares them with the numpy code.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..control import _flows as _flows_module
from ..control._flows import held_state, held_states
from ..core._numba_cache import depend_on
from ..logic import _softmin as _softmin_module
from ..logic._softmin import first_within

__all__ = ["first_unsafe_box", "held_chunk", "locate_held", "STATE_END", "TIME_END", "HANDED_OVER"]


@njit(cache=True, inline="always")
def _unsafe(xs: np.ndarray, j: int, h: float, x0: np.ndarray, delta_x: np.ndarray, speed: np.ndarray) -> bool:
    """Whether the look-ahead cannot prove the step of length ``h`` from the state ``xs[j]``:
    ``|x - x0| + speed h <= delta_x`` fails in some component."""
    for c in range(x0.size):
        if not (abs(xs[j, c] - x0[c]) + speed[c] * h <= delta_x[c]):
            return True
    return False


@njit(cache=True)
def first_unsafe_box(ts: np.ndarray, xs: np.ndarray, x0: np.ndarray, delta_x: np.ndarray,
                     speed: np.ndarray) -> int:
    """The first step ``[ts[j], ts[j + 1]]`` from ``xs[j]`` where ``|x - x0| + speed h <=
    delta_x`` fails in some component (``h = ts[j + 1] - ts[j]``), ``-1`` if none."""
    for j in range(ts.size - 1):
        if _unsafe(xs, j, ts[j + 1] - ts[j], x0, delta_x, speed):
            return j
    return -1


@njit(cache=True)
def _chunk_grid(t: float, h: float, stop: float, steps: int) -> np.ndarray:
    """:func:`stlverify.sim._march._grid`: ``min(t + h k, stop)`` for ``k = 0 .. steps``,
    without repeated points."""
    ts = np.empty(steps + 1)
    count, last = 0, 0.0
    for k in range(steps + 1):
        y = t + h * float(k)
        y = y if y <= stop else stop  # np.minimum(.., stop) of a non-decreasing grid
        if k == 0 or y > last:
            ts[count] = y
            count += 1
        last = y
    return ts[:count]


@njit(cache=True)
def held_chunk(t: float, h: float, stop: float, steps: int, cut: float, kind: int, fx0: np.ndarray, v: np.ndarray,
               w: np.ndarray, lam: np.ndarray, vec: np.ndarray, a: np.ndarray, b: np.ndarray, x0: np.ndarray,
               delta_x: np.ndarray, speed: np.ndarray) -> tuple[np.ndarray, np.ndarray, int]:
    """One chunk of the scan of a threshold hold: the grid ``min(t + h k, stop)`` for
    ``k = 0 .. steps`` without repeated points, the states there under the held flow
    (``kind, fx0 .. b``, a :class:`~stlverify.control._flows.CompiledFlow`'s data, at the
    elapsed times ``ts - cut``), and :func:`first_unsafe_box` of them (``-1`` if none)."""
    ts = _chunk_grid(t, h, stop, steps)
    xs = held_states(ts - cut, kind, fx0, v, w, lam, vec, a, b)
    return ts, xs, first_unsafe_box(ts, xs, x0, delta_x, speed)


@njit(cache=True)
def _first_unsafe_held(ts: np.ndarray, cut: float, kind: int, fx0: np.ndarray, v: np.ndarray, w: np.ndarray,
                       lam: np.ndarray, vec: np.ndarray, a: np.ndarray, b: np.ndarray, x0: np.ndarray,
                       delta_x: np.ndarray, speed: np.ndarray) -> int:
    """:func:`first_unsafe_box` of the held states on the grid ``ts``, each state computed
    only when its step is asked about (:func:`~stlverify.control._flows.held_state`, the
    same floats as :func:`held_chunk`'s): a refinement chunk stops at its first unsafe step,
    about a tenth of the way in, and needs no state after it."""
    row = np.empty((1, x0.size))
    y = np.empty(lam.size, dtype=np.complex128)
    for j in range(ts.size - 1):
        held_state(ts[j] - cut, kind, fx0, v, w, lam, vec, a, b, row, 0, y)
        if _unsafe(row, 0, ts[j + 1] - ts[j], x0, delta_x, speed):
            return j
    return -1


@njit(cache=True)
def _state_at(sp: float, kind: int, fx0: np.ndarray, v: np.ndarray, w: np.ndarray, lam: np.ndarray,
              vec: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The held flow's state (n,) at the elapsed time ``sp``."""
    out = np.empty((1, fx0.size))
    held_state(sp, kind, fx0, v, w, lam, vec, a, b, out, 0, np.empty(lam.size, dtype=np.complex128))
    return out[0]


#: :func:`locate_held`'s status: the hold ends by its condition, at its horizon, or the
#: numpy scan takes over at the returned ``(t, h, watched)``
STATE_END, TIME_END, HANDED_OVER = 0, 1, 2


@njit(cache=True)
def _tolerance(t: float, t0: float, locate_ulps: float, refine_rel: float) -> float:
    """:func:`stlverify.sim._march._tolerance`: ``np.spacing`` of the positive ``|t| + 1`` is
    its distance to the next double."""
    a = abs(t) + 1.0
    x = locate_ulps * (np.nextafter(a, np.inf) - a)
    y = refine_rel * (t - t0)
    return y if y > x else x


@njit(cache=True)
def locate_held(t0: float, stop: float, h0: float, steps: int, shrink: float, locate_ulps: float,
                refine_rel: float, cut: float, kind: int, fx0: np.ndarray, v: np.ndarray, w: np.ndarray,
                lam: np.ndarray, vec: np.ndarray, a: np.ndarray, b: np.ndarray, x0: np.ndarray,
                delta_x: np.ndarray, speed: np.ndarray, funnel: tuple, kinds: np.ndarray, dims: np.ndarray,
                mats: np.ndarray, shifts: np.ndarray, params: np.ndarray, ex: tuple, eta: float,
                band: float) -> tuple[int, float, float, float, float, np.ndarray]:
    """:func:`stlverify.sim._march._locate` for a certified threshold hold under a compiled
    held flow: chunks of :func:`held_chunk`, the march refined where the look-ahead fails,
    the funnel watched on each chunk's new part.  ``funnel = (gamma0, gamma_inf, decay,
    start, rho_max)``.  Returns ``(status, end, t, h, watched, x_end)``: :data:`STATE_END` at
    ``end``, :data:`TIME_END` at ``stop``, or :data:`HANDED_OVER` where the margin comes
    within ``band`` of an edge, with the scan's state there; ``x_end`` is the state at
    ``end`` (the flow's floats at ``end - cut``, as the segment's ``state(end)`` gives
    them; NaN when handed over)."""
    gamma0, gamma_inf, decay, start, rho_max = funnel
    t = t0
    tol = _tolerance(t, t, locate_ulps, refine_rel)
    h = tol if tol > h0 else h0
    watched = t
    while t < stop:
        ts = _chunk_grid(t, h, stop, steps)
        if not ts[-1] > watched:  # a refinement: no new time to watch, only the first unsafe step
            j = _first_unsafe_held(ts, cut, kind, fx0, v, w, lam, vec, a, b, x0, delta_x, speed)
        else:
            xs = held_states(ts - cut, kind, fx0, v, w, lam, vec, a, b)
            j = first_unsafe_box(ts, xs, x0, delta_x, speed)
            k = np.searchsorted(ts, watched) - 1
            k = k if k > 0 else 0
            gam = np.empty(ts.size - k)
            for i in range(gam.size):
                gam[i] = (gamma0 - gamma_inf) * math.exp(-decay * (ts[k + i] - start)) + gamma_inf
            if first_within(xs[k:], gam, rho_max, kinds, dims, mats, shifts, params, ex, eta, band) >= 0:
                return HANDED_OVER, math.nan, t, h, watched, np.full(x0.size, math.nan)
            watched = ts[-1]
        if j >= 0:
            step = ts[j + 1] - ts[j]
            if step <= _tolerance(ts[j + 1], t0, locate_ulps, refine_rel):
                return STATE_END, ts[j], t, h, watched, _state_at(ts[j] - cut, kind, fx0, v, w, lam, vec, a, b)
            t = ts[j]
            h = step / (steps if j == 0 else shrink)
            continue
        t = ts[-1]
        h *= 2.0
    return TIME_END, stop, t, h, watched, _state_at(stop - cut, kind, fx0, v, w, lam, vec, a, b)


#: The package's own scan, under a name no test spy replaces: the closed loop's compiled update
#: (:mod:`stlverify.sim._updatekernel`) is compiled from it and runs only while ``locate_held``
#: is still it (:func:`stlverify.sim.loop._general_path_intact`).
LOCATE_HELD = locate_held


# numba's cache of this module's compiled functions also depends on the files they call into
depend_on(globals(), _flows_module, _softmin_module)
