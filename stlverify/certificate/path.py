"""Certificates of the first-order rule: a bound on ``|u - u_hat|`` that sees the sign of the change.

The paper's rule bounds ``|u_k(z) - u_hat_k|`` by ``L ||z - z_i||``.  Along the closed loop
the funnel's time term and the motion largely cancel, which no norm bound can see.  By the
mean value theorem on a convex box ``B`` in ``z = (x, t)`` that contains an anchor ``a``,
``u(z) - u(a) = M (z - a)`` with every entry of ``M`` inside the interval enclosure of the
Jacobian over ``B``, so for any matrix ``J``::

    |u_k(z) - u_hat_k| <= |d_k + (J (z - a))_k| + sum_j W_kj |z_j - a_j|,
    d = u(a) - u_hat,   W_kj >= sup_B |J_kj(zeta) - J_kj|.

With ``J`` the Jacobian at ``a`` the first term carries the sign: motion that keeps ``u``
constant (the loop tracking its funnel) costs nothing in it, and ``W`` is the second-order
remainder.  One piece anchored at ``z_i`` (``d = 0``) is the candidate of the issue
"Event-triggering that pays"; :func:`certify_path` chains pieces along the motion predicted
under the held input, each with its own anchor, box and ``W``, because the remainder over
one box that covers a long hold is what limits it (measured: docs/paper.md, "The first-order
rule").  The prediction only shapes the boxes: the rule is checked on the measured state,
so a state that leaves its piece's box triggers, and nothing depends on the prediction
being right.

A :class:`PathCertificate` answers the three questions the closed loop asks of a hold:
:meth:`~PathCertificate.bound` (the claim the trace checks), :meth:`~PathCertificate.safe`
(can the rule fire within ``h`` from a measured ``(t, x)``, for any motion within the
certified speed bound: the certified event location, the sound periodic check and the Zeno
bound all use it) and :meth:`~PathCertificate.margin`.  :func:`verify_path` rechecks a
stored one from the spec alone.
"""

from __future__ import annotations

import dataclasses

import math
import time
from typing import Any, Callable, NamedTuple, Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .enclosure import BoxFailure, LawEnclosure, NoBox, enclose_law, velocity_bound
from .pieces import BOUND_MARGIN, PathCertificate, Piece
from .records import Provenance, Verdict, provenance_reasons as _provenance_reasons
from ..core.errors import CertificationError, ParameterError, RefusalReason, OutsideFunnelError
from ..core.validation import check_count
from ..control.law import PhaseLaw
from ..core.intervals import Interval
from ..core.spacing import geomspace, linspace

__all__ = ["certify_path", "certify_agents", "verify_path", "REMAINDER_SHARE"]

Array = NDArray[np.float64]

#: a piece is cut short until its remainder ``W |z - a|`` along the predicted motion is at
#: most this share of ``delta_u`` (the rest is left to the first-order term)
REMAINDER_SHARE = 0.25
#: relative padding of a piece's box around the predicted motion on it
BOX_PAD = 0.05
#: no piece's box may reach within this of a funnel edge in xi (|eps| <= 20.7 there).  The
#: paper's Theorem 2 keeps a held input within delta_u of the law inside the funnel because
#: eps grows without bound at the edges; in a double it stops near 29.9
#: (:data:`~stlverify.control.funnel.EPS_RESOLVABLE`), and next to a maximiser, where grad rho is
#: small, the law's whole input there can stay within delta_u of the held one, so nothing
#: would make the rule fire before xi saturates (found by the etc-path suite:
#: counterexamples/certified-etc-path).  With the guard the hold ends first, and the update
#: there carries an eps of 20 that pushes the state back.
XI_GUARD = 1e-9
#: no piece's box may let the state lose more than ``1 - EDGE_SHARE`` of its distance (in xi)
#: to either funnel edge at the update: ``1 + xi >= EDGE_SHARE (1 + xi_i)`` and ``-xi >=
#: EDGE_SHARE (-xi_i)`` on the box, and never less than :data:`XI_GUARD`.  Leaving the boxes
#: ends the hold, so the next update comes while the law still has room to act.  Without it
#: the hold at the start of a team task (the law's input small, its growth along the hold
#: below ``delta_u``, the funnel's lower edge closing in) lasted until xi was within 1e-9 of
#: the edge: a margin of 3.4e-8 against the law's 0.27 with 12 robots.  A box is the
#: certifier's choice, not a claim, so the guard changes no guarantee (docs/teams.md)
EDGE_SHARE = 0.25
#: an agent's boxes (:func:`certify_agents`) are padded in the states of the agents that do
#: not update with it by this share of how far those may move whatever they hold (the
#: velocity under any input within ``delta_u`` of the law at the update, times the time
#: since it): a neighbour's update bends its motion off the prediction the boxes follow,
#: and a box left ends the agent's hold.  Measured on the chain team (docs/teams.md,
#: "Per-agent triggering"): 0.05 sent the fewest messages of 0, 0.05, 0.2 and 1
OTHERS_ENVELOPE = 0.0
#: how often a piece may be shortened before the search gives up: next to a funnel edge the
#: first piece must be shorter than the time the state takes to cross its distance to the
#: edge, which can be 1e-10 of a typical piece
MAX_SHORTENINGS = 60
#: the matrix ``J`` of each piece: the Jacobian at the anchor (``"anchor"``), or the midpoint
#: of its enclosure over the box (``"box"``), which makes ``W`` the enclosure's half-width
JACOBIAN = "anchor"


