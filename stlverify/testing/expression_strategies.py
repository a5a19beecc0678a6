"""Hypothesis strategies for the expression language: random expression trees, expression
plants (single integrators, rotated inputs and scaled populations written as expressions)
and whole scenarios on them (imported by path, like :mod:`stlverify.testing.strategies`)."""

from __future__ import annotations

import functools
import math
from typing import TYPE_CHECKING, Any

import numpy as np
from hypothesis import assume, strategies as st

from ..control.convex import rho_opt
from ..logic.formula import And, Formula, StateSpace
from ..logic.semantics import SoftMin
from .strategies import _ball, noise_knots

if TYPE_CHECKING:
    from .scenario import Scenario

__all__ = ["expression_plants", "expression_scenarios", "expression_trees"]


# -- expression plants and predicates, for the random suites ---------------------------------------
# Families of fixed shape whose numbers are drawn: a model's code is generated per shape
# (stlverify.symbolic), so a suite compiles a handful of modules, not one per example.
def _num_text(v: float) -> str:
    return repr(round(float(v), 6))


@st.composite
def _scaled_integrator(draw: st.DrawFn, n: int) -> tuple[list[str], list[list[str]], dict[str, list[float]]]:
    """``x_i' = c_i tanh(x_i) + (a_i + b_i sin(x_i)^2) u_i``: a drift and a state-dependent,
    diagonal and never singular ``g`` (``a_i >= 0.5``)."""
    a = draw(st.lists(st.floats(0.5, 2.0), min_size=n, max_size=n))
    b = draw(st.lists(st.floats(0.0, 1.0), min_size=n, max_size=n))
    c = draw(st.lists(st.floats(-0.5, 0.5), min_size=n, max_size=n))
    x = [f"x[{i}]" if n > 1 else "x" for i in range(n)]
    f = [f"{_num_text(c[i])}*tanh({x[i]})" for i in range(n)]
    g = [[f"{_num_text(a[i])} + {_num_text(b[i])}*sin({x[i]})^2" if i == j else "0" for j in range(n)] for i in range(n)]
    return f, g, {}


@st.composite
def _rotated_inputs(draw: st.DrawFn) -> tuple[list[str], list[list[str]], dict[str, list[float]]]:
    """``x' = r Rot(w x_0 + p) u`` in the plane: the input directions turn with the state."""
    r, w, p = draw(st.floats(0.5, 2.0)), draw(st.floats(-1.0, 1.0)), draw(st.floats(-3.0, 3.0))
    arg = f"{_num_text(w)}*x[0] + {_num_text(p)}"
    rt = _num_text(r)
    g = [[f"{rt}*cos({arg})", f"-{rt}*sin({arg})"], [f"{rt}*sin({arg})", f"{rt}*cos({arg})"]]
    return ["0", "0"], g, {}


@st.composite
def _populations(draw: st.DrawFn, n: int) -> tuple[list[str], list[list[str]], dict[str, list[float]]]:
    """``x_i' = r_i x_i (1 - x_i / K_i) + x_i u_i`` on a domain away from 0: logistic growth
    and a harvesting (or stocking) rate per species."""
    r = draw(st.lists(st.floats(0.1, 1.0), min_size=n, max_size=n))
    k = draw(st.lists(st.floats(2.0, 8.0), min_size=n, max_size=n))
    x = [f"x[{i}]" if n > 1 else "x" for i in range(n)]
    f = [f"{_num_text(r[i])}*{x[i]}*(1 - {x[i]}/{_num_text(k[i])})" for i in range(n)]
    g = [[x[i] if i == j else "0" for j in range(n)] for i in range(n)]
    return f, g, {"x": [[0.2, 12.0]] * n}


def expression_plants(*, max_dim: int = 2) -> st.SearchStrategy[tuple[Any, np.ndarray]]:
    """``(plant, x_star)``: an expression plant over one component ``x`` from one of three
    families (a scaled integrator with drift, inputs that turn with the state, populations
    with harvesting on a domain away from 0) and a point inside its domain where a task can
    be centred.

    Parameters
    ----------
    max_dim : int
        The largest state dimension, 1 or 2 (the turning inputs are planar).
    """
    if max_dim not in (1, 2):
        raise ValueError(f"expression_plants(max_dim={max_dim!r}): expected 1 or 2")
    return _expression_plants(max_dim)


