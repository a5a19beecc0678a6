"""The certificate check: each hold's certified Jacobian bounds against the run."""

import dataclasses

import numpy as np
import pytest

import stlverify.sim.rules as sim
from stlverify.testing.scenario import Scenario
from stlverify.testing.verdicts import certificate, judge

SPEC = """
[[system.plant]]
model = "single_integrator"
components = { x = 2 }

[task]
formula = "F[0,3] (norm(x - [1, 1])^2 < 1 & x[0] - 0.2 >= 0)"
eta = 1.0

[controller]
gain = 5.0
delta_u = 1.0
predicates = "smooth_equivalent"

[initial]
x = [-1.0, 0.0]
"""


def _run(controller, monkeypatch=None, scale=None):
    if scale is not None:
        real = sim.certify

        def unsound(*a, **k):
            c = real(*a, **k)
            return dataclasses.replace(c, row_mag=c.row_mag * scale)

        monkeypatch.setattr(sim, "certify", unsound)
    return Scenario(SPEC, controller, 0.05 if controller == "fixed" else None, 0.0, (), (), source="t").run()


@pytest.mark.parametrize("controller", ["etc", "etc-aniso"])
def test_a_sound_certificate_holds_on_the_run_and_the_claim_is_not_vacuous(controller):
    spec, tr = _run(controller)
    v = certificate(tr, spec)
    assert v.holds and np.isfinite(v.margin), v.message
    p = tr.phases[0]
    judged = np.isfinite(p.claim_excess)
    assert judged.sum() > 0.5 * judged.size  # the grid lies in the certified boxes
    assert all(w.holds for w in judge(tr, spec)), [w.message for w in judge(tr, spec) if not w.holds]


def test_an_unsound_certificate_is_caught_although_the_deviation_stays_below_delta_u(monkeypatch):
    """Bounds cut to a third: the thresholds were computed from the true bounds, so
    ``||u - u_hat||`` still stays below delta_u, but the claimed ``M`` is broken."""
    spec, tr = _run("etc", monkeypatch, scale=1.0 / 3.0)
    v = certificate(tr, spec)
    assert not v.holds and v.margin < 0 and "exceeded" in v.message
    assert next(w for w in judge(tr, spec) if w.check == "deviation").holds


def test_an_uncertified_rule_has_no_claim_to_check():
    spec, tr = _run("fixed")
    v = certificate(tr, spec)
    assert v.holds and v.message == "no certified hold was measured"
