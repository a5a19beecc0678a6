"""The certificate tamper campaign (issue 12): one numeric claim of a written certificate
edited at a time.  An edit that claims more than the recomputation supports is rejected
with a reason naming the field; an edit that claims less is accepted."""

import copy
import json
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

from stlverify.assess import assess
from stlverify.certify import parse_certificate, verify
from stlverify.cli import main
from stlverify.control import phase_law
from stlverify.spec import load_spec

PAPER = Path(__file__).resolve().parents[1] / "examples" / "paper_three_robots.toml"
STATE = "12,11,0.3,31,41,0.2,68,22,0.25"


@pytest.fixture(scope="module", params=["iso", "aniso"])
def written(request, tmp_path_factory):
    out = tmp_path_factory.mktemp("cert") / "c.json"
    extra = ["--aniso"] if request.param == "aniso" else []
    assert main(["certify", str(PAPER), "--state", STATE, "--time", "2", "--splits", "2", "--out", str(out), *extra]) == 0
    data = json.loads(out.read_text())
    spec = load_spec(str(PAPER))
    law = phase_law(assess(spec), data["phase"], np.array(data["design_state"]))
    return data, spec, law


def _verdict(data, spec, law):
    cert = parse_certificate(data, spec.space.dim)
    return verify(cert, law, delta_u=spec.controller.delta_u, spec_sha256=spec.digest, noise_bound=spec.noise.bound)


def _claims(data):
    """(path, index, direction in which the claim grows stronger, the name a reason uses)."""
    out = []
    for name, iv in data["bounds"].items():
        for side, grow in (("lo", +1), ("hi", -1)):
            for k in np.ndindex(np.shape(iv[side])):
                out.append((("bounds", name, side), k, grow, f"bounds.{name}.{side}"))
    for k in np.ndindex(np.shape(data["row_mag"])):
        out.append((("row_mag",), k, -1, "row_mag"))
    for k in np.ndindex(np.shape(data["speed"])):
        out.append((("speed",), k, -1, "speed"))
    out += [(("lipschitz",), (), -1, "L_z"), (("tau",), (), +1, "tau")]
    return out


def _get(data, path, k):
    v = data
    for p in path:
        v = v[p]
    for i in k:
        v = v[i]
    return v


def _set(data, path, k, value):
    v = data
    for p in path[:-1]:
        v = v[p]
    if not k:
        v[path[-1]] = value
        return
    v = v[path[-1]]
    for i in k[:-1]:
        v = v[i]
    v[k[-1]] = value


def test_the_written_certificate_holds_and_each_claim_is_tight(written):
    data, spec, law = written
    assert _verdict(data, spec, law).holds
    # the campaign below relies on this: certify writes exactly what verify recomputes, so
    # an edit in the stronger direction is always beyond the truth
    for path, k, grow, name in _claims(data)[::7]:
        v = _get(data, path, k)
        if not np.isfinite(v):
            continue
        d = copy.deepcopy(data)
        _set(d, path, k, float(np.nextafter(v, np.inf * grow)))
        verdict = _verdict(d, spec, law)
        assert not verdict.holds and any(name in r for r in verdict.reasons), (path, k, verdict.reasons)


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_an_edit_is_rejected_exactly_when_it_claims_more(written, data):
    cert, spec, law = written
    path, k, grow, name = data.draw(st.sampled_from(_claims(cert)), label="field")
    old = _get(cert, path, k)
    if not np.isfinite(old):  # an unbounded end claims nothing; making it finite claims more
        new = 0.0 if old * grow < 0 else None
    else:
        how = data.draw(st.sampled_from(["smaller", "larger", "sign"]), label="edit")
        size = data.draw(st.floats(1e-9, 0.5), label="relative size")
        if how == "sign":
            new = -old
        else:
            step = size * (abs(old) if old != 0 else 1.0)
            new = old + step if how == "larger" else old - step
    if new is None or new == old:
        return
    d = copy.deepcopy(cert)
    _set(d, path, k, float(new))
    verdict = _verdict(d, spec, law)
    stronger = (new - old) * grow > 0
    if stronger:
        assert not verdict.holds and any(name in r for r in verdict.reasons), (path, k, old, new, verdict.reasons)
    else:
        assert verdict.holds, (path, k, old, new, verdict.reasons)