# -- the steps of a piece -------------------------------------------------------------------------
def _remainder(enc: LawEnclosure, jac: Array, rows: slice = slice(None)) -> Array:
    """``W_kj >= sup_B |J_kj(zeta) - J_kj|`` from the enclosure ``[J_lo, J_hi]`` over the box
    (each difference is one rounded subtraction, so one ulp up bounds it), for the inputs
    ``rows`` of the Jacobian (``jac`` holds those rows)."""
    up = np.nextafter(enc.jacobian.hi[rows] - jac, np.inf)
    down = np.nextafter(jac - enc.jacobian.lo[rows], np.inf)
    return np.maximum(up, down)


def _any_input_velocity(law: PhaseLaw, enc: LawEnclosure, box: Interval, delta_u: float,
                        noise_bound: float, g_size: Array | None = None) -> tuple[Array, Array]:
    """An enclosure (n,) of ``x' = f(x) + g(x) v + w`` over ``box`` for every input ``v``
    within ``delta_u`` of the law's over the box (``u`` enclosed from ``enc``): what every
    agent may hold while the per-agent rule keeps its promise, whenever it last updated.
    ``v`` lies in ``c +- r`` (the interval's midpoint and a radius rounded up), so ``x'``
    lies in the velocity at ``c`` widened by ``|g(box)| r``, a sum of non-negative products
    rounded up by Rump's bound ``2 gamma_(m+2)`` and one ulp.  ``g_size``: a bound on
    ``|g|`` over a box that contains ``box`` (one enclosure for a whole chain), else
    ``g`` is enclosed over ``box``."""
    u_lo, u_hi = _u_minus(enc, np.zeros(enc.g.shape[1]))
    lo, hi = np.nextafter(u_lo - delta_u, -np.inf), np.nextafter(u_hi + delta_u, np.inf)
    c = 0.5 * (lo + hi)
    r = np.nextafter(np.maximum(c - lo, hi - c), np.inf)
    v = velocity_bound(law, box, c, noise_bound)
    mag = _g_size(law, box) if g_size is None else g_size
    spread = np.nextafter((mag @ r) * (1.0 + 2.0 * (r.size + 2) * float(np.finfo(float).eps)), np.inf)
    return np.nextafter(v.lo - spread, -np.inf), np.nextafter(v.hi + spread, np.inf)


def _at_anchor(law: PhaseLaw, anchor: Array, u_hat: Array) -> tuple[Array, Array, Array] | NoBox:
    """The Jacobian at ``a`` (the midpoint of its enclosure on the point box, exact to
    rounding) and an enclosure ``[d_lo, d_hi]`` of ``u(a) - u_hat`` with
    ``u = -eps (g K)^T grad rho``, from one enclosure on the point box."""
    enc = enclose_law(law, Interval(anchor[:-1], anchor[:-1]), float(anchor[-1]), float(anchor[-1]))
    if isinstance(enc, NoBox):
        return enc
    d_lo, d_hi = _u_minus(enc, u_hat)
    return enc.jacobian.mid, d_lo, d_hi


def _u_minus(enc: LawEnclosure, u_hat: Array) -> tuple[Array, Array]:
    """``u - u_hat`` enclosed from ``eps``, ``g K`` and ``grad rho`` in midpoint-radius form,
    with a rounding term well above the few ulps each product and sum can lose (Rump's
    bound ``gamma_(n+3) |terms|``, doubled), so it is sound without interval objects."""
    g, grad, eps = enc.g, enc.grad_rho, enc.eps
    gm, gr = 0.5 * (g.lo + g.hi), 0.5 * (g.hi - g.lo)
    vm_terms = gm * (0.5 * (grad.lo + grad.hi))[:, None]
    vr = gr.T @ np.maximum(np.abs(grad.lo), np.abs(grad.hi)) + np.abs(gm).T @ (0.5 * (grad.hi - grad.lo))
    vm = vm_terms.sum(axis=0)
    em, er = 0.5 * (float(eps.lo) + float(eps.hi)), 0.5 * (float(eps.hi) - float(eps.lo))
    centre = -em * vm - u_hat
    size = abs(em) * (np.abs(vm_terms).sum(axis=0) + vr) + er * (np.abs(vm) + vr) + np.abs(u_hat)
    radius = abs(em) * vr + er * (np.abs(vm) + vr) + 2.0 * (g.shape[0] + 3) * float(np.finfo(float).eps) * size
    radius = np.nextafter(radius + 1e-300, np.inf)
    return np.nextafter(centre - radius, -np.inf), np.nextafter(centre + radius, np.inf)


def _predictor(law: PhaseLaw, x: Array, u_hat: Array) -> Callable[[Array], Array]:
    """The motion under the held input without noise, ``s -> x(s)`` (N, n): the plant's
    closed form, else a numerical solution.  It only shapes the boxes."""
    flow = law.plant.held(x, u_hat, np.zeros(x.size), compiled=law.compiled)
    if flow is not None:
        return lambda s: flow(np.asarray(s, dtype=float))
    from scipy.integrate import solve_ivp

    cache: dict[str, Any] = {}

    def at(s: Array) -> Array:
        end = float(np.max(s))
        if "sol" not in cache or cache["end"] < end:
            sol = solve_ivp(lambda _t, y: law.plant.f(y) + law.plant.g(y) @ u_hat, (0.0, max(2 * end, 1e-9)), x,
                            rtol=1e-8, atol=1e-10, dense_output=True)
            cache["sol"], cache["end"] = sol.sol, max(2 * end, 1e-9)
        return np.asarray(cache["sol"](s), dtype=float).T.reshape(len(s), -1)

    return at


