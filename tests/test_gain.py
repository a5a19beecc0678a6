"""The gain matrix K of u = -eps K g^T grad rho: validation, the balanced design, the held
flows the simulator uses under a held input, and the law's Jacobian with a full K."""

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings, strategies as st
from scipy.integrate import solve_ivp

from stlverify import Interval, LinearDrift, Omnidirectional, SingleIntegrator, SoftMin, Stack, StateSpace, parse
from stlverify.certificate.enclosure import enclose_law
from stlverify.control.law import PhaseLaw
from stlverify.core.errors import PlantError, SpecError
from stlverify.control.funnel import Funnel
from stlverify.control.gain import balanced_gain, gain_matrix

FLOW_PLANTS = [
    SingleIntegrator(2),
    LinearDrift(np.array([[0.0, 1.0], [-2.0, -0.5]]), np.array([[1.0, 0.0], [0.3, 2.0]])),  # diagonalisable
    LinearDrift(np.array([[0.0, 1.0], [0.0, 0.0]]), np.array([[1.0, 0.0], [0.0, 1.0]])),  # a Jordan block
    # a subnormal entry: LAPACK's eig returns a wrong, well-conditioned eigenvector basis
    # (counterexamples/certified-etc-always/a3f97210b7ddfb2c)
    LinearDrift(np.array([[0.0, 1.1125369292536007e-308], [-0.22042145549057587, -0.11475434862007741]]), np.eye(2)),
    Omnidirectional(),
    Stack((Omnidirectional(L=0.3, R=0.05), SingleIntegrator(1))),
]


@pytest.mark.parametrize("compiled", [False, True], ids=["numpy", "compiled"])
@pytest.mark.parametrize("plant", FLOW_PLANTS, ids=lambda p: p.describe() + ("" if p.name != "linear" else str(p.A[1, 0])))
@settings(max_examples=25, deadline=None)
@given(data=st.data())
def test_held_flow_matches_solve_ivp_at_tight_tolerances(plant, compiled, data):
    x0 = np.array(data.draw(st.lists(st.floats(-3, 3), min_size=plant.n, max_size=plant.n)))
    u = np.array(data.draw(st.lists(st.floats(-20, 20), min_size=plant.m, max_size=plant.m)))
    w = np.array(data.draw(st.lists(st.floats(-0.5, 0.5), min_size=plant.n, max_size=plant.n)))
    s = np.array([0.0, 1e-9, 0.013, 0.4, 1.7])
    ref = solve_ivp(lambda t, x: plant.f(x) + plant.g(x) @ u + w, (0.0, s[-1]), x0, method="DOP853",
                    rtol=1e-13, atol=1e-13, t_eval=s)
    # the reference must exist: with inputs of 1e-160 DOP853's error norm underflows to NaN and
    # it stops ("required step size is less than spacing between numbers"; found by the dev
    # profile on the Jordan block, where both held flows give the exact s^2 / 2 terms)
    assume(ref.success)
    got = plant.held(x0, u, w, compiled=compiled)(s)
    scale = 1.0 + np.abs(ref.y.T).max()
    np.testing.assert_allclose(got, ref.y.T, rtol=0, atol=2e-10 * scale)
    assert np.array_equal(got[0], x0)


def test_omnidirectional_held_flow_without_rotation_is_a_straight_line():
    robot = Omnidirectional()
    u = np.linalg.solve(robot.base, np.array([1.0, 2.0, 0.0]))  # body velocity (1, 2), no turning
    x = robot.held_flow(np.array([0.0, 0.0, 0.5]), u, np.zeros(3), np.array([2.0]))[0]
    rot = np.array([[math.cos(0.5), -math.sin(0.5)], [math.sin(0.5), math.cos(0.5)]])
    np.testing.assert_allclose(x[:2], 2.0 * rot @ [1.0, 2.0], atol=1e-14)
    assert x[2] == pytest.approx(0.5, abs=1e-15)


