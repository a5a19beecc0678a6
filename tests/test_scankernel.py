"""The scan's compiled questions (:mod:`stlverify.sim._scankernel`) give numpy's answers to the bit."""

import dataclasses

import numpy as np
from hypothesis import HealthCheck, assume, given, settings, strategies as st

from stlverify.certificate.threshold import certify
from stlverify.control.funnel import Funnel
from stlverify.control.law import PhaseLaw
from stlverify.control.plants import SingleIntegrator
from stlverify.core.errors import CertificationError
from stlverify.logic.formula import AffineExpr, StateSpace, Term
from stlverify.logic.predicates import Ball
from stlverify.logic.semantics import SoftMin
from stlverify.sim import _march, loop
from stlverify.sim.rules import _ThresholdCondition
from stlverify.testing.strategies import law_cases


def _compiled(law):
    return dataclasses.replace(law, rho=SoftMin(law.rho.psi, law.rho.eta, compiled=True))


def _first(mask):
    bad = np.flatnonzero(mask)
    return int(bad[0]) if bad.size else None


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(case=law_cases(max_dim=3), seed=st.integers(0, 2**16), spread=st.sampled_from([1e-3, 0.1, 1.0, 10.0]))
def test_first_outside_is_numpys(case, seed, spread):
    law = _compiled(case.law)
    assert law.rho.compiled_arrays() is not None
    rng = np.random.default_rng(seed)
    ts = case.t + np.sort(rng.uniform(0.0, 2.0, 65))
    xs = case.x + spread * rng.standard_normal((65, case.x.size))
    xs[rng.integers(0, 65)] = np.nan if seed % 3 == 0 else xs[0]
    with np.errstate(invalid="ignore"):
        want = _first(_march._funnel_margin(law, ts, xs) <= 0)
    assert _march._first_outside(law, ts, xs) == want


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(case=law_cases(max_dim=3), seed=st.integers(0, 2**16))
def test_first_unsafe_box_is_numpys(case, seed):
    try:
        cert = certify(case.law, case.x, case.t, delta_u=case.delta_u, noise_bound=case.noise_bound)
    except CertificationError:
        assume(False)
    cond = _ThresholdCondition(case.x.copy(), cert.delta_x, cert.speed)
    rng = np.random.default_rng(seed)
    span = float(cert.delta_t) * rng.uniform(0.5, 4.0)
    ts = np.sort(case.t + rng.uniform(0.0, span, 65))
    ts[0] = case.t
    ts[1] = ts[2] if seed % 2 else ts[1]  # a zero step
    xs = case.x + cert.delta_x * rng.uniform(-1.2, 1.2, (65, case.x.size)) * rng.uniform(0, 1, (65, 1))
    want = _first(~cond.safe(ts[:-1], xs[:-1], np.diff(ts)))
    assert cond.first_unsafe(ts, xs) == want


def test_first_unsafe_box_at_the_bound():
    """A reach equal to delta_x is safe, one ulp of it more is not; a zero step from inside is safe."""
    cond = _ThresholdCondition(np.array([0.0, 1.0]), np.array([1.0, 2.0]), np.array([2.0, 0.0]))
    ts = np.array([0.0, 0.25, 0.25, 0.5])
    xs = np.array([[0.5, 2.5], [0.5, 2.5], [0.5, 2.5], [0.0, 0.0]])  # 0.5 + 2 * 0.25 = 1.0: at the bound
    assert cond.first_unsafe(ts, xs) is None and cond.safe(ts[:-1], xs[:-1], np.diff(ts)).all()
    xs[2, 0] = 0.5 + 2.0**-52  # reach 1 + 2^-52, the next double above delta_x
    assert cond.first_unsafe(ts, xs) == 2
    xs[1, 1] = np.nextafter(3.0, 4.0)  # component 2: speed 0, |x - x0| one ulp past 2
    assert cond.first_unsafe(ts, xs) == 1


def test_first_outside_on_a_chunk_with_exits_and_nan():
    x = StateSpace.from_dims({"x": 1}).components[0]
    rho = SoftMin(Ball(AffineExpr((Term(1.0, x),), (0.0,), 1), 2.0), 1.0, compiled=True)
    law = PhaseLaw(rho, Funnel(2.5, 0.5, 1.0, 1.0, 0.0, 1.0), SingleIntegrator(1), 1.0, 0.0)  # gamma = 1
    xs = np.array([[0.0], [1.0], [np.nan], [3.0]])  # rho 2, 1, nan, -1
    ts = np.zeros(4)
    # funnel rho_max 2.5, gamma 1: xi = -0.5, -1.5 (outside), nan, -3.5
    assert _march._first_outside(law, ts, xs) == 1 == _first(_march._funnel_margin(law, ts, xs) <= 0)
    assert _march._first_outside(law, ts[[0, 2]], xs[[0, 2]]) == 1  # NaN is outside
    assert _march._first_outside(law, ts[:1], xs[:1]) is None