#: samples of the predicted motion per piece, for its box and its predicted bound
_SAMPLES = 17


@dataclasses.dataclass(frozen=True, slots=True, eq=False)
class _Plan:
    """What every piece of one certification shares: the update ``(t, u_hat)``, the budget
    ``delta_u``, the noise bound, the time ``room`` left in the phase, the predicted motion
    ``predict(s)`` (``s`` after ``t``), each piece's box padding ``pad_for(e)`` for a piece
    ending at ``t + e``, and how far its box must keep ``xi`` from the lower and the upper
    edge (``guard``: ``1 + xi`` and ``-xi``; see :data:`EDGE_SHARE`)."""

    law: PhaseLaw
    t: float
    u_hat: Array
    delta_u: float
    noise_bound: float
    room: float
    predict: Callable[[Array], Array]
    pad_for: Callable[[float], Array]
    guard: tuple[float, float]


def _piece(plan: _Plan, s: float, e: float, at: tuple[Array, Array, Array] | None = None,
           hull: tuple[Array, Array, Array] | None = None) -> tuple[Piece, Array, Array, LawEnclosure] | NoBox:
    """The piece on ``[t + s, t + e]`` anchored at the predicted state at ``t + s``, with the
    predicted motion on it ``(ts, xs)`` and the law's enclosure over its box; or why its box
    cannot be certified.  ``at``: the anchor's terms (:func:`_at_anchor`) when already
    computed for this anchor; ``hull``: the states' range since the update, where the box
    must hold it (``(lo, hi, which states)``)."""
    law, predict, t, u_hat, noise_bound, guard = plan.law, plan.predict, plan.t, plan.u_hat, plan.noise_bound, plan.guard
    pad_abs = plan.pad_for(e)
    ss = linspace(s, e, _SAMPLES)
    xs = predict(ss)
    ts = t + ss
    if not ts[-1] > ts[0]:  # shortened below an ulp of t: a piece of no length covers nothing
        return NoBox(BoxFailure.TOO_SHORT, f"a piece from t = {ts[0]!r} of length {e - s:.3g} ends where it starts")
    anchor = np.append(xs[0], ts[0])
    if not np.all(np.isfinite(xs)):  # an unstable drift over a long piece
        return NoBox(BoxFailure.OVERFLOW, f"the predicted motion overflows a double on [{ts[0]:.6g}, {ts[-1]:.6g}]")
    lo, hi = xs.min(axis=0), xs.max(axis=0)
    pad = BOX_PAD * (hi - lo) + pad_abs
    lo, hi = lo - pad, hi + pad
    if hull is not None:  # the states' range since the update where they are asked to stay in it
        lo, hi = np.where(hull[2], np.minimum(lo, hull[0]), lo), np.where(hull[2], np.maximum(hi, hull[1]), hi)
    if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))):  # finite states, a padded box past the range
        return NoBox(BoxFailure.OVERFLOW,
                     f"the box around the predicted motion overflows a double on [{ts[0]:.6g}, {ts[-1]:.6g}]")
    enc = enclose_law(law, Interval(lo, hi), float(ts[0]), float(ts[-1]))
    if isinstance(enc, NoBox):
        return enc
    if not (float(enc.xi.lo) >= -1.0 + guard[0] and float(enc.xi.hi) <= -guard[1]):
        return NoBox(BoxFailure.NEAR_AN_EDGE, f"xi may come within {min(guard):.3g} of a funnel edge on the box (xi in "
                     f"[{float(enc.xi.lo):.6g}, {float(enc.xi.hi):.6g}])")
    got = at if at is not None else _at_anchor(law, anchor, u_hat)
    if isinstance(got, NoBox):
        return got
    jac, d_lo, d_hi = got
    if JACOBIAN == "box":
        jac = enc.jacobian.mid
    vel = velocity_bound(law, Interval(lo, hi), u_hat, noise_bound)
    piece = Piece(float(ts[0]), float(ts[-1]), anchor, d_lo, d_hi, jac, _remainder(enc, jac),
                  np.append(lo, ts[0]), np.append(hi, ts[-1]), vel.lo, vel.hi)
    return piece, ts, xs, enc


def certify_path(law: PhaseLaw, x: ArrayLike, t: float, *, delta_u: float, t_end: float, noise_bound: float = 0.0,
                 max_pieces: int = 64, scale_hint: float | None = None,
                 provenance: Provenance = Provenance()) -> PathCertificate:
    """A first-order certificate at ``(x, t)`` for a hold that may last until ``t_end``.

    Parameters
    ----------
    law : PhaseLaw
    x : array_like, shape (n,)
    t : float
        Absolute time of the update.
    delta_u : float
        The bound ``||u - u_hat||_inf <= delta_u`` to certify.
    t_end : float
        The phase's end: no piece reaches past it.
    noise_bound : float
        ``W``: the boxes are padded by ``W s`` for the noise's drift off the prediction, and
        the speed bound includes it.
    max_pieces : int
        1 is the single box anchored at ``z_i`` (its length chosen to make the predicted hold
        longest); more chain pieces along the predicted motion while the predicted bound
        stays below ``delta_u``.
    scale_hint : float, optional
        A typical piece length (the previous certificate's), where the search starts.
    provenance : Provenance
        Stored in the certificate, as :func:`stlverify.certificate.threshold.certify` stores
        it, so that :func:`verify_path` can tell the spec and design the same law again.

    Raises
    ------
    CertificationError
        Outside the funnel, or where no piece around ``z_i`` can be certified.
    """
    check_count("max_pieces", max_pieces)
    return _certify(law, x, t, None, _Options(delta_u, t_end, noise_bound, max_pieces, scale_hint, provenance))[0]


