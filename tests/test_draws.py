"""What a derandomized test draws depends only on the test, the strategy and the seed
(conftest.py pins it with :func:`stlverify.testing.strategies.pin_draws`)."""

import importlib.util
import sys

import pytest
from hypothesis import given, settings, strategies as st
from hypothesis.internal.conjecture import providers
from hypothesis.internal.constants_ast import is_local_module_file

_NEW_FLOAT, _NEW_INT, _NEW_TEXT = 7.2915e-3, 816_357, "qzxwv"


@pytest.fixture(autouse=True)
def _no_pool_leaks_into_later_tests():
    # Hypothesis caches the permitted constants per choice type (CONSTANTS_CACHE) across
    # tests; a test here that fills the pool must not leave that cache behind, or every
    # later test of this worker draws from it (a first version of these tests did, and the
    # etc-path suite drew another example in one worker than in a clean run)
    providers.CONSTANTS_CACHE.cache.clear()
    yield
    providers.CONSTANTS_CACHE.cache.clear()


def _draws() -> list:
    seen: list = []

    @settings(derandomize=True, database=None, max_examples=300, deadline=None)
    @given(st.floats(allow_nan=False), st.integers(), st.text(max_size=8))
    def collect(x, i, s):
        seen.append((x, i, s))

    collect()
    return seen


def _hits(draws: list) -> int:
    return sum((x == _NEW_FLOAT) + (i == _NEW_INT) + (s == _NEW_TEXT) for x, i, s in draws)


def test_loading_a_module_of_new_literals_changes_no_draw(tmp_path):
    before = _draws()
    path = tmp_path / "stlverify_draws_probe.py"
    path.write_text(f"A = {_NEW_FLOAT!r}\nB = {_NEW_INT}\nC = {_NEW_TEXT!r}\n")
    # the probe must be code Hypothesis reads literals from (a path under a folder named
    # tests/ would not be), or this test would pass with the pin broken
    assert is_local_module_file(str(path))
    spec = importlib.util.spec_from_file_location("stlverify_draws_probe", path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    try:
        spec.loader.exec_module(module)
        after = _draws()
    finally:
        del sys.modules[spec.name]
    assert after == before
    assert _hits(after) == 0


def test_the_check_above_would_see_a_pool_that_reached_the_draws(monkeypatch):
    # the control: with Hypothesis's pool holding the probe's literals (what it collects from
    # a local module when nothing pins it) the same test draws them and draws differently
    pool = providers.Constants(integers={_NEW_INT}, floats={_NEW_FLOAT}, strings={_NEW_TEXT})
    pinned = _draws()
    monkeypatch.setattr(providers, "_get_local_constants", lambda: pool)
    providers.CONSTANTS_CACHE.cache.clear()
    try:
        unpinned = _draws()
    finally:
        providers.CONSTANTS_CACHE.cache.clear()
    assert _hits(unpinned) > 0
    assert unpinned != pinned


def test_a_check_pins_the_draws_only_while_it_searches(monkeypatch):
    # stlverify check called from a user's own test session must leave their Hypothesis as
    # it found it: pinned_draws restores whatever pool function was there before
    from stlverify.testing.strategies import pinned_draws

    pool = providers.Constants(floats={_NEW_FLOAT})
    found = lambda: pool  # noqa: E731
    monkeypatch.setattr(providers, "_get_local_constants", found)
    with pinned_draws():
        assert len(providers._get_local_constants()) == 0
    assert providers._get_local_constants is found


def test_check_draws_its_plan_with_the_pool_pinned(tmp_path, monkeypatch):
    # conftest pins the draws for the whole test session, so this plants a filled pool to
    # see that stlverify check pins them itself (it runs outside pytest), and, as the
    # control, that the same pool does reach its plan when check's own pin is bypassed
    import contextlib

    import stlverify.testing.strategies
    from stlverify.testing.runner import plan_examples

    from .specs import box

    path = tmp_path / "box.toml"
    path.write_text(box(4.0))
    pool = providers.Constants(floats={0.0137, -0.0071, 0.0193, -0.0119, 0.0049})

    def plan() -> list[str]:
        providers.CONSTANTS_CACHE.cache.clear()
        return [s.dumps() for s in plan_examples(str(path), max_examples=10)]

    pinned = plan()
    monkeypatch.setattr(providers, "_get_local_constants", lambda: pool)
    assert plan() == pinned
    monkeypatch.setattr(stlverify.testing.strategies, "pinned_draws", contextlib.nullcontext)
    assert plan() != pinned
