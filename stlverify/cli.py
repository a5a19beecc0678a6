"""The ``stlverify`` command line: a thin face over the library.

Exit codes: 0 success, 1 a checked property does not hold, 2 bad input (the message says
what, where and how to fix it; no traceback).
"""

from __future__ import annotations

import argparse
import functools
import json
import math
import os
import sys
import time
from typing import Any, Sequence


from .control.assessment import Assessment, assess
from .core.errors import CertificationError, ParameterError, StlVerifyError
from .logic.formula import format_number, horizon
from .control.gain import gain_text
from .logic.parser import parse
from .logic.semantics import robustness
from .control.spec import load_spec
from .logic.trace_io import read_csv_trace
from .sim.traces import Summary
from .cli_certificates import CERT_RULES, atomic_write as _atomic_write, cmd_certify, cmd_verify, jsonable as _jsonable

__all__ = ["main", "version", "build_parser", "reference_markdown"]


class _Parser(argparse.ArgumentParser):
    #: the subcommands' parsers by name, in the order ``build_parser`` adds them (the top
    #: parser's; the reference page walks them, argparse itself keeps them privately)
    commands: dict[str, "_Parser"]

    def add_command(self, sub: Any, name: str, **kwargs: Any) -> "_Parser":
        """``sub.add_parser(name, **kwargs)``, recorded in :attr:`commands`."""
        parser = sub.add_parser(name, **kwargs)
        self.commands[name] = parser
        return parser

    def error(self, message: str) -> None:  # type: ignore[override]
        self.print_usage(sys.stderr)
        print(f"error: {message}", file=sys.stderr)
        raise SystemExit(2)


def _fmt(x: float | None, digits: int = 6) -> str:
    return "n/a" if x is None else f"{x:.{digits}g}"


def _concavity_lines(a: Assessment) -> list[str]:
    """Assumption 4.1's lines: how each expression predicate's concavity was proven, or the
    branch and bound's interval for rho_opt where one is not."""
    proofs = [c for p in a.phases for c in p.concavity]
    if all(c.proven for c in proofs):
        out = ["  4.1  every psi concave                                      holds"]
        out += [f"       {c.predicate}: {c.proof.value}" for c in proofs]
        return out
    out = ["  4.1  not every psi proven concave: rho_opt by branch and bound  WARNING"]
    for c in proofs:
        out.append(f"       {c.predicate}: {c.proof.value}" + (f" ({c.detail})" if c.detail else ""))
    for p in a.phases:
        if p.bound is not None:
            out.append(f"       phase {p.index}: rho_opt in [{p.bound.lower:.6g}, {p.bound.upper:.6g}] "
                       f"({p.bound.boxes} boxes; the funnel is designed below the lower end, a value rho attains)")
    out.append("       certificates stay sound; the law's funnel invariance is not guaranteed (a local maximum of rho")
    out.append("       below rho_max can hold the state): every run's funnel is checked (docs/expressions.md)")
    return out


