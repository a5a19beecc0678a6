"""Where a hold ends: the trajectories a hold flows along (closed-form held flows and the
ODE integrator's dense output) and the march along them that locates the first time a
rule's condition fails (``_locate``: chunks of steps, each decided by the compiled scan
where it applies, else by numpy, then refined to the event's time), for
:mod:`stlverify.sim.loop`.  A private module: the loop is its only user."""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np
from numpy.typing import NDArray

from ..control.law import PhaseLaw
from .noise import Noise
from .outcomes import REFINE_REL, LOCATE_ULPS, HoldEnd
from .rules import Hold


Array = NDArray[np.float64]


class _Trajectory:
    """The state along one hold, ``traj(ts) -> (N, n)`` for times in ``[t0, t_max]``."""

    t0: float
    t_max: float
    failed: str | None = None

    def __call__(self, ts: Array) -> Array:
        raise NotImplementedError  # pragma: no cover - abstract

    def extend(self, t: float) -> None:
        """Make the trajectory reach ``t`` if it can (``t_max`` says how far it got)."""

    def aux(self, ts: Array) -> Array:
        """Integrated columns beyond the plant's state at each time (N, k): the continuous
        law's eps (k = 1); none (k = 0) for a hold."""
        return np.zeros((np.asarray(ts).size, 0))

    def compiled_flow(self) -> tuple[tuple[Any, ...], float] | None:
        """``(data, cut)`` where the trajectory is a hold's closed-form flow of one span,
        compiled (:class:`~stlverify.control._flows.CompiledFlow`, whose ``data`` compiled
        code reads, its times elapsed from ``cut``); else ``None``."""
        return None


@dataclass(eq=False)
class _Held(_Trajectory):
    """The closed-form flow of a held input, span by span between the noise's jumps
    (:meth:`~stlverify.control.plants.Plant.held`, each span's flow built once)."""

    flows: list[Callable[[Array], Array]]
    cuts: Array  # the spans' start times
    t0: float
    x0: Array
    t_max: float
    failed: str | None = None

    @classmethod
    def build(cls, plant: Any, u_hat: Array, noise: Noise, t0: float, x0: Array, t_max: float,
              compiled: bool = False) -> "_Held | None":
        """The hold's flow, or ``None`` if the plant has no closed form (``compiled``: the
        plant's compiled closed form, :meth:`~stlverify.control.plants.Plant.held`)."""
        spans = _spans(noise, t0, t_max) or [(t0, t0)]
        flows, x = [], x0
        for k, (a, b) in enumerate(spans):
            flow = plant.held(x, u_hat, noise(0.5 * (a + b), x), compiled=compiled)
            if flow is None:
                return None
            flows.append(flow)
            if k + 1 < len(spans):
                x = flow(np.array([b - a]))[0]
        return cls(flows, np.array([a for a, _ in spans]), t0, x0, t_max)

    def compiled_flow(self) -> tuple[tuple[Any, ...], float] | None:
        if len(self.flows) != 1:
            return None
        data = getattr(self.flows[0], "data", None)
        return None if data is None else (data, float(self.cuts[0]))

    def __call__(self, ts: Array) -> Array:
        ts = np.asarray(ts, dtype=float)
        if len(self.flows) == 1:
            return self.flows[0](ts - self.cuts[0])
        k = np.clip(np.searchsorted(self.cuts, ts, side="right") - 1, 0, len(self.cuts) - 1)
        out = np.empty((ts.size, self.x0.size))
        for j in np.unique(k).tolist():
            sel = k == j
            out[sel] = self.flows[j](ts[sel] - self.cuts[j])
        return out


