"""The checker's planted faults (properties/checker_mutants.py) still apply to the sources:
each edit's text occurs exactly once, so the table cannot go stale without a failure here.
Running the table takes about a minute (python -m properties.checker_mutants)."""

import pytest

from .checker_mutants import CHECKER_MUTANTS, applies


@pytest.mark.parametrize("name", list(CHECKER_MUTANTS))
def test_the_planted_fault_still_applies(name):
    assert applies(name), f"{name}: its text is no longer in {CHECKER_MUTANTS[name][0]} exactly once; re-pin it"