def _render_spec(a: Assessment) -> str:
    s = a.spec
    lines = [
        f"spec     {s.source}  (sha256 {s.digest[:12]})",
        "state    " + ", ".join(f"{c.name}[{c.dim}]" if c.dim > 1 else c.name for c in s.space.components)
        + f"  (n = {s.space.dim})",
        f"plant    {s.plant.describe()}",
        f"task     {s.task.kind}, {len(s.task.phases)} phase(s), eta = {format_number(s.eta)}, "
        f"predicates {s.controller.predicates.replace('_', ' ')}",
        f"         {s.formula}",
        "",
        "assumptions",
        f"  1    lambda_min(g g^T) = {a.lambda_min:.4g} > 0                      holds",
        f"  2    smooth conjunctions, eta = {format_number(s.eta)} > 0                        holds",
        "  3    rho_opt > 0: " + ", ".join(_fmt(p.rho_opt, 4) for p in a.phases).ljust(38) + "holds",
        *_concavity_lines(a),
        ("  4.2  {rho >= 0} bounded (its recession cone is {0})         holds" if not any(p.concavity for p in a.phases)
         else "  4.2  {rho >= 0} bounded (cone, conic programs, domain)     holds"),
    ]
    flagged = [w for p in a.phases for w in p.nonsmooth]
    if flagged:
        lines.append(f"  C^1  {len(flagged)} predicate(s) are not C^1 (the paper's predicates must be):  WARNING")
        lines.append("       the law has no gradient at the points listed under each phase; nothing unsound follows: the")
        lines.append("       certifier never encloses across one (it shrinks the box, so a run that nears one ends at the")
        lines.append("       trigger budget or a refusal, which `simulate` and `check` report); it matters only if a run")
        lines.append("       goes there")
    lines.append("")
    for p in a.phases:
        lines.append(f"phase {p.index}  {p.phase.op}{p.phase.bounds}  window [{_fmt(p.window[0])}, {_fmt(p.window[1])}], "
                     f"runs from t = {_fmt(p.start)} to {_fmt(p.end)}")
        lines.append(f"  psi      {p.psi}")
        notes = ([] if p.psi is p.phase.psi else [f"as written: {p.rho_opt_written:.6g}"]) + \
            ([] if p.rho_opt_smooth is None else [f"smooth equivalent: {p.rho_opt_smooth:.6g}"])
        lines.append(f"  rho_opt  {p.rho_opt:.6g}" + (f"   ({'; '.join(notes)})" if notes else ""))
        for w in p.nonsmooth:
            lines.append(f"  not C^1  {w}")
        f = p.design.funnel
        if f is None:
            lines.append("  funnel   designed at the switching time from the state then; static checks pass")
        else:
            lines.append(f"  rho(x0)  {p.rho0:.6g}")
            lines.append(f"  funnel   rho_max {f.rho_max:.6g}  r {f.r:.6g}  gamma0 {f.gamma0:.6g}  gamma_inf "
                         f"{f.gamma_inf:.6g}  l {f.decay:.6g}  t* {p.design.t_star:.6g}  "
                         + (f"chi {p.design.chi:.4g}" if p.design.chi > 0 else
                            f"{-p.design.chi:.4g} above rho_opt (upper edge out of reach)"))
        for note in p.design.notes:
            lines.append(f"  auto     {note}")
        lines.append("")
    return "\n".join(lines).rstrip()


def _cmd_spec(args: argparse.Namespace) -> int:
    a = assess(load_spec(args.file))
    if args.json:
        print(json.dumps(_jsonable(a.to_json()), indent=2))
    else:
        print(_render_spec(a))
    return 0


def _cmd_monitor(args: argparse.Namespace) -> int:
    if args.formula is not None:
        if len(args.inputs) != 1:
            raise StlVerifyError("monitor --formula TEXT takes exactly one TRACE.csv")
        space, signal = read_csv_trace(args.inputs[0])
        formula = parse(args.formula, space, where="--formula")
        trace_path = args.inputs[0]
    else:
        if len(args.inputs) != 2:
            raise StlVerifyError("monitor takes SPEC TRACE.csv, or --formula TEXT TRACE.csv")
        spec = load_spec(args.inputs[0])
        space, signal = read_csv_trace(args.inputs[1], spec.space)
        formula = spec.formula
        trace_path = args.inputs[1]
    t0, t_end = float(signal.times[0]), float(signal.times[-1])
    needed = t0 + horizon(formula)
    base = {"formula": str(formula), "trace": trace_path, "samples": len(signal), "t0": t0, "t_end": t_end}
    if t_end < needed:  # the windows at t0 reach past the last sample: the future decides
        if args.json:
            print(json.dumps(_jsonable({**base, "verdict": "undetermined", "robustness": None, "satisfied": None,
                                        "needed_until": needed, "missing": [t_end, needed]})))
        else:
            print(f"undetermined at t = {t0:g}: the formula looks up to t = {needed:g} and the trace ends at "
                  f"t = {t_end:g}; the samples of ({t_end:g}, {needed:g}] are missing ({len(signal)} samples)")
        return MONITOR_UNDETERMINED
    rho = float(robustness(formula, signal)[0])
    verdict = "satisfied" if rho > 0 else "violated" if rho < 0 else "on the boundary"
    if args.json:
        out = {**base, "verdict": verdict, "robustness": rho, "satisfied": rho > 0}
        if math.isinf(rho):  # JSON has no infinity: robustness is null and this says which
            out["robustness_infinite"] = "+inf" if rho > 0 else "-inf"
        print(json.dumps(_jsonable(out)))
    else:
        print(f"robustness at t = {t0:g}: {rho:.10g}  ({verdict}; {len(signal)} samples)")
    return 0 if rho > 0 else 1