@dataclass(eq=False)
class _Ode(_Trajectory):
    """A numerical trajectory (dense outputs of ``solve_ivp``), extended on demand."""

    rhs: Callable[[float, Array], Array]
    noise: Noise
    t0: float
    x0: Array
    stop: float
    method: str
    rtol: float
    atol: float
    events: list[Any] = field(default_factory=list)
    failed: str | None = None
    sols: list[Any] = field(default_factory=list)
    #: how many leading columns are the plant's state (the rest auxiliary, as the continuous
    #: law's eps); None: all of them
    n_state: int | None = None
    t_max: float = field(init=False)
    hit: bool = field(init=False, default=False)  # a terminal event stopped it
    x_end: Array = field(init=False)

    def __post_init__(self) -> None:
        self.t_max, self.x_end = self.t0, self.x0
        self._spans = _spans(self.noise, self.t0, self.stop)

    def extend(self, t: float) -> None:
        while self.t_max < min(t, self.stop) and self._spans and not (self.failed or self.hit):
            a, b = self._spans.pop(0)
            try:
                sol = _ivp(self.rhs, (a, b), self.x_end, method=self.method, rtol=self.rtol, atol=self.atol,
                           events=self.events or None)
            except ValueError as e:
                self.failed = f"numerical failure at t = {a:.6g}: {e}"
                return
            if sol.status < 0 or not np.all(np.isfinite(sol.y)):
                if sol.sol is not None:
                    self.sols.append(sol.sol)
                self.t_max = float(sol.t[-1])
                self.failed = f"the integrator failed at t = {sol.t[-1]:.6g}: {sol.message}"
                return
            self.sols.append(sol.sol)
            self.t_max, self.x_end = float(sol.t[-1]), sol.y[:, -1].copy()
            if sol.status == 1:
                self.hit = True

    def __call__(self, ts: Array) -> Array:
        out = self.full(ts)
        return out if self.n_state is None else out[:, :self.n_state]

    def aux(self, ts: Array) -> Array:
        """The integrated columns after the plant's state (N, k); (N, 0) if there are none."""
        out = self.full(ts)
        return out[:, self.n_state:] if self.n_state is not None else out[:, :0]

    def full(self, ts: Array) -> Array:
        """Every integrated column at each time of ``ts``: shape (N, len(x0))."""
        ts = np.asarray(ts, dtype=float)
        if ts.size and float(ts.max()) > self.t_max:
            self.extend(float(ts.max()))
        out = np.full((ts.size, self.x0.size), np.nan)
        out[ts == self.t0] = self.x0
        for s in self.sols:  # in time order; a later one owns a shared end point
            if not s.interpolants:
                continue
            m = (ts >= s.t_min - 1e-12) & (ts <= s.t_max + 1e-12)
            if np.any(m):
                out[m] = np.asarray(s(ts[m]), dtype=float).T.reshape(int(m.sum()), -1)
        return out


def _ivp(rhs: Any, span: tuple[float, float], y0: Array, *, method: str, rtol: float, atol: float,
         events: list[Any] | None = None) -> Any:
    """``solve_ivp`` with dense output; a step landing within rounding of an event's root
    makes scipy's event bracketing fail (``brentq``: "f(a) and f(b) must have different
    signs", scipy issues 15262 and 17066), so such a span is retried with smaller steps,
    which moves the step ends off the root.  Raises ValueError if every retry fails."""
    from scipy.integrate import solve_ivp  # scipy.integrate takes 0.4 s to import: only runs pay it

    width = span[1] - span[0]
    err: ValueError | None = None
    for max_step in (math.inf, width / 7.0, width / 61.0):
        try:
            return solve_ivp(rhs, span, y0, method=method, rtol=rtol, atol=atol, dense_output=True,
                             events=events, max_step=max_step)
        except ValueError as e:  # only event bracketing and OdeSolution construction raise here
            err = e
    raise ValueError(f"event location failed on [{span[0]:.17g}, {span[1]:.17g}] after 3 step choices: {err}")


#: Noise knots closer than this many ulp to a span's end are merged into the neighbouring
#: span.  A span of one ulp is not a step any integrator can take (LSODA rejects it as
#: "illegal input"; found by a random scenario with a knot at 7.999999999999999 and the
#: phase ending at 8); holding the neighbour's noise value on it instead moves the state by
#: at most ``bound * SLIVER_ULPS * ulp(t)``, far below the integration tolerance.
SLIVER_ULPS = 8


def _spans(noise: Noise, t0: float, t1: float) -> list[tuple[float, float]]:
    """Integration spans of ``[t0, t1]`` cut at the noise's jumps, without slivers."""
    knots = noise.breakpoints(t0, t1)
    if not knots.size:  # no jump (the noise-free runs): one span
        return [(t0, t1)] if t1 > t0 else []
    tol = SLIVER_ULPS * math.ulp(max(abs(t0), abs(t1), 1.0))  # np.spacing of a finite positive float
    cuts = [t0]
    for c in knots.tolist():
        if c - cuts[-1] > tol and t1 - c > tol:
            cuts.append(c)
    if t1 > t0:
        cuts.append(t1)
    return list(zip(cuts[:-1], cuts[1:]))


