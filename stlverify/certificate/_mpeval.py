"""The control law evaluated in mpmath at high precision, as an exact reference.

Used by :mod:`stlverify.certificate.recheck` to re-evaluate the few samples that come within
floating-point error of a certified bound: near ``xi = -1/2`` (where ``eps`` is tiny) the
double-precision ``u`` has a relative error of 1e-7 or more, which is not a fault of the
bound.  Every formula here restates the maths directly, independently of the numpy code.
"""

from __future__ import annotations

from functools import singledispatch
from typing import Any

import mpmath
import numpy as np

from ..control.law import PhaseLaw
from ..control.plants import LinearDrift, Omnidirectional, Plant, SingleIntegrator, Stack, Unicycle
from ..control.expression_plant import ExpressionPlant
from ..logic.predicates import Affine, Ball, Band, ExprPredicate, Predicate, SquaredBall
from ..symbolic import tree as ex

__all__ = ["u_exact", "du_exact", "u_exact_mp", "rho_exact", "xi_exact"]

DPS = 40


def _y(p: Predicate, x: list[Any]) -> list[Any]:
    m, c = p.expr.matrix, p.expr.shift
    return [mpmath.fsum(mpmath.mpf(float(m[k, j])) * x[j] for j in range(len(x)) if m[k, j] != 0.0)
            + mpmath.mpf(float(c[k])) for k in range(len(c))]


def _h_grad(p: Predicate, x: list[Any]) -> tuple[Any, list[Any]]:
    y = _y(p, x)
    m = p.expr.matrix
    n = len(x)
    if isinstance(p, Affine):
        dy = [mpmath.mpf(1)]
        h = y[0]
    elif isinstance(p, Ball):
        nrm = mpmath.sqrt(mpmath.fsum(v * v for v in y))
        h = mpmath.mpf(p.radius) - nrm
        dy = [-v / nrm if nrm != 0 else mpmath.mpf(0) for v in y]
    elif isinstance(p, SquaredBall):
        h = mpmath.mpf(p.radius_sq) - mpmath.fsum(v * v for v in y)
        dy = [-2 * v for v in y]
    elif isinstance(p, Band):
        h = mpmath.mpf(p.radius) - abs(y[0])
        dy = [-mpmath.sign(y[0])]
    elif isinstance(p, ExprPredicate):  # the tree itself; its gradient by mpmath's differentiation at this precision
        backend = ex.mpmath_backend()
        idx = p.expr.indices

        def h_of(*ys: Any) -> Any:
            return ex.evaluate(p.h, dict(zip(idx, ys)), backend)

        h = h_of(*y)
        dy = [mpmath.diff(h_of, y, tuple(int(k == j) for k in range(len(y)))) for j in range(len(y))]
    else:  # pragma: no cover - every kind is listed above
        raise TypeError(type(p).__name__)
    grad = [mpmath.fsum(mpmath.mpf(float(m[k, j])) * dy[k] for k in range(len(dy))) for j in range(n)]
    return h, grad


@singledispatch
def _g(plant: Plant, x: list[Any]) -> Any:
    raise TypeError(f"no exact form for {type(plant).__name__}")  # pragma: no cover


@_g.register
def _(plant: SingleIntegrator, x: list[Any]) -> Any:
    return mpmath.eye(plant.n)


@_g.register
def _(plant: LinearDrift, x: list[Any]) -> Any:
    return mpmath.matrix(plant.B.tolist())


def _rot(th: Any) -> Any:
    c, s = mpmath.cos(th), mpmath.sin(th)
    return mpmath.matrix([[c, -s, 0], [s, c, 0], [0, 0, 1]])


@_g.register
def _(plant: Omnidirectional, x: list[Any]) -> Any:
    return _rot(x[2]) * mpmath.matrix(plant.base.tolist())


@_g.register
def _(plant: Unicycle, x: list[Any]) -> Any:
    return mpmath.matrix([[mpmath.cos(x[2]), 0], [mpmath.sin(x[2]), 0], [0, 1]])


@_g.register
def _(plant: ExpressionPlant, x: list[Any]) -> Any:
    backend = ex.mpmath_backend()
    return mpmath.matrix([[ex.evaluate(e, x, backend) for e in row] for row in plant.g_exprs])


@_g.register
def _(plant: Stack, x: list[Any]) -> Any:
    out = mpmath.zeros(plant.n, plant.m)
    i = k = 0
    for a in plant.agents:
        blk = _g(a, x[i:i + a.n])
        for r in range(a.n):
            for c in range(a.m):
                out[i + r, k + c] = blk[r, c]
        i, k = i + a.n, k + a.m
    return out


