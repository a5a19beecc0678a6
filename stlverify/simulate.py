"""Closed-loop runs of one phase with trigger events located in continuous time.

This is the first slice of the simulator (issue 4): one phase, the continuous law or a
zero-order hold with a triggering rule, and exact event location.  Between triggers the
plant ``x' = f(x) + g(x) u_hat + w(t, x)`` is integrated by scipy's ``solve_ivp``; the rule
``||x - x_i||_inf > delta_x`` (per component: ``|x_j - x_ij| > delta_j``) is two smooth
event functions per component, ``delta_j -+ (x_j - x_ij)``, located by the integrator's
root finder on its dense output; ``t - t_i > delta_t`` ends the integration span, so it is
exact.  Noise jump times also end spans, so no step straddles a discontinuity.

Controllers (the rule and where ``delta`` comes from):

* :class:`Continuous`: ``u(x, t)`` inside the right-hand side, no sampling;
* :class:`Certified`: the paper's rule with ``delta_i`` from :func:`stlverify.certify.certify`
  at every trigger (``aniso=True``: per-component thresholds);
* :class:`FixedThreshold`: a user-given ``delta`` (uncertified);
* :class:`Sampled`: certified ``delta_i`` checked only at 100 Hz, as in the paper's experiment.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any, Callable

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.integrate import solve_ivp

from .certify import CertificationError, certify
from .control import OutsideFunnelError, PhaseLaw
from .funnel import EPS_RESOLVABLE, Funnel
from .noise import Noise, ZeroNoise

__all__ = ["Continuous", "Certified", "FixedThreshold", "Sampled", "Segment", "PhaseRun", "TaskRun", "run_phase", "run_task",
           "CONTROLLERS", "controller_named", "simulate"]

Array = NDArray[np.float64]


@dataclass(frozen=True, slots=True)
class Continuous:
    """The continuous law, integrated without sampling."""

    name: str = "continuous"


@dataclass(frozen=True, slots=True)
class Certified:
    """Zero-order hold with certified thresholds (paper eq. (13); ``aniso``: per component)."""

    aniso: bool = False
    splits: int = 0

    @property
    def name(self) -> str:
        return "etc-aniso" if self.aniso else "etc"


@dataclass(frozen=True, slots=True)
class FixedThreshold:
    """Zero-order hold with one user-given threshold for every component and for time."""

    delta: float
    name: str = "fixed"


@dataclass(frozen=True, slots=True)
class Sampled:
    """The paper's experiment: certified ``delta_i``, but the rule checked only every ``period``
    seconds (100 Hz), so the state may overshoot its threshold between checks."""

    period: float = 0.01
    aniso: bool = False
    name: str = "sampled"


Controller = Continuous | Certified | FixedThreshold | Sampled


@dataclass(frozen=True, slots=True, eq=False)
class Segment:
    """One hold interval ``[t0, t1)`` (or the whole run for the continuous law)."""

    t0: float
    t1: float
    x0: Array
    u_hat: Array | None  # None for the continuous law
    delta_x: Array | None
    delta_t: float | None
    tau: float | None
    cause: str  # why it ended: "state", "time", "end", "funnel" (left it) or "failure"
    sols: tuple[Any, ...] = field(repr=False, default=())  # dense outputs covering [t0, t1]
    #: the certificate's claim, for the ``certificate`` check: bounds ``M`` (m, n + 1) of
    #: ``|du_k/dz_j|`` over the box ``[lo, hi] x [t0, t_hi]``, as ``(M, lo, hi, t_hi)``
    claim: tuple[Array, Array, Array, float] | None = field(repr=False, default=None)

    def state(self, t: float) -> Array:
        for s in self.sols:
            if s.interpolants and s.t_min - 1e-12 <= t <= s.t_max + 1e-12:
                return np.asarray(s(t), dtype=float)
        raise ValueError(f"t = {t} is outside the segment [{self.t0}, {self.t1}]")


@dataclass(frozen=True, slots=True, eq=False)
class PhaseRun:
    """A run of one phase: its segments and how it ended."""

    law: PhaseLaw
    controller: str
    segments: tuple[Segment, ...]
    ok: bool
    message: str

    @property
    def triggers(self) -> Array:
        """Trigger times ``t_i`` (the first is the phase start)."""
        return np.array([s.t0 for s in self.segments if s.u_hat is not None])

    def state(self, t: float) -> Array:
        for s in self.segments:
            if s.t0 - 1e-12 <= t <= s.t1 + 1e-12:
                return s.state(t)
        raise ValueError(f"t = {t} is outside the run")

    def grid(self, dt: float) -> tuple[Array, Array]:
        """States on a dense grid of step at most ``dt``, including every segment's ends."""
        ts: list[float] = []
        for s in self.segments:
            k = max(2, int(math.ceil((s.t1 - s.t0) / dt)) + 1)
            ts.extend(np.linspace(s.t0, s.t1, k).tolist())
        t = np.array(sorted(set(ts)))
        return t, np.array([self.state(v) for v in t])


