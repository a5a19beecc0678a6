"""The closed loop: runs of one phase and of a whole task, with every trigger located in time.

:func:`run_phase` asks the controller's :class:`~stlverify.sim.rules.TriggerRule` for a
:class:`~stlverify.sim.rules.Hold` at each update and integrates it until its condition fires,
its horizon is reached, the phase ends or the state leaves the funnel; it never branches on
which rule it runs.  A run ends with a typed :class:`RunStatus` next to its message, as
``solve_ivp`` has ``status`` and ``message``.

Under a held input the plant ``x' = f(x) + g(x) u_hat + w`` is integrated in closed form
where the plant has one (:meth:`~stlverify.control.plants.Plant.held_flow`) and the noise is
constant between its jumps, and otherwise by ``solve_ivp`` (RK45, dense output); the
continuous law is integrated by LSODA in the coordinates ``(x, eps)``, so that the distance
to the nearer funnel edge is resolved relative to itself (:func:`_continuous_segment`).  ``flow="ode"`` sends every hold through
``solve_ivp`` (the reference the closed forms are measured against).  Noise jumps cut the hold into spans, so no step
straddles one.  The hold's end is located on the trajectory by one scan: a condition with a
certified look-ahead (``safe``) is marched with steps it proves safe and refined to
``1e-10`` of the hold, so no crossing between samples can be missed; an uncertified one
(``direct``, ``fixed``) and the funnel's edges are sampled and the sign change refined by
``brentq``.  A periodic hold is looked at only at its samples.
"""

from __future__ import annotations

import functools
import math
import time
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..core.errors import ParameterError, RefusalReason, StlVerifyError
from ..core.validation import check_choice, number_problem
from ..certificate.enclosure import compiled_law
from ..certificate.threshold import BoxSearch, Certificate, THRESHOLD_MARGIN, from_compiled
from ..control.assessment import assess
from ..control.law import PhaseLaw, phase_law
from ..control.funnel import EPS_RESOLVABLE, Funnel
from ..control.plants import Omnidirectional, SingleIntegrator, Stack
from .noise import Noise, ZeroNoise, noise_from_spec
from .outcomes import REFINE_REL, LOCATE_ULPS, HoldEnd, RunStatus
from . import rules as _rules
from .rules import CONTROLLERS, Hold, Refused, TriggerRule, controller_named
from .diagnosis import cap_diagnosis, edge_gap, exit_diagnosis
from .traces import trace
from . import _march

__all__ = ["Segment", "PhaseRun", "TaskRun", "run_phase", "run_task", "CONTROLLERS", "controller_named", "simulate",
           "FLOWS"]

Array = NDArray[np.float64]


@dataclass(frozen=True, slots=True, eq=False)
class Segment:
    """One hold ``[t0, t1]`` (or the whole phase for the continuous law) and why it ended."""

    t0: float
    t1: float
    x0: Array
    u_hat: Array | None  # None for the continuous law
    delta_x: Array | None
    delta_t: float | None
    tau: float | None
    cause: HoldEnd
    trajectory: _march._Trajectory = field(repr=False)
    #: the certificate's claim on ``|u_k - u_hat_k|``, for the trace's ``certificate`` check
    claim: Any = field(repr=False, default=None)
    certificate: Any = field(repr=False, default=None)
    resolution: float = 0.0  # how much earlier than tau rounding alone can end the hold
    #: the state at ``t1`` where the scan computed it (the trajectory's floats there), else None
    x1: Array | None = field(repr=False, default=None)

    def states(self, ts: ArrayLike) -> Array:
        """The state at each time of ``ts`` (N,) in the segment, shape (N, n); NaN where
        a failed integration left it unknown."""
        return self.trajectory(np.asarray(ts, dtype=float))

    def state(self, t: float) -> Array:
        if not self.t0 - 1e-12 <= t <= self.t1 + 1e-12:
            raise ValueError(f"t = {t} is outside the segment [{self.t0}, {self.t1}]")
        return self.states(np.array([min(max(t, self.t0), self.t1)]))[0]


