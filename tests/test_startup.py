"""Which heavy libraries each command imports: a command loads what it uses, when it uses it.

Each command runs in a fresh interpreter, through ``stlverify.cli.main``, and the test
reads the modules it left loaded.  cvxpy (most of a second) is for conic programs, numba
(the compiled kernel) for certification, matplotlib for plots, scipy.integrate and
scipy.optimize for runs and optima; the quick commands must need none of them.
"""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "examples" / "paper_three_robots.toml"
# a stored case whose controller certifies nothing (the continuous law held at each sample)
CASE = ROOT / "counterexamples" / "direct" / "30384a7769edbcf8.json"

HEAVY = ("cvxpy", "numba", "matplotlib", "scipy")

_PROBE = """
import contextlib, io, json, sys
from stlverify.cli import main
out = io.StringIO()
with contextlib.redirect_stdout(out), contextlib.redirect_stderr(io.StringIO()):
    try:
        code = main(sys.argv[1:])
    except SystemExit as e:
        code = e.code
print(json.dumps({"code": code, "stdout": out.getvalue(), "modules": sorted(sys.modules)}))
"""


def loaded(*argv: str) -> tuple[int, str, set[str]]:
    """Run ``stlverify ARGV`` in a fresh interpreter: its exit code, its output and the
    heavy modules (of :data:`HEAVY`, and scipy's subpackages) it imported."""
    proc = subprocess.run([sys.executable, "-c", _PROBE, *argv], capture_output=True, text=True, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr
    got = json.loads(proc.stdout.strip().splitlines()[-1])
    heavy = {m for m in got["modules"] if m.split(".")[0] in HEAVY and m.count(".") <= 1}
    return got["code"], got["stdout"], heavy


@pytest.fixture(scope="module")
def still_trace(tmp_path_factory):
    from stlverify import load_spec

    spec = load_spec(PAPER)
    t = np.linspace(0, 100, 201)
    rows = np.column_stack([t, np.tile(spec.x0, (t.size, 1))])
    path = tmp_path_factory.mktemp("trace") / "still.csv"
    path.write_text(",".join(["t"] + spec.space.labels()) + "\n"
                    + "\n".join(",".join(repr(float(v)) for v in r) for r in rows) + "\n")
    return path


def test_version_imports_nothing_heavy():
    code, out, heavy = loaded("--version")
    assert code == 0 and out.startswith("stlverify ")
    assert heavy == set()


def test_help_imports_nothing_heavy():
    code, out, heavy = loaded("--help")
    assert code == 0 and "monitor" in out
    assert heavy == set()


def test_monitor_with_a_spec_imports_nothing_heavy(still_trace):
    code, out, heavy = loaded("monitor", str(PAPER), str(still_trace))
    assert code == 1 and "violated" in out  # exit 1: not satisfied
    assert heavy == set()


def test_monitor_with_a_formula_imports_nothing_heavy(still_trace):
    code, out, heavy = loaded("monitor", "--formula", "F[0,50] norm(p1 - [10, 12]) < 10", str(still_trace))
    assert code == 0 and "satisfied" in out
    assert heavy == set()


def test_inspect_imports_nothing_heavy():
    code, out, heavy = loaded("inspect", str(CASE))
    assert code == 0 and "property direct" in out
    assert heavy == set()


def test_replay_of_a_case_that_certifies_nothing_needs_scipy_only():
    # the assessment (rho_opt, Assumption 4.2) and the run need scipy.optimize; no conic
    # program, no certificate, no plot
    code, out, heavy = loaded("replay", str(CASE))
    assert code in (0, 1) and "replay" in out
    assert not {m for m in heavy if m.split(".")[0] in ("cvxpy", "numba", "matplotlib")}
    assert "scipy.stats" not in heavy


def test_the_probe_sees_cvxpy_where_a_conic_program_is_solved():
    # spec --json reports the superlevel box, 2n conic programs
    code, _, heavy = loaded("spec", str(PAPER), "--json")
    assert code == 0 and "cvxpy" in heavy and "numba" not in heavy