# -- locating a hold's end ----------------------------------------------------------------------
#: steps per scan chunk, and the factor a step shrinks by where the look-ahead fails (the
#: failure is often the look-ahead's conservatism over a long step, not the condition)
_CHUNK = 64


_SHRINK = 8


def _tolerance(t: float, t0: float) -> float:
    return max(LOCATE_ULPS * float(np.spacing(abs(t) + 1.0)), REFINE_REL * (t - t0))


def _funnel_margin(law: PhaseLaw, ts: Array, xs: Array) -> Array:
    """``min(1 + xi, -xi)``: positive inside the funnel."""
    with np.errstate(invalid="ignore"):
        xi = law.xi_many(xs, ts)
        m = np.minimum(1.0 + xi, -xi)
    return np.where(np.isfinite(m), m, -np.inf)


def _first_root(fun: Callable[[Array, Array], Array], traj: _Trajectory, ts: Array, xs: Array) -> float | None:
    """The first sign change of ``fun`` on the grid, refined by ``brentq``; ``None`` if the
    margin stays positive at every grid point."""
    k = _first_bad(fun, ts, xs)
    return None if k is None else _root_from(fun, traj, ts, k)


def _first_bad(fun: Callable[[Array, Array], Array], ts: Array, xs: Array) -> int | None:
    """The index of the first grid point where ``fun`` is not positive, or ``None``."""
    bad = np.flatnonzero(fun(ts, xs) <= 0)
    return int(bad[0]) if bad.size else None


def _root_from(fun: Callable[[Array, Array], Array], traj: _Trajectory, ts: Array, k: int) -> float:
    """The root of ``fun`` in ``[ts[k - 1], ts[k]]`` (``ts[0]`` for ``k = 0``), where the
    margin is still >= 0; never below ``ts[k - 1]``."""
    if k == 0:
        return float(ts[0])
    a, b = float(ts[k - 1]), float(ts[k])
    g = lambda s: float(fun(np.array([s]), traj(np.array([s])))[0])  # noqa: E731
    if not math.isfinite(g(b)):
        b = _last_finite(g, a, b)
        if g(b) > 0:
            return b
    from scipy.optimize import brentq

    tol = 4.0 * float(np.spacing(abs(b) + 1.0))  # brentq converges superlinearly: locate to rounding
    r = float(brentq(g, a, b, xtol=tol, rtol=4 * np.finfo(float).eps))
    # the end is where the margin is still >= 0: a threshold is never passed, only met
    for _ in range(60):
        if r <= a or g(r) >= 0:
            return max(r, a)
        r -= tol
        tol *= 2.0
    return a


def _last_finite(g: Callable[[float], float], a: float, b: float) -> float:
    for _ in range(60):
        mid = 0.5 * (a + b)
        if math.isfinite(g(mid)):
            a = mid
        else:
            b = mid
    return a


_STEPS = np.arange(_CHUNK + 1, dtype=float)


def _grid(t: float, h: float, stop: float) -> Array:
    """``t + h k`` for ``k = 0 .. _CHUNK``, cut at ``stop``, without repeated points (the
    grid is non-decreasing, so a repeat is the same as its predecessor)."""
    ts = np.minimum(t + h * _STEPS, stop)
    keep = ts[1:] > ts[:-1]
    return ts if keep.all() else ts[np.concatenate(([True], keep))]