@dataclass(frozen=True, slots=True, eq=False)
class PhaseRun:
    """A run of one phase: its segments and how it ended."""

    law: PhaseLaw
    controller: str
    segments: tuple[Segment, ...]
    status: RunStatus
    message: str
    refusal: RefusalReason | None = None  # why, when the rule refused to certify a hold
    edge_gap: float | None = None  # at the trigger budget: :func:`edge_gap` where it ran out

    @property
    def ok(self) -> bool:
        return self.status is RunStatus.COMPLETED

    @property
    def triggers(self) -> Array:
        """Trigger times ``t_i`` (the first is the phase start)."""
        return np.array([s.t0 for s in self.segments if s.u_hat is not None])

    def state(self, t: float) -> Array:
        for s in self.segments:
            if s.t0 - 1e-12 <= t <= s.t1 + 1e-12:
                return s.state(t)
        raise ValueError(f"t = {t} is outside the run")


def _hold_trajectory(law: PhaseLaw, hold: Hold, noise: Noise, stop: float, rtol: float, atol: float,
                     flow: str) -> _march._Trajectory:
    plant, u_hat = law.plant, hold.u_hat
    if flow == "closed" and noise.constant_between_jumps:
        held = _march._Held.build(plant, u_hat, noise, hold.t0, hold.x0, stop, law.compiled)
        if held is not None:
            return held

    def rhs(t: float, x: Array) -> Array:
        return plant.f(x) + plant.g(x) @ u_hat + noise(t, x)

    return _march._Ode(rhs, noise, hold.t0, hold.x0, stop, "RK45", rtol, atol)


def _continuous_segment(law: PhaseLaw, hold: Hold, noise: Noise, t_end: float, rtol: float, atol: float,
                        eps_stop: float = EPS_RESOLVABLE) -> tuple[Segment, Callable[[float, Array], Array]]:
    """The continuous law integrated in the coordinates ``(x, eps)``, ``eps = ln((1 + xi) / -xi)``.

    ``eps`` is the log of the ratio of the state's distances to the two funnel edges, so the
    integrator controls its error relative to the nearer distance: at eps = -19 the state
    is 5e-9 gamma above the lower edge, which an error of ``rtol |x|`` in x cannot resolve
    (the omnidirectional exit of docs/concepts.md) but an error of ``rtol |eps|`` in eps does, to
    eight digits.  The law is fed the integrated eps (the exact law's, not one recomputed
    from the integrated x), ``d eps/dt = eps'(xi) (d rho/dt - xi gamma') / gamma`` with
    ``eps'(xi) = 2 + 2 cosh(eps)`` and ``-xi = 1 / (1 + e^eps)``.

    The exact law never leaves (Theorem 1: eps grows without bound); the run ends as a
    funnel exit when ``|eps|`` reaches :data:`~stlverify.control.funnel.EPS_RESOLVABLE` (29.9, xi
    within 1e-13 of an edge), the most a law that computes xi from rho in double precision
    can give: past it such a law's eps stops growing and its state leaves.  So a reported
    exit is the law's at double precision, never the integrator's.  (Integrated further, as a
    test does, a gain too weak for the funnel holds it at eps = -45; the paper's robots with
    gain 1 need eps beyond -34, where LSODA itself stops converging.)  Returns the segment and
    the x-only right-hand side (for the exit's diagnosis)."""
    from scipy.special import expit  # scipy: loaded by the runs that integrate the continuous law

    n = hold.x0.size
    f = law.funnel

    def rhs_eps(t: float, y: Array) -> Array:
        # eps is clipped a little past the terminal event's |eps|: a trial stage of the stiff
        # solver may try a wild value (1e143 was seen), and the event sees accepted steps only
        x, eps = y[:n], min(max(float(y[n]), -eps_stop - 10.0), eps_stop + 10.0)
        tau = t - law.start
        rho_grad = law.rho.gradient(x)
        xdot = law.plant.f(x) + law.plant.g(x) @ law.u_at_eps(x, eps, rho_grad) + noise(t, x)
        minus_xi = float(expit(-eps))
        rho_dot = float(rho_grad @ xdot)
        deps = (2.0 + 2.0 * math.cosh(eps)) * (rho_dot + minus_xi * float(f.dgamma(tau))) / float(f.gamma(tau))
        return np.append(xdot, deps)

    def unresolvable(t: float, y: Array) -> float:
        return eps_stop - abs(float(y[n]))
    unresolvable.terminal = True  # type: ignore[attr-defined]
    unresolvable.direction = -1  # type: ignore[attr-defined]

    def rhs(t: float, z: Array) -> Array:  # x alone, eps from x: for the diagnosis at an exit
        xi = min(max(law.xi(z, t), -1.0 + 1e-15), -1e-15)
        return law.plant.f(z) + law.plant.g(z) @ law._u(z, xi) + noise(t, z)

    y0 = np.append(hold.x0, float(Funnel.eps(law.xi(hold.x0, hold.t0))))
    traj = _march._Ode(rhs_eps, noise, hold.t0, y0, t_end, "LSODA", rtol, atol, [unresolvable], n_state=n)
    traj.extend(t_end)
    if traj.failed is not None:
        cause = HoldEnd.FAILURE
    elif traj.hit:
        cause = HoldEnd.FUNNEL
    else:
        cause = HoldEnd.END
    return Segment(hold.t0, traj.t_max, hold.x0, None, None, None, None, cause, traj), rhs


