"""The ``stlverify`` command line: a thin face over the library.

Exit codes: 0 success, 1 a checked property does not hold, 2 bad input (the message says
what, where and how to fix it; no traceback).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from typing import Any, Sequence

import numpy as np

from .assess import Assessment, assess
from .errors import StlVerifyError
from .formula import format_number
from .parser import parse
from .semantics import robustness
from .spec import load_spec
from .trace_io import read_csv_trace

__all__ = ["main"]


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # type: ignore[override]
        self.print_usage(sys.stderr)
        print(f"error: {message}", file=sys.stderr)
        raise SystemExit(2)


def _jsonable(v: Any) -> Any:
    if isinstance(v, float) and not math.isfinite(v):
        return None
    if isinstance(v, dict):
        return {k: _jsonable(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_jsonable(x) for x in v]
    if isinstance(v, np.generic):
        return _jsonable(v.item())
    return v


def _fmt(x: float | None, digits: int = 6) -> str:
    return "n/a" if x is None else f"{x:.{digits}g}"


def _render_spec(a: Assessment) -> str:
    s = a.spec
    lines = [
        f"spec     {s.source}  (sha256 {s.digest[:12]})",
        f"state    " + ", ".join(f"{c.name}[{c.dim}]" if c.dim > 1 else c.name for c in s.space.components)
        + f"  (n = {s.space.dim})",
        f"plant    {s.plant.describe()}",
        f"task     {s.task.kind}, {len(s.task.phases)} phase(s), eta = {format_number(s.eta)}, "
        f"predicates {s.controller.predicates.replace('_', ' ')}",
        f"         {s.formula}",
        "",
        "assumptions",
        f"  1    lambda_min(g g^T) = {a.lambda_min:.4g} > 0                      holds",
        f"  2    smooth conjunctions, eta = {format_number(s.eta)} > 0                        holds",
        f"  3    rho_opt > 0: " + ", ".join(_fmt(p.rho_opt, 4) for p in a.phases).ljust(38) + "holds",
        "  4.1  every psi concave                                      holds",
        "  4.2  {rho >= 0} bounded (2n convex programs)                holds",
    ]
    flagged = [w for p in a.phases for w in p.nonsmooth]
    if flagged:
        lines.append(f"  C^1  {len(flagged)} predicate(s) are not C^1 (the paper's predicates must be):  WARNING")
    lines.append("")
    for p in a.phases:
        lines.append(f"phase {p.index}  {p.phase.op}{p.phase.bounds}  window [{_fmt(p.window[0])}, {_fmt(p.window[1])}], "
                     f"runs from t = {_fmt(p.start)} to {_fmt(p.end)}")
        lines.append(f"  psi      {p.psi}")
        lines.append(f"  rho_opt  {p.rho_opt:.6g}" + ("" if p.rho_opt_smooth is None else
                     f"   (smooth equivalent: {p.rho_opt_smooth:.6g})"))
        for w in p.nonsmooth:
            lines.append(f"  not C^1  {w}")
        f = p.design.funnel
        if f is None:
            lines.append("  funnel   designed at the switching time from the state then; static checks pass")
        else:
            lines.append(f"  rho(x0)  {p.rho0:.6g}")
            lines.append(f"  funnel   rho_max {f.rho_max:.6g}  r {f.r:.6g}  gamma0 {f.gamma0:.6g}  gamma_inf "
                         f"{f.gamma_inf:.6g}  l {f.decay:.6g}  t* {p.design.t_star:.6g}  chi {p.design.chi:.4g}")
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
    rho = float(robustness(formula, signal)[0])
    if args.json:
        print(json.dumps(_jsonable({"robustness": rho, "satisfied": rho > 0, "formula": str(formula),
                                    "trace": trace_path, "samples": len(signal),
                                    "t0": float(signal.times[0]), "t_end": float(signal.times[-1])})))
    else:
        verdict = "satisfied" if rho > 0 else "violated" if rho < 0 else "on the boundary"
        print(f"robustness at t = {signal.times[0]:g}: {rho:.10g}  ({verdict}; {len(signal)} samples)")
    return 0


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="stlverify", description="Verify event-triggered STL controllers.")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)
    sp = sub.add_parser("spec", help="parse a spec, check Assumptions 1-4, report rho_opt and the funnels")
    sp.add_argument("file", help="spec file (TOML)")
    sp.add_argument("--json", action="store_true", help="print the report as JSON")
    sp.set_defaults(run=_cmd_spec)
    mp = sub.add_parser("monitor", help="exact robustness at time 0 of a CSV trace")
    mp.add_argument("inputs", nargs="+", metavar="SPEC TRACE.csv", help="a spec and a trace, or a trace with --formula")
    mp.add_argument("--formula", help="formula text instead of a spec; components are named by the CSV header")
    mp.add_argument("--json", action="store_true", help="print an object with the key 'robustness'")
    mp.set_defaults(run=_cmd_monitor)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return int(args.run(args))
    except StlVerifyError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:  # pragma: no cover
        print("interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