def _rhs_hold(law: PhaseLaw, noise: Noise, u_hat: Array):  # noqa: ANN202 - a closure for solve_ivp
    plant = law.plant

    def rhs(t: float, x: Array) -> Array:
        return plant.f(x) + plant.g(x) @ u_hat + noise(t, x)

    return rhs


def _events(x_i: Array, delta: Array) -> list[Any]:
    evs = []
    for j in range(x_i.size):
        for sign in (1.0, -1.0):
            def ev(t: float, x: Array, j: int = j, sign: float = sign) -> float:
                return float(delta[j] - sign * (x[j] - x_i[j]))
            ev.terminal = True  # type: ignore[attr-defined]
            ev.direction = -1  # type: ignore[attr-defined]
            evs.append(ev)
    return evs


def _ivp(rhs: Any, span: tuple[float, float], y0: Array, *, method: str, rtol: float, atol: float,
         events: list[Any] | None = None) -> Any:
    """``solve_ivp`` with dense output; a step landing within rounding of an event's root
    makes scipy's event bracketing fail (``brentq``: "f(a) and f(b) must have different
    signs", scipy issues 15262 and 17066), so such a span is retried with smaller steps,
    which moves the step ends off the root.  Raises ValueError if every retry fails."""
    width = span[1] - span[0]
    err: ValueError | None = None
    for max_step in (math.inf, width / 7.0, width / 61.0):
        try:
            return solve_ivp(rhs, span, y0, method=method, rtol=rtol, atol=atol, dense_output=True,
                             events=events, max_step=max_step)
        except ValueError as e:  # only event bracketing and OdeSolution construction raise here
            err = e
    raise ValueError(f"event location failed on [{span[0]:.17g}, {span[1]:.17g}] after 3 step choices: {err}")


def _funnel_event(law: PhaseLaw) -> Any:
    """Zero where the state reaches either funnel edge (xi = -1 or xi = 0): terminal."""
    def ev(t: float, x: Array) -> float:
        xi = law.xi(x, t)
        return float(min(1.0 + xi, -xi))
    ev.terminal = True  # type: ignore[attr-defined]
    ev.direction = -1  # type: ignore[attr-defined]
    return ev


def exit_diagnosis(law: PhaseLaw, x: Array, t: float, xdot: Array, noise_bound: float = 0.0,
                   rtol: float = 1e-9, atol: float = 1e-12) -> str:
    """Where and why the state left the funnel: which edge, the rates that met there, and
    the ``eps`` the law would have needed to hold the state (:func:`demand`)."""
    f = law.funnel
    tau = t - law.start
    rho = float(law.rho.value(x))
    gamma = float(f.gamma(tau))
    drho = float(law.rho.gradient(x) @ xdot)
    xi = (rho - f.rho_max) / gamma
    if xi <= -0.5:
        edge_rate = -float(f.dgamma(tau))
        return (f"left the funnel through its lower edge at t = {t:.6g}: rho = {rho:.6g}, edge rho_max - gamma = "
                f"{f.rho_max - gamma:.6g}; rho rose at {drho:.4g}/s while the edge rose at {edge_rate:.4g}/s "
                f"(the input could not keep rho ahead of the shrinking funnel; "
                f"{demand(law, x, t, noise_bound, xi, rtol, atol)})")
    return (f"left the funnel through its upper edge at t = {t:.6g}: rho = {rho:.6g} reached rho_max = {f.rho_max:g} "
            f"(rising at {drho:.4g}/s; {demand(law, x, t, noise_bound, xi, rtol, atol)})")