@pytest.mark.parametrize("plant", [SingleIntegrator(3), Omnidirectional(), Omnidirectional(L=0.3, R=0.05),
                                   LinearDrift(np.array([[0.1]]), np.array([[2.0, -1.0]])),
                                   Stack((Omnidirectional(), SingleIntegrator(2)))], ids=lambda p: p.describe())
def test_balanced_gain_is_constant_spd_and_gives_the_metric_at_the_design_state(plant):
    rng = np.random.default_rng(1)
    p = np.linspace(0.5, 3.0, plant.n)
    xd = rng.uniform(-4, 4, plant.n)
    k = plant.balanced_gain(p, xd)
    assert k.shape == (plant.m, plant.m) and np.array_equal(k, k.T)
    assert np.linalg.eigvalsh(k).min() > 0
    g = plant.g(xd)
    np.testing.assert_allclose(g @ k @ g.T, np.diag(p), atol=1e-12 * p.max())


def test_omnidirectional_balanced_gain_with_equal_position_metrics_holds_at_every_heading():
    """A metric equal on both position axes commutes with the rotation, so the constant K
    gives it at every heading (the check the issue asks for); unequal axes are rotated."""
    robot = Omnidirectional()
    k = robot.balanced_gain(np.array([2.0, 2.0, 0.1]), np.array([0.0, 0.0, 0.7]))
    for th in (-2.0, 0.0, 0.7, 3.0):
        g = robot.g(np.array([5.0, -1.0, th]))
        np.testing.assert_allclose(g @ k @ g.T, np.diag([2.0, 2.0, 0.1]), atol=1e-12)
    k2 = robot.balanced_gain(np.array([2.0, 5.0, 0.1]), np.array([0.0, 0.0, 0.7]))
    g = robot.g(np.array([0.0, 0.0, 0.7 + 0.4]))
    rot = np.array([[math.cos(0.4), -math.sin(0.4), 0], [math.sin(0.4), math.cos(0.4), 0], [0, 0, 1]])
    np.testing.assert_allclose(g @ k2 @ g.T, rot @ np.diag([2.0, 5.0, 0.1]) @ rot.T, atol=1e-12)


def test_a_plant_that_cannot_reach_every_state_has_no_balanced_gain():
    with pytest.raises(PlantError, match="does not reach all 2 states"):
        LinearDrift(np.eye(2), np.array([[1.0], [1.0]])).balanced_gain(np.ones(2), np.zeros(2))


def test_balanced_gain_of_the_paper_headings_divides_by_the_degree_scale():
    """With the headings in degrees (gradient 180/pi), the heading metric is the positions'
    over (180/pi)^2, so a radian of heading error costs what a metre of position does; each
    position axis is scaled by its own gradient at the design state."""
    space = StateSpace.from_dims({"p": 2, "th": 1})
    rho = SoftMin(parse("norm(p - [3, 4]) < 1 & abs(deg(th) - 45) < 5", space), 1.0)
    robot = Omnidirectional()
    xd = np.array([0.0, 0.0, 0.0])
    k = balanced_gain(robot, rho, xd, 10.0)
    g = robot.g(xd)
    np.testing.assert_allclose(np.diag(g @ k @ g.T), [10.0 / 0.6**2, 10.0 / 0.8**2, 10.0 / (180 / math.pi) ** 2],
                               rtol=1e-12, atol=1e-13)  # atol: the heading entry is 1e4 times smaller than K


def test_a_component_the_predicates_barely_see_gets_a_floored_metric():
    space = StateSpace.from_dims({"p": 2})
    rho = SoftMin(parse("norm(p - [3, 0]) < 1", space), 1.0)  # no gradient in p[1] at (0, 0)
    k = balanced_gain(SingleIntegrator(2), rho, np.zeros(2), 2.0)
    np.testing.assert_allclose(np.diag(k), [2.0, 2.0 / 0.1**2], rtol=1e-12)


