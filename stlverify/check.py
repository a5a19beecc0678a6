"""``stlverify check SPEC``: the property suite of one spec file.

Hypothesis draws initial states around the spec's (each coordinate moved by up to
``X0_SPREAD`` of its magnitude, at least ``X0_SPREAD`` absolute) and, if the spec's
``[noise]`` has a bound ``W > 0``, piecewise-constant noise with that bound (knots shrink
toward none and values toward zero; noise above ``W`` would void the certified ``tau_i``,
so it is not drawn).  Each example is one closed-loop run of the whole task, judged by
every selected check of :mod:`stlverify.verdicts`; the first failed check is the one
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
from hypothesis import HealthCheck, Phase, given, settings, strategies as st

from .errors import StlVerifyError
from .scenario import Scenario
from .spec import load_spec
from .store import Case, write_case
from .verdicts import CHECKS, Verdict, judge

__all__ = ["CHECK_EXAMPLES", "X0_SPREAD", "CheckReport", "PropertyTally", "run_check", "spec_scenarios"]

#: examples per profile: each is a full closed-loop run of the spec
CHECK_EXAMPLES = {"ci": 10, "dev": 25, "thorough": 500}
X0_SPREAD = 0.02


@dataclass
class PropertyTally:
    examples: int = 0
    failures: int = 0
    files: list[str] = field(default_factory=list)
    seconds: float = 0.0
    worst: Verdict | None = None


@dataclass
class CheckReport:
    spec: str
    controller: str
    profile: str
    examples: int
    tallies: dict[str, PropertyTally]
    seconds: float

    @property
    def holds(self) -> bool:
        return all(t.failures == 0 for t in self.tallies.values())


def spec_scenarios(text: str, source: str, controller: str, threshold: float | None,
                   period: float = 0.01) -> st.SearchStrategy[Scenario]:
    spec = load_spec_text(text, source)
    n = spec.space.dim
    x0 = spec.x0
    horizon = max(p.end for p in _phases(spec))
    w = float(spec.noise.bound)
    spread = X0_SPREAD * np.maximum(np.abs(x0), 1.0)

    @st.composite
    def draw_one(draw: st.DrawFn) -> Scenario:
        offs = np.array(draw(st.lists(st.floats(-1.0, 1.0), min_size=n, max_size=n)))
        times: tuple[float, ...] = ()
        values: tuple[tuple[float, ...], ...] = ()
        if w > 0:
            k = draw(st.integers(0, 6))
            cuts = sorted(set(draw(st.lists(st.floats(0.0, 1.0), min_size=k, max_size=k))))
            times = tuple(float(c * horizon) for c in cuts)
            values = tuple(tuple(float(v) for v in np.array(draw(st.lists(st.floats(-1.0, 1.0), min_size=n, max_size=n))) * w)
                           for _ in times)
        return Scenario(text, controller, threshold, w, times, values, source=source,
                        x0=tuple(float(v) for v in x0 + offs * spread), period=period)

    return draw_one()


def load_spec_text(text: str, source: str) -> Any:
    from .spec import loads_spec

    return loads_spec(text, source=source)


def _phases(spec: Any) -> Any:
    from .assess import assess

    return assess(spec).phases


def run_check(path: str, *, controller: str | None = None, threshold: float | None = None, period: float = 0.01,
              profile: str = "ci",
              max_examples: int | None = None, properties: tuple[str, ...] | None = None,
              store: str | Path = "counterexamples",
              progress: Callable[[int, int, list[Verdict], float], None] | None = None) -> CheckReport:
    """Run the spec's suite; see the module docstring."""
    from .simulate import CONTROLLERS, controller_named

    spec = load_spec(path)  # bad input stops here with the loader's message
    text = spec.text
    ctl = controller or "etc"
    if ctl not in CONTROLLERS:
        raise StlVerifyError(f"--controller {ctl}: expected one of {', '.join(CONTROLLERS)}")
    controller_named(ctl, threshold=threshold, period=period)  # a missing --threshold is bad input, before any run
    if profile not in CHECK_EXAMPLES:
        raise StlVerifyError(f"--profile {profile}: expected one of {', '.join(CHECK_EXAMPLES)}")
    budget = CHECK_EXAMPLES[profile] if max_examples is None else int(max_examples)
    if budget < 1:
        raise StlVerifyError(f"--max-examples {max_examples}: expected at least 1")
    names = tuple(properties) if properties else tuple(CHECKS)
    unknown = [p for p in names if p not in CHECKS]
    if unknown:
        raise StlVerifyError(f"--property {', '.join(unknown)}: expected one of {', '.join(CHECKS)}")
    _phases(spec)  # assumptions and funnel design checked once, with their own messages
    tallies = {p: PropertyTally() for p in names}
    started = time.perf_counter()
    count = [0]
    final: dict[str, Any] = {}

    class _Failed(AssertionError):
        pass

    strategy = spec_scenarios(text, str(path), ctl, threshold, period)

    @settings(max_examples=budget, derandomize=(profile == "ci"), deadline=None, database=None,
              suppress_health_check=[HealthCheck.too_slow],
              phases=[Phase.explicit, Phase.reuse, Phase.generate, Phase.shrink], print_blob=False)
    @given(strategy)
    def suite(sc: Scenario) -> None:
        t0 = time.perf_counter()
        spec_i, tr = sc.run()
        verdicts = judge(tr, spec_i, names)
        dt = time.perf_counter() - t0
        shrinking = count[0] >= budget or final.get("failed")
        if not shrinking:
            count[0] += 1
            for v in verdicts:
                t = tallies[v.check]
                t.examples += 1
                t.seconds += dt
                if not v.holds:
                    t.failures += 1
                if t.worst is None or (math.isfinite(v.margin) and v.margin < (t.worst.margin if math.isfinite(t.worst.margin) else math.inf)):
                    t.worst = v
            if progress is not None:
                progress(count[0], budget, verdicts, time.perf_counter() - started)
        bad = next((v for v in verdicts if not v.holds), None)
        if bad is not None:
            final["failed"] = True
            final["case"] = (sc, bad)
            raise _Failed(bad.message)

    flaky = False
    try:
        suite()
    except _Failed:
        pass
    except Exception:  # Hypothesis's flaky-failure report: the failure did not reproduce
        if "case" not in final:
            raise
        flaky = True
    if "case" in final:
        sc, bad = final["case"]
        prop = f"check-{bad.check}"
        path_w, _ = write_case(Case(prop, sc, bad.to_json(), flaky=flaky,
                                    note=f"found by stlverify check {path} --controller {ctl}"), store)
        tallies[bad.check].files.append(str(path_w))
    return CheckReport(str(path), ctl, profile, count[0], tallies, time.perf_counter() - started)
