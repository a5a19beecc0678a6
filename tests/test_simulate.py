import numpy as np
import pytest
from scipy.integrate import solve_ivp

from stlverify import LinearDrift, Omnidirectional, SingleIntegrator, SoftMin, Stack, StateSpace, parse
from stlverify.control.law import PhaseLaw
from stlverify.core.errors import StlVerifyError
from stlverify.control.funnel import Funnel, FunnelChoices, design
from stlverify.sim.noise import PiecewiseConstant
from stlverify.sim.rules import Continuous, FixedThreshold, Threshold
from stlverify.sim.loop import HoldEnd, run_phase


def _line(gain=5.0):
    sp = StateSpace.from_dims({"x": 1})
    rho = SoftMin(parse("2*x - 1 >= 0", sp), 1.0)  # h = 2x - 1, unbounded above: fine for a short run
    x0 = np.array([0.0])
    d = design("F", 0.0, 5.0, start=0.0, rho0=float(rho.value(x0)), rho_opt=10.0, choices=FunnelChoices(rho_max=3.0))
    return PhaseLaw(rho, d.funnel, SingleIntegrator(1), gain, 0.0), x0


def test_trigger_time_equals_the_analytic_crossing():
    law, x0 = _line(gain=5.0)
    t0 = 1.0  # at t = 0 the auto funnel puts x0 at xi = -1/2, where u = 0
    run = run_phase(law, x0, t0, 1.5, controller=FixedThreshold(0.05), delta_u=1.0)
    first = run.segments[0]
    u_hat = law.u(x0, t0)[0]
    assert abs(u_hat) > 1.0  # so the state event comes before the time event
    analytic = t0 + 0.05 / abs(u_hat)
    assert first.cause is HoldEnd.STATE
    assert abs(first.t1 - analytic) <= 1e-9
    assert abs(run.segments[1].x0[0] - x0[0] - np.sign(u_hat) * 0.05) <= 1e-12


def test_certified_hold_keeps_u_within_delta_u_and_the_funnel():
    sp = StateSpace.from_dims({"p": 2})
    rho = SoftMin(parse("norm(p - [1, 2])^2 < 4 & p[0] - 0.5 >= 0", sp), 2.0)
    x0 = np.array([-1.0, -0.5])
    d = design("F", 0.0, 4.0, start=0.0, rho0=float(rho.value(x0)), rho_opt=0.95, choices=FunnelChoices())
    law = PhaseLaw(rho, d.funnel, SingleIntegrator(2), 3.0, 0.0)
    noise = PiecewiseConstant.seeded(2, 0.05, hold=0.3, horizon=4.0, seed=1)
    for aniso in (False, True):
        run = run_phase(law, x0, 0.0, 3.0, controller=Threshold(aniso=aniso), delta_u=0.5, noise=noise)
        assert run.ok, run.message
        worst, margin = 0.0, np.inf
        for s in run.segments:
            ts = np.linspace(s.t0, s.t1, 25)
            xs = np.array([s.state(t) for t in ts])
            worst = max(worst, float(np.abs(law.u_many(xs, ts) - s.u_hat).max()))
            margin = min(margin, float(law.funnel.margin(rho.value(xs), ts).min()))
            gaps = np.diff([seg.t0 for seg in run.segments])
        assert worst <= 0.5
        assert margin > 0
        taus = np.array([s.tau for s in run.segments[:-1]])
        assert np.all(gaps >= taus - 1e-12)  # observed inter-event times respect the Zeno bound