def certify_agents(law: PhaseLaw, x: ArrayLike, t: float, held: ArrayLike | None, agents: Sequence[int], *,
                   delta_u: float, t_end: float, noise_bound: float = 0.0, max_pieces: int = 64,
                   scale_hint: float | None = None,
                   provenance: Provenance = Provenance()) -> tuple[PathCertificate, ...]:
    """First-order certificates at ``(x, t)`` for the agents ``agents``, each on its own
    inputs, while the others hold ``held``.

    Theorem 2 needs ``||u - u_hat||_inf <= delta_u``, which holds input by input, so each
    agent (:meth:`~stlverify.control.plants.Plant.agent_blocks`) may update its own block
    on its own certificate.  Agent ``k``'s certificate claims, while the state lies in the
    box of the piece that holds the time, ``|u_c(z) - u_hat_c| <= bound_c`` for its inputs
    ``c`` (the mean value theorem on the box, as :func:`certify_path`; nothing there depends
    on what the other agents hold).  The agent updates when its bound reaches ``delta_u`` or
    the state leaves its box.  So at every time every agent's held input is within
    ``delta_u`` of the law, and every agent's velocity lies in ``f + g v`` for some ``v``
    within ``delta_u`` of the law's input over the box: the velocity enclosures (the
    look-ahead, the Zeno bound) take that for the other agents' states and the held input
    for the agent's own, so they hold whenever the others update.

    The agents certified together share one chain of pieces along the motion predicted under
    the new inputs and ``held`` for the rest; it goes on until each of them is predicted to
    fire, and each one's certificate ends with the piece it is predicted to fire on.

    Parameters
    ----------
    law, x, t, delta_u, t_end, noise_bound, max_pieces, scale_hint, provenance
        As for :func:`certify_path`.
    held : array_like, shape (m,), optional
        The input the other agents hold (only shapes the boxes); ``None``: all agents update.
    agents : sequence of int
        The agents to certify, as indices into the plant's agent blocks.

    Returns
    -------
    tuple of PathCertificate
        One per agent of ``agents``, in that order, each with its ``agent``.

    Raises
    ------
    CertificationError
        As :func:`certify_path`, naming the agent where its certificate has no Zeno bound.
    """
    check_count("max_pieces", max_pieces)
    blocks = law.plant.agent_blocks()
    if not agents or any(not 0 <= k < len(blocks) for k in agents):
        raise ParameterError("agents", list(agents), f"expected indices of the plant's {len(blocks)} agent(s)")
    return _certify(law, x, t, [int(k) for k in agents],
                    _Options(delta_u, t_end, noise_bound, max_pieces, scale_hint, provenance,
                             None if held is None else np.asarray(held, dtype=float)))


class _Options(NamedTuple):
    """:func:`certify_path`'s and :func:`certify_agents`'s options, as :func:`_certify` takes them."""

    delta_u: float
    t_end: float
    noise_bound: float
    max_pieces: int
    scale_hint: float | None
    provenance: Provenance
    held: Array | None = None  # what the agents not certified hold (certify_agents)


def _certify(law: PhaseLaw, x: ArrayLike, t: float, agents: list[int] | None, o: _Options
             ) -> tuple[PathCertificate, ...]:
    """:func:`certify_path` (``agents`` None: one certificate of the whole input) and
    :func:`certify_agents`."""
    started = time.perf_counter()
    xa = np.asarray(x, dtype=float)
    plan, at0, length, groups = _start(law, xa, t, agents, o)
    blocks = law.plant.agent_blocks()
    if o.max_pieces == 1:
        got = _single_piece(plan, length, at0)
        chained = got if isinstance(got, NoBox) else (got[0], [got[1]], [0], [])
    else:
        chained = _chain(plan, length, o.max_pieces, groups, keep_enclosures=agents is not None and len(blocks) > 1)
    if isinstance(chained, NoBox):
        raise CertificationError(f"no box around the state at t = {t:g} can be certified: {chained}",
                                 RefusalReason.NO_BOX)
    certs = _certificates(plan, xa, agents, groups, chained, o)
    seconds = time.perf_counter() - started
    for cert in certs:  # the chain's time is shared by the agents it serves
        object.__setattr__(cert, "seconds", seconds / len(certs))
    return certs


