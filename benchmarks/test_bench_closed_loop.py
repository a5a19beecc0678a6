"""Closed-loop runs side by side: the continuous law against event-triggered control.

    pytest benchmarks/test_bench_closed_loop.py --benchmark-enable --benchmark-only

* ``box``: a 2-state single integrator driven into a box in 8 s, under the continuous law
  and the certified rules (small enough for CI, where benchmarks run once as tests);
* ``paper``: ``examples/paper_three_robots.toml`` over its 77.25 s, the run alone (the
  assessment's convex programs are done once, outside the timing, and are the same for
  every rule): the continuous law (the baseline), the ideal rule, the first-order rule and
  its 100 Hz variant.  The paper's threshold rules take minutes under the scalar gain and
  tens of seconds under the balanced one; they run with ``STLVERIFY_BENCH_SLOW=1``.

Compare the ratios within one run (the group's ``continuous`` row is the baseline).
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from stlverify import load_spec, loads_spec, assess
from stlverify.sim.noise import noise_from_spec
from stlverify.sim.rules import controller_named
from stlverify.sim.loop import run_task, simulate
from stlverify.sim.traces import summary
from stlverify.testing.scenario import box_spec

ROOT = Path(__file__).resolve().parents[1]

BOX = box_spec(10.0)

BOX_RULES = ("continuous", "etc", "etc-aniso", "etc-path", "etc-path-periodic")
PAPER_RULES = ("continuous", "direct", "etc-path", "etc-path-periodic", "etc", "etc-aniso")
SLOW = ("etc", "etc-aniso")


def _run(spec, controller):
    tr = simulate(spec, controller, dt=0.01)
    return tr, summary(tr, spec)


@pytest.mark.benchmark(group="closed-loop-box")
@pytest.mark.parametrize("name", BOX_RULES)
def test_box_closed_loop(benchmark, name):
    spec = loads_spec(BOX, source="box")
    tr, s = benchmark.pedantic(_run, args=(spec, controller_named(name)), rounds=3, iterations=1)
    assert tr.ok and s.satisfied and s.funnel_margin > 0 and s.max_deviation <= s.delta_u
    benchmark.extra_info.update(triggers=s.triggers, samples_100hz=s.samples_100hz)


@pytest.fixture(scope="module")
def paper():
    spec = load_spec(ROOT / "examples" / "paper_three_robots.toml")
    a = assess(spec)
    horizon = a.phases[-1].end
    return spec, a, (lambda law: noise_from_spec(spec.noise, spec.space.dim, horizon=horizon,
                                                 gradient=law.rho.gradient))


@pytest.mark.benchmark(group="closed-loop-paper")
@pytest.mark.parametrize("name", PAPER_RULES)
def test_paper_closed_loop(benchmark, paper, name):
    if benchmark.disabled:
        pytest.skip("the paper's closed loop takes seconds per round: run with --benchmark-enable")
    if name in SLOW and os.environ.get("STLVERIFY_BENCH_SLOW") != "1":
        pytest.skip("the threshold rules take far longer on the paper; set STLVERIFY_BENCH_SLOW=1")
    spec, a, noise = paper
    rule = controller_named(name)
    run_task(a, controller=rule, noise=noise)  # warm-up: numba's cache load, first-call costs
    run = benchmark.pedantic(run_task, args=(a,), kwargs=dict(controller=rule, noise=noise),
                             rounds=1 if name in SLOW else 5, iterations=1)
    assert run.ok, run.message
    benchmark.extra_info.update(triggers=int(run.triggers.size))