#: monitor's exit code when the trace is too short for the formula (0 satisfied, 1 not, 2 bad input)
MONITOR_UNDETERMINED = 3

MONITOR_HELP = """\
exit codes: 0 satisfied (robustness > 0), 1 not satisfied (robustness <= 0), 2 bad input,
3 undetermined: the trace ends before the formula's horizon at its first time (F[a,b] and
G[a,b] look b ahead, nested operators add up), so the samples it would need are missing.

TRACE.csv: a header row, then one row per sample.  The first column is time (any name),
strictly increasing; the other columns are state components, in any order: a scalar
component is one column named after it (x), a vector component p of dimension d is the
columns p[0] ... p[d-1].  With a spec, the header must have the spec's components; with
--formula, the header defines them.  Every value must be a finite number.  Robustness is
evaluated at the samples (docs/trace-format.md).
"""


class _Progress:
    """A one-line progress report on stderr for long runs (only on a terminal)."""

    def __init__(self, ends: dict[int, float], enabled: bool) -> None:
        self.ends, self.enabled, self.last = ends, enabled, 0.0
        self.started = time.perf_counter()

    def __call__(self, phase: int, t: float, triggers: int) -> None:
        now = time.perf_counter()
        if not self.enabled or now - self.last < 0.25 or now - self.started < 1.0:
            return
        self.last = now
        end = self.ends.get(phase, t)
        print(f"\r  phase {phase}: t = {t:8.3f} / {end:g} s, {triggers} triggers, {now - self.started:5.1f} s",
              end="", file=sys.stderr, flush=True)

    def close(self) -> None:
        if self.enabled and time.perf_counter() - self.started >= 1.0:
            print(file=sys.stderr)


def _render_simulation(s: Summary, source: str) -> str:
    rob = s.robustness
    t0, t1 = s.horizon
    lines = [f"simulate {source}  controller {s.controller}  horizon [{t0:g}, {t1:g}] s",
             f"  run        {'completed' if s.ok else 'FAILED'}: {s.message}",
             f"  theta      {'satisfied' if s.satisfied else 'NOT satisfied'}: rho^theta(x, 0) = {rob.exact:.6g} exact, "
             f"{rob.smooth:.6g} smooth",
             f"             min r_k = {s.r_min:g} <= rho <= min rho_max,k = {s.rho_max_min:g}: "
             f"{'yes' if s.robustness_within_funnel_bounds else 'no'}"]
    for p in s.phases:
        extra = ""
        if p.triggers:
            extra = f", {p.triggers} triggers"
            if p.min_inter_event is not None:
                extra += f", min inter-event {p.min_inter_event:.3g} s"
            if p.min_tau is not None:
                extra += f" (tau >= {p.min_tau:.3g} s: {'holds' if p.inter_event_at_least_tau else 'VIOLATED'})"
        lines.append(f"  phase {p.index}    [{p.start:g}, {p.end:g}] s: funnel margin >= {p.funnel_margin:.4g} "
                     f"(at t = {p.funnel_margin_time:.4g}), ||u - u_hat|| <= {_fmt(p.max_deviation, 4)}{extra}"
                     + ("" if p.ok else f"  FAILED: {p.message}"))
    dev_ok = "within" if s.deviation_within_delta_u else "EXCEEDS"
    lines.append(f"  deviation  max ||u - u_hat||_inf = {_fmt(s.max_deviation, 5)} ({dev_ok} delta_u = {s.delta_u:g})")
    if s.reduction_percent is not None:
        lines.append(f"  updates    {s.triggers} triggers against {s.samples_100hz} samples at 100 Hz: "
                     f"{s.reduction_percent:.1f} % fewer")
        agents = max((p.agents for p in s.phases), default=1)
        if agents > 1:
            sent = sum(p.messages for p in s.phases)
            lines.append(f"  messages   {sent} agent updates over {agents} agents ({sent / agents:.1f} per agent)")
    else:
        lines.append(f"  updates    continuous law (no sampling); 100 Hz would take {s.samples_100hz} samples")
    lines.append(f"  time       {s.seconds:.2f} s wall (integration and certification)")
    return "\n".join(lines)