#: The integrator's resolution of xi in :func:`demand` is a first-order estimate from one
#: step's local error; errors accumulate over steps, so a demand within this factor of it is
#: reported as possibly the integration's (an omnidirectional random scenario left the funnel
#: with the demand at 1.8 times the estimate, where the exact law cannot leave it).
INTEGRATION_MARGIN = 10.0


def demand(law: PhaseLaw, x: Array, t: float, noise_bound: float, xi: float, rtol: float = 1e-9,
           atol: float = 1e-12) -> str:
    """What holding the state at the nearer funnel edge asks of ``eps``, against what the run
    can resolve (:meth:`PhaseLaw.holding_eps`).

    ``eps = e`` puts ``xi`` within ``1 / (1 + exp|e|)`` of the edge.  A double resolves xi to
    :data:`~stlverify.funnel.XI_RESOLUTION` (``|eps| <= 29.9``); the integrator, whose state
    carries an error of about ``rtol |x| + atol``, resolves it only to
    ``(rtol |x|_inf + atol) ||grad rho||_1 / gamma``, which is usually coarser.  A demand
    finer than that makes an exit the integration's as much as the law's."""
    up, low = law.holding_eps(x, t, noise_bound)
    need, edge = (low, "lower") if xi <= -0.5 else (up, "upper")
    text = f"holding rho at the {edge} edge here needs eps = {need:.4g}"
    if abs(need) > EPS_RESOLVABLE:
        return (text + f", beyond the |eps| <= {EPS_RESOLVABLE:.3g} that double precision resolves: the funnel is not "
                f"realisable at gain {law.gain_text()} (the drift, noise or funnel speed outweighs v^T K v = "
                f"{_authority(law, x):.3g}, v = g^T grad rho)")
    gap = 1.0 / (1.0 + math.exp(abs(need)))
    grad1 = float(np.sum(np.abs(law.rho.gradient(x))))
    step = (rtol * float(np.max(np.abs(x))) + atol) * grad1 / float(law.funnel.gamma(t - law.start))
    if gap < INTEGRATION_MARGIN * step:
        return (text + f", i.e. xi within {gap:.2g} of the edge, less than {INTEGRATION_MARGIN:g} times the {step:.2g} "
                f"to which the integrator (rtol {rtol:g}) resolves xi here: the exit may be the integration's rather "
                f"than the law's (a double would resolve it; a smaller rtol would tell)")
    return text + f", i.e. xi within {gap:.2g} of the edge, which this run resolves (to {max(step, 1e-13):.2g})"


def _authority(law: PhaseLaw, x: Array) -> float:
    """``v^T K v`` with ``v = g(x)^T grad rho(x)``: how fast the law moves rho per unit eps."""
    v = law.plant.g(x).T @ law.rho.gradient(x)
    return float(v @ law.gain @ v)


def _cap_diagnosis(law: PhaseLaw, x: Array, t: float, noise_bound: float, rtol: float, atol: float) -> str:
    """Why the thresholds got so small: where ``xi`` stood when the trigger budget ran out."""
    xi = law.xi(x, t)
    if not -1.0 < xi < 0.0:
        return f"there xi = {xi:.6g}, outside the funnel"
    return (f"there xi = {xi:.6g} (eps = {float(Funnel.eps(xi)):.4g}, eps' = {float(Funnel.deps(xi)):.3g}; the "
            f"certified thresholds shrink with 1/eps'); {demand(law, x, t, noise_bound, xi, rtol, atol)}")


#: Noise knots closer than this many ulp to a span's end are merged into the neighbouring
#: span.  A span of one ulp is not a step any integrator can take (LSODA rejects it as
#: "illegal input"; found by a random scenario with a knot at 7.999999999999999 and the
#: phase ending at 8); holding the neighbour's noise value on it instead moves the state by
#: at most ``bound * SLIVER_ULPS * ulp(t)``, far below the integration tolerance.
SLIVER_ULPS = 8


def _spans(noise: Noise, t0: float, t1: float) -> list[tuple[float, float]]:
    """Integration spans of ``[t0, t1]`` cut at the noise's jumps, without slivers."""
    tol = SLIVER_ULPS * np.spacing(max(abs(t0), abs(t1), 1.0))
    cuts = [t0]
    for c in noise.breakpoints(t0, t1).tolist():
        if c - cuts[-1] > tol and t1 - c > tol:
            cuts.append(c)
    if t1 > t0:
        cuts.append(t1)
    return list(zip(cuts[:-1], cuts[1:]))


