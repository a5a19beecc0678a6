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

import os

from hypothesis import HealthCheck, settings

from stlverify.testing.strategies import pin_draws

settings.register_profile("ci", derandomize=True, deadline=None, max_examples=60, print_blob=True,
                          suppress_health_check=[HealthCheck.too_slow])
settings.register_profile("dev", deadline=None, max_examples=100, print_blob=True)
settings.register_profile("thorough", deadline=None, max_examples=2000, print_blob=True,
                          suppress_health_check=[HealthCheck.too_slow])
pin_draws()

settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "dev"))