def _cmd_simulate(args: argparse.Namespace) -> int:
    from .sim.loop import controller_named, simulate
    from .sim.traces import summary

    spec = load_spec(args.spec)
    controller = controller_named(args.controller, threshold=args.threshold, period=_period(args.period))
    a = assess(spec)
    progress = _Progress({p.index: p.end for p in a.phases}, sys.stderr.isatty() and not args.quiet)
    try:
        tr = simulate(spec, controller, dt=args.dt, progress=progress)
    finally:
        progress.close()
    s = summary(tr, spec)
    if args.json:
        try:
            _atomic_write(args.json, json.dumps(_jsonable({**s.to_json(), "spec": spec.source}), indent=2) + "\n")
        except OSError as e:
            raise StlVerifyError(f"--json {args.json}: cannot write the summary ({e})") from None
    plots: list[str] = []
    if args.plot:
        from .plots import plot_trace

        plots = [str(p) for p in plot_trace(tr, spec, args.plot)]
    print(_render_simulation(s, spec.source))
    if plots:
        print("  plots      " + ", ".join(plots))
    if args.json:
        print(f"  json       {args.json}")
    return 0 if s.ok and s.satisfied else 1


def _period(value: float) -> float:
    if not (math.isfinite(value) and value > 0):
        raise StlVerifyError(f"--period {value}: expected a check period > 0 in seconds (0.01 is the paper's 100 Hz)")
    return float(value)


def _render_case(case: Any) -> list[str]:
    sc = case.scenario
    try:
        spec = sc.spec()
        size = sc.size()
        body = [f"  formula    {spec.formula}",
                f"  plant      {spec.plant.describe()}  (n = {spec.space.dim})",
                f"  controller {sc.controller}" + ("" if sc.threshold is None else f", threshold {sc.threshold:g}")
                + f"; gain {gain_text(spec.controller.gain)}, delta_u {spec.controller.delta_u:g}, eta {spec.eta:g}",
                f"  initial    x0 = [{', '.join(f'{v:.6g}' for v in spec.x0)}]",
                f"  size       {size['predicates']} predicate(s), dimension {size['dimension']}, "
                f"{size['noise_knots']} noise knot(s)"]
    except StlVerifyError as e:
        body = [f"  the stored spec no longer loads: {e}"]
    noise = "none" if not sc.noise_times else (
        f"piecewise constant, bound {sc.noise_bound:g}, knots at t = {', '.join(f'{t:.4g}' for t in sc.noise_times)}")
    v = case.verdict
    where = "" if v.time is None else f" at t = {v.time:.6g}"
    where += "" if v.phase is None else f" (phase {v.phase})"
    margin = f"{v.margin:.6g}" if math.isfinite(v.margin) else "n/a"
    return [f"case       {case.path}  property {case.prop}"
            + ("  [expected failure: a documented known-unsafe configuration]" if case.expected else "")
            + ("  [flaky]" if case.flaky else ""),
            *body,
            f"  noise      {noise}",
            f"  failed     {v.check}{where}, margin {margin}: {v.message}",
            *( [f"  note       {case.note}"] if case.note else [])]


