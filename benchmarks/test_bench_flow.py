"""The closed-form hold against ``solve_ivp`` on the paper's run.

    pytest benchmarks/test_bench_flow.py --benchmark-enable --benchmark-only -s

``examples/paper_three_robots.toml`` under ``etc-path`` over its 77.25 s, once with every hold
in closed form (:meth:`~stlverify.control.plants.Plant.held`, the default) and once with every hold
through ``solve_ivp`` (``flow="ode"``, RK45 at rtol 1e-12, atol 1e-14, far tighter than the
default run's 1e-9 / 1e-12).  The assessment's convex programs are done once, outside the
timing.  Both runs must make the same updates, with the states at the update times equal to
1e-9 (relative to the largest coordinate); the speed-up is printed and stored as
``extra_info``.  Minutes (the ODE run): run only with ``--benchmark-enable``.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest

from stlverify import load_spec, assess
from stlverify.sim.noise import noise_from_spec
from stlverify.sim.rules import controller_named
from stlverify.sim.loop import run_task

ROOT = Path(__file__).resolve().parents[1]
RTOL, ATOL = 1e-12, 1e-14


def _updates(run):
    """Update times (N,) and the states there (N, n), over all phases."""
    segs = [s for p in run.phases for s in p.segments if s.u_hat is not None]
    return np.array([s.t0 for s in segs]), np.array([s.x0 for s in segs])


@pytest.mark.benchmark(group="closed-form-vs-ode")
def test_paper_closed_form_hold_against_solve_ivp(benchmark):
    if benchmark.disabled:
        pytest.skip("minutes of closed-loop runs through solve_ivp: run with --benchmark-enable")
    spec = load_spec(ROOT / "examples" / "paper_three_robots.toml")
    a = assess(spec)
    horizon = a.phases[-1].end

    def noise(law):
        return noise_from_spec(spec.noise, spec.space.dim, horizon=horizon, gradient=law.rho.gradient)

    rule = controller_named("etc-path")
    kwargs = dict(controller=rule, noise=noise, rtol=RTOL, atol=ATOL)
    run_task(a, **kwargs)  # warm-up: numba's cache load, first-call costs
    closed = benchmark.pedantic(run_task, args=(a,), kwargs=dict(kwargs, flow="closed"), rounds=1, iterations=1)
    started = time.perf_counter()
    ode = run_task(a, **kwargs, flow="ode")
    ode_seconds = time.perf_counter() - started
    closed_seconds = benchmark.stats.stats.median
    assert closed.ok and ode.ok, (closed.message, ode.message)
    t_c, x_c = _updates(closed)
    t_o, x_o = _updates(ode)
    assert t_c.size == t_o.size, f"{t_c.size} updates in closed form, {t_o.size} through solve_ivp"
    scale = float(np.abs(x_o).max())
    state_error = float(np.abs(x_c - x_o).max()) / scale
    time_error = float(np.abs(t_c - t_o).max())
    assert state_error <= 1e-9 and time_error <= 1e-9 * horizon
    benchmark.extra_info.update(updates=int(t_c.size), ode_seconds=ode_seconds, speedup=ode_seconds / closed_seconds,
                                state_error=state_error, time_error=time_error)
    print(f"\npaper etc-path: {t_c.size} updates either way; closed form {closed_seconds:.2f} s, solve_ivp "
          f"(rtol {RTOL:g}, atol {ATOL:g}) {ode_seconds:.2f} s: {ode_seconds / closed_seconds:.1f} times faster; "
          f"states at the updates equal to {state_error:.2g} (relative), update times to {time_error:.2g} s")
