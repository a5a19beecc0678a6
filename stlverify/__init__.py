"""stlverify: verification and property testing of event-triggered STL controllers.

The public surface is re-exported here; submodules hold the implementation.
"""

from .assess import Assessment, assess
from .convex import rho_opt, superlevel_bounds
from .errors import (
    AssumptionError, FragmentError, FunnelError, ParseError, PlantError, SpecError, StlVerifyError, TraceError,
)
from .formula import (
    AffineExpr, Always, And, Bounds, Component, Eventually, Formula, Not, Or, StateSpace, Term, TrueFormula, Until,
)
from .funnel import Funnel, FunnelChoices, design
from .intervals import Interval
from .parser import parse
from .plants import LinearDrift, Omnidirectional, Plant, SingleIntegrator, Stack, Unicycle, check_assumption1
from .predicates import Affine, Ball, Band, Predicate, SquaredBall
from .semantics import Signal, SoftMin, robustness
from .spec import Spec, load_spec, loads_spec
from .task import Phase, Task, classify
from .trace_io import read_csv_trace

__version__ = "0.1.0"

__all__ = [
    "Affine", "AffineExpr", "Always", "And", "Assessment", "AssumptionError", "Ball", "Band", "Bounds",
    "Component", "Eventually", "Formula", "FragmentError", "Funnel", "FunnelChoices", "FunnelError", "Interval",
    "LinearDrift", "Not", "Omnidirectional", "Or", "ParseError", "Phase", "Plant", "PlantError", "Predicate",
    "Signal", "SingleIntegrator", "SoftMin", "Spec", "SpecError", "SquaredBall", "Stack", "StateSpace",
    "StlVerifyError", "Task", "Term", "TraceError", "TrueFormula", "Unicycle", "Until", "assess",
    "check_assumption1", "classify", "design", "load_spec", "loads_spec", "parse", "read_csv_trace",
    "rho_opt", "robustness", "superlevel_bounds",
]
