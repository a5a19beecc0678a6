"""The paper's robots written as expression plants reproduce the built-in model.

``examples/paper_three_robots_expressions.toml`` is the paper's spec with each robot written
out as ``x' = g(x) u``, ``g = Rot(th) (B^T)^-1 R`` in expressions.  Everything derived from
those expressions (the Jacobians, the enclosures, the flow, Assumption 1) must give the
built-in model's run and certificates: the same update count within 2 %, every check
holding, and at the same states the same ``delta`` and ``tau`` within 1e-9 relative.
"""

from pathlib import Path

import numpy as np
import pytest

from stlverify import assess, certify, certify_path, load_spec, phase_law
from stlverify.sim.loop import controller_named, simulate
from stlverify.testing.verdicts import judge

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
BUILT_IN, EXPRESSIONS = EXAMPLES / "paper_three_robots.toml", EXAMPLES / "paper_three_robots_expressions.toml"


@pytest.fixture(scope="module")
def runs():
    out = {}
    for name, path in (("built-in", BUILT_IN), ("expressions", EXPRESSIONS)):
        spec = load_spec(str(path))
        out[name] = (spec, simulate(spec, controller_named("etc-path")))
    return out


def test_the_expression_robots_send_the_built_in_robots_updates_and_keep_every_check(runs):
    counts = {name: sum(len(p.triggers) for p in run.phases) for name, (_, run) in runs.items()}
    assert abs(counts["expressions"] - counts["built-in"]) <= 0.02 * counts["built-in"], counts
    spec, run = runs["expressions"]
    verdicts = judge(run, spec)
    assert all(v.holds for v in verdicts), [v.message for v in verdicts if not v.holds]
    assert len(verdicts) == 6


@pytest.mark.parametrize("t, offset", [(0.0, 0.0), (2.0, 0.3), (40.5, 0.1)])
def test_the_expression_robots_certificates_are_the_built_in_ones(t, offset):
    got = {}
    for name, path in (("built-in", BUILT_IN), ("expressions", EXPRESSIONS)):
        spec = load_spec(str(path))
        a = assess(spec)
        k = 1 if t < a.phases[0].end else 2
        x = spec.x0 + offset * np.arange(1, spec.space.dim + 1) / spec.space.dim
        law = phase_law(a, k, x, compiled=True)
        cert = certify(law, x, t, delta_u=spec.controller.delta_u)
        path_cert = certify_path(law, x, t, delta_u=spec.controller.delta_u, t_end=a.phases[k - 1].end)
        got[name] = (cert.delta, cert.tau, path_cert.tau)
    for a, b in zip(got["built-in"], got["expressions"]):
        assert b == pytest.approx(a, rel=1e-9), got
