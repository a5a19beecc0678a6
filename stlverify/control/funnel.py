"""The prescribed-performance funnel (paper eq. (5)) and its design, eqs. (6) to (11).

``gamma(t) = (gamma0 - gamma_inf) exp(-l t) + gamma_inf`` and the funnel
``rho_max - gamma(t) < rho(x(t)) < rho_max``.  With ``e = rho - rho_max``,
``xi = e / gamma`` lies in (-1, 0) inside the funnel and ``eps = ln((1 + xi) / (-xi))``.

:func:`design` picks or checks every parameter; time is measured from the start of the
phase (the paper's ``t = 0``), so ``t_star`` here is relative to the phase start.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..core.errors import FunnelError

__all__ = ["Funnel", "FunnelChoices", "design", "AUTO", "Design"]

AUTO: Literal["auto"] = "auto"
Choice = float | Literal["auto"]
Side = Literal["below", "above"]
#: the values of :attr:`FunnelChoices.side`
SIDES: tuple[Side, ...] = ("below", "above")


@dataclass(frozen=True, slots=True)
class Funnel:
    """Funnel parameters of one phase (times relative to the phase start)."""

    rho_max: float
    r: float
    gamma0: float
    gamma_inf: float
    decay: float  # the paper's l
    t_star: float

    def to_json(self) -> dict[str, float]:
        """The parameters by name, in the order certificates and reports write them."""
        return {"rho_max": self.rho_max, "r": self.r, "gamma0": self.gamma0, "gamma_inf": self.gamma_inf,
                "decay": self.decay, "t_star": self.t_star}

    def gamma(self, t: ArrayLike) -> NDArray[np.float64]:
        return (self.gamma0 - self.gamma_inf) * np.exp(-self.decay * np.asarray(t, dtype=float)) + self.gamma_inf

    def dgamma(self, t: ArrayLike) -> NDArray[np.float64]:
        return -self.decay * (self.gamma0 - self.gamma_inf) * np.exp(-self.decay * np.asarray(t, dtype=float))

    def xi(self, rho: ArrayLike, t: ArrayLike) -> NDArray[np.float64]:
        """Normalised error ``(rho - rho_max) / gamma(t)``; in (-1, 0) inside the funnel."""
        return (np.asarray(rho, dtype=float) - self.rho_max) / self.gamma(t)

    def margin(self, rho: ArrayLike, t: ArrayLike) -> NDArray[np.float64]:
        """Distance to the nearer funnel edge, ``min(rho - (rho_max - gamma), rho_max - rho)``;
        positive inside."""
        r = np.asarray(rho, dtype=float)
        return np.minimum(r - (self.rho_max - self.gamma(t)), self.rho_max - r)

    @staticmethod
    def eps(xi: ArrayLike) -> NDArray[np.float64]:
        """Transformed error ``ln((1 + xi) / (-xi))`` (``log1p`` form, accurate near both edges)."""
        x = np.asarray(xi, dtype=float)
        return np.log1p(x) - np.log(-x)

    @staticmethod
    def deps(xi: ArrayLike) -> NDArray[np.float64]:
        """``d eps / d xi = 1 / ((1 + xi)(-xi))``, at least 4 (at xi = -1/2)."""
        x = np.asarray(xi, dtype=float)
        return 1.0 / ((1.0 + x) * (-x))


@dataclass(frozen=True, slots=True)
class FunnelChoices:
    """What the spec says for one phase; ``"auto"`` picks a documented default."""

    rho_max: Choice = AUTO
    r: Choice = AUTO
    t_star: Choice = AUTO  # absolute time, as in the formula
    gamma0: Choice = AUTO
    gamma_inf: Choice = AUTO
    decay: Choice = AUTO
    #: the normalised error at the phase start instead of gamma0: ``gamma0 = (rho_max - rho0) / -xi0``
    xi0: Choice = AUTO
    #: which side of rho_opt ``rho_max = "auto"`` takes: "below" is the paper's (7), "above"
    #: puts the upper edge where rho cannot reach it (docs/funnel-above-optimum.md)
    side: Side = "below"


@dataclass(frozen=True, slots=True)
class Design:
    """A designed funnel with the notes on what was chosen automatically and why."""

    funnel: Funnel | None
    chi: float
    t_star: float  # absolute time
    notes: tuple[str, ...] = field(default=())


#: ``xi`` closer than this to -1 or 0 leaves ``eps = ln((1 + xi) / -xi)`` with fewer than
#: about three correct digits of ``1 + xi`` or ``xi`` in double precision: the law is then
#: computed from rounding noise (the trace reports it as a numerical failure, not a pass).
XI_RESOLUTION = 1e-13
#: The largest ``|eps|`` the law reaches before that: ``ln((1 - 1e-13) / 1e-13) = 29.93``.
EPS_RESOLVABLE = math.log((1.0 - XI_RESOLUTION) / XI_RESOLUTION)

#: rho_max = max(0, rho0) + RHO_MAX_FRACTION * (rho_opt - max(0, rho0)) when "auto"
RHO_MAX_FRACTION = 0.97
#: rho_max = (1 + ABOVE_FRACTION) rho_opt when "auto" under the rule "above"
ABOVE_FRACTION = 0.25
#: ``rho_max`` within ``OPTIMUM_TOL max(1, |rho_opt|)`` of rho_opt is refused: rho_opt is a
#: value rho attains (a lower bound of ``sup rho`` within the optimiser's gap,
#: docs/rho-opt.md), so neither side of the optimum can be told apart there
OPTIMUM_TOL = 1e-6
#: r = R_FRACTION * min(rho_max, rho_opt) when "auto"
R_FRACTION = 0.5
#: t* = a + T_STAR_FRACTION * (b - a) for F[a,b] when "auto" (G always uses t* = a)
T_STAR_FRACTION = 0.8


def design(op: str, a: float, b: float, *, start: float, rho0: float | None, rho_opt: float,
           choices: FunnelChoices, where: str = "funnel") -> Design:
    """Choose and check the funnel of ``F[a,b] psi`` or ``G[a,b] psi`` (paper (6) to (11)).

    Parameters
    ----------
    op : {"F", "G"}
    a, b : float
        The operator's interval in absolute time.
    start : float
        Time the phase starts (the funnel's ``t = 0``); ``a``, ``b`` and ``t_star`` are
        absolute and converted to phase time here.
    rho0 : float or None
        ``rho^psi(x)`` at the phase's initial state; ``None`` when that state is not known
        yet (a later phase, designed at its switching time): then only the conditions that
        do not depend on it are checked and ``Design.funnel`` is ``None``.
    rho_opt : float
        ``sup rho^psi``.
    choices : FunnelChoices
    where : str
        Prefix for error messages (``"controller.phase[1]"``).

    Raises
    ------
    FunnelError
        Naming the condition of the paper that fails and the values involved.
    """
    notes: list[str] = []
    low = max(0.0, rho0) if rho0 is not None else 0.0
    if not rho_opt > 0:
        raise FunnelError(f"{where}: rho_opt = {rho_opt:.6g} <= 0, so no state satisfies psi (Assumption 3)")
    t_abs = _t_star(op, a, b, start, choices, where, notes)
    t_star = t_abs - start
    if rho0 is None and choices.rho_max == AUTO:
        notes.append("rho_max, r, gamma0, gamma_inf and l: auto, chosen from the state at the switching time")
        return Design(None, math.nan, t_abs, tuple(notes))
    rho_max = _rho_max(low, rho_opt, choices, where, notes)
    chi = rho_opt - rho_max  # below: the largest chi that (7) allows; above: minus the height over the optimum
    r = _r(rho_max, rho_opt, choices, where, notes)
    if rho0 is None:
        return Design(None, chi, t_abs, tuple(notes))
    if t_star == 0 and not rho0 > r:
        raise FunnelError(f"{where}: t_star is the phase start, so rho(x0) = {rho0:.6g} must exceed r = {r:g} "
                          "(the paper's condition after (11)); choose a later t_star or a smaller r")
    gamma0 = _gamma0(rho_max, r, rho0, t_star, choices, where, notes)
    gamma_inf = _gamma_inf(rho_max, r, rho_opt, gamma0, choices, where, notes)
    decay = _decay(rho_max, r, gamma0, gamma_inf, t_star, choices, where, notes)
    return Design(Funnel(rho_max, r, gamma0, gamma_inf, decay, t_star), chi, t_abs, tuple(notes))


def _t_star(op: str, a: float, b: float, start: float, choices: FunnelChoices, where: str, notes: list[str]) -> float:
    """Condition (6): the absolute time ``t*`` by which the funnel reaches ``r``."""
    if choices.t_star == AUTO:
        t_abs = a if op == "G" else max(a + T_STAR_FRACTION * (b - a), min(start, b))
        notes.append(f"t_star = {t_abs:.6g} (auto: {'a for G' if op == 'G' else f'a + {T_STAR_FRACTION} (b - a) for F'})")
    else:
        t_abs = float(choices.t_star)
    if op == "G" and t_abs != a:
        raise FunnelError(f"{where}: t_star = {t_abs:g} but condition (6) needs t_star = a = {a:g} for G[{a:g},{b:g}]")
    if op == "F" and not (a <= t_abs <= b):
        raise FunnelError(f"{where}: t_star = {t_abs:g} lies outside [a, b] = [{a:g}, {b:g}] (condition (6))")
    if t_abs - start < 0:
        raise FunnelError(f"{where}: t_star = {t_abs:g} comes before the phase starts at t = {start:g}; "
                          "the previous phase ends too late for this one")
    return t_abs


def _rho_max(low: float, rho_opt: float, choices: FunnelChoices, where: str, notes: list[str]) -> float:
    """Condition (7): ``rho_max`` below rho_opt (the paper's) or above it (the upper edge out
    of reach); ``low = max(0, rho(x0))``."""
    if choices.rho_max == AUTO and choices.side == "above":
        rho_max = (1.0 + ABOVE_FRACTION) * rho_opt
        notes.append(f"rho_max = {rho_max:.6g} (auto: (1 + {ABOVE_FRACTION}) rho_opt, above the optimum, so rho "
                     "never reaches the upper edge; docs/funnel-above-optimum.md)")
    elif choices.rho_max == AUTO:
        if not rho_opt > low:
            raise FunnelError(f"{where}: rho_opt = {rho_opt:.6g} <= max(0, rho(x0)) = {low:.6g}, so condition (7) "
                              "leaves no room below the optimum: the state already attains it; choose rho_max above "
                              f"rho_opt (docs/funnel-above-optimum.md)")
        rho_max = low + RHO_MAX_FRACTION * (rho_opt - low)
        notes.append(f"rho_max = {rho_max:.6g} (auto: max(0, rho0) + {RHO_MAX_FRACTION} (rho_opt - max(0, rho0)))")
    else:
        rho_max = float(choices.rho_max)
    tol = OPTIMUM_TOL * max(1.0, abs(rho_opt))
    if not (rho_max > low and (rho_max < rho_opt or rho_max >= rho_opt + tol)):
        raise FunnelError(
            f"{where}: rho_max = {rho_max:.10g} is infeasible: condition (7) needs max(0, rho(x0)) = {low:.6g} "
            f"< rho_max <= rho_opt - chi < rho_opt = {rho_opt:.6g}, or rho_max >= rho_opt + {tol:.3g} (above the "
            "optimum, docs/funnel-above-optimum.md); choose rho_max in one of those ranges")
    return rho_max


def _r(rho_max: float, rho_opt: float, choices: FunnelChoices, where: str, notes: list[str]) -> float:
    """Condition (8): the level ``r`` the funnel's lower edge reaches by ``t*``."""
    if choices.r == AUTO:
        r = R_FRACTION * min(rho_max, rho_opt)
        notes.append(f"r = {r:.6g} (auto: {R_FRACTION} min(rho_max, rho_opt))")
    else:
        r = float(choices.r)
    if not (0 < r < rho_max):
        raise FunnelError(f"{where}: r = {r:g} must lie in (0, rho_max) = (0, {rho_max:g}) (condition (8))")
    return r


def _gamma0(rho_max: float, r: float, rho0: float, t_star: float, choices: FunnelChoices, where: str,
            notes: list[str]) -> float:
    """Condition (9): the funnel's initial width, from ``gamma0`` or ``xi0``."""
    e0 = rho_max - rho0
    if choices.xi0 != AUTO:
        xi0 = float(choices.xi0)
        if choices.gamma0 != AUTO:
            raise FunnelError(f"{where}: give gamma0 or xi0, not both (xi0 = {xi0:g} sets gamma0 = (rho_max - rho0) / -xi0)")
        if not -1.0 < xi0 < 0.0:
            raise FunnelError(f"{where}: xi0 = {xi0:g} must lie in (-1, 0), the funnel's inside (condition (9))")
        gamma0 = e0 / -xi0
        notes.append(f"gamma0 = {gamma0:.6g} (from xi0 = {xi0:g}: the run starts at xi = {xi0:g}, "
                     f"eps = {math.log((1 + xi0) / -xi0):.4g})")
    elif choices.gamma0 == AUTO:
        gamma0 = 2.0 * e0 if t_star > 0 else min(2.0 * e0, rho_max - r)
        notes.append(f"gamma0 = {gamma0:.6g} (auto: 2 (rho_max - rho0), which starts at xi = -1/2 where eps = 0"
                     + ("" if t_star > 0 else ", capped at rho_max - r") + ")")
    else:
        gamma0 = float(choices.gamma0)
    if not gamma0 > e0:
        raise FunnelError(f"{where}: gamma0 = {gamma0:g} must exceed rho_max - rho(x0) = {e0:.6g} (condition (9)), "
                          "or the initial state starts outside the funnel")
    if t_star == 0 and gamma0 > rho_max - r:
        raise FunnelError(f"{where}: with t_star = 0, gamma0 = {gamma0:g} must be <= rho_max - r = {rho_max - r:g} (condition (9))")
    return gamma0


def _gamma_inf(rho_max: float, r: float, rho_opt: float, gamma0: float, choices: FunnelChoices, where: str,
               notes: list[str]) -> float:
    """Condition (10): the funnel's final width."""
    cap = min(gamma0, rho_max - r)
    # above the optimum the lower edge must end below it (gamma_inf > rho_max - rho_opt), where
    # grad rho is bounded away from zero; below it any gamma_inf > 0 keeps it there
    floor = max(0.0, rho_max - rho_opt)
    if not cap > floor:
        raise FunnelError(f"{where}: rho_max = {rho_max:g} is {floor:g} above rho_opt, so gamma_inf must exceed {floor:g} "
                          f"(the lower edge must end below the optimum), but condition (10) caps it at min(gamma0, "
                          f"rho_max - r) = {cap:g}; choose a smaller rho_max or r, or a larger gamma0")
    if choices.gamma_inf == AUTO:
        gamma_inf = 0.5 * (floor + cap)
        notes.append(f"gamma_inf = {gamma_inf:.6g} (auto: " + ("half of min(gamma0, rho_max - r))" if floor == 0 else
                     "midway between rho_max - rho_opt and min(gamma0, rho_max - r))"))
    else:
        gamma_inf = float(choices.gamma_inf)
    if not (floor < gamma_inf <= cap):
        raise FunnelError(f"{where}: gamma_inf = {gamma_inf:g} must lie in (" + ("0" if floor == 0 else "rho_max - rho_opt")
                          + f", min(gamma0, rho_max - r)] = ({floor:g}, {cap:g}] (condition (10)"
                          + ("" if floor == 0 else "; above the optimum the lower edge must end below it") + ")")
    return gamma_inf


def _decay(rho_max: float, r: float, gamma0: float, gamma_inf: float, t_star: float, choices: FunnelChoices,
           where: str, notes: list[str]) -> float:
    """Condition (11): the decay rate ``l`` that puts the lower edge at ``r`` by ``t*``."""
    needs_decay = rho_max - gamma0 < r
    if needs_decay:
        if gamma_inf >= rho_max - r:
            raise FunnelError(
                f"{where}: gamma_inf = {gamma_inf:g} equals rho_max - r, so condition (11) gives l = inf "
                "(the funnel can never reach r in finite time); choose gamma_inf < rho_max - r")
        if t_star == 0:
            raise FunnelError(f"{where}: rho_max - gamma0 < r at t_star = 0; condition (9) is violated")
        l_min = -math.log((rho_max - r - gamma_inf) / (gamma0 - gamma_inf)) / t_star
    else:
        l_min = 0.0
    if choices.decay == AUTO:
        decay = l_min
        notes.append(f"decay l = {decay:.6g} (auto: " + ("the value of (11), which puts the funnel's lower edge at r at t_star"
                                                          if needs_decay else "0, allowed since rho_max - gamma0 >= r") + ")")
    else:
        decay = float(choices.decay)
        # (11) prints an equality; any larger l makes gamma(t*) smaller still, so the
        # guarantee gamma(t*) <= rho_max - r holds for every l >= the printed value.
        if not (decay >= l_min * (1 - 1e-12) and decay >= 0):
            raise FunnelError(f"{where}: decay l = {decay:g} is below {l_min:.6g}, the value condition (11) requires "
                              "for the funnel to reach r by t_star")
    return decay
