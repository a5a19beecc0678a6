"""Hypothesis strategies that build valid objects by construction.

Formulas are built around a known feasible point ``x_star`` (every predicate holds there
with a margin), with a ball over the whole state first so Assumption 4.2 holds; funnels
are designed by :func:`stlverify.control.funnel.design` from a state drawn away from ``x_star``,
and the time is chosen by inverting ``gamma`` so the state lies inside the funnel.  What
is still filtered: an initial state that already attains ``rho_opt``, a near-zero affine
gradient, and perturbed states whose funnel window is empty.
"""

from __future__ import annotations

import contextlib
import functools
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Iterator

import numpy as np
from hypothesis import assume, strategies as st

from ..control.law import PhaseLaw
from ..control.convex import rho_opt
from ..logic.formula import AffineExpr, Always, And, Bounds, Eventually, Formula, Not, Or, StateSpace, Term, Until
from ..control.funnel import FunnelChoices, design
from ..control.gain import Balanced, balanced_gain
from ..control.plants import LinearDrift, Omnidirectional, Plant, SingleIntegrator
from ..logic.predicates import Affine, Ball, Band, SquaredBall
from ..logic.semantics import SoftMin

if TYPE_CHECKING:
    from .scenario import Scenario

__all__ = ["pin_draws", "pinned_draws", "plants", "formulas_around", "gains", "spec_gains", "LawCase", "law_cases", "noise_knots", "scenarios", "KINDS",
           "any_predicates", "any_formulas", "traces", "scalar_expr", "vector_expr", "X0_SPREAD", "initial_states",
           "noise_signals", "perturbed_params", "scenarios_of"]

def pin_draws() -> None:
    """Make what Hypothesis draws a function of the test, the strategy and the seed alone.

    Hypothesis (6.131 on) mixes into its draws the literals of every *local* module in
    ``sys.modules`` (its "local constants": code outside site-packages and the stdlib, test
    files excepted), rescanning whenever a module is added.  A derandomized run then draws
    one set of examples for a test run alone and another in the full run (where other tests
    have imported more of stlverify), an editable install draws differently from a wheel
    (whose modules are not local), and any edit to a number anywhere in the package (a
    figure's margin) moves every suite's ``ci`` examples.  A verification suite must not
    change what it checks when unrelated code changes, so stlverify's suites and ``check``
    draw with an empty local pool (Hypothesis's own constants still apply).  This replaces
    a private function of Hypothesis; ``tests/test_draws.py`` checks the effect itself
    (draws unchanged by loading a module of new literals), so a Hypothesis that renames it
    fails that test instead of silently drawing differently, and this warns.  The cost: the
    suites no longer try the package's own boundary values (``XI_GUARD``, ``EIGEN_COND_MAX``)
    as draws; the strategies draw edges of their own ranges, which Hypothesis still does.
    Process-wide: :func:`pinned_draws` must not overlap in two threads (nothing in stlverify
    draws from threads; pytest-xdist and check's workers are processes).
    """
    _pin(_providers())


def _pin(providers: Any) -> None:
    if providers is not None:
        providers._get_local_constants = _empty_pool
        providers.CONSTANTS_CACHE.cache.clear()  # permitted values computed from the old pool


@contextlib.contextmanager
def pinned_draws() -> Iterator[None]:
    """:func:`pin_draws` for the duration of a block, with Hypothesis's own pool restored
    after it (``stlverify check`` as a library call leaves the caller's tests as it found
    them)."""
    providers = _providers()
    if providers is None:  # pragma: no cover - see pin_draws
        yield
        return
    before = providers._get_local_constants
    _pin(providers)
    try:
        yield
    finally:
        providers._get_local_constants = before
        providers.CONSTANTS_CACHE.cache.clear()


def _providers() -> Any:
    """Hypothesis's providers module if it has the local pool :func:`pin_draws` replaces."""
    try:
        from hypothesis.internal.conjecture import providers
    except ImportError:  # pragma: no cover - a Hypothesis without the module has no pool
        providers = None
    if not (hasattr(providers, "_get_local_constants") and hasattr(getattr(providers, "CONSTANTS_CACHE", None), "cache")):
        import warnings

        warnings.warn("stlverify cannot pin Hypothesis's draws in this Hypothesis version (its local-constant pool "
                      "moved): derandomized draws may depend on the loaded modules", RuntimeWarning, stacklevel=3)
        return None
    return providers


