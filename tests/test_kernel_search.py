"""The compiled threshold certificate, and its search, find numpy's certificate to the bit."""

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings, strategies as st
from numba import njit

from stlverify.certificate import _kernel, enclosure, threshold
from stlverify.core.errors import CertificationError
from stlverify.core.intervals import _gamma, row_sum_max_up
from stlverify.testing.strategies import law_cases


@settings(max_examples=200, deadline=None)
@given(k=st.one_of(st.integers(1, 128), st.integers(129, 2000)), m=st.integers(1, 4), seed=st.integers(0, 2**16))
def test_the_compiled_row_sum_is_numpys(k, m, seed):
    rng = np.random.default_rng(seed)
    x = rng.random((m, k)) * 10.0 ** rng.uniform(-8, 8, (m, k))
    for row in x:
        assert _kernel._numpy_sum(np.ascontiguousarray(row)) == row.sum()
    assert _kernel._numpy_sum(np.ascontiguousarray(x[0, ::-1])) == x[0, ::-1].sum()  # and past numpy's block
    if k > 128:
        return  # the search's load below takes rows of numpy's block only (SEARCH_MAX_COLUMNS)
    w = rng.random(k)
    got = _kernel._weighted_load(x, -x, w, _gamma(k - 1), float(np.finfo(float).smallest_subnormal))
    assert got == row_sum_max_up(x * w)


@njit
def _rounded(xs):
    out = np.empty((2, xs.size))
    for i in range(xs.size):
        out[0, i], out[1, i] = _kernel._dn(xs[i]), _kernel._up(xs[i])
    return out


def test_the_kernels_outward_rounding_is_nextafter_to_the_bit():
    """``_dn`` and ``_up`` (bit casts, inlined) against numpy's ``nextafter`` on every class
    of float: zeros of both signs, subnormals, the normal range's ends, infinities, NaN and
    random magnitudes over the whole exponent range."""
    tiny, big, least = 5e-324, float(np.finfo(float).max), float(np.finfo(float).tiny)
    rng = np.random.default_rng(7)
    special = [0.0, -0.0, tiny, -tiny, 2 * tiny, least, -least, np.nextafter(least, 0), big, -big, 1.0, -1.0,
               np.inf, -np.inf, np.nan]
    xs = np.concatenate([special, rng.standard_normal(20000) * 10.0 ** rng.integers(-330, 308, 20000)])
    got = _rounded(xs)
    for row, direction in ((0, -np.inf), (1, np.inf)):
        with np.errstate(over="ignore"):  # the largest float steps to infinity
            want = np.nextafter(xs, direction)
        assert np.array_equal(got[row].view(np.int64)[~np.isnan(want)], want.view(np.int64)[~np.isnan(want)])
        assert np.array_equal(np.isnan(got[row]), np.isnan(want))


def _python_search(monkeypatch, u_hat=None):
    """The reference: the point, the box's shape, the search and the bounds in Python, each
    box enclosed by the kernel (the fused certificate and the compiled search declined);
    ``u_hat``: the held input it starts from, instead of the law's numpy ``u``."""
    monkeypatch.setattr(_kernel, "certify_point", lambda *args: None)
    if u_hat is not None:
        monkeypatch.setattr(threshold, "_u_at_the_point", lambda law, x, t: u_hat.copy())
    monkeypatch.setattr(threshold, "_compiled_search",
                        lambda req, compiled, weights, c0, hint:
                        threshold._search_scale(lambda c: req.evaluate(c, weights), weights, c0, req.delta_u, hint,
                                                req.search.max_evals, req.search.rel_tol))


def _recording(function, results):
    """``function``, with each result appended to ``results``."""
    def spy(*args):
        results.append(function(*args))
        return results[-1]
    return spy


def _certify(case, aniso, hint, max_evals):
    try:
        return threshold.certify(case.law, case.x, case.t, delta_u=case.delta_u, aniso=aniso,
                                 noise_bound=case.noise_bound, scale_hint=hint,
                                 search=threshold.BoxSearch(max_evals=max_evals))
    except CertificationError as e:
        return str(e)


FIELDS = ("x", "t", "box_lo", "box_hi", "t_hi", "u_hat", "lipschitz", "delta", "delta_x", "delta_t", "speed", "tau",
          "row_mag")


