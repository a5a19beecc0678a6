"""Hypothesis profiles shared by tests/ and properties/.

* ``ci``: derandomized (a fixed seed, so every CI run draws the same examples), no
  deadline (shared machines are noisy), and a bounded number of examples per test so the
  whole suite stays well inside CI's time budget;
* ``dev`` (default): random, more examples, no deadline;
* ``thorough``: long campaigns, 20x the examples.

``too_slow`` is suppressed in ``ci`` and ``thorough`` because the law strategies solve a
convex program per example (rho_opt), which is the point, not a generation problem.

Select one with ``HYPOTHESIS_PROFILE=ci pytest`` or ``pytest --hypothesis-profile=ci``.
"""

import os

from hypothesis import HealthCheck, settings

settings.register_profile("ci", derandomize=True, deadline=None, max_examples=60, print_blob=True,
                          suppress_health_check=[HealthCheck.too_slow])
settings.register_profile("dev", deadline=None, max_examples=100, print_blob=True)
settings.register_profile("thorough", deadline=None, max_examples=2000, print_blob=True,
                          suppress_health_check=[HealthCheck.too_slow])
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "dev"))