def _empty_pool() -> Any:
    """What :func:`pin_draws` has Hypothesis read as the local pool: no constants."""
    from hypothesis.internal.conjecture.providers import Constants

    return Constants()


_coord = st.floats(-3, 3, allow_nan=False, allow_infinity=False)

#: predicate kinds :func:`formulas_around` can draw besides its first ball
KINDS = ("squared_ball", "affine", "ball", "band")


def plants(*, max_dim: int = 3, omnidirectional: bool | None = None) -> st.SearchStrategy[Plant]:
    """Single integrators and linear plants with invertible ``B`` of dimension up to
    ``max_dim``, and the omnidirectional robot (n = 3) if ``omnidirectional`` (by default
    when ``max_dim >= 3``).

    Parameters
    ----------
    max_dim : int
        The largest state dimension of the single integrators and linear plants, >= 1.
    omnidirectional : bool, optional
        Draw the omnidirectional robot too, whatever ``max_dim`` (``True``) or not
        (``False``); ``None``: when ``max_dim >= 3``.
    """
    if not (isinstance(max_dim, int) and max_dim >= 1):
        raise ValueError(f"plants(max_dim={max_dim!r}): max_dim must be a positive integer")
    return _plants(max_dim, bool(omnidirectional or (omnidirectional is None and max_dim >= 3)))


# The strategies below are built once, at import or per set of arguments: a composite defined
# inside a draw has its source read and parsed by Hypothesis at every draw (measured: 7 ms of
# the suite's 17 ms per example spent generating, 2026-12-19).
@st.composite
def _linear(draw: st.DrawFn, max_dim: int) -> Plant:
    n = draw(st.integers(1, max_dim))
    a = np.array(draw(st.lists(st.floats(-1, 1), min_size=n * n, max_size=n * n))).reshape(n, n)
    pert = np.array(draw(st.lists(st.floats(-0.3, 0.3), min_size=n * n, max_size=n * n))).reshape(n, n)
    return LinearDrift(a, np.eye(n) + pert)  # |pert| < 1/n keeps B invertible


@functools.lru_cache(maxsize=None)
def _plants(max_dim: int, omnidirectional: bool) -> st.SearchStrategy[Plant]:
    options = [st.integers(1, max_dim).map(SingleIntegrator), _linear(max_dim)]
    if omnidirectional:
        options.append(st.builds(Omnidirectional, L=st.floats(0.1, 0.5), R=st.floats(0.05, 0.5)))
    return st.one_of(*options)


@st.composite
def formulas_around(draw: st.DrawFn, space: StateSpace, x_star: np.ndarray, *, max_predicates: int = 4,
                    kinds: tuple[str, ...] = KINDS) -> Formula:
    """A conjunction of predicates that all hold at ``x_star`` with margin >= 0.25.

    The first is a ball over the whole state (so ``{rho >= 0}`` is bounded, Assumption 4.2);
    the others are drawn from ``kinds`` (a subset of :data:`KINDS`).

    Parameters
    ----------
    space : StateSpace
        The state space; the predicates are written over its first component, which must be
        the whole state (as in ``StateSpace.from_dims({"x": n})``).
    x_star : ndarray, shape (n,)
        The point where every predicate holds.
    max_predicates : int
        The most predicates in the conjunction, the first ball included.
    kinds : tuple of str
        The kinds the predicates after the first are drawn from, a non-empty subset of
        :data:`KINDS`.
    """
    bad = [k for k in kinds if k not in KINDS]
    if bad or not kinds:
        raise ValueError(f"formulas_around(kinds={kinds!r}): expected a non-empty subset of {KINDS}")
    comp = space.components[0]
    n = space.dim
    first = draw(st.one_of(_ball(comp, n, x_star, True), _ball(comp, n, x_star, False)))
    makers = {"squared_ball": lambda: _ball(comp, n, x_star, True), "affine": lambda: _affine(comp, n, x_star),
              "ball": lambda: _ball(comp, n, x_star, False), "band": lambda: _band(comp, n, x_star)}
    rest = draw(st.lists(st.one_of(*[makers[k]() for k in KINDS if k in kinds]), max_size=max_predicates - 1))
    return first if not rest else And((first, *rest))


def _whole(comp: Any, n: int, offset: np.ndarray) -> AffineExpr:
    return AffineExpr((Term(1.0, comp),), tuple(float(o) for o in offset), n)


