"""Checks of any plant model's enclosures and derivatives: :func:`check_plant`.

Every certificate rests on a plant's enclosures of ``f``, ``g``, ``dg/dx`` and of the
velocity ``f + g u`` over boxes, and on its Jacobians.  A hand-written model
(a subclass of :class:`~stlverify.control.plants.Plant`) can get one bound wrong and void
every certificate silently; :func:`check_plant` gives it the scrutiny the built-in and the
generated models get in stlverify's own tests:

* **containment**: on random boxes (small and large, around random centres), the model's
  enclosures contain the exact values at the box's corners, centre and random points.
  "Exact" is the oracle's: python-flint's arb balls of the model's own expressions for an
  :class:`~stlverify.control.expression_plant.ExpressionPlant` (correctly rounded, with a certified
  radius), else the model's float point methods (``f``, ``g``, ``dg_dx``, ``jac_f``) with a
  slack of a few ulps of their terms for their own rounding;
* **derivatives**: ``dg_dx`` and ``jac_f`` against central differences of ``g`` and ``f``,
  with the differences' truncation and rounding error estimated from two step sizes;
* **velocity**: ``enclose_velocity(box, u)`` contains ``f(x) + g(x) u`` at the points;
* **Assumption 1**: ``gram_lambda_min()`` is at most ``lambda_min(g g^T)`` at the points.

It raises :class:`PlantCheckFailure` with the first violation found (what, where, by how
much) and returns a :class:`PlantReport` of what it checked otherwise.  The pytest helper is
a plain call: ``check_plant(MyPlant())`` inside a test.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np
from numpy.typing import NDArray

from ..control.plants import Plant, Stack
from ..control.expression_plant import ExpressionPlant
from ..core.errors import DomainError, PlantCheckFailure
from ..core.intervals import Interval
from ..core.validation import check_count

__all__ = ["check_plant", "PlantReport"]

Array = NDArray[np.float64]


@dataclass
class PlantReport:
    """What :func:`check_plant` checked: boxes, points, and the worst margins seen (how far
    inside its enclosure the closest value lay, relative to the enclosure's width; derivative
    errors relative to the value)."""

    plant: str
    oracle: str
    boxes: int = 0
    points: int = 0
    values_checked: int = 0
    worst: dict[str, float] = field(default_factory=dict)


def _arb_oracle(plant: Plant) -> Callable[[Array], tuple[list[Any], list[list[Any]]]] | None:
    """``x -> (f, g)`` as arb balls, for a plant made of expression agents (else None)."""
    agents = plant.agents if isinstance(plant, Stack) else (plant,)
    if not all(isinstance(a, ExpressionPlant) for a in agents):
        return None
    try:
        import flint

        from .oracles import ARB_BITS, arb_backend
    except ImportError:  # python-flint is in the test extra: the model's own floats then
        return None
    from ..symbolic import tree as ex

    backend = arb_backend()

    def oracle(x: Array) -> tuple[list[Any], list[list[Any]]]:
        f: list[Any] = []
        g = [[flint.arb(0)] * plant.m for _ in range(plant.n)]
        o = u = 0
        with flint.ctx.workprec(ARB_BITS):
            for a in agents:
                xa = [flint.arb(float(v)) for v in x[o:o + a.n]]
                f += [ex.evaluate(t, xa, backend) for t in a.f_exprs]
                for i, row in enumerate(a.g_exprs):
                    for j, t in enumerate(row):
                        g[o + i][u + j] = ex.evaluate(t, xa, backend)
                o, u = o + a.n, u + a.m
        return f, g

    return oracle


def _inside(lo: float, hi: float, value: Any) -> float:
    """How far inside ``[lo, hi]`` an arb ball or float lies, relative to the width; negative
    outside (an arb ball is compared exactly, :func:`stlverify.testing.oracles.within`)."""
    width = max(hi - lo, 1e-300)
    if hasattr(value, "lower"):
        from .oracles import within

        if not within(lo, hi, value):
            return -1.0
        v = float(value.mid())
    else:
        v = float(value)
    return min(v - lo, hi - v) / width


def check_plant(plant: Plant, *, boxes: int = 200, seed: int = 0, scale: float | None = None,
                centre: Array | None = None) -> PlantReport:
    """Check a plant model's enclosures and derivatives (module doc).

    Parameters
    ----------
    plant : Plant
        The model, built-in, generated or hand-written.
    boxes : int
        Random boxes to check (each with its corners, centre and random points).
    seed : int
        The random generator's seed: the check is reproducible.
    scale : float, optional
        The spread of the boxes' centres (default: the plant's domain where it is bounded,
        else 3 around ``centre``).
    centre : ndarray, shape (n,), optional
        Where the boxes are centred on average (default the domain's centre, else 0).

    Returns
    -------
    PlantReport
        What was checked, and the worst margins.

    Raises
    ------
    PlantCheckFailure
        At the first enclosure that misses a value or derivative that disagrees.
    """
    check_count("boxes", boxes)
    rng = np.random.default_rng(seed)
    n, m = plant.n, plant.m
    oracle = _arb_oracle(plant)
    report = PlantReport(plant.describe(), "arb" if oracle is not None else "float")
    dom = plant.domain
    lo_d, hi_d = dom if dom is not None else (np.full(n, -np.inf), np.full(n, np.inf))
    base = np.asarray(centre, dtype=float) if centre is not None else np.where(
        np.isfinite(lo_d) & np.isfinite(hi_d), 0.5 * (np.nan_to_num(lo_d) + np.nan_to_num(hi_d)), 0.0)
    spread = np.where(np.isfinite(lo_d) & np.isfinite(hi_d), 0.5 * (np.nan_to_num(hi_d) - np.nan_to_num(lo_d)),
                      3.0 if scale is None else scale)

    def note(key: str, v: float) -> None:
        report.worst[key] = min(report.worst.get(key, math.inf), v)

    for _ in range(boxes):
        c = base + spread * rng.uniform(-1, 1, n)
        r = spread * 10.0 ** rng.uniform(-6, -1, n)
        lo, hi = np.maximum(c - r, lo_d), np.minimum(c + r, hi_d)
        box = Interval(lo, hi)
        try:
            g_enc, dg_enc = plant.enclose_g_dg(box)
            f_enc = plant.enclose_f(box)
        except DomainError:
            continue
        report.boxes += 1
        u = rng.normal(0.0, 1.0, m)
        try:
            v_enc = plant.enclose_velocity(box, u)
        except DomainError:
            continue
        corners = np.array([[lo[j] if (k >> j) & 1 else hi[j] for j in range(n)] for k in range(min(2 ** n, 8))])
        points = np.vstack([corners, 0.5 * (lo + hi), lo + (hi - lo) * rng.uniform(0, 1, (4, n))])
        for x in points:
            report.points += 1
            _check_point(plant, oracle, x, u, f_enc, g_enc, dg_enc, v_enc, report, note)
    return report


def _check_point(plant: Plant, oracle: Any, x: Array, u: Array, f_enc: Interval, g_enc: Interval, dg_enc: Interval,
                 v_enc: Interval, report: PlantReport, note: Callable[[str, float], None]) -> None:
    n, m = plant.n, plant.m
    g, f, dg, jf = plant.g(x), plant.f(x), plant.dg_dx(x), plant.jac_f(x)
    eps = float(np.finfo(float).eps)
    if oracle is not None:
        f_ex, g_ex = oracle(x)
    else:  # the model's own floats, with a slack of a few ulps of their size for their rounding
        f_ex = list(f)
        g_ex = [list(r) for r in g]
    slack = 16 * eps

    def contained(what: str, enc: Interval, idx: tuple[int, ...], value: Any) -> None:
        lo, hi = float(enc.lo[idx]), float(enc.hi[idx])
        if oracle is None:
            mag = abs(float(value)) + 1e-300
            lo, hi = lo - slack * mag, hi + slack * mag
        margin = _inside(lo, hi, value)
        report.values_checked += 1
        note(what, margin)
        if margin < 0:
            raise PlantCheckFailure(f"{plant.describe()}: the enclosure [{lo!r}, {hi!r}] of {what}{list(idx)} over "
                                    f"a box misses its value {value} at x = {x.tolist()}")

    for i in range(n):
        contained("f", f_enc, (i,), f_ex[i])
        for j in range(m):
            contained("g", g_enc, (i, j), g_ex[i][j])
        vel = f[i] + float(np.dot(g[i], u))
        mag = abs(f[i]) + float(np.dot(np.abs(g[i]), np.abs(u)))
        lo, hi = float(v_enc.lo[i]), float(v_enc.hi[i])
        tol = (4 * m + 16) * eps * mag + 1e-300
        if not (lo - tol <= vel <= hi + tol):
            raise PlantCheckFailure(f"{plant.describe()}: the velocity enclosure [{lo!r}, {hi!r}] of coordinate {i} "
                                    f"misses f + g u = {vel!r} at x = {x.tolist()}, u = {u.tolist()}")
    for i in range(n):
        for j in range(m):
            for k in range(n):
                lo, hi = float(dg_enc.lo[i, j, k]), float(dg_enc.hi[i, j, k])
                mag = abs(dg[i, j, k]) + 1e-300
                if not (lo - slack * mag <= dg[i, j, k] <= hi + slack * mag):
                    raise PlantCheckFailure(f"{plant.describe()}: the enclosure [{lo!r}, {hi!r}] of dg/dx[{i}, {j}, {k}] "
                                            f"misses the model's own dg_dx = {dg[i, j, k]!r} at x = {x.tolist()}")
    _check_differences(plant, x, g, f, dg, jf, note)
    lam = float(plant.gram_lambda_min())
    if g.shape[1] >= g.shape[0]:
        here = float(np.linalg.eigvalsh(g @ g.T).min())
        if lam > here * (1 + 1e-9) + 1e-15:
            raise PlantCheckFailure(f"{plant.describe()}: gram_lambda_min() = {lam!r} exceeds lambda_min(g g^T) = "
                                    f"{here!r} at x = {x.tolist()}")


def _check_differences(plant: Plant, x: Array, g: Array, f: Array, dg: Array, jf: Array,
                       note: Callable[[str, float], None]) -> None:
    """``dg_dx`` and ``jac_f`` against central differences at two steps: the error of the
    difference at step ``h`` is estimated by its change from ``2 h`` (Richardson), and a
    derivative that differs by much more than that estimate is wrong."""
    n = plant.n
    for k in range(n):
        h = 1e-5 * max(1.0, abs(x[k]))
        steps = {}
        for s in (h, 2 * h):
            e = np.zeros(n)
            e[k] = s
            try:
                steps[s] = ((plant.g(x + e) - plant.g(x - e)) / (2 * s), (plant.f(x + e) - plant.f(x - e)) / (2 * s))
            except DomainError:
                return
        (gd1, fd1), (gd2, fd2) = steps[h], steps[2 * h]
        for name, d1, d2, exact in (("dg/dx", gd1, gd2, dg[:, :, k]), ("df/dx", fd1, fd2, jf[:, k])):
            err = np.abs(d1 - d2) + 1e-7 * (np.abs(d1) + 1e-8)
            bad = np.abs(d1 - exact) > 50 * err + 1e-6 * np.abs(exact) + 1e-9
            if np.any(np.isfinite(d1) & bad):
                idx = np.unravel_index(int(np.argmax(np.where(bad, np.abs(d1 - exact), -1))), bad.shape)
                raise PlantCheckFailure(f"{plant.describe()}: {name}{list(idx)} [column {k}] = {exact[idx]!r} at "
                                        f"x = {x.tolist()}, but central differences give {d1[idx]!r}")
            note(name, -float(np.max(np.abs(d1 - exact) / (np.abs(exact) + 1e-12))))
