"""The trigger rules: the ideal rule, the first-order certificates, the periodic variants,
the certified location of a hold's end, and the first-order certificate's recheck."""

import dataclasses
import json

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings, strategies as st

from stlverify import SingleIntegrator, SoftMin, StateSpace, loads_spec, parse
from stlverify.core.errors import CertificationError, RefusalReason
from stlverify.certificate.recheck import check_path_certificate
from stlverify.cli import main
from stlverify.control.law import PhaseLaw
from stlverify.control.funnel import FunnelChoices, design
from stlverify.sim.noise import PiecewiseConstant
from stlverify.certificate.path import certify_path, verify_path
from stlverify.certificate.records import Provenance
from stlverify.certificate.pieces import parse_path_certificate
from stlverify.sim.rules import Direct, FirstOrder, Periodic, Refused, Threshold, controller_named
from stlverify.sim.loop import HoldEnd, RunStatus, run_phase, simulate
from stlverify.testing.strategies import law_cases
from stlverify.sim.traces import summary
from stlverify.testing.verdicts import judge

from .specs import box

K_FULL = np.array([[3.0, 1.2], [1.2, 2.0]])


def _plane_law(gain=K_FULL):
    sp = StateSpace.from_dims({"p": 2})
    rho = SoftMin(parse("norm(p - [1, 2])^2 < 4 & p[0] - 0.5 >= 0", sp), 2.0)
    x0 = np.array([-1.0, -0.5])
    d = design("F", 0.0, 4.0, start=0.0, rho0=float(rho.value(x0)), rho_opt=0.95, choices=FunnelChoices(xi0=-0.7))
    return PhaseLaw(rho, d.funnel, SingleIntegrator(2), gain, 0.0), x0


def test_the_direct_rule_ends_each_hold_where_the_deviation_meets_delta_u():
    law, x0 = _plane_law()
    run = run_phase(law, x0, 0.0, 3.0, controller=Direct(), delta_u=0.5)
    assert run.status is RunStatus.COMPLETED and len(run.segments) > 3
    for seg in run.segments[:-1]:
        ts = np.linspace(seg.t0, seg.t1, 200)
        dev = np.abs(law.u_many(seg.states(ts), ts) - seg.u_hat).max(axis=1)
        assert dev.max() <= 0.5  # never passed ...
        assert dev[-1] == pytest.approx(0.5, rel=1e-9)  # ... only met, at the hold's end
        assert seg.cause is HoldEnd.STATE


@pytest.mark.parametrize("rule", [FirstOrder(pieces=1), FirstOrder()], ids=["etc-linear", "etc-path"])
def test_first_order_holds_keep_their_claim_and_end_where_the_bound_meets_delta_u(rule):
    law, x0 = _plane_law()
    noise = PiecewiseConstant.seeded(2, 0.05, hold=0.3, horizon=4.0, seed=2)
    run = run_phase(law, x0, 0.0, 3.0, controller=rule, delta_u=0.5, noise=noise)
    assert run.status is RunStatus.COMPLETED, run.message
    for seg in run.segments:
        ts = np.linspace(seg.t0, seg.t1, 300)
        xs = seg.states(ts)
        dev = np.abs(law.u_many(xs, ts) - seg.u_hat)
        bound = seg.claim.bound(ts, xs)
        assert np.all(np.isfinite(bound))  # the state stayed in its pieces' boxes
        assert np.all(dev <= bound + 1e-12)  # the claim holds along the run
        assert bound.max() <= 0.5  # so the deviation stays within delta_u
        assert seg.t1 - seg.t0 >= seg.tau * (1 - 1e-8)  # the Zeno bound
        if seg.cause is HoldEnd.STATE:  # the rule met its threshold, or the state met a box face
            margin = seg.certificate.margin(np.array([seg.t1]), seg.state(seg.t1)[None, :])[0]
            assert margin <= 1e-6 * 0.5


