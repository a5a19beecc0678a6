"""Per-agent triggering (``etc-path-agents``): each agent holds its own inputs on its own
first-order certificate.  The claims are checked against the law itself at sampled states,
the velocity enclosures against inputs anywhere within ``delta_u`` of the law, the closed
loop against its own trace, and ``verify-cert`` against certificates forged agent by agent."""

import json

import numpy as np
import pytest

from stlverify import load_spec
from stlverify.certificate.path import CertificationError, certify_agents, certify_path, verify_path
from stlverify.certificate.pieces import parse_path_certificate
from stlverify.cli import main
from stlverify.control.assessment import assess
from stlverify.control.law import phase_law
from stlverify.core.errors import ParameterError
from stlverify.sim.loop import TaskRun, controller_named, run_phase, simulate
from stlverify.sim.rules import AgentHolds
from stlverify.sim.traces import trace
from stlverify.testing.teams import chain_team
from stlverify.testing.verdicts import zeno

EXAMPLES = __import__("pathlib").Path(__file__).resolve().parents[1] / "examples"


def _team(tmp_path, n=2):
    """A chain task whose robots start off the symmetric line-up, so that they come to
    update at different times (a line-up fires all together)."""
    text = chain_team(n).replace("F[0,50]", "F[0,10]").replace("t_star = 40.0", "t_star = 8.0")
    text = text.replace("p2 = [34.0, 10.0]\nth2 = 0.0", "p2 = [36.0, 12.0]\nth2 = 0.3")
    path = tmp_path / f"team{n}.toml"
    path.write_text(text)
    return path


def _law(path):
    spec = load_spec(path)
    a = assess(spec)
    return spec, a, phase_law(a, 1, spec.x0)


def test_each_agents_claim_holds_on_its_boxes_whatever_the_others_hold(tmp_path):
    spec, a, law = _law(_team(tmp_path, 3))
    du, rng = spec.controller.delta_u, np.random.default_rng(3)
    held = law.u(spec.x0, 0.0) + rng.uniform(-0.5, 0.5, law.plant.m) * du  # what the others hold: any input
    certs = certify_agents(law, spec.x0, 0.0, held, [1], delta_u=du, t_end=a.phases[0].end)
    assert len(certs) == 1 and certs[0].agent == (1, (3, 6), (3, 6))
    c = certs[0]
    np.testing.assert_array_equal(c.u_hat, law.u(spec.x0, 0.0)[3:6])  # the agent's own inputs, fresh
    for p in c.pieces:
        z = p.lo + (p.hi - p.lo) * rng.random((40, p.lo.size))
        z[0] = p.lo  # a corner, where a remainder is largest
        bound = c.bound(z[:, -1], z[:, :-1])
        assert bound.shape == (40, 3) and np.all(np.isfinite(bound))
        u = law.u_many(z[:, :-1], z[:, -1])[:, 3:6]
        assert np.all(np.abs(u - c.u_hat) <= bound)


def test_the_other_agents_states_move_within_the_certificates_velocity_for_any_input_within_delta_u(tmp_path):
    spec, a, law = _law(_team(tmp_path, 3))
    du, rng = spec.controller.delta_u, np.random.default_rng(4)
    c = certify_agents(law, spec.x0, 0.0, None, [0, 1, 2], delta_u=du, t_end=a.phases[0].end)[0]
    plant = law.plant
    for p in c.pieces[::3]:
        x = p.lo[:-1] + (p.hi[:-1] - p.lo[:-1]) * rng.random((30, plant.n))
        ts = p.lo[-1] + (p.hi[-1] - p.lo[-1]) * rng.random(30)
        v = law.u_many(x, ts) + du * rng.choice([-1.0, 1.0], (30, plant.m))  # the far corners of what may be held
        v[:, 0:3] = c.u_hat  # the agent's own inputs are its held ones
        xdot = np.einsum("kij,kj->ki", plant.g_many(x), v) + plant.f_many(x)
        assert np.all(xdot >= p.vel_lo) and np.all(xdot <= p.vel_hi)
    # the neighbours' enclosure is wider than under the held input alone: it is what is claimed
    whole = certify_path(law, spec.x0, 0.0, delta_u=du, t_end=a.phases[0].end)
    assert c.pieces[0].vel_hi[3] > whole.pieces[0].vel_hi[3]


def test_a_plant_of_one_agent_runs_the_per_agent_rule_as_etc_path():
    spec = load_spec(EXAMPLES / "vehicle_in_a_current.toml")
    whole, agents = simulate(spec, controller_named("etc-path")), simulate(spec, controller_named("etc-path-agents"))
    assert whole.ok and agents.ok
    # the same certificates and conditions; the scans start from other first steps (etc-path's
    # from its tau), so each located time agrees to the scan's resolution, 1e-10 of a hold
    assert agents.triggers.size == whole.triggers.size
    np.testing.assert_allclose(agents.triggers, whole.triggers, rtol=0, atol=1e-10 * whole.horizon[1])
    assert agents.phases[0].messages == whole.phases[0].messages == whole.triggers.size


