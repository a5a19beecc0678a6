"""Capture and replay of property failures, for stlverify's suites and for yours.

Nothing here needs pytest; :mod:`stlverify.testing.pytest_plugin` (entry point ``pytest11``) is the
part that writes files.  In a suite::

    from stlverify.testing.capture import check_scenario

    @given(scenarios())
    def test_my_controller(scenario):
        check_scenario("my-property", scenario)

:func:`check_scenario` runs the scenario, judges it, and on a failed check raises
:class:`PropertyFailure` carrying the scenario and the verdict (:func:`stored_property` is
the same as a decorator).  Hypothesis shrinks and re-raises the exception of its final,
minimal example; the plugin's ``pytest_runtest_makereport`` hook writes that one case to
``counterexamples/<property>/<hash>.json``.  :func:`replay` reruns a stored case.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

from ..core.errors import PropertyFailure, RefusalReason
from .scenario import Scenario
from .store import Case, read_case
from .verdicts import Verdict, judge

__all__ = ["check_scenario", "judge_scenario", "stored_property", "replay", "Replay", "REPLAY_TOLERANCE"]

#: A shrunk case sits at its failure threshold: a replay whose check holds by no more than
#: this fraction of the stored violation still counts as reproducing it.
REPLAY_TOLERANCE = 1e-9


#: the checks that judge a run which stopped before its end: what happened up to the stop
PARTIAL_CHECKS = ("funnel", "deviation", "zeno", "certificate")


def judge_scenario(scenario: Scenario, checks: tuple[str, ...] | None = None, *,
                   refusals: tuple[RefusalReason, ...] = (), stiff_edges: bool = False
                   ) -> tuple[Any, Any, list[Verdict], bool]:
    """Run and judge ``scenario`` as :func:`check_scenario` does, without raising: returns
    the spec, the trace, every verdict, and whether the run's early end was accepted (then
    only :data:`PARTIAL_CHECKS` were judged).

    Parameters
    ----------
    scenario : Scenario
        The closed loop to run.
    checks : tuple of str, optional
        Names of the checks to judge (keys of :data:`stlverify.testing.verdicts.CHECKS`), in
        order; ``None``: all of them.  After an accepted early end, only those of them in
        :data:`PARTIAL_CHECKS` (all of :data:`PARTIAL_CHECKS` if ``None``).
    refusals : tuple of RefusalReason
        Refusals of the rule to certify a hold that are accepted as the end of the run.
    stiff_edges : bool
        Accept a run that met its trigger budget within
        :data:`~stlverify.sim.diagnosis.STIFF_EDGE_GAP` of a funnel edge as ended
        (:func:`check_scenario` says why).

    Returns
    -------
    spec : Spec
    trace : Trace
    verdicts : list of Verdict
        One per check judged, in order.
    accepted : bool
        Whether the run ended early in a way ``refusals`` or ``stiff_edges`` accepts.
    """
    from ..sim.diagnosis import STIFF_EDGE_GAP

    from .scenario import settle_process

    spec, tr = scenario.run()
    settle_process()
    accepted = (tr.refusal is not None and tr.refusal in refusals) or (
        stiff_edges and tr.edge_gap is not None and tr.edge_gap <= STIFF_EDGE_GAP)
    if accepted:
        checks = tuple(c for c in (checks or PARTIAL_CHECKS) if c in PARTIAL_CHECKS)
    return spec, tr, judge(tr, spec, checks, partial=accepted), accepted


def check_scenario(prop: str, scenario: Scenario, checks: tuple[str, ...] | None = None, *,
                   refusals: tuple[RefusalReason, ...] = (), stiff_edges: bool = False) -> list[Verdict]:
    """Run and judge ``scenario``; raise :class:`PropertyFailure` on the first failed check.

    Two early ends a property may accept as an answer (``refusals`` and ``stiff_edges``); a
    run that ends with one is judged by :data:`PARTIAL_CHECKS` only (everything up to the
    stop must still hold, the certified Zeno bound on every observed inter-event time
    included).

    Parameters
    ----------
    prop : str
        The property's name: a failure is stored under ``counterexamples/<prop>/``, so
        lower-case letters, digits, '-' or '_', starting with a letter.
    scenario : Scenario
        The closed loop to run.
    checks : tuple of str, optional
        Names of the checks to judge (keys of :data:`stlverify.testing.verdicts.CHECKS`), in
        order; ``None``: all of them.
    refusals : tuple of RefusalReason
        Refusals accepted as the end of the run, such as a periodic rule's "the certified
        hold is shorter than the check period"
        (:attr:`~stlverify.core.errors.RefusalReason.PERIOD_TOO_LONG`), which is the rule
        declining to promise what it cannot keep.
    stiff_edges : bool
        Accept the trigger budget met while the law held the state within
        :data:`~stlverify.sim.diagnosis.STIFF_EDGE_GAP` of a funnel edge, where every certified
        threshold is that many times smaller than mid-funnel: a limit of the law and the
        funnel, which the paper's Zeno bound allows, not of the rule
        (:func:`~stlverify.sim.diagnosis.edge_gap`).  ``stlverify check`` does not accept it: for
        a user's own design it is the finding.

    Returns
    -------
    list of Verdict
        Every verdict judged, all of which hold.

    Raises
    ------
    PropertyFailure
        Carrying ``prop``, ``scenario`` and the first failed verdict.
    """
    verdicts = judge_scenario(scenario, checks, refusals=refusals, stiff_edges=stiff_edges)[2]
    for v in verdicts:
        if not v.holds:
            raise PropertyFailure(prop, scenario, v)
    return verdicts


def stored_property(prop: str, *, checks: tuple[str, ...] | None = None) -> Callable[[Callable[..., Any]], Callable[..., Any]]:
    """Decorate a test that takes a :class:`~stlverify.testing.scenario.Scenario` (put it under
    Hypothesis's ``@given``): the scenario is run and judged by ``checks`` (all by
    default) before the body, a failed check raises :class:`PropertyFailure` for the
    plugin to store under ``counterexamples/<prop>/``, and the body then gets
    ``(scenario, trace)`` for assertions of its own (those are reported by pytest but not
    stored, because a replay can only re-judge the built-in checks).

    Parameters
    ----------
    prop : str
        The property's name, the folder its failures are stored under: lower-case letters,
        digits, '-' or '_', starting with a letter.
    checks : tuple of str, optional
        Names of the checks to judge (keys of :data:`stlverify.testing.verdicts.CHECKS`), in
        order; ``None``: all of them.

    Raises
    ------
    ValueError
        At decoration, for a bad ``prop`` or an unknown check.
    """
    from .store import _NAME
    from .verdicts import CHECKS

    if not _NAME.match(prop):
        raise ValueError(f"property name {prop!r} must be lower-case letters, digits, '-' or '_'")
    unknown = [c for c in (checks or ()) if c not in CHECKS]
    if unknown:
        raise ValueError(f"unknown check(s) {', '.join(unknown)}: expected some of {', '.join(CHECKS)}")

    def deco(fn: Callable[..., Any]) -> Callable[..., Any]:
        def test(scenario: Scenario) -> Any:
            _, tr, verdicts, _ = judge_scenario(scenario, checks)
            for v in verdicts:
                if not v.holds:
                    raise PropertyFailure(prop, scenario, v)
            return fn(scenario, tr)
        # name and docstring only: the signature must stay (scenario), the argument
        # Hypothesis fills, not the body's (scenario, trace)
        test.__name__, test.__qualname__, test.__doc__ = fn.__name__, fn.__qualname__, fn.__doc__
        test.__module__ = fn.__module__
        return test
    return deco


@dataclass(frozen=True, slots=True)
class Replay:
    case: Case
    verdicts: tuple[Verdict, ...]
    reproduced: bool  # the stored check fails again (within REPLAY_TOLERANCE)

    @property
    def verdict(self) -> Verdict:
        return next(v for v in self.verdicts if v.check == self.case.verdict.check)


def replay(path: str | Path) -> Replay:
    """Rerun a stored case; raises :class:`~stlverify.testing.store.CaseError` if it cannot be read.

    Parameters
    ----------
    path : str or Path
        The case file, ``counterexamples/<property>/<hash>.json``.

    Returns
    -------
    Replay
        The case, every check's new verdict, and whether the stored check failed again (or
        held by no more than :data:`REPLAY_TOLERANCE` of the stored violation).
    """
    case = read_case(path)
    spec, tr = case.scenario.run()
    verdicts = tuple(judge(tr, spec))
    v = next(x for x in verdicts if x.check == case.verdict.check)
    # a shrunk case sits at its threshold: a replay that holds by no more than 1e-9 of the
    # stored violation still reproduces it (the check's own units: seconds, input, rho)
    scale = abs(case.verdict.margin) if math.isfinite(case.verdict.margin) else 0.0
    reproduced = (not v.holds) or (v.margin <= REPLAY_TOLERANCE * scale)
    return Replay(case, verdicts, reproduced)
