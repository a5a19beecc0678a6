"""Expression plants: the spec table, the model against the built-in robot, the integrator,
Assumption 1, concavity, and check_plant on every model."""

import math
from fractions import Fraction

import numpy as np
import pytest
import scipy.integrate

from stlverify import AssumptionError, Interval, PlantError, SpecError, assess, loads_spec
from stlverify.control._integrator import _A, _B, _C, _E, _P
from stlverify.control.concavity import Proof, prove_concave
from stlverify.control.plants import LinearDrift, Omnidirectional, SingleIntegrator, Stack
from stlverify.control.expression_plant import ExpressionPlant
from stlverify.core.errors import PlantCheckFailure
from stlverify.testing.plantcheck import check_plant

ROBOT_G = [["2*R*sin(th)/3", "2*R*cos(th + pi/6)/3", "-2*R*sin(th + pi/3)/3"],
           ["-2*R*cos(th)/3", "2*R*sin(th + pi/6)/3", "2*R*cos(th + pi/3)/3"],
           ["R/(3*L)", "R/(3*L)", "R/(3*L)"]]


def robot(**params):
    return ExpressionPlant.from_expressions({"p": 2, "th": 1}, inputs=3, g=ROBOT_G,
                                            params={"R": "0.02", "L": "0.2", **params}, where="robot")


def test_the_robot_as_expressions_is_the_built_in_robot():
    built, mine = Omnidirectional(), robot()
    rng = np.random.default_rng(1)
    for _ in range(20):
        x = rng.uniform(-5, 5, 3)
        assert np.allclose(mine.g(x), built.g(x), rtol=1e-14, atol=1e-17)
        assert np.allclose(mine.dg_dx(x), built.dg_dx(x), rtol=1e-14, atol=1e-17)
        box = Interval(x - 0.01, x + 0.01)
        u = rng.normal(0, 50, 3)
        v_mine, v_built = mine.enclose_velocity(box, u), built.enclose_velocity(box, u)
        # as tight as the closed form Rot(th) (M u): the grouped g u (and its mean-value form)
        assert np.all(v_mine.hi - v_mine.lo <= 1.05 * (v_built.hi - v_built.lo) + 1e-12 * np.abs(v_built.hi))
    assert mine.gram_lambda_min() == pytest.approx(built.gram_lambda_min(), rel=1e-12)


def test_the_integrated_flow_of_the_robot_is_its_closed_form():
    built, mine = Omnidirectional(), robot()
    x0, u, w = np.array([1.0, -2.0, 0.3]), np.array([20.0, -35.0, 12.0]), np.array([0.01, -0.02, 0.003])
    s = np.linspace(0.0, 3.0, 61)
    exact, got = built.held(x0, u, w)(s), mine.held(x0, u, w)(s)
    assert np.array_equal(got[0], x0)
    assert np.max(np.abs(got - exact)) <= 1e-9 * (1 + np.max(np.abs(exact)))


def test_the_integrator_is_dormand_and_prince_with_its_continuous_extension():
    ref = scipy.integrate.RK45  # an independent copy of the tableau
    assert np.allclose(_C[:6], ref.C, atol=1e-15)
    assert np.allclose(_A[:6, :5], ref.A, atol=1e-15)
    assert np.allclose(_B[:6], ref.B, atol=1e-15)
    assert np.allclose(np.abs(_E), np.abs(ref.E), atol=1e-15)
    assert np.allclose(_P, ref.P, atol=1e-13)
    assert np.allclose(_P.sum(axis=1), _B, atol=1e-15)  # the extension reaches the step's end


def test_the_spec_table_reads_exact_numbers_and_names_every_malformed_field():
    base = '''
[[system.plant]]
model = "expression"
components = {{ x = 1 }}
inputs = 1
{extra}

[task]
formula = "F[0,5] (x > 1 & x < 3)"

[controller]
gain = 1.0
delta_u = 1.0

[initial]
x = 0.5
'''
    spec = loads_spec(base.format(extra='g = [["1 + k*x^2"]]\nparams = { k = 0.1 }'))
    assert spec.plant.params == {"k": Fraction(1, 10)}
    for extra, message in [
        ('g = [["1", "2"]]', "expected 1 rows (one per state coordinate: x) of 1 expressions"),
        ('g = [["1"]]\nf = ["0", "0"]', "system.plant[1].f: expected 1 expressions"),
        ('g = [["1"]]\ndomain = { y = [0, 1] }', "domain.y: not a component of this plant"),
        ('g = [["1"]]\ndomain = { x = [1, 0] }', "expected an interval [lo, hi] with lo < hi"),
        ('g = [["1"]]\nparams = { k = "a" }', "params.k: expected a finite number"),
        ('g = [["1"]]\nparams = { deg = 1 }', "reserved word"),
        ('g = [["1 + foo"]]', "g[0][0]: line 1, column 5: unknown name 'foo'"),
    ]:
        with pytest.raises(SpecError) as info:
            loads_spec(base.format(extra=extra))
        assert message in str(info.value), (extra, str(info.value))
    with pytest.raises(SpecError, match="inputs: expected the number of inputs"):
        loads_spec(base.format(extra='g = [["1"]]').replace("inputs = 1", "inputs = 0"))