def _held_segment(law: PhaseLaw, hold: Hold, noise: Noise, t_end: float, rtol: float, atol: float,
                  h0: float, flow: str) -> Segment:
    stop = min(hold.horizon, t_end)
    span = t_end if hold.period is not None and not hold.look_ahead else stop
    traj = _hold_trajectory(law, hold, noise, span, rtol, atol, flow)
    if hold.period is not None:
        t1, cause = _march._locate_at_samples(law, hold, traj, t_end)
        x1 = None
    else:
        t1, cause, x1 = _march._locate(law, hold, traj, stop, h0)
    return _segment(hold, traj, t1, cause, x1, t_end)


def _segment(hold: Hold, traj: _march._Trajectory, t1: float, cause: HoldEnd, x1: Array | None,
             t_end: float) -> Segment:
    """The hold's segment, ending at ``t1`` for ``cause`` (its horizon at the phase's end
    ``t_end`` is the phase's end)."""
    if cause is HoldEnd.TIME and t1 >= t_end:
        cause = HoldEnd.END
    return Segment(hold.t0, float(t1), hold.x0, hold.u_hat, hold.delta_x, hold.delta_t, hold.tau, cause, traj,
                   hold.claim, hold.certificate, hold.resolution, x1)


#: whether the certified threshold rule's updates run as one compiled call where they can
#: (:func:`_fused_update`; the same holds and segments as the general path, which a test
#: compares by turning this off)
FUSED_UPDATES = True

#: how a hold is integrated: in closed form where the plant has one, or always by ``solve_ivp``
FLOWS = ("closed", "ode")


def _check_flow(flow: str) -> None:
    check_choice("flow", flow, FLOWS, why="closed integrates a held input in closed form where the plant has one, "
                 "ode always by solve_ivp")


def _first_step(hold: Hold, t_end: float, previous_length: float | None) -> float:
    """The scan's first grid step: small against the previous hold (or the phase, for the
    first), and never below the certified Zeno bound, before which nothing can fire."""
    span = min(hold.horizon, t_end) - hold.t0
    h = span * 2.0 ** -12 if previous_length is None else previous_length / (2 * _march._CHUNK)
    if math.isfinite(hold.expected) and hold.expected > hold.t0:
        h = (hold.expected - hold.t0) / _march._CHUNK  # the first chunk ends at the expected firing
    if hold.tau is not None and math.isfinite(hold.tau):
        h = max(h, hold.tau / _march._CHUNK)
    return max(min(h, span / _march._CHUNK), _march._tolerance(hold.t0, hold.t0))


