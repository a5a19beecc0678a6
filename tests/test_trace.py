"""The dense-grid trace, its summary, and the ``simulate`` command."""

import json
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from stlverify import loads_spec
from stlverify.cli import main
from stlverify.sim.rules import Continuous, FirstOrder, FixedThreshold, Sampled, Threshold
from stlverify.sim.loop import simulate
from stlverify.sim.traces import summary
from stlverify.testing.verdicts import judge

from .specs import box, paper

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "examples" / "paper_three_robots.toml"

BOX = box(10.0)

JSON_KEYS = {"satisfied", "robustness", "triggers", "samples_100hz", "funnel_margin", "max_deviation",
             "delta_u", "seconds"}


@pytest.fixture(scope="module")
def box_spec():
    return loads_spec(BOX, source="box")


@pytest.mark.parametrize("controller", [Threshold(), Threshold(aniso=True), Sampled()], ids=lambda c: c.name)
def test_certified_runs_keep_the_guarantees_on_the_dense_grid(box_spec, controller):
    tr = simulate(box_spec, controller, dt=0.002)
    s = summary(tr, box_spec)
    assert tr.ok and s.satisfied
    assert s.funnel_margin > 0
    assert 0 < s.max_deviation <= box_spec.controller.delta_u
    p = tr.phases[0]
    # the grid holds both ends of every hold: the deviation at a trigger's left limit is measured
    assert np.all(np.isin(p.triggers, p.t))
    assert s.phases[0].inter_event_at_least_tau is True
    assert s.samples_100hz == 800 and s.triggers == p.triggers.size
    assert s.reduction_percent == pytest.approx(100 * (1 - p.triggers.size / 800))
    assert s.robustness_within_funnel_bounds


def test_continuous_run_has_no_deviation_and_no_triggers(box_spec):
    tr = simulate(box_spec, Continuous())
    s = summary(tr, box_spec)
    assert tr.ok and s.satisfied and s.triggers == 0 and s.max_deviation == 0.0
    assert s.reduction_percent is None


def test_grid_values_match_the_law(box_spec):
    tr = simulate(box_spec, Threshold(aniso=True), dt=0.01)
    p = tr.phases[0]
    law_rho = np.array([min(x[0] - 1, x[1] - 1, 5 - x[0], 5 - x[1]) for x in p.x])
    assert np.all(p.rho <= law_rho + 1e-12)  # the soft-min is below the min
    assert np.allclose(p.xi, (p.rho - p.funnel.rho_max) / p.gamma)
    assert np.allclose(p.deviation, np.max(np.abs(p.u - p.u_hat), axis=1))


def test_an_uncertified_threshold_that_is_too_large_is_judged_not_passed(box_spec):
    tr = simulate(box_spec, FixedThreshold(3.0))
    s = summary(tr, box_spec)
    assert s.max_deviation > box_spec.controller.delta_u and not s.deviation_within_delta_u


def test_simulate_cli_json_and_plots(tmp_path, capsys):
    spec = tmp_path / "box.toml"
    spec.write_text(BOX)
    out = tmp_path / "run.json"
    assert main(["simulate", str(spec), "--json", str(out), "--plot", str(tmp_path / "plots"), "--quiet"]) == 0
    text = capsys.readouterr().out
    assert "theta      satisfied" in text and "triggers against 800 samples at 100 Hz" in text
    data = json.loads(out.read_text())
    assert JSON_KEYS <= data.keys()
    assert data["satisfied"] is True and data["delta_u"] == 1.0
    assert set(data["robustness"]) == {"exact", "smooth"}
    for name in ["trajectories.png", "funnels.png", "inputs.png", "inter_event.png"]:
        png = tmp_path / "plots" / name
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_simulate_cli_failure_exits_1_and_says_where(tmp_path, capsys):
    spec = tmp_path / "weak.toml"
    spec.write_text(BOX.replace("gain = 1.0", "gain = 0.01"))
    assert main(["simulate", str(spec), "--controller", "continuous", "--quiet"]) == 1
    text = capsys.readouterr().out
    assert "FAILED: phase 1: left the funnel through its lower edge at t = " in text


@pytest.mark.parametrize("argv, needle", [
    (["--controller", "fixed"], "the fixed controller needs a threshold > 0"),
    (["--controller", "fixed", "--threshold", "-1"], "the fixed controller needs a threshold > 0"),
    (["--dt", "0"], "--dt 0.0: expected a grid step > 0"),
])
def test_simulate_cli_bad_options_exit_2(tmp_path, capsys, argv, needle):
    spec = tmp_path / "box.toml"
    spec.write_text(BOX)
    assert main(["simulate", str(spec), *argv]) == 2
    assert needle in capsys.readouterr().err