def _cmd_replay(args: argparse.Namespace) -> int:
    from .testing.capture import replay

    r = replay(args.file)
    for line in _render_case(r.case):
        print(line)
    v = r.verdict
    state = "fails again" if r.reproduced else "now HOLDS"
    print(f"  replay     {v.check} {state}: {v.message} (margin {v.margin:.6g})")
    if r.case.expected:
        return 0 if r.reproduced else 1
    return 1 if r.reproduced else 0


def _cmd_inspect(args: argparse.Namespace) -> int:
    from .testing.store import read_case

    case = read_case(args.file)
    for line in _render_case(case):
        print(line)
    if args.plot:
        from .plots import plot_case

        spec, tr = case.scenario.run()
        plot_case(tr, spec, case.verdict, args.plot)
        print(f"  plot       {args.plot}")
    return 0


def _cmd_check(args: argparse.Namespace) -> int:
    from .testing.campaign import DaskCluster, default_workers
    from .testing.runner import CHECK_EXAMPLES, run_check
    from .live import check_progress

    workers = default_workers() if args.workers is None else args.workers
    if workers < 1:
        raise StlVerifyError(f"--workers {workers}: expected at least 1")
    if args.json:
        folder = os.path.dirname(os.path.abspath(args.json))
        if not os.path.isdir(folder):
            raise StlVerifyError(f"--json {args.json}: its folder does not exist; create it or choose another path")
        if os.path.isdir(args.json) or not os.access(folder, os.W_OK):
            raise StlVerifyError(f"--json {args.json}: cannot write a file there (a folder, or no write access)")
    engine = DaskCluster(args.scheduler) if args.scheduler else None
    props = tuple(args.property) if args.property else None
    progress = check_progress(f"check {args.spec}", not args.quiet)
    try:
        report = run_check(args.spec, controller=args.controller, threshold=args.threshold,
                           period=_period(args.period), profile=args.profile, max_examples=args.max_examples,
                           properties=props, store=args.store, workers=workers, engine=engine, seed=args.seed,
                           progress=progress)
    finally:
        progress.close()
        if engine is not None:
            engine.close()
    budget = args.max_examples or CHECK_EXAMPLES[args.profile]
    where = f"{report.workers} worker{'s' if report.workers != 1 else ''}" + (f" at {args.scheduler}" if args.scheduler else "")
    seed = "derandomized" if report.seed is None else f"seed {report.seed}"
    print(f"check {report.spec}  controller {report.controller}  profile {report.profile} ({seed})  "
          f"({report.examples} of {budget} examples run, {where})")
    print(f"  {'property':14s} {'examples':>8s} {'failures':>8s} {'files':>5s} {'time (s)':>9s}  worst")
    for name, t in report.tallies.items():
        worst = "" if t.worst is None else t.worst.message
        print(f"  {name:14s} {t.examples:8d} {t.failures:8d} {len(t.files):5d} {t.seconds:9.1f}  {worst}")
        for f in t.files:
            print(f"  {'':14s} counterexample written: {f}")
    if report.interrupted:
        verdict = "INTERRUPTED: the table counts the examples that finished"
    else:
        verdict = f"{'all' if report.holds else 'NOT all'} properties hold"
    print(f"  {verdict}  ({report.seconds:.1f} s)")
    if args.json:
        try:
            _atomic_write(args.json, json.dumps(report.to_json(), indent=2) + "\n")
        except OSError as e:
            raise StlVerifyError(f"--json {args.json}: cannot write the report ({e}); the table above is the result")
        print(f"  report     {args.json}")
    if report.interrupted:
        return 130
    return 0 if report.holds else 1