def test_the_first_order_rule_sees_the_sign_of_the_change():
    """Along the predicted motion the first-order term nearly cancels: the path certificate
    holds several times longer than the paper's norm bound allows on the same state."""
    law, x0 = _plane_law()
    t = 0.2
    x = run_phase(law, x0, 0.0, t, controller=Direct(), delta_u=0.5).state(t)
    path = certify_path(law, x, t, delta_u=0.5, t_end=3.0)
    from stlverify.certificate.threshold import certify

    assert path.expected_end - t > 3.0 * certify(law, x, t, delta_u=0.5).tau


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(case=law_cases(max_dim=2), pieces=st.sampled_from([1, 8]))
def test_first_order_certificates_are_sound_where_sampled(case, pieces):
    cert = _certified_or_refused(case, pieces)
    assume(cert is not None)  # a refusal claims nothing; Hypothesis fails the test if most draws end here
    r = check_path_certificate(case.law, cert, points=1500)
    assert r.holds, r
    assert cert.tau > 0


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(case=law_cases(max_dim=2), data=st.data())
def test_the_look_ahead_is_sound_for_any_motion_within_the_velocity_enclosures(case, data):
    """Where ``safe(t, x, h)`` says the rule cannot fire within ``h``, no motion whose
    velocity lies in each piece's enclosure during that piece makes it fire: the margin
    stays positive.  (The motion is piecewise straight, one velocity per piece: a single
    velocity drawn from the hull of every piece's enclosure, as this test first did, is not
    a motion the certificate speaks of, and the dev profile found one such velocity, from a
    later piece, that drove the state out of the first piece's box within h.)"""
    try:
        cert = certify_path(case.law, case.x, case.t, delta_u=case.delta_u, t_end=case.t + 2.0,
                            noise_bound=case.noise_bound)
    except CertificationError:
        assume(False)  # nothing to check; Hypothesis fails the test if most draws end here
    span = cert.horizon - cert.t
    s = data.draw(st.floats(0.0, 0.9)) * span
    h = data.draw(st.floats(1e-6, 1.0)) * (span - s)
    t = cert.t + s
    k = cert._piece_of(np.array([t]))[0]
    p = cert.pieces[k]
    x = p.lo[:-1] + np.array(data.draw(st.lists(st.floats(0, 1), min_size=case.x.size, max_size=case.x.size))) \
        * (p.hi[:-1] - p.lo[:-1])
    while not cert.safe(np.array([t]), x[None, :], h)[0] and h > 1e-9 * span:
        h *= 0.5  # the look-ahead answers "safe" for a short enough h from a state inside the box
    assume(cert.safe(np.array([t]), x[None, :], h)[0])  # else nothing is claimed to check
    vlo, vhi, s0 = cert._stack["vlo"], cert._stack["vhi"], cert._stack["s0"]
    ts = np.unique(np.concatenate([t + np.linspace(0.0, h, 50), s0[(s0 > t) & (s0 < t + h)]]))
    ks = cert._piece_of(ts[:-1])  # the piece of each step [ts_i, ts_i+1)
    rng = np.random.default_rng(data.draw(st.integers(0, 2**16)))
    for _ in range(20):
        v = vlo + rng.random(vlo.shape) * (vhi - vlo)  # one velocity per piece, in its enclosure
        xs = x + np.vstack([np.zeros(x.size), np.cumsum(np.diff(ts)[:, None] * v[ks], axis=0)])
        assert np.all(cert.margin(ts, xs) > -1e-12 * case.delta_u)


def test_a_first_order_certificate_round_trips_and_verifies(tmp_path):
    law, x0 = _plane_law()
    cert = certify_path(law, x0, 0.0, delta_u=0.5, t_end=3.0, noise_bound=0.05, provenance=Provenance("abc"))
    again = parse_path_certificate(json.loads(cert.dumps()), 2, 2)
    assert again.to_json() == cert.to_json()
    assert verify_path(again, law, delta_u=0.5, spec_sha256="abc").holds


def _edited(cert, **changes):
    return dataclasses.replace(cert, **changes)


def _piece_edit(cert, k, **changes):
    pieces = list(cert.pieces)
    pieces[k] = dataclasses.replace(pieces[k], **changes)
    return dataclasses.replace(cert, pieces=tuple(pieces))