@functools.lru_cache(maxsize=64)
def _update_arguments(law: PhaseLaw) -> tuple[Any, ...] | None:
    """What :func:`_fused_update` passes for the law, once per law: the certificate's
    arguments (:func:`stlverify.certificate._kernel._fused_arguments`), the flow's kind and
    the robots' bases, the scan's (:func:`_march._scan_arguments`); ``None`` where the law's update
    is not compiled whole: no compiled rho or kernel, or a plant other than the single
    integrator and the omnidirectional robots (alone or stacked)."""
    if not law.compiled:  # (and numba stays unloaded)
        return None
    from ..certificate import _kernel  # numba's modules: loaded on the first compiled update
    from ..control import _flows

    plant = law.plant
    if type(plant) is SingleIntegrator:
        kind, bases = _flows.INTEGRATOR, np.zeros((0, 3, 3))
    elif type(plant) is Omnidirectional:
        kind, bases = _flows.TEAM, plant.base[None]
    elif type(plant) is Stack and plant._robots() is not None:
        kind, bases = _flows.TEAM, plant._robots()
    else:
        return None
    compiled = compiled_law(law)
    certificate = _kernel._fused_arguments(law, compiled) if compiled is not None else None
    scan = _march._scan_arguments(law)
    if certificate is None or scan is None:
        return None
    _, funnel, packed, eta = scan
    return certificate, kind, np.ascontiguousarray(bases, dtype=float), funnel, packed, eta


def _fusable(law: PhaseLaw, controller: TriggerRule, noise: Noise, flow: str) -> tuple[Any, ...] | None:
    """:func:`_update_arguments` where the run's updates can be compiled whole: the certified
    threshold rule itself (not a subclass) without bisections, closed-form flows and no
    noise; else ``None``."""
    if type(controller) is not _rules.Threshold or controller.splits != 0 or flow != "closed" or type(noise) is not ZeroNoise:
        return None
    static = _update_arguments(law)
    return static if static is not None and _general_path_intact() else None


def _general_path_intact() -> bool:
    """Whether the general path's functions that faults are planted in or tests spy on are
    still the package's own: the rule's ``certify``, ``Threshold.hold`` and ``certificate``,
    the kernel's ``certify_point`` and ``_certify`` (whose stages the kernel mutants swap
    with it), the scan kernel's ``locate_held`` and the loop's ``_held_segment``, ``_march._locate``,
    ``_march._compiled_scan`` and ``_hold_trajectory``.  A replaced one must see the updates, so the
    loop then takes the general path, which calls it.  (``_march._scanned``, ``_march._march`` and
    ``_segment`` need no check: the fused update calls them too.)  Not checked: the helpers
    below these (the first step, the resolution, the plants' flows), which nothing
    replaces, and what :func:`_update_arguments` and :func:`_fused_functions` read once."""
    from ..certificate import _kernel  # numba's modules: loaded when a run may take the fused path
    from . import _scankernel

    return (_rules.certify is _GENERAL_PATH["certify"] and _rules.Threshold.hold is _GENERAL_PATH["hold"]
            and _rules.Threshold.certificate is _GENERAL_PATH["certificate"]
            and _kernel.certify_point is _kernel.CERTIFY_POINT and _kernel._certify is _kernel.CERTIFY
            and _scankernel.locate_held is _scankernel.LOCATE_HELD
            and all(_current(name) is f for name, f in _GENERAL_PATH.items() if name.startswith("_")))


def _current(name: str) -> Any:
    """What ``name`` (``"_held_segment"``, or ``"_march._locate"`` for the march's) is now."""
    module, _, attr = name.rpartition(".")
    return getattr(_march, attr) if module == "_march" else globals()[attr]


