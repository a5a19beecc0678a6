"""Why a run ended where it did, in the user's terms: how close to a funnel edge a state
came (:func:`edge_gap`), what the law demanded of the input against what the rule held
(:func:`demand`), and the message a run that stopped early carries (:func:`exit_diagnosis`)."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from ..control.law import PhaseLaw
from ..control.funnel import EPS_RESOLVABLE, Funnel

__all__ = ["exit_diagnosis", "demand", "edge_gap", "cap_diagnosis", "STIFF_EDGE_GAP"]

Array = NDArray[np.float64]


def exit_diagnosis(law: PhaseLaw, x: Array, t: float, xdot: Array, noise_bound: float = 0.0,
                   rtol: float = 1e-9, atol: float = 1e-12, held: float = 0.0, resolved: bool = False) -> str:
    """Where and why the state left the funnel: which edge, the rates that met there, and
    the ``eps`` the law would have needed to hold the state (:func:`demand`).

    Parameters
    ----------
    law : PhaseLaw
        The law of the phase that was run.
    x : ndarray, shape (n,)
        The state where it reached the edge.
    t : float
        Absolute time of the exit, in seconds.
    xdot : ndarray, shape (n,)
        The state's velocity ``x'`` there, for the rate at which rho moved.
    noise_bound : float
        ``W``, the noise's bound, for what holding the edge needs.
    rtol, atol : float
        The integrator's tolerances in the run, for the resolution of xi it gives.
    held : float
        The input was held within this of the law's (``delta_u`` for a sample-and-hold
        rule); 0 for the continuous law.
    resolved : bool
        The run integrated eps itself (the continuous law), so its resolution of xi is not
        that of x.

    Returns
    -------
    str
        The diagnosis, in words.
    """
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
                f"{demand(law, x, t, noise_bound, xi, rtol, atol, held, resolved)})")
    return (f"left the funnel through its upper edge at t = {t:.6g}: rho = {rho:.6g} reached rho_max = {f.rho_max:g} "
            f"(rising at {drho:.4g}/s; {demand(law, x, t, noise_bound, xi, rtol, atol, held, resolved)})")


#: The integrator's resolution of xi in :func:`demand` is a first-order estimate from one
#: step's local error; errors accumulate over steps, so a demand within this factor of it is
#: reported as possibly the integration's (an omnidirectional random scenario left the funnel
#: with the demand at 1.8 times the estimate, where the exact law cannot leave it).
INTEGRATION_MARGIN = 10.0


def demand(law: PhaseLaw, x: Array, t: float, noise_bound: float, xi: float, rtol: float = 1e-9,
           atol: float = 1e-12, held: float = 0.0, resolved: bool = False) -> str:
    """What holding the state at the nearer funnel edge asks of ``eps``, against what the run
    can resolve (:meth:`PhaseLaw.holding_eps`).

    ``eps = e`` puts ``xi`` within ``1 / (1 + exp|e|)`` of the edge.  A double resolves xi to
    :data:`~stlverify.control.funnel.XI_RESOLUTION` (``|eps| <= 29.9``); the integrator, whose state
    carries an error of about ``rtol |x| + atol``, resolves it only to
    ``(rtol |x|_inf + atol) ||grad rho||_1 / gamma``, which is usually coarser.  A demand
    finer than that makes an exit the integration's as much as the law's.  ``resolved``: the
    run integrated eps itself (the continuous law), which resolves xi to its own relative
    error wherever ``|eps| <= 29.9``, so no such doubt arises.

    ``held > 0`` (a sample-and-hold rule, whose input is within ``held = delta_u`` of the
    law's): the text adds what holding the edge needs when the held input's error pushes
    too, and says so when no double gives that.

    Parameters
    ----------
    law : PhaseLaw
        The law of the phase.
    x : ndarray, shape (n,)
        The state.
    t : float
        Absolute time, in seconds.
    noise_bound : float
        ``W``, the noise's bound, which pushes towards the edge.
    xi : float
        The state's ``xi`` at ``(x, t)``; it picks the nearer edge (the lower one for
        ``xi <= -1/2``).
    rtol, atol : float
        The integrator's tolerances in the run.
    held : float
        How far the applied input may be from the law's (``delta_u``); 0 for none.
    resolved : bool
        The run integrated eps itself.

    Returns
    -------
    str
        The demand, in words.
    """
    up, low = law.holding_eps(x, t, noise_bound)
    lower = xi <= -0.5
    need, edge = (low, "lower") if lower else (up, "upper")
    return (_law_demand(law, x, t, need, edge, rtol, atol, resolved)
            + _held_demand(law, x, t, noise_bound, need, lower, held))


def _held_demand(law: PhaseLaw, x: Array, t: float, noise_bound: float, need: float, lower: bool,
                 held: float) -> str:
    """:func:`demand`'s addition for a held input: the ``eps`` holding the edge needs when
    the held input's error pushes too, and the largest ``delta_u`` a double can cover."""
    if not held > 0:
        return ""
    side = -1.0 if lower else 1.0  # lower edge: eps must stay below low; upper: above up
    need_h = law.holding_eps(x, t, noise_bound, held)[1 if lower else 0]
    if not (abs(need) <= EPS_RESOLVABLE and math.isfinite(need_h)):
        return ""
    text = f"; with the input held up to delta_u = {held:g} from the law's, eps = {need_h:.4g}"
    if abs(need_h) <= EPS_RESOLVABLE:
        return text
    most = (EPS_RESOLVABLE - side * need) * held / (side * (need_h - need))
    return (text + f", beyond the |eps| <= {EPS_RESOLVABLE:.3g} that double precision resolves: no rule that holds the "
            f"input within {held:g} of the law's is sure to keep this edge, one within {most:.3g} is")