@pytest.mark.parametrize("edit, needle", [
    (lambda c: _piece_edit(c, 0, rem=c.pieces[0].rem * 0.25), "pieces[0].remainder"),
    (lambda c: _piece_edit(c, 1, d_hi=c.pieces[1].d_lo + 0.25 * (c.pieces[1].d_hi - c.pieces[1].d_lo)), "pieces[1].d"),
    (lambda c: _piece_edit(c, 0, vel_hi=c.pieces[0].vel_lo), "pieces[0].velocity"),
    (lambda c: _piece_edit(c, 1, anchor=c.pieces[1].hi + 1.0), "pieces[1]: the anchor"),
    (lambda c: _edited(c, tau=c.tau * 2.0), "claimed tau"),
    (lambda c: _edited(c, gain=c.gain * 2.0), "the gain K"),
    (lambda c: _edited(c, delta_u=1.0), "delta_u"),
    (lambda c: _edited(c, u_hat=c.u_hat + 1.0), "u_hat"),
    (lambda c: _piece_edit(c, 1, s0=c.pieces[1].s0 + 1e-3), "pieces[1].t"),
])
def test_verify_rejects_a_first_order_certificate_whose_claim_was_made_stronger(edit, needle):
    law, x0 = _plane_law()
    cert = certify_path(law, x0, 0.0, delta_u=0.5, t_end=3.0, provenance=Provenance("abc"))
    assert len(cert.pieces) >= 2
    got = verify_path(edit(cert), law, delta_u=0.5, spec_sha256="abc")
    assert not got.holds and any(needle in r for r in got.reasons), got.reasons


def test_a_periodic_rule_triggers_only_at_its_samples_and_keeps_the_claim_between_them():
    law, x0 = _plane_law(gain=0.3)  # holds of tenths of a second, so 100 Hz can check them
    run = run_phase(law, x0, 0.0, 3.0, controller=Periodic(FirstOrder(), 0.01), delta_u=0.5)
    assert run.status is RunStatus.COMPLETED, run.message
    t_i = run.triggers
    assert np.allclose(np.round(t_i / 0.01), t_i / 0.01, atol=1e-9)
    for seg in run.segments:
        ts = np.linspace(seg.t0, seg.t1, 200)
        xs = seg.states(ts)
        assert np.all(np.abs(law.u_many(xs, ts) - seg.u_hat) <= seg.claim.bound(ts, xs) + 1e-12)
        assert seg.t1 - seg.t0 >= min(seg.tau, 3.0 - seg.t0) - 1e-9  # its Zeno bound: whole periods
    # the sound check triggers earlier than the continuously watched rule, never later
    exact = run_phase(law, x0, 0.0, 3.0, controller=FirstOrder(), delta_u=0.5)
    assert run.segments[0].t1 <= exact.segments[0].t1


def test_a_periodic_rule_refuses_a_hold_shorter_than_its_period():
    law, x0 = _plane_law(gain=200.0)  # fast: certified holds of milliseconds
    got = Periodic(Threshold(), 0.5).hold(law, x0, 0.0, 3.0, delta_u=0.05, noise_bound=0.0, previous=None)
    assert isinstance(got, Refused) and got.reason is RefusalReason.PERIOD_TOO_LONG
    run = run_phase(law, x0, 0.0, 3.0, controller=Periodic(Threshold(), 0.5), delta_u=0.05)
    assert run.status is RunStatus.REFUSED and "cannot promise a hold of one check period" in run.message


def test_closed_form_and_numerical_holds_give_the_same_run(monkeypatch):
    """The closed-form flow is what every held input uses on these plants; the numerical
    path (solve_ivp, for plants or noise without one) must agree with it."""
    law, x0 = _plane_law()
    noise = PiecewiseConstant.seeded(2, 0.05, hold=0.3, horizon=4.0, seed=2)
    closed = run_phase(law, x0, 0.0, 2.0, controller=FirstOrder(), delta_u=0.5, noise=noise)
    monkeypatch.setattr(SingleIntegrator, "held_flow", lambda self, *a: None)
    numeric = run_phase(law, x0, 0.0, 2.0, controller=FirstOrder(), delta_u=0.5, noise=noise, rtol=1e-11, atol=1e-13)
    assert numeric.triggers.size == closed.triggers.size
    np.testing.assert_allclose(numeric.triggers, closed.triggers, rtol=0, atol=1e-6)


@pytest.mark.parametrize("name", ["direct", "etc-linear", "etc-path", "etc-periodic", "etc-path-periodic"])
def test_every_rule_keeps_the_guarantees_on_the_box_task(name):
    spec = loads_spec(box(10.0), source="box")
    tr = simulate(spec, controller_named(name), dt=0.002)
    s = summary(tr, spec)
    assert tr.ok and s.satisfied, tr.message
    assert all(v.holds for v in judge(tr, spec)), [v.message for v in judge(tr, spec) if not v.holds]