def rho_exact(law: PhaseLaw, x: list[Any]) -> tuple[Any, list[Any]]:
    """``rho`` and ``grad rho`` at ``x`` (a list of mpf), in the current mpmath precision.

    Parameters
    ----------
    law : PhaseLaw
        The law whose smooth robustness ``rho`` (its predicates and soft-min ``eta``) is evaluated.
    x : list of mpf, length n
        The state.

    Returns
    -------
    rho : mpf
    grad : list of mpf, length n
    """
    eta = mpmath.mpf(law.rho.eta)
    hs, gs = zip(*(_h_grad(p, x) for p in law.rho.leaves))
    hmin = min(hs)
    e = [mpmath.exp(-eta * (h - hmin)) for h in hs]
    s = mpmath.fsum(e)
    rho = hmin - mpmath.log(s) / eta
    w = [v / s for v in e]
    return rho, [mpmath.fsum(w[i] * gs[i][j] for i in range(len(w))) for j in range(len(x))]


def xi_exact(law: PhaseLaw, x: list[Any], t: Any) -> Any:
    """``xi = (rho - rho_max) / gamma`` at ``(x, t)`` as an mpf, in the current mpmath precision.

    It is returned as computed, also outside the funnel (where it is not in (-1, 0)).

    Parameters
    ----------
    law : PhaseLaw
        The law whose ``rho`` and funnel (``rho_max``, ``gamma``) are evaluated.
    x : list of mpf, length n
        The state.
    t : mpf
        Absolute time, in seconds; the funnel's clock starts at ``law.start``.
    """
    f = law.funnel
    rho, _ = rho_exact(law, x)
    tau = t - mpmath.mpf(law.start)
    gamma = (mpmath.mpf(f.gamma0) - mpmath.mpf(f.gamma_inf)) * mpmath.exp(-mpmath.mpf(f.decay) * tau) \
        + mpmath.mpf(f.gamma_inf)
    return (rho - mpmath.mpf(f.rho_max)) / gamma


def u_exact_mp(law: PhaseLaw, x: list[Any], t: Any) -> list[Any]:
    """``u`` at ``(x, t)`` as mpf values (NaN outside the funnel).

    Evaluated in the current mpmath precision (:func:`u_exact` sets it to ``DPS`` digits).

    Parameters
    ----------
    law : PhaseLaw
        The law ``u = -eps(xi) K g(x)^T grad rho(x)``.
    x : list of mpf, length n
        The state.
    t : mpf
        Absolute time, in seconds.

    Returns
    -------
    list of mpf, length m
    """
    _, grad = rho_exact(law, x)
    xi = xi_exact(law, x, t)
    if not -1 < xi < 0:
        return [mpmath.nan] * law.plant.m
    eps = mpmath.log((1 + xi) / (-xi))
    g = _g(law.plant, x)
    m = law.plant.m
    v = [mpmath.fsum(g[i, ll] * grad[i] for i in range(len(x))) for ll in range(m)]
    return [-eps * mpmath.fsum(mpmath.mpf(float(law.gain[k, ll])) * v[ll] for ll in range(m)) for k in range(m)]


def u_exact(law: PhaseLaw, z: np.ndarray) -> np.ndarray:
    """``u`` at ``z = (x, t)`` computed with ``DPS`` significant digits, rounded to double.

    Parameters
    ----------
    law : PhaseLaw
        The law to evaluate.
    z : ndarray, shape (n + 1,)
        The state followed by the absolute time in seconds.

    Returns
    -------
    ndarray, shape (m,)
        NaN in every entry outside the funnel.
    """
    with mpmath.workdps(DPS):
        x = [mpmath.mpf(float(v)) for v in z[:-1]]
        t = mpmath.mpf(float(z[-1]))
        return np.array([float(v) for v in u_exact_mp(law, x, t)])


def du_exact(law: PhaseLaw, za: np.ndarray, zb: np.ndarray) -> np.ndarray:
    """``|u(za) - u(zb)|`` with the difference taken in ``DPS`` digits before rounding.

    Rounding each ``u`` to double first would cost ``1e-16 |u|`` of each, which on a box
    1e-11 wide is a relative error of 1e-7 in the difference.

    Parameters
    ----------
    law : PhaseLaw
        The law to evaluate.
    za, zb : ndarray, shape (n + 1,)
        The two points ``(x, t)``: the state followed by the absolute time in seconds.

    Returns
    -------
    ndarray, shape (m,)
        Per input; NaN where either point is outside the funnel.
    """
    with mpmath.workdps(DPS):
        def at(z: np.ndarray) -> list[Any]:
            return u_exact_mp(law, [mpmath.mpf(float(v)) for v in z[:-1]], mpmath.mpf(float(z[-1])))
        return np.array([float(abs(a - b)) for a, b in zip(at(za), at(zb))])
