"""``stlverify check`` on the paper's spec: one worker against two, in the same run.

    pytest benchmarks/test_bench_check.py --benchmark-enable --benchmark-only -s

Each round is the README's main job (``examples/paper_three_robots.toml``, ``etc-path``, the
ci profile's 10 examples, all six properties), through :func:`stlverify.testing.runner.run_check`
(what the CLI runs, without printing).  The speed-up is the median of the one-worker runs
over the median of the two-worker runs; the reports must be identical.  Run only with
``--benchmark-enable`` (tens of seconds per round).
"""

from __future__ import annotations

from pathlib import Path

import pytest

from stlverify.testing.runner import run_check

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "examples" / "paper_three_robots.toml"
MEDIANS: dict[int, float] = {}
REPORTS: dict[int, dict] = {}


def _comparable(report) -> dict:
    out = report.to_json()
    for k in ("seconds", "workers", "shrink_runs"):
        out.pop(k)
    for t in out["properties"].values():
        t.pop("seconds")
    return out


@pytest.mark.benchmark(group="check-paper-workers")
@pytest.mark.parametrize("workers", [1, 2])
def test_check_paper_workers(benchmark, workers, tmp_path):
    if benchmark.disabled:
        pytest.skip("tens of seconds per round: run with --benchmark-enable")
    report = benchmark.pedantic(run_check, args=(str(PAPER),),
                                kwargs=dict(controller="etc-path", workers=workers, store=tmp_path / "cx"),
                                rounds=3, iterations=1)
    assert report.holds and report.examples == 10
    MEDIANS[workers] = benchmark.stats.stats.median
    REPORTS[workers] = _comparable(report)
    if len(MEDIANS) == 2:
        assert REPORTS[1] == REPORTS[2]
        speedup = MEDIANS[1] / MEDIANS[2]
        benchmark.extra_info["speedup_over_one_worker"] = speedup
        print(f"\ncheck on the paper: 1 worker {MEDIANS[1]:.1f} s, 2 workers {MEDIANS[2]:.1f} s, "
              f"speed-up {speedup:.2f}")