def test_unit_gain_on_the_paper_plant_fails_and_says_where_and_why(capsys):
    """The paper's law as printed (gain 1): the robots cannot follow the funnel."""
    spec = loads_spec(paper(gain="1.0", auto_funnels=True), source="unit gain")
    tr = simulate(spec, Continuous())
    s = summary(tr, spec)
    assert not tr.ok and not s.satisfied
    assert tr.message.startswith("phase 1: left the funnel through its lower edge at t = 8.02")
    p = tr.phases[0]
    assert p.min_margin[0] == pytest.approx(0.0, abs=1e-6) and p.min_margin[1] == pytest.approx(8.022, abs=1e-3)


@pytest.fixture(scope="module")
def paper_spec():
    from stlverify import load_spec

    return load_spec(PAPER)


def _paper_guarantees(s):
    assert s.ok and s.satisfied
    # the paper's claim: min r_k <= rho^theta(x, 0) <= min rho_max,k (smooth semantics, as controlled)
    assert s.r_min == 0.5 and s.rho_max_min == 1.8
    assert 0.5 <= s.robustness.smooth <= 1.8 and s.robustness_within_funnel_bounds
    assert s.robustness.exact > 0
    assert all(p.funnel_margin > 0 for p in s.phases)
    assert s.horizon == (0.0, 77.25) and s.samples_100hz == 7725


def test_paper_scenario_continuous(paper_spec):
    s = summary(simulate(paper_spec, Continuous(), dt=0.01), paper_spec)
    _paper_guarantees(s)
    assert s.robustness.smooth == pytest.approx(1.1859, abs=2e-3)  # balanced 20 (1.175 at 10, 1.162 at k = 20000)


def test_paper_scenario_first_order_rule_sends_fewer_updates_than_100hz(paper_spec):
    """The example's best certified rule over the whole 77.25 s: every guarantee on the dense
    grid, and at most the paper's 185 updates (docs/paper.md)."""
    tr = simulate(paper_spec, FirstOrder(), dt=0.01)
    s = summary(tr, paper_spec)
    _paper_guarantees(s)
    assert s.max_deviation <= 50.0 and s.deviation_within_delta_u
    assert all(p.inter_event_at_least_tau for p in s.phases)
    assert s.triggers <= 185
    assert all(v.holds for v in judge(tr, paper_spec)), [v.message for v in judge(tr, paper_spec) if not v.holds]


@pytest.mark.parametrize("rule, updates", [("etc", (10_000, 14_000)), ("etc-aniso", (1_000, 1_600))])
def test_the_papers_threshold_rules_complete_its_task_with_every_check_holding(paper_spec, rule, updates):
    """The paper's certified rule and its anisotropic variant over the whole 77.25 s: every
    check holds, with about the update counts docs/paper-rules.md reports (12,111 and 1,313;
    the band is for the certifier's tuning, which moves them by a few per cent, not for a
    rule that stops short)."""
    from stlverify.sim.loop import controller_named

    tr = simulate(paper_spec, controller_named(rule), dt=0.01)
    verdicts = judge(tr, paper_spec)
    assert tr.ok and all(v.holds for v in verdicts), [v.message for v in verdicts if not v.holds]
    assert updates[0] <= tr.triggers.size <= updates[1]


@pytest.mark.parametrize("controller", ["continuous", "etc"])
def test_a_noise_knot_within_rounding_of_a_phase_end_is_not_a_span_of_its_own(controller):
    """A knot one ulp before the horizon made a span of length 1e-15; LSODA rejects it
    ("illegal input"), and the failure's empty dense output then crashed the trace (found
    by a two-phase random scenario whose last noise knot fell at 7.999999999999999)."""
    from stlverify.testing.scenario import Scenario

    text = BOX.replace("x = [0.0, 0.0]", "x = [0.0, 0.0]\n\n[noise]\nkind = \"piecewise_constant\"\nbound = 0.1\n")
    knots = (3.0, float(np.nextafter(8.0, 0.0)))  # the phase ends at t* = 8
    sc = Scenario(text, controller, None, 0.1, knots, ((0.05, -0.05), (0.1, 0.1)), source="sliver")
    _, tr = sc.run()
    assert tr.ok, tr.message
    assert all(np.all(np.isfinite(p.x)) for p in tr.phases)