def _fused_update(law: PhaseLaw, controller: Any, static: tuple[Any, ...], x: Array, t: float, t_end: float,
                  delta_u: float, noise: Noise, previous: Hold | None, previous_length: float | None
                  ) -> tuple[Hold, Segment] | None:
    """The threshold rule's hold at ``(x, t)`` and its segment, certified, flowed and
    scanned in one compiled call (:func:`stlverify.sim._updatekernel.threshold_update`):
    the same hold and segment as ``controller.hold`` then :func:`_held_segment`, to the bit,
    or ``None`` where the certificate cannot be made there (the general path then says why).
    ``static``: :func:`_fusable`'s."""
    certificate, kind, bases, funnel, packed, eta = static
    threshold_update, FusedCertificate, CompiledFlow = _fused_functions()
    search = (_SEARCH.max_evals, _SEARCH.rel_tol, THRESHOLD_MARGIN)
    started = time.perf_counter()
    hint = previous.certificate.delta_t if previous is not None and isinstance(previous.certificate, Certificate) \
        else -1.0
    w = noise(t, x)  # zeros (the general path's noise on the hold's one span)
    if w.shape != x.shape:  # a noise of another dimension: the general path says so
        return None
    cert, v, stop, scan, resolution = threshold_update(
        x, float(t), float(t_end), float(delta_u), float(noise.bound), bool(controller.aniso), float(hint), *search,
        *certificate, kind, bases, w, previous_length if previous_length is not None else -1.0,
        _march._CHUNK, float(_march._SHRINK), LOCATE_ULPS, REFINE_REL, funnel, *packed, eta, _march.WATCH_BAND,
        _NO_LAMBDA, _NO_VECTORS,
        _rules.STATE_ULPS)
    if scan[0] < 0:
        return None
    hold = _rules._threshold_hold(from_compiled(law, x, t, FusedCertificate(*cert[1:]), noise.bound,
                                                     controller.aniso, started), x, t, resolution)
    traj = _march._Held([CompiledFlow(kind, hold.x0, v, w)], np.array([t]), t, hold.x0, stop)
    return hold, _segment(hold, traj, *_march._scanned(law, hold, traj, stop, scan), t_end)


@functools.lru_cache(maxsize=1)
def _fused_functions() -> tuple[Any, ...]:
    """What :func:`_fused_update` calls from the compiled modules, imported once: they load
    numba, which a run that never takes this path should not (an import statement costs
    1.4 us, and there are three)."""
    from ..certificate._kernel import FusedCertificate
    from ..control._flows import CompiledFlow
    from ._updatekernel import threshold_update

    return threshold_update, FusedCertificate, CompiledFlow


#: the search settings of the closed loop's certificates (certify's defaults)
_SEARCH = BoxSearch()
_NO_LAMBDA = np.zeros(0, dtype=complex)
_NO_VECTORS = np.zeros((0, 0), dtype=complex)


