"""Expression plants against the built-in model, and the generated code's compile, in one run.

    pytest benchmarks/test_bench_expressions.py --benchmark-enable --benchmark-only -s

* ``test_robots_as_expressions_against_the_built_in``: the paper's task under ``etc-path``,
  whole runs of ``examples/paper_three_robots.toml`` and of the same robots written as
  expression plants (``examples/paper_three_robots_expressions.toml``), alternated round by
  round so both see the same machine; the ratio of their medians is the figure (target: at
  most 1.5), and both runs' update counts are recorded.
* ``test_generated_code_first_and_second_process``: a model never seen (a fresh cache
  folder) loaded, derived, generated, compiled and run in a new process, then the same in a
  second process, which only imports the module and numba's cached machine code.

Without ``--benchmark-enable`` both run once as tests and check their results only.
"""

from __future__ import annotations

import os
import statistics
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from stlverify import load_spec
from stlverify.sim.loop import controller_named, simulate

ROOT = Path(__file__).resolve().parents[1]
BUILT_IN = ROOT / "examples" / "paper_three_robots.toml"
EXPRESSIONS = ROOT / "examples" / "paper_three_robots_expressions.toml"


def _run(path: Path) -> tuple[float, int]:
    spec = load_spec(str(path))
    t = time.perf_counter()
    run = simulate(spec, controller_named("etc-path"))
    return time.perf_counter() - t, int(sum(len(p.triggers) for p in run.phases))


@pytest.mark.benchmark(group="expressions")
def test_robots_as_expressions_against_the_built_in(benchmark):
    rounds = 5 if not benchmark.disabled else 1
    _run(BUILT_IN), _run(EXPRESSIONS)  # compiled (or loaded from the cache) outside the timing
    times: dict[str, list[float]] = {"built-in": [], "expressions": []}
    counts: dict[str, int] = {}

    def both() -> None:
        for name, path in (("built-in", BUILT_IN), ("expressions", EXPRESSIONS)):
            seconds, counts[name] = _run(path)
            times[name].append(seconds)

    benchmark.pedantic(both, rounds=rounds, iterations=1)
    ratio = statistics.median(times["expressions"]) / statistics.median(times["built-in"])
    benchmark.extra_info.update(ratio=ratio, updates=counts, seconds=times)
    print(f"\nthe paper's robots under etc-path: built-in {statistics.median(times['built-in']):.2f} s, as expressions "
          f"{statistics.median(times['expressions']):.2f} s (medians of {rounds}), ratio {ratio:.2f}; updates {counts}")
    assert abs(counts["expressions"] - counts["built-in"]) <= 0.02 * counts["built-in"]


SCRIPT = textwrap.dedent("""
    import time
    t0 = time.perf_counter()
    from stlverify import StateSpace, parse
    from stlverify.control.expression_plant import ExpressionPlant
    import numpy as np
    plant = ExpressionPlant.from_expressions({"x": 2}, inputs=2, f=["0.1*tanh(x[0])", "-0.2*x[1]"],
        g=[["1 + 0.3*sin(x[1])^2", "0"], ["0.1*cos(x[0])", "2"]])
    pred = parse("3 - exp(-x[0]) - x[1]^2 > 0", StateSpace.from_dims({"x": 2}))
    from stlverify.control.expression_plant import _expression_block_arrays
    from stlverify.logic._softmin import expression_arrays
    _expression_block_arrays((plant,)); expression_arrays((pred,))   # every function the kernels call
    plant.held(np.zeros(2), np.ones(2), np.zeros(2))(np.linspace(0, 1, 5))
    print(time.perf_counter() - t0)
""")


@pytest.mark.benchmark(group="expressions")
def test_generated_code_first_and_second_process(benchmark, tmp_path):
    env = {**os.environ, "STLVERIFY_CACHE_DIR": str(tmp_path / "cache")}

    def fresh() -> float:
        out = subprocess.run([sys.executable, "-c", SCRIPT], capture_output=True, text=True, env=env, cwd=ROOT)
        assert out.returncode == 0, out.stderr
        return float(out.stdout.split()[-1])

    first = fresh()
    second = benchmark.pedantic(fresh, rounds=3 if not benchmark.disabled else 1, iterations=1)
    benchmark.extra_info.update(first_process=first, second_process=second)
    print(f"\na new model: first process {first:.2f} s (derived, generated, compiled), later processes "
          f"{second:.2f} s (loaded)")
    assert second < first
