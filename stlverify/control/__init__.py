"""The control design: plant models, gains, funnels, the convex programs for rho_opt and
Assumption 4.2, spec files, their assessment, and the funnel law ``u = -eps K g^T grad rho``.
"""

from __future__ import annotations

from .assessment import Assessment, PhaseReport, assess, check_domains, control_formula, control_psi, smooth_equivalent
from .concavity import (BRANCH_BOXES, HESSIAN_BOXES, Bound, Concavity, Proof, dcp_form, hessian_nsd, prove_concave,
    rho_bound)
from .convex import MUS, rho_opt, superlevel_bounds, superlevel_unbounded
from .optimum import Optimum
from .funnel import AUTO, Design, Funnel, FunnelChoices, design
from .gain import EPS_FOLLOW, Balanced, balanced_gain, follow_factor, gain_json, gain_matrix, gain_text
from .law import PhaseLaw, phase_law
from .plants import LinearDrift, Omnidirectional, Plant, SingleIntegrator, Stack, Unicycle, check_assumption1
from .expression_plant import ExpressionPlant
from .spec import ControllerSpec, NoiseSpec, Spec, load_spec, loads_spec
from ..core.surface import check_exports

__all__ = [
    "AUTO", "Assessment", "BRANCH_BOXES", "Balanced", "Bound", "Concavity", "ControllerSpec", "Design", "EPS_FOLLOW",
    "ExpressionPlant",
    "Funnel", "FunnelChoices", "HESSIAN_BOXES", "LinearDrift",
    "MUS", "NoiseSpec", "Omnidirectional", "Optimum", "PhaseLaw", "PhaseReport", "Plant", "Proof", "SingleIntegrator",
    "Spec", "Stack", "Unicycle", "assess", "balanced_gain", "check_assumption1", "check_domains", "control_formula",
    "control_psi", "dcp_form", "design", "follow_factor", "gain_json", "gain_matrix", "gain_text", "hessian_nsd", "load_spec",
    "loads_spec", "phase_law", "prove_concave", "rho_bound", "rho_opt", "smooth_equivalent", "superlevel_bounds",
    "superlevel_unbounded",
]

check_exports(__name__, __all__, ('assessment', 'concavity', 'convex', 'expression_plant', 'funnel', 'gain', 'law',
                                  'optimum', 'plants', 'spec'))