def test_continuous_run_matches_an_independent_integration_of_rho():
    law, x0 = _line(gain=2.0)
    run = run_phase(law, x0, 0.0, 4.0, controller=Continuous(), delta_u=1.0, rtol=1e-11, atol=1e-13)
    assert run.ok
    f = law.funnel

    # for h = 2x - 1 and g = 1: rho' = 2 x' = -4 k eps((rho - rho_max) / gamma(t))
    def rho_dot(t, r):
        return [-4.0 * law.scalar_gain * float(Funnel.eps((r[0] - f.rho_max) / f.gamma(t)))]

    ref = solve_ivp(rho_dot, (0.0, 4.0), [float(law.rho.value(x0))], method="DOP853", rtol=1e-12, atol=1e-14,
                    dense_output=True)
    for t in np.linspace(0, 4, 41):
        assert abs(float(law.rho.value(run.state(t))) - ref.sol(t)[0]) <= 1e-7


def test_a_run_that_leaves_the_funnel_is_reported_not_raised():
    law, x0 = _line(gain=0.01)  # far too weak to follow the funnel
    run = run_phase(law, x0, 0.0, 5.0, controller=FixedThreshold(0.5), delta_u=1.0)
    assert not run.ok and run.message.startswith("left the funnel through its lower edge at t = ")
    assert "rho rose at" in run.message and "while the edge rose at" in run.message
    # the exit is located by an event: the last state sits on the lower edge
    t_exit = run.segments[-1].t1
    assert run.segments[-1].cause is HoldEnd.FUNNEL
    assert law.xi(run.state(t_exit), t_exit) == pytest.approx(-1.0, abs=1e-9)



def test_the_continuous_law_in_eps_coordinates_leaves_only_where_a_double_cannot_hold_it():
    """Gain 0.01 is far too weak to follow the funnel, yet the exact law keeps the state
    inside (Theorem 1: eps grows without bound).  Integrated in eps, the law holds the lower
    edge at eps = -45 (an independent integration of the one-dimensional eps equation at two
    precisions agrees, and so does the closed form of its stiff limit), so the run reports
    the exit where |eps| passes the 29.9 that a double resolves, and says so; integrated in
    x, the state's error of ``rtol |x|`` decided where it left."""
    from stlverify.control.funnel import EPS_RESOLVABLE
    from stlverify.sim.rules import Hold
    from stlverify.sim.loop import _continuous_segment
    from stlverify.sim.noise import ZeroNoise

    law, x0 = _line(gain=0.01)
    f, k = law.funnel, law.scalar_gain
    # the exact law, integrated past the double's limit
    seg, _ = _continuous_segment(law, Hold(0.0, x0.copy(), None, 5.0), ZeroNoise(1), 5.0, 1e-9, 1e-12, eps_stop=60.0)
    assert seg.cause is HoldEnd.END
    ts = np.linspace(0.0, 5.0, 51)
    eps = seg.trajectory.aux(ts)[:, 0]

    # rho' = 2 x' = -4 k eps; eps' = (2 + 2 cosh eps) (rho' + gamma' / (1 + e^eps)) / gamma
    def eps_dot(t, e):
        return [(2 + 2 * np.cosh(e[0])) * (-4 * k * e[0] + float(f.dgamma(t)) / (1 + np.exp(e[0]))) / float(f.gamma(t))]

    refs = [solve_ivp(eps_dot, (0.0, 5.0), [0.0], method="LSODA", rtol=r, atol=1e-12, dense_output=True) for r in
            (1e-9, 1e-12)]  # (Radau and BDF stop at the edge: "required step size is less than spacing")
    assert all(r.status == 0 for r in refs)
    for r in refs:
        assert np.max(np.abs(r.sol(ts)[0] - eps)) <= 1e-6 * np.max(np.abs(eps))
    # at the edge rho rises with it: -4 k eps = -gamma', so eps = gamma' / (4 k), the closed
    # form of the stiff limit; it holds to 1e-4 while eps < -20 (t <= 3 s), and the lag
    # grows to 3 % at t = 5 s, where eps = -6 and the limit is no longer stiff
    edge = (ts >= 1.5) & (ts <= 3.0)
    assert np.allclose(eps[edge], f.dgamma(ts[edge]) / (4 * k), rtol=1e-4)
    assert np.min(eps) < -40  # 1 + xi = e^eps < 5e-18, far below x's resolution

    # the run: the exit where a double's eps stops, at eps = -29.93, found in eps itself
    run = run_phase(law, x0, 0.0, 5.0, controller=Continuous(), delta_u=1.0)
    assert not run.ok and run.message.startswith("left the funnel through its lower edge at t = ")
    t_exit = run.segments[-1].t1
    assert run.segments[-1].trajectory.aux(np.array([t_exit]))[0, 0] == pytest.approx(-EPS_RESOLVABLE, rel=1e-4)  # eps moves fast there
    first = ts[np.argmax(eps <= -EPS_RESOLVABLE)]
    assert first - 0.1 <= t_exit <= first
    assert "beyond the |eps| <= 29.9 that double precision resolves" in run.message

    # gain 0.015: the exact law holds the edge at eps = -29.65, inside what a double gives,
    # so the run completes; integrated in x at rtol 1e-9 the same law left the funnel at
    # t = 1.48, an exit that was the integrator's
    law, x0 = _line(gain=0.015)
    run = run_phase(law, x0, 0.0, 5.0, controller=Continuous(), delta_u=1.0)
    assert run.ok, run.message
    ts = np.linspace(0.0, 5.0, 5001)
    eps = run.segments[0].trajectory.aux(ts)[:, 0]
    assert -EPS_RESOLVABLE < np.min(eps) < -29.0

    def x_dot(t, x):
        xi = min(max(law.xi(x, t), -1 + 1e-15), -1e-15)
        return law._u(x, xi)

    def at_edge(t, x):
        xi = law.xi(x, t)
        return min(1 + xi, -xi)
    at_edge.terminal, at_edge.direction = True, -1
    in_x = solve_ivp(x_dot, (0.0, 5.0), x0, method="LSODA", rtol=1e-9, atol=1e-12, events=at_edge)
    assert in_x.status == 1 and in_x.t[-1] < 2.0


