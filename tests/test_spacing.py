"""``core.spacing`` gives numpy's linspace and geomspace to the bit."""

import numpy as np
from hypothesis import given, settings, strategies as st

from stlverify.core.spacing import geomspace, linspace

ends = st.one_of(st.floats(-1e6, 1e6, allow_nan=False), st.floats(-1e-300, 1e-300), st.sampled_from([0.0, 5e-324, 1.0]))
positive = st.one_of(st.floats(1e-300, 1e300), st.sampled_from([5e-324, 1.0, 2.0]))


@settings(max_examples=500, deadline=None)
@given(start=ends, stop=ends, num=st.sampled_from([2, 5, 17, 33, 65, 1000]))
def test_linspace_is_numpys(start, stop, num):
    got, want = linspace(start, stop, num), np.linspace(start, stop, num)
    assert got.dtype == want.dtype and np.array_equal(got, want), (got, want)
    assert got.flags.writeable


@settings(max_examples=500, deadline=None)
@given(start=positive, stop=positive, num=st.sampled_from([2, 17, 33]))
def test_geomspace_is_numpys(start, stop, num):
    got, want = geomspace(start, stop, num), np.geomspace(start, stop, num)
    assert np.array_equal(got, want), (got, want)


def test_a_zero_step_takes_numpys_branch():
    tiny = 5e-324  # (stop - start) / 16 underflows to 0
    assert np.array_equal(linspace(0.0, tiny, 17), np.linspace(0.0, tiny, 17))
    assert np.array_equal(linspace(3.0, 3.0, 5), np.linspace(3.0, 3.0, 5))
