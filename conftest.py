"""Hypothesis profiles shared by tests/ and properties/.

* ``ci``: derandomized (a fixed seed, so every CI run draws the same examples), no
  deadline (shared machines are noisy), and a bounded number of examples per test so the
  whole suite stays well inside CI's time budget;
* ``dev`` (default): random, more examples, no deadline;
* ``thorough``: long campaigns, 20x the examples.

``too_slow`` is suppressed in ``ci`` and ``thorough`` because the law strategies solve a
convex program per example (rho_opt), which is the point, not a generation problem.

Select one with ``HYPOTHESIS_PROFILE=ci pytest`` or ``pytest --hypothesis-profile=ci``.

Every stlverify module, and the helper modules of properties/ and benchmarks/, are imported here, before any
test draws: Hypothesis mixes the literals of every loaded local module into its draws, so
without this the ``ci`` profile drew one set of examples for a test run alone and another
in the full run (:func:`stlverify.strategies.load_every_module` says more).  The draws of a
derandomized run then depend only on the test and the sources, whatever else is selected.
"""

import os

from hypothesis import HealthCheck, settings

import benchmarks
import properties
from stlverify.strategies import load_every_module

settings.register_profile("ci", derandomize=True, deadline=None, max_examples=60, print_blob=True,
                          suppress_health_check=[HealthCheck.too_slow])
settings.register_profile("dev", deadline=None, max_examples=100, print_blob=True)
settings.register_profile("thorough", deadline=None, max_examples=2000, print_blob=True,
                          suppress_health_check=[HealthCheck.too_slow])
# with the helper modules of the properties and the benchmarks (not test files, so Hypothesis
# reads their literals too; the benchmarks are collected by the full run)
load_every_module(properties, benchmarks)

settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "dev"))