def version() -> str:
    """The installed distribution's version, else the package's ``__version__`` (a source
    tree on ``PYTHONPATH`` that was never installed)."""
    from importlib.metadata import PackageNotFoundError
    from importlib.metadata import version as installed

    try:
        return installed("stlverify")
    except PackageNotFoundError:
        from .core.version import __version__

        return __version__


class _Version(argparse.Action):
    """``--version``, looked up only when asked for (importlib.metadata costs 30 ms)."""

    def __init__(self, option_strings: Sequence[str], dest: str, **kwargs: Any) -> None:
        super().__init__(option_strings, dest, nargs=0, default=argparse.SUPPRESS, **kwargs)

    def __call__(self, parser: argparse.ArgumentParser, *args: Any) -> None:
        print(f"stlverify {version()}")
        parser.exit()


def build_parser() -> argparse.ArgumentParser:
    """The parser of the ``stlverify`` command line and its subcommands; each subcommand sets
    ``run``, the function that carries it out and returns the exit code."""
    from .sim.rules import CONTROLLERS, DEFAULT_CONTROLLER

    p = _Parser(prog="stlverify", description="Verify event-triggered STL controllers.")
    p.add_argument("--version", action=_Version, help="print the version and exit")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)
    p.commands = {}
    _add_spec_commands(p, sub)
    _add_certificate_commands(p, sub, DEFAULT_CONTROLLER)
    _add_run_commands(p, sub, CONTROLLERS, DEFAULT_CONTROLLER)
    return p


def _add_spec_commands(p: "_Parser", sub: Any) -> None:
    """``spec`` and ``monitor``: the spec and a trace, judged without running anything."""
    sp = p.add_command(sub, "spec", help="parse a spec, check Assumptions 1-4, report rho_opt and the funnels")
    sp.add_argument("file", help="spec file (TOML)")
    sp.add_argument("--json", action="store_true", help="print the report as JSON")
    sp.set_defaults(run=_cmd_spec)
    mp = p.add_command(sub, "monitor", help="exact robustness at time 0 of a CSV trace", epilog=MONITOR_HELP,
                        formatter_class=argparse.RawDescriptionHelpFormatter)
    mp.add_argument("inputs", nargs="+", metavar="SPEC TRACE.csv", help="a spec and a trace, or a trace with --formula")
    mp.add_argument("--formula", help="formula text instead of a spec; components are named by the CSV header")
    mp.add_argument("--json", action="store_true",
                    help="print an object with the keys 'verdict' (satisfied, violated, on the boundary or "
                         "undetermined) and 'robustness' (null when undetermined or infinite)")
    mp.set_defaults(run=_cmd_monitor)


def _add_certificate_commands(p: "_Parser", sub: Any, default_rule: str) -> None:
    """``certify`` and ``verify-cert``."""
    cp_ = p.add_command(sub, "certify", help="certify the triggering threshold delta_i at a state and time",
                         description="Certify the triggering threshold delta_i (or a first-order certificate) at a "
                                     "state and time.  Exit codes: 0 certified, 2 bad input, 4 nothing could be "
                                     "certified there (outside the funnel, the law not finite, or no certifiable "
                                     "box).")
    cp_.add_argument("spec", help="spec file (TOML)")
    cp_.add_argument("--state", help="comma-separated state (default: the spec's initial state)")
    cp_.add_argument("--time", type=float, default=0.0, help="absolute time t_i (default 0)")
    cp_.add_argument("--phase", type=int, help="phase number (default: the phase running at --time)")
    cp_.add_argument("--rule", default=default_rule, choices=CERT_RULES,
                     help="etc-path: first-order pieces along the predicted motion (default, the best certified "
                          "rule); etc: the paper's threshold; etc-aniso: one per component; etc-linear: the "
                          "first-order bound on one box; etc-path-agents: etc-path's certificate for each agent's "
                          "inputs (one file for all)")
    cp_.add_argument("--aniso", action="store_true", help="the same as --rule etc-aniso")
    cp_.add_argument("--splits", type=int, default=0,
                     help="bisections of the box per bound (tighter L_z, slower; default 0)")
    cp_.add_argument("--tangent", action="store_true",
                     help="also bound rho by concavity and the mean-value form at the box centre (slower)")
    cp_.add_argument("--json", action="store_true", help="print delta, lipschitz, tau, seconds, ... as JSON")
    cp_.add_argument("--out", help="write the certificate (JSON) here")
    cp_.set_defaults(run=cmd_certify)
    vp = p.add_command(sub, "verify-cert", help="recheck a certificate from the spec and its box (exit 0 holds, 1 not)")
    vp.add_argument("cert", help="certificate written by certify --out")
    vp.add_argument("--spec", required=True, help="the spec it was made for")
    vp.add_argument("--json", action="store_true")
    vp.set_defaults(run=cmd_verify)


