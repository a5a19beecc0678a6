"""Start-up: wall time of quick commands in a fresh process, against ``python -c "import numpy"``.

Every command here ends in well under a second of work, so its time is mostly start-up:
the interpreter, numpy, and whatever stlverify imports.  The baseline (the interpreter and
numpy alone) runs in the same session; the target is at most 0.5 s over it.  Each test
records its median and the difference over the baseline's median in ``extra_info``
(``--benchmark-json``).  Run::

    pytest benchmarks/test_bench_startup.py --benchmark-enable --benchmark-only --benchmark-group-by=group

The monitor's traces: the paper's spec on a 201-sample trace of its initial state (the one
of ``tests/test_cli.py``), where the work is nothing, and the 100,000-sample trace of
``test_bench_robustness.py`` as CSV with its formula, where reading the CSV is most of it.
"""

import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from stlverify import load_spec

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "examples" / "paper_three_robots.toml"
FORMULA_100K = "G[0,20](a >= -3 & F[0,10] b >= 0.5) & F[5,50](norm(p - [1, 0]) < 2 & abs(a) < 2)"
ROUNDS = 9
_SCRIPT = Path(sys.executable).parent / "stlverify"
# the console script when installed beside this interpreter (what a user types), else -m
STLVERIFY = [str(_SCRIPT)] if _SCRIPT.exists() else [sys.executable, "-m", "stlverify"]
BASELINE = [sys.executable, "-c", "import numpy"]


def _run(argv: list[str]) -> None:
    proc = subprocess.run(argv, capture_output=True, text=True, cwd=ROOT)
    # monitor exits 1 on a violated formula (the paper's spec on a trace that never moves)
    assert proc.returncode in ((0, 1) if "monitor" in argv else (0,)) and not proc.stderr, proc.stderr


def _median_seconds(argv: list[str], rounds: int = ROUNDS) -> float:
    times = []
    for _ in range(rounds):
        t = time.perf_counter()
        _run(argv)
        times.append(time.perf_counter() - t)
    return statistics.median(times)


@pytest.fixture(scope="module")
def baseline() -> float:
    """Median seconds of ``python -c "import numpy"``, measured in this session."""
    _run(BASELINE)  # warm the file cache
    return _median_seconds(BASELINE)


@pytest.fixture(scope="module")
def still_csv(tmp_path_factory) -> Path:
    spec = load_spec(PAPER)
    t = np.linspace(0, 100, 201)
    path = tmp_path_factory.mktemp("startup") / "still.csv"
    np.savetxt(path, np.column_stack([t, np.tile(spec.x0, (t.size, 1))]), fmt="%.17g", delimiter=",",
               header=",".join(["t"] + spec.space.labels()), comments="")
    return path


@pytest.fixture(scope="module")
def trace_100k_csv(tmp_path_factory) -> Path:
    n = 100_000
    rng = np.random.default_rng(7)  # the trace of test_bench_robustness.py
    t = np.arange(n, dtype=float)
    x = np.column_stack([2 * np.sin(t / 300) + 0.3 * rng.standard_normal(n), np.cos(t / 50),
                         np.sin(t / 700) + 1, np.cos(t / 900)])
    path = tmp_path_factory.mktemp("startup") / "trace_100k.csv"
    np.savetxt(path, np.column_stack([t, x]), fmt="%.17g", delimiter=",", header="time,a,b,p[0],p[1]", comments="")
    return path


def _bench(benchmark, baseline: float, argv: list[str]) -> None:
    _run(argv)  # warm-up: the file cache, numba's and Python's caches
    benchmark.pedantic(_run, args=(argv,), rounds=ROUNDS, iterations=1)
    benchmark.extra_info["baseline_median_s"] = baseline
    if benchmark.stats is not None:  # None when benchmarks are disabled (one plain run)
        median = benchmark.stats.stats.median
        benchmark.extra_info["median_s"] = median
        benchmark.extra_info["over_baseline_s"] = median - baseline


@pytest.mark.benchmark(group="startup")
def test_python_import_numpy_baseline(benchmark, baseline):
    _bench(benchmark, baseline, BASELINE)


@pytest.mark.benchmark(group="startup")
def test_stlverify_version(benchmark, baseline):
    _bench(benchmark, baseline, [*STLVERIFY, "--version"])


@pytest.mark.benchmark(group="startup")
def test_stlverify_help(benchmark, baseline):
    _bench(benchmark, baseline, [*STLVERIFY, "--help"])


@pytest.mark.benchmark(group="startup")
def test_stlverify_monitor_paper_spec_201_samples(benchmark, baseline, still_csv):
    _bench(benchmark, baseline, [*STLVERIFY, "monitor", str(PAPER), str(still_csv)])


@pytest.mark.benchmark(group="startup")
def test_stlverify_monitor_formula_100k_samples(benchmark, baseline, trace_100k_csv):
    _bench(benchmark, baseline, [*STLVERIFY, "monitor", "--formula", FORMULA_100K, str(trace_100k_csv)])