def test_the_compiled_certificate_is_numpys():
    """The fused compiled certificate (:func:`stlverify.certificate._kernel.certify_point`:
    ``u_hat``, the point's |J|, the box's shape, the search, the speed and Zeno bounds)
    against the same steps in Python from the same ``u_hat``: the same numbers to the bit,
    the same refusals, and the same enclosure of the certified box, which the fused path
    computes only when asked; its ``u_hat`` is the law's ``u`` within the rounding of two
    evaluations."""
    outcomes: list[str] = []

    @settings(max_examples=80, deadline=None, suppress_health_check=[HealthCheck.too_slow])
    @given(case=law_cases(max_dim=3), aniso=st.booleans(), hint=st.sampled_from([None, 1e-9, 1e-4, 1e-2, 0.3, 10.0]),
           max_evals=st.sampled_from([1, 3, 24]))
    def compare(case, aniso, hint, max_evals):
        fused = []
        with pytest.MonkeyPatch.context() as m:
            m.setattr(_kernel, "certify_point", _recording(_kernel.certify_point, fused))
            fast = _certify(case, aniso, hint, max_evals)
            # the comparison is of the fused path, wherever the kernel encloses the law
            assert (enclosure.compiled_law(case.law) is not None) == bool(fused)
            u_hat = fused[0].u_hat if fused and fused[0] is not None else None
            if u_hat is not None:
                _assert_u_within_two_evaluations(case, u_hat)
            _python_search(m, u_hat)
            ref = _certify(case, aniso, hint, max_evals)
            assert len(fused) <= 1  # the reference ran without it
        assert type(fast) is type(ref)
        if isinstance(ref, str):
            assert fast == ref  # the same refusal, with the same reason
            outcomes.append("refused")
            return
        for name in FIELDS:
            a, b = getattr(fast, name), getattr(ref, name)
            assert np.array_equal(a, b), (name, a, b)
        assert fast.enclosure.to_json() == ref.enclosure.to_json()
        assert fast.to_json() | {"seconds": 0} == ref.to_json() | {"seconds": 0}
        outcomes.append("compiled" if fused and fused[0] is not None else "numpy")

    compare()
    # most draws are certificates the fused path made (387 of 400 draws certified through the
    # compiled search, 2026-12-18)
    assert outcomes.count("compiled") >= 0.6 * len(outcomes), outcomes


def _assert_u_within_two_evaluations(case, u_hat):
    """The fused path's ``u_hat`` against the law's numpy ``u`` at the point: within the
    rounding the trace's certificate check allows between two evaluations of the law
    (:data:`stlverify.sim.traces.CLAIM_ULPS_U`, ``CLAIM_ULPS_RHO``), i.e. the check's excess
    with a claimed bound of 0 is not positive."""
    from stlverify.sim.traces import _claim_excess

    law, x, t = case.law, case.x[None, :], np.array([case.t])
    u = law.u_many(x, t)
    rho = law.rho.value(x)
    gamma = law.funnel.gamma(t - law.start)
    xi = law.funnel.xi(rho, t - law.start)
    kv = np.einsum("kim,ki->km", law.abs_input_map_many(x), np.abs(law.rho.gradient(x)))
    excess = _claim_excess(u, u_hat[None, :], np.zeros_like(u), kv, xi, rho, law.funnel.rho_max, gamma)
    assert excess[0] <= 0, (u, u_hat, excess)


def test_the_compiled_search_certifies_what_numpys_search_does():
    """Where the fused path declines, the compiled search alone (:func:`_kernel.search`)
    still makes the reference search's decisions."""
    outcomes: list[str] = []

    @settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
    @given(case=law_cases(max_dim=3), aniso=st.booleans(), hint=st.sampled_from([None, 1e-9, 1e-2, 10.0]),
           max_evals=st.sampled_from([1, 3, 24]))
    def compare(case, aniso, hint, max_evals):
        searched = []
        with pytest.MonkeyPatch.context() as m:
            m.setattr(_kernel, "certify_point", lambda *args: None)
            m.setattr(_kernel, "search", _recording(_kernel.search, searched))
            fast = _certify(case, aniso, hint, max_evals)
            assert all(r is not None for r in searched)
            _python_search(m)
            ref = _certify(case, aniso, hint, max_evals)
        assert type(fast) is type(ref)
        if isinstance(ref, str):
            assert fast == ref
            outcomes.append("refused")
            return
        for name in FIELDS:
            assert np.array_equal(getattr(fast, name), getattr(ref, name)), name
        outcomes.append("compiled" if searched else "numpy")

    compare()
    assert outcomes.count("compiled") >= 0.6 * len(outcomes), outcomes


def test_a_jacobian_row_past_numpys_pairwise_block_is_left_to_numpy():
    from .test_rules import _plane_law

    law = _plane_law()[0]
    compiled = enclosure.compiled_law(law)
    assert _kernel.search(law, compiled, np.zeros(128), 0.0, np.ones(129), 1.0, 0.5, None, 24, 0.05, 0.0) is None


def test_a_compiled_certificate_pickles_with_its_enclosure():
    """The fused path computes the report's enclosure on first use through a closure, which
    does not pickle: pickling computes it first, and the copy is the same certificate."""
    import pickle

    from .test_rules import _plane_law

    law = _plane_law()[0]
    cert = threshold.certify(law, np.array([-1.0, -0.5]), 0.0, delta_u=0.5)
    assert not isinstance(cert._enclosure, enclosure.LawEnclosure)  # on demand: the fused path made it
    copy = pickle.loads(pickle.dumps(cert))
    assert copy.to_json() == cert.to_json()
