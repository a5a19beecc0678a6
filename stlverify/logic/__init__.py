"""The specification language: formulas, predicates, the parser, exact and smooth robust semantics,
tasks and their phases, and monitored trace files.
"""

from __future__ import annotations

from .formula import (AffineExpr, Always, And, Bounds, Component, Eventually, Formula, Not, Or, StateSpace, Temporal,
    Term, TrueFormula, Until, format_number, horizon)
from .parser import parse, parse_expression
from .predicates import Affine, Ball, Band, Enclosure, ExprPredicate, Predicate, Selection, SquaredBall
from .semantics import Signal, SoftMin, leaves, robustness, time_tolerance
from .task import Phase, Task, classify
from .trace_io import read_csv_trace
from ..core.surface import check_exports

__all__ = [
    "Affine", "AffineExpr", "Always", "And", "Ball", "Band", "Bounds", "Component", "Enclosure", "Eventually",
    "ExprPredicate", "Formula", "Not", "Or", "Phase", "Predicate", "Selection", "Signal", "SoftMin", "SquaredBall",
    "StateSpace", "Task", "Temporal", "Term", "TrueFormula", "Until", "classify", "format_number", "horizon",
    "leaves", "parse", "parse_expression", "read_csv_trace", "robustness", "time_tolerance",
]

check_exports(__name__, __all__, ('formula', 'parser', 'predicates', 'semantics', 'task', 'trace_io'))