def _locate(law: PhaseLaw, hold: Hold, traj: _Trajectory, stop: float, h0: float
            ) -> tuple[float, HoldEnd, Array | None]:
    """Scan the hold from ``t0`` to ``stop`` for the first funnel exit or firing of its
    condition (continuously watched).

    A condition with a certified look-ahead is marched: each step ``[t_j, t_j + h]`` is
    taken only if ``safe`` proves the condition cannot fire in it; at the first step that
    cannot be proven, the march restarts there with steps ``h / _SHRINK``, until a step within
    tolerance cannot be proven: the hold ends there, and every time before it was proven
    safe.  An uncertified condition and the funnel are sampled on the same grid.

    Returns the end, why, and the state there where the compiled scan computed it (else
    ``None``: the segment's ``state`` gives it)."""
    cond = hold.condition
    safe = getattr(cond, "safe", None) if cond is not None else None
    t = hold.t0
    h = max(h0, _tolerance(t, t))
    watched = t  # the funnel has been watched up to here (a refinement re-scans no new time)
    scan = _compiled_scan(law, traj, cond) if safe is not None else None
    if scan is not None:  # the whole scan compiled, unless the state comes near an edge
        return _scanned(law, hold, traj, stop, scan(t, stop, h0))
    return _march(law, hold, traj, stop, t, h, watched)


def _scanned(law: PhaseLaw, hold: Hold, traj: _Trajectory, stop: float, scan: tuple[Any, ...]
             ) -> tuple[float, HoldEnd, Array | None]:
    """The hold's end from the compiled scan's result ``(status, end, t, h, watched, x_end)``
    (:func:`stlverify.sim._scankernel.locate_held`): where it ended the hold, or, where it
    handed over near a funnel edge, where :func:`_march` ends it from there."""
    status, end, t, h, watched, x_end = scan
    if status == _STATE_END:
        return end, HoldEnd.STATE, x_end
    if status == _TIME_END:
        return stop, HoldEnd.TIME, x_end
    return _march(law, hold, traj, stop, t, h, watched)


def _march(law: PhaseLaw, hold: Hold, traj: _Trajectory, stop: float, t: float, h: float, watched: float
           ) -> tuple[float, HoldEnd, None]:
    """:func:`_locate`'s scan in numpy, from ``t`` with the step ``h``, the funnel watched up
    to ``watched`` (where the compiled scan handed over, or from the hold's start)."""
    cond = hold.condition
    safe = getattr(cond, "safe", None) if cond is not None else None
    chunk = _compiled_chunk(traj, cond) if safe is not None else None
    while t < stop:
        if chunk is not None:
            ts, xs, unsafe = chunk(t, h, stop)
        else:
            ts = _grid(t, h, stop)
            xs = traj(ts)
        if traj.failed is not None and traj.t_max < ts[-1]:
            ok = ts <= traj.t_max
            ts, xs = ts[ok], xs[ok]
            if ts.size < 2:
                return traj.t_max, HoldEnd.FAILURE, None
        ends: list[tuple[float, HoldEnd]] = []
        exit_at: _Exit | None = None  # where the funnel's margin first fails in the new part of this chunk
        if ts[-1] > watched:
            k = max(int(np.searchsorted(ts, watched)) - 1, 0)  # the grid is sorted: its first point >= watched
            exit_at = _Exit.find(law, traj, ts[k:], xs[k:])
            watched = float(ts[-1])
        if safe is None and exit_at is not None:  # sampled, not certified: both ends are located
            ends.append((exit_at.time(), HoldEnd.FUNNEL))
        if cond is not None and safe is None:
            tc = _first_root(cond.margin, traj, ts, xs)
            if tc is not None:
                ends.append((tc, HoldEnd.STATE))
        if safe is not None:
            j = (None if unsafe < 0 else unsafe) if chunk is not None else _first_unsafe(cond, ts, xs)
            if j is not None:
                step = float(ts[j + 1] - ts[j])
                # the exit is located only if it can come first: it lies at or after its bracket's start
                if exit_at is not None and exit_at.earliest <= ts[j] and exit_at.time() <= ts[j]:
                    return exit_at.time(), HoldEnd.FUNNEL, None
                if step <= _tolerance(float(ts[j + 1]), hold.t0):
                    return float(ts[j]), HoldEnd.STATE, None
                # a failure at the first step is the condition close by: refine it at once;
                # a later one may be the look-ahead's conservatism over a long step
                t, h = float(ts[j]), step / (_CHUNK if j == 0 else _SHRINK)
                continue
        if exit_at is not None and safe is not None:
            ends.append((exit_at.time(), HoldEnd.FUNNEL))
        if ends:
            return (*min(ends, key=lambda e: e[0]), None)
        if traj.failed is not None and traj.t_max <= ts[-1]:
            return traj.t_max, HoldEnd.FAILURE, None
        t = float(ts[-1])
        h *= 2.0
    return stop, HoldEnd.TIME, None


