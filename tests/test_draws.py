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
