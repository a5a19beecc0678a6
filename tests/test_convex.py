import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from scipy.optimize import minimize

from stlverify.testing import strategies as S
from stlverify.control._conic import rho_opt_conic
from stlverify.control.convex import rho_opt, superlevel_bounds, superlevel_unbounded
from stlverify.logic.formula import And, StateSpace
from stlverify.logic.parser import parse
from stlverify.logic.semantics import SoftMin

SP = StateSpace.from_dims({"p": 2, "a": 1})


def test_rho_opt_of_one_ball_is_its_radius_at_its_centre():
    o = rho_opt(SoftMin(parse("norm(p - [3, -1])^2 < 4 & abs(a - 2) < 1", SP), 5.0))
    # both maxima are attained together: h = (4, 1), rho = -(1/5) ln(e^-20 + e^-5)
    assert o.value == pytest.approx(-math.log(math.exp(-20) + math.exp(-5)) / 5, abs=1e-6)
    np.testing.assert_allclose(o.argmax, [3, -1, 2], atol=1e-5)


def test_rho_opt_of_two_competing_half_planes_has_a_closed_form():
    sp = StateSpace.from_dims({"x": 1})
    # h1 = x, h2 = 2 - x: the soft-min peaks at x = 1 with rho = 1 - ln(2)/eta
    for eta in (0.5, 1.0, 7.0):
        o = rho_opt(SoftMin(parse("x >= 0 & 2 - x >= 0", sp), eta))
        assert o.value == pytest.approx(1 - math.log(2) / eta, abs=1e-7)


@settings(max_examples=15)
@given(st.lists(st.tuples(st.floats(-5, 5), st.floats(-5, 5), st.floats(1, 6)), min_size=1, max_size=4),
       st.floats(0.3, 3))
def test_rho_opt_agrees_with_a_local_optimiser(balls, eta):
    text = " & ".join(f"norm(p - [{x!r}, {y!r}])^2 < {r!r}" for x, y, r in balls) + " & abs(a) < 1"
    rho = SoftMin(parse(text, SP), eta)
    o = rho_opt(rho)
    res = minimize(lambda z: -float(rho.value(z)), x0=np.zeros(3), jac=lambda z: -rho.gradient(z), method="BFGS")
    assert o.value >= -res.fun - 1e-6  # the convex program finds the global optimum
    assert o.value <= -res.fun + 1e-5


def test_superlevel_set_of_a_ball_is_its_bounding_box():
    lo, hi = superlevel_bounds(SoftMin(parse("norm(p - [1, 2])^2 < 9 & abs(a) < 1", SP), 100.0))
    np.testing.assert_allclose(lo, [-2, -1, -1], atol=2e-2)
    np.testing.assert_allclose(hi, [4, 5, 1], atol=2e-2)


def test_superlevel_set_unbounded_in_an_unconstrained_direction():
    lo, hi = superlevel_bounds(SoftMin(parse("norm(p - [1, 2]) < 3", SP), 1.0))
    assert math.isinf(lo[2]) and math.isinf(hi[2])
    assert math.isfinite(lo[0]) and math.isfinite(hi[1])


def test_unbounded_rho_is_reported_as_infinite_rho_opt():
    o = rho_opt(SoftMin(parse("a >= 0", SP), 1.0))
    assert o.value == math.inf


# -- against the conic programs (cvxpy), the independent oracle ------------------------------
ETAS = st.sampled_from([0.3, 1.0, 5.0, 20.0])


def _agrees_with_the_conic_program(rho):
    mine, conic = rho_opt(rho), rho_opt_conic(rho)
    assert mine.value == float(rho.value(mine.argmax))  # a value rho attains: a lower bound of sup rho
    # the conic solver's point is attained too, so neither can exceed sup rho: each value is
    # at most the other plus the other's gap to sup rho (the solver's tolerance, 1e-6 relative)
    tol = 1e-6 * max(1.0, abs(conic.value))
    assert conic.value - tol <= mine.value <= conic.value + tol


@settings(max_examples=40)
@given(st.data(), st.integers(1, 3), ETAS)
def test_rho_opt_agrees_with_the_conic_program_on_random_bounded_formulas(data, n, eta):
    space = StateSpace.from_dims({"x": n})
    x_star = np.array(data.draw(st.lists(st.floats(-20, 20), min_size=n, max_size=n)))
    psi = data.draw(S.formulas_around(space, x_star, max_predicates=6))
    _agrees_with_the_conic_program(SoftMin(psi, eta))


@settings(max_examples=30)
@given(st.data(), st.integers(1, 4), ETAS)
def test_formulas_around_a_point_are_bounded_as_the_conic_box_says(data, n, eta):
    # cvxpy is reliable on bounded sets only: on unbounded ones it often reports a finite
    # bound (test_a_band_across_two_coordinates_...), so the unbounded cases are built by hand
    space = StateSpace.from_dims({"x": n})
    x_star = np.array(data.draw(st.lists(st.floats(-20, 20), min_size=n, max_size=n)))
    rho = SoftMin(data.draw(S.formulas_around(space, x_star, max_predicates=5)), eta)
    box = superlevel_bounds(rho, rho_opt(rho).value - 1.0)  # non-empty whatever eta
    assert box is not None and np.all(np.isfinite(box[0])) and np.all(np.isfinite(box[1]))
    below, above = superlevel_unbounded(rho)
    assert not below.any() and not above.any()