def run_phase(law: PhaseLaw, x0: ArrayLike, t0: float, t1: float, *, controller: Controller,
              delta_u: float, noise: Noise | None = None, rtol: float = 1e-9, atol: float = 1e-12,
              max_triggers: int = 1_000_000, progress: Callable[[float, int], None] | None = None) -> PhaseRun:
    """Run ``law`` from ``(x0, t0)`` to ``t1`` under ``controller``.

    A numerical failure or a state that leaves the funnel ends the run with ``ok=False`` and
    a message saying where and why; it is never reported as a pass and never raises.
    ``progress(t, triggers)``, if given, is called at every trigger.
    """
    x = np.asarray(x0, dtype=float).copy()
    w = noise if noise is not None else ZeroNoise(x.size)
    segments: list[Segment] = []
    if isinstance(controller, Continuous):
        def rhs(t: float, z: Array) -> Array:
            # outside the funnel the law is undefined; the clip lets a step reach past the
            # edge so that the exit event is located on it (nothing after the exit is used)
            xi = min(max(law.xi(z, t), -1.0 + 1e-15), -1e-15)
            return law.plant.f(z) + law.plant.g(z) @ law._u(z, xi) + w(t, z)

        sols = []
        exit_ev = _funnel_event(law)
        for a, b in _spans(w, t0, t1):
            try:
                sol = _ivp(rhs, (a, b), x, method="LSODA", rtol=rtol, atol=atol, events=[exit_ev])
            except ValueError as e:
                return PhaseRun(law, controller.name, tuple(segments), False, f"numerical failure at t = {a:.6g}: {e}")
            if sol.status < 0 or not np.all(np.isfinite(sol.y)):
                segments.append(Segment(t0, float(sol.t[-1]), np.asarray(x0, dtype=float), None, None, None, None,
                                        "failure", tuple(sols + [sol.sol])))
                return PhaseRun(law, controller.name, tuple(segments), False,
                                f"the integrator failed at t = {sol.t[-1]:.6g}: {sol.message}")
            sols.append(sol.sol)
            x = sol.y[:, -1]
            if sol.status == 1:
                te = float(sol.t[-1])
                segments.append(Segment(t0, te, np.asarray(x0, dtype=float), None, None, None, None, "funnel",
                                        tuple(sols)))
                return PhaseRun(law, controller.name, tuple(segments), False,
                                exit_diagnosis(law, x, te, rhs(te, x) if np.isfinite(law.xi(x, te)) else x * 0,
                                               w.bound, rtol, atol))
        segments.append(Segment(t0, t1, np.asarray(x0, dtype=float), None, None, None, None, "end", tuple(sols)))
        return PhaseRun(law, controller.name, tuple(segments), True, "reached the end of the phase")

    t = t0
    hint = None
    while t < t1:
        if progress is not None:
            progress(t, len(segments))
        if len(segments) >= max_triggers:
            return PhaseRun(law, controller.name, tuple(segments), False,
                            f"more than {max_triggers} triggers before t = {t:.6g}: "
                            f"{_cap_diagnosis(law, x, t, w.bound, rtol, atol)}")
        try:
            u_hat = law.u(x, t)
        except OutsideFunnelError as e:
            return PhaseRun(law, controller.name, tuple(segments), False, f"left the funnel at t = {t:.6g}: {e}")
        tau = None
        if isinstance(controller, (Certified, Sampled)):
            try:
                cert = certify(law, x, t, delta_u=delta_u, aniso=controller.aniso, noise_bound=w.bound,
                               splits=getattr(controller, "splits", 0), scale_hint=hint)
            except CertificationError as e:
                return PhaseRun(law, controller.name, tuple(segments), False, f"at t = {t:.6g}: {e}")
            delta_x, delta_t, tau = cert.delta_x, cert.delta_t, cert.tau
            hint = cert.delta_t
            claim = (cert.row_mag, cert.box_lo, cert.box_hi, cert.t_hi)
        else:
            delta_x, delta_t = np.full(x.size, controller.delta), controller.delta
            claim = None
        rhs = _rhs_hold(law, w, u_hat)
        if isinstance(controller, Sampled):
            seg = replace(_sampled_hold(law, rhs, w, x, t, t1, u_hat, delta_x, delta_t, tau, controller.period, rtol,
                                        atol), claim=claim)
            segments.append(seg)
            if seg.cause == "failure":
                return PhaseRun(law, controller.name, tuple(segments), False,
                                f"the integrator failed at t = {seg.t1:.6g}")
            if seg.cause == "funnel":
                zz = seg.state(seg.t1)
                return PhaseRun(law, controller.name, tuple(segments), False,
                                exit_diagnosis(law, zz, seg.t1, rhs(seg.t1, zz), w.bound, rtol, atol))
            x, t = seg.state(seg.t1), seg.t1
            if seg.cause == "end":
                break
            continue
        end = min(t + delta_t, t1)
        events = [*_events(x, delta_x), _funnel_event(law)]
        sols: list[Any] = []
        cause = "time" if end < t1 else "end"
        z, tt = x, t
        for a, b in _spans(w, t, end):
            try:
                sol = _ivp(rhs, (a, b), z, method="RK45", rtol=rtol, atol=atol, events=events)
            except ValueError as e:
                return PhaseRun(law, controller.name, tuple(segments), False, f"numerical failure at t = {a:.6g}: {e}")
            if sol.status < 0 or not np.all(np.isfinite(sol.y)):
                segments.append(Segment(t, float(sol.t[-1]), x, u_hat, delta_x, delta_t, tau, "failure",
                                        tuple(sols + [sol.sol])))
                return PhaseRun(law, controller.name, tuple(segments), False,
                                f"the integrator failed at t = {sol.t[-1]:.6g}: {sol.message}")
            sols.append(sol.sol)
            z, tt = sol.y[:, -1], float(sol.t[-1])
            if sol.status == 1:  # a state event, or the funnel's edge
                cause = "funnel" if sol.t_events[-1].size else "state"
                break
        segments.append(Segment(t, tt, x, u_hat, delta_x, delta_t, tau, cause, tuple(sols), claim))
        if cause == "funnel":
            zz = np.asarray(z, dtype=float)
            return PhaseRun(law, controller.name, tuple(segments), False,
                            exit_diagnosis(law, zz, tt, rhs(tt, zz), w.bound, rtol, atol))
        x, t = np.asarray(z, dtype=float).copy(), tt
        if cause == "end":
            break
    return PhaseRun(law, controller.name, tuple(segments), True, "reached the end of the phase")


