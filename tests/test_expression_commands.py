"""Every command on an expression plant with expression predicates: simulate under every
controller, monitor, the plots, check on two processes and on a Dask cluster, and a stored
case's replay and inspect."""

import json
import logging

import numpy as np
import pytest

from stlverify import load_spec
from stlverify.cli import main
from stlverify.sim.loop import CONTROLLERS, controller_named, simulate
from stlverify.testing.scenario import Scenario
from stlverify.testing.store import Case, write_case
from stlverify.testing.verdicts import judge

SPEC = '''
[[system.plant]]
model = "expression"
components = { x = 1, y = 1 }
inputs = 2
f = ["0.3*tanh(y)", "-0.2*sin(x)"]
g = [["1 + 0.2*sin(y)^2", "0"], ["0", "1"]]

[task]
formula = "F[0,4] ((x - 2)^2 + (y - 1)^2 < 1 & 3 - exp(-x) - y > 0)"
eta = 4.0

[controller]
gain = 2.0
delta_u = 0.5

[initial]
x = 0.0
y = 0.0

[noise]
kind = "piecewise_constant"
bound = 0.02
'''


@pytest.fixture(scope="module")
def spec_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("expr") / "disc.toml"
    path.write_text(SPEC)
    return path


@pytest.mark.parametrize("controller", CONTROLLERS)
def test_every_controller_runs_an_expression_model(spec_file, controller):
    spec = load_spec(str(spec_file))
    rule = controller_named(controller, threshold=0.05 if controller == "fixed" else None)
    run = simulate(spec, rule)
    assert run.ok, run.message
    verdicts = {v.check: v for v in judge(run, spec)}
    assert verdicts["funnel"].holds and verdicts["numerics"].holds, verdicts
    if controller.startswith("etc"):  # the certified rules keep every promise
        assert all(v.holds for v in verdicts.values()), [v.message for v in verdicts.values() if not v.holds]


def test_monitor_reads_a_trace_against_an_expression_formula(tmp_path, capsys):
    t = np.linspace(0.0, 5.0, 51)
    rows = "\n".join(f"{a},{2.0 - np.exp(-a)},{1.0}" for a in t)
    (tmp_path / "tr.csv").write_text("time,x,y\n" + rows + "\n")
    assert main(["monitor", "--formula", "F[0,4] ((x - 2)^2 + (y - 1)^2 < 1)", str(tmp_path / "tr.csv"),
                 "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["verdict"] == "satisfied" and out["robustness"] == pytest.approx(1 - np.exp(-8.0), rel=1e-9)


def test_simulate_writes_the_plots_of_an_expression_model(spec_file, tmp_path):
    pytest.importorskip("matplotlib")
    assert main(["simulate", str(spec_file), "--controller", "etc-path", "--plot", str(tmp_path), "--quiet"]) == 0
    assert sorted(p.suffix for p in tmp_path.iterdir()) and all(p.suffix == ".png" for p in tmp_path.iterdir())


def test_check_on_two_processes_holds_for_an_expression_model(spec_file, tmp_path, capsys):
    assert main(["check", str(spec_file), "--controller", "etc-path", "--workers", "2", "--quiet",
                 "--store", str(tmp_path / "cx"), "--max-examples", "4"]) == 0
    assert "all properties hold" in capsys.readouterr().out


def test_check_on_a_dask_cluster_holds_for_an_expression_model(spec_file, tmp_path, capsys):
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                                  silence_logs=logging.ERROR) as cluster:
        assert main(["check", str(spec_file), "--controller", "etc", "--quiet", "--store", str(tmp_path / "cx"),
                     "--max-examples", "3", "--scheduler", cluster.scheduler_address]) == 0
    assert "all properties hold" in capsys.readouterr().out


def test_a_stored_expression_case_replays_and_inspects(spec_file, tmp_path, capsys):
    scenario = Scenario(SPEC, "etc-path", None, 0.02, (1.0,), ((0.01, -0.02),), source="expression case",
                        x0=(0.1, -0.1))
    spec, trace = scenario.run()
    verdicts = judge(trace, spec)
    failed = next((v for v in verdicts if not v.holds), verdicts[0])
    path, _ = write_case(Case("expression-case", scenario, failed), tmp_path)
    assert main(["inspect", str(path)]) == 0
    shown = capsys.readouterr().out
    assert "expression" in shown and "(x - 2)^2" in shown
    assert main(["replay", str(path)]) in (0, 1)
