"""Hypothesis profiles shared by tests/ and properties/.

* ``ci``: derandomized (a fixed seed, so every CI run draws the same examples), no
  deadline (shared machines are noisy), and a bounded number of examples per test so the
  whole suite stays well inside CI's time budget;
* ``dev`` (default): random, more examples, no deadline;
* ``thorough``: long campaigns, 20x the examples.

``too_slow`` is suppressed in ``ci`` and ``thorough`` because the law strategies solve a
convex program per example (rho_opt), which is the point, not a generation problem.

Select one with ``HYPOTHESIS_PROFILE=ci pytest`` or ``pytest --hypothesis-profile=ci``.

The draws depend only on the test, the strategy and the seed: Hypothesis would otherwise mix
the literals of every loaded local module into them, so that a suite drew one set of
examples run alone and another in the full run, and any edit to a number anywhere in the
package moved every suite's ``ci`` examples (:func:`stlverify.testing.strategies.pin_draws` says
more; ``tests/test_draws.py`` checks it).
"""

import json
import os
from pathlib import Path

from hypothesis import HealthCheck, settings

from stlverify.testing.strategies import pin_draws

settings.register_profile("ci", derandomize=True, deadline=None, max_examples=60, print_blob=True,
                          suppress_health_check=[HealthCheck.too_slow])
settings.register_profile("dev", deadline=None, max_examples=100, print_blob=True)
settings.register_profile("thorough", deadline=None, max_examples=2000, print_blob=True,
                          suppress_health_check=[HealthCheck.too_slow])
pin_draws()

settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "dev"))


# -- the order tests are handed to pytest-xdist's workers -------------------------------------------
#: seconds each test took in a full run (``--store-durations`` updates it).  Modules run
#: longest first, and inside a module its tests longest first, so that under ``-n auto`` no
#: worker is left with a long test after the others end (xdist's ``load`` scheduler hands out
#: tests in collection order), while a module's tests stay together and its module-scoped
#: fixtures are built once per worker.  A test missing from the file counts 0 s and keeps its
#: collection order among those; the order changes no test's outcome (the ``ci`` draws do not
#: depend on it, ``tests/test_draws.py``).
DURATIONS = Path(__file__).resolve().parent / ".test-durations.json"


def pytest_configure(config):
    # pytest-xdist hands each worker a quarter of its share at once by default, which with the
    # longest tests first put every one of them on one worker (563 s against 350 s for the same
    # tests unordered, 2026-12-18); a chunk of 1 keeps at most two tests pending per worker
    if getattr(config.option, "maxschedchunk", False) is None:
        config.option.maxschedchunk = 1


def pytest_addoption(parser):
    parser.addoption("--store-durations", action="store_true",
                     help=f"update {DURATIONS.name} with each test's duration (setup + call + teardown)")


def _durations() -> dict[str, float]:
    try:
        return {str(k): float(v) for k, v in json.loads(DURATIONS.read_text()).items()}
    except (OSError, ValueError, TypeError, AttributeError):
        return {}


def pytest_collection_modifyitems(config, items):
    seconds = _durations()
    if not seconds:
        return
    def module(item) -> str:
        return item.nodeid.split("::")[0]

    per_module: dict[str, float] = {}
    for item in items:
        per_module[module(item)] = per_module.get(module(item), 0.0) + seconds.get(item.nodeid, 0.0)
    # stable: ties keep their collection order
    items.sort(key=lambda item: (-per_module[module(item)], module(item), -seconds.get(item.nodeid, 0.0)))


_measured: dict[str, float] = {}


def pytest_runtest_logreport(report):
    _measured[report.nodeid] = _measured.get(report.nodeid, 0.0) + report.duration


def pytest_sessionfinish(session):
    if session.config.getoption("--store-durations") and not hasattr(session.config, "workerinput"):
        merged = {**_durations(), **_measured}  # a partial run updates what it ran and keeps the rest
        longer = {k: round(v, 2) for k, v in sorted(merged.items()) if v >= 0.1}  # the rest keep their order
        DURATIONS.write_text(json.dumps(longer, indent=0) + "\n")