def _law_demand(law: PhaseLaw, x: Array, t: float, need: float, edge: str, rtol: float, atol: float,
                resolved: bool = False) -> str:
    text = f"holding rho at the {edge} edge here needs eps = {need:.4g}"
    if abs(need) > EPS_RESOLVABLE:
        return (text + f", beyond the |eps| <= {EPS_RESOLVABLE:.3g} that double precision resolves: the funnel is not "
                f"realisable at gain {law.gain_text()} (the drift, noise or funnel speed outweighs v^T K v = "
                f"{_authority(law, x):.3g}, v = g^T grad rho)")
    gap = 1.0 / (1.0 + math.exp(abs(need)))
    if resolved:
        return text + f", i.e. xi within {gap:.2g} of the edge, which this run resolves (it integrates eps itself)"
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


#: A run that meets its trigger budget while the law holds the state within this distance
#: (in xi, the funnel's normalised width) of a funnel edge has met the method's own limit
#: there (:func:`edge_gap`), not a defect of its rule.
STIFF_EDGE_GAP = 1e-6


def edge_gap(law: PhaseLaw, x: Array, t: float, noise_bound: float) -> float:
    """How close to the nearer funnel edge the law keeps the state at ``(x, t)``: the larger
    of the state's own distance to that edge and the distance at which ``eps`` reaches what
    holding the edge needs (:meth:`PhaseLaw.holding_eps`), both in ``xi``.

    A small gap is a stiff edge: the drift and the noise push towards the edge with a force
    that only an ``eps`` near its pole at the edge outweighs, so the law holds the state in
    a sliver of width ``gap``.  There ``eps' ~ 1/gap``, and every certified threshold,
    which shrinks with ``1/eps'`` (its box must also fit in the sliver), is ``gap``
    times its size mid-funnel: holds become ``gap`` times shorter whichever certified rule
    runs.  That is the paper's law and funnel at work (its Zeno bound ``tau_i > 0`` still
    holds, observed or not), so a property may accept a budget stop at a gap below
    :data:`STIFF_EDGE_GAP` as the end of the run (:func:`stlverify.testing.capture.check_scenario`).

    Parameters
    ----------
    law, x, t, noise_bound
        As for :func:`demand`.

    Returns
    -------
    float
        The gap in ``xi``; ``inf`` where ``(x, t)`` is outside the funnel.
    """
    xi = law.xi(x, t)
    if not -1.0 < xi < 0.0:
        return math.inf
    up, low = law.holding_eps(x, t, noise_bound)
    with np.errstate(over="ignore"):
        if xi > -0.5:  # the upper edge xi = 0, where eps -> +inf: eps = up at -xi = 1 / (1 + e^up)
            hold = 1.0 / (1.0 + math.exp(min(up, 700.0)))
            return max(-xi, hold)
        hold = 1.0 / (1.0 + math.exp(min(-low, 700.0)))  # the lower edge xi = -1, eps -> -inf
        return max(1.0 + xi, hold)


def cap_diagnosis(law: PhaseLaw, x: Array, t: float, noise_bound: float, rtol: float, atol: float) -> str:
    """Why the thresholds got so small: where ``xi`` stood when the trigger budget ran out.

    Parameters
    ----------
    law : PhaseLaw
    x : ndarray, shape (n,)
        The state where the budget ran out.
    t : float
        Absolute time.
    noise_bound, rtol, atol
        As for :func:`demand`.
    """
    xi = law.xi(x, t)
    if not -1.0 < xi < 0.0:
        return f"there xi = {xi:.6g}, outside the funnel"
    return (f"there xi = {xi:.6g} (eps = {float(Funnel.eps(xi)):.4g}, eps' = {float(Funnel.deps(xi)):.3g}; the "
            f"certified thresholds shrink with 1/eps'); {demand(law, x, t, noise_bound, xi, rtol, atol)}")