def _start(law: PhaseLaw, xa: Array, t: float, agents: list[int] | None, o: _Options
           ) -> tuple[_Plan, tuple[Array, Array, Array], float, list[slice]]:
    """The plan of a certification at ``(xa, t)``, the update's anchor terms, the first
    piece's length and the groups of inputs certified (one per agent, or all)."""
    try:
        u = law.u(xa, t)
    except OutsideFunnelError as e:
        raise CertificationError(f"cannot certify at t = {t:g}: {e}", RefusalReason.OUTSIDE_FUNNEL) from None
    blocks = law.plant.agent_blocks()
    if agents is None:
        groups, u_hat = [slice(0, u.size)], u
    else:
        groups = [blocks[k][1] for k in agents]
        u_hat = u.copy() if o.held is None else o.held.copy()
        for g in groups:
            u_hat[g] = u[g]
    at0 = _at_anchor(law, np.append(xa, t), u_hat)
    if isinstance(at0, NoBox) or not (np.all(np.isfinite(at0[0])) and np.all(np.isfinite(u_hat))):
        raise CertificationError(f"the law or its Jacobian is not finite at t = {t:g} (eps saturated or a kink)",
                                 RefusalReason.NOT_FINITE)
    j0 = at0[0]
    room = o.t_end - t
    if not room > 0:
        raise CertificationError(f"no time is left in the phase at t = {t:g}", RefusalReason.NO_BOX)
    # a first guess of a piece's length: the time the first-order term alone takes to use the
    # whole budget at the current rate of change of u
    speed0 = np.abs(law.plant.f(xa) + law.plant.g(xa) @ u_hat) + o.noise_bound
    rows = np.concatenate([np.arange(u.size)[g] for g in groups])
    rate = float(np.abs(j0[rows, :-1] @ speed0 + j0[rows, -1]).max())
    guess = min(room, o.delta_u / rate if rate > 0 else room)
    length = min(room, o.scale_hint) if o.scale_hint is not None and o.scale_hint > 0 else 0.5 * guess
    others = _others_speed(law, xa, t, agents, o) if OTHERS_ENVELOPE > 0 else np.zeros(xa.size)

    def pad_for(e: float) -> Array:
        # the noise moves the state off the prediction by up to W e; a floor of a few ulp
        # keeps a still component's box from being empty (no more: next to a funnel edge a
        # box wider than the state's distance to it cannot be certified)
        return o.noise_bound * e + 16.0 * np.spacing(1.0 + np.abs(xa)) + OTHERS_ENVELOPE * e * others

    xi0 = float(law.xi(xa, t))
    guard = (max(XI_GUARD, EDGE_SHARE * (1.0 + xi0)), max(XI_GUARD, EDGE_SHARE * -xi0))
    plan = _Plan(law, t, u_hat, o.delta_u, o.noise_bound, room, _predictor(law, xa, u_hat), pad_for, guard)
    return plan, at0, length, groups


def _others_speed(law: PhaseLaw, xa: Array, t: float, agents: list[int] | None, o: _Options) -> Array:
    """How fast the states of the agents not certified may move, whatever they hold (for
    :data:`OTHERS_ENVELOPE`); zero for the agents certified, whose new inputs the
    prediction has."""
    blocks = law.plant.agent_blocks()
    others = np.zeros(xa.size)
    if agents is not None and len(blocks) > 1:
        enc0 = enclose_law(law, Interval(xa, xa), float(t), float(t))
        if not isinstance(enc0, NoBox):
            vlo, vhi = _any_input_velocity(law, enc0, Interval(xa, xa), o.delta_u, o.noise_bound)
            others = np.maximum(np.abs(vlo), np.abs(vhi))
        for k in agents:
            others[blocks[k][0]] = 0.0
    return others


def _certificates(plan: _Plan, xa: Array, agents: list[int] | None, groups: list[slice], chained: tuple,
                  o: _Options) -> tuple[PathCertificate, ...]:
    """One certificate per group of inputs from the chain of pieces ``chained``, each with
    its Zeno bound (refused where it is not positive)."""
    law, t, u_hat, delta_u, noise_bound = plan.law, plan.t, plan.u_hat, plan.delta_u, plan.noise_bound
    pieces, expected, last, encs = chained
    blocks = law.plant.agent_blocks()
    method = f"first-order-{'single' if o.max_pieces == 1 else 'path'}"
    prov = o.provenance
    design = np.asarray(prov.design_state if prov.design_state is not None else xa, dtype=float)
    g_size = None  # |g| over the hull of the chain's boxes, once: for the agents' velocity enclosures
    if encs:
        g_size = _g_size(law, Interval(np.min([p.lo[:-1] for p in pieces], axis=0),
                                       np.max([p.hi[:-1] for p in pieces], axis=0)))
    certs = []
    for i, g in enumerate(groups):
        own = pieces[:last[i] + 1]
        agent = None
        if agents is not None:
            k = agents[i]
            sx, su = blocks[k]
            agent = (k, (su.start, su.stop), (sx.start, sx.stop))
            own = [_agent_piece(law, p, encs[j] if encs else None, g, sx, delta_u, noise_bound, g_size)
                   for j, p in enumerate(own)]
        cert = PathCertificate(prov.spec_sha256, prov.phase, xa.copy(), float(t), u_hat[g].copy(), float(delta_u),
                               float(noise_bound), tuple(own), 0.0, law.funnel_json(), design, law.gain.copy(), 0.0,
                               method, expected[i], agent)
        tau = _zeno_bound(cert)
        if not tau > 0:
            whose = "" if agent is None else f" of agent {agent[0] + 1}"
            raise CertificationError(f"the first-order certificate{whose} at t = {t:g} has no positive Zeno bound "
                                     "(the state sits on its box's face)", RefusalReason.NO_BOX)
        object.__setattr__(cert, "tau", tau)
        certs.append(cert)
    return tuple(certs)


