"""A property suite for your own plant and spec, with stlverify's capture, store and replay.

Run it with ``pytest examples/own_suite``: a failure is shrunk by Hypothesis and written to
``counterexamples/<property>/`` under your rootdir by the stlverify pytest plugin (it is
active as soon as stlverify is installed); ``stlverify inspect FILE`` shows it and
``stlverify replay FILE`` reruns it.
"""

from hypothesis import given, strategies as st

from stlverify.testing.pytest_plugin import stored_property
from stlverify.testing.scenario import Scenario

# 1. your spec, as TOML text (here: a 2-state linear plant that must enter a box in 6 s)
SPEC = """
[[system.plant]]
model = "linear"
components = { x = 2 }
A = [[0.0, 1.0], [-0.5, -0.2]]
B = [[1.0, 0.0], [0.0, 1.0]]

[task]
formula = "F[0,6] (x[0] > 0.5 & x[0] < 4.5 & x[1] > -2 & x[1] < 2)"
eta = 1.0

[controller]
gain = 5.0
delta_u = 2.0

[initial]
x = [0.0, 0.0]

[noise]
kind = "piecewise_constant"
bound = 0.05
"""


# 2. what may vary: here the initial state and the noise (knots inside the spec's bound)
@st.composite
def my_scenarios(draw):
    x0 = tuple(draw(st.lists(st.floats(-0.5, 0.5), min_size=2, max_size=2)))
    k = draw(st.integers(0, 3))
    times = tuple(sorted(set(draw(st.lists(st.floats(0.0, 6.0), min_size=k, max_size=k)))))
    values = tuple(tuple(draw(st.lists(st.floats(-0.05, 0.05), min_size=2, max_size=2))) for _ in times)
    return Scenario(SPEC, "etc", None, 0.05, times, values, source="my robot", x0=x0)


# 3. the property: the built-in checks, and any assertion of your own on the trace
@given(my_scenarios())
@stored_property("my-robot")
def test_my_robot_keeps_its_promises(scenario, trace):
    assert trace.triggers.size < 500  # your own requirement (reported by pytest, not stored)