def test_verify_cert_names_an_edited_field_and_exits_1(written, tmp_path, capsys):
    data, spec, law = written
    d = copy.deepcopy(data)
    hi = d["bounds"]["eps"]["hi"]  # a scalar interval; lowering its upper end claims more
    d["bounds"]["eps"]["hi"] = hi - 0.1 * abs(hi) - 1e-3
    f = tmp_path / "edited.json"
    f.write_text(json.dumps(d))
    capsys.readouterr()
    assert main(["verify-cert", str(f), "--spec", str(PAPER)]) == 1
    assert "bounds.eps.hi" in capsys.readouterr().out


def test_a_certificate_for_less_noise_than_the_spec_has_is_rejected(written):
    data, spec, law = written
    d = copy.deepcopy(data)
    d["noise_bound"] = spec.noise.bound / 2 if spec.noise.bound > 0 else -1.0
    verdict = _verdict(d, spec, law)
    assert not verdict.holds and any("assumes noise up to" in r for r in verdict.reasons)


# -- the first-order rule's certificates (certify --rule etc-path) ---------------------------

@pytest.fixture(scope="module")
def written_path(tmp_path_factory):
    out = tmp_path_factory.mktemp("pathcert") / "c.json"
    assert main(["certify", str(PAPER), "--rule", "etc-path", "--state", STATE, "--time", "2", "--out", str(out)]) == 0
    data = json.loads(out.read_text())
    spec = load_spec(str(PAPER))
    law = phase_law(assess(spec), data["phase"], np.array(data["design_state"]))
    return data, spec, law


def _path_verdict(data, spec, law):
    from stlverify.pathcert import parse_path_certificate, verify_path

    cert = parse_path_certificate(data, spec.space.dim, spec.plant.m)
    return verify_path(cert, law, delta_u=spec.controller.delta_u, spec_sha256=spec.digest,
                       noise_bound=spec.noise.bound)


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


def test_the_written_path_certificate_holds_and_each_claim_is_tight(written_path):
    data, spec, law = written_path
    assert _path_verdict(data, spec, law).holds
    loose = []
    for path, k, grow, name in _path_claims(data):
        v = _get(data, path, k)
        d = copy.deepcopy(data)
        _set(d, path, k, float(np.nextafter(v, np.inf * grow)))
        verdict = _path_verdict(d, spec, law)
        if verdict.holds:
            loose.append((path, k))
        else:
            assert any(name in r for r in verdict.reasons), (path, k, verdict.reasons)
    assert not loose, f"{len(loose)} claims are looser than the recomputation (first {loose[0]})"


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_a_path_certificate_edit_is_rejected_exactly_when_it_claims_more(written_path, data):
    cert, spec, law = written_path
    path, k, grow, name = data.draw(st.sampled_from(_path_claims(cert)), label="field")
    old = _get(cert, path, k)
    how = data.draw(st.sampled_from(["smaller", "larger", "sign"]), label="edit")
    size = data.draw(st.floats(1e-9, 0.5), label="relative size")
    new = -old if how == "sign" else old + (1 if how == "larger" else -1) * size * (abs(old) if old != 0 else 1.0)
    if new == old:
        return
    d = copy.deepcopy(cert)
    _set(d, path, k, float(new))
    verdict = _path_verdict(d, spec, law)
    if (new - old) * grow > 0:
        assert not verdict.holds and any(name in r for r in verdict.reasons), (path, k, old, new, verdict.reasons)
    else:
        assert verdict.holds, (path, k, old, new, verdict.reasons)
