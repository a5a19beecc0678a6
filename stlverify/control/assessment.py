"""What ``stlverify spec`` reports: the task, Assumptions 1 to 4, rho_opt and the funnels.

:func:`assess` runs the paper's checks on a validated :class:`~stlverify.control.spec.Spec` and
returns an :class:`Assessment`; a failed assumption or funnel condition raises the
matching error (:class:`~stlverify.core.errors.PlantError` for Assumption 1,
:class:`~stlverify.core.errors.AssumptionError` for 3 and 4, :class:`~stlverify.core.errors.FunnelError`
for conditions (6) to (11)).  Non-C^1 predicates are not an error: they are flagged, and
the rho_opt of their smooth equivalent is reported beside the one as written.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from .concavity import Bound, Concavity, prove_concave, rho_bound
from .convex import rho_opt, superlevel_bounds, superlevel_unbounded
from ..core.errors import AssumptionError, DomainError
from ..logic.formula import And, Formula, Not, Or, Temporal, Until
from .funnel import Design, design
from .gain import gain_json
from .plants import Plant, Stack, check_assumption1
from .expression_plant import ExpressionPlant
from ..logic.predicates import Band, ExprPredicate, Predicate
from ..logic.semantics import SoftMin, leaves
from .spec import Spec
from ..logic.task import Phase

__all__ = ["Assessment", "PhaseReport", "assess", "check_domains", "control_psi", "control_formula", "smooth_equivalent"]


def smooth_equivalent(psi: Formula, *, bands_only: bool = False) -> Formula:
    """psi with every non-C^1 predicate replaced by its smooth equivalent.

    ``bands_only``: replace only the bands, by their two half-planes.  That keeps the exact
    robustness (``r - |a| = min(r - a, r + a)``) and moves only the smooth one; balls keep
    their norm (their one kink is at the centre).

    Parameters
    ----------
    psi : Formula
        A non-temporal formula of the control fragment (flattened by
        :func:`~stlverify.logic.semantics.leaves`, which raises ``FragmentError`` otherwise).
    bands_only : bool
        If true, replace only the bands (each by its two half-planes); if false, replace every
        predicate by its ``smooth_equivalent()`` (a ball by a squared ball, a band by its two
        half-planes; C^1 predicates stay as they are).

    Returns
    -------
    Formula
        The one predicate left, or the flat conjunction of all of them.
    """
    parts: list[Formula] = []
    for p in leaves(psi):
        q = p.smooth_equivalent() if (not bands_only or isinstance(p, Band)) else p
        parts.extend(q.args if isinstance(q, And) else (q,))
    return parts[0] if len(parts) == 1 else And(tuple(parts))


def control_formula(formula: Formula, mode: str) -> Formula:
    """The task formula with every predicate replaced as :func:`control_psi` replaces it, so
    its smooth robustness is the one the funnels bound (conjunctions stay flat, because the
    soft-min of a nested conjunction differs from the flat one).

    Parameters
    ----------
    formula : Formula
        The task formula; every predicate in it, under any operator, is replaced.
    mode : {"as_written", "split_bands", "smooth_equivalent"}
        The spec's ``controller.predicates`` setting (:attr:`ControllerSpec.predicates`):
        ``"as_written"`` returns ``formula`` itself, ``"smooth_equivalent"`` replaces every
        predicate by its smooth equivalent, and any other value (``"split_bands"``) replaces
        only the bands, by their two half-planes.
    """
    if mode == "as_written":
        return formula

    def walk(f: Formula) -> Formula:
        if isinstance(f, Predicate):
            return f.smooth_equivalent() if (mode == "smooth_equivalent" or isinstance(f, Band)) else f
        if isinstance(f, (And, Or)):
            parts: list[Formula] = []
            for a in f.args:
                b = walk(a)
                parts.extend(b.args if isinstance(b, type(f)) else (b,))
            return type(f)(tuple(parts))
        if isinstance(f, (Not, Temporal)):
            return dataclasses.replace(f, child=walk(f.child))
        if isinstance(f, Until):
            return dataclasses.replace(f, left=walk(f.left), right=walk(f.right))
        return f

    return walk(formula)


def control_psi(phase: Phase, mode: str) -> Formula:
    """The psi the controller uses: as written, bands split, or its smooth equivalent.

    Parameters
    ----------
    phase : Phase
        The phase whose ``psi`` is taken.
    mode : {"as_written", "split_bands", "smooth_equivalent"}
        The spec's ``controller.predicates`` setting (:attr:`ControllerSpec.predicates`):
        ``"as_written"`` returns ``phase.psi`` itself, ``"split_bands"`` replaces only the
        bands, and any other value (``"smooth_equivalent"``) every predicate, as
        :func:`smooth_equivalent` does.
    """
    if mode == "as_written":
        return phase.psi
    return smooth_equivalent(phase.psi, bands_only=(mode == "split_bands"))


@dataclass(frozen=True, slots=True, eq=False)
class PhaseReport:
    index: int
    phase: Phase
    psi: Formula  # as the controller uses it
    window: tuple[float, float]
    start: float
    end: float
    rho_opt: float
    argmax: np.ndarray
    nonsmooth: tuple[str, ...]
    rho_opt_smooth: float | None  # rho_opt of the smooth equivalent, if psi is not C^1
    rho0: float | None
    design: Design
    rho_opt_written: float = math.nan  # rho_opt of psi as written (equal to rho_opt unless replaced)
    #: each expression predicate's concavity, and how it was proven (built-in predicates: by their kind)
    concavity: tuple[Concavity, ...] = ()
    #: rho_opt by branch and bound, where a predicate is not proven concave
    bound: Bound | None = None


@dataclass(frozen=True, slots=True, eq=False)
class Assessment:
    spec: Spec
    lambda_min: float
    phases: tuple[PhaseReport, ...]

    def to_json(self) -> dict[str, Any]:
        s = self.spec
        return {
            "spec": s.source,
            "sha256": s.digest,
            "state": {c.name: c.dim for c in s.space.components},
            "plant": s.plant.describe(),
            "task": {"formula": str(s.formula), "class": s.task.kind, "eta": s.eta,
                     "predicates": s.controller.predicates},
            "assumptions": {
                "1": {"holds": True, "lambda_min_ggT": self.lambda_min},
                "2": {"holds": True, "eta": s.eta},
                "3": {"holds": True, "rho_opt": [p.rho_opt for p in self.phases]},
                "4.1": {"holds": all(c.proven for p in self.phases for c in p.concavity),
                        "expression_predicates": [{"predicate": str(c.predicate), "proof": c.proof.name.lower(),
                                                   "detail": c.detail} for p in self.phases for c in p.concavity],
                        "rho_opt_bounds": [None if p.bound is None else
                                           {"lower": p.bound.lower, "upper": p.bound.upper, "boxes": p.bound.boxes}
                                           for p in self.phases]},
                "4.2": {"holds": True},
                "predicates_C1": {"holds": not any(p.nonsmooth for p in self.phases),
                                  "not_C1": [w for p in self.phases for w in p.nonsmooth]},
            },
            "controller": {"gain": gain_json(s.controller.gain), "delta_u": s.controller.delta_u},
            "phases": [_phase_json(p, s.eta) for p in self.phases],
        }


def _phase_json(p: PhaseReport, eta: float) -> dict[str, Any]:
    f = p.design.funnel
    # the box is reported, not needed (Assumption 4.2 is decided by the recession cone), and
    # costs 2n conic programs, so only the JSON report computes it
    try:
        box = superlevel_bounds(SoftMin(p.psi, eta))
    except (TypeError, ValueError, AssumptionError):  # an expression predicate with no (concave) DCP form
        box = None
    return {
        "index": p.index,
        "operator": str(p.phase),
        "psi": str(p.psi),
        "window": list(p.window),
        "start": p.start,
        "end": p.end,
        "rho_opt": p.rho_opt,
        "argmax": p.argmax.tolist(),
        "not_C1": list(p.nonsmooth),
        "rho_opt_smooth_equivalent": p.rho_opt_smooth,
        "rho_opt_as_written": p.rho_opt_written,
        "superlevel_box": None if box is None else {"lower": box[0].tolist(), "upper": box[1].tolist()},
        "rho_x0": p.rho0,
        "funnel": None if f is None else {
            **f.to_json(), "t_star": p.design.t_star, "t_star_phase": f.t_star, "chi": p.design.chi},
        "notes": list(p.design.notes),
    }


def assess(spec: Spec) -> Assessment:
    """Check Assumptions 1 to 4 and design the funnels of ``spec``.

    The first phase is designed from the spec's initial state; later phases start from a
    state known only at their switching time, so only the conditions that do not depend
    on it are checked here.

    Parameters
    ----------
    spec : Spec
        A validated spec (from :func:`~stlverify.control.spec.load_spec` or
        :func:`~stlverify.control.spec.loads_spec`); its plant, task phases, controller
        choices, ``eta`` and initial state ``x0`` are used.

    Raises
    ------
    PlantError
        If Assumption 1 fails (:func:`~stlverify.control.plants.check_assumption1`).
    AssumptionError
        If a phase's rho is unbounded above, ``rho_opt <= 0`` (Assumption 3) or a superlevel
        set is unbounded (Assumption 4.2).
    FunnelError
        If a funnel condition (6) to (11) fails (:func:`~stlverify.control.funnel.design`).
    """
    check_domains(spec)
    lam = check_assumption1(spec.plant)
    domain = spec.plant.domain
    lo, hi = domain if domain is not None else (np.full(spec.space.dim, -np.inf), np.full(spec.space.dim, np.inf))
    reports: list[PhaseReport] = []
    previous_t_star = 0.0
    start = 0.0
    for k, (phase, choices) in enumerate(zip(spec.task.phases, spec.controller.phases), start=1):
        where = f"{spec.source}: phase {k} ({phase.brief()})"
        psi = control_psi(phase, spec.controller.predicates)
        rho = SoftMin(psi, spec.eta)
        proofs = tuple(prove_concave(p, lo, hi) for p in rho.leaves if isinstance(p, ExprPredicate))
        bound = _bound_if_not_concave(rho, proofs, lo, hi, where)
        opt = rho_opt(rho, bounds=(lo, hi))
        if opt.status == "undecided" and bound is None:
            raise AssumptionError(f"{where}: no predicate of psi caps rho^psi and the plant's domain does not bound the "
                                  "coordinates it reads, so rho_opt may be infinite (Assumption 4.2): declare a "
                                  "bounded domain for them or add a predicate that confines them")
        if bound is not None:  # the best point the branch and bound found, if better: a value rho attains
            if bound.lower > opt.value:
                opt = type(opt)(bound.lower, bound.argmax, bound.lower, "branch and bound")
        if not math.isfinite(opt.value):
            raise AssumptionError(f"{where}: rho^psi is unbounded above, so its superlevel sets are unbounded "
                                  "(Assumption 4.2): add predicates that confine every state component")
        if not opt.value > 0:
            raise AssumptionError(f"{where}: rho_opt = {opt.value:.6g} <= 0 (Assumption 3): psi cannot be satisfied "
                                  f"robustly with eta = {spec.eta:g}; relax the predicates or raise eta")
        below, above = superlevel_unbounded(rho)
        # with expression predicates the plant's domain, outside which nothing is certified, bounds the rest
        unbounded = [lab for lab, b, a, dl, dh in zip(spec.space.labels(), below, above, lo, hi)
                     if (b and not math.isfinite(dl)) or (a and not math.isfinite(dh))]
        if unbounded:
            raise AssumptionError(f"{where}: the set rho^psi(x) >= 0 is unbounded in {', '.join(unbounded)} "
                                  "(Assumption 4.2): add predicates that confine these components"
                                  + (" or declare a bounded domain for them" if domain is not None else ""))
        nonsmooth = tuple(f"{p}: not C^1 {p.nonsmooth}" for p in leaves(psi) if p.nonsmooth)
        rho_s = rho_opt(SoftMin(smooth_equivalent(psi), spec.eta), bounds=(lo, hi)).value if nonsmooth else None
        rho_w = opt.value if psi is phase.psi else rho_opt(SoftMin(phase.psi, spec.eta), bounds=(lo, hi)).value
        a, b = phase.window(previous_t_star)
        rho0 = float(rho.value(spec.x0)) if k == 1 else None
        d = design(phase.op, a, b, start=start, rho0=rho0, rho_opt=opt.value, choices=choices, where=where)
        t_star_abs = d.t_star
        end = t_star_abs if phase.op == "F" else b
        reports.append(PhaseReport(k, phase, psi, (a, b), start, end, opt.value, opt.argmax, nonsmooth, rho_s,
                                   rho0, d, rho_w, proofs, bound))
        previous_t_star, start = t_star_abs, end
    return Assessment(spec, lam, tuple(reports))


def _bound_if_not_concave(rho: SoftMin, proofs: tuple[Concavity, ...], lo: np.ndarray, hi: np.ndarray,
                          where: str) -> Bound | None:
    """``rho_opt`` by branch and bound where a predicate is not proven concave (None where
    all are); refused, with the reason, where the domain does not bound what rho reads."""
    failed = [c for c in proofs if not c.proven]
    if not failed:
        return None
    try:
        return rho_bound(rho, lo, hi)
    except ValueError:
        reasons = "; ".join(f"{c.predicate}: {c.detail}" for c in failed)
        raise AssumptionError(f"{where}: not every predicate of psi is proven concave (Assumption 4.1): {reasons}. "
                              "The law can still be certified with rho_opt bounded by branch and bound, which needs "
                              "a bounded domain for the coordinates rho^psi reads: declare one in the plant's "
                              "domain = { ... }, or rewrite the predicate") from None


def _agents(plant: Plant) -> tuple[Plant, ...]:
    return plant.agents if isinstance(plant, Stack) else (plant,)


def check_domains(spec: Spec) -> None:
    """Refuse a spec whose expressions are not defined on the plant's domain: every
    expression plant's ``f``, ``g`` and derivatives, and every expression predicate of the
    task, enclosed over the domain (unbounded where it declares nothing) must stay inside
    each operation's domain (no divisor that may be 0, no ``sqrt`` or ``log`` of a possibly
    negative argument, no pole of ``tan``).

    Parameters
    ----------
    spec : Spec
        The spec; its plant's ``domain`` is the box.

    Raises
    ------
    DomainError
        Naming the expression, the operation, its argument and the box.
    """
    from ..core.intervals import Interval

    for agent in _agents(spec.plant):
        if isinstance(agent, ExpressionPlant):
            dlo, dhi = agent.domain
            agent.model.enclose(dlo, dhi, what=agent.where)
    domain = spec.plant.domain
    lo, hi = domain if domain is not None else (np.full(spec.space.dim, -np.inf), np.full(spec.space.dim, np.inf))
    seen: set[ExprPredicate] = set()
    for phase in spec.task.phases:
        for p in _leaves_of(control_psi(phase, spec.controller.predicates)):
            if isinstance(p, ExprPredicate) and p not in seen:
                seen.add(p)
                p.enclose(Interval(np.where(p.expr.matrix.any(axis=0), lo, 0.0),
                                   np.where(p.expr.matrix.any(axis=0), hi, 0.0)))


def _leaves_of(psi: Formula) -> tuple[Predicate, ...]:
    """The predicates of ``psi``, negated ones included (as :func:`~stlverify.logic.semantics.leaves`
    flattens them for the law); a formula outside the fragment has none here.

    Parameters
    ----------
    psi : Formula
        A non-temporal formula.
    """
    try:
        return leaves(psi)
    except (TypeError, ValueError):
        return ()

