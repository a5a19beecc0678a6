import math

import numpy as np
import pytest
from hypothesis import given, strategies as st

from stlverify.errors import FunnelError
from stlverify.funnel import Funnel, FunnelChoices, design


def test_auto_design_satisfies_every_condition_and_reaches_r_at_t_star():
    d = design("F", 0, 50, start=0, rho0=-41.1, rho_opt=2.06, choices=FunnelChoices(rho_max=1.8, r=0.5, t_star=40))
    f = d.funnel
    assert f.gamma0 == pytest.approx(2 * (1.8 + 41.1))
    assert f.rho_max - f.gamma(40) == pytest.approx(f.r, abs=1e-12)  # eq. (11): lower edge at r at t*
    assert f.xi(-41.1, 0) == pytest.approx(-0.5)
    assert 0 < f.gamma_inf <= min(f.gamma0, f.rho_max - f.r)
    assert d.chi == pytest.approx(2.06 - 1.8)


def test_g_phase_uses_t_star_equal_a_relative_to_the_phase_start():
    d = design("G", 10, 20, start=4, rho0=0.2, rho_opt=3.0, choices=FunnelChoices(rho_max=2.5, r=1.0))
    assert d.funnel.t_star == 6 and d.t_star == 10


def test_no_decay_needed_when_the_funnel_starts_above_r():
    d = design("F", 0, 5, start=0, rho0=2.0, rho_opt=3.0, choices=FunnelChoices(rho_max=2.5, r=0.5, gamma0=1.0))
    assert d.funnel.decay == 0.0


@pytest.mark.parametrize("kwargs, choices, message", [
    (dict(rho0=-1.0, rho_opt=2.0), FunnelChoices(rho_max=2.5),
     "f: rho_max = 2.5 is infeasible: condition (7) needs max(0, rho(x0)) = 0 < rho_max <= rho_opt - chi < rho_opt = 2; "
     "choose rho_max in that range"),
    (dict(rho0=1.5, rho_opt=2.0), FunnelChoices(rho_max=1.2),
     "f: rho_max = 1.2 is infeasible: condition (7) needs max(0, rho(x0)) = 1.5 < rho_max <= rho_opt - chi < rho_opt = 2; "
     "choose rho_max in that range"),
    (dict(rho0=-1.0, rho_opt=2.0), FunnelChoices(rho_max=1.5, r=1.5),
     "f: r = 1.5 must lie in (0, rho_max) = (0, 1.5) (condition (8))"),
    (dict(rho0=-1.0, rho_opt=2.0), FunnelChoices(rho_max=1.5, r=0.5, gamma0=2.0),
     "f: gamma0 = 2 must exceed rho_max - rho(x0) = 2.5 (condition (9)), or the initial state starts outside the funnel"),
    (dict(rho0=-1.0, rho_opt=2.0), FunnelChoices(rho_max=1.5, r=0.5, gamma_inf=1.0),
     "f: gamma_inf = 1 equals rho_max - r, so condition (11) gives l = inf (the funnel can never reach r in finite time); "
     "choose gamma_inf < rho_max - r"),
    (dict(rho0=-1.0, rho_opt=2.0), FunnelChoices(rho_max=1.5, r=0.5, gamma_inf=1.2),
     "f: gamma_inf = 1.2 must lie in (0, min(gamma0, rho_max - r)] = (0, 1] (condition (10))"),
    (dict(rho0=-1.0, rho_opt=2.0), FunnelChoices(rho_max=1.5, r=0.5, decay=0.01),
     "f: decay l = 0.01 is below 0.0549306, the value condition (11) requires for the funnel to reach r by t_star"),
    (dict(rho0=-1.0, rho_opt=2.0), FunnelChoices(t_star=60),
     "f: t_star = 60 lies outside [a, b] = [0, 50] (condition (6))"),
    (dict(rho0=-1.0, rho_opt=-0.5), FunnelChoices(),
     "f: rho_opt = -0.5 <= max(0, rho(x0)) = 0, so condition (7) leaves no room for rho_max; Assumption 3 needs rho_opt > 0"),
])
def test_infeasible_parameters_name_the_condition(kwargs, choices, message):
    with pytest.raises(FunnelError) as e:
        design("F", 0, 50, start=0, choices=choices, where="f", **kwargs)
    assert str(e.value) == message


def test_t_star_zero_needs_rho0_above_r():
    with pytest.raises(FunnelError, match=r"rho\(x0\) = 0.3 must exceed r = 0.5"):
        design("G", 0, 5, start=0, rho0=0.3, rho_opt=2.0, choices=FunnelChoices(rho_max=1.0, r=0.5), where="f")


@given(st.floats(-0.999999, -1e-6))
def test_eps_and_its_derivative_have_the_closed_forms(xi):
    assert Funnel.eps(xi) == pytest.approx(math.log((1 + xi) / -xi), rel=1e-12, abs=1e-12)
    d = float(Funnel.deps(xi))
    assert d >= 4 - 1e-9
    h = 1e-4 * min(1 + xi, -xi)  # large enough that xi + h is exact to ~1e-12 relative
    assert d == pytest.approx((Funnel.eps(xi + h) - Funnel.eps(xi - h)) / (2 * h), rel=1e-5)


def test_eps_is_accurate_near_both_edges():
    import mpmath

    xi = -1 + 1e-15  # the float nearest; 1 + xi is exact in binary (Sterbenz)
    exact = mpmath.log((1 + mpmath.mpf(xi)) / -mpmath.mpf(xi))
    assert float(Funnel.eps(xi)) == pytest.approx(float(exact), rel=1e-14)
    assert float(Funnel.eps(-1e-300)) == pytest.approx(-math.log(1e-300), rel=1e-12)
    assert np.isfinite(Funnel.eps(-1e-300))