def _g_size(law: PhaseLaw, box: Interval) -> Array:
    """``|g_ij| <= size_ij`` (n, m) over ``box``."""
    g = law.plant.enclose_g(box)
    return np.maximum(np.abs(g.lo), np.abs(g.hi))


def _agent_piece(law: PhaseLaw, p: Piece, enc: LawEnclosure | None, rows: slice, states: slice, delta_u: float,
                 noise_bound: float, g_size: Array | None) -> Piece:
    """Piece ``p`` of a chain, as agent's certificate holds it: its inputs' rows, and the
    velocity of the other agents' states under any input within ``delta_u`` of the law
    (:func:`_any_input_velocity`; the agent's own states move under its held input alone)."""
    vlo, vhi = p.vel_lo, p.vel_hi
    if enc is not None:
        vlo, vhi = _agent_velocity(law, enc, Interval(p.lo[:-1], p.hi[:-1]), (p.vel_lo, p.vel_hi), states, delta_u,
                                   noise_bound, g_size)
    return Piece(p.s0, p.s1, p.anchor, p.d_lo[rows], p.d_hi[rows], p.jac[rows], p.rem[rows], p.lo, p.hi, vlo, vhi)


def _agent_velocity(law: PhaseLaw, enc: LawEnclosure, box: Interval, held: tuple[Array, Array], states: slice,
                    delta_u: float, noise_bound: float, g_size: Array | None = None) -> tuple[Array, Array]:
    """An agent's certificate's velocity enclosure over ``box``: the agent's own ``states``
    under its held input (``held``, the enclosure under the held input), every other state
    under any input within ``delta_u`` of the law (:func:`_any_input_velocity`)."""
    vlo, vhi = _any_input_velocity(law, enc, box, delta_u, noise_bound, g_size)
    vlo[states], vhi[states] = held[0][states], held[1][states]
    return vlo, vhi


def _predicted_hold(piece: Piece, ts: Array, xs: Array, threshold: float, rows: slice = slice(None)) -> float | None:
    """The first predicted time on the piece where the bound of the inputs ``rows``
    reaches the threshold, or None."""
    over = np.flatnonzero(piece.bound(ts, xs)[:, rows].max(axis=1) >= threshold)
    return None if over.size == 0 else float(ts[max(over[0] - 1, 0)])


def _chain(plan: _Plan, length: float, max_pieces: int, groups: list[slice], keep_enclosures: bool = False
           ) -> tuple[list[Piece], list[float], list[int], list[LawEnclosure]] | NoBox:
    """Pieces along the predicted motion until every group of inputs (an agent's, or all) is
    predicted to fire: the pieces, each group's predicted firing time (NaN: none within the
    chain) and the index of the piece it fires on (else the last); with ``keep_enclosures``
    the law's enclosure over each piece's box as well.  A piece is shortened until its
    remainder along the prediction is at most :data:`REMAINDER_SHARE` of ``delta_u`` for
    the groups not yet predicted to fire."""
    law, u_hat, delta_u, room = plan.law, plan.u_hat, plan.delta_u, plan.room
    threshold = delta_u * (1.0 - BOUND_MARGIN)
    pieces: list[Piece] = []
    encs: list[LawEnclosure] = []
    s = 0.0
    reason: NoBox | None = None
    fires: list[float] = [math.nan] * len(groups)
    last: list[int | None] = [None] * len(groups)
    rows = np.concatenate([np.arange(u_hat.size)[g] for g in groups])
    # an agents' chain grows each piece's box to hold every earlier one: the state need only
    # stay in the range it has covered since the update, so a neighbour whose update bends its
    # motion back leaves no box at a piece's start (docs/teams.md, "Per-agent triggering")
    hull_mask = None
    if keep_enclosures:
        hull_mask = np.ones(law.plant.n, dtype=bool)
        hull_lo, hull_hi = np.full(law.plant.n, np.inf), np.full(law.plant.n, -np.inf)
    while len(pieces) < max_pieces and s < room:
        got: tuple[Piece, Array, Array, LawEnclosure] | NoBox | None = None
        for _ in range(MAX_SHORTENINGS):  # shorten the piece until it is certified and its remainder fits
            e = min(s + length, room)
            got = _piece(plan, s, e, hull=None if hull_mask is None else (hull_lo, hull_hi, hull_mask))
            if isinstance(got, NoBox):
                reason = got
            else:
                piece, ts, xs, _ = got
                dz = np.abs(np.column_stack([xs - piece.anchor[:-1], ts - piece.anchor[-1]]))
                rem = float((dz @ piece.rem[rows].T).max())
                if rem <= REMAINDER_SHARE * delta_u:
                    break
                reason = NoBox(BoxFailure.REMAINDER, f"the remainder {rem:.3g} exceeds {REMAINDER_SHARE:g} delta_u")
                got = reason
                # the remainder grows about as the square of the length
                length *= min(0.5, max(0.1, 0.9 * math.sqrt(REMAINDER_SHARE * delta_u / rem)))
                continue
            length *= 0.5
        if got is None or isinstance(got, NoBox):
            break
        piece, ts, xs, enc = got
        pieces.append(piece)
        if hull_mask is not None:
            hull_lo, hull_hi = np.minimum(hull_lo, piece.lo[:-1]), np.maximum(hull_hi, piece.hi[:-1])
        if keep_enclosures:
            encs.append(enc)
        for i, g in enumerate(groups):
            if last[i] is None and (fired := _predicted_hold(piece, ts, xs, threshold, g)) is not None:
                fires[i], last[i] = fired, len(pieces) - 1
        waiting = [g for g, end in zip(groups, last) if end is None]
        if not waiting:
            break  # every group is predicted to fire by here
        rows = np.concatenate([np.arange(u_hat.size)[g] for g in waiting])
        s = e
        length *= min(2.0, max(1.0, 0.9 * math.sqrt(REMAINDER_SHARE * delta_u / max(rem, 1e-300))))
    if not pieces:
        return reason  # type: ignore[return-value]  # no piece: reason holds the last failure
    return pieces, fires, [len(pieces) - 1 if end is None else end for end in last], encs


