"""The task classes of the paper's fragment, eq. (3): phi, theta_s1 and theta_s2.

:func:`classify` turns a formula into a :class:`Task`: a sequence of phases, each one
``F[a,b] psi`` or ``G[a,b] psi`` with a non-temporal ``psi``, that the hybrid strategy
runs one after another.  Anything else raises :class:`~stlverify.core.errors.FragmentError`
saying which rule it breaks.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from ..core.errors import FragmentError
from .formula import BRIEF_LIMIT, Always, And, Bounds, Eventually, Formula, TrueFormula
from .semantics import leaves

__all__ = ["Phase", "Task", "classify"]


@dataclass(frozen=True, slots=True)
class Phase:
    """One temporal operator of the task.

    ``bounds`` are as written; for theta_s2 (``nested``) they count from the previous
    phase's ``t_star``, otherwise from time 0.
    """

    op: Literal["F", "G"]
    bounds: Bounds
    psi: Formula
    nested: bool = False

    def window(self, previous_t_star: float) -> tuple[float, float]:
        """The phase's interval in absolute time."""
        shift = previous_t_star if self.nested else 0.0
        return self.bounds.a + shift, self.bounds.b + shift

    def __str__(self) -> str:
        return f"{self.op}{self.bounds} {self.psi._text(4)}"

    def brief(self, limit: int = BRIEF_LIMIT) -> str:
        """As :meth:`Formula.brief`: the phase's text, shortened for messages."""
        text = str(self)
        if len(text) <= limit:
            return text
        return f"{self.op}{self.bounds} ({self.psi.brief(limit)})"


@dataclass(frozen=True, slots=True)
class Task:
    formula: Formula
    kind: Literal["phi", "theta_s1", "theta_s2"]
    phases: tuple[Phase, ...]


def _phi(f: Formula) -> Phase | None:
    if isinstance(f, (Eventually, Always)) and not f.child.is_temporal:
        leaves(f.child)  # raises if psi is outside the fragment
        return Phase("F" if isinstance(f, Eventually) else "G", f.bounds, f.child)
    return None


def _nested(f: Formula) -> list[Phase] | None:
    """``F[c,d](psi & F[...](...))`` chains, outermost first."""
    if not isinstance(f, Eventually):
        return None
    body = f.child
    if not body.is_temporal:
        leaves(body)
        return [Phase("F", f.bounds, body, nested=True)]
    parts = body.args if isinstance(body, And) else (body,)
    temporal = [p for p in parts if p.is_temporal]
    if len(temporal) != 1:
        return None
    rest = [p for p in parts if not p.is_temporal]
    psi: Formula = TrueFormula() if not rest else rest[0] if len(rest) == 1 else And(tuple(rest))
    if rest:
        leaves(psi)
    inner = _nested(temporal[0])
    if inner is None:
        return None
    return [Phase("F", f.bounds, psi, nested=True)] + inner


def classify(formula: Formula) -> Task:
    """The task class and phases of ``formula``, or a :class:`FragmentError`.

    Parameters
    ----------
    formula : Formula
        The specification: ``F[a,b] psi`` or ``G[a,b] psi`` (``phi``), a conjunction of such
        operators with disjoint intervals (``theta_s1``), or a chain
        ``F[c1,d1](psi1 & F[c2,d2](...))`` (``theta_s2``), each ``psi`` non-temporal.

    Returns
    -------
    Task
        The formula, its class, and its phases in the order they run (for ``theta_s1``
        sorted by interval, for ``theta_s2`` outermost first).

    Raises
    ------
    FragmentError
        If ``formula`` has no temporal operator, its intervals overlap (``theta_s1``), a
        ``psi`` is outside the fragment (see :func:`~stlverify.logic.semantics.leaves`),
        or it has any other shape.
    """
    if not formula.is_temporal:
        leaves(formula)
        raise FragmentError(
            f"'{formula}' has no temporal operator: a task is F[a,b] psi, G[a,b] psi, a conjunction of them "
            "(theta_s1) or a nested F[c,d](psi & F[...](...)) (theta_s2)")
    single = _phi(formula)
    if single is not None:
        return Task(formula, "phi", (single,))
    if isinstance(formula, And) and all(a.is_temporal for a in formula.args):
        phases = [_phi(a) for a in formula.args]
        if all(p is not None for p in phases):
            ordered = sorted((p for p in phases if p is not None), key=lambda p: (p.bounds.a, p.bounds.b))
            for prev, nxt in zip(ordered, ordered[1:]):
                if prev.bounds.b > nxt.bounds.a:
                    raise FragmentError(
                        f"'{prev}' and '{nxt}' overlap in time: theta_s1 needs b_k <= a_(k+1) "
                        f"({prev.bounds.b:g} > {nxt.bounds.a:g}); merge them into one psi or separate the intervals")
            return Task(formula, "theta_s1", tuple(ordered))
    chain = _nested(formula)
    if chain is not None and len(chain) > 1:
        last = chain[-1]
        return Task(formula, "theta_s2", tuple(chain[:-1]) + (last,))
    raise FragmentError(
        f"'{formula}' is outside the control fragment (paper eq. (3)): use F[a,b] psi or G[a,b] psi with a "
        "non-temporal psi, a conjunction of such operators with disjoint intervals (theta_s1), or "
        "F[c1,d1](psi1 & F[c2,d2](psi2 & ...)) (theta_s2); other formulas can still be monitored")