@st.composite
def _ball(draw: st.DrawFn, comp: Any, n: int, x_star: np.ndarray, squared: bool) -> Formula:
    r = draw(st.floats(1.0, 4.0))
    shift = np.array(draw(st.lists(st.floats(-1, 1), min_size=n, max_size=n))) * (r / (2 * np.sqrt(n)))
    expr = _whole(comp, n, -(x_star + shift))
    return SquaredBall(expr, r * r) if squared else Ball(expr, r)


@st.composite
def _affine(draw: st.DrawFn, comp: Any, n: int, x_star: np.ndarray) -> Formula:
    a = np.array(draw(st.lists(st.floats(-2, 2), min_size=n, max_size=n)))
    assume(np.abs(a).max() > 0.1)
    margin = draw(st.floats(0.25, 2.0))
    terms = tuple(Term(float(a[j]), comp, j) for j in range(n) if a[j] != 0.0) if n > 1 else (Term(float(a[0]), comp),)
    return Affine(AffineExpr(terms, (margin - float(a @ x_star),), n))


@st.composite
def _band(draw: st.DrawFn, comp: Any, n: int, x_star: np.ndarray) -> Formula:
    j = draw(st.integers(0, n - 1))
    r = draw(st.floats(0.5, 3.0))
    c = float(x_star[j]) + draw(st.floats(-0.5, 0.5)) * r
    term = Term(1.0, comp, j) if n > 1 else Term(1.0, comp)
    return Band(AffineExpr((term,), (-c,), n), r)


@st.composite
def gains(draw: st.DrawFn, plant: Plant, rho: SoftMin, x: np.ndarray) -> float | np.ndarray:
    """A gain for ``u = -eps K g^T grad rho``: a scalar ``k`` (first, so it is what a failure
    shrinks to), one gain per input, a symmetric positive definite matrix ``k (I + L L^T)``, or
    the balanced gain at ``x`` (:func:`stlverify.control.gain.balanced_gain`).

    Parameters
    ----------
    plant : Plant
        The plant; its number of inputs ``m`` sizes the gain.
    rho : SoftMin
        The smooth robustness the law climbs (read by the balanced gain only).
    x : ndarray, shape (n,)
        The state the balanced gain is designed at.
    """
    k = draw(st.floats(0.2, 50.0))
    m = plant.m
    form = draw(st.sampled_from(["scalar", "per input", "matrix", "balanced"]))
    if form == "scalar":
        return k
    if form == "per input":
        return k * np.array(draw(st.lists(st.floats(0.2, 2.0), min_size=m, max_size=m)))
    if form == "matrix":
        low = np.array(draw(st.lists(st.floats(-0.7, 0.7), min_size=m * m, max_size=m * m))).reshape(m, m)
        return _spd(k, np.tril(low))
    return balanced_gain(plant, rho, x, k)


def spec_gains(m: int, k: float, *, balanced_scale: float = 1.0) -> st.SearchStrategy[Any]:
    """A spec's ``controller.gain`` of scale ``k`` for ``m`` inputs: the scalar (first, so a
    failure shrinks to it), one gain per input, the balanced gain with rate
    ``k * balanced_scale``, or an SPD matrix.

    Parameters
    ----------
    m : int
        The plant's number of inputs.
    k : float
        The gain's scale: the scalar itself, and the factor of the per-input gains and of
        the matrix ``k (I + L L^T)``.
    balanced_scale : float
        The balanced gain's rate is ``k * balanced_scale``.
    """
    per_input = st.lists(st.floats(0.5, 2.0), min_size=m, max_size=m).map(lambda v: k * np.array(v))
    matrix = st.lists(st.floats(-0.5, 0.5), min_size=m * m, max_size=m * m).map(
        lambda v: _spd(k, np.tril(np.array(v).reshape(m, m))))
    return st.one_of(st.just(k), per_input, st.just(Balanced(k * balanced_scale)), matrix)


def _spd(k: float, low: np.ndarray) -> np.ndarray:
    mat = k * (np.eye(low.shape[0]) + low @ low.T)
    return 0.5 * (mat + mat.T)


@dataclass(frozen=True, slots=True, eq=False)
class LawCase:
    """A phase law and a point ``(x, t)`` inside its funnel."""

    law: PhaseLaw
    x: np.ndarray
    t: float
    delta_u: float
    noise_bound: float


