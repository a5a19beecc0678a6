"""What a derandomized test draws depends only on the test, the strategy and the seed
(conftest.py pins it with :func:`stlverify.strategies.pin_draws`)."""

import importlib.util
import sys

from hypothesis import given, settings, strategies as st
from hypothesis.internal.conjecture import providers

_NEW_FLOAT, _NEW_INT, _NEW_TEXT = 7.2915e-3, 816_357, "qzxwv"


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
    from stlverify.strategies import pinned_draws

    pool = providers.Constants(floats={_NEW_FLOAT})
    found = lambda: pool  # noqa: E731
    monkeypatch.setattr(providers, "_get_local_constants", found)
    with pinned_draws():
        assert len(providers._get_local_constants()) == 0
    assert providers._get_local_constants is found
