"""End to end through pytest: a failing property writes a counterexample, the next run
replays it and fails, and once the fault is gone the same file replays as a passing
regression.  The fault is a planted one (certified thresholds times 10), switched on by an
environment variable in the inner project's conftest."""


pytest_plugins = ["pytester"]

CONFTEST = '''
import dataclasses, os
import pytest
import stlverify.simulate as sim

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
from stlverify.pytest_plugin import stored_property
from stlverify.scenario import Scenario

SPEC = """
[[system.plant]]
model = "single_integrator"
components = { x = 2 }
[task]
formula = "F[0,4] (x[0] > 1 & x[1] > 1 & x[0] < 5 & x[1] < 5)"
eta = 1.0
[controller]
gain = 1.0
delta_u = 1.0
[initial]
x = [0.0, 0.0]
"""

@settings(max_examples=20, derandomize=True, database=None, deadline=None)
@given(st.tuples(st.floats(-0.5, 0.5), st.floats(-0.5, 0.5)))
def test_box(x0):
    check(Scenario(SPEC, "etc", None, source="box", x0=x0))

@stored_property("box")
def check(scenario, trace):
    pass
'''

REPLAY = '''
import pathlib, pytest
from stlverify.pytest_plugin import replay
from stlverify.store import case_files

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