def _sampled_hold(law: PhaseLaw, rhs: Any, w: Noise, x_i: Array, t_i: float, t1: float, u_hat: Array,
                  delta_x: Array, delta_t: float, tau: float | None, period: float, rtol: float,
                  atol: float) -> Segment:
    """Hold ``u_hat`` and check the rule only at the sample times ``t_i + k period``."""
    sols: list[Any] = []
    z, t = x_i, t_i
    k = 0
    exit_ev = [_funnel_event(law)]
    while True:
        k += 1
        nxt = min(t_i + k * period, t1)
        for a, b in _spans(w, t, nxt):
            try:
                sol = _ivp(rhs, (a, b), z, method="RK45", rtol=rtol, atol=atol, events=exit_ev)
            except ValueError:
                return Segment(t_i, a, x_i, u_hat, delta_x, delta_t, tau, "failure", tuple(sols))
            if sol.status < 0 or not np.all(np.isfinite(sol.y)):
                return Segment(t_i, float(sol.t[-1]), x_i, u_hat, delta_x, delta_t, tau, "failure", tuple(sols))
            sols.append(sol.sol)
            z = sol.y[:, -1]
            if sol.status == 1:
                return Segment(t_i, float(sol.t[-1]), x_i, u_hat, delta_x, delta_t, tau, "funnel", tuple(sols))
        t = nxt
        if t >= t1:
            return Segment(t_i, t, x_i, u_hat, delta_x, delta_t, tau, "end", tuple(sols))
        if np.any(np.abs(z - x_i) > delta_x):
            return Segment(t_i, t, x_i, u_hat, delta_x, delta_t, tau, "state", tuple(sols))
        if t - t_i > delta_t:
            return Segment(t_i, t, x_i, u_hat, delta_x, delta_t, tau, "time", tuple(sols))


