"""``stlverify check``: the suite of one spec file."""


import json

import pytest

from stlverify.testing.campaign import Engine, evaluate
from stlverify.testing.runner import run_check
from stlverify.cli import main
from stlverify.testing.store import read_case

from .test_trace import BOX


@pytest.fixture
def box(tmp_path):
    p = tmp_path / "box.toml"
    p.write_text(BOX)
    return p


def test_check_passes_on_the_certified_rule_and_prints_the_table(box, tmp_path, capsys):
    assert main(["check", str(box), "--store", str(tmp_path / "cx"), "--quiet", "--workers", "1"]) == 0
    out = capsys.readouterr().out
    assert "(10 of 10 examples run, 1 worker)" in out and "all properties hold" in out
    for prop in ("funnel", "deviation", "zeno", "satisfaction", "certificate", "numerics"):
        assert f"  {prop:14s}       10        0     0" in out
    assert not (tmp_path / "cx").exists()


def test_check_on_a_known_unsafe_configuration_exits_1_and_writes_a_replayable_case(box, tmp_path, capsys):
    store = tmp_path / "cx"
    assert main(["check", str(box), "--controller", "fixed", "--threshold", "3", "--store", str(store), "--quiet"]) == 1
    out = capsys.readouterr().out
    assert "NOT all properties hold" in out and "counterexample written:" in out
    files = sorted(store.glob("check-*/*.json"))
    assert len(files) == 1
    case = read_case(files[0])
    assert case.scenario.controller == "fixed" and case.scenario.x0 is not None
    assert main(["replay", str(files[0])]) == 1  # not an expected failure: it still fails
    assert "fails again" in capsys.readouterr().out


def test_check_with_noise_draws_noise_within_the_spec_bound(tmp_path, capsys):
    p = tmp_path / "noisy.toml"
    p.write_text(BOX + '\n[noise]\nkind = "piecewise_constant"\nbound = 0.05\n')
    assert main(["check", str(p), "--store", str(tmp_path / "cx"), "--max-examples", "6", "--quiet"]) == 0


@pytest.mark.parametrize("argv, needle", [
    (["--controller", "fixed"], "the fixed controller needs a threshold > 0"),
    (["--max-examples", "0"], "--max-examples 0: expected at least 1"),
    (["--workers", "0"], "--workers 0: expected at least 1"),
    (["--json", "/nonexistent-folder/r.json"], "--json /nonexistent-folder/r.json: its folder does not exist"),
])
def test_check_bad_input_exits_2(box, capsys, argv, needle):
    assert main(["check", str(box), *argv, "--quiet"]) == 2
    assert needle in capsys.readouterr().err


def test_check_of_a_missing_spec_exits_2(tmp_path, capsys):
    assert main(["check", str(tmp_path / "nope.toml"), "--quiet"]) == 2
    assert "Traceback" not in capsys.readouterr().err


def test_the_cli_and_the_capture_api_do_not_need_pytest():
    """pytest is a test extra: ``pip install -e .`` must be enough for check, replay, inspect."""
    import subprocess
    import sys

    code = "import sys; sys.modules['pytest'] = None; import stlverify.cli, stlverify.testing.capture, stlverify.testing.runner"
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr


# -- where the examples run: the report does not depend on it ------------------------------

def _comparable(report):
    """The report without what may differ between engines: wall times, the worker count, and
    how many shrink steps found their outcome already computed (workers may have run an
    example past the first failure before it was known)."""
    out = report.to_json()
    for k in ("seconds", "workers", "shrink_runs"):
        out.pop(k)
    for t in out["properties"].values():
        t.pop("seconds")
        t["files"] = [f.split("/")[-2:] for f in t["files"]]  # the same case, in different stores
    return out