def _single_piece(plan: _Plan, length: float, at: tuple[Array, Array, Array]) -> tuple[list[Piece], float] | NoBox:
    """One box anchored at ``z_i`` (its terms ``at``), its length chosen among ``length 2^k``
    to make the predicted hold (the time its bound stays below ``delta_u`` along the
    prediction) longest: ``length`` is the previous update's, where the best rarely moves, so
    the search climbs from it, doubling while the hold grows, else halving while it grows; if
    ``length`` cannot be certified (next to a funnel edge), it halves until one can."""
    t, room = plan.t, plan.room
    threshold = plan.delta_u * (1.0 - BOUND_MARGIN)
    reason: NoBox | None = None

    def held(factor: float) -> tuple[float, Piece] | None:
        nonlocal reason
        e = min(length * factor, room)
        got = _piece(plan, 0.0, e, at)
        if isinstance(got, NoBox):
            reason = got
            return None
        piece, ts, xs, _ = got
        end = _predicted_hold(piece, ts, xs, threshold)
        return (end if end is not None else piece.s1) - t, piece

    factor, best = 1.0, held(1.0)
    steps: tuple[float, ...] = (2.0, 0.5)
    if best is None:
        steps = (0.5,)  # longer boxes fail too
        for k in range(1, MAX_SHORTENINGS):
            factor = 2.0 ** -k
            if (best := held(factor)) is not None:
                break
        else:
            return reason
    for step in steps:
        f, climbed = factor, False
        for _ in range(MAX_SHORTENINGS):
            if step > 1.0 and length * f >= room:
                break  # the box already reaches the phase's end
            f *= step
            got = held(f)
            if got is None or got[0] <= best[0]:
                break  # the predicted hold peaked (or the longer box cannot be certified)
            best, factor, climbed = got, f, True
        if climbed:
            break
    return [best[1]], t + best[0]


def _zeno_bound(cert: PathCertificate) -> float:
    """The largest ``h`` (to within 2 %, rounded down) with ``cert.safe(t_i, x_i, h)``: no
    motion within the velocity enclosures makes the rule fire sooner, so no trigger comes
    before ``t_i + h``.  ``safe`` is monotone in ``h``, so a log-spaced grid brackets it and
    a second grid inside the bracket narrows it."""
    span = cert.horizon - cert.t
    lo, hi = 1e-12 * span, span
    for _ in range(2):
        hs = geomspace(lo, hi, 33)
        ok = cert.safe(np.full(hs.size, cert.t), np.repeat(cert.x[None, :], hs.size, axis=0), hs)
        if not ok[0]:
            return 0.0
        k = int(np.flatnonzero(ok)[-1])
        if k == hs.size - 1:
            return math.nextafter(float(hs[-1]), 0.0)
        lo, hi = float(hs[k]), float(hs[k + 1])
    return math.nextafter(lo, 0.0)