def test_unknown_controller_and_bad_period_exit_2_with_the_valid_names(tmp_path, capsys):
    spec = tmp_path / "box.toml"
    spec.write_text(box(10.0))
    with pytest.raises(SystemExit) as e:
        main(["simulate", str(spec), "--controller", "bang-bang"])
    assert e.value.code == 2
    err = capsys.readouterr().err
    assert "invalid choice: 'bang-bang'" in err and "etc-path-periodic" in err and "Traceback" not in err
    assert main(["simulate", str(spec), "--controller", "etc-periodic", "--period", "0"]) == 2
    assert "--period 0.0: expected a check period > 0 in seconds" in capsys.readouterr().err
    assert main(["check", str(spec), "--controller", "etc-periodic", "--period", "-1"]) == 2
    assert "--period -1.0: expected a check period > 0" in capsys.readouterr().err


def test_certify_and_verify_cert_of_a_first_order_certificate(tmp_path, capsys):
    spec = tmp_path / "box.toml"
    spec.write_text(box(10.0))
    out = tmp_path / "cert.json"
    assert main(["certify", str(spec), "--rule", "etc-path", "--time", "0.5", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "first-order-path certificate (etc-path)" in text and "pieces" in text
    assert main(["verify-cert", str(out), "--spec", str(spec)]) == 0
    assert "the certificate holds" in capsys.readouterr().out
    data = json.loads(out.read_text())
    data["pieces"][0]["remainder"][0][0] /= 4.0
    out.write_text(json.dumps(data))
    assert main(["verify-cert", str(out), "--spec", str(spec)]) == 1
    assert "pieces[0].remainder[0][0]" in capsys.readouterr().out
    del data["pieces"][0]["box"]
    out.write_text(json.dumps(data))
    assert main(["verify-cert", str(out), "--spec", str(spec)]) == 2
    assert "pieces[0] must be an object with 'd' and 'box'" in capsys.readouterr().err


def test_a_threshold_crossing_is_resolved_only_to_a_few_ulp_of_its_coordinate():
    """Positions near 90 m have an ulp of 1.4e-14; against a threshold of 3e-7 m crossed at
    1.3e-3 m/s the crossing is known only to about 1e-10 s, more than 1e-8 of tau = 2.3e-4 s
    (found on the paper's robots under the scalar gain); the hold's resolution says so and
    the Zeno check allows it."""
    from types import SimpleNamespace

    from stlverify.sim.rules import STATE_ULPS, _resolution

    cert = SimpleNamespace(delta_x=np.array([3e-7, 1e-3]), speed=np.array([1.3e-3, 4.0]), tau=3e-7 / 1.3e-3,
                           delta_t=1.0)
    res = _resolution(cert, np.array([90.0, 0.8]))
    assert res == pytest.approx(STATE_ULPS * np.spacing(90.0) / 1.3e-3, rel=1e-3)
    assert res > 1e-8 * cert.tau
    assert _resolution(cert, np.array([1e-3, 0.0])) < 1e-8 * cert.tau  # small coordinates: rounding negligible


def test_a_run_refused_at_its_first_update_is_judged_not_crashed():
    spec = loads_spec(box(10.0).replace("gain = 1.0", "gain = 200.0"), source="fast box")
    tr = simulate(spec, controller_named("etc-periodic", period=0.5))
    assert tr.status is RunStatus.REFUSED and tr.refusal is RefusalReason.PERIOD_TOO_LONG
    s = summary(tr, spec)
    assert not s.satisfied and s.robustness.exact == -np.inf
    failed = {v.check for v in judge(tr, spec) if not v.holds}
    assert failed == {"satisfaction", "numerics"}


def test_a_piece_whose_predicted_motion_overflows_is_refused_with_its_reason():
    """An unstable drift predicted over a long piece overflows a double; the piece is then
    not certifiable (its box is not a box), and the chain shortens instead of enclosing
    infinities (the thorough soundness suite met it: the velocity enclosure recursed)."""
    from stlverify.certificate.path import XI_GUARD, _piece, _Plan
    from stlverify.certificate.enclosure import BoxFailure, NoBox

    law, _ = _plane_law()
    overflowed = lambda ss: np.full((len(ss), 2), np.inf)  # noqa: E731 - the prediction of an unstable drift
    plan = _Plan(law, 0.0, np.zeros(2), 1.0, 0.0, 1.0, overflowed, lambda e: np.zeros(2), (XI_GUARD, XI_GUARD))
    got = _piece(plan, 0.0, 1.0)
    assert isinstance(got, NoBox) and got.failure is BoxFailure.OVERFLOW and "overflows a double" in str(got)


def test_the_certifiers_reject_a_search_budget_below_one_by_name():
    # with none, the path search made no piece and failed on unpacking, not with a refusal
    from stlverify.certificate.path import certify_path
    from stlverify.certificate.threshold import BoxSearch, certify
    from stlverify.core.errors import ParameterError

    law, _ = _plane_law()
    with pytest.raises(ParameterError, match=r"^max_pieces=0: expected at least 1$"):
        certify_path(law, np.zeros(2), 0.0, delta_u=1.0, t_end=1.0, max_pieces=0)
    with pytest.raises(ParameterError, match=r"^max_evals=0: expected at least 1$"):
        certify(law, np.zeros(2), 0.0, delta_u=1.0, search=BoxSearch(max_evals=0))


def _certified_or_refused(case, pieces):
    """A first-order certificate of the drawn case, or None where the certifier refused it
    for one of the two reasons a refusal may have (no box next to an edge, a law not finite)."""
    try:
        return certify_path(case.law, case.x, case.t, delta_u=case.delta_u, t_end=case.t + 2.0,
                            noise_bound=case.noise_bound, max_pieces=pieces)
    except CertificationError as e:
        assert e.reason in (RefusalReason.NO_BOX, RefusalReason.NOT_FINITE)
        return None


def _assert_every_box_keeps_its_share(law, x, t, cert):
    # on the numpy engine's enclosure (not the kernel's, which the certifier used) and at
    # sampled points of each box, evaluated pointwise
    from stlverify.certificate.path import EDGE_SHARE
    from stlverify.certificate.enclosure import NoBox, enclose_law
    from stlverify.core.intervals import Interval

    xi0 = float(law.xi(x, t))
    n = x.size
    rng = np.random.default_rng(0)
    for p in cert.pieces:
        enc = enclose_law(law, Interval(p.lo[:n], p.hi[:n]), float(p.lo[n]), float(p.hi[n]), engine="numpy")
        assert not isinstance(enc, NoBox), enc
        assert float(enc.xi.lo) >= -1.0 + EDGE_SHARE * (1.0 + xi0) - 1e-12
        assert float(enc.xi.hi) <= EDGE_SHARE * xi0 + 1e-12
        for z in rng.uniform(p.lo, p.hi, (20, n + 1)):
            xi = law.xi(z[:n], z[n])
            assert -1.0 + EDGE_SHARE * (1.0 + xi0) <= xi <= EDGE_SHARE * xi0


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(case=law_cases(max_dim=2), pieces=st.sampled_from([1, 8]))
def test_no_first_order_box_lets_xi_lose_more_than_its_share_of_the_room_to_an_edge(case, pieces):
    """Each piece's box keeps ``1 + xi >= EDGE_SHARE (1 + xi_i)`` and ``-xi >= EDGE_SHARE
    (-xi_i)`` (xi_i at the update).  A refused draw is assumed away, so Hypothesis reports
    it (as unsatisfiable) if too few draws reach the assertion.  200 examples: with the guard
    removed, 6 of 200 derandomized draws make a box that breaks this, and 25 drew none."""
    cert = _certified_or_refused(case, pieces)
    assume(cert is not None)
    _assert_every_box_keeps_its_share(case.law, case.x, case.t, cert)


def test_the_edge_guard_binds_on_a_team_and_every_box_keeps_its_share(tmp_path):
    # 12 robots at t = 0, where the guard ends the chain (without it the first hold ran to
    # within 1e-9 of the lower edge): the chain stops on a box the guard refuses
    from stlverify import assess, load_spec
    from stlverify.certificate import path as pathcert
    from stlverify.control.law import phase_law
    from stlverify.testing.teams import chain_team

    spec_path = tmp_path / "team12.toml"
    spec_path.write_text(chain_team(12))
    spec = load_spec(spec_path)
    law = phase_law(assess(spec), 1, spec.x0, compiled=True)
    cert = certify_path(law, spec.x0, 0.0, delta_u=spec.controller.delta_u, t_end=40.0)
    _assert_every_box_keeps_its_share(law, spec.x0, 0.0, cert)
    share, pathcert.EDGE_SHARE = pathcert.EDGE_SHARE, 0.0
    try:
        unguarded = certify_path(law, spec.x0, 0.0, delta_u=spec.controller.delta_u, t_end=40.0)
    finally:
        pathcert.EDGE_SHARE = share
    assert unguarded.pieces[-1].s1 > cert.pieces[-1].s1  # the guard, not the bound, ended the chain