@pytest.mark.parametrize("controller, threshold", [("etc", None), ("fixed", 3.0)], ids=["passing", "failing"])
def test_two_workers_give_the_report_and_the_minimal_case_of_one(box, tmp_path, controller, threshold):
    runs = {}
    for workers in (1, 2):
        runs[workers] = run_check(str(box), controller=controller, threshold=threshold, max_examples=6,
                                  workers=workers, store=tmp_path / f"cx{workers}")
    assert runs[2].workers == 2
    assert _comparable(runs[1]) == _comparable(runs[2])
    one = sorted((tmp_path / "cx1").glob("*/*.json"))
    two = sorted((tmp_path / "cx2").glob("*/*.json"))
    assert [p.read_text() for p in one] == [p.read_text() for p in two]
    assert len(one) == (1 if threshold else 0)


def test_the_planned_examples_are_the_search_s_examples(box, tmp_path):
    """Step 3 of run_check replays the plan from the outcomes: no planned example runs twice,
    so on a passing spec nothing runs outside the plan."""
    r = run_check(str(box), max_examples=8, workers=1, store=tmp_path / "cx")
    assert r.holds and r.examples == 8 and r.shrink_runs == 0


class _InterruptAfter(Engine):
    """Runs examples here and raises KeyboardInterrupt (a Ctrl-C) after ``n`` of them."""

    def __init__(self, n):
        self.n = n

    def run(self, items, checks, *, on_tick=None, stop=lambda i: False):
        for k, (i, sc) in enumerate(items):
            if k == self.n:
                raise KeyboardInterrupt
            yield evaluate(i, sc, checks)


def test_ctrl_c_reports_the_finished_examples_and_keeps_the_failure_found(box, tmp_path):
    r = run_check(str(box), controller="fixed", threshold=3.0, max_examples=6, engine=_InterruptAfter(2),
                  store=tmp_path / "cx")
    # two finished; the table counts them in plan order up to the first failure (the first,
    # here), as a search that ran one example at a time would have
    assert r.interrupted and not r.holds and r.examples == 1
    files = list((tmp_path / "cx").glob("check-*/*.json"))
    assert len(files) == 1  # the unshrunk failure, kept
    assert "interrupted before the shrink ended" in read_case(files[0]).note


def test_ctrl_c_in_the_cli_prints_the_table_and_exits_130(box, tmp_path, capsys, monkeypatch):
    import stlverify.testing.runner as check

    monkeypatch.setattr(check, "InProcess", lambda: _InterruptAfter(3))
    assert main(["check", str(box), "--store", str(tmp_path / "cx"), "--quiet", "--workers", "1"]) == 130
    out = capsys.readouterr().out
    assert "(3 of 10 examples run, 1 worker)" in out and "INTERRUPTED" in out
    assert f"  {'funnel':14s}        3        0     0" in out


def test_check_json_writes_the_table(box, tmp_path, capsys):
    out_file = tmp_path / "report.json"
    assert main(["check", str(box), "--store", str(tmp_path / "cx"), "--quiet", "--workers", "1", "--max-examples",
                 "3", "--json", str(out_file)]) == 0
    data = json.loads(out_file.read_text())
    assert data["holds"] is True and data["examples"] == 3 and data["seed"] is None
    assert set(data["properties"]) == {"funnel", "deviation", "zeno", "satisfaction", "certificate", "numerics"}
    assert data["properties"]["funnel"]["examples"] == 3 and data["properties"]["funnel"]["worst"]["check"] == "funnel"


def test_the_dev_profile_prints_its_seed_and_repeats_with_it(box, tmp_path, capsys):
    assert main(["check", str(box), "--store", str(tmp_path / "cx"), "--quiet", "--workers", "1", "--profile", "dev",
                 "--max-examples", "3", "--seed", "1234", "--json", str(tmp_path / "a.json")]) == 0
    assert "(seed 1234)" in capsys.readouterr().out
    main(["check", str(box), "--store", str(tmp_path / "cx"), "--quiet", "--workers", "1", "--profile", "dev",
          "--max-examples", "3", "--seed", "1234", "--json", str(tmp_path / "b.json")])
    a, b = (json.loads((tmp_path / f).read_text()) for f in ("a.json", "b.json"))
    for d in (a, b):
        d.pop("seconds")
        for t in d["properties"].values():
            t.pop("seconds")
    assert a == b


