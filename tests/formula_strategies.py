"""Test helpers: the core tests' state space (the rtamt oracle is
:mod:`stlverify.testing.rtamt_bridge`).

The strategies themselves live in :mod:`stlverify.testing.strategies` (``any_formulas``,
``any_predicates``, ``traces``); these wrappers only bind the tests' state space.
"""

from __future__ import annotations

from stlverify.logic.formula import StateSpace
from stlverify.testing import strategies as S

SPACE = StateSpace.from_dims({"a": 1, "b": 1, "p": 2})


def predicates(space: StateSpace = SPACE):
    return S.any_predicates(space)


def formulas(space: StateSpace = SPACE, *, max_leaves: int = 6, until: bool = True):
    return S.any_formulas(space, max_leaves=max_leaves, until=until)


def traces(space: StateSpace = SPACE, *, min_len: int = 1, max_len: int = 40):
    return S.traces(space, min_len=min_len, max_len=max_len)