TWO_PHASES = """
[[system.plant]]
model = "single_integrator"
components = { p = 2 }

[task]
formula = "F[0,4] norm(p - [2, 0])^2 < 1 & G[5,8] norm(p - [0, 2])^2 < 1"
eta = 2.0

[controller]
gain = 3.0
delta_u = 0.5

[initial]
p = [0.0, 0.0]
"""


@pytest.mark.parametrize("controller", [Continuous(), Threshold(aniso=True)], ids=["continuous", "etc-aniso"])
def test_hybrid_run_satisfies_a_two_phase_task(controller):
    from stlverify import loads_spec, robustness
    from stlverify import assess
    from stlverify.logic.semantics import Signal
    from stlverify.sim.loop import run_task

    a = assess(loads_spec(TWO_PHASES))
    run = run_task(a, controller=controller)
    assert run.ok, run.message
    ts = np.linspace(0.0, 8.0, 801)
    xs = np.array([run.state(t) for t in ts])
    rob = robustness(a.spec.formula, Signal(ts, xs))[0]
    assert rob > 0  # theta satisfied, judged by the exact monitor on the run
    # phase 1 (F[0,4], auto t* = 3.2) ends at 3.2; phase 2's funnel starts there, with
    # t* = a = 5 in absolute time, i.e. 1.8 after the switch
    assert run.phases[1].law.start == pytest.approx(3.2) and run.phases[1].law.funnel.t_star == pytest.approx(1.8)


