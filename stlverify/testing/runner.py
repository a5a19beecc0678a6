"""``stlverify check SPEC``: the property suite of one spec file.

Hypothesis draws initial states around the spec's (each coordinate moved by up to
``X0_SPREAD`` of its magnitude, at least ``X0_SPREAD`` absolute) and, if the spec's
``[noise]`` has a bound ``W > 0``, piecewise-constant noise with that bound (knots shrink
toward none and values toward zero; noise above ``W`` would void the certified ``tau_i``,
so it is not drawn).  Each example is one closed-loop run of the whole task, judged by
every selected check of :mod:`stlverify.testing.verdicts`; the first failed check is the one
Hypothesis shrinks, and the minimal case is written to ``counterexamples/check-<check>/``.

One run serves every property, because a run of a real spec costs seconds to a minute;
for the same reason the example budgets per profile are smaller than the unit tests'
(:data:`CHECK_EXAMPLES`).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np
from hypothesis import HealthCheck, Phase, given, seed as hypothesis_seed, settings, strategies as st
from hypothesis.errors import Flaky, FlakyFailure

from .campaign import Engine, InProcess, LocalPool, Outcome, Tick, evaluate
from ..core.errors import ParameterError, PropertyFailure, StlVerifyError
from ..core.validation import check_choice, check_count
from .scenario import Scenario
from ..control.spec import load_spec
from .store import Case, write_case
from .verdicts import CHECKS, Verdict, judge

__all__ = ["CHECK_EXAMPLES", "CheckProgress", "CheckReport", "PropertyTally", "plan_examples", "run_check", "spec_scenarios", "load_spec_text"]

#: examples per profile: each is a full closed-loop run of the spec
CHECK_EXAMPLES = {"ci": 10, "dev": 25, "thorough": 500}


@dataclass
class PropertyTally:
    examples: int = 0
    failures: int = 0
    files: list[str] = field(default_factory=list)
    seconds: float = 0.0
    worst: Verdict | None = None

    def add(self, v: Verdict, seconds: float) -> None:
        self.examples += 1
        self.seconds += seconds
        if not v.holds:
            self.failures += 1
        if self.worst is None or _worse(v, self.worst):
            self.worst = v

    def to_json(self) -> dict[str, Any]:
        return {"examples": self.examples, "failures": self.failures, "files": list(self.files),
                "seconds": self.seconds, "worst": None if self.worst is None else self.worst.to_json()}


def _worse(v: Verdict, w: Verdict) -> bool:
    return math.isfinite(v.margin) and v.margin < (w.margin if math.isfinite(w.margin) else math.inf)


@dataclass
class CheckReport:
    spec: str
    controller: str
    profile: str
    examples: int
    tallies: dict[str, PropertyTally]
    seconds: float
    budget: int = 0
    workers: int = 1
    seed: int | None = None  # None: derandomized (the ci profile)
    interrupted: bool = False
    #: examples run outside the plan: the shrink's (and any the plan did not foresee)
    shrink_runs: int = 0

    @property
    def holds(self) -> bool:
        return not self.interrupted and all(t.failures == 0 for t in self.tallies.values())

    def to_json(self) -> dict[str, Any]:
        return {"spec": self.spec, "controller": self.controller, "profile": self.profile, "seed": self.seed,
                "examples": self.examples, "budget": self.budget, "workers": self.workers,
                "seconds": self.seconds, "interrupted": self.interrupted, "holds": self.holds,
                "shrink_runs": self.shrink_runs,
                "properties": {name: t.to_json() for name, t in self.tallies.items()}}


class CheckProgress:
    """What :func:`run_check` tells as it goes (every method a no-op here; the CLI draws them)."""

    def planned(self, budget: int, workers: int, horizon: float) -> None:
        """The examples are drawn and about to run on ``workers``; each simulates ``horizon`` s."""

    def tick(self, tick: Tick) -> None:
        """A running example reached a new update."""

    def example(self, outcome: Outcome, done: int, budget: int) -> None:
        """An example finished (``done`` of ``budget``, in the order they finish)."""

    def shrinking(self) -> None:
        """A failure was found; Hypothesis shrinks it (in this process)."""

    def close(self) -> None:
        """The run is over (or interrupted)."""


def spec_scenarios(text: str, source: str, controller: str, threshold: float | None,
                   period: float = 0.01) -> st.SearchStrategy[Scenario]:
    """The examples of ``stlverify check``: the spec with its initial state moved and, if its
    ``[noise]`` bound ``W`` is positive, piecewise-constant noise within ``W`` (module docstring;
    :func:`stlverify.testing.strategies.scenarios_of`, which a user's own suite calls too).

    Parameters
    ----------
    text : str
        The spec as TOML text.
    source : str
        Its name in messages (the file's path), also each scenario's ``source``.
    controller : str
        The trigger rule every scenario runs, one of :data:`stlverify.sim.loop.CONTROLLERS`.
    threshold : float or None
        The threshold of the ``fixed`` rule; ``None`` for the others.
    period : float
        Check period of the periodic rules and of ``sampled``, in seconds.
    """
    from .strategies import scenarios_of

    load_spec_text(text, source)  # bad input is reported before anything is drawn
    return scenarios_of(text, controller=controller, source=source, threshold=threshold, period=period)


def load_spec_text(text: str, source: str) -> Any:
    """Parse and validate a spec from its TOML text (:func:`stlverify.control.spec.loads_spec`).

    Parameters
    ----------
    text : str
        The spec as TOML text.
    source : str
        Its name in error messages (the file's path).
    """
    from ..control.spec import loads_spec

    return loads_spec(text, source=source)


def _phases(spec: Any) -> Any:
    from ..control.assessment import assess

    return assess(spec).phases


def _search(strategy: st.SearchStrategy[Scenario], budget: int, derandomize: bool, seed: int | None,
            body: Callable[[Scenario], None]) -> Callable[[], None]:
    """The check's Hypothesis search over ``strategy``, calling ``body`` on each example.

    One definition for every use, so that the examples drawn depend only on the strategy,
    the budget and the seed: a derandomized search seeds itself from its test function's
    source, which is this ``suite`` whatever ``body`` is.  The search stops generating at
    its first failure (``report_multiple_bugs=False``; otherwise Hypothesis goes on
    generating for 10 s of wall time after it, so what it found would depend on the
    machine's speed).  Hypothesis also ends a shrink after 300 s of wall time; a shrink that
    long stops at a point that depends on the machine.  The draws do not depend on which
    modules are loaded or on the package's literals (:func:`~stlverify.testing.strategies.pinned_draws`,
    which leaves the caller's own Hypothesis tests as it found them),
    so the search draws the plan's examples although the run step imports the rules."""
    from .strategies import pinned_draws

    @settings(max_examples=budget, derandomize=derandomize, deadline=None, database=None,
              suppress_health_check=[HealthCheck.too_slow], print_blob=False, report_multiple_bugs=False,
              phases=[Phase.explicit, Phase.reuse, Phase.generate, Phase.shrink])
    @given(strategy)
    def suite(sc: Scenario) -> None:
        body(sc)

    search = suite if seed is None else hypothesis_seed(seed)(suite)

    def run() -> None:
        with pinned_draws():
            search()

    return run


def plan_examples(path: str, *, controller: str = "etc", threshold: float | None = None, period: float = 0.01,
                  profile: str = "ci", max_examples: int | None = None, seed: int | None = None) -> list[Scenario]:
    """The examples ``run_check`` with the same arguments runs before any shrink (its step 1),
    for studies over the same initial states (``benchmarks/paper_table.py --over-check``).

    The arguments are not checked as :func:`run_check` checks them.

    Parameters
    ----------
    path : str
        The spec file (TOML).
    controller : str
        The trigger rule, one of :data:`stlverify.sim.loop.CONTROLLERS`.
    threshold : float or None
        The threshold of the ``fixed`` rule; ``None`` for the others.
    period : float
        Check period of the periodic rules and of ``sampled``, in seconds.
    profile : {"ci", "dev", "thorough"}
        The example budget (:data:`CHECK_EXAMPLES`); ``"ci"`` draws derandomized.
    max_examples : int, optional
        The number of examples, instead of the profile's.
    seed : int, optional
        The search's seed for ``"dev"`` and ``"thorough"``; the plan of a ``run_check`` of one
        of those is drawn again with the seed that run reported (``None``: a random draw).
    """
    spec = load_spec(path)
    budget = CHECK_EXAMPLES[profile] if max_examples is None else int(max_examples)
    plan: list[Scenario] = []
    _search(spec_scenarios(spec.text, str(path), controller, threshold, period), budget, profile == "ci", seed,
            plan.append)()
    return plan


def run_check(path: str, *, controller: str | None = None, threshold: float | None = None, period: float = 0.01,
              profile: str = "ci", max_examples: int | None = None, properties: tuple[str, ...] | None = None,
              store: str | Path = "counterexamples", workers: int = 1, engine: Engine | None = None,
              seed: int | None = None, progress: CheckProgress | None = None) -> CheckReport:
    """Run the spec's suite; see the module docstring.

    The run has three steps, so that where the examples run does not change what is found:

    1. *plan*: Hypothesis draws the ``budget`` examples of its generation phase with a test
       that only records them (which examples a passing search draws does not depend on
       what the test does with them);
    2. *run*: the planned examples run on ``engine`` (default: ``workers`` local processes;
       one runs them here); once one fails, the later ones that have not started are
       skipped, as a sequential search would stop there;
    3. *search*: the same Hypothesis search runs again, here, with every planned example's
       outcome looked up instead of rerun; it reaches the first failure, if any, and shrinks
       it (shrink steps run here, one after another).

    The report, the stored case and the shrunk minimum are therefore the same for every
    number of workers and every engine.  Ctrl-C (``KeyboardInterrupt``) returns the report of
    the examples finished so far, ``interrupted``, and stores the failure found so far (the
    shrink's smallest, or the unshrunk example if the shrink had not started).

    Parameters
    ----------
    path : str
        The spec file (TOML).
    controller : str, optional
        The trigger rule, one of :data:`stlverify.sim.loop.CONTROLLERS`; ``None``: ``"etc"``.
    threshold : float or None
        The threshold of the ``fixed`` rule (required by it); ``None`` for the others.
    period : float
        Check period of the periodic rules and of ``sampled``, in seconds.
    profile : {"ci", "dev", "thorough"}
        The example budget (:data:`CHECK_EXAMPLES`); ``"ci"`` is derandomized, the others
        are seeded.
    max_examples : int, optional
        The number of examples, instead of the profile's.
    properties : tuple of str, optional
        The checks to judge (keys of :data:`stlverify.testing.verdicts.CHECKS`); ``None``:
        all of them.
    store : str or Path
        The counterexample store: a failure is written to
        ``<store>/check-<check>/<hash>.json``.
    workers : int
        Local processes the examples run on when no ``engine`` is given; 1 runs them here.
    engine : Engine, optional
        Where the examples run instead (e.g. a :class:`~stlverify.testing.campaign.DaskCluster`);
        the caller closes it.
    seed : int, optional
        The search's seed for ``"dev"`` and ``"thorough"`` (``None``: a random one, given in
        the report); the ``"ci"`` profile takes none.
    progress : CheckProgress, optional
        Told of the run as it goes; ``None``: nothing is told.

    Raises
    ------
    ParameterError
        For an unknown controller, profile or property, a count below 1, or a seed with
        ``"ci"``, before any run.
    StlVerifyError
        For a spec that does not load or a ``fixed`` rule without a threshold, also before
        any run.
    """
    spec = load_spec(path)  # bad input stops here with the loader's message
    ctl, budget, names = _checked(spec, controller, threshold, period, profile, max_examples, properties, workers,
                                  engine)
    horizon = _phases(spec)[-1].end  # assumptions and funnel design checked once, with their own messages
    derandomize = profile == "ci"
    if derandomize and seed is not None:
        raise ParameterError("seed", seed, "the ci profile is derandomized (its examples are fixed); a seed applies "
                             "to the dev and thorough profiles")
    if not derandomize and seed is None:
        seed = int(np.random.SeedSequence().entropy % 2**32)  # printed, so the run can be repeated
    progress = progress or CheckProgress()
    started = time.perf_counter()
    search = _Search(names, budget)
    suite = _search(spec_scenarios(spec.text, str(path), ctl, threshold, period), budget, derandomize, seed,
                    search.body)
    run_engine = engine or (InProcess() if workers == 1 else LocalPool(workers))
    interrupted, flaky = False, False
    try:
        flaky = search.run(suite, run_engine, progress, horizon)
    except KeyboardInterrupt:
        interrupted = True
        search.stop_at_the_interrupt()
    finally:
        if engine is None:
            run_engine.close()
    tallies = search.tallies()
    if search.failure is not None:
        sc, bad = search.failure
        how = "; interrupted before the shrink ended" if interrupted else ""
        path_w, _ = write_case(Case(f"check-{bad.check}", sc, bad, flaky=flaky,
                                    note=f"found by stlverify check {path} --controller {ctl}{how}"), store)
        tallies[bad.check].files.append(str(path_w))
    return CheckReport(str(path), ctl, profile, len(search.seen), tallies, time.perf_counter() - started,
                       budget=budget, workers=run_engine.workers, seed=seed, interrupted=interrupted,
                       shrink_runs=search.shrink_runs)


def _checked(spec: Any, controller: str | None, threshold: float | None, period: float, profile: str,
             max_examples: int | None, properties: tuple[str, ...] | None, workers: int,
             engine: Engine | None) -> tuple[str, int, tuple[str, ...]]:
    """The arguments of :func:`run_check`, checked before anything runs: the controller's
    name, the example budget and the properties to judge."""
    from ..sim.loop import CONTROLLERS, controller_named

    ctl = check_choice("controller", controller or "etc", CONTROLLERS)
    controller_named(ctl, threshold=threshold, period=period)  # a missing --threshold is bad input, before any run
    check_choice("profile", profile, CHECK_EXAMPLES)
    budget = CHECK_EXAMPLES[profile] if max_examples is None else check_count("max_examples", max_examples)
    if engine is None:
        check_count("workers", workers)
    names = tuple(properties) if properties else tuple(CHECKS)
    unknown = [p for p in names if p not in CHECKS]
    if unknown:
        raise ParameterError("properties", unknown, f"expected one of {', '.join(CHECKS)}")
    return ctl, budget, names


class _Search:
    """The state of a check's three steps (module docstring): the planned examples, their
    outcomes once run, the examples the search met before its first failure, that failure."""

    def __init__(self, names: tuple[str, ...], budget: int) -> None:
        self.names, self.budget = names, budget
        self.plan: list[Scenario] = []
        self.outcomes: dict[str, Outcome] = {}
        self.seen: list[tuple[Scenario, Outcome]] = []
        self.failure: tuple[Scenario, Verdict] | None = None
        self.planning = True
        self.shrink_runs = 0
        # one exception type per check: Hypothesis tells failures apart by their type and place,
        # so the shrink keeps to the check that failed first instead of sliding to another one
        self.failed_as = {c: type(f"Failed_{c}", (PropertyFailure,), {}) for c in names}

    def body(self, sc: Scenario) -> None:
        """The Hypothesis test: records the plan, then looks each example's outcome up (runs
        it here if the shrink made it new) and fails on its first failed check."""
        if self.planning:
            self.plan.append(sc)
            return
        out = self.outcomes.get(sc.dumps())
        if out is None:
            self.shrink_runs += 1
            out = evaluate(-1, sc, self.names)
        if self.failure is None and len(self.seen) < self.budget:
            self.seen.append((sc, out))
        bad = next((v for v in out.verdicts if not v.holds), None)
        if bad is not None:
            self.failure = (sc, bad)
            raise self.failed_as[bad.check](bad.check, sc, bad)

    def run(self, suite: Callable[[], None], engine: Engine, progress: CheckProgress, horizon: float) -> bool:
        """1. plan, 2. run the plan on ``engine``, 3. search and shrink; returns whether the
        failure was flaky (did not reproduce on Hypothesis's final replay)."""
        suite()  # 1. plan
        self.planning = False
        progress.planned(len(self.plan), engine.workers, horizon)
        first_bad = [math.inf]
        done = 0
        for out in engine.run(list(enumerate(self.plan)), self.names, on_tick=progress.tick,
                              stop=lambda i: i > first_bad[0]):  # 2. run
            self.outcomes[self.plan[out.index].dumps()] = out
            done += 1
            progress.example(out, done, len(self.plan))
            if not all(v.holds for v in out.verdicts):
                first_bad[0] = min(first_bad[0], out.index)
        if math.isfinite(first_bad[0]):
            progress.shrinking()
        try:
            suite()  # 3. search (and shrink)
        except PropertyFailure:
            pass
        except (Flaky, FlakyFailure):  # the failure did not reproduce on its final replay
            if self.failure is None:
                raise
            return True
        return False

    def stop_at_the_interrupt(self) -> None:
        """After Ctrl-C before the search: the finished examples, in plan order, up to the first failure."""
        if self.seen:
            return
        for sc in self.plan:
            out = self.outcomes.get(sc.dumps())
            if out is None:
                continue
            self.seen.append((sc, out))
            bad = next((v for v in out.verdicts if not v.holds), None)
            if bad is not None:
                self.failure = (sc, bad)
                break

    def tallies(self) -> dict[str, PropertyTally]:
        out = {p: PropertyTally() for p in self.names}
        for _, outcome in self.seen:
            for v in outcome.verdicts:
                out[v.check].add(v, outcome.seconds)
        return out
