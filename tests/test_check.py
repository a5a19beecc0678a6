"""``stlverify check``: the suite of one spec file."""


import pytest

from stlverify.cli import main
from stlverify.store import read_case

from .test_trace import BOX


@pytest.fixture
def box(tmp_path):
    p = tmp_path / "box.toml"
    p.write_text(BOX)
    return p


def test_check_passes_on_the_certified_rule_and_prints_the_table(box, tmp_path, capsys):
    assert main(["check", str(box), "--store", str(tmp_path / "cx"), "--quiet"]) == 0
    out = capsys.readouterr().out
    assert "(10 of 10 examples run)" in out and "all properties hold" in out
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

    code = "import sys; sys.modules['pytest'] = None; import stlverify.cli, stlverify.capture, stlverify.check"
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