def _compiled_hold(traj: _Trajectory, cond: Any) -> tuple[tuple[Any, ...], float, tuple[Array, ...]] | None:
    """What compiled code needs to scan a hold itself: its flow's data, the span's start and
    the condition's box look-ahead ``(x0, delta_x, speed)``, where the hold has one span of a
    compiled flow (:class:`~stlverify.control._flows.CompiledFlow`, which exposes its
    ``data``) and the condition a box look-ahead (the threshold rule's); else ``None``."""
    box = getattr(cond, "look_ahead_box", None)
    flow = traj.compiled_flow() if box is not None else None
    return None if flow is None else (*flow, box)


def _compiled_chunk(traj: _Trajectory, cond: Any) -> Callable[[float, float, float], tuple[Array, Array, int]] | None:
    """``(t, h, stop) -> (ts, xs, j)``: a scan chunk's grid (:func:`_grid`), the states there
    and the first step the look-ahead cannot prove (``-1``: none), in one compiled call
    (:func:`stlverify.sim._scankernel.held_chunk`), where :func:`_compiled_hold` applies;
    else ``None``."""
    hold = _compiled_hold(traj, cond)
    if hold is None:
        return None
    from ._scankernel import held_chunk

    data, cut, box = hold
    return lambda t, h, stop: held_chunk(float(t), float(h), float(stop), _CHUNK, cut, *data, *box)


#: The funnel margin (``min(1 + xi, -xi)``) above which the compiled scan decides a chunk
#: itself (:func:`stlverify.sim._scankernel.locate_held`): its ``gamma`` comes from the C
#: library's ``exp``, numpy's may differ from it by an ulp or two, which moves the margin by
#: under 1e-15; within this of an edge the numpy scan decides, so the two never disagree.
WATCH_BAND = 1e-12


def _compiled_scan(law: PhaseLaw, traj: _Trajectory, cond: Any
                   ) -> Callable[[float, float, float], tuple[int, float, float, float, float, Array]] | None:
    """``(t0, stop, h0) -> (status, end, t, h, watched, x_end)``: :func:`_locate`'s whole scan of a
    certified threshold hold in one compiled call
    (:func:`stlverify.sim._scankernel.locate_held`), where :func:`_compiled_hold` applies
    and the law has a compiled rho; else ``None``."""
    hold = _compiled_hold(traj, cond)
    static = _scan_arguments(law) if hold is not None else None
    if static is None:
        return None
    data, cut, box = hold  # type: ignore[misc]
    kernel, funnel, packed, eta = static
    return lambda t0, stop, h0: kernel.locate_held(float(t0), float(stop), float(h0), _CHUNK, float(_SHRINK),
                                                   LOCATE_ULPS, REFINE_REL, cut, *data, *box, funnel, *packed, eta,
                                                   WATCH_BAND)


#: :func:`stlverify.sim._scankernel.locate_held`'s statuses (that module loads numba)
_STATE_END, _TIME_END = 0, 1


@functools.lru_cache(maxsize=64)
def _scan_arguments(law: PhaseLaw) -> tuple[Any, ...] | None:
    """What :func:`_compiled_scan` passes for the law, once per law: the compiled scan's
    module (its function is looked up at each call), the funnel ``(gamma0, gamma_inf, decay,
    start, rho_max)``, rho's packed leaves and eta; ``None`` where rho is not compiled."""
    packed = law.rho.compiled_arrays()
    if packed is None:
        return None
    from . import _scankernel

    f = law.funnel
    funnel = (float(f.gamma0), float(f.gamma_inf), float(f.decay), float(law.start), float(f.rho_max))
    return _scankernel, funnel, packed, float(law.rho.eta)


def _first_unsafe(cond: Any, ts: Array, xs: Array) -> int | None:
    """The first step ``[ts[j], ts[j + 1]]`` from ``xs[j]`` that the condition's certified
    look-ahead cannot prove safe, or ``None``: its compiled ``first_unsafe`` where it has one
    (the threshold condition), else from ``safe``."""
    fast = getattr(cond, "first_unsafe", None)
    if fast is not None:
        return fast(ts, xs)
    bad = np.flatnonzero(~cond.safe(ts[:-1], xs[:-1], np.diff(ts)))
    return int(bad[0]) if bad.size else None


