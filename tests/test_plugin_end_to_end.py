"""End to end through pytest: a failing property writes a counterexample, the next run
replays it and fails, and once the fault is gone the same file replays as a passing
regression.  The fault is a planted one (certified thresholds times 10), switched on by an
environment variable in the inner project's conftest."""


import pytest

from .specs import box

pytest_plugins = ["pytester"]

CONFTEST = '''
import dataclasses, os
import pytest
import stlverify.sim.rules as sim

@pytest.fixture(autouse=True)
def _mutant(monkeypatch):
    if os.environ.get("PLANT_FAULT") == "1":
        original = sim.certify
        def certify(*a, **kw):
            c = original(*a, **kw)
            return dataclasses.replace(c, delta_x=10 * c.delta_x, delta_t=10 * c.delta_t)
        monkeypatch.setattr(sim, "certify", certify)
'''

SUITE = '''
from hypothesis import given, settings, strategies as st
from stlverify.testing.pytest_plugin import stored_property
from stlverify.testing.scenario import Scenario

SPEC = __BOX__

@settings(max_examples=20, derandomize=True, database=None, deadline=None)
@given(st.tuples(st.floats(-0.5, 0.5), st.floats(-0.5, 0.5)))
def test_box(x0):
    check(Scenario(SPEC, "etc", None, source="box", x0=x0))

@stored_property("box")
def check(scenario, trace):
    pass  # the decorator runs every stlverify check; a suite adds its own assertions here
'''

SUITE = SUITE.replace("__BOX__", repr(box(4.0)))  # the inner project has no tests package

REPLAY = '''
import pathlib, pytest
from stlverify.testing.pytest_plugin import replay
from stlverify.testing.store import case_files

FILES = case_files(pathlib.Path(__file__).parent / "store")

@pytest.mark.parametrize("path", FILES)
def test_replay(path, request):
    request.node._stlverify_replay = True
    r = replay(path)
    assert not r.reproduced, f"regression: {r.verdict.message}"
'''


def test_capture_replay_and_fix(pytester, monkeypatch):
    pytester.makeconftest(CONFTEST)
    pytester.makepyfile(test_suite=SUITE)
    store = pytester.path / "store"
    monkeypatch.setenv("PLANT_FAULT", "1")
    first = pytester.runpytest_subprocess("test_suite.py", "--stlverify-store", str(store), "-p", "no:cacheprovider")
    first.assert_outcomes(failed=1)
    files = sorted(store.glob("box/*.json"))
    assert len(files) == 1, first.stdout.str()
    pytester.makepyfile(test_replay=REPLAY)
    again = pytester.runpytest_subprocess("test_replay.py", "-p", "no:cacheprovider")
    again.assert_outcomes(failed=1)  # the fault is still there: the stored case fails again
    monkeypatch.setenv("PLANT_FAULT", "0")
    fixed = pytester.runpytest_subprocess("test_replay.py", "-p", "no:cacheprovider")
    fixed.assert_outcomes(passed=1)  # the same file is now a passing regression
    assert sorted(store.glob("box/*.json")) == files  # replays write nothing


def test_two_xdist_workers_storing_the_same_and_other_cases_lose_and_corrupt_nothing(pytester, monkeypatch):
    """``pytest -n 2``: four copies of one property (the same derandomized draws, so the same
    minimal case, written by both workers at about the same time) and one more property with
    its own case.  The store must end with exactly one valid file per case, no temporary
    files, and every file must replay."""
    import json
    import re

    pytest.importorskip("xdist")
    from stlverify.testing.store import read_case

    pytester.makeconftest(CONFTEST)
    head = "@settings(max_examples=20, derandomize=True, database=None, deadline=None)\n"
    assert SUITE.count(head + "@given") == 1
    suite = SUITE.replace(head + "@given", "@pytest.mark.parametrize('copy', range(4))\n" + head + "@given")
    suite = suite.replace("def test_box(x0):", "def test_box(copy, x0):")
    suite = "import pytest\n" + suite + '''

@settings(max_examples=20, derandomize=True, database=None, deadline=None)
@given(st.tuples(st.floats(-0.5, 0.5), st.floats(-0.5, 0.5)))
def test_other(x0):
    check_other(Scenario(SPEC.replace("gain = 1.0", "gain = 2.0"), "etc", None, source="box", x0=x0))

@stored_property("other")
def check_other(scenario, trace):
    pass  # as check above: only the stlverify checks
'''
    pytester.makepyfile(test_suite=suite)
    store = pytester.path / "store"
    monkeypatch.setenv("PLANT_FAULT", "1")
    res = pytester.runpytest_subprocess("test_suite.py", "-n", "2", "-v", "--stlverify-store", str(store),
                                        "-p", "no:cacheprovider")
    res.assert_outcomes(failed=5)
    out = res.stdout.str()
    assert all(re.search(rf"\[{w}\] .*FAILED test_suite.py::test_box", out) for w in ("gw0", "gw1")), out  # both wrote it
    box, other = sorted(store.glob("box/*")), sorted(store.glob("other/*"))
    assert len(box) == 1 and len(other) == 1, res.stdout.str()
    # no temporary file left (write_case's are ".tmp-*.json", so the suffix alone would not tell)
    assert sorted(p.relative_to(store) for p in store.rglob("*") if p.is_file()) == \
        sorted(p.relative_to(store) for p in box + other)
    for p in box + other:
        json.loads(p.read_text())
        assert read_case(p).prop == p.parent.name
    pytester.makepyfile(test_replay=REPLAY)
    again = pytester.runpytest_subprocess("test_replay.py", "-n", "2", "-p", "no:cacheprovider")
    again.assert_outcomes(failed=2)  # both still fail with the fault in place
