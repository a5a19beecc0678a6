"""Each check driven to its own threshold on a synthetic trace: a real run's trace with one
array replaced, so the decision logic is tested where a whole run rarely puts it."""

import dataclasses
import math

import numpy as np
import pytest

from stlverify.testing.scenario import Scenario
from stlverify.sim.loop import RunStatus
from stlverify.sim.traces import event_slack
from stlverify.testing.verdicts import deviation, funnel, numerics, zeno

from .test_verdicts import SPEC


@pytest.fixture(scope="module")
def run():
    spec, tr = Scenario(SPEC, "etc", None, 0.0, (), (), source="t").run()
    assert tr.ok and len(tr.phases) == 1
    return spec, tr


def _with(tr, **arrays):
    p = dataclasses.replace(tr.phases[0], **arrays)
    return dataclasses.replace(tr, phases=(p,))


@pytest.mark.parametrize("smallest, holds", [(1e-300, True), (0.0, False), (-1e-300, False)])
def test_funnel_holds_only_strictly_inside(run, smallest, holds):
    """The funnel is the open interval rho_max - gamma < rho < rho_max: a sampled margin of 0
    without any exit event is a violation."""
    spec, tr = run
    margin = np.full(tr.phases[0].t.size, 0.25)
    margin[margin.size // 2] = smallest
    v = funnel(_with(tr, margin=margin), spec)
    assert bool(v.holds) is holds and v.margin == smallest and v.time == tr.phases[0].t[margin.size // 2]


@pytest.mark.parametrize("step, holds", [(0, True), (1, False), (-1, True)])
def test_deviation_holds_up_to_delta_u_inclusive(run, step, holds):
    spec, tr = run
    du = float(spec.controller.delta_u)
    d = np.full(tr.phases[0].t.size, 0.5 * du)
    d[3] = du if step == 0 else np.nextafter(du, math.inf if step > 0 else -math.inf)
    v = deviation(_with(tr, deviation=d), spec)
    assert bool(v.holds) is holds and v.margin == du - d[3]


def test_zeno_holds_at_tau_and_fails_one_ulp_below_what_numerics_can_take_off(run):
    spec, tr = run
    t0, tau = 1.0, 0.125
    triggers = np.array([t0, t0 + tau])
    taus = np.array([tau, np.nan])
    res = np.zeros(2)
    slack = float(event_slack(triggers, taus, res)[0])
    assert 0 < slack < 1e-8
    at = _with(tr, triggers=triggers, tau=taus, resolution=res)
    assert zeno(at, spec).holds
    # the earliest second trigger that numerics can still explain (step ulps down from
    # t0 + tau - slack until the excess, computed as the check does, is no longer positive)
    def excess(second):
        trig = np.array([t0, second])
        return float((second - t0) - tau + event_slack(trig, taus, res)[0])

    b = t0 + tau - slack
    while excess(b) > 0:
        b = np.nextafter(b, -math.inf)
    while not excess(b) > 0:
        b = np.nextafter(b, math.inf)
    assert abs(b - (t0 + tau - slack)) < 1e-14
    for second, holds in ((b, True), (np.nextafter(b, -math.inf), False)):
        v = zeno(_with(tr, triggers=np.array([t0, second]), tau=taus, resolution=res), spec)
        assert bool(v.holds) is holds and v.margin == excess(second), (second, v)


def test_zeno_fails_where_the_gap_is_exactly_what_numerics_can_take_off(run):
    """tau = 1, a hold resolution of 2^-4 and a second trigger at 1 - 2^-4 - 2^-50: the slack
    is 2^-4 + 4 ulp(1.94) = 2^-4 + 2^-50, so the excess is exactly 0, and the claim ("every
    excess positive") fails there."""
    spec, tr = run
    second = 1.0 - 2.0**-4 - 2.0**-50
    v = zeno(_with(tr, triggers=np.array([0.0, second]), tau=np.array([1.0, np.nan]),
                   resolution=np.array([2.0**-4, 0.0])), spec)
    assert v.margin == 0.0 and not v.holds


def test_zeno_fails_on_a_certified_tau_that_is_not_positive(run):
    spec, tr = run
    for bad in (0.0, -1e-12):
        v = zeno(_with(tr, triggers=np.array([0.0, 1.0]), tau=np.array([bad, np.nan]), resolution=np.zeros(2)), spec)
        assert not v.holds and "is not positive" in v.message


def test_zeno_fails_at_the_trigger_budget_unless_the_stop_is_accepted(run):
    spec, tr = run
    stopped = dataclasses.replace(tr, status=RunStatus.TRIGGER_BUDGET, message="more than 5 triggers")
    assert not zeno(stopped, spec).holds
    assert zeno(stopped, spec, budget=False).holds  # the observed inter-event times are the run's own


@pytest.mark.parametrize("status", list(RunStatus))
def test_numerics_fails_exactly_on_the_statuses_that_leave_no_verdict_on_the_law(run, status):
    spec, tr = run
    v = numerics(dataclasses.replace(tr, status=status), spec)
    assert bool(v.holds) is (status not in (RunStatus.NUMERICAL_FAILURE, RunStatus.REFUSED, RunStatus.DESIGN_FAILED))


def test_zeno_allows_the_scans_location_floor_where_tau_is_a_few_ulps():
    """Next to a stiff edge tau is 32 ulps of t (the stored two-phase case 9a48f549): the scan
    ends a hold at a step of up to LOCATE_ULPS ulps of |t| + 1 that it cannot prove safe, so
    a gap that much below tau is the scan's resolution; twice that is not."""
    from stlverify.sim._march import _tolerance
    from stlverify.sim.outcomes import LOCATE_ULPS

    t0, tau = 0.893991508413011, 3.5472920928248144e-15
    floor = _tolerance(t0 + tau, t0)
    assert floor == LOCATE_ULPS * np.spacing(abs(t0) + 1.0)
    taus, res = np.array([tau, np.nan]), np.zeros(2)
    for short, positive in ((floor, True), (2.5 * floor, False)):
        second = t0 + tau - short
        excess = (second - t0) - tau + event_slack(np.array([t0, second]), taus, res)[0]
        assert bool(excess > 0) is positive, (short, excess)


@pytest.mark.parametrize("over, holds", [(0.0, True), (1.0, True), (1.001, False), (1e3, False)])
def test_certificate_fails_a_claim_broken_by_a_thousandth_of_a_millionth_of_delta_u(run, over, holds):
    """The check allows ``CLAIM_TOL * delta_u`` (1e-9 of it) over a claim for rounding the
    trace's own room does not model, and no more: an excess of 1.001e-9 delta_u fails, and so
    would any unsound bound broken by a hair along the run."""
    from stlverify.testing.verdicts import certificate

    spec, tr = run
    tol = 1e-9 * float(spec.controller.delta_u)  # the tolerance as a number, so that moving it fails here
    e = np.full(tr.phases[0].t.size, -0.1)
    e[5] = over * tol
    v = certificate(_with(tr, claim_excess=e), spec)
    assert bool(v.holds) is holds and v.time == tr.phases[0].t[5]