@st.composite
def law_cases(draw: st.DrawFn, *, max_dim: int = 3) -> LawCase:
    """Random plant, formula, funnel, gain and a state inside the funnel.

    Parameters
    ----------
    max_dim : int
        The largest state dimension of the plant (:func:`plants`, which then also draws the
        omnidirectional robot when ``max_dim >= 3``).
    """
    plant = draw(plants(max_dim=max_dim))
    n = plant.n
    space = StateSpace.from_dims({"x": n})
    x_star = np.array(draw(st.lists(_coord, min_size=n, max_size=n)))
    psi = draw(formulas_around(space, x_star))
    eta = draw(st.sampled_from([1.0, 2.0, 5.0]))
    rho = SoftMin(psi, eta)
    opt = rho_opt(rho).value
    # x0 at distance 1 to 4 from x_star, so it does not already attain rho_opt
    direction = np.array(draw(st.lists(st.floats(-1, 1), min_size=n, max_size=n)))
    norm = float(np.linalg.norm(direction))
    direction = direction / norm if norm > 1e-6 else np.eye(n)[0]
    x0 = x_star + direction * draw(st.floats(1.0, 4.0))
    rho0 = float(rho.value(x0))
    assume(opt > max(0.0, rho0) + 1e-3)
    horizon = draw(st.floats(1.0, 20.0))
    d = design("F", 0.0, horizon, start=0.0, rho0=rho0, rho_opt=opt, choices=FunnelChoices())
    assert d.funnel is not None
    f = d.funnel
    law = PhaseLaw(rho, f, plant, draw(gains(plant, rho, x0)), 0.0)
    step = np.array(draw(st.lists(st.floats(-0.3, 0.3), min_size=n, max_size=n)))
    for _ in range(40):  # shrink the perturbation until x is inside the funnel at t = 0
        x = x0 + step
        e = f.rho_max - float(rho.value(x))
        if 0.0 < e < 0.98 * f.gamma0:
            break
        step = 0.5 * step
    # choose t so that xi = -(rho_max - rho(x)) / gamma(t) lies in (-0.99, -0.01) by
    # construction: gamma falls from gamma0 to gamma_inf, so invert it on that window
    assume(e > 0.0)
    g_hi, g_lo = min(e / 0.011, f.gamma0), max(e / 0.985, f.gamma_inf * (1 + 1e-9))
    assume(g_lo < g_hi)

    def time_of(gamma: float) -> float:
        if f.decay == 0.0:
            return 0.0 if gamma >= f.gamma0 else f.t_star
        return float(-np.log((gamma - f.gamma_inf) / (f.gamma0 - f.gamma_inf)) / f.decay)

    t_lo, t_hi = max(time_of(g_hi), 0.0), min(time_of(g_lo), f.t_star)
    assume(t_lo <= t_hi)
    t = t_lo + draw(st.floats(0.0, 1.0)) * (t_hi - t_lo)
    xi = law.xi(x, t)
    assume(-0.99 < xi < -0.01)  # a guard against rounding at the ends of the window
    return LawCase(law, x, float(t), draw(st.sampled_from([0.1, 1.0, 10.0])), draw(st.sampled_from([0.0, 0.1])))


@st.composite
def noise_knots(draw: st.DrawFn, n: int, horizon: float, *, max_bound: float = 0.5,
                max_knots: int = 4) -> tuple[float, tuple[float, ...], tuple[tuple[float, ...], ...]]:
    """``(bound, times, values)`` of piecewise-constant noise; shrinks toward no knots, zero
    values and a zero bound.

    Parameters
    ----------
    n : int
        The state dimension: each value has ``n`` coordinates, each within ``bound``.
    horizon : float
        The knots' times are drawn in ``[0, horizon]``, in seconds.
    max_bound : float
        The largest bound drawn (the others are 0, 0.05 and 0.2).
    max_knots : int
        The most knots drawn (times drawn twice count once).
    """
    bound = draw(st.sampled_from([0.0, 0.05, 0.2, max_bound]))
    if bound == 0.0:
        return 0.0, (), ()
    k = draw(st.integers(0, max_knots))
    cuts = sorted(set(draw(st.lists(st.floats(0.0, 1.0), min_size=k, max_size=k))))
    times = tuple(float(c * horizon) for c in cuts)
    values = tuple(tuple(np.array(draw(st.lists(st.floats(-1.0, 1.0), min_size=n, max_size=n))) * bound)
                   for _ in times)
    return bound, times, tuple(tuple(float(v) for v in row) for row in values)


