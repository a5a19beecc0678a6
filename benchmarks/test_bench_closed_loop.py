"""Closed-loop runs side by side: the continuous law against event-triggered control.

    pytest benchmarks/test_bench_closed_loop.py --benchmark-enable --benchmark-only

Two scenarios, each run under the continuous law and the certified triggers (isotropic and
anisotropic), certification included in the event-triggered times:

* ``box``: a 2-state single integrator driven into a box in 8 s (small enough for CI,
  where benchmarks run once as tests);
* ``paper``: ``examples/paper_three_robots.toml`` over its 77.25 s.  These take minutes,
  so they run only with ``--benchmark-enable`` (and the isotropic one also needs
  ``STLVERIFY_BENCH_ISO=1``: see the README for its figures).

Compare the ratios within one run (the group's ``continuous`` row is the baseline).
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from stlverify import load_spec, loads_spec
from stlverify.rules import Continuous, Threshold
from stlverify.simulate import simulate
from stlverify.trace import summary
from tests.specs import box

ROOT = Path(__file__).resolve().parents[1]

BOX = box(10.0)

CONTROLLERS = {"continuous": Continuous(), "etc": Threshold(), "etc-aniso": Threshold(aniso=True)}


def _run(spec, controller):
    tr = simulate(spec, controller, dt=0.01)
    return tr, summary(tr, spec)


@pytest.mark.benchmark(group="closed-loop-box")
@pytest.mark.parametrize("name", list(CONTROLLERS))
def test_box_closed_loop(benchmark, name):
    spec = loads_spec(BOX, source="box")
    tr, s = benchmark.pedantic(_run, args=(spec, CONTROLLERS[name]), rounds=3, iterations=1)
    assert tr.ok and s["satisfied"] and s["funnel_margin"] > 0 and s["max_deviation"] <= s["delta_u"]
    benchmark.extra_info.update(triggers=s["triggers"], samples_100hz=s["samples_100hz"])


@pytest.mark.benchmark(group="closed-loop-paper")
@pytest.mark.parametrize("name", list(CONTROLLERS))
def test_paper_closed_loop(benchmark, name):
    if benchmark.disabled:
        pytest.skip("the paper's closed loop takes minutes: run with --benchmark-enable")
    if name == "etc" and os.environ.get("STLVERIFY_BENCH_ISO") != "1":
        pytest.skip("the isotropic paper run takes far longer; set STLVERIFY_BENCH_ISO=1")
    spec = load_spec(ROOT / "examples" / "paper_three_robots.toml")
    tr, s = benchmark.pedantic(_run, args=(spec, CONTROLLERS[name]), rounds=1, iterations=1)
    assert tr.ok and s["satisfied"] and s["funnel_margin"] > 0 and s["max_deviation"] <= s["delta_u"]
    benchmark.extra_info.update(triggers=s["triggers"], samples_100hz=s["samples_100hz"])