@pytest.mark.parametrize("value, m, needle", [
    (0.0, 2, "a scalar gain must be a finite number > 0"),
    ([1.0, -1.0], 2, "one gain per input needs 2 finite numbers > 0"),
    ([[1.0, 0.0], [0.0, 1.0], [0.0, 0.0]], 2, "a gain matrix must be 2 x 2"),
    ([[1.0, 0.1], [0.2, 1.0]], 2, "must be symmetric"),
    ([[1.0, 0.0], [0.0, 0.0]], 2, "must be positive definite"),
    ("big", 2, "expected a number"),
])
def test_gain_matrix_rejects_what_is_not_spd_of_the_right_size(value, m, needle):
    with pytest.raises(SpecError, match=needle):
        gain_matrix(value, m, where="controller.gain")


def _line_law(gain):
    sp = StateSpace.from_dims({"p": 2})
    rho = SoftMin(parse("norm(p - [1, 2])^2 < 4 & p[0] - 0.5 >= 0", sp), 2.0)
    f = Funnel(rho_max=0.9, r=0.4, gamma0=5.0, gamma_inf=0.2, decay=0.7, t_star=3.0)
    return PhaseLaw(rho, f, SingleIntegrator(2), gain, 0.0)


K_FULL = np.array([[3.0, 1.2], [1.2, 2.0]])


def test_the_law_with_a_full_gain_matrix_is_k_times_the_unit_gain_law():
    law, unit = _line_law(K_FULL), _line_law(1.0)
    x, t = np.array([-0.3, 0.4]), 0.6
    np.testing.assert_allclose(law.u(x, t), K_FULL @ unit.u(x, t), rtol=1e-14)
    np.testing.assert_allclose(law.jacobian(x, t), K_FULL @ unit.jacobian(x, t), rtol=1e-13)
    assert law.scalar_gain is None and _line_law(2.5).scalar_gain == 2.5


def test_the_jacobian_with_a_full_gain_matrix_matches_central_differences():
    law = _line_law(K_FULL)
    x, t, h = np.array([-0.3, 0.4]), 0.6, 1e-6
    fd = [(law.u(x + h * e, t) - law.u(x - h * e, t)) / (2 * h) for e in np.eye(2)]
    fd.append((law.u(x, t + h) - law.u(x, t - h)) / (2 * h))
    np.testing.assert_allclose(law.jacobian(x, t), np.column_stack(fd), rtol=1e-6, atol=1e-8)


@pytest.mark.parametrize("engine", ["kernel", "numpy"])
def test_enclosures_with_a_full_gain_matrix_contain_the_jacobian(engine):
    law = _line_law(K_FULL)
    x, t = np.array([-0.3, 0.4]), 0.6
    box = Interval.around(x, np.full(2, 0.05))
    enc = enclose_law(law, box, t, t + 0.05, engine=engine)
    rng = np.random.default_rng(3)
    for _ in range(200):
        z = box.lo + rng.random(2) * (box.hi - box.lo)
        j = law.jacobian(z, t + 0.05 * rng.random())
        assert enc.jacobian.contains(j).all()


def test_the_kernel_declines_a_gain_that_couples_two_agents():
    from stlverify.certificate._kernel import compile_law

    sp = StateSpace.from_dims({"p": 1, "q": 1})
    rho = SoftMin(parse("p - 1 >= 0 & q - 1 >= 0", sp), 1.0)
    f = Funnel(rho_max=0.9, r=0.4, gamma0=5.0, gamma_inf=0.2, decay=0.7, t_star=3.0)
    plant = Stack((SingleIntegrator(1), SingleIntegrator(1)))
    assert compile_law(PhaseLaw(rho, f, plant, np.diag([1.0, 2.0]), 0.0)) is not None
    assert compile_law(PhaseLaw(rho, f, plant, K_FULL, 0.0)) is None  # the numpy engine serves it