@st.composite
def scenarios(draw: st.DrawFn, *, controller: str = "etc", threshold: float | None = None, max_dim: int = 2,
              max_predicates: int = 3, noise: bool = True, kinds: tuple[str, ...] = KINDS,
              temporal: str = "F", rho_max_side: str = "above", omnidirectional: bool = False) -> "Scenario":
    """A whole closed-loop scenario that satisfies the assumptions by construction: a plant,
    a formula around a feasible point, an initial state away from it (so the funnel has work
    to do), gain, ``delta_u`` and bounded noise.

    Parameters
    ----------
    controller : str
        The trigger rule the scenario runs, one of :data:`stlverify.sim.loop.CONTROLLERS`.
    threshold : float or None
        The threshold of the ``fixed`` rule; ``None`` for the others.
    max_dim : int
        The largest state dimension of the single integrators and linear plants
        (:func:`plants`).
    max_predicates : int
        The most predicates of each phase's formula (:func:`formulas_around`).
    noise : bool
        Draw piecewise-constant noise (:func:`noise_knots`); ``False``: none.
    kinds : tuple of str
        The predicate kinds after each formula's first ball, a subset of :data:`KINDS`.
    temporal : {"F", "G", "F&G"}
        ``"F"`` (``F[0,T] psi``), ``"G"`` (``G[T/2,T] psi``), or ``"F&G"``
        (``F[0,T/2] psi1 & G[3T/4,T] psi2``, two phases of the hybrid strategy, psi2 around a
        second point).
    rho_max_side : {"above", "below"}
        The side of rho_opt the funnels' ``rho_max = "auto"`` takes.  "above"
        (docs/funnel-above-optimum.md) by default: measured on 100 derandomized examples per
        suite it held every G example where "below" met the upper edge's limit in 5, and ran
        about 9 times faster (docs/concepts.md, "Which side of the optimum").
    omnidirectional : bool
        Draw the omnidirectional robot too (n = 3, whatever ``max_dim``); ``False`` leaves it
        to :func:`plants`' default (drawn when ``max_dim >= 3``).
    """
    if temporal not in ("F", "G", "F&G"):
        raise ValueError(f"scenarios(temporal={temporal!r}): expected 'F', 'G' or 'F&G'")
    from .scenario import Scenario, spec_text

    plant = draw(plants(max_dim=max_dim, omnidirectional=omnidirectional or None))
    n = plant.n
    space = StateSpace.from_dims({"x": n})
    x_star = np.array(draw(st.lists(_coord, min_size=n, max_size=n)))
    psi = draw(formulas_around(space, x_star, max_predicates=max_predicates, kinds=kinds))
    eta = draw(st.sampled_from([1.0, 2.0]))
    from ..control.assessment import smooth_equivalent

    rho = SoftMin(smooth_equivalent(psi), eta)  # what the controller climbs (below)
    opt = rho_opt(rho).value
    direction = np.array(draw(st.lists(st.floats(-1, 1), min_size=n, max_size=n)))
    norm = float(np.linalg.norm(direction))
    direction = direction / norm if norm > 1e-6 else np.eye(n)[0]
    x0 = x_star + direction * draw(st.floats(0.5, 3.0))
    assume(opt > max(0.0, float(rho.value(x0))) + 1e-2)
    horizon = draw(st.sampled_from([2.0, 4.0, 8.0]))
    # the balanced gain's rate c gives component j the metric c / s_j^2; drawn as k s_max^2 it
    # has the scalar gain k's authority on the fastest component (a c of 1 next to a squared
    # ball's slope of 5 is a law 25 times weaker than gain 1, too weak for the funnels drawn
    # here: counterexamples/certified-etc, expected failures)
    gain, delta_u = draw(_gain_and_budget(plant, rho, x0))
    bound, times, values = draw(noise_knots(n, horizon)) if noise else (0.0, (), ())
    task = draw(_task(space, psi, horizon, temporal, eta, max_predicates, kinds))
    text = spec_text(plant, task, eta=eta, gain=gain, delta_u=delta_u, x0=x0, noise_bound=bound,
                     rho_max_side=rho_max_side)
    return Scenario(text, controller, threshold, bound, times, values, source="random scenario")


