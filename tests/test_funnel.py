import math

import numpy as np
import pytest
from hypothesis import given, strategies as st

from stlverify.core.errors import FunnelError, SpecError
from stlverify.control.funnel import Funnel, FunnelChoices, design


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
    (dict(rho0=-1.0, rho_opt=2.0), FunnelChoices(rho_max=2.0000005),
     "f: rho_max = 2.0000005 is infeasible: condition (7) needs max(0, rho(x0)) = 0 < rho_max <= rho_opt - chi < rho_opt = 2, "
     "or rho_max >= rho_opt + 2e-06 (above the optimum, docs/funnel-above-optimum.md); choose rho_max in one of those ranges"),
    (dict(rho0=1.5, rho_opt=2.0), FunnelChoices(rho_max=1.2),
     "f: rho_max = 1.2 is infeasible: condition (7) needs max(0, rho(x0)) = 1.5 < rho_max <= rho_opt - chi < rho_opt = 2, "
     "or rho_max >= rho_opt + 2e-06 (above the optimum, docs/funnel-above-optimum.md); choose rho_max in one of those ranges"),
    (dict(rho0=-1.0, rho_opt=2.0), FunnelChoices(rho_max=2.5, r=0.5, gamma_inf=0.4),
     "f: gamma_inf = 0.4 must lie in (rho_max - rho_opt, min(gamma0, rho_max - r)] = (0.5, 2] (condition (10); above the "
     "optimum the lower edge must end below it)"),
    (dict(rho0=-1.0, rho_opt=2.0), FunnelChoices(rho_max=4.0, r=2.5),
     "f: rho_max = 4 is 2 above rho_opt, so gamma_inf must exceed 2 (the lower edge must end below the optimum), but "
     "condition (10) caps it at min(gamma0, rho_max - r) = 1.5; choose a smaller rho_max or r, or a larger gamma0"),
    (dict(rho0=2.0, rho_opt=2.0), FunnelChoices(),
     "f: rho_opt = 2 <= max(0, rho(x0)) = 2, so condition (7) leaves no room below the optimum: the state already attains "
     "it; choose rho_max above rho_opt (docs/funnel-above-optimum.md)"),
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
     "f: rho_opt = -0.5 <= 0, so no state satisfies psi (Assumption 3)"),
])
def test_infeasible_parameters_name_the_condition(kwargs, choices, message):
    with pytest.raises(FunnelError) as e:
        design("F", 0, 50, start=0, choices=choices, where="f", **kwargs)
    assert str(e.value) == message


@pytest.mark.parametrize("rho0", [2.0, 1.999, -3.0])
def test_a_funnel_above_the_optimum_keeps_its_lower_edge_below_it(rho0):
    """docs/funnel-above-optimum.md: the upper edge out of reach (xi <= -h / gamma0 < 0 for
    every rho <= rho_opt), the lower edge ending kappa below the optimum, r reached at t*;
    a state at the maximiser (rho0 = rho_opt, no funnel below it) is designable."""
    rho_opt = 2.0
    d = design("F", 0, 50, start=0, rho0=rho0, rho_opt=rho_opt, choices=FunnelChoices(rho_max=2.5), where="f")
    f = d.funnel
    h = f.rho_max - rho_opt
    assert d.chi == pytest.approx(-h)
    assert f.gamma_inf > h  # the lower edge ends below the optimum
    ts = np.linspace(0, 200, 2001)
    assert np.all(f.xi(rho_opt, ts) <= -h / f.gamma0) and -h / f.gamma0 < 0  # the upper side, for every state
    assert np.all(f.rho_max - f.gamma(ts) < rho_opt)
    assert -1 < float(f.xi(rho0, 0)) < 0
    assert f.rho_max - f.gamma(f.t_star) >= f.r * (1 - 1e-12)  # satisfaction: the lower edge at r by t*
    assert f.r == pytest.approx(0.5 * rho_opt)  # auto r: half of min(rho_max, rho_opt)


def test_the_auto_side_above_chooses_rho_max_over_the_optimum():
    import stlverify.control.funnel as funnel

    d = design("F", 0, 50, start=0, rho0=2.0, rho_opt=2.0, choices=FunnelChoices(side="above"), where="f")
    assert d.funnel.rho_max == pytest.approx(2.0 * (1 + funnel.ABOVE_FRACTION))
    assert any("above the optimum" in n for n in d.notes)
    below = design("F", 0, 50, start=0, rho0=1.0, rho_opt=2.0, choices=FunnelChoices(), where="f").funnel
    assert below.rho_max == pytest.approx(1.0 + funnel.RHO_MAX_FRACTION * 1.0)
    assert below.gamma_inf == pytest.approx(0.5 * min(below.gamma0, below.rho_max - below.r))


def test_the_spec_key_rho_max_side_reaches_each_phase():
    from stlverify.control.spec import loads_spec

    base = ('[[system.plant]]\nmodel = "single_integrator"\ncomponents = {{ x = 2 }}\n[task]\nformula = "F[0,5] (norm(x - [0, 0]) < 1) & '
            'G[6,9] (norm(x - [3, 0]) < 1)"\n[controller]\ndelta_u = 1.0\n{extra}[initial]\nx = [2.0, 2.0]\n')
    assert [p.side for p in loads_spec(base.format(extra=""), source="s").controller.phases] == ["below", "below"]
    above = loads_spec(base.format(extra='rho_max_side = "above"\n'), source="s")
    assert [p.side for p in above.controller.phases] == ["above", "above"]
    mixed = loads_spec(base.format(extra='rho_max_side = "above"\n[[controller.phase]]\nrho_max_side = "below"\n'
                                         '[[controller.phase]]\n'), source="s")
    assert [p.side for p in mixed.controller.phases] == ["below", "above"]
    with pytest.raises(SpecError, match="rho_max_side.*'aside' is not one of 'below', 'above'"):
        loads_spec(base.format(extra='rho_max_side = "aside"\n'), source="s")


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