def test_a_spec_with_a_balanced_gain_designs_k_per_phase():
    from stlverify import loads_spec
    from stlverify import assess
    from stlverify.control.law import phase_law
    from stlverify.control.gain import Balanced

    text = """[[system.plant]]
model = "omnidirectional"
components = { p = 2, th = 1 }

[task]
formula = "F[0,10] (norm(p - [3, 4]) < 1 & abs(deg(th) - 45) < 5)"

[controller]
gain = { balanced = 4.0 }
delta_u = 5.0
predicates = "split_bands"

[initial]
p = [0.0, 0.0]
th = 0.0
"""
    spec = loads_spec(text)
    assert spec.controller.gain == Balanced(4.0)
    from stlverify.control.gain import follow_factor

    law = phase_law(assess(spec), 1, spec.x0)
    g = spec.plant.g(spec.x0)
    # the balanced metric, times the factor that lets the law follow this funnel's edge (about 5 here)
    factor = law.gain[0, 0] / balanced_gain(spec.plant, law.rho, spec.x0, 4.0)[0, 0]
    assert factor > 1.0
    assert factor == pytest.approx(follow_factor(spec.plant, law.rho, law.funnel, law.gain / factor, spec.x0))
    np.testing.assert_allclose(np.diag(g @ law.gain @ g.T) / factor,
                               [4.0 / 0.6**2, 4.0 / 0.8**2, 4.0 / (180 / math.pi) ** 2],
                               rtol=1e-12, atol=1e-13)  # atol: the heading entry is 1e4 times smaller than K


def _law_rate_and_edge(spec_path, k=1):
    from stlverify import load_spec
    from stlverify.control.assessment import assess
    from stlverify.control.law import phase_law

    spec = load_spec(spec_path)
    a = assess(spec)
    law = phase_law(a, k, spec.x0)
    b = law.plant.g(spec.x0).T @ law.rho.gradient(spec.x0)
    f = law.funnel
    return float(b @ law.gain @ b), f.decay * (f.gamma0 - f.gamma_inf), law


def test_a_teams_balanced_gain_grows_until_the_law_can_follow_the_funnels_edge(tmp_path):
    # 24 robots: the soft-min spreads grad rho over 95 predicates and the balanced gain alone
    # moves rho 17 times slower than the lower edge rises; with the factor the law at
    # |eps| = EPS_FOLLOW moves rho exactly as fast as the edge
    from stlverify.control.gain import EPS_FOLLOW, balanced_gain
    from stlverify.testing.teams import chain_team

    path = tmp_path / "team24.toml"
    path.write_text(chain_team(24))
    c, edge, law = _law_rate_and_edge(path)
    assert EPS_FOLLOW * c == pytest.approx(edge, rel=1e-9)
    plain = balanced_gain(law.plant, law.rho, _x0(path), 20.0)
    factor = law.gain[0, 0] / plain[0, 0]
    np.testing.assert_allclose(law.gain, factor * plain, rtol=1e-12)  # the balanced gain, scaled as a whole
    assert factor > 3.0


def _x0(path):
    from stlverify import load_spec

    return load_spec(path).x0


def test_the_papers_balanced_gain_is_left_as_it_is():
    # the paper's robots: the law at |eps| = EPS_FOLLOW already outruns the edge, so the factor is 1
    from pathlib import Path

    from stlverify.control.gain import EPS_FOLLOW, balanced_gain

    path = Path(__file__).resolve().parents[1] / "examples" / "paper_three_robots.toml"
    c, edge, law = _law_rate_and_edge(path)
    assert EPS_FOLLOW * c > edge
    np.testing.assert_array_equal(law.gain, balanced_gain(law.plant, law.rho, _x0(path), 20.0))


def test_the_jordan_blocks_held_flow_is_exact_where_solve_ivp_gives_up():
    """x' = A x + c with A = [[0, 1], [0, 0]] and c of 1e-160: x(s) = (c0 s + c1 s^2 / 2, c1 s),
    which DOP853 cannot follow (its error norm underflows); both held flows give it."""
    plant = LinearDrift(np.array([[0.0, 1.0], [0.0, 0.0]]), np.eye(2))
    c = np.array([2.2e-160, 1.1e-160])
    s = np.array([0.0, 1e-9, 0.013, 0.4, 1.7])
    exact = np.column_stack([c[0] * s + c[1] * s**2 / 2, c[1] * s])
    for compiled in (False, True):
        got = plant.held(np.zeros(2), c, np.zeros(2), compiled=compiled)(s)
        np.testing.assert_allclose(got, exact, rtol=1e-13, atol=0)