@dataclass(frozen=True, slots=True, eq=False)
class TaskRun:
    """The hybrid strategy over all phases of a task (paper section IV)."""

    phases: tuple[PhaseRun, ...]
    ok: bool
    message: str

    @property
    def triggers(self) -> Array:
        return np.concatenate([p.triggers for p in self.phases]) if self.phases else np.zeros(0)

    def state(self, t: float) -> Array:
        for p in reversed(self.phases):
            if p.segments and p.segments[0].t0 - 1e-12 <= t:
                return p.state(t)
        raise ValueError(f"t = {t} is before the run")


def run_task(assessment: Any, *, controller: Controller,
             noise: Noise | Callable[[PhaseLaw], Noise] | None = None, rtol: float = 1e-9, atol: float = 1e-12,
             progress: Callable[[int, float, int], None] | None = None,
             max_triggers: int = 1_000_000) -> TaskRun:
    """Run every phase of the assessed spec in turn; each funnel is designed at its switch.

    Phase k runs from its start to its end (``t_star`` for F, ``b`` for G, as
    :func:`stlverify.assess.assess` reports), its funnel designed from the state reached at
    the switch (time origin shifted to the switch).  ``noise`` is one noise for the whole
    run or a function of the phase's law (worst-case noise pushes against that phase's
    ``grad rho``).  ``progress(phase, t, triggers)`` is called at every trigger.
    """
    from .control import phase_law
    from .errors import StlVerifyError

    spec = assessment.spec
    x = spec.x0.copy()
    runs: list[PhaseRun] = []
    for rep in assessment.phases:
        try:
            law = phase_law(assessment, rep.index, x)
        except StlVerifyError as e:
            return TaskRun(tuple(runs), False, f"phase {rep.index} cannot be designed at t = {rep.start:g}: {e}")
        w = noise(law) if callable(noise) and not isinstance(noise, Noise) else noise
        tick = None if progress is None else (lambda t, k, i=rep.index: progress(i, t, k))
        run = run_phase(law, x, rep.start, rep.end, controller=controller, delta_u=spec.controller.delta_u,
                        noise=w, rtol=rtol, atol=atol, progress=tick, max_triggers=max_triggers)
        runs.append(run)
        if not run.ok:
            return TaskRun(tuple(runs), False, f"phase {rep.index}: {run.message}")
        x = run.state(rep.end)
    return TaskRun(tuple(runs), True, "every phase reached its end")


CONTROLLERS = ("continuous", "etc", "etc-aniso", "fixed", "sampled")


def controller_named(name: str, *, threshold: float | None = None, period: float = 0.01) -> Controller:
    """The controller a name on the command line stands for.

    ``etc`` and ``etc-aniso`` are the certified rules; ``sampled`` is the paper's experiment
    (certified anisotropic thresholds checked at 100 Hz); ``fixed`` needs ``threshold``.
    """
    from .errors import StlVerifyError

    if name == "continuous":
        return Continuous()
    if name == "etc":
        return Certified(aniso=False)
    if name == "etc-aniso":
        return Certified(aniso=True)
    if name == "sampled":
        return Sampled(period=period, aniso=True)
    if name == "fixed":
        if threshold is None or not (math.isfinite(threshold) and threshold > 0):
            raise StlVerifyError("the fixed controller needs a threshold > 0: pass --threshold DELTA "
                                 "(one delta for every state component and for time)")
        return FixedThreshold(float(threshold))
    raise StlVerifyError(f"unknown controller {name!r}: expected one of {', '.join(CONTROLLERS)}")


def simulate(spec: Any, controller: Controller, *, dt: float = 0.005, rtol: float = 1e-9, atol: float = 1e-12,
             noise: Noise | None = None, progress: Callable[[int, float, int], None] | None = None,
             max_triggers: int = 1_000_000) -> Any:
    """Assess ``spec``, run its task under ``controller`` with the spec's noise (or ``noise``)
    and return the :class:`~stlverify.trace.Trace` on a grid of step at most ``dt``."""
    import time

    from .assess import assess
    from .noise import noise_from_spec
    from .trace import trace

    a = assess(spec)
    horizon = a.phases[-1].end

    def noise_for(law: PhaseLaw) -> Noise:
        if noise is not None:
            return noise
        return noise_from_spec(spec.noise, spec.space.dim, horizon=horizon, gradient=law.rho.gradient)

    started = time.perf_counter()
    run = run_task(a, controller=controller, noise=noise_for, rtol=rtol, atol=atol, progress=progress,
                   max_triggers=max_triggers)
    seconds = time.perf_counter() - started
    return trace(run, a, dt=dt, seconds=seconds)
