"""Chain teams at scale: the generator, the assessment's cost that follows the team's
structure, and messages that stay short for a formula of hundreds of predicates."""

import numpy as np
import pytest

from stlverify import load_spec
from stlverify.cli import main
from stlverify.control.assessment import assess
from stlverify.logic.semantics import SoftMin, leaves
from stlverify.testing.teams import chain_team


def _spec(tmp_path, n, eta=1.0):
    path = tmp_path / f"team{n}.toml"
    path.write_text(chain_team(n, eta))
    return path


@pytest.mark.parametrize("n", [2, 5])
def test_a_chain_team_has_a_disc_and_a_heading_per_robot_and_a_link_per_neighbour(tmp_path, n):
    spec = load_spec(_spec(tmp_path, n))
    assert spec.space.dim == 3 * n
    kinds = [type(p).__name__ for p in leaves(spec.task.phases[0].psi)]
    assert kinds.count("Ball") == 2 * n - 1  # n goal discs and n - 1 links
    assert kinds.count("Band") == n and len(kinds) == 3 * n - 1  # a heading band per robot
    with pytest.raises(ValueError, match="at least 2"):
        chain_team(1)


def test_the_assessment_of_96_robots_finds_rho_opt_and_assumption_4_2(tmp_path):
    a = assess(load_spec(_spec(tmp_path, 96, eta=3.0)))
    p = a.phases[0]
    assert p.rho_opt > 0 and p.design.funnel is not None
    # the maximiser is stationary, symmetric about the chain's middle (the team is), has every
    # heading at 45 degrees, and beats the goals' centres (where the links have least room)
    rho = SoftMin(p.psi, 3.0)
    x = p.argmax.reshape(96, 3)
    assert np.abs(rho.gradient(p.argmax)).max() < 1e-6
    np.testing.assert_allclose(x[:, 0] + x[::-1, 0], 2 * 22.0 + 12.0 * 95, atol=1e-4)
    np.testing.assert_allclose(x[:, 2], np.pi / 4, atol=1e-4)
    centres = np.column_stack([22.0 + 12.0 * np.arange(96), np.full(96, 45.0), np.full(96, np.pi / 4)]).ravel()
    assert p.rho_opt == pytest.approx(float(rho.value(p.argmax))) and p.rho_opt > float(rho.value(centres))


def test_a_refusal_for_a_long_formula_names_the_phase_briefly(tmp_path, capsys):
    # 48 robots at eta = 1: the soft-min's loss ln(191) exceeds the robots' room, so rho_opt <= 0
    # (191 predicates once the heading bands are split; the formula as written has 143)
    assert main(["spec", str(_spec(tmp_path, 48))]) == 2
    err = capsys.readouterr().err
    assert "phase 1 (F[0,50] (norm(p1 - [22, 45]) < 10 &" in err and "(143 predicates)" in err
    assert "rho_opt" in err and len(err) < 600


def test_twelve_robots_under_the_certified_rule_keep_a_margin_near_the_laws(tmp_path):
    # without the relative edge guard the first hold lasted until xi was within 1e-9 of the
    # lower edge: a margin of 3.4e-8 against the law's 0.274 (docs/teams.md)
    from stlverify.sim.loop import controller_named, simulate

    spec = load_spec(_spec(tmp_path, 12))
    law = simulate(spec, controller_named("continuous")).phases[0].min_margin[0]
    rule = simulate(spec, controller_named("etc-path"))
    assert rule.status.value == "completed"
    assert rule.phases[0].min_margin[0] >= 0.25 * law


def _pairwise_hessian(law, box):
    """hess rho over ``box`` with the covariance term summed pair by pair over every pair of
    leaves, ``sum_{i<j} w_i w_j (g_i - g_j)(g_i - g_j)^T``: the textbook enclosure."""
    from stlverify.certificate import enclosure

    h, grads, hess = enclosure._leaf_enclosures(law.rho, box)
    w = enclosure._weights(h, law.rho.eta)
    iu, ju = np.triu_indices(h.shape[0], k=1)
    d = grads[iu] - grads[ju]
    pairs = (w[iu] * w[ju])[:, None, None] * (d[:, :, None] * d[:, None, :])
    return (w[:, None, None] * hess).sum(axis=0) - pairs.sum(axis=0) * law.rho.eta


@pytest.mark.parametrize("start", [True, False])
def test_a_teams_enclosures_contain_the_law_and_are_no_wider_than_the_pair_by_pair_sum(tmp_path, start):
    """On a 12-robot chain nearly every entry of the soft-min's Hessian has no leaf reading
    both its coordinates, where the covariance term is one product of gradients (and the
    Jacobian's entry one product, rank one).  Both engines stay sound (the exact Hessian,
    gradient and Jacobian at sampled states lie in their enclosures) and no wider than the
    textbook pair-by-pair sum, at the start (most leaves far from the minimum) and at a
    state where many weigh alike."""
    from stlverify.certificate.enclosure import enclose_law
    from stlverify.control.law import phase_law
    from stlverify.core.intervals import Interval

    spec = load_spec(_spec(tmp_path, 12))
    law = phase_law(assess(spec), 1, spec.x0, compiled=True)
    rho = law.rho
    x, t = spec.x0, 1.0
    if not start:  # halfway along the law's own run
        from stlverify.sim.loop import controller_named, simulate
        p = simulate(spec, controller_named("continuous")).phases[0]
        x, t = p.x[p.t.size // 2], float(p.t[p.t.size // 2])
    box = Interval(x - 1e-3, x + 1e-3)
    support = np.array([q.gradient(x) != 0 for q in rho.leaves]).astype(int)  # (leaves, n)
    assert np.count_nonzero(support.T @ support == 0) > 0.8 * x.size ** 2  # the rank-one entries to check
    pairwise = _pairwise_hessian(law, box)
    size = np.abs(pairwise.hi).max()
    rng = np.random.default_rng(5)
    for engine in ("kernel", "numpy"):
        enc = enclose_law(law, box, t, t + 1e-3, engine=engine)
        assert hasattr(enc, "hess_rho"), enc  # an enclosure, not a refusal
        for z in box.lo + (box.hi - box.lo) * rng.random((20, x.size)):
            hz, gz, jz = rho.hessian(z), rho.gradient(z), law.jacobian(z, t + 5e-4)
            assert np.all(enc.hess_rho.lo <= hz) and np.all(hz <= enc.hess_rho.hi), engine
            assert np.all(enc.grad_rho.lo <= gz) and np.all(gz <= enc.grad_rho.hi), engine
            assert np.all(enc.jacobian.lo <= jz) and np.all(jz <= enc.jacobian.hi), engine
        width = enc.hess_rho.hi - enc.hess_rho.lo
        assert np.all(width <= (pairwise.hi - pairwise.lo) + 1e-12 * size), engine