@functools.lru_cache(maxsize=None)
def _expression_plants(max_dim: int) -> st.SearchStrategy[tuple[Any, np.ndarray]]:
    dims = st.integers(1, max_dim)
    families = [dims.flatmap(lambda n: _scaled_integrator(n)), dims.flatmap(lambda n: _populations(n))]
    if max_dim >= 2:
        families.insert(1, _rotated_inputs())
    return st.one_of(*families).flatmap(_built_plant)


def _built_plant(parts: tuple[list[str], list[list[str]], dict[str, list[float]]]) -> st.SearchStrategy[Any]:
    from ..control.expression_plant import ExpressionPlant

    f, g, domain = parts
    n = len(f)
    plant = ExpressionPlant.from_expressions({"x": n}, inputs=len(g[0]), f=f, g=g, domain=domain, where="drawn plant")
    lo, hi = plant.domain
    inner_lo = np.where(np.isfinite(lo), lo + 1.5, -3.0)
    inner_hi = np.where(np.isfinite(hi), np.minimum(hi - 4.0, lo + 5.0), 3.0)
    return st.lists(st.floats(0.0, 1.0), min_size=n, max_size=n).map(
        lambda v: (plant, inner_lo + np.asarray(v) * (inner_hi - inner_lo)))


@st.composite
def _expression_predicates_around(draw: st.DrawFn, space: StateSpace, x_star: np.ndarray,
                                  max_predicates: int) -> Formula:
    """A conjunction around ``x_star`` (every predicate holds there with margin >= 0.25):
    a ball first (Assumption 4.2), then expression predicates, each concave by cvxpy's DCP
    rules: a disc ``(x - c)^2 + ... < R2`` and a wall ``A - exp(k (x_j - c)) > 0``."""
    from ..logic.parser import parse

    n = space.dim
    comp = space.components[0]
    first = draw(_ball(comp, n, x_star, False))
    names = [f"x[{i}]" if n > 1 else "x" for i in range(n)]
    texts = []
    for _ in range(draw(st.integers(1, max(1, max_predicates - 1)))):
        if draw(st.booleans()):
            r = draw(st.floats(1.0, 3.0))
            c = x_star + np.array(draw(st.lists(st.floats(-0.4, 0.4), min_size=n, max_size=n))) * r / np.sqrt(n)
            texts.append(" + ".join(f"({names[i]} - {_num_text(c[i])})^2" for i in range(n)) + f" < {_num_text(r * r)}")
        else:
            j = draw(st.integers(0, n - 1))
            k = draw(st.sampled_from([-1.0, -0.5, 0.5, 1.0]))
            margin = draw(st.floats(0.5, 2.0))
            a = 1.0 + margin  # h(x_star) = a - exp(k (x_star_j - c)) = margin with c = x_star_j
            texts.append(f"{_num_text(a)} - exp({_num_text(k)}*({names[j]} - {_num_text(x_star[j])})) > 0")
    rest = tuple(parse(t, space) for t in texts)
    return And((first, *rest))


@st.composite
def expression_scenarios(draw: st.DrawFn, *, controller: str = "etc-path", max_dim: int = 2, max_predicates: int = 3,
                         noise: bool = True) -> "Scenario":
    """A closed-loop scenario of an expression plant (:func:`expression_plants`) and a task of
    expression predicates around a feasible point (with a ball first), built to satisfy the
    assumptions as :func:`scenarios` builds its own.

    Parameters
    ----------
    controller : str
        The trigger rule, one of :data:`stlverify.sim.loop.CONTROLLERS`.
    max_dim : int
        The largest state dimension (1 or 2).
    max_predicates : int
        The most predicates of the task's formula.
    noise : bool
        Draw piecewise-constant noise.
    """
    from ..control.assessment import smooth_equivalent
    from .scenario import Scenario, spec_text

    plant, x_star = draw(expression_plants(max_dim=max_dim))
    n = plant.n
    space = StateSpace.from_dims({"x": n})
    psi = draw(_expression_predicates_around(space, x_star, max_predicates))
    eta = draw(st.sampled_from([1.0, 2.0]))
    rho = SoftMin(smooth_equivalent(psi), eta)
    opt = rho_opt(rho, bounds=plant.domain).value
    direction = np.array(draw(st.lists(st.floats(-1, 1), min_size=n, max_size=n)))
    norm = float(np.linalg.norm(direction))
    direction = direction / norm if norm > 1e-6 else np.eye(n)[0]
    x0 = x_star + direction * draw(st.floats(0.5, 1.5))
    lo, hi = plant.domain
    assume(np.all(x0 > lo + 0.5) and np.all(x0 < hi - 0.5))
    assume(opt > max(0.0, float(rho.value(x0))) + 1e-2)
    horizon = draw(st.sampled_from([2.0, 4.0, 8.0]))
    g0 = plant.g(x0)
    authority = min(1.0, float(np.linalg.eigvalsh(g0 @ g0.T).min()))
    k = draw(st.sampled_from([1.0, 5.0, 20.0]))
    gain = k / authority
    delta_u = draw(st.sampled_from([0.5, 2.0, 10.0])) / math.sqrt(authority)
    bound, times, values = draw(noise_knots(n, horizon, max_bound=0.2)) if noise else (0.0, (), ())
    text = spec_text(plant, f"F[0,{horizon:g}] ({psi})", eta=eta, gain=gain, delta_u=delta_u, x0=x0, noise_bound=bound,
                     rho_max_side="above")
    return Scenario(text, controller, threshold=None, noise_bound=bound, noise_times=times, noise_values=values,
                    source="random expression scenario")