def verify_path(cert: PathCertificate, law: PhaseLaw, *, delta_u: float, spec_sha256: str,
                noise_bound: float | None = None) -> Verdict:
    """Recheck a first-order certificate from the spec's law and its stored boxes alone.

    Nothing stored is trusted: every remainder must be at least the one recomputed from the
    enclosure over its box, every ``d`` must contain the recomputed enclosure of
    ``u(a) - u_hat``, the anchors must lie in their boxes and the pieces must cover
    ``[t_i, horizon]`` without gaps, and the speed bound and ``tau`` must follow from the
    recomputed values.  Each failure is a reason naming the field.

    Parameters
    ----------
    cert : PathCertificate
        The certificate, as :func:`parse_path_certificate` reads it.
    law, spec_sha256, noise_bound
        As for :func:`stlverify.certificate.threshold.verify`.
    delta_u : float
        The spec's bound on ``||u - u_hat||_inf``; the certificate's must equal it.

    Returns
    -------
    Verdict
        ``holds``, and a reason for every claim that does not follow.
    """
    reasons = _provenance_reasons(cert.spec_sha256, cert.noise_bound, cert.funnel, law, spec_sha256, noise_bound)
    if cert.gain.shape != law.gain.shape or not np.array_equal(cert.gain, law.gain):
        reasons.append("the gain K in the certificate is not the one the spec gives at its design_state")
    if cert.delta_u != delta_u:
        reasons.append(f"delta_u = {cert.delta_u:g} in the certificate, but the spec has {delta_u:g}")
    rows, states, several = cert.rows, slice(0, cert.x.size), False
    if cert.agent is not None:
        blocks = law.plant.agent_blocks()
        k = cert.agent[0]
        if k >= len(blocks) or ((blocks[k][1].start, blocks[k][1].stop), (blocks[k][0].start, blocks[k][0].stop)) \
                != (cert.agent[1], cert.agent[2]):
            return Verdict(False, tuple(reasons + [f"agent {k + 1}'s inputs {list(cert.agent[1])} and states "
                                                   f"{list(cert.agent[2])} are not an agent of the spec's plant"]))
        states, several = blocks[k][0], len(blocks) > 1
    try:
        u_now = law.u(cert.x, cert.t)
    except OutsideFunnelError as e:
        return Verdict(False, tuple(reasons + [str(e)]))
    if not np.allclose(u_now[rows], cert.u_hat, rtol=1e-9, atol=1e-12):
        reasons.append("u_hat is not u(x_i, t_i)" if cert.agent is None
                       else f"u_hat is not agent {cert.agent[0] + 1}'s inputs of u(x_i, t_i)")
    u_hat = np.zeros(u_now.size)  # the other agents' entries do not enter the claims
    u_hat[rows] = cert.u_hat
    prev = cert.t
    recomputed: list[Piece] = []  # each piece with its recomputed d, remainder and velocity
    for i, p in enumerate(cert.pieces):
        where = f"pieces[{i}]"
        if p.s0 != prev or not p.s1 > p.s0:
            reasons.append(f"{where}.t: the pieces must cover [t_i, horizon] in order without gaps")
        prev = p.s1
        if not (p.lo[-1] <= p.s0 and p.hi[-1] >= p.s1 and np.all(p.lo <= p.anchor) and np.all(p.anchor <= p.hi)):
            reasons.append(f"{where}: the anchor or the piece's time span is not inside its box")
            continue
        again = _recheck_piece(law, cert, p, where, u_hat, (rows, states, several), reasons)
        if again is not None:
            recomputed.append(again)
    if abs(cert.pieces[0].s0 - cert.t) != 0.0:
        reasons.append("pieces[0].t must start at the certificate's time t_i")
    if not reasons:  # tau follows from the recomputed pieces, not the stored ones, once all are sound
        tau = _zeno_bound(dataclasses.replace(cert, pieces=tuple(recomputed)))
        if cert.tau > tau:
            reasons.append(f"claimed tau = {cert.tau:.6g} exceeds the recomputed Zeno bound {tau:.6g}")
    return Verdict(not reasons, tuple(reasons))


def _recheck_piece(law: PhaseLaw, cert: PathCertificate, p: Piece, where: str, u_hat: Array,
                   agent: tuple[slice, slice, bool], reasons: list[str]) -> Piece | None:
    """:func:`verify_path` on one piece: its remainder, velocity and ``d`` against the ones
    recomputed over its box, each failure appended to ``reasons``; the piece with the
    recomputed values (for the Zeno bound), or ``None`` where they cannot be recomputed.
    ``agent``: the certificate's rows of the input, its agent's states, and whether the
    plant has other agents."""
    rows, states, several = agent
    enc = enclose_law(law, Interval(p.lo[:-1], p.hi[:-1]), float(p.lo[-1]), float(p.hi[-1]))
    if isinstance(enc, NoBox):
        reasons.append(f"{where}.box cannot be certified: {enc}")
        return None
    need = _remainder(enc, p.jac, rows)
    if np.any(p.rem < need):
        k, j = np.unravel_index(int(np.argmax(need - p.rem)), need.shape)
        reasons.append(f"{where}.remainder[{k}][{j}] = {p.rem[k, j]:.6g} is below the recomputed bound "
                       f"{need[k, j]:.6g} of |J - J_anchor| over the box")
    vel = velocity_bound(law, Interval(p.lo[:-1], p.hi[:-1]), u_hat, cert.noise_bound)
    if several:  # the other agents' states under any input within delta_u of the law (certify_agents)
        vel = Interval._new(*_agent_velocity(law, enc, Interval(p.lo[:-1], p.hi[:-1]), (vel.lo, vel.hi), states,
                                             cert.delta_u, cert.noise_bound))
    if np.any(p.vel_lo > vel.lo) or np.any(p.vel_hi < vel.hi):
        j = int(np.argmax(np.maximum(p.vel_lo - vel.lo, vel.hi - p.vel_hi)))
        reasons.append(f"{where}.velocity[{j}] = [{p.vel_lo[j]:.6g}, {p.vel_hi[j]:.6g}] does not contain the "
                       f"recomputed enclosure [{float(vel.lo[j]):.6g}, {float(vel.hi[j]):.6g}] of x_j' over the box")
    dev = _at_anchor(law, p.anchor, u_hat)
    if isinstance(dev, NoBox):
        reasons.append(f"{where}.anchor: {dev}")
    else:
        dev = (dev[0], dev[1][rows], dev[2][rows])
        if np.any(dev[1] < p.d_lo) or np.any(dev[2] > p.d_hi):
            reasons.append(f"{where}.d does not contain the recomputed enclosure of u(anchor) - u_hat")
        return dataclasses.replace(p, d_lo=np.asarray(dev[1], dtype=float), d_hi=np.asarray(dev[2], dtype=float),
                                   rem=need, vel_lo=np.asarray(vel.lo, dtype=float),
                                   vel_hi=np.asarray(vel.hi, dtype=float))
    return None
