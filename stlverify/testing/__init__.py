"""Judging and keeping results: the verdicts of a trace, scenarios, the counterexample store,
capture and replay of failures, and the campaign engines.

Modules imported by path, not re-exported here (their dependencies are heavy):
* ``strategies``, ``expression_strategies``: Hypothesis strategies (import hypothesis);
* ``oracles``: arb balls of expressions (imports python-flint, of the test extra);
* ``runner``: the suite runner of ``stlverify check`` (imports hypothesis);
* ``pytest_plugin``: the pytest11 entry point (imports pytest);
* ``teams``: chain teams of any size, a spec generator (``python -m stlverify.testing.teams N``).
"""

from __future__ import annotations

from .campaign import (DaskCluster, Engine, InProcess, LocalPool, Outcome, TICK_SECONDS, Tick, default_workers,
    evaluate)
from .capture import REPLAY_TOLERANCE, Replay, check_scenario, judge_scenario, replay, stored_property
from .plantcheck import PlantReport, check_plant
from .rtamt_bridge import rtamt_robustness, rtamt_vars, same_robustness, to_rtamt
from .scenario import Scenario, box_spec, expression_plant_toml, gain_toml, plant_toml, settle_process, spec_text
from .store import Case, DEFAULT_ROOT, SCHEMA, atomic_write, case_files, read_case, write_case
from .verdicts import CHECKS, Verdict, certificate, deviation, funnel, judge, numerics, satisfaction, zeno
from ..core.surface import check_exports

__all__ = [
    "CHECKS", "Case", "DEFAULT_ROOT", "DaskCluster", "Engine", "InProcess", "LocalPool", "Outcome", "PlantReport",
    "REPLAY_TOLERANCE", "Replay", "SCHEMA", "Scenario", "TICK_SECONDS", "Tick", "Verdict", "atomic_write", "box_spec",
    "case_files", "certificate", "check_plant", "check_scenario", "default_workers", "deviation", "evaluate",
    "expression_plant_toml", "funnel", "gain_toml", "judge", "judge_scenario", "numerics", "plant_toml", "read_case",
    "replay", "rtamt_robustness", "rtamt_vars", "same_robustness", "satisfaction", "settle_process", "spec_text",
    "stored_property", "to_rtamt", "write_case", "zeno",
]

#: modules of this package imported by path, not re-exported (their dependencies are heavy)
STANDALONE = ('strategies', 'expression_strategies', 'runner', 'pytest_plugin', 'oracles', 'teams')

check_exports(__name__, __all__, ('campaign', 'capture', 'plantcheck', 'rtamt_bridge', 'scenario', 'store',
                                   'verdicts'))