def test_the_per_agent_run_keeps_every_claim_and_each_agents_zeno_bound(tmp_path):
    spec, a, law = _law(_team(tmp_path))
    run = run_phase(law, spec.x0, 0.0, 1.5, controller=controller_named("etc-path-agents"),
                    delta_u=spec.controller.delta_u)  # the task's first 1.5 s
    assert run.ok, run.message
    tr = trace(TaskRun((run,), run.status, run.message), a)
    p = tr.phases[0]
    judged = np.isfinite(p.claim_excess)
    assert judged.mean() > 0.99 and np.all(p.claim_excess[judged] <= 0)
    assert np.nanmax(p.deviation) <= spec.controller.delta_u
    # the agents update on their own: some updates carry one agent, and every agent's own
    # gaps are judged against its own tau
    per_agent = [ts.size for ts in p.agent_updates]
    assert sum(per_agent) == p.messages and p.messages < 2 * p.triggers.size
    assert min(per_agent) >= 2 and all(np.all(np.diff(ts) > 0) for ts in p.agent_updates)
    assert p.zeno_excess().size == sum(per_agent) - 2 and np.all(p.zeno_excess() > 0)
    assert zeno(tr, spec).holds
    assert np.isnan(p.tau).all()  # a segment between two agents' updates has no tau of its own


def test_the_segment_ends_when_any_agent_must_update_and_only_the_due_ones_update(tmp_path):
    spec, a, law = _law(_team(tmp_path))
    du = spec.controller.delta_u
    rule = controller_named("etc-path-agents")
    first = rule.hold(law, spec.x0, 0.0, a.phases[0].end, delta_u=du, noise_bound=0.0, previous=None)
    holds = first.certificate
    assert isinstance(holds, AgentHolds) and holds.updated == (0, 1)
    assert first.horizon == min(c.horizon for c in holds.certs)
    # at the start every agent is far from firing; at the earlier agent's predicted firing it alone is due
    assert holds.due(0.0, spec.x0, 0.0) == ()
    k = int(np.argmin([c.expected_end for c in holds.certs]))
    c = holds.certs[k]
    t = c.expected_end
    x = law.plant.held(spec.x0, holds.u_hat, np.zeros(law.plant.n))(np.array([t]))[0]
    assert not holds.safe(np.array([t]), x[None, :], np.array([c.horizon - t]))[0]


def test_verify_cert_rechecks_every_agents_certificate(tmp_path, capsys):
    spec_path = _team(tmp_path, 3)
    out = tmp_path / "agents.json"
    assert main(["certify", str(spec_path), "--rule", "etc-path-agents", "--out", str(out)]) == 0
    assert "3 agents' first-order certificates" in capsys.readouterr().out
    assert main(["verify-cert", str(out), "--spec", str(spec_path)]) == 0
    assert "all 3 agents' certificates hold" in capsys.readouterr().out
    data = json.loads(out.read_text())
    # a neighbour's velocity as if the agent's neighbours held their inputs forever: too narrow
    forged = json.loads(json.dumps(data))
    vel = forged["certificates"][0]["pieces"][0]["velocity"]
    vel["lo"][4], vel["hi"][4] = 0.0, 0.0
    bad = tmp_path / "forged.json"
    bad.write_text(json.dumps(forged))
    assert main(["verify-cert", str(bad), "--spec", str(spec_path)]) == 1
    text = capsys.readouterr().out
    assert "agent 1: pieces[0].velocity[4]" in text
    # a certificate moved onto another agent's inputs
    forged = json.loads(json.dumps(data))
    forged["certificates"][2]["agent"]["index"] = 0
    bad.write_text(json.dumps(forged))
    assert main(["verify-cert", str(bad), "--spec", str(spec_path)]) == 1
    assert "are not an agent of the spec's plant" in capsys.readouterr().out
    # a file that is not a list of certificates: a clear error, exit 2
    bad.write_text(json.dumps({**data, "certificates": {}}))
    assert main(["verify-cert", str(bad), "--spec", str(spec_path)]) == 2
    assert "'certificates' must be a non-empty list" in capsys.readouterr().err


def test_a_malformed_agent_field_is_named(tmp_path):
    spec, a, law = _law(_team(tmp_path))
    c = certify_agents(law, spec.x0, 0.0, None, [1], delta_u=spec.controller.delta_u, t_end=a.phases[0].end)[0]
    data = c.to_json()
    assert parse_path_certificate(data, 6, 6).agent == (1, (3, 6), (3, 6))
    assert verify_path(parse_path_certificate(data, 6, 6), law, delta_u=spec.controller.delta_u, spec_sha256="").holds
    for broken in ({"index": 1, "inputs": [3, 9], "states": [3, 6]}, {"index": -1, "inputs": [3, 6], "states": [3, 6]},
                   {"index": 1, "inputs": [3], "states": [3, 6]}, "agent 2"):
        with pytest.raises(CertificationError, match="certificate field 'agent' must be an object"):
            parse_path_certificate({**data, "agent": broken}, 6, 6)
    with pytest.raises(ParameterError, match=r"agents=\[2\]: expected indices of the plant's 2 agent"):
        certify_agents(law, spec.x0, 0.0, None, [2], delta_u=spec.controller.delta_u, t_end=a.phases[0].end)


def test_a_team_run_plots_each_agents_updates_and_counts_its_messages(tmp_path, capsys):
    plots = tmp_path / "plots"
    assert main(["simulate", str(_team(tmp_path)), "--controller", "etc-path", "--plot", str(plots)]) == 0
    text = capsys.readouterr().out
    updates = int(text.split("  updates    ")[1].split()[0])
    assert f"messages   {2 * updates} agent updates over 2 agents ({updates:.1f} per agent)" in text
    assert (plots / "agent_updates.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