def test_a_compiled_chunk_is_the_grid_the_states_and_the_look_ahead_of_the_numpy_scan():
    """``held_chunk`` (through :func:`_march._compiled_chunk`) gives :func:`_march._grid`'s
    points, the hold's states there and the first step the numpy look-ahead
    (``_ThresholdCondition.safe``) cannot prove, all to the bit, on the plants' compiled
    flows (the grid cut at ``stop``, with its repeated points removed).  Most draws must
    reach the comparison, and both answers (a step found, none) must occur."""
    reached, found = [], []

    @settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
    @given(case=law_cases(max_dim=3), seed=st.integers(0, 2**16), stop_at=st.sampled_from([0.1, 0.5, 1.0, 3.0]))
    def compare(case, seed, stop_at):
        law = _compiled(case.law)
        try:
            cert = certify(law, case.x, case.t, delta_u=case.delta_u, noise_bound=case.noise_bound)
        except CertificationError:
            reached.append(False)
            return
        cond = _ThresholdCondition(case.x.copy(), cert.delta_x, cert.speed)
        rng = np.random.default_rng(seed)
        w = rng.uniform(-1, 1, case.x.size) * case.noise_bound
        flow = law.plant.held(case.x, cert.u_hat, w, compiled=True)
        if flow is None or getattr(flow, "data", None) is None:  # the series flow: no compiled chunk
            reached.append(False)
            return
        traj = _march._Held([flow], np.array([case.t]), case.t, case.x, case.t + 10.0)
        chunk = _march._compiled_chunk(traj, cond)
        assert chunk is not None
        h = float(cert.delta_t) * rng.uniform(0.01, 0.2)
        t0 = case.t + float(cert.delta_t) * rng.uniform(0.0, 0.5)
        stop = t0 + stop_at * _march._CHUNK * h
        ts, xs, j = chunk(t0, h, stop)
        want_ts = _march._grid(t0, h, stop)
        want_xs = traj(want_ts)
        assert ts.tobytes() == want_ts.tobytes()
        assert xs.tobytes() == want_xs.tobytes()
        want = _first(~cond.safe(want_ts[:-1], want_xs[:-1], np.diff(want_ts)))
        assert (None if j < 0 else j) == want
        reached.append(True)
        found.append(want is not None)

    compare()
    assert sum(reached) >= 0.5 * len(reached), reached
    assert any(found) and not all(found), found


def test_the_compiled_scan_ends_every_hold_where_the_numpy_scan_does():
    """:func:`_march._compiled_scan` (the whole scan of a threshold hold in one call) against
    the numpy scan on the same run: every hold ends at the same time for the same cause, so
    the runs are the same to the bit.  A band of 0.3 or 2 (wider than the funnel's half
    width of 0.5) hands chunks, or every chunk, back to the numpy scan mid-hold, which must
    give the same run too.  The draws must mostly reach the compiled scan, and some of them
    hand chunks back, or the comparison would hold by running neither.  Where the compiled
    scan also gives the state at the hold's end (``Segment.x1``, which the loop continues
    from), it is the trajectory's state there to the bit."""
    import pytest

    from stlverify.sim import _scankernel
    from stlverify.sim.rules import Threshold

    scanned, handed, ends = [], [], []

    @settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
    @given(case=law_cases(max_dim=3), band=st.sampled_from([None, 1e-12, 0.3, 2.0]))
    def compare(case, band):
        law = _compiled(case.law)
        t_end = case.t + 1.0
        n, m = law.plant.n, law.plant.m
        # a linear plant whose A has no well-conditioned eigenvectors is held by the series
        # flow, which the compiled scan does not take
        assume(getattr(law.plant.held(case.x, np.zeros(m), np.zeros(n), compiled=True), "data", None) is not None)

        def run():
            return loop.run_phase(law, case.x, case.t, t_end, controller=Threshold(), delta_u=case.delta_u,
                                  max_triggers=300)

        statuses = []
        original = _scankernel.locate_held

        def spy(*args):
            got = original(*args)
            statuses.append(got[0])
            return got

        with pytest.MonkeyPatch.context() as mp:
            mp.setattr(_scankernel, "locate_held", spy)
            if band is not None:
                mp.setattr(_march, "WATCH_BAND", band)
            fast = run()
            mp.setattr(_march, "_compiled_scan", lambda *args: None)
            ref = run()
        assert statuses or not fast.segments, "a hold was not scanned compiled"  # (a run refused at once has none)
        scanned.append(bool(statuses))
        handed.append(_scankernel.HANDED_OVER in statuses)
        if band == 2.0:  # every margin is below 0.5: each hold is handed back at its first chunk (a
            # hold of no length, at the phase's end, has no chunk and ends at once)
            assert _scankernel.STATE_END not in statuses
            assert _scankernel.HANDED_OVER in statuses or not statuses
        assert fast.status is ref.status and len(fast.segments) == len(ref.segments)
        for a, b in zip(fast.segments, ref.segments):
            assert (a.t0, a.t1, a.cause) == (b.t0, b.t1, b.cause)
            assert a.state(a.t1).tobytes() == b.state(b.t1).tobytes()
            # the end state the compiled scan hands the loop is the trajectory's own there
            assert a.x1 is None or a.x1.tobytes() == a.state(a.t1).tobytes()
        ends.append(sum(s.x1 is not None for s in fast.segments))

    compare()
    assert sum(scanned) >= 0.6 * len(scanned), scanned
    assert any(handed), "no draw handed a chunk back to the numpy scan"
    assert sum(ends) > 0, "no compiled scan handed the loop its end state"


def test_the_loop_reads_the_compiled_scans_statuses_as_the_kernel_numbers_them():
    from stlverify.sim import _scankernel

    assert (_march._STATE_END, _march._TIME_END) == (_scankernel.STATE_END, _scankernel.TIME_END)
    assert _scankernel.HANDED_OVER not in (_march._STATE_END, _march._TIME_END)