def _add_run_commands(p: "_Parser", sub: Any, controllers: Sequence[str], default_rule: str) -> None:
    """``simulate``, ``replay``, ``inspect`` and ``check``: the commands that run the closed loop."""
    from .testing.verdicts import CHECKS

    sm = p.add_command(sub, "simulate", help="run the closed loop and judge it (exit 0: completed and theta satisfied)")
    sm.add_argument("spec", help="spec file (TOML)")
    sm.add_argument("--controller", default=default_rule, choices=controllers, metavar="RULE",
                    help=f"the trigger rule, one of {', '.join(controllers)} (default {default_rule}, the "
                         "best certified rule; the paper's certified threshold is etc; see docs/concepts.md, 'Trigger rules')")
    sm.add_argument("--threshold", type=float, help="the threshold of --controller fixed")
    sm.add_argument("--period", type=float, default=0.01,
                    help="check period of the *-periodic rules and of sampled, in seconds (default 0.01: 100 Hz)")
    sm.add_argument("--dt", type=float, default=0.005, help="step of the dense grid the trace is judged on (s)")
    sm.add_argument("--plot", metavar="DIR", help="write trajectories, funnels, inputs and inter-event PNGs here")
    sm.add_argument("--json", metavar="OUT", help="write the summary as JSON here")
    sm.add_argument("--quiet", action="store_true", help="no progress line")
    sm.set_defaults(run=_cmd_simulate)
    rp = p.add_command(sub, "replay", help="rerun a stored counterexample (exit 0: an expected failure still fails, "
                       "or any other case now passes; 1 otherwise)")
    rp.add_argument("file", help="counterexamples/<property>/<hash>.json")
    rp.set_defaults(run=_cmd_replay)
    ip = p.add_command(sub, "inspect", help="print a stored counterexample; --plot draws it")
    ip.add_argument("file", help="counterexamples/<property>/<hash>.json")
    ip.add_argument("--plot", metavar="OUT.png", help="rho in its funnel, the trajectory and the triggers, "
                    "with the violation marked")
    ip.set_defaults(run=_cmd_inspect)
    ck = p.add_command(sub, "check", help="the property suite of a spec: exit 0 all hold, 1 one failed (its case is stored)")
    ck.add_argument("spec", help="spec file (TOML)")
    ck.add_argument("--controller", default=default_rule, choices=controllers, metavar="RULE",
                    help=f"the trigger rule, one of {', '.join(controllers)} (default {default_rule}; the "
                         "paper's rule is etc)")
    ck.add_argument("--threshold", type=float, help="the threshold of --controller fixed")
    ck.add_argument("--period", type=float, default=0.01,
                    help="check period of the *-periodic rules and of sampled, in seconds (default 0.01: 100 Hz)")
    ck.add_argument("--profile", default="ci", choices=("ci", "dev", "thorough"),
                    help="ci: derandomized, 10 examples; dev: 25; thorough: 500")
    ck.add_argument("--max-examples", type=int, help="examples to run (overrides the profile's)")
    ck.add_argument("--property", action="append", choices=tuple(CHECKS),
                    help="only this property (repeatable)")
    ck.add_argument("--store", default="counterexamples", help="where counterexamples are written")
    ck.add_argument("--quiet", action="store_true", help="no live progress (there is none when stderr is not a terminal)")
    ck.add_argument("--workers", type=int, metavar="N",
                    help="examples run on N local processes (default: the machine's cores); the report is the same "
                         "for every N")
    ck.add_argument("--scheduler", metavar="ADDRESS",
                    help="run the examples on a Dask cluster, e.g. tcp://host:8786 (needs the cluster extra)")
    ck.add_argument("--seed", type=int, help="the search's seed for the dev and thorough profiles (printed by each run)")
    ck.add_argument("--json", metavar="OUT", help="also write the report as JSON here")
    ck.set_defaults(run=_cmd_check)


