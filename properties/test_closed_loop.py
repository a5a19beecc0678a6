"""Closed-loop property suites on random scenarios (DESIGN.md section 4).

The certified controllers must keep every promise on every scenario the strategy draws:
funnel invariance, ``||u - u_hat||_inf <= delta_u``, Zeno-freedom and satisfaction, with
no numerical failure.  A failure is shrunk by Hypothesis and its minimal case written to
``counterexamples/<property>/`` by the stlverify pytest plugin; ``test_replay.py`` reruns
every stored case on every later run.

The known-unsafe configurations (a fixed threshold that is too large; the paper's 100 Hz
check under noise) must be *found* unsafe: those tests pass when Hypothesis finds a
counterexample, and store it as an expected failure.
"""

from __future__ import annotations

import pytest
from hypothesis import given, settings

from stlverify.pytest_plugin import PropertyFailure, check_scenario
from stlverify.store import Case, write_case
from stlverify.strategies import scenarios

from .conftest import STORE


@given(scenarios(controller="etc"))
def test_certified_etc_keeps_its_promises(scenario):
    check_scenario("certified-etc", scenario)


@given(scenarios(controller="etc-aniso"))
def test_certified_etc_aniso_keeps_its_promises(scenario):
    check_scenario("certified-etc-aniso", scenario)


def _found_unsafe(prop, strategy, note):
    @settings(print_blob=False)
    @given(strategy)
    def search(scenario):
        check_scenario(prop, scenario)

    with pytest.raises(PropertyFailure) as info:
        search()
    f = info.value
    path, _ = write_case(Case(prop, f.scenario, f.verdict.to_json(), expected=True, note=note), STORE)
    return f, path


def test_a_fixed_threshold_that_is_too_large_is_found_unsafe():
    f, path = _found_unsafe("known-unsafe-fixed-threshold", scenarios(controller="fixed", threshold=0.5),
                            "a fixed, uncertified threshold of 0.5 for every component and for time")
    assert f.verdict.check in ("deviation", "funnel", "satisfaction")


def test_the_paper_100hz_check_is_found_unsafe():
    f, path = _found_unsafe("known-unsafe-sampled-100hz", scenarios(controller="sampled"),
                            "certified anisotropic thresholds checked only every 10 ms (the paper's experiment)")
    assert f.verdict.check in ("deviation", "funnel", "zeno", "satisfaction")
