import pytest

from stlverify import loads_spec, assess
from stlverify.core.errors import FunnelError
from stlverify.logic.predicates import SquaredBall

THETA_S2 = '''
[[system.plant]]
model = "linear"
components = { x = 2 }
A = [[0.0, 1.0], [-1.0, 0.0]]
B = [[1.0, 0.0], [0.0, 1.0]]

[task]
formula = "F[2,6](norm(x - [1, 0]) < 1 & F[1,3] norm(x - [-1, 0]) < 1)"

[controller]
delta_u = 1.0
predicates = "smooth_equivalent"

[[controller.phase]]
t_star = 5.0

[[controller.phase]]
t_star = 7.5

[initial]
x = [0.0, 3.0]
'''


def test_theta_s2_windows_count_from_the_previous_t_star():
    a = assess(loads_spec(THETA_S2))
    assert a.spec.task.kind == "theta_s2"
    p1, p2 = a.phases
    assert p1.window == (2, 6) and p1.end == 5.0
    assert p2.window == (6.0, 8.0) and p2.start == 5.0 and p2.design.t_star == 7.5
    # the smooth equivalent is what the controller uses: balls became squared balls
    assert isinstance(p1.psi, SquaredBall) and isinstance(p2.psi, SquaredBall)
    assert p1.rho_opt == pytest.approx(1.0, abs=1e-6)
    assert p1.nonsmooth == ()


def test_theta_s2_t_star_outside_the_shifted_window_is_rejected():
    with pytest.raises(FunnelError, match=r"t_star = 9 lies outside \[a, b\] = \[6, 8\] \(condition \(6\)\)"):
        assess(loads_spec(THETA_S2.replace("t_star = 7.5", "t_star = 9.0")))


G_PHASE = '''
[[system.plant]]
model = "single_integrator"
components = { x = 1 }

[task]
formula = "G[0,5] abs(x) < 2 & F[6,9] x - 1 >= 0 & F[6,9] 3 - x >= 0"

[controller]
delta_u = 1.0

[initial]
x = 0.5
'''


def test_g_phase_with_t_star_zero_and_auto_parameters():
    spec = loads_spec(G_PHASE.replace("F[6,9] x - 1 >= 0 & F[6,9] 3 - x >= 0", "F[6,9](x - 1 >= 0 & 3 - x >= 0)"))
    a = assess(spec)
    p1, p2 = a.phases
    f = p1.design.funnel
    assert p1.phase.op == "G" and f.t_star == 0
    assert f.gamma0 <= f.rho_max - f.r  # condition (9) for t* = 0
    assert p1.rho0 == pytest.approx(1.5) and f.rho_max - f.gamma0 < p1.rho0 < f.rho_max
    assert p1.end == 5 and p2.start == 5 and p2.design.t_star == pytest.approx(6 + 0.8 * 3)
    assert any("auto" in n for n in p1.design.notes)


def test_overlapping_f_phases_in_the_g_example_are_rejected():
    from stlverify.core.errors import FragmentError

    with pytest.raises(FragmentError, match="overlap in time"):
        loads_spec(G_PHASE)