def test_plan_examples_are_the_examples_the_check_runs(box, tmp_path):
    from stlverify.testing.runner import plan_examples

    got = []

    class Record(Engine):
        def run(self, items, checks, *, on_tick=None, stop=lambda i: False):
            for i, sc in items:
                got.append(sc)
                yield evaluate(i, sc, checks)

    run_check(str(box), max_examples=5, engine=Record(), store=tmp_path / "cx")
    assert [s.dumps() for s in plan_examples(str(box), max_examples=5)] == [s.dumps() for s in got]
    assert len({s.x0 for s in got}) == 5


def test_an_example_that_raises_is_a_stored_failure_not_the_end_of_the_campaign(box, tmp_path, monkeypatch):
    """A run that raises (a bug, or memory running out) fails ``numerics`` with the exception
    named; the other examples' results and the stored case survive (review finding)."""
    from stlverify.testing.scenario import Scenario

    real = Scenario.run
    calls = [0]

    def flaky_run(self, **kw):
        calls[0] += 1
        if self.x0 is not None and self.x0[0] > 0:  # a deterministic half of the examples
            raise MemoryError("planted")
        return real(self, **kw)

    monkeypatch.setattr(Scenario, "run", flaky_run)
    r = run_check(str(box), max_examples=6, workers=1, store=tmp_path / "cx")
    assert not r.holds and r.tallies["numerics"].failures == 1
    (f,) = (tmp_path / "cx").glob("check-numerics/*.json")
    assert "the run raised MemoryError: planted" in read_case(f).verdict.message


def test_a_shrink_stays_on_the_check_that_failed_first(box, tmp_path):
    r = run_check(str(box), controller="fixed", threshold=3.0, max_examples=6, workers=1, store=tmp_path / "cx")
    failed = [name for name, t in r.tallies.items() if t.failures]
    stored = [p.parent.name for p in (tmp_path / "cx").glob("*/*.json")]
    assert stored == [f"check-{failed[0]}"]


@pytest.mark.parametrize("argv, needle", [
    (["--seed", "3"], "--seed 3: the ci profile is derandomized"),
    (["--scheduler", "nonsense"], "--scheduler nonsense: cannot reach a Dask scheduler there"),
    (["--scheduler", "tcp://127.0.0.1:1"], "--scheduler tcp://127.0.0.1:1: cannot reach a Dask scheduler there"),
])
def test_check_refuses_what_it_cannot_honour_with_exit_2(box, tmp_path, argv, needle):
    # in a fresh process: a Dask client that failed to connect may leave its event-loop
    # thread behind, and the suites that run later in this process must not share it
    import subprocess
    import sys

    pytest.importorskip("distributed")
    proc = subprocess.run([sys.executable, "-m", "stlverify", "check", str(box), "--store", str(tmp_path / "cx"),
                           "--quiet", *argv], capture_output=True, text=True)
    assert proc.returncode == 2
    assert needle in proc.stderr and "Traceback" not in proc.stderr


def test_check_json_into_a_folder_is_refused_before_the_run(box, tmp_path, capsys):
    assert main(["check", str(box), "--store", str(tmp_path / "cx"), "--quiet", "--json", str(tmp_path)]) == 2
    assert "cannot write a file there" in capsys.readouterr().err


def test_a_worker_that_dies_is_named_not_a_traceback(box, tmp_path, monkeypatch):
    import os

    from stlverify.core.errors import StlVerifyError
    from stlverify.testing.scenario import Scenario

    monkeypatch.setattr(Scenario, "run", lambda self, **kw: os._exit(9))  # the pool's workers fork with it
    with pytest.raises(StlVerifyError, match="a worker process died while running example"):
        run_check(str(box), max_examples=4, workers=2, store=tmp_path / "cx")
