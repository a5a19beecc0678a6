"""stlverify: verification and property testing of event-triggered STL controllers.

The public surface is re-exported here; the subpackages hold the implementation, one layer
each, every layer importing only from the layers before it:

* :mod:`stlverify.core`: the error tree and interval arithmetic;
* :mod:`stlverify.symbolic`: a user's expressions as exact trees, their derivatives, and the
  compiled point and interval code generated from them;
* :mod:`stlverify.logic`: formulas, predicates, the parser, robust semantics, tasks;
* :mod:`stlverify.control`: plants, gains, funnels, convex programs, specs, the law;
* :mod:`stlverify.certificate`: certified Lipschitz bounds, ``delta_i`` and the Zeno bound;
* :mod:`stlverify.sim`: trigger rules and the closed loop, and the trace of a run;
* :mod:`stlverify.testing`: verdicts, scenarios, the counterexample store, capture and replay;
* :mod:`stlverify.cli`, :mod:`stlverify.live`, :mod:`stlverify.plots`: the command line.

The pipeline's entry points are here too: ``assess(spec)`` -> ``phase_law`` ->
``certify`` / ``certify_path`` -> ``simulate`` -> :class:`Trace` -> ``judge``.
"""

from .certificate.path import certify_path
from .certificate.threshold import certify
from .control.assessment import Assessment, assess
from .control.convex import rho_opt, superlevel_bounds
from .control.funnel import Funnel, FunnelChoices, design
from .control.law import PhaseLaw, phase_law
from .control.plants import LinearDrift, Omnidirectional, Plant, SingleIntegrator, Stack, Unicycle, check_assumption1
from .control.spec import Spec, load_spec, loads_spec
from .core.errors import (
    AssumptionError, CaseError, CertificationError, DomainError, FragmentError, FunnelError, OutsideFunnelError, ParameterError,
    ParseError, PlantCheckFailure, PlantError, PropertyFailure, RefusalReason, ScenarioError, SpecError, StlVerifyError, TraceError,
)
from .core.intervals import Interval
from .core.version import __version__
from .logic.formula import (
    AffineExpr, Always, And, Bounds, Component, Eventually, Formula, Not, Or, StateSpace, Term, TrueFormula, Until,
)
from .logic.parser import parse
from .logic.predicates import Affine, Ball, Band, Predicate, SquaredBall
from .logic.semantics import Signal, SoftMin, robustness
from .logic.task import Phase, Task, classify
from .logic.trace_io import read_csv_trace
from .sim.loop import controller_named, simulate
from .sim.traces import Trace
from .testing.verdicts import judge

__all__ = [
    "Affine", "AffineExpr", "Always", "And", "Assessment", "AssumptionError", "Ball", "Band", "Bounds", "CaseError",
    "CertificationError", "Component", "DomainError", "Eventually", "Formula", "FragmentError", "Funnel",
    "FunnelChoices", "FunnelError", "Interval", "LinearDrift", "Not", "Omnidirectional", "Or", "OutsideFunnelError",
    "ParameterError", "ParseError", "Phase", "PhaseLaw", "Plant", "PlantCheckFailure", "PlantError", "Predicate",
    "PropertyFailure", "RefusalReason", "ScenarioError", "Signal", "SingleIntegrator", "SoftMin", "Spec",
    "SpecError", "SquaredBall", "Stack", "StateSpace", "StlVerifyError", "Task", "Term", "Trace", "TraceError",
    "TrueFormula", "Unicycle", "Until", "assess", "certify", "certify_path", "check_assumption1", "classify",
    "controller_named", "design", "judge", "load_spec", "loads_spec", "parse", "phase_law", "read_csv_trace",
    "rho_opt", "robustness", "simulate", "superlevel_bounds",
]
