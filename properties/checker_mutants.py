"""Faults planted in the checker itself (issue 12, item 6): the verdicts' decision logic,
the certificate recheck and the store's case identity.  Each is one source edit, and each
must be killed by the unit tests named beside it, which drive the check to its threshold.

    python -m properties.checker_mutants        # the table in docs/development.md (about 5 s a fault)

A fault is planted in a fresh process only (the working tree is never edited): before anything
imports stlverify, an import hook serves the edited source for the fault's module, compiled
from the text and never written as bytecode, and the named tests run in that process; the
fault is killed when they fail.  The other modules load as they are, numba's caches with
them, so a fault costs its tests' time (copying the checkout made numba recompile every
kernel: 70 s a fault).
``properties/test_checker_mutants.py`` checks that every edit still applies to the sources, so the
table cannot go stale silently.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

#: name: (file, text, replacement, the tests that must kill it)
CHECKER_MUTANTS: dict[str, tuple[str, str, str, str]] = {
    "funnel: a margin of 0 counts as inside": (
        "stlverify/testing/verdicts.py", "    holds = m > 0\n", "    holds = m >= 0\n", "tests/test_verdict_thresholds.py"),
    "deviation: delta_u itself counts as too far": (
        "stlverify/testing/verdicts.py", 'Verdict("deviation", d <= du,', 'Verdict("deviation", d < du,',
        "tests/test_verdict_thresholds.py"),
    "zeno: an excess of 0 counts as enough": (
        "stlverify/testing/verdicts.py", 'Verdict("zeno", m > 0 if', 'Verdict("zeno", m >= 0 if',
        "tests/test_verdict_thresholds.py"),
    "zeno: the numerics slack dropped": (
        "stlverify/sim/traces.py", "return np.where(certified, gaps - np.nan_to_num(tau) + slack, gaps)",
        "return np.where(certified, gaps - np.nan_to_num(tau), gaps)", "tests/test_verdict_thresholds.py"),
    "zeno: the trigger budget never fails": (
        "stlverify/testing/verdicts.py", "    if budget and tr.status is RunStatus.TRIGGER_BUDGET:",
        "    if False and tr.status is RunStatus.TRIGGER_BUDGET:", "tests/test_verdict_thresholds.py"),
    "numerics: a design failure passes": (
        "stlverify/testing/verdicts.py", "NUMERICAL = (RunStatus.NUMERICAL_FAILURE, RunStatus.REFUSED, RunStatus.DESIGN_FAILED)",
        "NUMERICAL = (RunStatus.NUMERICAL_FAILURE, RunStatus.REFUSED)", "tests/test_verdict_thresholds.py"),
    "verify-cert: stored upper bounds not checked": (
        "stlverify/certificate/threshold.py", '        reasons += weaker(f"bounds.{name}.hi", hi_s, np.asarray(iv["hi"], dtype=float), "hi")\n',
        "", "tests/test_cert_tamper.py"),
    "verify-cert: row_mag not checked": (
        "stlverify/certificate/threshold.py", '    reasons += weaker("row_mag", cert["row_mag"], mag, "hi")\n', "",
        "tests/test_cert_tamper.py"),
    "verify-cert: the load check loosened to 2 delta_u": (
        "stlverify/certificate/threshold.py", "    if not load <= delta_u:\n", "    if not load <= 2 * delta_u:\n",
        "tests/test_cert_tamper.py"),
    "certificate: a claim may be broken by 1e-3 of delta_u": (
        "stlverify/testing/verdicts.py", "CLAIM_TOL = 1e-9\n", "CLAIM_TOL = 1e-3\n", "tests/test_verdict_thresholds.py"),
    "store: the period left out of a case's identity": (
        "stlverify/testing/scenario.py", "        if self.period != 0.01:  # likewise", "        if False:  # likewise",
        "tests/test_store.py"),
    "store: the threshold left out of a case's identity": (
        "stlverify/testing/scenario.py", '"controller": self.controller, "threshold": self.threshold,',
        '"controller": self.controller, "threshold": None,', "tests/test_store.py"),
}


def applies(name: str) -> bool:
    """The fault's text occurs exactly once in its file."""
    path, text, _, _ = CHECKER_MUTANTS[name]
    return (ROOT / path).read_text().count(text) == 1


#: the planted process: install the hook for (path, text, replacement), then run pytest
_BOOT = r"""
import importlib.abc, importlib.machinery, importlib.util, json, sys
path, old, new, tests = json.loads(sys.argv[1])
name = path[:-3].replace("/", ".")

class Loader(importlib.machinery.SourceFileLoader):
    def get_code(self, fullname):
        source = importlib.util.decode_source(self.get_data(self.path))
        return compile(source.replace(old, new) if old else source, self.path, "exec", dont_inherit=True)

class Finder(importlib.abc.MetaPathFinder):
    def find_spec(self, fullname, target=None, *_):
        if fullname != name:
            return None
        return importlib.util.spec_from_file_location(fullname, path, loader=Loader(fullname, path))

sys.path.insert(0, ".")
sys.meta_path.insert(0, Finder())
import pytest
# --assert=plain: pytest's assertion rewriting serves every module of an installed plugin's
# distribution (stlverify's too) from its own finder, ahead of this one
sys.exit(pytest.main(["-q", "-x", "-p", "no:cacheprovider", "--assert=plain", tests]))
"""


def run(name: str | None, tests: str | None = None) -> tuple[bool, float]:
    """Plant ``name`` in a fresh process and run its tests; returns ``(killed, seconds)``.
    ``None`` plants nothing and runs ``tests``: the control, which must pass."""
    path, text, new, tests = CHECKER_MUTANTS[name] if name is not None else ("stlverify/__init__.py", "", "", tests)
    if name is not None and (ROOT / path).read_text().count(text) != 1:
        raise ValueError(f"{name}: the text to replace is not in {path} exactly once")
    started = time.perf_counter()
    env = dict(os.environ, HYPOTHESIS_PROFILE="ci", PYTHONDONTWRITEBYTECODE="1")
    proc = subprocess.run([sys.executable, "-c", _BOOT, json.dumps([path, text, new, tests])], cwd=ROOT, env=env,
                          capture_output=True, text=True)
    # pytest's exit 1 is "some test failed", the kill; 0 is a survivor; anything else (2
    # interrupted or a collection error, 3 internal error, 4 usage, 5 no tests) is not an
    # answer about the fault at all
    if proc.returncode not in (0, 1):
        raise RuntimeError(f"{name or 'the control'}: pytest exited {proc.returncode}, neither a kill nor a pass:\n"
                           f"{proc.stdout[-2000:]}{proc.stderr[-2000:]}")
    return proc.returncode == 1, time.perf_counter() - started


if __name__ == "__main__":
    print("| planted fault | killed by | killed | seconds |")
    print("|---|---|---|---|")
    for tests in sorted({t for *_, t in CHECKER_MUTANTS.values()}):
        failed, secs = run(None, tests)
        print(f"| none (the control: must pass) | `{tests}` | {'NO, the tests fail unmutated' if failed else 'passes'} "
              f"| {secs:.1f} |")
    for name, (_, _, _, tests) in CHECKER_MUTANTS.items():
        killed, secs = run(name)
        print(f"| {name} | `{tests}` | {'yes' if killed else 'NO'} | {secs:.1f} |")
