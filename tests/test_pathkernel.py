"""The compiled look-ahead of a first-order certificate gives numpy's answer to the bit."""

import dataclasses

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings, strategies as st

from stlverify.core.errors import CertificationError
from stlverify.certificate.path import certify_path
from stlverify.testing.strategies import law_cases


def _queries(cert, rng, size):
    """Times across (and past) the certificate, states in and around its boxes, look-aheads
    from zero to past the horizon, and the Zeno bound's own grid."""
    span = cert.horizon - cert.t
    ts = cert.t + rng.uniform(-0.05, 1.05, size) * span
    ts[: size // 8] = cert.t
    ts[size // 8: size // 4] = cert._stack["s0"][rng.integers(0, len(cert.pieces), size // 4 - size // 8)]
    k = cert._piece_of(ts)
    lo, hi = cert._stack["lo"][k, :-1], cert._stack["hi"][k, :-1]
    xs = lo + rng.uniform(-0.1, 1.1, lo.shape) * (hi - lo)
    xs[: size // 8] = cert.x
    hs = span * 10.0 ** rng.uniform(-12, 0.1, size)
    hs[::7] = 0.0
    zeno = np.geomspace(1e-12 * span, span, 33)
    return (np.concatenate([ts, np.full(33, cert.t)]), np.vstack([xs, np.repeat(cert.x[None], 33, axis=0)]),
            np.concatenate([hs, zeno]))


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(case=law_cases(max_dim=3), pieces=st.sampled_from([1, 4, 64]), seed=st.integers(0, 2**16))
def test_the_compiled_look_ahead_equals_numpy(case, pieces, seed):
    try:
        cert = certify_path(case.law, case.x, case.t, delta_u=case.delta_u, t_end=case.t + 2.0,
                            noise_bound=case.noise_bound, max_pieces=pieces)
    except CertificationError:
        assume(False)  # nothing to compare; Hypothesis fails the test if most draws end here
    ts, xs, hs = _queries(cert, np.random.default_rng(seed), 400)
    fast, ref = cert.safe(ts, xs, hs), cert.safe_reference(ts, xs, hs)
    k = cert._piece_of(ts)
    dz = np.column_stack([xs, ts]) - cert._stack["a"][k]
    assert np.array_equal(cert._terms(k, dz, dz + hs[:, None]), cert._terms_reference(k, dz, dz + hs[:, None]))
    assert fast.dtype == bool and fast.shape == ref.shape
    assert np.array_equal(fast, ref), np.flatnonzero(fast != ref)[:5]
    # one query at a time, and a scalar look-ahead, as the scan and the periodic rule ask
    assert cert.safe(ts[:1], xs[:1], float(hs[0]))[0] == ref[0]


def test_the_compiled_look_ahead_says_nothing_is_safe_past_the_horizon():
    from .test_rules import _plane_law

    law, x = _plane_law()
    cert = certify_path(law, x, 0.0, delta_u=0.5, t_end=1.0)
    h = cert.horizon - cert.t
    assert not cert.safe(np.array([cert.t]), x[None], np.array([np.nextafter(h, np.inf)]))[0]
    assert cert.safe(np.array([cert.t]), x[None], np.array([0.0]))[0]


def _one_piece(jac, delta_u):
    """A first-order certificate of one piece anchored at 0 on the box [-1, 1]^2 x [0, 1]
    with d = 0 and W = 0: its bound is |J z|."""
    from stlverify.certificate.pieces import PathCertificate, Piece

    z, jac = np.zeros(3), np.array([jac])
    piece = Piece(0.0, 1.0, z, np.zeros(1), np.zeros(1), jac, np.zeros((1, 3)), np.array([-1.0, -1.0, 0.0]),
                  np.array([1.0, 1.0, 1.0]), np.zeros(2), np.zeros(2))
    return PathCertificate("", 1, np.zeros(2), 0.0, np.zeros(1), delta_u, 0.0, (piece,), 0.0, {}, np.zeros(2),
                           np.eye(1), 0.0, "first-order-single")


def test_a_bound_within_an_ulp_of_the_threshold_is_decided_alike():
    """A query the review found: with einsum in the reference its sum of three products was
    rounded in another order than the compiled loop's, and the two answers differed."""
    jac = [-0.5526473205362324, -0.7847803553442784, 0.7487457707345911]
    x, t = np.array([[0.4991761150650714, 0.15236911158798772]]), np.array([0.11725510083491197])
    bound = float(_one_piece(jac, 1.0).bound(t, x).max())
    for delta_u in (bound / (1 - 1e-12), np.nextafter(bound, 0) / (1 - 1e-12), 0.30765036715502003):
        cert = _one_piece(jac, delta_u)
        for scale in np.linspace(0.999, 1.001, 41):  # the threshold swept across the bound
            c = dataclasses.replace(cert, delta_u=delta_u * scale)
            assert c.safe(t, x, 0.0)[0] == c.safe_reference(t, x, 0.0)[0]


def test_one_state_is_asked_at_every_time_and_a_negative_look_ahead_is_refused():
    cert = _one_piece([0.1, 0.2, 0.3], 1.0)
    ts, x = np.array([0.1, 0.5, 0.9]), np.array([[0.2, 0.1]])
    assert cert.safe(ts, x, 0.05).shape == (3,)
    assert np.array_equal(cert.safe(ts, x, 0.05), cert.safe_reference(ts, x, 0.05))
    with pytest.raises(ValueError, match="look-ahead"):
        cert.safe(ts, x, -0.01)


def test_the_compiled_bound_of_a_row_past_numpys_block_is_numpys():
    """Rows of ``J`` longer than numpy's pairwise block (128: a team of 43 robots or more)
    are summed in numpy's split halves too, so the compiled bound equals the reference."""
    rng = np.random.default_rng(11)
    cert = _one_piece(list(rng.normal(size=3)), 1.0)
    st = cert._stack
    for width in (129, 300, 1001):
        jac, w = rng.normal(size=(2, 3, width)), rng.random((2, 3, width)) * 1e-3
        d = rng.normal(size=(2, 3)) * 1e-2
        c = dataclasses.replace(cert, pieces=cert.pieces)
        object.__setattr__(c, "_stack", {**st, "j": jac, "w": w, "dlo": d - 1e-9, "dhi": d + 1e-9})
        k = rng.integers(0, 2, 50)
        lo = rng.normal(size=(50, width))
        hi = lo + rng.random((50, width))
        assert np.array_equal(c._terms(k, lo, hi), c._terms_reference(k, lo, hi))
