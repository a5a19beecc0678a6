"""The threshold rule's update in one compiled call (:func:`stlverify.sim.loop._fused_update`)
makes the general path's holds and segments to the bit."""

import dataclasses
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings

from stlverify.control.spec import load_spec
from stlverify.logic.semantics import SoftMin
from stlverify.sim import _march, loop
from stlverify.sim.rules import Threshold
from stlverify.testing.strategies import law_cases

ROOT = Path(__file__).resolve().parents[1]


def _same_runs(fast, ref):
    assert (fast.status, fast.message, len(fast.segments)) == (ref.status, ref.message, len(ref.segments))
    for a, b in zip(fast.segments, ref.segments):
        assert (a.t0, a.t1, a.cause, a.tau, a.delta_t, a.resolution) == (b.t0, b.t1, b.cause, b.tau, b.delta_t,
                                                                         b.resolution)
        for name in ("x0", "u_hat", "delta_x"):
            assert getattr(a, name).tobytes() == getattr(b, name).tobytes(), name
        assert a.state(a.t1).tobytes() == b.state(b.t1).tobytes()
        for name in ("box_lo", "box_hi", "row_mag", "speed", "u_hat", "x"):
            assert getattr(a.certificate, name).tobytes() == getattr(b.certificate, name).tobytes(), name
        assert (a.certificate.t_hi, a.certificate.lipschitz, a.certificate.delta) == \
            (b.certificate.t_hi, b.certificate.lipschitz, b.certificate.delta)
        ts = np.linspace(a.t0, a.t1, 9)
        assert a.states(ts).tobytes() == b.states(ts).tobytes()
        assert a.claim.bound(ts, a.states(ts)).tobytes() == b.claim.bound(ts, b.states(ts)).tobytes()
        assert (a.x1 is None) == (b.x1 is None) and (a.x1 is None or a.x1.tobytes() == b.x1.tobytes())
    # the whole certificate as stored (the enclosure included, computed on demand), but for
    # the seconds it took, of a few holds
    for a, b in list(zip(fast.segments, ref.segments))[:: max(1, len(fast.segments) // 3)]:
        ja, jb = a.certificate.to_json(), b.certificate.to_json()
        ja.pop("seconds"), jb.pop("seconds")
        assert ja == jb


def _both(run, fused_calls):
    """``run()`` with the fused update, then without: the fused run must have used it."""
    original = loop._fused_update

    def spy(*args):
        got = original(*args)
        fused_calls.append(got is not None)
        return got

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(loop, "_fused_update", spy)
        fast = run()
        mp.setattr(loop, "FUSED_UPDATES", False)
        ref = run()
    return fast, ref


def test_the_fused_update_makes_the_general_paths_runs():
    """Random laws (single integrators, linear plants, the omnidirectional robot), both
    threshold rules: the same run to the bit.  Every update of an integrator's or a robot's
    run is fused (but one the certificate refuses, which ends the run), and none of a linear
    plant's, so the comparison cannot hold by running the general path twice."""
    kinds = []

    @settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
    @given(case=law_cases(max_dim=3))
    def compare(case):
        law = dataclasses.replace(case.law, rho=SoftMin(case.law.rho.psi, case.law.rho.eta, compiled=True))
        fusable = type(law.plant).__name__ in ("SingleIntegrator", "Omnidirectional")
        kinds.append(fusable)
        for rule in (Threshold(), Threshold(aniso=True)):
            calls = []
            fast, ref = _both(lambda: loop.run_phase(law, case.x, case.t, case.t + 1.0, controller=rule,
                                                     delta_u=case.delta_u, max_triggers=200), calls)
            _same_runs(fast, ref)
            if not fusable:
                assert calls == []
                continue
            held = len(fast.segments)
            assert calls[:held] == [True] * held, calls
            # past the last segment: nothing, the budget's check, or the refused update
            assert len(calls) == held or (len(calls) == held + 1 and (fast.refusal is not None or not calls[-1]))

    compare()
    assert any(kinds) and not all(kinds), "the draws must include fusable and linear plants"


def test_the_fused_update_of_a_team_of_robots_is_the_general_paths():
    """The paper's three robots (a stack of omnidirectional robots) under the threshold rule,
    for its first 150 updates."""
    spec = load_spec(ROOT / "examples" / "paper_three_robots.toml")
    fused = []
    fast, ref = _both(lambda: loop.simulate(spec, Threshold(), max_triggers=150), fused)
    assert all(fused) and len(fused) >= 150
    for a, b in zip(fast.phases, ref.phases):
        for name in ("t", "x", "u", "u_hat", "triggers", "delta", "tau", "claim_excess"):
            assert getattr(a, name).tobytes() == getattr(b, name).tobytes(), name
    assert (fast.status, fast.message) == (ref.status, ref.message)


def test_a_run_the_fused_update_cannot_take_keeps_the_general_path():
    """Noise, bisections, a numerical flow or another rule keep the general path (decided
    before the law is looked at)."""
    from stlverify.sim.noise import PiecewiseConstant, ZeroNoise
    from stlverify.sim.rules import FixedThreshold

    noise = PiecewiseConstant(np.array([0.5]), np.zeros((1, 9)), 0.0)
    for rule, w, flow in ((Threshold(splits=1), ZeroNoise(9), "closed"), (Threshold(), noise, "closed"),
                          (Threshold(), ZeroNoise(9), "ode"), (FixedThreshold(0.1), ZeroNoise(9), "closed")):
        assert loop._fusable(None, rule, w, flow) is None


def test_a_planted_fault_or_a_spy_on_the_general_path_turns_the_fused_update_off(monkeypatch):
    """The fused update stands for the general path's functions: replacing any of them (as
    the mutation suites plant faults: ``properties/kernel_mutants.py`` swaps ``_kernel._certify``
    and its stages, ``properties/mutants.py`` the rule's ``certify``; or as a test spies) must
    route the updates through it."""
    from stlverify.certificate import _kernel
    from stlverify.sim import _scankernel, rules

    assert loop._general_path_intact()
    for module, name in ((rules, "certify"), (_kernel, "certify_point"), (_kernel, "_certify"),
                         (_scankernel, "locate_held"), (loop, "_held_segment"), (_march, "_compiled_scan"),
                         (_march, "_locate"), (loop, "_hold_trajectory"),
                         (rules.Threshold, "certificate"), (rules.Threshold, "hold")):
        with monkeypatch.context() as mp:
            original = getattr(module, name)
            mp.setattr(module, name, lambda *a, _f=original, **k: _f(*a, **k))
            assert not loop._general_path_intact(), (module, name)
    assert loop._general_path_intact()


def test_the_compiled_resolution_is_the_rules_to_the_bit():
    """The compiled update's hold resolution against :func:`rules._resolution`'s Python
    floats, over magnitudes where a state's ulp is small and large against its threshold,
    with still components (speed 0) among them."""
    from types import SimpleNamespace

    from stlverify.sim import _updatekernel, rules

    rng = np.random.default_rng(3)
    for _ in range(2000):
        n = int(rng.integers(1, 7))
        x = rng.standard_normal(n) * 10.0 ** rng.uniform(-3, 16, n)
        thresholds = 10.0 ** rng.uniform(-12, 0, n + 1)
        speed = np.where(rng.random(n) < 0.2, 0.0, 10.0 ** rng.uniform(-6, 3, n))
        tau = float(np.min(thresholds[:n] / np.where(speed > 0, speed, np.inf), initial=thresholds[n]))
        cert = SimpleNamespace(delta_x=thresholds[:n], speed=speed, tau=tau, delta_t=float(thresholds[n]))
        want = rules._resolution(cert, x)
        got = _updatekernel._resolution(thresholds, speed, x, tau, rules.STATE_ULPS)
        assert got == want or (got != got and want != want), (got, want)