def test_a_model_that_fails_assumption_1_is_refused_with_the_state_where_it_does():
    unicycle = ExpressionPlant.from_expressions({"x": 3}, inputs=2, g=[["cos(x[2])", "0"], ["sin(x[2])", "0"], ["0", "1"]],
                                                domain={"x": [[-5, 5], [-5, 5], [-3, 3]]})
    assert unicycle.gram_lambda_min() <= 0.0
    assert "singular" in unicycle.why_singular() and "x[0] = " in unicycle.why_singular()
    harvest = ExpressionPlant.from_expressions({"x": 1}, inputs=1, g=[["x"]], domain={"x": [0.2, 5]})
    assert harvest.gram_lambda_min() == pytest.approx(0.04, rel=1e-12)


def test_concavity_is_proven_by_dcp_by_the_hessian_on_the_domain_or_not_at_all():
    from stlverify import StateSpace, parse

    space = StateSpace.from_dims({"x": 1, "y": 1})
    lo, hi = np.array([-1.0, -1.0]), np.array([1.0, 1.0])
    assert prove_concave(parse("(x - 2)^2 + y^2 < 1", space), lo, hi).proof is Proof.DCP
    assert prove_concave(parse("cos(x) + cos(y) > 1", space), lo, hi).proof is Proof.HESSIAN
    not_concave = prove_concave(parse("cos(3*x) > 0.5", space), lo, hi)
    assert not_concave.proof is Proof.NONE and "x in [" in not_concave.detail
    assert prove_concave(parse("cos(x) > 0", space), np.full(2, -np.inf), np.full(2, np.inf)).proof is Proof.NONE


NOT_CONCAVE = '''
[[system.plant]]
model = "expression"
components = {{ x = 1 }}
inputs = 1
g = [["1"]]
{domain}

[task]
formula = "F[0,5] (norm(x - 0.5) < 1 & cos(3*x) > 0.5)"
eta = 8.0

[controller]
gain = 1.0
delta_u = 1.0

[initial]
x = -0.2
'''


def test_rho_opt_of_a_predicate_not_proven_concave_is_bounded_by_branch_and_bound():
    a = assess(loads_spec(NOT_CONCAVE.format(domain="domain = { x = [-1, 2] }")))
    p = a.phases[0]
    assert p.bound is not None and p.bound.lower <= p.bound.upper <= p.bound.lower + 1e-3
    assert p.bound.lower <= p.rho_opt <= p.bound.upper  # the better of the local solver and the search: attained
    with pytest.raises(AssumptionError, match="needs a bounded domain"):
        assess(loads_spec(NOT_CONCAVE.format(domain="")))


@pytest.mark.parametrize("plant", [
    SingleIntegrator(2), LinearDrift(np.array([[0.0, 1.0], [-2.0, -0.3]]), np.eye(2)), Omnidirectional(),
    Stack((Omnidirectional(), SingleIntegrator(1))), robot(),
    ExpressionPlant.from_expressions({"x": 2}, inputs=2, f=["0.3*x[0]*(1 - x[0]/4)", "-x[1]"],
                                     g=[["x[0]", "0"], ["0", "1 + sin(x[1])^2"]], domain={"x": [[0.2, 6], [-3, 3]]}),
], ids=["integrator", "linear", "robot", "stack", "robot-expressions", "populations"])
def test_every_model_passes_check_plant(plant):
    report = check_plant(plant, boxes=25, seed=3)
    assert report.boxes >= 20 and report.values_checked == report.points * plant.n * (1 + plant.m) > 0


class _WrongCrest(Omnidirectional):
    """A hand-written robot whose g enclosure misses cos's crest: the fault check_plant must find."""

    def enclose_g_dg(self, box):
        g, dg = Omnidirectional.enclose_g_dg(self, box)
        mid = 0.5 * (g.lo + g.hi)
        return Interval(np.minimum(mid, g.lo + 0.3 * (g.hi - g.lo)), np.maximum(mid, g.hi - 0.3 * (g.hi - g.lo))), dg


class _WrongDerivative(Omnidirectional):
    def dg_dx(self, x):
        return -Omnidirectional.dg_dx(self, x)


@pytest.mark.parametrize("plant, found", [(_WrongCrest(), "enclosure"), (_WrongDerivative(), "dg/dx")])
def test_check_plant_finds_a_hand_written_models_fault(plant, found):
    with pytest.raises(PlantCheckFailure, match=found):
        check_plant(plant, boxes=25, seed=3)


def test_a_parameter_changed_keeps_the_shape_and_the_compiled_code():
    a, b = robot(), robot().with_params({"R": Fraction(21, 1000)})
    assert a.model.bundle.key == b.model.bundle.key and a.model.functions() is b.model.functions()
    assert b.g(np.zeros(3))[2, 0] == pytest.approx(0.021 / 0.6)
    with pytest.raises(PlantError, match="no parameter Q"):
        a.with_params({"Q": 1})
