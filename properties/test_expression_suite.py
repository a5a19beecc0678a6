"""Closed-loop suites of expression plants and expression predicates.

The strategy (:func:`stlverify.testing.expression_strategies.expression_scenarios`) draws a plant from
three families of fixed shape with random numbers (a scaled integrator with a drift, inputs
that turn with the state, populations with harvesting on a domain away from 0) and a task
of expression predicates around a feasible point; the certified rules must keep every
promise on every draw, as on the built-in models (``test_closed_loop.py``), and a failure is
stored and replayed the same way.  A model's code is compiled once per shape, so the suite
compiles a handful of modules however many examples it draws.
"""

from __future__ import annotations

from hypothesis import given, settings

from stlverify.testing.pytest_plugin import check_scenario
from stlverify.testing.expression_strategies import expression_scenarios

EXAMPLES = max(10, settings().max_examples // 3)


@settings(max_examples=EXAMPLES)
@given(expression_scenarios(controller="etc-path"))
def test_expression_models_keep_the_first_order_rules_promises(scenario):
    check_scenario("certified-expression-etc-path", scenario, stiff_edges=True)


@settings(max_examples=EXAMPLES)
@given(expression_scenarios(controller="etc"))
def test_expression_models_keep_the_threshold_rules_promises(scenario):
    check_scenario("certified-expression-etc", scenario, stiff_edges=True)