def test_sampled_rule_triggers_only_on_the_100_hz_grid_and_may_overshoot():
    from stlverify.sim.rules import Sampled

    law, x0 = _line(gain=5.0)
    run = run_phase(law, x0, 1.0, 1.5, controller=Sampled(period=0.01), delta_u=1.0)
    assert run.ok, run.message
    t_i = run.triggers
    assert np.allclose(np.round((t_i - 1.0) / 0.01), (t_i - 1.0) / 0.01, atol=1e-9)  # multiples of the period
    # a state trigger is seen only at a sample, after the state has left its region: the
    # exact rule (event location) triggers at the crossing itself, never later
    over = [np.abs(s.state(s.t1) - s.x0).max() - s.delta_x.max() for s in run.segments if s.cause is HoldEnd.STATE]
    assert over and min(over) > 0
    exact = run_phase(law, x0, 1.0, 1.5, controller=Threshold(), delta_u=1.0)
    assert exact.segments[0].t1 <= run.segments[0].t1
    assert np.abs(exact.segments[0].state(exact.segments[0].t1) - x0).max() <= exact.segments[0].delta_x.max() + 1e-12


def test_holding_eps_matches_its_closed_form_and_says_when_a_double_cannot_give_it():
    """psi = (x - c)^2 < 1 on x' = x + u: grad rho = 2 (c - x), so holding rho at the upper
    edge needs k eps 4 (c - x)^2 >= 2 (c - x) x, i.e. eps >= x / (2 k (c - x)), which grows
    without bound towards the maximiser c where the drift still pushes."""
    from stlverify.control.funnel import EPS_RESOLVABLE
    from stlverify.control.plants import LinearDrift
    from stlverify.sim.diagnosis import demand

    sp = StateSpace.from_dims({"x": 1})
    c, k, w = 0.625, 2.0, 0.1
    rho = SoftMin(parse(f"norm(x - {c})^2 < 1", sp), 1.0)
    f = Funnel(rho_max=0.99, r=0.5, gamma0=0.02, gamma_inf=0.01, decay=0.7, t_star=1.0)
    law = PhaseLaw(rho, f, LinearDrift(np.array([[1.0]]), np.array([[1.0]])), k, 0.0)
    for x in (0.1, 0.5, 0.6, 0.62):
        up, low = law.holding_eps(np.array([x]), 0.3, w)
        grad = 2 * (c - x)
        assert up == pytest.approx((grad * x + w * grad) / (k * grad**2), rel=1e-12)
        assert low == pytest.approx((grad * x - w * grad + float(f.dgamma(0.3))) / (k * grad**2), rel=1e-12)
    assert law.holding_eps(np.array([c]), 0.3) == (np.inf, -np.inf)
    near = np.array([0.6249])
    assert "not realisable at gain 2" in demand(law, near, 0.3, 0.0, -1e-3)
    assert law.holding_eps(near, 0.3)[0] > EPS_RESOLVABLE > 29.9
    far = demand(law, np.array([0.1]), 0.3, 0.0, -1e-3)  # eps = 0.1 / (2 k 0.525): xi within 0.49 of the edge
    assert "needs eps = 0.04762" in far and "which this run resolves" in far
    # x = 76 c / 77 needs eps = x / (2k (c - x)) = 19 at k = 2, i.e. xi within 5.6e-9 of the
    # edge: rtol 1e-10 resolves that (to about 5.5e-11, with room for the estimate's factor
    # of 10), rtol 1e-6 does not
    x19 = np.array([76.0 * c / 77.0])
    assert law.holding_eps(x19, 0.3)[0] == pytest.approx(19.0, rel=1e-9)
    assert "which this run resolves" in demand(law, x19, 0.3, 0.0, -1e-3, rtol=1e-10)
    assert "may be the integration's" in demand(law, x19, 0.3, 0.0, -1e-3, rtol=1e-6)
    # an input held within delta of the law's pushes rho by up to delta |v| more, v = 2 (c - x):
    # holding the edge then needs eps = 19 + delta / (k |v|), and a double covers
    # delta <= (29.9 - 19) k |v|
    v = 2 * (c - x19[0])
    assert law.holding_eps(x19, 0.3, 0.0, held=6 * k * v)[0] == pytest.approx(25.0, rel=1e-9)
    held = demand(law, x19, 0.3, 0.0, -1e-3, rtol=1e-10, held=6 * k * v)
    assert held.endswith(f"with the input held up to delta_u = {6 * k * v:g} from the law's, eps = 25")  # a double gives it
    text = demand(law, x19, 0.3, 0.0, -1e-3, rtol=1e-10, held=1.0)
    most = (EPS_RESOLVABLE - 19.0) * k * v
    assert f"eps = {19.0 + 1.0 / (k * v):.4g}, beyond" in text and f"one within {most:.3g} is" in text


