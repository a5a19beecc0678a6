import json
from pathlib import Path

import mpmath
import numpy as np
import pytest
from hypothesis import assume, HealthCheck, given, settings, strategies as st

from stlverify import Interval, SingleIntegrator, SoftMin, StateSpace, parse
from stlverify.certificate._mpeval import rho_exact, u_exact_mp, xi_exact
from stlverify.certificate.enclosure import NoBox, enclose_law
from stlverify.certificate.threshold import certify
from stlverify.core.errors import CertificationError
from stlverify.cli import main
from stlverify.control.law import PhaseLaw
from stlverify.control.funnel import Funnel
from stlverify.testing.strategies import law_cases

from .specs import paper

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "examples" / "paper_three_robots.toml"


def _mp_contains(iv_lo, iv_hi, value):
    return mpmath.mpf(float(iv_lo)) <= value <= mpmath.mpf(float(iv_hi))


@settings(max_examples=40, suppress_health_check=[HealthCheck.too_slow])
@given(case=law_cases(), width=st.sampled_from([1e-12, 1e-6, 1e-3]), data=st.data(),
       tier=st.sampled_from([dict(engine="kernel"), dict(engine="numpy"), dict(engine="numpy", tangent=True)]))
def test_enclosures_contain_the_mpmath_values(case, width, tier, data):
    law = case.law
    n = case.x.size
    box = Interval.around(case.x, np.full(n, width))
    enc = enclose_law(law, box, case.t, case.t + width, **tier)
    assume(not isinstance(enc, NoBox))  # nothing to check; Hypothesis fails the test if most draws end here
    with mpmath.workdps(40):
        for _ in range(3):
            s = np.array(data.draw(st.lists(st.floats(0, 1), min_size=n + 1, max_size=n + 1)))
            x = np.clip(box.lo + s[:n] * (box.hi - box.lo), box.lo, box.hi)
            t = case.t + s[n] * width
            xm = [mpmath.mpf(float(v)) for v in x]
            tm = mpmath.mpf(float(t))
            rho, grad = rho_exact(law, xm)
            assert _mp_contains(enc.rho.lo, enc.rho.hi, rho)
            assert all(_mp_contains(enc.grad_rho.lo[j], enc.grad_rho.hi[j], grad[j]) for j in range(n))
            xi = xi_exact(law, xm, tm)
            assert _mp_contains(enc.xi.lo, enc.xi.hi, xi)
            assert _mp_contains(enc.eps.lo, enc.eps.hi, mpmath.log((1 + xi) / (-xi)))
            # the Jacobian, by 40-digit numerical differentiation of the exact law
            for k in range(law.plant.m):
                for j in range(n + 1):
                    def uk(v, j=j, k=k, xm=xm, tm=tm):
                        z = list(xm) + [tm]
                        z[j] = v
                        return u_exact_mp(law, z[:-1], z[-1])[k]
                    dj = mpmath.diff(uk, (list(xm) + [tm])[j], h=mpmath.mpf(10) ** -15)
                    assert _mp_contains(enc.jacobian.lo[k, j], enc.jacobian.hi[k, j], dj), (k, j, dj)


@settings(max_examples=60, suppress_health_check=[HealthCheck.too_slow])
@given(case=law_cases(), width=st.sampled_from([1e-9, 1e-4, 1e-2]))
def test_compiled_kernel_agrees_with_the_numpy_reference(case, width):
    law = case.law
    box = Interval.around(case.x, np.full(case.x.size, width))
    ref = enclose_law(law, box, case.t, case.t + width, engine="numpy")
    fast = enclose_law(law, box, case.t, case.t + width, engine="kernel")
    assert isinstance(ref, NoBox) == isinstance(fast, NoBox)
    if isinstance(ref, NoBox):
        assert ref.failure is fast.failure
        return
    # The kernel is never looser than the reference (it rounds each operation at its end
    # points, where numpy's matrix products use a midpoint-radius form); its soundness is
    # checked against mpmath in test_enclosures_contain_the_mpmath_values.
    for name in ("rho", "xi", "eps", "deps", "inv_1p_xi", "dlog_gamma", "grad_rho", "hess_rho", "g", "dg", "jacobian"):
        a, b = getattr(ref, name), getattr(fast, name)
        scale = 1e-12 * (1.0 + np.maximum(np.abs(a.lo), np.abs(a.hi)))
        assert np.all(b.lo >= a.lo - scale) and np.all(b.hi <= a.hi + scale), name
    assert fast.lipschitz <= ref.lipschitz * (1 + 1e-12)


def _line_law(xi_target_t: float | None = None):
    sp = StateSpace.from_dims({"x": 1})
    rho = SoftMin(parse("x >= 0 & 4 - x >= 0", sp), 1.0)  # rho_opt = 2 - ln 2 at x = 2
    funnel = Funnel(rho_max=1.2, r=0.6, gamma0=3.0, gamma_inf=0.3, decay=0.5, t_star=4.0)
    return PhaseLaw(rho, funnel, SingleIntegrator(1), 2.0, 0.0)