def run_phase(law: PhaseLaw, x0: ArrayLike, t0: float, t1: float, *, controller: TriggerRule, delta_u: float,
              noise: Noise | None = None, rtol: float = 1e-9, atol: float = 1e-12, max_triggers: int = 1_000_000,
              progress: Callable[[float, int], None] | None = None, flow: str = "closed") -> PhaseRun:
    """Run ``law`` from ``(x0, t0)`` to ``t1`` under the rule ``controller``.

    A state that leaves the funnel, a refusal, the trigger budget or a numerical failure
    ends the run with that :class:`RunStatus` and a message saying where and why; it never
    raises.

    Parameters
    ----------
    law : PhaseLaw
        The law of the phase.
    x0 : array_like, shape (n,)
        The state at ``t0``.
    t0, t1 : float
        Absolute start and end times of the run, in seconds.
    controller : TriggerRule
        The rule asked for a :class:`~stlverify.sim.rules.Hold` at each update.
    delta_u : float
        The bound on ``||u - u_hat||_inf`` the rule is asked to keep.
    noise : Noise, optional
        The noise ``w(t, x)`` added to the plant; none if ``None``.  Its bound is the
        ``noise_bound`` the rule is given.
    rtol, atol : float
        Tolerances of ``solve_ivp``, for a hold integrated numerically (RK45) and for the
        continuous law (LSODA); the diagnoses of an exit or of the trigger budget quote the
        resolution they give.
    max_triggers : int
        The trigger budget: the run ends with ``RunStatus.TRIGGER_BUDGET`` when one more
        hold than this would be needed.
    progress : callable, optional
        ``progress(t, triggers)``, called at every update with its time and the number of
        holds so far.
    flow : {"closed", "ode"}
        ``"closed"`` integrates a hold in closed form where the plant has one
        (:meth:`~stlverify.control.plants.Plant.held_flow`) and the noise is constant
        between its jumps, ``"ode"`` always by ``solve_ivp`` at ``rtol``/``atol``.
    """
    _check_flow(flow)
    x = np.asarray(x0, dtype=float).copy()
    w = noise if noise is not None else ZeroNoise(x.size)
    segments: list[Segment] = []
    t = float(t0)
    previous: Hold | None = None
    previous_length: float | None = None

    def end(status: RunStatus, message: str, refusal: RefusalReason | None = None,
            gap: float | None = None) -> PhaseRun:
        return PhaseRun(law, controller.name, tuple(segments), status, message, refusal, gap)

    fusable = _fusable(law, controller, w, flow) if FUSED_UPDATES else None
    while t < t1:
        if progress is not None:
            progress(t, len(segments))
        if len(segments) >= max_triggers:
            return end(RunStatus.TRIGGER_BUDGET, f"more than {max_triggers} triggers before t = {t:.6g}: "
                       f"{cap_diagnosis(law, x, t, w.bound, rtol, atol)}", gap=edge_gap(law, x, t, w.bound))
        fused = _fused_update(law, controller, fusable, x, t, t1, delta_u, w, previous, previous_length) \
            if fusable is not None else None
        if fused is not None:
            hold, seg = fused
        else:
            hold = controller.hold(law, x, t, t1, delta_u=delta_u, noise_bound=w.bound, previous=previous)
        if isinstance(hold, Refused):
            if hold.reason is RefusalReason.OUTSIDE_FUNNEL:
                return end(RunStatus.LEFT_FUNNEL, hold.message)
            return end(RunStatus.REFUSED, hold.message, hold.reason)
        if hold.u_hat is None:
            seg, rhs = _continuous_segment(law, hold, w, t1, rtol, atol)
        else:
            if fused is None:
                seg = _held_segment(law, hold, w, t1, rtol, atol, _first_step(hold, t1, previous_length), flow)
            u_hat = hold.u_hat

            def rhs(s: float, z: Array, u_hat: Array = u_hat) -> Array:
                return law.plant.f(z) + law.plant.g(z) @ u_hat + w(s, z)
        segments.append(seg)
        if seg.cause is HoldEnd.FAILURE:
            return end(RunStatus.NUMERICAL_FAILURE, seg.trajectory.failed or f"the integration failed at t = {seg.t1:.6g}")
        if seg.cause is HoldEnd.FUNNEL:
            xe = seg.state(seg.t1)
            xdot = rhs(seg.t1, xe) if np.isfinite(law.xi(xe, seg.t1)) else xe * 0
            held = delta_u if hold.u_hat is not None else 0.0
            return end(RunStatus.LEFT_FUNNEL, exit_diagnosis(law, xe, seg.t1, xdot, w.bound, rtol, atol, held,
                                                             resolved=hold.u_hat is None))
        if seg.cause is HoldEnd.END:
            break
        previous_length = seg.t1 - seg.t0
        x, t = (seg.x1 if seg.x1 is not None else seg.state(seg.t1)).copy(), seg.t1
        previous = hold
    return end(RunStatus.COMPLETED, "reached the end of the phase")


@dataclass(frozen=True, slots=True, eq=False)
class TaskRun:
    """The hybrid strategy over all phases of a task (paper section IV)."""

    phases: tuple[PhaseRun, ...]
    status: RunStatus
    message: str

    @property
    def ok(self) -> bool:
        return self.status is RunStatus.COMPLETED

    @property
    def refusal(self) -> RefusalReason | None:
        return self.phases[-1].refusal if self.phases else None

    @property
    def edge_gap(self) -> float | None:
        return self.phases[-1].edge_gap if self.phases else None

    @property
    def triggers(self) -> Array:
        return np.concatenate([p.triggers for p in self.phases]) if self.phases else np.zeros(0)

    def state(self, t: float) -> Array:
        for p in reversed(self.phases):
            if p.segments and p.segments[0].t0 - 1e-12 <= t:
                return p.state(t)
        raise ValueError(f"t = {t} is before the run")