UNBOUNDED = [
    # (formula over p[0], p[1], a), the coordinates unbounded below, above
    ("norm(p - [1, 2]) < 3", [False, False, True], [False, False, True]),
    ("norm(p - [1, 2]) < 3 & a - 1 >= 0", [False, False, False], [False, False, True]),
    ("norm(p - [1, 2]) < 3 & a - 1 >= 0 & 4 - a >= 0", [False, False, False], [False, False, False]),
    ("abs(a + 2*p[0] + 2) < 5", [True, True, True], [True, True, True]),
    ("norm(a + 0.5*p[0])^2 < 1 & abs(p[1]) < 1", [True, False, True], [True, False, True]),
    ("p[0] >= 0 & p[1] >= 0 & 1 - p[0] - p[1] >= 0 & abs(a) < 1", [False, False, False], [False, False, False]),
    ("p[0] >= 0 & p[1] - p[0] >= 0 & abs(a) < 1", [False, False, False], [True, True, False]),
    ("p[0] - p[1] >= 0 & p[1] - p[0] >= 0 & abs(a) < 1", [True, True, False], [True, True, False]),
]


@pytest.mark.parametrize("text, below, above", UNBOUNDED)
def test_unbounded_coordinates_of_hand_built_sets(text, below, above):
    got = superlevel_unbounded(SoftMin(parse(text, SP), 1.0))
    assert got[0].tolist() == below and got[1].tolist() == above


def test_a_band_across_two_coordinates_is_unbounded_along_its_edge():
    # |a + 2 p[0] + 2| < 5 holds on the whole line a = -2 p[0] (the conic solver reports a
    # finite bound for p[0] here, "inaccurate")
    below, above = superlevel_unbounded(SoftMin(parse("abs(a + 2*p[0] + 2) < 5", SP), 0.3))
    assert below.tolist() == above.tolist() == [True, True, True]
    assert rho_opt(SoftMin(parse("abs(a + 2*p[0] + 2) < 5", SP), 0.3)).value == pytest.approx(5.0, abs=1e-9)


def test_rho_opt_of_the_paper_agrees_with_the_conic_program():
    from stlverify import load_spec
    from stlverify.control.assessment import control_psi, smooth_equivalent

    spec = load_spec(Path(__file__).resolve().parents[1] / "examples" / "paper_three_robots.toml")
    for phase in spec.task.phases:
        for psi in (phase.psi, control_psi(phase, "split_bands"), smooth_equivalent(phase.psi)):
            _agrees_with_the_conic_program(SoftMin(psi, spec.eta))


def test_rho_opt_at_a_ball_centre_is_exact_although_the_ball_has_no_gradient_there():
    # both maxima together at p = [3, -1], a = 2: h = (2, 1), rho = -(1/eta) ln(e^-2eta + e^-eta)
    o = rho_opt(SoftMin(parse("norm(p - [3, -1]) < 2 & abs(a - 2) < 1", SP), 4.0))
    assert o.value == pytest.approx(-math.log(math.exp(-8) + math.exp(-4)) / 4, abs=1e-9)
    np.testing.assert_allclose(o.argmax, [3, -1, 2], atol=1e-8)


def test_a_half_plane_leaves_the_superlevel_set_unbounded_on_one_side_only():
    below, above = superlevel_unbounded(SoftMin(parse("norm(p - [1, 2]) < 3 & a - 1 >= 0", SP), 1.0))
    assert below.tolist() == [False, False, False] and above.tolist() == [False, False, True]


@settings(max_examples=60)
@given(st.data())
def test_the_cone_split_into_groups_has_the_whole_programs_optimum(data):
    # the groups of variables that share a row are solved apart (one variable in closed
    # form); the sum of their optima must be the optimum of the whole program
    from stlverify.control.convex import _lp_max, _SplitCone

    k = data.draw(st.integers(1, 7))
    rows = data.draw(st.integers(0, 6))
    entries = st.sampled_from([0.0, 0.0, 0.0, 1.0, -1.0, 0.5, -2.0])
    c = np.array(data.draw(st.lists(st.lists(entries, min_size=k, max_size=k), min_size=rows, max_size=rows)),
                 dtype=float).reshape(rows, k)
    o = np.array(data.draw(st.lists(entries, min_size=k, max_size=k)))
    whole = _lp_max(o, c) if rows else float(np.abs(o).sum())
    assert _SplitCone(c).max(o) == pytest.approx(whole, abs=1e-9)


def test_a_teams_cone_splits_by_robot():
    # headings as split bands are affine, positions in balls: the cone lives on the headings,
    # each its own group of one variable
    from stlverify.control.convex import _SplitCone, _cone

    space = StateSpace.from_dims({"p1": 2, "th1": 1, "p2": 2, "th2": 1})
    rho = SoftMin(parse("norm(p1 - [1, 2]) < 1 & norm(p2 - [3, 2]) < 1 & th1 > 0.5 & th1 < 1 & th2 > 0.5 & "
                        "th2 < 1 & norm(p1 - p2) < 4", space), 1.0)
    basis, c = _cone(rho)
    assert basis.shape == (6, 2) and set(np.flatnonzero(basis.any(axis=1))) == {2, 5}
    assert len(_SplitCone(c).groups) == 2
    assert not any(a.any() for a in superlevel_unbounded(rho))