@pytest.mark.parametrize("xi_target", [-1 + 1e-6, -0.999, -0.5, -1e-3, -1e-6])
def test_certificates_near_the_funnel_edges_contain_the_exact_xi(xi_target):
    law = _line_law()
    t = 1.0
    gamma = float(law.funnel.gamma(t))
    # rho(x) = rho_max + xi * gamma, solved for x on the rising side (rho ~ x - e^{-x}... use bisection)
    target = law.funnel.rho_max + xi_target * gamma
    lo, hi = 0.0, 2.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if float(law.rho.value(np.array([mid]))) < target else (lo, mid)
    x = np.array([0.5 * (lo + hi)])
    cert = certify(law, x, t, delta_u=0.5)
    assert cert.delta > 0
    with mpmath.workdps(40):
        for v in (cert.box_lo[0], cert.box_hi[0], x[0]):
            for tt in (t, cert.t_hi):
                xi = xi_exact(law, [mpmath.mpf(float(v))], mpmath.mpf(float(tt)))
                assert -1 < xi < 0
                assert _mp_contains(cert.enclosure.xi.lo, cert.enclosure.xi.hi, xi)


def test_refuses_outside_the_funnel_and_says_why():
    law = _line_law()
    with pytest.raises(CertificationError) as e:
        certify(law, np.array([3.9]), 3.0, delta_u=0.5)
    assert str(e.value).startswith("cannot certify at t = 3: xi = ")
    assert "the state is outside the funnel (-1 < xi < 0)" in str(e.value)


def test_refuses_at_a_kink_where_no_box_can_be_certified():
    sp = StateSpace.from_dims({"x": 1})
    # the band's kink at x = 1 is not the optimum of rho (x = 0.75), so x = 1 is inside the funnel
    rho = SoftMin(parse("abs(x - 1) < 2 & 2.5 - x >= 0", sp), 1.0)
    law = PhaseLaw(rho, Funnel(1.05, 0.5, 3.0, 0.3, 0.5, 4.0), SingleIntegrator(1), 1.0, 0.0)
    assert -1 < law.xi(np.array([1.0]), 0.5) < 0
    with pytest.raises(CertificationError) as e:
        certify(law, np.array([1.0]), 0.5, delta_u=0.5)
    assert str(e.value) == ("no box around the state at t = 0.5 can be certified: the box meets a point where a "
                            "predicate is not twice differentiable (a kink), so hess rho is unbounded")


def test_pointwise_jacobian_lies_in_the_enclosure():
    law = _line_law()
    x, t = np.array([1.3]), 1.0
    cert = certify(law, x, t, delta_u=0.5)
    j = law.jacobian(x, t)
    assert cert.enclosure.jacobian.contains(j).all()
    assert cert.lipschitz >= np.abs(j).sum(axis=1).max()
    assert cert.delta <= 0.5 / cert.lipschitz * (1 + 1e-12)


def test_certify_cli_writes_a_certificate_that_verify_cert_accepts(tmp_path, capsys):
    out = tmp_path / "c.json"
    assert main(["certify", str(PAPER), "--rule", "etc", "--json", "--out", str(out)]) == 0
    summary = json.loads(capsys.readouterr().out)
    for key in ("delta", "lipschitz", "tau", "seconds"):
        assert isinstance(summary[key], float) and summary[key] > 0
    assert summary["seconds"] < 5.0  # the certification's own time, not the process start-up
    assert main(["verify-cert", str(out), "--spec", str(PAPER)]) == 0
    assert "holds" in capsys.readouterr().out

    data = json.loads(out.read_text())
    data["lipschitz"] *= 0.5
    data["delta"] *= 1.5
    data["delta_x"] = [v * 1.5 for v in data["delta_x"]]
    data["delta_t"] *= 1.5
    bad = tmp_path / "tampered.json"
    bad.write_text(json.dumps(data))
    assert main(["verify-cert", str(bad), "--spec", str(PAPER)]) == 1
    err = capsys.readouterr().out
    assert "does NOT hold" in err and "is below the recomputed bound" in err


def test_tangent_tier_round_trips_through_verify_cert(tmp_path, capsys):
    out = tmp_path / "c.json"
    state = "12,11,0.3,31,41,0.2,68,22,0.25"
    assert main(["certify", str(PAPER), "--rule", "etc", "--state", state, "--time", "2", "--tangent", "--splits",
                 "2", "--out", str(out)]) == 0
    assert json.loads(out.read_text())["method"] == "iso-interval-split2-tangent"
    assert main(["verify-cert", str(out), "--spec", str(PAPER)]) == 0


def test_verify_cert_rejects_a_certificate_for_another_spec(tmp_path, capsys):
    out = tmp_path / "c.json"
    assert main(["certify", str(PAPER), "--aniso", "--out", str(out)]) == 0
    other = tmp_path / "other.toml"
    other.write_text(paper(gain="{ balanced = 10.5 }"))
    capsys.readouterr()
    assert main(["verify-cert", str(out), "--spec", str(other)]) == 1
    assert "another spec" in capsys.readouterr().out


