"""The certificate tamper campaign (issue 12): one numeric claim of a written certificate
edited at a time.  An edit that claims more than the recomputation supports is rejected
with a reason naming the field; an edit that claims less is accepted.  The same campaign
runs on the threshold rules' certificates (iso, aniso) and the first-order rule's
(etc-path), for the paper's robots as the built-in model and as an expression plant (whose
enclosures come from generated code)."""

import copy
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings, strategies as st

from stlverify.control.assessment import assess
from stlverify.certificate.threshold import parse_certificate, verify
from stlverify.cli import main
from stlverify.control.law import phase_law
from stlverify.certificate.path import verify_path
from stlverify.certificate.pieces import parse_path_certificate
from stlverify.control.spec import load_spec

PAPER = Path(__file__).resolve().parents[1] / "examples" / "paper_three_robots.toml"
EXPRESSIONS = PAPER.with_name("paper_three_robots_expressions.toml")
STATE = "12,11,0.3,31,41,0.2,68,22,0.25"
RULE_ARGS = {"iso": ["--rule", "etc", "--splits", "2"], "aniso": ["--splits", "2", "--aniso"],
             "etc-path": ["--rule", "etc-path"]}


def _threshold_claims(data):
    """Every entry of every stored enclosure (``bounds``: its lower end grows stronger
    upwards, its upper end downwards), the magnitudes ``row_mag`` and ``speed``, ``L_z`` and
    ``tau``."""
    out = []
    for name, iv in data["bounds"].items():
        for side, grow in (("lo", +1), ("hi", -1)):
            for k in np.ndindex(np.shape(iv[side])):
                out.append((("bounds", name, side), k, grow, f"bounds.{name}.{side}"))
    for k in np.ndindex(np.shape(data["row_mag"])):
        out.append((("row_mag",), k, -1, "row_mag"))
    for k in np.ndindex(np.shape(data["speed"])):
        out.append((("speed",), k, -1, "speed"))
    return out + [(("lipschitz",), (), -1, "L_z"), (("tau",), (), +1, "tau")]


def _path_claims(data):
    """Each piece's enclosures (d, velocity: an interval each), its remainder (a magnitude),
    and tau.  Left out: the anchor Jacobian, the box and the times, whose edits are not
    stronger or weaker as such (a box edit, say, moves the anchor's containment and the
    remainder's recomputation together); verify_path rechecks them all the same."""
    out = []
    for i, p in enumerate(data["pieces"]):
        for key in ("d", "velocity"):
            for side, grow in (("lo", +1), ("hi", -1)):
                for k in np.ndindex(np.shape(p[key][side])):
                    out.append((("pieces", i, key, side), k, grow, f"pieces[{i}].{key}"))
        for k in np.ndindex(np.shape(p["remainder"])):
            out.append((("pieces", i, "remainder"), k, -1, f"pieces[{i}].remainder"))
    return out + [(("tau",), (), +1, "tau")]


@dataclass(frozen=True)
class Written:
    """A certificate as ``certify --out`` wrote it, and how to recheck it."""

    data: dict[str, Any]
    claims: list[tuple[tuple[Any, ...], tuple[int, ...], int, str]]  # (path, index, stronger direction, name)
    verdict: Callable[[dict[str, Any]], Any]
    spec: Path


@pytest.fixture(scope="module", params=[(m, r) for m in ("built-in", "expressions") for r in RULE_ARGS],
                ids=lambda p: f"{p[0]}-{p[1]}")
def written(request, tmp_path_factory):
    model, rule = request.param
    spec_path = PAPER if model == "built-in" else EXPRESSIONS
    out = tmp_path_factory.mktemp("cert") / "c.json"
    assert main(["certify", str(spec_path), "--state", STATE, "--time", "2", "--out", str(out),
                 *RULE_ARGS[rule]]) == 0
    data = json.loads(out.read_text())
    spec = load_spec(str(spec_path))
    law = phase_law(assess(spec), data["phase"], np.array(data["design_state"]))
    first_order = rule == "etc-path"

    def verdict(d):
        check = dict(delta_u=spec.controller.delta_u, spec_sha256=spec.digest, noise_bound=spec.noise.bound)
        if first_order:
            return verify_path(parse_path_certificate(d, spec.space.dim, spec.plant.m), law, **check)
        return verify(parse_certificate(d, spec.space.dim), law, **check)

    return Written(data, (_path_claims if first_order else _threshold_claims)(data), verdict, spec_path)


def _get(data, path, k):
    v = data
    for p in path:
        v = v[p]
    for i in k:
        v = v[i]
    return v


def _edited(data, path, k, value):
    d = copy.deepcopy(data)
    v = d
    for p in path[:-1]:
        v = v[p]
    if not k:
        v[path[-1]] = value
        return d
    v = v[path[-1]]
    for i in k[:-1]:
        v = v[i]
    v[k[-1]] = value
    return d


def _judged(w, path, k, grow, name, new):
    """Apply one edit and assert the campaign's statement about it."""
    old = _get(w.data, path, k)
    verdict = w.verdict(_edited(w.data, path, k, float(new)))
    if (new - old) * grow > 0:  # claims more
        assert not verdict.holds and any(name in r for r in verdict.reasons), (path, k, old, new, verdict.reasons)
    else:
        assert verdict.holds, (path, k, old, new, verdict.reasons)


