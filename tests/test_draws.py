"""What a derandomized test draws depends only on the test and the sources (conftest.py)."""

import pkgutil
import sys

import stlverify


def test_every_stlverify_module_is_loaded_before_any_test_draws():
    # Hypothesis mixes the literals of every loaded local module into its draws; a module
    # first imported during the session would change what the tests after it draw
    names = {i.name for i in pkgutil.walk_packages(stlverify.__path__, "stlverify.")} - {"stlverify.__main__"}
    assert names, "no modules found"
    assert sorted(names - set(sys.modules)) == []


def test_every_helper_module_of_the_properties_and_benchmarks_is_loaded_too():
    import benchmarks
    import properties

    helpers = {f"{pkg.__name__}.{m.name}" for pkg in (properties, benchmarks) for m in pkgutil.iter_modules(pkg.__path__)
               if not m.name.startswith("test_")}
    assert {"properties.conftest", "properties.mutants", "properties.checker_mutants", "benchmarks.paper_phase1"} <= helpers
    assert sorted(helpers - set(sys.modules)) == []