CLOSED_FORM_PLANTS = [
    SingleIntegrator(2),
    LinearDrift(np.array([[0.0, 1.0], [-2.0, -0.5]]), np.array([[1.0, 0.0], [0.3, 2.0]])),  # eigenvectors
    LinearDrift(np.array([[0.0, 1.0], [0.0, 0.0]]), np.eye(2)),  # a Jordan block: no eigenvector basis
    Omnidirectional(L=0.3, R=0.05),
    Stack((Omnidirectional(L=0.3, R=0.05), SingleIntegrator(1))),
    Stack((Omnidirectional(), Omnidirectional(L=0.3, R=0.05))),  # the team's flow, all robots at once
]


def _ball_law(plant):
    """Into a ball, under the balanced gain (``g K g^T = I``: every plant moves like a unit-gain
    single integrator, the robots too)."""
    sp = StateSpace.from_dims({"x": plant.n})
    centre = ", ".join(["1.5"] * plant.n)
    rho = SoftMin(parse(f"norm(x - [{centre}])^2 < 4", sp), 1.0)
    x0 = np.linspace(-0.5, 0.3, plant.n)
    d = design("F", 0.0, 2.0, start=0.0, rho0=float(rho.value(x0)), rho_opt=4.0, choices=FunnelChoices())
    return PhaseLaw(rho, d.funnel, plant, plant.balanced_gain(np.ones(plant.n), x0), 0.0), x0


@pytest.mark.parametrize("plant", CLOSED_FORM_PLANTS, ids=lambda p: p.describe() + (str(p.A[1, 0]) if p.name == "linear" else ""))
def test_closed_form_holds_match_solve_ivp_at_tight_tolerances(plant):
    """The first 30 updates of a run with every hold in closed form and with every hold
    through ``solve_ivp`` (rtol 1e-12, atol 1e-14): the same updates, at the same times and
    states to 1e-9, inside the holds too (across the noise's jumps)."""
    law, x0 = _ball_law(plant)
    probe = run_phase(law, x0, 0.0, 1.0, controller=Threshold(), delta_u=0.5, max_triggers=5)
    # the noise jumps twice per hold on average, so holds straddle jumps
    noise = PiecewiseConstant.seeded(plant.n, 0.05, hold=0.5 * float(np.mean(np.diff(probe.triggers))), horizon=2.0,
                                     seed=3)
    closed, ode = (run_phase(law, x0, 0.0, 1.0, controller=Threshold(), delta_u=0.5, noise=noise, rtol=1e-12,
                             atol=1e-14, max_triggers=30, flow=flow) for flow in ("closed", "ode"))
    assert closed.status is ode.status and len(closed.segments) == len(ode.segments) > 5, (closed.message, ode.message)
    assert type(closed.segments[0].trajectory).__name__ == "_Held" and type(ode.segments[0].trajectory).__name__ == "_Ode"
    scale = float(np.abs([s.x0 for s in ode.segments]).max())
    np.testing.assert_allclose(closed.triggers, ode.triggers, rtol=1e-9, atol=1e-12)
    for sc, so in zip(closed.segments, ode.segments):
        assert sc.cause is so.cause
        np.testing.assert_allclose(sc.x0, so.x0, rtol=1e-9, atol=1e-9 * scale)
        ts = np.linspace(max(sc.t0, so.t0), min(sc.t1, so.t1), 9)
        np.testing.assert_allclose(sc.states(ts), so.states(ts), rtol=1e-9, atol=1e-9 * scale)
    cuts = sum(len(s.trajectory.cuts) > 1 for s in closed.segments)
    assert cuts > 0  # some hold straddles a jump of the noise


