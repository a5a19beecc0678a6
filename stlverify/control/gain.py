"""The gain matrix ``K`` of the law ``u = -eps(xi) K g(x)^T grad rho(x)``.

A spec's ``controller.gain`` is a number (``K = k I``, the paper's law scaled), one number
per input (a diagonal ``K``), a symmetric positive definite matrix, or ``{ balanced = c }``
(:func:`balanced_gain`, designed per phase at its design state).  :func:`gain_matrix`
validates the first three, :class:`Balanced` records the fourth.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..core.errors import SpecError
from .plants import Plant
from ..logic.semantics import SoftMin

__all__ = ["Balanced", "EPS_FOLLOW", "balanced_gain", "follow_factor", "gain_json", "gain_matrix", "gain_text"]


@dataclass(frozen=True, slots=True)
class Balanced:
    """The balanced gain (:func:`balanced_gain`) with rho-space rate ``scale`` per component."""

    scale: float


def gain_matrix(value: object, m: int, *, where: str = "gain") -> NDArray[np.float64]:
    """The gain matrix ``K`` (m, m) a value stands for, validated.

    A number ``k > 0`` is ``k I``; ``m`` positive numbers are ``diag(k_1, ..., k_m)``; an
    ``m x m`` matrix must be symmetric positive definite.  Raises :class:`SpecError`
    naming ``where``, the value and the fix.

    Parameters
    ----------
    value : float, array_like of shape (m,) or (m, m)
        The gain as given: a number (not a bool), one number per input, or a matrix (nested
        sequences or an ndarray).
    m : int
        The plant's number of inputs.
    where : str
        Prefix for error messages (``"spec.toml: controller.gain"``).

    Returns
    -------
    ndarray, shape (m, m)
        ``K``, a new array.
    """
    if isinstance(value, bool):
        raise SpecError(f"{where}: expected a number, {m} numbers or an {m} x {m} matrix, got {value!r}")
    if isinstance(value, (int, float, np.floating, np.integer)):
        k = float(value)
        if not (math.isfinite(k) and k > 0):
            raise SpecError(f"{where}: a scalar gain must be a finite number > 0, got {value!r}")
        return k * np.eye(m)
    try:
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise SpecError(f"{where}: expected a number, {m} numbers or an {m} x {m} matrix, got {value!r}") from None
    if a.ndim == 1:
        if a.shape != (m,) or not (np.all(np.isfinite(a)) and np.all(a > 0)):
            raise SpecError(f"{where}: one gain per input needs {m} finite numbers > 0 (the plant has {m} inputs), "
                            f"got {np.asarray(value).tolist()!r}")
        return np.diag(a)
    if a.shape != (m, m) or not np.all(np.isfinite(a)):
        raise SpecError(f"{where}: a gain matrix must be {m} x {m} (the plant has {m} inputs) with finite entries, "
                        f"got shape {' x '.join(map(str, a.shape))}")
    if not np.array_equal(a, a.T):
        i, j = np.unravel_index(int(np.argmax(np.abs(a - a.T))), a.shape)
        raise SpecError(f"{where}: the gain matrix must be symmetric, but entry ({i + 1}, {j + 1}) = {float(a[i, j])!r} "
                        f"differs from ({j + 1}, {i + 1}) = {float(a[j, i])!r}")
    lam = float(np.linalg.eigvalsh(a).min())
    if not lam > 1e-12 * float(np.abs(a).max()):
        raise SpecError(f"{where}: the gain matrix must be positive definite, but its smallest eigenvalue is {lam:.6g}; "
                        "a K that is not positive definite can push rho the wrong way (rho' contains "
                        "-eps grad rho^T g K g^T grad rho)")
    return a.copy()


#: a component's gradient scale is floored at this fraction of its Lipschitz scale, so one
#: that the predicates barely see at the design state does not get an unbounded metric
SCALE_FLOOR = 0.1


def balanced_gain(plant: Plant, rho: SoftMin, x: ArrayLike, scale: float) -> NDArray[np.float64]:
    """The gain that gives every state component the same closed-loop rate in rho at ``x``.

    Component ``j`` gets the metric ``p_j = scale / s_j^2`` with ``s_j`` the largest
    ``|d h_i / d x_j|`` of a predicate of ``rho`` at the design state ``x``, floored at
    :data:`SCALE_FLOOR` times the largest
    :meth:`~stlverify.logic.predicates.Predicate.gradient_scale` (``s_j = 1`` where no predicate
    depends on ``x_j``), and ``K`` is the constant gain with ``g(x) K g(x)^T = diag(p)`` at
    ``x`` (:meth:`~stlverify.control.plants.Plant.balanced_gain`).  There the closed loop moves
    ``x_j' = -eps p_j d rho/dx_j``, so each component contributes ``scale (d_j rho / s_j)^2``
    to ``-rho' / eps``: the predicates' units (degrees against metres) and the geometry at
    the start no longer decide which mode is stiff.

    Parameters
    ----------
    plant : Plant
        The plant; its :meth:`~stlverify.control.plants.Plant.balanced_gain` solves for ``K``
        (and raises :class:`PlantError` if the model is not fully actuated at ``x``).
    rho : SoftMin
        Smooth robustness of the phase's psi; its predicates' gradients set ``s_j``.
    x : array_like, shape (n,)
        The design state (the phase's state at its start).
    scale : float
        The rate ``c > 0`` of ``{ balanced = c }`` (:attr:`Balanced.scale`).

    Returns
    -------
    ndarray, shape (m, m)
        The symmetric positive definite gain ``K``.
    """
    xa = np.asarray(x, dtype=float)
    grad = np.max([np.abs(p.gradient(xa)) for p in rho.leaves], axis=0)
    lip = np.max([p.gradient_scale(xa) for p in rho.leaves], axis=0)
    s = np.maximum(grad, SCALE_FLOOR * lip)
    s = np.where(s > 0, s, 1.0)
    return plant.balanced_gain(float(scale) / s**2, xa)


#: the largest ``|eps|`` a balanced gain's law should need, at its design state, to move rho as
#: fast as the funnel's lower edge rises at the phase start; ``|eps| = 3`` is ``xi = -0.95``,
#: 5 % of the funnel's width above the lower edge (:func:`follow_factor`)
EPS_FOLLOW = 3.0


def follow_factor(plant: Plant, rho: SoftMin, funnel: object, gain: NDArray[np.float64], x: ArrayLike) -> float:
    """How much a balanced gain must grow (at least 1) for the law to follow the funnel.

    At the design state ``x`` the law moves rho at ``-eps c`` with ``c = grad rho^T g K g^T
    grad rho``; the funnel's lower edge rises at ``l (gamma0 - gamma_inf)`` at the start.
    ``eps`` grows as xi nears -1, so the law always catches up, but only at ``|eps| =
    eps_0 * (edge rate / law rate)``, and ``1 + xi`` shrinks as ``exp(-|eps|)``: a team's
    soft-min spreads grad rho over its many predicates, ``c`` falls as one over the team's
    size, and with 24 robots the law needed ``|eps| = 11.7`` (``1 + xi = 8e-6``).  The
    factor makes the law at ``|eps| = EPS_FOLLOW`` move rho as fast as the edge.  Any
    constant symmetric positive definite ``K`` keeps the paper's guarantees
    (docs/gain-matrix.md), so scaling it changes none of them.

    Parameters
    ----------
    plant : Plant
        The plant.
    rho : SoftMin
        The phase's smooth robustness.
    funnel : Funnel
        The phase's funnel (its ``gamma0``, ``gamma_inf`` and ``decay``).
    gain : ndarray, shape (m, m)
        The balanced gain at ``x``.
    x : array_like, shape (n,)
        The design state (the phase's state at its start, where the funnel's time is 0).

    Returns
    -------
    float
        ``max(1, edge rate / (EPS_FOLLOW c))``; 1 where the edge does not rise or ``c = 0``.
    """
    xa = np.asarray(x, dtype=float)
    b = plant.g(xa).T @ rho.gradient(xa)  # g^T grad rho, shape (m,)
    c = float(b @ gain @ b)
    edge = float(funnel.decay * (funnel.gamma0 - funnel.gamma_inf))  # type: ignore[attr-defined]
    if not (c > 0.0 and edge > 0.0):
        return 1.0
    return max(1.0, edge / (EPS_FOLLOW * c))


def gain_json(choice: float | NDArray[np.float64] | Balanced) -> object:
    """A spec's gain as JSON: the number, the matrix as rows, or ``{"balanced": c}``.

    Parameters
    ----------
    choice : float, ndarray of shape (m, m), or Balanced
        A spec's ``controller.gain`` (:class:`~stlverify.control.spec.ControllerSpec`): the
        scalar ``k``, the validated matrix ``K``, or the balanced-gain rate.
    """
    if isinstance(choice, Balanced):
        return {"balanced": choice.scale}
    if isinstance(choice, np.ndarray):
        return choice.tolist()
    return float(choice)


def gain_text(choice: float | NDArray[np.float64] | Balanced) -> str:
    """A spec's gain in words, for reports.

    Parameters
    ----------
    choice : float, ndarray of shape (m, m), or Balanced
        As for :func:`gain_json`.
    """
    if isinstance(choice, Balanced):
        return f"balanced (rate {choice.scale:g})"
    if isinstance(choice, np.ndarray):
        if np.count_nonzero(choice - np.diag(np.diag(choice))) == 0:
            return "diag(" + ", ".join(f"{v:g}" for v in np.diag(choice)) + ")"
        return f"K ({choice.shape[0]} x {choice.shape[1]} matrix)"
    return f"{float(choice):g}"
