"""Trigger rules: what a controller certifies at an update, and when its hold ends.

Every controller is a :class:`TriggerRule`.  At an update ``(x_i, t_i)`` it returns a
:class:`Hold` (the held input, the condition that ends the hold, the claim the trace checks,
the Zeno bound) or a :class:`Refused` with a typed reason; the closed loop
(:mod:`stlverify.sim.loop`) integrates the hold and locates the condition, and never asks
which rule it runs.

========================  =======================================================================
rule                      the hold ends when
========================  =======================================================================
``continuous``            never: the law is applied continuously
``direct``                ``||u(x, t) - u_hat||_inf`` reaches ``delta_u`` (the ideal rule; sound
                          by construction and the reference of every table, but it evaluates the
                          law continuously)
``etc``                   ``|x_j - x_ij| > delta_i`` or ``t - t_i > delta_i`` (the paper's rule,
                          ``delta_i = delta_u / L_z`` certified)
``etc-aniso``             the same with one certified threshold per component
``etc-linear``            the first-order bound ``|J_i (z - z_i)| + W |z - z_i|`` reaches
                          ``delta_u`` or ``z`` leaves its box (one box, anchored at ``z_i``)
``etc-path``              the same with pieces anchored along the predicted motion
``etc-path-agents``       ``etc-path`` agent by agent: each agent's inputs are held on its own
                          certificate and updated alone when it fires
``fixed``                 the paper's rule with a user-given, uncertified threshold
``<rule>-periodic``       the certified rule checked every ``h``: it triggers at a sample when the
                          rule could fire before the next one (from the certified speed bound),
                          so no guarantee depends on the state between samples
``sampled``               certified anisotropic thresholds checked every 10 ms for a crossing that
                          has already happened (the paper's experiment: known unsafe)
========================  =======================================================================
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from ..certificate.threshold import BoxSearch, Certificate, certify
from ..core.errors import CertificationError, RefusalReason, OutsideFunnelError, StlVerifyError
from ..control.law import PhaseLaw
from ..certificate.path import certify_agents, certify_path
from ..certificate.pieces import BOUND_MARGIN, PathCertificate, Piece
from ..certificate.enclosure import velocity_bound
from ..core.intervals import Interval
from .outcomes import REFINE_REL, LOCATE_ULPS

__all__ = ["TriggerRule", "Hold", "Refused", "Condition", "Claim", "BoxClaim", "Continuous", "Direct", "Threshold",
           "FixedThreshold", "FirstOrder", "PerAgent", "AgentHolds", "Periodic", "Sampled", "CONTROLLERS",
           "DEFAULT_CONTROLLER", "controller_named", "PERIOD"]

Array = NDArray[np.float64]

#: the default check period of the periodic rules: the paper's 100 Hz
PERIOD = 0.01


class Condition(Protocol):
    """What ends a hold.  ``margin(ts, xs)`` (N,) is positive while the hold may go on;
    ``safe(ts, xs, h)`` (N,), where given, is certified: from each measured ``(t, x)`` the
    condition cannot fire within ``h`` for any admissible motion (``None``: the condition
    is located by sampling its margin)."""

    def margin(self, ts: Array, xs: Array) -> Array: ...  # pragma: no cover - protocol

    safe: Any


class Claim(Protocol):
    """What a certificate promises about ``|u_k(z) - u_hat_k|``: ``bound(ts, xs)`` (N, m),
    NaN where it promises nothing (outside its region)."""

    def bound(self, ts: Array, xs: Array) -> Array: ...  # pragma: no cover - protocol


@dataclass(frozen=True, slots=True, eq=False)
class Hold:
    """What a rule certifies at an update ``(x0, t0)``.

    ``u_hat`` is ``None`` for the continuous law.  The hold lasts until ``condition`` fires
    or ``horizon`` (absolute time) is reached.  With a ``period`` the condition is looked at
    only at ``t0 + k period``: with ``look_ahead`` the hold ends at the first sample where
    the condition could fire before the next one (sound), without it at the first sample
    where it has fired (the paper's experiment).  ``delta_x``, ``delta_t`` and ``tau`` are
    reported per trigger; ``claim`` is what the trace's certificate check judges.
    """

    t0: float
    x0: Array
    u_hat: Array | None
    horizon: float
    condition: Any = None
    tau: float | None = None
    delta_x: Array | None = None
    delta_t: float | None = None
    claim: Claim | None = None
    certificate: Any = None
    period: float | None = None
    look_ahead: bool = True
    #: where the condition is expected to fire (a hint for locating it, or NaN)
    expected: float = math.nan
    #: how much earlier than ``tau`` floating point alone can make the hold end: the state is
    #: resolved to a few ulp, so a threshold crossing is located only to that over the speed
    resolution: float = 0.0


@dataclass(frozen=True, slots=True)
class Refused:
    """A rule's refusal to certify a hold at ``t``: the typed reason and the message."""

    reason: RefusalReason
    message: str


class TriggerRule:
    """Base class of the rules; :meth:`hold` is the only thing the closed loop calls."""

    name: str = "rule"
    #: whether each hold carries a certificate (and the trace a claim to check)
    certified: bool = False

    def hold(self, law: PhaseLaw, x: Array, t: float, t_end: float, *, delta_u: float, noise_bound: float,
             previous: Hold | None) -> Hold | Refused:
        raise NotImplementedError  # pragma: no cover - abstract

    def periodic(self, period: float = PERIOD) -> "Periodic":
        """The sound periodic variant of this rule, checked every ``period`` seconds."""
        return Periodic(self, period)


def _u_or_refuse(law: PhaseLaw, x: Array, t: float) -> Array | Refused:
    try:
        return law.u(x, t)
    except OutsideFunnelError as e:
        return Refused(RefusalReason.OUTSIDE_FUNNEL, f"left the funnel at t = {t:.6g}: {e}")


# -- the continuous law and the ideal rule ------------------------------------------------------
@dataclass(frozen=True, slots=True)
class Continuous(TriggerRule):
    """The continuous law, integrated without sampling."""

    name: str = "continuous"

    def hold(self, law: PhaseLaw, x: Array, t: float, t_end: float, *, delta_u: float, noise_bound: float,
             previous: Hold | None) -> Hold | Refused:
        return Hold(t, x.copy(), None, t_end)


@dataclass(frozen=True, slots=True, eq=False)
class _DeviationCondition:
    law: PhaseLaw
    u_hat: Array
    delta_u: float
    safe: None = None

    def margin(self, ts: Array, xs: Array) -> Array:
        u = self.law.u_many(xs, ts)
        with np.errstate(invalid="ignore"):
            dev = np.max(np.abs(u - self.u_hat), axis=1)
        # the rule fires a hair before delta_u: u evaluated at the same time on another grid
        # may differ in its last bits, which must not carry the deviation over delta_u
        return np.where(np.isfinite(dev), self.delta_u * (1.0 - BOUND_MARGIN) - dev, -np.inf)


@dataclass(frozen=True, slots=True)
class Direct(TriggerRule):
    """Trigger when ``||u(x, t) - u_hat||_inf`` reaches ``delta_u``: Theorem 2's condition
    itself, so sound by construction; the law is evaluated along the whole hold."""

    name: str = "direct"

    def hold(self, law: PhaseLaw, x: Array, t: float, t_end: float, *, delta_u: float, noise_bound: float,
             previous: Hold | None) -> Hold | Refused:
        u_hat = _u_or_refuse(law, x, t)
        if isinstance(u_hat, Refused):
            return u_hat
        return Hold(t, x.copy(), u_hat, t_end, _DeviationCondition(law, u_hat, delta_u))


# -- the paper's rule: thresholds on the state and on time -----------------------------------------
@dataclass(frozen=True, slots=True, eq=False)
class _ThresholdCondition:
    """``|x_j - x_ij| <= delta_j``; with a certified ``speed`` the condition can be looked ahead."""

    x0: Array
    delta_x: Array
    speed: Array | None = None

    def margin(self, ts: Array, xs: Array) -> Array:
        return np.min(self.delta_x - np.abs(xs - self.x0), axis=1)

    @property
    def safe(self) -> Any:
        return None if self.speed is None else self._safe

    def _safe(self, ts: Array, xs: Array, h: Array) -> Array:
        # inside the trigger region the speed bound holds, so x stays within x +- speed h
        h = np.asarray(h, dtype=float)
        reach = np.abs(xs - self.x0) + self.speed * (h[:, None] if h.ndim else h)
        return (reach <= self.delta_x).all(axis=1)

    @property
    def first_unsafe(self) -> Any:
        """``(ts, xs) -> j``: the first step ``[ts[j], ts[j + 1]]`` that ``safe`` cannot prove,
        or ``None``; compiled (:func:`stlverify.sim._scankernel.first_unsafe_box`, the same
        floats).  Only a certified condition (with a ``speed``) has it."""
        return None if self.speed is None else self._first_unsafe

    @property
    def look_ahead_box(self) -> tuple[Array, Array, Array] | None:
        """``(x0, delta_x, speed)`` as compiled code reads them, or ``None`` for an uncertified
        condition (no ``speed``)."""
        if self.speed is None:
            return None
        c = np.ascontiguousarray
        return c(self.x0, dtype=float), c(self.delta_x, dtype=float), c(self.speed, dtype=float)

    def _first_unsafe(self, ts: Array, xs: Array) -> int | None:
        from ._scankernel import first_unsafe_box

        j = first_unsafe_box(ts, np.ascontiguousarray(xs, dtype=float), self.x0, self.delta_x, self.speed)
        return None if j < 0 else j


@dataclass(frozen=True, slots=True, eq=False)
class BoxClaim:
    """The threshold certificate's claim: ``|u_k(z) - u_hat_k| <= sum_j M_kj |z_j - z_ij|`` on
    the certified box ``[lo, hi] x [t0, t_hi]`` (the mean value theorem)."""

    mag: Array
    lo: Array
    hi: Array
    t0: float
    t_hi: float
    x0: Array

    def bound(self, ts: Array, xs: Array) -> Array:
        return BoxClaim.bound_many([self], np.zeros(ts.size, dtype=np.intp), ts, xs)

    @staticmethod
    def bound_many(claims: "list[BoxClaim]", which: NDArray[np.intp], ts: Array, xs: Array) -> Array:
        """The bounds (N, m) of several claims at once: row ``p`` is ``claims[which[p]]``'s at
        ``(ts[p], xs[p])``, NaN outside its box.  The sum over ``j`` is numpy's sum of the
        products ``M_kj |z_j - z_ij|`` along the last axis, so each row's floats are the same
        whichever batch it is in (a matrix product's would depend on BLAS)."""
        # concatenated and reshaped, not np.stack: the same arrays, without stack's Python work
        # per element (2 us a claim) or np.array's sequence walk (1.3 us)
        k = len(claims)
        mag = np.concatenate([c.mag for c in claims]).reshape(k, *claims[0].mag.shape)[which]  # (N, m, n + 1)
        lo, hi, x0 = (np.concatenate([getattr(c, a) for c in claims]).reshape(k, -1)[which] for a in ("lo", "hi", "x0"))
        t0 = np.array([c.t0 for c in claims])[which]
        t_hi = np.array([c.t_hi for c in claims])[which]
        inside = ((xs >= lo) & (xs <= hi)).all(axis=1) & (ts >= t0) & (ts <= t_hi)
        dz = np.concatenate([np.abs(xs - x0), (ts - t0)[:, None]], axis=1)
        out = (mag * dz[:, None, :]).sum(axis=2)
        out[~inside] = np.nan
        return out


@dataclass(frozen=True, slots=True)
class Threshold(TriggerRule):
    """The paper's rule with certified ``delta_i`` (``aniso``: one threshold per component)."""

    aniso: bool = False
    splits: int = 0
    certified: bool = True

    @property
    def name(self) -> str:  # type: ignore[override]
        return "etc-aniso" if self.aniso else "etc"

    def certificate(self, law: PhaseLaw, x: Array, t: float, *, delta_u: float, noise_bound: float,
                    previous: Hold | None) -> Certificate:
        hint = previous.certificate.delta_t if previous is not None and isinstance(previous.certificate, Certificate) \
            else None
        return certify(law, x, t, delta_u=delta_u, aniso=self.aniso, noise_bound=noise_bound, scale_hint=hint,
                       search=BoxSearch(splits=self.splits))

    def hold(self, law: PhaseLaw, x: Array, t: float, t_end: float, *, delta_u: float, noise_bound: float,
             previous: Hold | None) -> Hold | Refused:
        try:
            cert = self.certificate(law, x, t, delta_u=delta_u, noise_bound=noise_bound, previous=previous)
        except CertificationError as e:
            return Refused(e.reason, f"at t = {t:.6g}: {e}")
        return _threshold_hold(cert, x, t)


def _threshold_hold(cert: Certificate, x: Array, t: float, resolution: float | None = None) -> Hold:
    """The threshold rule's hold from its certificate at ``(x, t)``; ``resolution``: its
    :func:`_resolution` where already computed (by the compiled update)."""
    x0 = cert.x  # the certificate's own copy of the state, shared read-only by the hold and its condition
    claim = BoxClaim(cert.row_mag, cert.box_lo, cert.box_hi, cert.t, cert.t_hi, x0)
    return Hold(t, x0, cert.u_hat, t + cert.delta_t, _ThresholdCondition(x0, cert.delta_x, cert.speed), cert.tau,
                cert.delta_x, cert.delta_t, claim, cert,
                resolution=_resolution(cert, x) if resolution is None else resolution)


#: ulps of a state coordinate within which a threshold crossing is located
STATE_ULPS = 16.0


def _resolution(cert: Certificate, x: Array) -> float:
    """``tau`` minus the earliest time any component can be seen at its threshold once its
    coordinate is resolved only to :data:`STATE_ULPS` ulp (found on the paper's robots under
    the scalar gain: positions near 90 m have an ulp of 1.4e-14 against thresholds of 3e-7 m,
    so a crossing is located only to 5e-8 of tau).  In Python floats (a few components:
    numpy's per-call cost was 20 us an update); ``math.ulp`` is ``np.spacing`` on the finite
    values a certificate holds."""
    earliest = math.inf
    for d, v, xj in zip(cert.delta_x.tolist(), cert.speed.tolist(), x.tolist()):
        if v > 0:
            earliest = min(earliest, (d - STATE_ULPS * math.ulp(abs(xj) + d)) / v)
    return max(0.0, float(cert.tau) - min(earliest, float(cert.delta_t)))


@dataclass(frozen=True, slots=True)
class FixedThreshold(TriggerRule):
    """The paper's rule with one user-given, uncertified threshold for every component and time."""

    delta: float = 0.0
    name: str = "fixed"

    def hold(self, law: PhaseLaw, x: Array, t: float, t_end: float, *, delta_u: float, noise_bound: float,
             previous: Hold | None) -> Hold | Refused:
        u_hat = _u_or_refuse(law, x, t)
        if isinstance(u_hat, Refused):
            return u_hat
        dx = np.full(x.size, self.delta)
        return Hold(t, x.copy(), u_hat, t + self.delta, _ThresholdCondition(x.copy(), dx), None, dx, self.delta)


# -- the first-order rule ------------------------------------------------------------------------
@dataclass(frozen=True, slots=True)
class FirstOrder(TriggerRule):
    """Trigger when ``|d + J (z - a)|_k + (W |z - a|)_k`` reaches ``delta_u`` or ``z`` leaves
    its piece's box (:mod:`stlverify.certificate.path`); ``pieces = 1`` is one box anchored at ``z_i``."""

    pieces: int = 64
    certified: bool = True

    @property
    def name(self) -> str:  # type: ignore[override]
        return "etc-linear" if self.pieces == 1 else "etc-path"

    def hold(self, law: PhaseLaw, x: Array, t: float, t_end: float, *, delta_u: float, noise_bound: float,
             previous: Hold | None) -> Hold | Refused:
        hint = None
        if previous is not None and isinstance(previous.certificate, PathCertificate):
            hint = previous.certificate.pieces[0].s1 - previous.certificate.t
        try:
            cert = certify_path(law, x, t, delta_u=delta_u, t_end=t_end, noise_bound=noise_bound,
                                max_pieces=self.pieces, scale_hint=hint)
        except CertificationError as e:
            return Refused(e.reason, f"at t = {t:.6g}: {e}")
        return Hold(t, x.copy(), cert.u_hat, cert.horizon, cert, cert.tau, None, cert.horizon - t, cert, cert,
                    expected=cert.expected_end)


# -- the first-order rule, agent by agent ---------------------------------------------------------
@dataclass(frozen=True, eq=False)
class AgentHolds:
    """What every agent holds in one segment of the per-agent rule, between two updates.

    ``certs[k]`` is agent ``k``'s certificate (:func:`~stlverify.certificate.path.certify_agents`),
    made at its last update; ``updated`` lists the agents that updated at ``t``; ``u_hat``
    is the input everyone holds.  ``views[k]`` is ``certs[k]`` with each piece's velocity
    enclosed under ``u_hat`` itself: what the state does until the next update, which the
    scan's look-ahead uses to locate it (the certificates' own enclosures hold under any
    input the rule can hold, and bound the agents' Zeno times).  As a condition the segment
    ends when any agent's does; as a claim it is the agents' claims side by side.
    """

    certs: tuple[PathCertificate, ...]
    updated: tuple[int, ...]
    t: float
    u_hat: Array
    views: tuple[PathCertificate, ...]

    @classmethod
    def build(cls, law: PhaseLaw, certs: list[PathCertificate], updated: tuple[int, ...], t: float,
              noise_bound: float) -> "AgentHolds":
        u_hat = np.concatenate([c.u_hat for c in certs])
        views = tuple(dataclasses.replace(c, pieces=tuple(_seen_under(law, p, u_hat, noise_bound) for p in c.pieces))
                      for c in certs)
        return cls(tuple(certs), updated, t, u_hat, views)

    @property
    def horizon(self) -> float:
        return min(c.horizon for c in self.certs)

    @property
    def expected(self) -> float:
        ahead = [c.expected_end for c in self.certs if c.expected_end > self.t]
        return min(ahead) if ahead else math.nan

    def margin(self, ts: Array, xs: Array) -> Array:
        return np.min([c.margin(ts, xs) for c in self.certs], axis=0)

    def safe(self, ts: Array, xs: Array, h: Array) -> Array:
        ok = self.views[0].safe(ts, xs, h)
        for v in self.views[1:]:
            ok &= v.safe(ts, xs, h)
        return ok

    def bound(self, ts: Array, xs: Array) -> Array:
        return np.concatenate([c.bound(ts, xs) for c in self.certs], axis=1)

    def due(self, t: float, x: Array, since: float) -> tuple[int, ...]:
        """The agents that must update at ``(t, x)``, where the segment that began at
        ``since`` ended: those whose condition the look-ahead cannot keep for a few times
        the scan's resolution (:data:`DUE_ULPS` ulp of ``t``, or :data:`DUE_REL` of the
        segment), or whose certificate ends there."""
        h = max(DUE_ULPS * float(np.spacing(abs(t) + 1.0)), DUE_REL * (t - since))
        ts, xs = np.array([t]), x[None, :]
        return tuple(k for k, (c, v) in enumerate(zip(self.certs, self.views))
                     if t + h >= c.horizon or not v.safe(ts, xs, h)[0])


#: an agent is due where its condition cannot be kept for this many ulp of ``t`` or this
#: share of the segment: four times the scan's resolution (:mod:`stlverify.sim.outcomes`),
#: so the agent whose condition ended the segment is always among them
DUE_ULPS, DUE_REL = 4.0 * LOCATE_ULPS, 4.0 * REFINE_REL


def _seen_under(law: PhaseLaw, p: Piece, u_hat: Array, noise_bound: float) -> Piece:
    v = velocity_bound(law, Interval(p.lo[:-1], p.hi[:-1]), u_hat, noise_bound)
    return dataclasses.replace(p, vel_lo=np.asarray(v.lo, dtype=float), vel_hi=np.asarray(v.hi, dtype=float))


@dataclass(frozen=True, slots=True)
class PerAgent(TriggerRule):
    """The first-order rule agent by agent: each agent holds its own inputs on its own
    certificate and updates alone when its bound reaches ``delta_u`` or the state leaves its
    piece's box; agents due at the same time update together (one chain of pieces).  On a
    plant of one agent it is ``etc-path``."""

    pieces: int = 64
    certified: bool = True
    name: str = "etc-path-agents"

    def hold(self, law: PhaseLaw, x: Array, t: float, t_end: float, *, delta_u: float, noise_bound: float,
             previous: Hold | None) -> Hold | Refused:
        prev = previous.certificate if previous is not None and isinstance(previous.certificate, AgentHolds) else None
        n_agents = len(law.plant.agent_blocks())
        due = prev.due(t, x, previous.t0) if prev is not None else tuple(range(n_agents))  # type: ignore[union-attr]
        if not due:  # nothing the look-ahead sees is due (a segment cut by rounding): all update, which is sound
            due = tuple(range(n_agents))
        hint = None
        if prev is not None:
            hint = min(prev.certs[k].pieces[0].s1 - prev.certs[k].t for k in due)
        try:
            new = certify_agents(law, x, t, None if prev is None else prev.u_hat, due, delta_u=delta_u, t_end=t_end,
                                 noise_bound=noise_bound, max_pieces=self.pieces, scale_hint=hint)
        except CertificationError as e:
            return Refused(e.reason, f"at t = {t:.6g}: {e}")
        certs = list(prev.certs) if prev is not None else list(new)
        for k, c in zip(due, new):
            certs[k] = c
        holds = AgentHolds.build(law, certs, due, t, noise_bound)
        return Hold(t, x.copy(), holds.u_hat, holds.horizon, holds, None, None, holds.horizon - t, holds, holds,
                    expected=holds.expected)


# -- checking at samples -------------------------------------------------------------------------
@dataclass(frozen=True, slots=True)
class Periodic(TriggerRule):
    """A certified rule checked every ``period``: at each sample it triggers if the rule could
    fire before the next sample (its condition's certified look-ahead), so the rule's
    guarantee holds between samples without watching the state there."""

    inner: TriggerRule = field(default_factory=Threshold)
    period: float = PERIOD
    certified: bool = True

    @property
    def name(self) -> str:  # type: ignore[override]
        return f"{self.inner.name}-periodic"

    def hold(self, law: PhaseLaw, x: Array, t: float, t_end: float, *, delta_u: float, noise_bound: float,
             previous: Hold | None) -> Hold | Refused:
        got = self.inner.hold(law, x, t, t_end, delta_u=delta_u, noise_bound=noise_bound, previous=previous)
        if isinstance(got, Refused):
            return got
        first = min(self.period, t_end - t)
        if got.horizon < t + first or not got.condition.safe(np.array([t]), x[None, :], first)[0]:
            return Refused(RefusalReason.PERIOD_TOO_LONG,
                           f"at t = {t:.6g}: the {self.inner.name} certificate cannot promise a hold of one check "
                           f"period ({self.period:g} s; its Zeno bound is {got.tau:.3g} s), so checking it only at "
                           "samples would not be sound")
        return dataclasses.replace(got, period=self.period, look_ahead=True, tau=self._zeno(got.tau))

    def _zeno(self, tau: float | None) -> float:
        """The periodic variant's Zeno bound: ``p max(1, ceil(tau / p) - 1)``.

        The hold lasts at least one period (checked above).  From the sample ``t_k`` the
        look-ahead over ``p`` sees a subset of what the certificate's own look-ahead from
        ``(t_i, x_i)`` over ``(k + 1) p`` sees (the state at ``t_k`` is one point of the set
        reached in ``k p``, and every bound is monotone in the set), so it cannot fail
        while ``(k + 1) p <= tau``: the first sample it can fail at is ``ceil(tau / p) - 1``.
        """
        p = self.period
        k = 1 if tau is None else max(1, math.ceil(tau / p) - 1)
        return math.nextafter(k * p, 0.0)


@dataclass(frozen=True, slots=True)
class Sampled(TriggerRule):
    """The paper's experiment: certified thresholds checked every ``period`` for a crossing
    that has already happened; the state may overshoot between samples (known unsafe)."""

    period: float = PERIOD
    aniso: bool = True
    name: str = "sampled"
    certified: bool = True

    def hold(self, law: PhaseLaw, x: Array, t: float, t_end: float, *, delta_u: float, noise_bound: float,
             previous: Hold | None) -> Hold | Refused:
        got = Threshold(aniso=self.aniso).hold(law, x, t, t_end, delta_u=delta_u, noise_bound=noise_bound,
                                               previous=previous)
        if isinstance(got, Refused):
            return got
        return _with_period(got, self.period, look_ahead=False)


def _with_period(hold: Hold, period: float, *, look_ahead: bool) -> Hold:
    return dataclasses.replace(hold, period=period, look_ahead=look_ahead)


#: the rule ``simulate`` and ``check`` run, and ``certify`` certifies, when none is named: the
#: best certified rule on the paper's task (151 updates where the paper's ``etc`` takes
#: 11,407; docs/paper-rules.md)
DEFAULT_CONTROLLER = "etc-path"

CONTROLLERS = ("continuous", "direct", "etc", "etc-aniso", "etc-linear", "etc-path", "etc-path-agents", "etc-periodic",
               "etc-aniso-periodic", "etc-linear-periodic", "etc-path-periodic", "fixed", "sampled")


def controller_named(name: str, *, threshold: float | None = None, period: float = PERIOD) -> TriggerRule:
    """The rule a name on the command line stands for (:data:`CONTROLLERS`).

    Parameters
    ----------
    name : str
        One of :data:`CONTROLLERS`.
    threshold : float, optional
        The uncertified threshold of ``fixed``, one ``delta`` for every state component
        (in its units) and for time (in seconds); ``fixed`` needs it, the other rules
        ignore it.
    period : float
        Seconds between the checks of the periodic rules and ``sampled`` (default
        :data:`PERIOD`, 100 Hz); validated for every name, used by those rules only.

    Raises
    ------
    StlVerifyError
        For an unknown name, a period that is not a positive number, or ``fixed`` without
        a positive threshold.
    """
    if not (isinstance(period, (int, float)) and math.isfinite(period) and period > 0):
        raise StlVerifyError(f"the check period must be a number of seconds > 0, got {period!r}")
    base: dict[str, TriggerRule] = {"continuous": Continuous(), "direct": Direct(), "etc": Threshold(),
                                    "etc-aniso": Threshold(aniso=True), "etc-linear": FirstOrder(pieces=1),
                                    "etc-path": FirstOrder(), "etc-path-agents": PerAgent()}
    if name in base:
        return base[name]
    if name.endswith("-periodic") and name[: -len("-periodic")] in ("etc", "etc-aniso", "etc-linear", "etc-path"):
        return Periodic(base[name[: -len("-periodic")]], float(period))
    if name == "sampled":
        return Sampled(period=float(period))
    if name == "fixed":
        if threshold is None or not (math.isfinite(threshold) and threshold > 0):
            raise StlVerifyError("the fixed controller needs a threshold > 0 (one delta for every state component and "
                                 "for time)")
        return FixedThreshold(float(threshold))
    raise StlVerifyError(f"unknown controller {name!r}: expected one of {', '.join(CONTROLLERS)}")
