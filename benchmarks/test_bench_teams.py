"""Run time of chain teams against their size, for the continuous law and the certified
first-order rule, in one run:

    pytest benchmarks/test_bench_teams.py --benchmark-enable --benchmark-only -s

Each team (:func:`stlverify.testing.teams.chain_team`, ``eta`` 1 up to 24 robots and 2 at
48, as :func:`benchmarks.team_margins.team_eta`) is assessed and run once per rule; the
figure is the exponent of a least-squares fit ``seconds ~ N^p`` over the sizes, per rule,
printed with the updates and margins (docs/teams.md).  Absolute times on a shared machine
are noisy: compare the rules within the run.  Without ``--benchmark-enable`` it runs the
6- and 12-robot teams once, as a test of their results only.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from benchmarks.team_margins import run

SIZES = (6, 12, 24, 48)
RULES = ("continuous", "etc-path")


def _run(n: int, rule: str) -> tuple[float, int, float]:
    r = run(n, rule)
    assert r["status"].value == "completed"
    return r["seconds"], r["updates"], r["margin"]


def _exponent(sizes: list[int], seconds: list[float]) -> float:
    """The slope of log(seconds) against log(N), least squares."""
    return float(np.polyfit(np.log(sizes), np.log(seconds), 1)[0])


@pytest.mark.benchmark(group="teams")
def test_run_time_against_team_size(benchmark):
    sizes = list(SIZES) if not benchmark.disabled else [6, 12]
    _run(3, "etc-path")  # compiled (or loaded from the cache) outside the timing
    rows: dict[str, list[tuple[int, float, int, float]]] = {rule: [] for rule in RULES}

    def all_sizes() -> None:
        for n in sizes:
            for rule in RULES:
                seconds, updates, margin = _run(n, rule)
                rows[rule].append((n, seconds, updates, margin))

    benchmark.pedantic(all_sizes, rounds=1, iterations=1)
    fits = {rule: _exponent([r[0] for r in rows[rule]], [r[1] for r in rows[rule]]) for rule in RULES}
    benchmark.extra_info.update(rows=rows, exponents=fits)
    print("\n| N | rule | run (s) | updates | smallest margin |\n|---|---|---|---|---|")
    for rule in RULES:
        for n, seconds, updates, margin in rows[rule]:
            print(f"| {n} | {rule} | {seconds:.2f} | {updates} | {margin:.4g} |")
    print("fitted exponents (seconds ~ N^p): " + ", ".join(f"{r} {p:.2f}" for r, p in fits.items()))
    law = {n: m for n, _, _, m in rows["continuous"]}
    for n, _, _, margin in rows["etc-path"]:
        assert margin >= 0.25 * law[n], (n, margin, law[n])  # the certified rule keeps a quarter of the law's margin
    assert all(math.isfinite(p) for p in fits.values())
