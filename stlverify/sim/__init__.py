"""The closed loop: trigger rules, noise, runs of a phase and of a task with every trigger located
in time, and the sampled trace of a run.
"""

from __future__ import annotations

from .diagnosis import STIFF_EDGE_GAP, cap_diagnosis, demand, edge_gap, exit_diagnosis
from .loop import CONTROLLERS, FLOWS, PhaseRun, Segment, TaskRun, controller_named, run_phase, run_task, simulate
from .outcomes import LOCATE_ULPS, REFINE_REL, HoldEnd, RunStatus
from .noise import Noise, PiecewiseConstant, Sinusoids, WorstCase, ZeroNoise, noise_from_spec
from .rules import (AgentHolds, BoxClaim, CONTROLLERS, Claim, Condition, Continuous, DEFAULT_CONTROLLER, Direct, FirstOrder, FixedThreshold, Hold,
    PERIOD, PerAgent, Periodic, Refused, Sampled, Threshold, TriggerRule, controller_named)
from .traces import (EPS_SATURATION, EVENT_TIME_RTOL, PhaseSummary, PhaseTrace, Robustness, Summary, Trace,
    event_slack, summary, trace)
from ..core.surface import check_exports

__all__ = [
    "AgentHolds", "BoxClaim", "CONTROLLERS", "Claim", "Condition", "Continuous", "DEFAULT_CONTROLLER", "Direct", "EPS_SATURATION",
    "EVENT_TIME_RTOL", "FLOWS", "FirstOrder", "FixedThreshold", "Hold", "HoldEnd", "LOCATE_ULPS", "Noise", "PERIOD",
    "PerAgent", "Periodic", "PhaseRun", "PhaseSummary", "PhaseTrace", "PiecewiseConstant", "REFINE_REL", "Refused", "Robustness",
    "RunStatus", "STIFF_EDGE_GAP", "Sampled", "Segment", "Sinusoids", "Summary", "TaskRun", "Threshold", "Trace", "TriggerRule",
    "WorstCase", "ZeroNoise", "cap_diagnosis", "controller_named", "demand", "edge_gap", "event_slack", "exit_diagnosis",
    "noise_from_spec", "run_phase", "run_task", "simulate", "summary", "trace",
]

check_exports(__name__, __all__, ('diagnosis', 'loop', 'noise', 'outcomes', 'rules', 'traces'))