def run_task(assessment: Any, *, controller: TriggerRule,
             noise: Noise | Callable[[PhaseLaw], Noise] | None = None, rtol: float = 1e-9, atol: float = 1e-12,
             progress: Callable[[int, float, int], None] | None = None,
             max_triggers: int = 1_000_000, flow: str = "closed") -> TaskRun:
    """Run every phase of the assessed spec in turn; each funnel is designed at its switch.

    Phase k runs from its start to its end (``t_star`` for F, ``b`` for G, as
    :func:`stlverify.control.assessment.assess` reports), its funnel designed from the state reached at
    the switch (time origin shifted to the switch).

    Parameters
    ----------
    assessment : Assessment
        The assessed spec (:func:`stlverify.control.assessment.assess`): its phases, and its
        spec's initial state and ``delta_u``.
    controller : TriggerRule
        The rule every phase runs under.
    noise : Noise or callable, optional
        One noise for the whole run, or a function of the phase's law that returns the
        phase's noise (worst-case noise pushes against that phase's ``grad rho``); none if
        ``None``.
    rtol, atol : float
        :func:`run_phase`'s tolerances.
    progress : callable, optional
        ``progress(phase, t, triggers)``, called at every update with the phase's index, the
        time and the number of holds so far in that phase.
    max_triggers : int
        The trigger budget of each phase.
    flow : {"closed", "ode"}
        :func:`run_phase`'s.
    """
    _check_flow(flow)

    spec = assessment.spec
    x = spec.x0.copy()
    runs: list[PhaseRun] = []
    for rep in assessment.phases:
        try:
            law = phase_law(assessment, rep.index, x, compiled=controller.certified)
        except StlVerifyError as e:
            return TaskRun(tuple(runs), RunStatus.DESIGN_FAILED,
                           f"phase {rep.index} cannot be designed at t = {rep.start:g}: {e}")
        w = noise(law) if callable(noise) and not isinstance(noise, Noise) else noise
        tick = None if progress is None else (lambda t, k, i=rep.index: progress(i, t, k))
        run = run_phase(law, x, rep.start, rep.end, controller=controller, delta_u=spec.controller.delta_u,
                        noise=w, rtol=rtol, atol=atol, progress=tick, max_triggers=max_triggers, flow=flow)
        runs.append(run)
        if not run.ok:
            return TaskRun(tuple(runs), run.status, f"phase {rep.index}: {run.message}")
        x = run.state(rep.end)
    return TaskRun(tuple(runs), RunStatus.COMPLETED, "every phase reached its end")


def simulate(spec: Any, controller: TriggerRule, *, dt: float = 0.005, rtol: float = 1e-9, atol: float = 1e-12,
             noise: Noise | None = None, progress: Callable[[int, float, int], None] | None = None,
             max_triggers: int = 1_000_000, flow: str = "closed") -> Any:
    """Assess ``spec``, run its task under ``controller`` with the spec's noise (or ``noise``)
    and return the :class:`~stlverify.sim.traces.Trace` on a grid of step at most ``dt``.

    Parameters
    ----------
    spec : Spec
        The validated spec (:func:`stlverify.control.spec.load_spec`).
    controller : TriggerRule
        The rule to run.
    dt : float
        The largest step of the trace's grid, in seconds.
    rtol, atol : float
        :func:`run_phase`'s tolerances.
    noise : Noise, optional
        Replaces the noise of the spec's ``[noise]`` section, which is used if ``None``.
    progress : callable, optional
        ``progress(phase, t, triggers)``, as for :func:`run_task`.
    max_triggers : int
        The trigger budget of each phase.
    flow : {"closed", "ode"}
        :func:`run_phase`'s.
    """
    if number_problem(dt, positive=True) is not None:
        raise ParameterError("dt", dt, "expected a grid step > 0 in seconds")
    _check_flow(flow)

    a = assess(spec)
    horizon = a.phases[-1].end

    def noise_for(law: PhaseLaw) -> Noise:
        if noise is not None:
            return noise
        return noise_from_spec(spec.noise, spec.space.dim, horizon=horizon, gradient=law.rho.gradient)

    started = time.perf_counter()
    run = run_task(a, controller=controller, noise=noise_for, rtol=rtol, atol=atol, progress=progress,
                   max_triggers=max_triggers, flow=flow)
    seconds = time.perf_counter() - started
    return trace(run, a, dt=dt, seconds=seconds)


#: The general path's functions as this package defines them (:func:`_general_path_intact`).
_GENERAL_PATH: dict[str, Any] = {"_held_segment": _held_segment, "_march._locate": _march._locate,
                                 "_march._compiled_scan": _march._compiled_scan,
                                 "_hold_trajectory": _hold_trajectory, "certify": _rules.certify,
                                 "hold": _rules.Threshold.hold, "certificate": _rules.Threshold.certificate}