def test_an_unknown_flow_is_refused_with_the_choices():
    law, x0 = _line()
    with pytest.raises(StlVerifyError, match="flow='exact': expected one of closed, ode"):
        run_phase(law, x0, 0.0, 1.0, controller=Threshold(), delta_u=1.0, flow="exact")


def test_edge_gap_is_the_larger_of_the_state_s_and_the_hold_point_s_distance_to_the_edge():
    """The same law as above: at x = 76 c / 77 holding the upper edge needs eps = 19 (without
    noise), i.e. the law's hold point is 1 / (1 + e^19) = 5.6e-9 from the edge in xi."""
    from stlverify.control.plants import LinearDrift
    from stlverify.sim.diagnosis import STIFF_EDGE_GAP, edge_gap

    sp = StateSpace.from_dims({"x": 1})
    c, k = 0.625, 2.0
    rho = SoftMin(parse(f"norm(x - {c})^2 < 1", sp), 1.0)
    x19 = np.array([76.0 * c / 77.0])
    r19 = float(rho.value(x19))
    hold = 1.0 / (1.0 + np.exp(19.0))
    for distance, expected in ((1e-11, hold), (1e-3, 1e-3)):  # the state nearer the edge than the hold point, then farther
        gamma = 0.02
        f = Funnel(rho_max=r19 + distance * gamma, r=0.5, gamma0=gamma, gamma_inf=gamma, decay=0.0, t_star=1.0)
        law = PhaseLaw(rho, f, LinearDrift(np.array([[1.0]]), np.array([[1.0]])), k, 0.0)
        assert law.xi(x19, 0.3) == pytest.approx(-distance, rel=1e-2)
        assert edge_gap(law, x19, 0.3, 0.0) == pytest.approx(expected, rel=1e-3)
    assert hold < STIFF_EDGE_GAP < 1e-3
    # outside the funnel there is no gap to speak of
    f = Funnel(rho_max=r19 - 1e-3, r=0.5, gamma0=0.02, gamma_inf=0.02, decay=0.0, t_star=1.0)
    law = PhaseLaw(rho, f, LinearDrift(np.array([[1.0]]), np.array([[1.0]])), k, 0.0)
    assert edge_gap(law, x19, 0.3, 0.0) == np.inf


def test_a_budget_stop_at_a_stiff_edge_fails_zeno_but_is_judged_up_to_the_stop_when_accepted():
    """The stored case where x' = x + u climbs a squared ball's slope to its upper edge: 100
    triggers reach the edge's sliver (t = 0.169), where the budget stops the run."""
    from pathlib import Path

    from stlverify.testing.capture import PARTIAL_CHECKS
    from stlverify.sim.diagnosis import STIFF_EDGE_GAP
    from stlverify.sim.loop import RunStatus
    from stlverify.testing.store import read_case
    from stlverify.testing.verdicts import judge

    case = read_case(Path(__file__).resolve().parents[1] / "counterexamples" / "certified-etc-linear-always"
                     / "49044147deaf5c9b.json")
    spec, tr = case.scenario.run(max_triggers=100)
    assert tr.status is RunStatus.TRIGGER_BUDGET and tr.edge_gap <= STIFF_EDGE_GAP
    whole = {v.check: v for v in judge(tr, spec)}
    assert not whole["zeno"].holds and "more than 100 triggers" in whole["zeno"].message
    part = judge(tr, spec, PARTIAL_CHECKS, partial=True)
    assert [v.check for v in part] == list(PARTIAL_CHECKS) and all(v.holds for v in part), part
    assert "smallest inter-event time minus certified tau" in part[2].message