def test_the_written_certificate_holds_and_each_claim_is_tight(written):
    """The campaign below relies on this: certify writes exactly what verify recomputes, so
    an edit in the stronger direction, even by one ulp, is beyond the truth (about 300
    claims per certificate, evenly spread)."""
    assert written.verdict(written.data).holds
    claims = written.claims
    for path, k, grow, name in claims[::max(1, len(claims) // 300)]:
        v = _get(written.data, path, k)
        if np.isfinite(v):
            _judged(written, path, k, grow, name, np.nextafter(v, np.inf * grow))


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_an_edit_is_rejected_exactly_when_it_claims_more(written, data):
    path, k, grow, name = data.draw(st.sampled_from(written.claims), label="field")
    old = _get(written.data, path, k)
    if not np.isfinite(old):
        # an unbounded end claims nothing; making it finite claims more (the other direction
        # has no edit: it stays unbounded)
        assume(old * grow < 0)
        new = 0.0
    else:
        how = data.draw(st.sampled_from(["smaller", "larger", "sign"]), label="edit")
        size = data.draw(st.floats(1e-9, 0.5), label="relative size")
        step = size * (abs(old) if old != 0 else 1.0)
        new = -old if how == "sign" else old + step if how == "larger" else old - step
        assume(new != old)  # the sign of 0, or a step below its ulp: no edit at all
    _judged(written, path, k, grow, name, new)


def test_verify_cert_names_an_edited_field_and_exits_1(written, tmp_path, capsys):
    path, k, grow, name = next(c for c in written.claims if np.isfinite(_get(written.data, c[0], c[1])))
    old = _get(written.data, path, k)
    f = tmp_path / "edited.json"
    f.write_text(json.dumps(_edited(written.data, path, k, old + grow * (0.1 * abs(old) + 1e-3))))
    capsys.readouterr()
    assert main(["verify-cert", str(f), "--spec", str(written.spec)]) == 1
    assert name in capsys.readouterr().out


def test_a_certificate_for_less_noise_than_the_spec_has_is_rejected(written):
    spec = load_spec(str(written.spec))
    d = copy.deepcopy(written.data)
    d["noise_bound"] = spec.noise.bound / 2 if spec.noise.bound > 0 else -1.0
    verdict = written.verdict(d)
    assert not verdict.holds and any("assumes noise up to" in r for r in verdict.reasons)


def test_a_forger_who_grows_every_claim_together_is_caught_by_the_load_check():
    """Grow the box and the thresholds by 30 %, recompute every stored bound on the grown box
    honestly (so each one follows from the recomputation), and only the load check is left to
    see that the thresholds now let ``sum_j M_kj delta_j`` exceed ``delta_u``.  With it loosened
    to ``2 delta_u`` this certificate would pass (the checker-fault table plants that)."""
    from stlverify.certificate.enclosure import enclose_refined, speed_bound
    from stlverify.certificate.records import Provenance
    from stlverify.certificate.threshold import certify, zeno_bound
    from stlverify.core.intervals import Interval, row_sum_max_up

    spec = load_spec(str(PAPER))
    state = np.array([float(v) for v in STATE.split(",")])
    law = phase_law(assess(spec), 1, spec.x0)
    data = json.loads(certify(law, state, 2.0, delta_u=spec.controller.delta_u, noise_bound=spec.noise.bound,
                              provenance=Provenance(spec.digest, 1, spec.x0)).dumps())
    cert = parse_certificate(data, spec.space.dim)
    dx, dt = cert["delta_x"] * 1.3, cert["delta_t"] * 1.3
    x, t = cert["x"], cert["t"]
    lo, hi, t_hi = x - dx, x + dx, t + dt
    steps = np.append(dx, dt)
    whole, mag = enclose_refined(law, lo, hi, t, t_hi, splits=cert["splits"], weights=steps / steps.max(),
                                 tangent=cert["tangent"])
    speed = speed_bound(law, Interval.around(x, dx), cert["u_hat"], cert["noise_bound"])
    forged = dict(cert, box_lo=lo, box_hi=hi, t_hi=t_hi, delta_x=dx, delta_t=dt, row_mag=mag,
                  bounds={k: (np.asarray(v["lo"], dtype=float), np.asarray(v["hi"], dtype=float))
                          for k, v in whole.to_json().items()},
                  lipschitz=row_sum_max_up(mag), delta=float(min(dx.min(), dt)), speed=speed,
                  tau=zeno_bound(dx, dt, speed))
    load = row_sum_max_up(mag * steps)
    assert spec.controller.delta_u < load <= 2 * spec.controller.delta_u  # what the loosened check would let by
    v = verify(forged, law, delta_u=spec.controller.delta_u, spec_sha256=spec.digest, noise_bound=spec.noise.bound)
    assert not v.holds and len(v.reasons) == 1 and v.reasons[0].startswith("the thresholds allow ||u - u_hat||_inf up to")
