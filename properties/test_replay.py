"""Every stored counterexample is replayed on every test run.

A case marked ``expected_failure`` (a documented known-unsafe configuration) must still
fail; any other case is a regression test and must now pass: it fails here until the fault
that produced it is fixed.  A file that cannot be read fails its own test with the reason
and does not stop the others.
"""

from __future__ import annotations

import pytest

from stlverify.testing.pytest_plugin import replay
from stlverify.testing.store import case_files

from .conftest import STORE

FILES = case_files(STORE)


@pytest.mark.parametrize("path", FILES, ids=[f"{p.parent.name}/{p.name}" for p in FILES])
def test_stored_case_replays(path, request):
    request.node._stlverify_replay = True  # a replay is not a new counterexample
    r = replay(path)
    v = r.verdict
    if r.case.expected:
        assert r.reproduced, f"{path}: the known-unsafe case no longer fails ({v.check}: {v.message}); report it"
    else:
        assert not r.reproduced, f"{path}: regression, {v.check} still fails: {v.message}"
