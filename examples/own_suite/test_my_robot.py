"""A property suite for your own plant and spec, with stlverify's capture, store and replay.

Run it with ``pytest examples/own_suite``: a failure is shrunk by Hypothesis and written to
``counterexamples/<property>/`` under your rootdir by the stlverify pytest plugin (it is
active as soon as stlverify is installed); ``stlverify inspect FILE`` shows it and
``stlverify replay FILE`` reruns it.
"""

from hypothesis import given

from stlverify.testing.pytest_plugin import stored_property
from stlverify.testing.strategies import scenarios_of

# 1. your spec, as TOML text (here: a 2-state plant of your own, written as expressions,
#    that must enter a box in 6 s against a nonlinear spring)
SPEC = """
[[system.plant]]
model = "expression"
components = { x = 2 }
inputs = 2
params = { k = 0.5, c = 0.2 }
f = ["x[1]", "-k*sin(x[0]) - c*x[1]"]
g = [["1", "0"], ["0", "1 + 0.1*x[0]^2"]]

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


# 2. what may vary: the initial state around the spec's, noise within its bound and the
#    model's parameters within 5 % (each drawn so that a failure shrinks toward the spec)
# 3. the property: the built-in checks, and any assertion of your own on the trace
@given(scenarios_of(SPEC, controller="etc-path", source="my robot", params=0.05))
@stored_property("my-robot")
def test_my_robot_keeps_its_promises(scenario, trace):
    assert trace.triggers.size < 500  # your own requirement (reported by pytest, not stored)