@st.composite
def _gain_and_budget(draw: st.DrawFn, plant: Plant, rho: SoftMin, x0: np.ndarray) -> tuple[Any, float]:
    """A scenario's gain (its spec form) and ``delta_u``, scaled to the plant's authority at
    ``x0`` (:func:`scenarios`)."""
    slope = float(np.max([np.abs(p.gradient(x0)) for p in rho.leaves]))
    # the gain's scale is drawn as an authority: k over the input's least authority at x0,
    # lambda_min(g g^T), where that is below a single integrator's 1.  The omnidirectional
    # robot's g g^T is of the order R^2 (wheel radius 0.05 to 0.5), so a bare k of 1 to 20
    # was a law 4 to 400 times weaker than on x' = u: its funnels needed eps of -80 to -180
    # at the lower edge, beyond a double's 29.9, and 7 of 30 omnidirectional draws left
    # them (docs/concepts.md, "The integrator and the funnel's edge").  The balanced gain normalises by
    # g itself, so its rate is not scaled.
    # ``delta_u`` likewise, over sqrt(authority): an input error delta_u moves the state by
    # about sqrt(authority) delta_u, so this keeps the held input's error in the state's
    # units what it is on x' = u (with the gain alone scaled, a robot at gain 1073 and
    # delta_u 0.5 needed more than 20,000 updates of the paper's rule in 8 s,
    # counterexamples/certified-etc/59daaa88bfe512fe.json; with delta_u 3.66, 3,262)
    g0 = plant.g(x0)
    authority = min(1.0, float(np.linalg.eigvalsh(g0 @ g0.T).min()))
    k = draw(st.sampled_from([1.0, 5.0, 20.0]))
    return draw(spec_gains(plant.m, k / authority, balanced_scale=authority * max(slope, 1.0) ** 2)), \
        draw(st.sampled_from([0.5, 2.0, 10.0])) / math.sqrt(authority)


@st.composite
def _task(draw: st.DrawFn, space: StateSpace, psi: Formula, horizon: float, temporal: str, eta: float,
          max_predicates: int, kinds: tuple[str, ...]) -> str:
    """A scenario's task text: ``psi`` eventually, always, or eventually then always with a
    second formula around another point (:func:`scenarios`' ``temporal``)."""
    from ..control.assessment import smooth_equivalent

    n = space.dim
    if temporal == "F":
        return f"F[0,{horizon:g}] ({psi})"
    if temporal == "G":
        return f"G[{horizon / 2:g},{horizon:g}] ({psi})"
    x_two = np.array(draw(st.lists(_coord, min_size=n, max_size=n)))
    psi2 = draw(formulas_around(space, x_two, max_predicates=max_predicates, kinds=kinds))
    assume(rho_opt(SoftMin(smooth_equivalent(psi2), eta)).value > 1e-2)
    return f"F[0,{horizon / 2:g}] ({psi}) & G[{0.75 * horizon:g},{horizon:g}] ({psi2})"


# -- arbitrary formulas and traces, for monitoring tests ------------------------------------
_coef = st.one_of(st.sampled_from([1.0, -1.0, 2.0, 0.5]), st.floats(-3, 3, allow_nan=False).filter(lambda c: abs(c) > 1e-3))
_offset = st.floats(-5, 5, allow_nan=False)
_radius = st.floats(0.1, 6, allow_nan=False)


@st.composite
def scalar_expr(draw: st.DrawFn, space: StateSpace) -> AffineExpr:
    """A scalar affine expression over ``space``: one to three distinct coordinates (a scalar
    component, or one coordinate of a vector component) with drawn coefficients, plus an offset.

    Parameters
    ----------
    space : StateSpace
        The state space the expression is written over.
    """
    refs = [(c, None) for c in space.components if c.dim == 1] + \
           [(c, i) for c in space.components if c.dim > 1 for i in range(c.dim)]
    picks = draw(st.lists(st.sampled_from(refs), min_size=1, max_size=3, unique=True))
    terms = tuple(Term(draw(_coef), c, i) for c, i in picks)
    return AffineExpr(terms, (draw(_offset),), space.dim)


@st.composite
def vector_expr(draw: st.DrawFn, space: StateSpace) -> AffineExpr:
    """The expression of a ball's norm: a whole vector component of ``space`` plus a drawn
    offset, or a :func:`scalar_expr` (always when ``space`` has no vector component).

    Parameters
    ----------
    space : StateSpace
        The state space the expression is written over.
    """
    vec = [c for c in space.components if c.dim > 1]
    if not vec or draw(st.booleans()):
        return draw(scalar_expr(space))
    c = draw(st.sampled_from(vec))
    off = tuple(draw(st.lists(_offset, min_size=c.dim, max_size=c.dim)))
    return AffineExpr((Term(1.0, c),), off, space.dim)


