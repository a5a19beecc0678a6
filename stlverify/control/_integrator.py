"""A compiled (numba) integrator of a held input for plants without a closed-form flow.

Under a held input ``u`` and a constant disturbance ``w`` an expression plant moves by
``x' = f(x) + g(x) u + w``, which in general has no closed form.  :func:`integrate` solves
it with the explicit Runge-Kutta pair of Dormand and Prince (order 5 with an embedded
order-4 error estimate, "RK5(4)7M", *J. Comput. Appl. Math.* 6, 1980), the method of
``scipy.integrate.RK45``, with the usual step-size control, and keeps every step's stages
so that :func:`dense` evaluates the solution at any time by the method's continuous
extension of order 4 (Shampine, *Math. Comp.* 46, 1986).  ``f`` and ``g`` are the plant's
generated point function, called by its address (:mod:`stlverify.symbolic._calls`).

The tolerances are tight (:data:`RTOL`, :data:`ATOL_SCALE`): a hold's flow feeds the
trace and the scan the way a closed form would, and ``tests/test_integrator.py`` holds it
to the omnidirectional robot's closed form within them.  What the flow shapes is only the
simulated motion: no certificate depends on it (the rules are checked on the state, and
the certified look-ahead uses the velocity enclosures).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numba import njit

from ..core._numba_cache import depend_on
from ..symbolic import _calls as _calls_module
from ..symbolic._calls import call_point

__all__ = ["integrate", "dense", "RTOL", "ATOL_SCALE", "IntegratedFlow"]

#: relative tolerance of each step, and the absolute one relative to ``1 + |x0|``
RTOL = 1e-11
ATOL_SCALE = 1e-11
#: steps after which an integration gives up (the flow is NaN past where it stopped)
MAX_STEPS = 200_000

# the Dormand-Prince tableau: nodes C, coefficients A (row i: stage i from stages < i),
# weights B of order 5 (the 7th stage is the next step's first) and E = B - B* (order 4)
_C = np.array([0.0, 1 / 5, 3 / 10, 4 / 5, 8 / 9, 1.0, 1.0])
_A = np.array([
    [0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    [1 / 5, 0.0, 0.0, 0.0, 0.0, 0.0],
    [3 / 40, 9 / 40, 0.0, 0.0, 0.0, 0.0],
    [44 / 45, -56 / 15, 32 / 9, 0.0, 0.0, 0.0],
    [19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729, 0.0, 0.0],
    [9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656, 0.0],
    [35 / 384, 0.0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84],
])
_B = np.array([35 / 384, 0.0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84, 0.0])
_E = np.array([71 / 57600, 0.0, -71 / 16695, 71 / 1920, -17253 / 339200, 22 / 525, -1 / 40])
# the continuous extension: y(t + th h) = y + h sum_j K_j (P_j1 th + P_j2 th^2 + P_j3 th^3 + P_j4 th^4)
_P = np.array([
    [1.0, -8048581381 / 2820520608, 8663915743 / 2820520608, -12715105075 / 11282082432],
    [0.0, 0.0, 0.0, 0.0],
    [0.0, 131558114200 / 32700410799, -68118460800 / 10900136933, 87487479700 / 32700410799],
    [0.0, -1754552775 / 470086768, 14199869525 / 1410260304, -10690763975 / 1880347072],
    [0.0, 127303824393 / 49829197408, -318862633887 / 49829197408, 701980252875 / 199316789632],
    [0.0, -282668133 / 205662961, 2019193451 / 616988883, -1453857185 / 822651844],
    [0.0, 40617522 / 29380423, -110615467 / 29380423, 69997945 / 29380423],
])


@njit(cache=True)
def _rhs(addrs: np.ndarray, consts: np.ndarray, blocks: np.ndarray, x: np.ndarray, u: np.ndarray, w: np.ndarray,
         xb: np.ndarray, out: np.ndarray, v: np.ndarray) -> None:
    """``v = f(x) + g(x) u + w`` block by block: block ``b`` is the agent whose generated
    point function is at ``addrs[b]``, with its numbers ``consts[b]`` and
    ``blocks[b] = (x offset, u offset, n_b, m_b)``."""
    for b in range(addrs.size):
        o, uo, nb, mb = blocks[b, 0], blocks[b, 1], blocks[b, 2], blocks[b, 3]
        for i in range(nb):
            xb[i] = x[o + i]
        call_point(addrs[b], xb[:nb], consts[b], out)
        for i in range(nb):
            acc = out[i] + w[o + i]
            for j in range(mb):
                acc += out[nb + i * mb + j] * u[uo + j]
            v[o + i] = acc


@njit(cache=True)
def integrate(addrs: np.ndarray, consts: np.ndarray, blocks: np.ndarray, x0: np.ndarray, u: np.ndarray,
              w: np.ndarray, t_end: float, h0: float, rtol: float, atol: np.ndarray,
              max_steps: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, int, float]:
    """Integrate from ``x0`` at elapsed time 0 to ``t_end``.

    Returns ``(ts (S + 1,), ys (S + 1, n), ks (S, 7, n), status, h)``: the step times and
    states, each step's seven stages, status 0 (reached ``t_end``), 1 (gave up after
    ``max_steps`` steps or at a step below rounding) or 2 (the state is not finite), and the
    step size proposed next (for a continuation)."""
    n = x0.size
    width = 0
    for b in range(addrs.size):
        nb, mb = blocks[b, 2], blocks[b, 3]
        width = max(width, nb + nb * mb)
    xb, out = np.empty(n), np.empty(max(width, 1))
    cap = 64
    ts, ys, ks = np.empty(cap + 1), np.empty((cap + 1, n)), np.empty((cap, 7, n))
    ts[0] = 0.0
    for i in range(n):
        ys[0, i] = x0[i]
    y = x0.copy()
    k = np.empty((7, n))
    stage = np.empty(n)
    knew = np.empty(n)
    _rhs(addrs, consts, blocks, y, u, w, xb, out, k[0])
    t, steps, status = 0.0, 0, 0
    h = h0
    if not h > 0.0:  # a first step from the rates' scale
        d0, d1 = 0.0, 0.0
        for i in range(n):
            sc = atol[i] + rtol * abs(y[i])
            d0 += (y[i] / sc) ** 2
            d1 += (k[0, i] / sc) ** 2
        d0, d1 = math.sqrt(d0 / n), math.sqrt(d1 / n)
        h = 1e-6 if (d0 < 1e-5 or d1 < 1e-5) else 0.01 * d0 / d1
    ynew = np.empty(n)
    while t < t_end:
        if steps >= max_steps:
            status = 1
            break
        last = h >= t_end - t
        if last:
            h = t_end - t
        if t + h == t:
            status = 1
            break
        for s in range(1, 7):
            for i in range(n):
                acc = 0.0
                for j in range(s):
                    acc += _A[s, j] * k[j, i]
                stage[i] = y[i] + h * acc
            if s < 6:
                _rhs(addrs, consts, blocks, stage, u, w, xb, out, k[s])
        for i in range(n):
            ynew[i] = stage[i]  # the 7th row of A is B: the stage of node 1 is the new state
        _rhs(addrs, consts, blocks, ynew, u, w, xb, out, knew)
        for i in range(n):
            k[6, i] = knew[i]
        err = 0.0
        finite = True
        for i in range(n):
            e = 0.0
            for j in range(7):
                e += _E[j] * k[j, i]
            sc = atol[i] + rtol * max(abs(y[i]), abs(ynew[i]))
            err += (h * e / sc) ** 2
            if not math.isfinite(ynew[i]):
                finite = False
        err = math.sqrt(err / n)
        if not finite or not math.isfinite(err):
            h *= 0.2
            if h < 1e-300:
                status = 2
                break
            continue
        if err <= 1.0:
            steps += 1
            if steps + 1 > cap:
                cap *= 2
                ts2, ys2, ks2 = np.empty(cap + 1), np.empty((cap + 1, n)), np.empty((cap, 7, n))
                ts2[: steps] = ts[: steps]
                ys2[: steps] = ys[: steps]
                ks2[: steps - 1] = ks[: steps - 1]
                ts, ys, ks = ts2, ys2, ks2
            for j in range(7):
                for i in range(n):
                    ks[steps - 1, j, i] = k[j, i]
            t = t_end if last else t + h
            ts[steps] = t
            for i in range(n):
                ys[steps, i] = ynew[i]
                y[i] = ynew[i]
                k[0, i] = knew[i]
            factor = 10.0 if err == 0.0 else min(10.0, 0.9 * err ** -0.2)
            h *= factor
        else:
            h *= max(0.2, 0.9 * err ** -0.2)
    return ts[: steps + 1], ys[: steps + 1], ks[: steps], status, h


@njit(cache=True)
def dense(ts: np.ndarray, ys: np.ndarray, ks: np.ndarray, s: np.ndarray) -> np.ndarray:
    """The solution at the elapsed times ``s`` (N,), each within ``[0, ts[-1]]``: the step's
    start exactly at its own time, the continuous extension inside it; NaN past the end."""
    n = ys.shape[1]
    out = np.empty((s.size, n))
    last = ts.size - 1
    for p in range(s.size):
        sp = s[p]
        if not (sp <= ts[last]) or sp < 0.0:
            for i in range(n):
                out[p, i] = math.nan
            continue
        j = np.searchsorted(ts, sp, side="right") - 1
        if j >= last:
            j = last - 1 if last > 0 else 0
        if last == 0 or sp == ts[j]:
            for i in range(n):
                out[p, i] = ys[j, i]
            continue
        h = ts[j + 1] - ts[j]
        th = (sp - ts[j]) / h
        q1, q2, q3, q4 = th, th * th, th * th * th, th * th * th * th
        for i in range(n):
            acc = 0.0
            for r in range(7):
                acc += ks[j, r, i] * (_P[r, 0] * q1 + _P[r, 1] * q2 + _P[r, 2] * q3 + _P[r, 3] * q4)
            out[p, i] = ys[j, i] + h * acc
    return out


class IntegratedFlow:
    """A hold's flow ``s (N,) -> (N, n)`` integrated on demand: as far as the latest time
    asked for (at least twice the last reach, so a scan that walks forward integrates a
    few times per hold), then evaluated by the continuous extension.

    Parameters
    ----------
    addrs, consts, blocks : ndarray
        The agents' generated point functions, numbers and offsets (:func:`_rhs`).
    x0, u, w : ndarray
        The start state (n,), the held input (m,) and the disturbance (n,).
    """

    def __init__(self, addrs: np.ndarray, consts: np.ndarray, blocks: np.ndarray, x0: np.ndarray, u: np.ndarray,
                 w: np.ndarray) -> None:
        self.args = (addrs, consts, blocks)
        self.x0 = np.ascontiguousarray(x0, dtype=float)
        self.u = np.ascontiguousarray(u, dtype=float)
        self.w = np.ascontiguousarray(w, dtype=float)
        self.atol = ATOL_SCALE * (1.0 + np.abs(self.x0))
        self.pieces: list[tuple[float, np.ndarray, np.ndarray, np.ndarray]] = []  # (start, ts, ys, ks)
        self.reach = 0.0
        self.h = 0.0
        self.failed = False

    def _extend(self, t: float) -> None:
        while self.reach < t and not self.failed:
            start = self.reach
            target = max(t, 2.0 * self.reach, 1e-9)
            x = self.x0 if not self.pieces else self.pieces[-1][2][-1]
            ts, ys, ks, status, h = integrate(*self.args, x, self.u, self.w, target - start, self.h, RTOL, self.atol,
                                              MAX_STEPS)
            self.h = h
            if ts.size > 1:
                self.pieces.append((start, ts, ys, ks))
                self.reach = start + float(ts[-1])
            if status != 0:
                self.failed = True

    def __call__(self, s: Any) -> np.ndarray:
        s = np.asarray(s, dtype=float).reshape(-1)
        if s.size == 0:
            return np.empty((0, self.x0.size))
        top = float(s.max())
        if top > self.reach:
            self._extend(top)
        if len(self.pieces) == 1 and top <= self.reach:  # the usual call: one piece, the times inside it
            start, ts, ys, ks = self.pieces[0]
            return dense(ts, ys, ks, s - start if start else s)  # dense() returns x0 itself at s = 0
        out = np.empty((s.size, self.x0.size))
        at0 = s == 0.0
        if not self.pieces:
            out[:] = np.nan
            out[at0] = self.x0
            return out
        if len(self.pieces) == 1:
            out[:] = self._piece(0, s)
        else:
            starts = np.array([p[0] for p in self.pieces])
            which = np.clip(np.searchsorted(starts, s, side="right") - 1, 0, len(self.pieces) - 1)
            for j in np.unique(which).tolist():
                sel = which == j
                out[sel] = self._piece(j, s[sel])
        out[at0] = self.x0  # the start exactly
        out[s > self.reach] = np.nan  # past where a failed integration stopped
        return out

    def _piece(self, j: int, s: np.ndarray) -> np.ndarray:
        """The states at the times ``s`` of piece ``j``: its local times are clipped to its
        span, which the piece's start, a sum of floats, can miss by an ulp either way."""
        start, ts, ys, ks = self.pieces[j]
        return dense(ts, ys, ks, np.clip(s - start, 0.0, ts[-1]))


# numba's cache of this module's compiled functions also depends on the files they call into
depend_on(globals(), _calls_module)