@pytest.mark.parametrize("content, message", [
    ("{", "not a readable JSON certificate"),
    ('{"kind": "something"}', "not an stlverify certificate"),
    ('{"kind": "stlverify-certificate", "schema": 99}', "certificate schema 99 is not the supported 1"),
])
def test_verify_cert_bad_input_exits_2(tmp_path, capsys, content, message):
    f = tmp_path / "c.json"
    f.write_text(content)
    assert main(["verify-cert", str(f), "--spec", str(PAPER)]) == 2
    assert message in capsys.readouterr().err


def test_certify_cli_rejects_a_bad_state(capsys):
    assert main(["certify", str(PAPER), "--state", "1,2"]) == 2
    assert capsys.readouterr().err.startswith("error: --state has 2 value(s) but the state has 9 (p1[0], p1[1], th1")


def test_certify_cli_says_nothing_could_be_certified_with_its_own_exit_code(capsys):
    # valid input, but the state is outside phase 1's funnel at t = 39: not bad input (2)
    assert main(["certify", str(PAPER), "--state", "10,10,0,30,40,0,70,20,0", "--time", "39"]) == 4
    err = capsys.readouterr().err
    assert err.startswith("not certified: cannot certify at t = 39") and "outside the funnel" in err
    assert "Traceback" not in err


json_values = st.recursive(
    st.one_of(st.none(), st.booleans(), st.integers(-3, 3), st.floats(allow_nan=True), st.text(max_size=4)),
    lambda c: st.one_of(st.lists(c, max_size=4), st.dictionaries(st.sampled_from(["x", "t", "lo"]), c, max_size=3)),
    max_leaves=8)


@pytest.fixture(scope="module")
def valid_cert(tmp_path_factory):
    out = tmp_path_factory.mktemp("cert") / "c.json"
    assert main(["certify", str(PAPER), "--rule", "etc", "--state", "12,11,0.3,31,41,0.2,68,22,0.25", "--time", "2",
                 "--out", str(out)]) == 0
    return json.loads(out.read_text())


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(key=st.sampled_from(["z", "box", "u_hat", "lipschitz", "delta", "delta_x", "delta_t", "tau", "phase",
                            "design_state", "funnel", "splits", "tangent", "noise_bound", "schema"]),
       value=json_values)
def test_verify_cert_never_crashes_on_corrupted_fields(valid_cert, key, value, tmp_path_factory):
    data = dict(valid_cert)
    data[key] = value
    f = tmp_path_factory.mktemp("fuzz") / "c.json"
    f.write_text(json.dumps(data))
    import contextlib
    import io

    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
        code = main(["verify-cert", str(f), "--spec", str(PAPER)])
    assert code in (0, 1, 2)


def test_zeno_bound_is_the_papers_lemma_2_form_for_one_threshold():
    from stlverify.certificate.threshold import zeno_bound

    speed = np.array([0.5, 4.0, 2.0])
    tau = zeno_bound(np.full(3, 0.1), 0.1, speed)
    assert tau <= 0.1 * min(1.0, 1.0 / speed.max()) and tau == pytest.approx(0.025, rel=1e-15)
    assert zeno_bound(np.full(3, 0.1), 0.1, np.zeros(3)) <= 0.1  # no motion: the time rule binds


def test_the_certificate_is_built_in_the_order_of_its_fields():
    """``threshold._certificate`` passes the fields positionally (at every update of a closed
    loop), in the order ``_CERTIFICATE_FIELDS`` names: that must be the class's own order, or
    a field added or moved would take another's value."""
    import dataclasses

    from stlverify.certificate import threshold

    assert tuple(f.name for f in dataclasses.fields(threshold.Certificate)) == threshold._CERTIFICATE_FIELDS


def test_certify_defaults_to_the_best_certified_rule_and_refuses_threshold_options_with_it(tmp_path, capsys):
    out = tmp_path / "c.json"
    assert main(["certify", str(PAPER), "--out", str(out)]) == 0
    assert "(etc-path)" in capsys.readouterr().out
    assert json.loads(out.read_text())["rule"] == "first-order"
    for flag in (["--tangent"], ["--splits", "2"]):
        assert main(["certify", str(PAPER), *flag]) == 2
        assert "apply to the threshold rules (--rule etc or etc-aniso)" in capsys.readouterr().err
    # simulate and check run it too, and say so
    from stlverify.cli import build_parser

    for command in ("simulate", "check"):
        assert build_parser().parse_args([command, str(PAPER)]).controller == "etc-path"
    assert build_parser().parse_args(["certify", str(PAPER)]).rule == "etc-path"
    assert main(["simulate", str(PAPER), "--quiet"]) == 0
    assert "controller etc-path" in capsys.readouterr().out