def test_a_failed_solve_that_took_no_step_is_sampled_as_missing_not_a_crash():
    """LSODA's failure on a one-ulp span leaves a dense output with no interpolant."""
    from types import SimpleNamespace

    from scipy.integrate import solve_ivp

    from stlverify.sim.noise import ZeroNoise
    from stlverify.sim._march import _Ode
    from stlverify.sim.traces import _sample_times

    t1 = 8.0
    with pytest.warns(UserWarning, match="lsoda"):
        bad = solve_ivp(lambda t, y: -y, (float(np.nextafter(t1, 0.0)), t1), [1.0], method="LSODA", dense_output=True)
    assert bad.status < 0 and not bad.sol.interpolants
    good = solve_ivp(lambda t, y: -y, (7.0, float(np.nextafter(t1, 0.0))), [1.0], dense_output=True)
    traj = _Ode(lambda t, y: -y, ZeroNoise(1), 7.0, np.ones(1), t1, "LSODA", 1e-9, 1e-12)
    traj.sols, traj.t_max = [good.sol, bad.sol], t1
    ts = _sample_times([SimpleNamespace(t0=7.0, t1=t1)], 0.1)[0]
    xs = traj(ts)  # what the trace asks of the segment: its states at its sample times
    assert ts[-1] == t1 and np.isfinite(xs[:-1]).all() and np.isclose(xs[-2, 0], np.exp(-(ts[-2] - 7.0)), rtol=1e-2)


def test_the_trajectory_figure_shades_the_goal_discs_and_counts_what_it_cannot_draw():
    """The paper's psi1 has three discs on one robot each, one relation between robots and
    three headings; psi2 one disc, two relations, three headings."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from stlverify.plots import _goal_regions
    from stlverify.control.spec import load_spec

    spec = load_spec(str(Path(__file__).resolve().parents[1] / "examples" / "paper_three_robots.toml"))
    fig, ax = plt.subplots()
    ax.set_xlim(10, 90)
    ax.set_ylim(10, 80)
    assert _goal_regions(ax, spec) == (3, 6)
    # the axes grow to show every disc whole: psi2's disc reaches (100, 100)
    assert ax.get_xlim()[1] >= 99.5 and ax.get_ylim()[1] >= 99.5
    assert ax.get_xlim()[0] <= 10.5  # psi1's disc around (20, 30) reaches x = 10
    plt.close(fig)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.floats(-1e3, 1e3), st.floats(0.0, 50.0), st.sampled_from([0.0, 1.0])), min_size=1,
                max_size=12), st.sampled_from([1e-3, 5e-3, 0.1, 3.0]))
def test_the_batched_sample_times_are_each_segments_linspace(spans, dt):
    """The trace samples every segment in one pass; each segment's grid is still
    ``linspace(t0, t1, max(8, ceil(length / dt) + 1))`` to the bit, ``[t0]`` where it has no length."""
    from types import SimpleNamespace

    from stlverify.core.spacing import linspace
    from stlverify.sim.traces import _sample_times

    segs = [SimpleNamespace(t0=a, t1=a + length * keep) for a, length, keep in spans]
    for seg, got in zip(segs, _sample_times(segs, dt)):
        if seg.t1 > seg.t0:
            want = linspace(seg.t0, seg.t1, max(8, int(np.ceil((seg.t1 - seg.t0) / dt)) + 1))
            assert got.tobytes() == want.tobytes()
        else:
            assert got.tolist() == [seg.t0]


@settings(max_examples=40, deadline=None)
@given(st.integers(1, 3), st.integers(1, 3), st.integers(1, 5), st.integers(0, 2**16))
def test_the_threshold_claims_judged_in_one_batch_are_each_claims_own(n, m, k, seed):
    """``BoxClaim.bound_many`` gives every row the floats its own claim's ``bound`` gives,
    NaN outside that claim's box (in x or in t), whichever batch the row is in."""
    from stlverify.sim.rules import BoxClaim

    rng = np.random.default_rng(seed)
    claims = []
    for _ in range(k):
        x0 = rng.uniform(-5, 5, n)
        d = rng.uniform(0.01, 1.0, n)
        t0 = float(rng.uniform(0, 10))
        claims.append(BoxClaim(rng.uniform(0, 100, (m, n + 1)), x0 - d, x0 + d, t0, t0 + float(rng.uniform(0, 1)), x0))
    which = rng.integers(0, k, 50)
    ts = np.array([claims[i].t0 for i in which]) + rng.uniform(-0.1, 1.1, 50)
    xs = np.array([claims[i].x0 for i in which]) + rng.uniform(-1.2, 1.2, (50, n))
    got = BoxClaim.bound_many(claims, which, ts, xs)
    for p, i in enumerate(which):
        own = claims[i].bound(ts[p:p + 1], xs[p:p + 1])[0]
        assert own.tobytes() == got[p].tobytes()
        c = claims[i]
        inside = bool(np.all((xs[p] >= c.lo) & (xs[p] <= c.hi)) and c.t0 <= ts[p] <= c.t_hi)
        assert inside == bool(np.all(np.isfinite(got[p])))
        if inside:
            want = c.mag @ np.append(np.abs(xs[p] - c.x0), ts[p] - c.t0)
            assert np.allclose(got[p], want, rtol=1e-14, atol=0)