#: the exit code when the input is valid but nothing could be certified there (the state is
#: outside the funnel, the law is not finite, or no box around the state can be certified):
#: not bad input (2), so a script can tell "fix the command" from "this state has no
#: certificate"
EXIT_NOT_CERTIFIED = 4


#: the command line's flag for each library parameter a command passes on as it was given
FLAGS = {"controller": "--controller", "profile": "--profile", "max_examples": "--max-examples",
         "workers": "--workers", "properties": "--property", "seed": "--seed", "scheduler": "--scheduler",
         "directory": "--plot", "dt": "--dt"}


def _message(e: StlVerifyError) -> str:
    """The error as the command line says it: a library parameter named by its flag."""
    if isinstance(e, ParameterError) and e.parameter in FLAGS:
        return e.as_flag(FLAGS[e.parameter])
    return str(e)


#: the exit codes every command shares (the module docstring's, and main's)
_EXIT_CODES = """0 success; 1 a checked property does not hold (check, simulate, verify-cert, replay, monitor:
not satisfied); 2 bad input (the message says what, where and how to fix it; no traceback); 3 undetermined
(monitor: the trace ends before the formula's horizon); 4 nothing could be certified there (certify); 130
interrupted."""


def reference_markdown() -> str:
    """The command line's reference page (``docs/cli.md``), rendered from the parser itself:
    the top-level help, then each subcommand's help (``format_help``, at a fixed width so
    the page does not depend on the terminal).  ``tests/test_docs.py`` checks the page
    against it; regenerate with
    ``python -c "from stlverify.cli import reference_markdown as r; print(r(), end='')" > docs/cli.md``."""
    parser = build_parser()

    def text(q: argparse.ArgumentParser) -> str:
        q.formatter_class = functools.partial(argparse.HelpFormatter, width=_REFERENCE_WIDTH)
        return q.format_help().rstrip()

    out = ["# Command line", "",
           "`stlverify COMMAND --help` prints the same.  Generated from the parser (`stlverify.cli.reference_markdown`).",
           "", "Exit codes, for every command: " + " ".join(_EXIT_CODES.split()), "", "```text", text(parser), "```"]
    for name, cmd in parser.commands.items():
        out += ["", f"## `stlverify {name}`", "", "```text", text(cmd), "```"]
    return "\n".join(out) + "\n"


#: the width of the reference page's help texts
_REFERENCE_WIDTH = 100


def main(argv: Sequence[str] | None = None) -> int:
    """Run the ``stlverify`` command line and return its exit code (the module docstring's
    codes; also 4, nothing could be certified, and 130, interrupted).

    Parameters
    ----------
    argv : sequence of str, optional
        The arguments after the program's name; ``None``: ``sys.argv[1:]``.
    """
    args = build_parser().parse_args(argv)
    try:
        return int(args.run(args))
    except StlVerifyError as e:
        if isinstance(e, CertificationError) and e.refused:
            print(f"not certified: {e}", file=sys.stderr)
            return EXIT_NOT_CERTIFIED
        print(f"error: {_message(e)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:  # pragma: no cover
        print("interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