# -- random expression trees, for the enclosure and derivative suites --------------------------------
def expression_trees(*, variables: int = 2, max_leaves: int = 8) -> st.SearchStrategy[Any]:
    """Expression trees over the coordinates ``0 .. variables - 1`` (named ``y0``, ``y1``...)
    with every operation and function of the syntax, built so that most are defined on most
    boxes: divisors, ``log`` and ``sqrt`` arguments and real powers' bases are kept positive
    (``1 + t^2``, ``exp(t)``), ``tan`` sees a squashed argument; the rest may still leave a
    domain on some boxes, which the generated code must refuse (never answer with a NaN).
    Numbers are short decimals, exact.  Shrinks toward a single coordinate.

    Parameters
    ----------
    variables : int
        How many coordinates the trees may read, >= 1.
    max_leaves : int
        The most leaves (coordinates and numbers) of a tree.
    """
    if not (isinstance(variables, int) and variables >= 1):
        raise ValueError(f"expression_trees(variables={variables!r}): expected a positive integer")
    return _expression_trees(variables, max_leaves)


@functools.lru_cache(maxsize=None)
def _expression_trees(variables: int, max_leaves: int) -> st.SearchStrategy[Any]:
    from fractions import Fraction

    from ..symbolic import tree as ex

    var = st.integers(0, variables - 1).map(lambda i: ex.Var(i, f"y{i}"))
    num = st.integers(-40, 40).map(lambda k: ex.Num(Fraction(k, 8)))
    leaf = st.one_of(var, num, st.just(ex.Pi()))

    def positive(t: Any) -> Any:
        return ex.add(ex.number(1), ex.power(t, ex.number(2)))

    def extend(children: st.SearchStrategy[Any]) -> st.SearchStrategy[Any]:
        pair = st.tuples(children, children)
        return st.one_of(
            pair.map(lambda p: ex.add(*p)), pair.map(lambda p: ex.sub(*p)), pair.map(lambda p: ex.mul(*p)),
            pair.map(lambda p: ex.div(p[0], positive(p[1]))),
            children.map(ex.neg),
            st.tuples(children, st.integers(2, 4)).map(lambda p: ex.power(p[0], ex.number(p[1]))),
            st.tuples(children, st.sampled_from([Fraction(1, 2), Fraction(3, 2), Fraction(-1, 3)])).map(
                lambda p: ex.power(positive(p[0]), ex.Num(p[1]))),
            children.map(lambda t: ex.call("sin", t)), children.map(lambda t: ex.call("cos", t)),
            children.map(lambda t: ex.call("tan", ex.call("atan", t))),
            children.map(lambda t: ex.call("exp", ex.call("tanh", t))),
            children.map(lambda t: ex.call("log", positive(t))), children.map(lambda t: ex.call("sqrt", positive(t))),
            children.map(lambda t: ex.call("tanh", t)), children.map(lambda t: ex.call("atan", t)),
            children.map(lambda t: ex.call("abs", t)),
        )

    return st.recursive(leaf, extend, max_leaves=max_leaves).filter(lambda t: not t.constant)