def any_predicates(space: StateSpace) -> st.SearchStrategy[Formula]:
    """Any predicate of the fragment over ``space``, valid or not for control (for monitors).

    Parameters
    ----------
    space : StateSpace
        The state space the predicates are written over.
    """
    return st.one_of(
        scalar_expr(space).map(Affine),
        st.builds(Band, scalar_expr(space), _radius),
        st.builds(Ball, vector_expr(space), _radius),
        st.builds(SquaredBall, vector_expr(space), _radius),
    )


_bounds = st.tuples(st.integers(0, 6), st.integers(0, 6)).map(lambda ab: Bounds(float(min(ab)), float(max(ab))))


def any_formulas(space: StateSpace, *, max_leaves: int = 6, until: bool = True) -> st.SearchStrategy[Formula]:
    """Any formula of the syntax (!, &, |, F, G and, if ``until``, U) over ``space``: for
    monitoring tests; :func:`formulas_around` builds the ones a controller can be run on.

    Parameters
    ----------
    space : StateSpace
        The state space the predicates are written over (:func:`any_predicates`).
    max_leaves : int
        Hypothesis's bound on the predicates of one formula (``st.recursive``'s ``max_leaves``).
    until : bool
        Also draw ``U``.
    """
    def extend(children: st.SearchStrategy[Formula]) -> st.SearchStrategy[Formula]:
        options = [
            children.map(Not),
            st.lists(children, min_size=2, max_size=3).map(lambda xs: And(tuple(xs))),
            st.lists(children, min_size=2, max_size=3).map(lambda xs: Or(tuple(xs))),
            st.builds(Eventually, _bounds, children),
            st.builds(Always, _bounds, children),
        ]
        if until:
            options.append(st.builds(Until, children, _bounds, children))
        return st.one_of(*options)

    return st.recursive(any_predicates(space), extend, max_leaves=max_leaves)


def traces(space: StateSpace, *, min_len: int = 1, max_len: int = 40) -> st.SearchStrategy[np.ndarray]:
    """Sampled states (N, n), N in [min_len, max_len], finite float32-representable values.

    Parameters
    ----------
    space : StateSpace
        The state space; ``n`` is its dimension.
    min_len, max_len : int
        The fewest and the most samples ``N``.
    """
    return st.integers(min_len, max_len).flatmap(
        lambda n: st.lists(st.lists(st.floats(-8, 8, allow_nan=False, width=32), min_size=space.dim, max_size=space.dim),
                           min_size=n, max_size=n)).map(lambda rows: np.asarray(rows, dtype=float))


# -- a user's own suite: draws around a spec ---------------------------------------------------------
#: how far :func:`initial_states` moves each coordinate: this share of its magnitude, at least this much
X0_SPREAD = 0.02


def _spec_of(spec: Any) -> Any:
    from ..control.spec import Spec, loads_spec

    if isinstance(spec, Spec):
        return spec
    if isinstance(spec, str):
        return loads_spec(spec, source="spec")
    raise TypeError(f"expected a Spec or the spec's TOML text, got {type(spec).__name__}")


def initial_states(spec: Any, *, spread: float = X0_SPREAD) -> st.SearchStrategy[tuple[float, ...]]:
    """Initial states around the spec's: each coordinate moved by up to ``spread`` of its
    magnitude (at least ``spread``), shrinking toward the spec's own state.

    Parameters
    ----------
    spec : Spec or str
        The spec (or its TOML text).
    spread : float
        The relative move, ``> 0``.
    """
    sp = _spec_of(spec)
    if not (isinstance(spread, (int, float)) and math.isfinite(spread) and spread > 0):
        raise ValueError(f"initial_states(spread={spread!r}): expected a positive number")
    x0 = sp.x0
    scale = spread * np.maximum(np.abs(x0), 1.0)
    n = x0.size
    return st.lists(st.floats(-1.0, 1.0), min_size=n, max_size=n).map(
        lambda offs: tuple(float(v) for v in x0 + np.asarray(offs) * scale))


