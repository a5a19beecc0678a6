"""The live view of ``stlverify check`` on a terminal, drawn with rich.

One line per running example (phase, simulated time against the task's horizon, updates,
elapsed, an estimate of what is left) under a header with the examples done and an
estimate for the whole run; a finished example leaves one permanent line with its
verdicts.  :func:`check_progress` gives the plain :class:`~stlverify.testing.runner.CheckProgress`
(silent) when stderr is not a terminal, so piped output and CI logs get only the report.
"""

from __future__ import annotations

import sys
import time
from typing import Any

from .testing.campaign import Outcome, Tick
from .testing.runner import CheckProgress

__all__ = ["LiveProgress", "check_progress", "eta"]


def eta(elapsed: float, t: float, start: float, horizon: float) -> float | None:
    """Seconds left for an example at simulated time ``t`` of ``[start, horizon]`` after
    ``elapsed`` seconds, at its rate so far (None before it has moved).

    Parameters
    ----------
    elapsed : float
        Wall time the example has run, in seconds.
    t : float
        The simulated time it has reached, in seconds.
    start, horizon : float
        The simulated times its run starts and ends at, in seconds (``None`` is returned if
        ``horizon <= start``).
    """
    done = t - start
    if done <= 0 or horizon <= start:
        return None
    return elapsed * max(horizon - t, 0.0) / done


class LiveProgress(CheckProgress):
    """The live view: a :class:`~stlverify.testing.runner.CheckProgress` that draws the running
    examples on stderr with rich and prints a line for each finished one.

    Parameters
    ----------
    title : str
        The header's first words (``check SPEC``).
    """

    def __init__(self, title: str) -> None:
        from rich.console import Console
        from rich.live import Live

        self.console = Console(stderr=True)
        self.title = title
        self.running: dict[int, Tick] = {}
        self.done, self.budget, self.workers, self.horizon = 0, 0, 1, 0.0
        self.started = time.perf_counter()
        self.example_seconds: list[float] = []
        self.note = ""
        self.live = Live(self._render(), console=self.console, refresh_per_second=4, transient=True)
        self.live.start()

    # -- CheckProgress -------------------------------------------------------------------
    def planned(self, budget: int, workers: int, horizon: float) -> None:
        self.budget, self.workers, self.horizon = budget, workers, horizon
        self._update()

    def tick(self, tick: Tick) -> None:
        self.running[tick.index] = tick
        self._update()

    def example(self, outcome: Outcome, done: int, budget: int) -> None:
        self.running.pop(outcome.index, None)
        self.done = done
        self.example_seconds.append(outcome.seconds)
        marks = "  ".join(f"{v.check} {'ok' if v.holds else '[bold red]FAIL[/]'}" for v in outcome.verdicts)
        self.console.print(f"  example {outcome.index + 1:>3}  {marks}  ({outcome.seconds:.1f} s)", highlight=False)
        self._update()

    def shrinking(self) -> None:
        self.running.clear()
        self.note = "a property failed: shrinking the failure to a minimal case"
        self._update()

    def close(self) -> None:
        self.live.stop()

    # -- drawing -------------------------------------------------------------------------
    def _update(self) -> None:
        self.live.update(self._render())

    def _render(self) -> Any:
        from rich.table import Table

        elapsed = time.perf_counter() - self.started
        head = f"{self.title}  {self.done}/{self.budget or '?'} examples  {elapsed:.1f} s"
        if self.example_seconds and self.budget > self.done:
            mean = sum(self.example_seconds) / len(self.example_seconds)
            head += f"  (about {mean * (self.budget - self.done) / max(self.workers, 1):.0f} s left)"
        table = Table.grid(padding=(0, 2))
        table.add_row(head)
        for i, t in sorted(self.running.items()):
            left = eta(t.elapsed, t.t, 0.0, self.horizon)
            table.add_row(f"  example {i + 1:>3}  phase {t.phase}  t = {t.t:7.2f} / {self.horizon:g} s  "
                          f"{t.updates} updates  {t.elapsed:5.1f} s" + ("" if left is None else f"  ~{left:.1f} s left"))
        if self.note:
            table.add_row(f"  {self.note}")
        return table


def check_progress(title: str, enabled: bool) -> CheckProgress:
    """The live view on a terminal, silence otherwise.

    Parameters
    ----------
    title : str
        The live view's header (``check SPEC``).
    enabled : bool
        Draw the live view if stderr is a terminal; ``False``: silence (``--quiet``).
    """
    if enabled and sys.stderr.isatty():
        return LiveProgress(title)
    return CheckProgress()
