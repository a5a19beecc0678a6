"""What a closed-loop run leaves behind: a :class:`Trace` on a dense grid, and its summary.

A :class:`~stlverify.sim.loop.TaskRun` holds the integrator's dense outputs; :func:`trace`
samples them on a grid of step at most ``dt`` that also contains both ends of every hold
interval, and records there everything the paper's guarantees are stated in: ``rho``,
``gamma``, ``xi``, the funnel margin, ``u(x, t)``, the held ``u_hat`` and
``||u - u_hat||_inf``.  A trigger instant appears twice, once as the end of the old hold
(its left limit, where the deviation is largest) and once as the start of the new one.

:func:`summary` judges a trace: exact and smooth ``rho^theta(x, 0)`` of the task formula on
the sampled trajectory, satisfaction, the funnel margin per phase, the largest deviation
against ``delta_u``, trigger counts against 100 Hz sampling, and any numerical failure.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..control.assessment import control_formula
from ..core.errors import RefusalReason
from ..control.funnel import XI_RESOLUTION, Funnel
from ..logic.semantics import Signal, robustness
from .outcomes import LOCATE_ULPS, HoldEnd, RunStatus

__all__ = ["PhaseTrace", "Trace", "trace", "summary", "Summary", "PhaseSummary", "Robustness", "EPS_SATURATION", "EVENT_TIME_RTOL", "event_slack"]

Array = NDArray[np.float64]

#: ``xi`` closer than this to an edge is reported as eps saturation (funnel.XI_RESOLUTION)
EPS_SATURATION = XI_RESOLUTION


@dataclass(frozen=True, slots=True, eq=False)
class PhaseTrace:
    """One phase on the dense grid (times absolute; the funnel's clock starts at ``start``)."""

    index: int
    start: float
    end: float
    funnel: Funnel
    t: Array
    x: Array
    rho: Array
    gamma: Array
    xi: Array
    margin: Array
    u: Array
    u_hat: Array
    deviation: Array  # ||u - u_hat||_inf at each grid point
    triggers: Array  # t_i
    delta: Array  # min_j delta_ij per trigger (NaN where uncertified)
    delta_t: Array
    tau: Array  # certified Zeno bound per trigger (NaN where none)
    causes: tuple[HoldEnd, ...]  # why each hold ended
    status: RunStatus
    message: str
    #: per grid point, ``max_k (|u_k - u_hat_k| - claim_k - slack_k)`` where the certificate
    #: of the hold claims ``|u_k(z) - u_k(z_i)| <= sum_j M_kj |z_j - z_ij|`` (mean value
    #: theorem on its box); NaN where no certificate speaks (uncertified, outside its box)
    claim_excess: Array = field(default_factory=lambda: np.zeros(0))
    resolution: Array = field(default_factory=lambda: np.zeros(0))  # per trigger: Segment.resolution
    #: the per-agent rule (``etc-path-agents``): each agent's update times and the certified
    #: Zeno bound of each of its holds; empty for a rule that updates the whole input
    agent_updates: tuple[Array, ...] = ()
    agent_tau: tuple[Array, ...] = ()
    agents: int = 1  # how many agents the plant has (Plant.agent_blocks)

    @property
    def ok(self) -> bool:
        return self.status is RunStatus.COMPLETED

    @property
    def min_margin(self) -> tuple[float, float]:
        """``(margin, time)`` of the smallest funnel margin on the grid."""
        if self.t.size == 0:
            return math.nan, math.nan
        k = int(np.nanargmin(self.margin)) if np.any(np.isfinite(self.margin)) else 0
        return float(self.margin[k]), float(self.t[k])

    @property
    def max_deviation(self) -> tuple[float, float]:
        """``(||u - u_hat||_inf, time)`` of the largest deviation on the grid."""
        if self.t.size == 0 or not np.any(np.isfinite(self.deviation)):
            return math.nan, math.nan
        k = int(np.nanargmax(self.deviation))
        return float(self.deviation[k]), float(self.t[k])

    def zeno_excess(self) -> Array:
        """Per observed inter-event time, how far it exceeds its certified ``tau_i`` (minus
        what numerics alone can take off it, :func:`event_slack`); for an uncertified hold
        (no ``tau_i``) the time itself, so only progress is asked.  The Zeno-freedom claim
        holds where every entry is positive."""
        if self.agent_updates:  # agent by agent: each agent's holds against its own tau
            return np.concatenate([np.diff(ts) - tau[:-1] + event_slack(ts, tau) if ts.size > 1 else np.zeros(0)
                                   for ts, tau in zip(self.agent_updates, self.agent_tau)])
        if self.triggers.size < 2:
            return np.zeros(0)
        gaps = np.diff(self.triggers)
        tau = self.tau[:-1]
        certified = np.isfinite(tau)
        slack = event_slack(self.triggers, np.nan_to_num(self.tau), self.resolution)
        return np.where(certified, gaps - np.nan_to_num(tau) + slack, gaps)

    def zeno_times(self) -> Array:
        """The update that begins each gap :meth:`zeno_excess` judges."""
        if self.agent_updates:
            return np.concatenate([ts[:-1] for ts in self.agent_updates])
        return self.triggers[:-1]

    def zeno_certified(self) -> Array:
        """Which entries of :meth:`zeno_excess` judge a certified ``tau_i`` (the others ask
        only for progress)."""
        if self.agent_updates:
            return np.concatenate([np.isfinite(tau[:-1]) for tau in self.agent_tau])
        return np.isfinite(self.tau[:-1]) if self.tau.size > 1 else np.zeros(0, dtype=bool)

    @property
    def messages(self) -> int:
        """Agent updates: each agent's inputs sent at an update.  The per-agent rule counts
        its agents' updates; a rule that updates the whole input sends every agent's inputs
        at each trigger."""
        if self.agent_updates:
            return int(sum(ts.size for ts in self.agent_updates))
        return int(self.triggers.size) * self.agents

    @property
    def inter_event(self) -> Array:
        """Observed times between consecutive triggers (the last hold ends at the phase end)."""
        return np.diff(self.triggers)


@dataclass(frozen=True, slots=True, eq=False)
class Trace:
    controller: str
    phases: tuple[PhaseTrace, ...]
    status: RunStatus
    message: str
    seconds: float  # wall time of the run (integration and certification)
    refusal: RefusalReason | None = None  # why, when the rule refused to certify a hold
    #: at the trigger budget: how close to a funnel edge the law held the state there
    #: (:func:`stlverify.sim.diagnosis.edge_gap`)
    edge_gap: float | None = None

    @property
    def ok(self) -> bool:
        return self.status is RunStatus.COMPLETED

    @property
    def triggers(self) -> Array:
        return np.concatenate([p.triggers for p in self.phases]) if self.phases else np.zeros(0)

    @property
    def horizon(self) -> tuple[float, float]:
        if not self.phases:
            return 0.0, 0.0
        last = self.phases[-1]
        return self.phases[0].start, float(last.t[-1]) if last.t.size else last.start

    def signal(self) -> Signal | None:
        """The sampled trajectory over all phases, strictly increasing in time; ``None`` when
        the run stopped before its first sample (a rule refused the first update)."""
        t = np.concatenate([p.t for p in self.phases]) if self.phases else np.zeros(0)
        x = np.concatenate([p.x for p in self.phases]) if self.phases else np.zeros((0, 0))
        fin = np.all(np.isfinite(x), axis=1)  # a failed integration leaves unsampled rows
        t, x = t[fin], x[fin]
        if t.size == 0:
            return None
        keep = np.append(True, np.diff(t) > 0)  # a trigger's second sample repeats its time
        return Signal(t[keep], x[keep])


#: relative tolerance on an observed inter-event time: trigger instants are the integrator's
#: crossings, whose state carries an error of about rtol |x| + atol (rtol = 1e-9), so the
#: located time can fall short of the exact one by that error over the speed; 1e-8 of tau
#: bounds it with a factor of ten.  (Found by the aniso suite: a gap 4e-15 s below a
#: certified tau of 1e-3 s, on a single integrator, counterexamples/certified-etc-aniso.)
EVENT_TIME_RTOL = 1e-8


def event_slack(triggers: Array, tau: Array, resolution: Array | None = None) -> Array:
    """How far an observed ``t_(i+1) - t_i`` may fall below ``tau_i`` from numerics alone:
    the rounding of the two times, plus the largest of the event location's relative error,
    its absolute floor (the scan ends a hold at a step of up to
    :data:`~stlverify.sim.loop.LOCATE_ULPS` ulps of ``|t| + 1`` that it cannot prove safe)
    and the hold's own resolution (``Segment.resolution``: a threshold on a coordinate is
    seen to a few of its ulp, which over the speed can be more than ``EVENT_TIME_RTOL`` of
    tau).

    The floor matters only where tau is a few ulps of t: next to a stiff funnel edge a
    two-phase random scenario had ``tau = 3.5e-15`` s at ``t = 0.894`` (32 ulps of t) and
    the scan, as it may, ended holds 16 ulps (1.8e-15 s) early
    (``counterexamples/certified-etc-two-phases/9a48f54976dcfb89.json``).

    Parameters
    ----------
    triggers : ndarray, shape (K,)
        The trigger times ``t_i``, absolute, in seconds.
    tau : ndarray, shape (K,)
        The certified Zeno bound ``tau_i`` of each trigger's hold, in seconds, 0 for an
        uncertified one (the last is not used).
    resolution : ndarray, shape (K,), optional
        Each hold's ``Segment.resolution``, in seconds (NaN counts as 0, the last is not
        used); none if ``None``.

    Returns
    -------
    ndarray, shape (K - 1,)
        The slack of each inter-event time, in seconds.
    """
    res = np.zeros(triggers.size - 1) if resolution is None else np.nan_to_num(resolution[:-1])
    scale = np.abs(triggers[1:]) + 1.0
    # the scan's step ends at most LOCATE_ULPS ulps (of its own end) past t_(i+1), i.e. within
    # a factor 1 + 2 LOCATE_ULPS eps of scale: its ulp is that of scale or of the next binade
    floor = LOCATE_ULPS * np.spacing(scale * (1.0 + 4.0 * LOCATE_ULPS * np.finfo(float).eps))
    return 4.0 * np.spacing(scale) + np.maximum(np.maximum(EVENT_TIME_RTOL * np.abs(tau[:-1]), floor), res)


def _sample_times(segments: list[Any], dt: float) -> list[Array]:
    """Each segment's sample times: ``linspace(t0, t1, max(8, ceil((t1 - t0) / dt) + 1))``
    to the bit (:func:`~stlverify.core.spacing.linspace`'s floats, for all segments in one
    pass), or ``[t0]`` for a segment of no length."""
    if not segments:
        return []
    t0 = np.array([s.t0 for s in segments])
    t1 = np.array([s.t1 for s in segments])
    with np.errstate(invalid="ignore", over="ignore"):  # (a segment of no length has 1 sample)
        num = np.where(t1 > t0, np.maximum(8, np.ceil((t1 - t0) / dt) + 1), 1).astype(np.int64)
    ends = np.cumsum(num)
    first = np.repeat(ends - num, num)
    k = np.arange(int(ends[-1]), dtype=float) - first  # 0 .. num - 1 in each segment, exact
    div = np.maximum(num - 1, 1).astype(float)
    delta = t1 - t0
    step = delta / div
    with np.errstate(invalid="ignore"):
        y = np.where(np.repeat(step == 0, num), (k / np.repeat(div, num)) * np.repeat(delta, num),
                     k * np.repeat(step, num))
    y += np.repeat(t0, num)
    y[ends - 1] = np.where(num > 1, t1, t0)
    bounds = ends.tolist()
    return [y[i:j] for i, j in zip([0] + bounds[:-1], bounds)]  # np.split's views, without its 4 us each


def _segment_states(segs: list[Any], grids: list[Array]) -> list[Array]:
    """Each segment's states at its sample times: the holds under a compiled integrator or
    team flow of one span all in one compiled call
    (:func:`~stlverify.control._flows.held_states_of_segments`, the same floats as each
    segment's ``states``), any other segment by its own ``states``."""
    out: list[Any] = [None] * len(segs)
    batch, flows = [], []
    eigen = None  # _flows.EIGEN, imported at the first compiled flow: an uncompiled run loads no numba
    for i, (seg, ts) in enumerate(zip(segs, grids)):
        flow = seg.trajectory.compiled_flow() if seg.t1 > seg.t0 else None
        if flow is not None and eigen is None:
            from ..control._flows import EIGEN as eigen
        if flow is not None and flow[0][0] != eigen:
            batch.append(i)
            flows.append(flow)
        else:
            out[i] = seg.states(ts) if seg.t1 > seg.t0 else seg.x0[None, :].copy()
    if batch:
        from ..control._flows import held_states_of_segments

        counts = np.array([grids[i].size for i in batch])
        xs = held_states_of_segments(np.concatenate([grids[i] for i in batch]), counts,
                                     np.array([cut for _, cut in flows]), np.array([d[0] for d, _ in flows]),
                                     *(np.concatenate([d[k] for d, _ in flows]).reshape(len(flows), -1) for k in (1, 2, 3)))
        ends = np.cumsum(counts).tolist()
        for i, a, b in zip(batch, [0] + ends[:-1], ends):
            out[i] = xs[a:b]
    return out


def _integrated_eps(seg: Any, ts: Array) -> Array:
    """The continuous law's eps at ``ts``, which its run integrated beside x (NaN if not)."""
    aux = seg.trajectory.aux(ts) if seg.t1 > seg.t0 else np.zeros((ts.size, 0))
    return aux[:, 0] if aux.shape[1] == 1 else np.full(ts.size, np.nan)


def _phase_trace(index: int, run: Any, start: float, end: float, dt: float) -> PhaseTrace:
    law = run.law
    n, m = law.plant.n, law.plant.m
    segs = [s for s in run.segments if s.t1 > s.t0 or s.cause is HoldEnd.FAILURE]
    grids = _sample_times(segs, dt)
    ts_l, held = grids, segs
    xs_l = _segment_states(segs, grids)
    eps_l = [None if seg.u_hat is not None else _integrated_eps(seg, ts) for seg, ts in zip(segs, grids)]
    causes = [seg.cause for seg in segs]
    holds = [seg for seg in segs if seg.u_hat is not None]
    trig = [seg.t0 for seg in holds]
    delta = [min(seg.delta_x.tolist()) if seg.delta_x is not None else math.nan for seg in holds]
    delta_t = [seg.delta_t if seg.delta_t is not None else math.nan for seg in holds]
    tau = [seg.tau if seg.tau is not None else math.nan for seg in holds]
    res = [seg.resolution for seg in holds]
    if ts_l:
        t, x = np.concatenate(ts_l), np.concatenate(xs_l)
        counts = np.array([a.size for a in ts_l])
        u_hat = np.repeat(np.array([np.full(m, np.nan) if s.u_hat is None else s.u_hat for s in held]), counts, axis=0)
        eps = np.full(t.size, np.nan)
        for e, i, j in zip(eps_l, (np.cumsum(counts) - counts).tolist(), np.cumsum(counts).tolist()):
            if e is not None:
                eps[i:j] = e
        bound = _claim_bounds(held, t, x, counts, m)
    else:
        t, x, u_hat = np.zeros(0), np.zeros((0, n)), np.zeros((0, m))
        bound = np.zeros((0, m))
    f = law.funnel
    rho = law.rho.value(x) if t.size else np.zeros(0)
    tau_f = t - law.start
    gamma = f.gamma(tau_f)
    xi = f.xi(rho, tau_f)
    margin = f.margin(rho, tau_f)
    grad = law.rho.gradient(x) if t.size else np.zeros((0, law.plant.n))  # once, for u and the claims
    u = law.u_many(x, t, grad) if t.size else np.zeros((0, m))
    near = np.minimum(1.0 + xi, -xi)  # the normalised distance to the nearer edge
    if not ts_l:
        eps = np.zeros(0)
    known = np.isfinite(eps)
    if np.any(known):
        # the continuous law, integrated in eps coordinates (simulate._continuous_segment):
        # where the funnel is is eps's to say, which resolves the distance to the nearer edge
        # where xi recomputed from x would carry the integrator's error in x
        from scipy.special import expit

        e = eps[known]
        xi[known] = -expit(-e)
        near[known] = np.minimum(expit(e), expit(-e))
        margin[known] = gamma[known] * near[known]
        u[known] = law.u_many_at_eps(x[known], e, grad[known])
    if np.all(np.isnan(u_hat)):  # the continuous law: u_hat is u itself
        u_hat = u.copy()
    with np.errstate(invalid="ignore"):
        deviation = np.max(np.abs(u - u_hat), axis=1) if t.size else np.zeros(0)
    if np.any(np.isfinite(bound)):  # some hold was certified: judge its claim
        kv = law.abs_input_map_times(x, np.abs(grad))
        claim_excess = _claim_excess(u, u_hat, bound, kv, xi, rho, f.rho_max, gamma)
    else:
        claim_excess = np.full(t.size, np.nan)
    status, message = run.status, run.message
    if run.ok and t.size:
        if not np.all(np.isfinite(x)):
            k = int(np.argmin(np.all(np.isfinite(x), axis=1)))
            status, message = RunStatus.NUMERICAL_FAILURE, f"numerical failure: the state is not finite at t = {t[k]:.6g}"
        elif np.any(margin <= 0):
            k = int(np.argmin(margin))
            status, message = RunStatus.LEFT_FUNNEL, (f"left the funnel between samples at t = {t[k]:.6g} "
                                                      f"(margin {margin[k]:.3g}, rho {rho[k]:.6g}, xi {xi[k]:.6g})")
        elif np.any(near < EPS_SATURATION):
            k = int(np.argmin(near))
            at = (f"eps = {eps[k]:.4g}, xi within {near[k]:.3g}" if known[k] else f"xi = {xi[k]!r}, within {near[k]:.3g}")
            status, message = RunStatus.NUMERICAL_FAILURE, (
                f"numerical failure: eps saturated in floating point at t = {t[k]:.6g} "
                f"({at} of the funnel's edge, below the {EPS_SATURATION:g} a double resolves when xi is "
                "computed from rho)")
    agent_t, agent_tau = _agent_updates(holds, len(law.plant.agent_blocks()))
    return PhaseTrace(index, start, end, f, t, x, rho, gamma, xi, margin, u, u_hat, deviation,
                      np.array(trig), np.array(delta), np.array(delta_t), np.array(tau), tuple(causes), status,
                      message, claim_excess, np.array(res), agent_t, agent_tau, len(law.plant.agent_blocks()))


def _agent_updates(holds: list[Any], agents: int) -> tuple[tuple[Array, ...], tuple[Array, ...]]:
    """Each agent's update times and Zeno bounds under the per-agent rule (its segments carry
    :class:`~stlverify.sim.rules.AgentHolds`); empty for any other rule."""
    from .rules import AgentHolds

    if not holds or not all(isinstance(s.certificate, AgentHolds) for s in holds):
        return (), ()
    times: list[list[float]] = [[] for _ in range(agents)]
    taus: list[list[float]] = [[] for _ in range(agents)]
    for s in holds:
        for k in s.certificate.updated:
            times[k].append(s.t0)
            taus[k].append(s.certificate.certs[k].tau)
    return tuple(np.array(v) for v in times), tuple(np.array(v) for v in taus)


def _claim_bound(seg: Any, ts: Array, xs: Array, m: int) -> Array:
    """The hold's certified bound on ``|u_k - u_hat_k|`` (N, m) at the samples where its
    claim speaks (NaN elsewhere, and everywhere for an uncertified hold)."""
    if seg.claim is None or seg.u_hat is None:
        return np.full((ts.size, m), np.nan)
    fin = np.isfinite(xs).all(axis=1)
    if fin.all():
        return seg.claim.bound(ts, xs)
    out = np.full((ts.size, m), np.nan)
    if fin.any():
        out[fin] = seg.claim.bound(ts[fin], xs[fin])
    return out


def _claim_bounds(segments: list[Any], t: Array, x: Array, counts: Array, m: int) -> Array:
    """:func:`_claim_bound` of every segment, at their samples concatenated ``(t, x)``
    (``counts[i]`` rows each): the threshold rule's claims (:class:`~stlverify.sim.rules.BoxClaim`)
    in one batch (:meth:`BoxClaim.bound_many`, the same floats as each claim's own), any other
    claim segment by segment."""
    from .rules import BoxClaim

    out = np.full((t.size, m), np.nan)
    ends = np.cumsum(counts)
    boxes = [i for i, s in enumerate(segments) if isinstance(s.claim, BoxClaim) and s.u_hat is not None]
    for i, s in enumerate(segments):
        if s.claim is not None and s.u_hat is not None and not isinstance(s.claim, BoxClaim):
            a, b = int(ends[i] - counts[i]), int(ends[i])
            out[a:b] = _claim_bound(s, t[a:b], x[a:b], m)
    if boxes:
        is_box = np.zeros(len(segments), dtype=bool)
        is_box[boxes] = True
        rows = np.flatnonzero(np.repeat(is_box, counts))
        which = np.repeat(np.arange(len(boxes)), counts[boxes])
        out[rows] = BoxClaim.bound_many([segments[i].claim for i in boxes], which, t[rows], x[rows])
    return out


#: Rounding room of the certificate check, in ulp: ``u`` at a grid point and ``u_hat`` come
#: from two evaluations of the law (vectorised and scalar), so at ``z = z_i`` they may differ
#: by rounding while the claim's right side is exactly 0.  Two sources, to first order, for
#: each evaluation, both scaled by ``(|K| |g|^T |grad rho|)_k``, the size of the terms whose
#: sum is ``u_k / eps`` (a component that cancels to nearly 0 keeps their rounding; found by
#: the aniso suite: 1.4e-18 over a bound of 0 on a linear plant's near-zero input):
#: the products and sums (16 ulp of ``|eps|`` times that size), and the rounding of
#: ``xi = (rho - rho_max) / gamma`` (8 ulp of max(|rho|, |rho_max|, 1) over gamma), which
#: ``eps`` amplifies by ``eps'(xi)``.
CLAIM_ULPS_U, CLAIM_ULPS_RHO = 16.0, 8.0


def _claim_excess(u: Array, u_hat: Array, bound: Array, kv: Array, xi: Array, rho: Array, rho_max: float,
                  gamma: Array) -> Array:
    with np.errstate(invalid="ignore", divide="ignore"):
        d_xi = CLAIM_ULPS_RHO * np.spacing(np.maximum(np.maximum(np.abs(rho), abs(rho_max)), 1.0)) / gamma
        via_xi = kv * (Funnel.deps(np.clip(xi, -1.0, 0.0)) * d_xi)[:, None]
        size = np.maximum(np.maximum(np.abs(u), np.abs(u_hat)), np.abs(Funnel.eps(np.clip(xi, -1.0, 0.0)))[:, None] * kv)
        slack = 2.0 * (CLAIM_ULPS_U * np.spacing(size) + via_xi)
        ex = np.abs(u - u_hat) - bound - slack
        judged = ~np.isnan(bound)
        return np.where(np.any(judged, axis=1), np.max(np.where(judged, ex, -np.inf), axis=1), np.nan)


def trace(task_run: Any, assessment: Any, *, dt: float = 0.005, seconds: float = math.nan) -> Trace:
    """Sample a :class:`~stlverify.sim.loop.TaskRun` on a dense grid (step at most ``dt``).

    Parameters
    ----------
    task_run : TaskRun
        The run to sample.
    assessment : Assessment
        The assessment the run was made from: each phase's index, start and end.
    dt : float
        The largest step of the grid, in seconds; every hold is sampled at 8 points or more,
        both ends included.
    seconds : float
        The wall time of the run, recorded in the trace (NaN if not measured).
    """
    phases = []
    for rep, run in zip(assessment.phases, task_run.phases):
        phases.append(_phase_trace(rep.index, run, rep.start, rep.end, dt))
    status, message = task_run.status, task_run.message
    if task_run.ok and not all(p.ok for p in phases):
        bad = next(p for p in phases if not p.ok)
        status, message = bad.status, f"phase {bad.index}: {bad.message}"
    controller = task_run.phases[0].controller if task_run.phases else "?"
    refusal = task_run.refusal if status is RunStatus.REFUSED else None
    gap = task_run.edge_gap if status is RunStatus.TRIGGER_BUDGET else None
    return Trace(controller, tuple(phases), status, message, seconds, refusal, gap)


@dataclass(frozen=True, slots=True)
class PhaseSummary:
    """One phase of a :class:`Summary`."""

    index: int
    start: float
    end: float
    ok: bool
    status: RunStatus
    message: str
    funnel: Funnel
    funnel_margin: float  # min over the phase's grid
    funnel_margin_time: float | None
    max_deviation: float  # max ||u - u_hat||_inf (NaN for the continuous law)
    max_deviation_time: float | None
    triggers: int
    min_inter_event: float | None  # observed (the last hold ends at the phase end)
    min_tau: float | None  # the smallest certified Zeno bound
    inter_event_at_least_tau: bool | None  # None where nothing was certified
    rho_end: float | None
    messages: int = 0  # agent updates (PhaseTrace.messages; 0 for the continuous law)
    agents: int = 1

    def to_json(self) -> dict[str, Any]:
        return {"index": self.index, "start": self.start, "end": self.end, "ok": self.ok, "status": self.status.value,
                "message": self.message, "funnel": {k: v for k, v in self.funnel.to_json().items() if k != "t_star"},
                "funnel_margin": self.funnel_margin,
                "funnel_margin_time": self.funnel_margin_time, "max_deviation": self.max_deviation,
                "max_deviation_time": self.max_deviation_time, "triggers": self.triggers,
                "min_inter_event": self.min_inter_event, "min_tau": self.min_tau,
                "inter_event_at_least_tau": self.inter_event_at_least_tau, "rho_end": self.rho_end,
                "messages": self.messages, "agents": self.agents}


@dataclass(frozen=True, slots=True)
class Robustness:
    """``rho^theta(x, 0)``: exact, and smooth (of the formula the controller climbs)."""

    exact: float
    smooth: float


@dataclass(frozen=True, slots=True)
class Summary:
    """The verdict on a trace as values (``simulate --json`` writes :meth:`to_json`)."""

    controller: str
    ok: bool
    status: RunStatus
    message: str
    satisfied: bool  # a run that did not reach its horizon is not judged satisfied on the part it has
    robustness: Robustness
    robustness_within_funnel_bounds: bool
    r_min: float
    rho_max_min: float
    horizon: tuple[float, float]
    triggers: int  # 0 for the continuous law
    samples_100hz: int
    reduction_percent: float | None
    funnel_margin: float
    max_deviation: float
    delta_u: float
    deviation_within_delta_u: bool
    seconds: float
    phases: tuple[PhaseSummary, ...]

    def to_json(self) -> dict[str, Any]:
        return {"controller": self.controller, "ok": self.ok, "status": self.status.value, "message": self.message,
                "satisfied": self.satisfied,
                "robustness": {"exact": self.robustness.exact, "smooth": self.robustness.smooth},
                "robustness_within_funnel_bounds": self.robustness_within_funnel_bounds, "r_min": self.r_min,
                "rho_max_min": self.rho_max_min, "horizon": list(self.horizon), "triggers": self.triggers,
                "samples_100hz": self.samples_100hz, "reduction_percent": self.reduction_percent,
                "funnel_margin": self.funnel_margin, "max_deviation": self.max_deviation, "delta_u": self.delta_u,
                "deviation_within_delta_u": self.deviation_within_delta_u, "seconds": self.seconds,
                "phases": [p.to_json() for p in self.phases]}


def _phase_summary(p: PhaseTrace) -> PhaseSummary:
    mm, mt = p.min_margin
    md, mdt = p.max_deviation
    gaps = p.inter_event  # observed inter-event times (the last hold ends at the phase end)
    taus = np.concatenate([p.tau, *p.agent_tau])
    taus = taus[np.isfinite(taus)]
    certified = p.zeno_certified()
    zeno_ok = bool(np.all(p.zeno_excess()[certified] > 0)) if np.any(certified) else None
    return PhaseSummary(p.index, p.start, p.end, p.ok, p.status, p.message, p.funnel, mm, mt, md, mdt,
                        int(p.triggers.size), float(gaps.min()) if gaps.size else None,
                        float(taus.min()) if taus.size else None, zeno_ok,
                        float(p.rho[-1]) if p.rho.size else None, p.messages, p.agents)


def summary(tr: Trace, spec: Any, *, sample_rate: float = 100.0) -> Summary:
    """The verdict on a trace, as a :class:`Summary`.

    Parameters
    ----------
    tr : Trace
    spec : Spec
        The spec the trace was run from (its formula, eta and delta_u).
    sample_rate : float
        The periodic sampling the update count is compared against, in Hz.
    """
    sig = tr.signal()
    if sig is None:  # nothing was run: nothing is satisfied
        exact = smooth = -math.inf
    else:
        exact = float(robustness(spec.formula, sig)[0])
        # the smooth robustness of the formula the controller climbs (bands split if so
        # configured): it is what the funnels bound by r_k and rho_max,k
        smooth = float(robustness(control_formula(spec.formula, spec.controller.predicates), sig, eta=spec.eta)[0])
    t0, t1 = tr.horizon
    samples = int(round((t1 - t0) * sample_rate))
    triggers = int(tr.triggers.size)
    event_triggered = tr.controller != "continuous"
    phases = tuple(_phase_summary(p) for p in tr.phases)
    margins = [ph.funnel_margin for ph in phases]
    devs = [ph.max_deviation for ph in phases if ph.max_deviation == ph.max_deviation]
    delta_u = spec.controller.delta_u
    r_min = min(p.funnel.r for p in tr.phases) if tr.phases else math.nan
    rho_max_min = min(p.funnel.rho_max for p in tr.phases) if tr.phases else math.nan
    return Summary(
        controller=tr.controller, ok=tr.ok, status=tr.status, message=tr.message,
        satisfied=bool(exact > 0 and tr.ok), robustness=Robustness(exact, smooth),
        robustness_within_funnel_bounds=bool(r_min <= smooth <= rho_max_min) if tr.phases else False,
        r_min=r_min, rho_max_min=rho_max_min, horizon=(t0, t1), triggers=triggers if event_triggered else 0,
        samples_100hz=samples,
        reduction_percent=(100.0 * (1.0 - triggers / samples) if samples and event_triggered else None),
        funnel_margin=min(margins) if margins else math.nan, max_deviation=max(devs) if devs else math.nan,
        delta_u=delta_u, deviation_within_delta_u=bool(max(devs) <= delta_u) if devs else False,
        seconds=tr.seconds, phases=phases)