def _first_outside(law: PhaseLaw, ts: Array, xs: Array) -> int | None:
    """The first grid point outside the funnel (:func:`_funnel_margin` not positive), or
    ``None``: compiled (:func:`stlverify.logic._softmin.first_outside`, the same floats)
    where the law evaluates rho compiled, else in numpy."""
    packed = law.rho.compiled_arrays()
    if packed is None:
        return _first_bad(_Exit._margin(law), ts, xs)
    f = law.funnel
    k = _softmin().first_outside(np.ascontiguousarray(xs, dtype=float), f.gamma(ts - law.start), float(f.rho_max),
                                 *packed, law.rho.eta)
    return None if k < 0 else k


def _softmin() -> Any:
    """:mod:`stlverify.logic._softmin`, imported on first use (it loads numba)."""
    from ..logic import _softmin as module

    return module


@dataclass(eq=False)
class _Exit:
    """A funnel exit bracketed on a scan grid: the margin is positive before ``ts[k]`` and
    not at it.  :meth:`time` refines it (``brentq``) on first use only: next to an edge the
    margin can fail on the grid at every hold while the rule's own condition ends the hold
    first, and the refinement is then not needed (measured on a mutant of the suite, it was
    a third of the run)."""

    law: PhaseLaw
    traj: _Trajectory
    ts: Array
    k: int
    _time: float | None = None

    @classmethod
    def find(cls, law: PhaseLaw, traj: _Trajectory, ts: Array, xs: Array) -> "_Exit | None":
        k = _first_outside(law, ts, xs)
        return None if k is None else cls(law, traj, ts, k)

    @staticmethod
    def _margin(law: PhaseLaw) -> Callable[[Array, Array], Array]:
        return lambda s, y: _funnel_margin(law, s, y)

    @property
    def earliest(self) -> float:
        """No exit is located before this time (the bracket's start)."""
        return float(self.ts[max(self.k - 1, 0)])

    def time(self) -> float:
        if self._time is None:
            self._time = _root_from(self._margin(self.law), self.traj, self.ts, self.k)
        return self._time


def _locate_at_samples(law: PhaseLaw, hold: Hold, traj: _Trajectory, t_end: float) -> tuple[float, HoldEnd]:
    """A periodic hold: the funnel is watched continuously, the condition only at the
    samples ``t0 + k period``."""
    period = float(hold.period)  # type: ignore[arg-type]
    cond = hold.condition
    stop = min(hold.horizon, t_end) if hold.look_ahead else t_end
    k = 0
    while True:
        ks = k + np.arange(1, _CHUNK + 1)
        samples = hold.t0 + ks * period
        last = bool(samples[-1] >= stop)
        samples = np.append(samples[samples < stop], stop) if last else samples
        starts = np.append(hold.t0 + k * period, samples[:-1])
        fine = np.unique((starts[:, None] + (samples - starts)[:, None] * np.linspace(0.0, 1.0, 5)[None, :]).ravel())
        xf = traj(fine)
        te = _first_root(lambda s, y: _funnel_margin(law, s, y), traj, fine, xf)
        if traj.failed is not None and traj.t_max < fine[-1]:
            return traj.t_max, HoldEnd.FAILURE
        xs = traj(samples)
        inner = samples < t_end
        if hold.look_ahead:
            nxt = np.minimum(samples + period, t_end)
            fire = inner & ((nxt > hold.horizon) | ~cond.safe(samples, xs, nxt - samples))
            cause = np.full(samples.size, HoldEnd.STATE)
        else:
            late = (samples - hold.t0 > hold.delta_t) if hold.delta_t is not None else np.zeros(samples.size, bool)
            crossed = cond.margin(samples, xs) < 0
            fire = inner & (crossed | late)
            cause = np.where(crossed, HoldEnd.STATE, HoldEnd.TIME)
        ends = [(float(t_end), HoldEnd.END)] if not np.all(inner) else []
        if np.any(fire):
            k_fire = int(np.argmax(fire))
            ends.append((float(samples[k_fire]), cause[k_fire]))
        if te is not None:
            ends.append((te, HoldEnd.FUNNEL))
        if ends:
            return min(ends, key=lambda e: e[0])
        k += _CHUNK