def noise_signals(spec: Any, *, max_knots: int = 6, horizon: float | None = None
                  ) -> st.SearchStrategy[tuple[tuple[float, ...], tuple[tuple[float, ...], ...]]]:
    """Piecewise-constant noise within the spec's ``[noise]`` bound ``W``: ``(times, values)``
    with every value in ``[-W, W]``, shrinking toward no knots and zero values (noise above
    ``W`` would void the certified ``tau_i``, so none is drawn).  With ``W = 0``: no noise.

    Parameters
    ----------
    spec : Spec or str
        The spec (or its TOML text).
    max_knots : int
        The most knots drawn.
    horizon : float, optional
        The knots' times lie in ``[0, horizon]`` (default: the task's end).
    """
    sp = _spec_of(spec)
    w = float(sp.noise.bound)
    n = sp.space.dim
    if horizon is None:
        from ..control.assessment import assess

        horizon = max(p.end for p in assess(sp).phases)
    end = float(horizon)

    @st.composite
    def draw(d: st.DrawFn) -> tuple[tuple[float, ...], tuple[tuple[float, ...], ...]]:
        if not w > 0:
            return (), ()
        k = d(st.integers(0, max_knots))
        cuts = sorted(set(d(st.lists(st.floats(0.0, 1.0), min_size=k, max_size=k))))
        times = tuple(float(c * end) for c in cuts)
        values = tuple(tuple(float(v) for v in np.array(d(st.lists(st.floats(-1.0, 1.0), min_size=n, max_size=n))) * w)
                       for _ in times)
        return times, values

    return draw()


def perturbed_params(spec: Any, *, relative: float = 0.05, digits: int = 6
                     ) -> st.SearchStrategy[tuple[tuple[int, str, str], ...]]:
    """New values for the parameters of the spec's expression plants, each within
    ``relative`` of its own and written with ``digits`` decimals (exact decimal text, as a
    :class:`~stlverify.testing.scenario.Scenario`'s ``params`` takes them), shrinking toward
    the spec's values.  A model's shape does not change with its parameters: no code is
    compiled again.

    Parameters
    ----------
    spec : Spec or str
        The spec (or its TOML text).
    relative : float
        The largest relative change, in ``[0, 1)``.
    digits : int
        Decimal digits of the relative change drawn.
    """
    from fractions import Fraction

    from ..control.plants import Stack
    from ..control.expression_plant import ExpressionPlant
    from ..symbolic.tree import decimal_text

    sp = _spec_of(spec)
    agents = sp.plant.agents if isinstance(sp.plant, Stack) else (sp.plant,)
    slots = [(i + 1, name, value) for i, a in enumerate(agents) if isinstance(a, ExpressionPlant)
             for name, value in sorted(a.params.items())]
    steps = int(round(relative * 10**digits))

    def text(value: Fraction, k: int) -> str:
        out = decimal_text(value * (1 + Fraction(k, 10**digits)))
        assert out is not None  # a terminating decimal times one: terminating
        return out

    return st.tuples(*(st.integers(-steps, steps) for _ in slots)).map(
        lambda ks: tuple((i, name, text(v, k)) for (i, name, v), k in zip(slots, ks) if k != 0))


def scenarios_of(spec_text: str, *, controller: str = "etc-path", source: str = "spec", threshold: float | None = None,
                 period: float = 0.01, states: bool = True, noise: bool = True,
                 params: float = 0.0) -> st.SearchStrategy["Scenario"]:
    """Scenarios of a user's spec: its initial state moved (:func:`initial_states`), noise
    within its bound (:func:`noise_signals`) and, with ``params > 0``, its expression plants'
    parameters perturbed by up to that share (:func:`perturbed_params`).  What
    ``stlverify check`` draws, with ``params = 0``.

    Parameters
    ----------
    spec_text : str
        The spec as TOML text (a scenario stores it whole).
    controller : str
        The trigger rule, one of :data:`stlverify.sim.loop.CONTROLLERS`.
    source : str
        The scenarios' name in messages.
    threshold : float, optional
        The ``fixed`` rule's threshold.
    period : float
        The check period of the periodic rules and of ``sampled``.
    states, noise : bool
        Draw the initial state / the noise (else the spec's state / none).
    params : float
        The largest relative change of each parameter (0: none).
    """
    from ..control.spec import loads_spec
    from .scenario import Scenario

    sp = loads_spec(spec_text, source=source)
    w = float(sp.noise.bound)
    state = initial_states(sp) if states else st.just(None)
    knots = noise_signals(sp) if noise and w > 0 else st.just(((), ()))
    perturb = perturbed_params(sp, relative=params) if params > 0 else st.just(())

    @st.composite
    def draw(d: st.DrawFn) -> Scenario:
        x0 = d(state)
        times, values = d(knots)
        extra = d(perturb)
        return Scenario(spec_text, controller, threshold, w, times, values, source=source, x0=x0, period=period,
                        params=extra)

    return draw()


