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
        out = {"robustness": rho, "satisfied": rho > 0, "formula": str(formula), "trace": trace_path,
               "samples": len(signal), "t0": float(signal.times[0]), "t_end": float(signal.times[-1])}
        if math.isinf(rho):  # JSON has no infinity: robustness is null and this says which
            out["robustness_infinite"] = "+inf" if rho > 0 else "-inf"
        print(json.dumps(_jsonable(out)))
    else:
        verdict = "satisfied" if rho > 0 else "violated" if rho < 0 else "on the boundary"
        print(f"robustness at t = {signal.times[0]:g}: {rho:.10g}  ({verdict}; {len(signal)} samples)")
    return 0


def _parse_state(text: str, n: int, labels: list[str]) -> np.ndarray:
    parts = [p.strip() for p in text.split(",")]
    try:
        vals = [float(p) for p in parts]
    except ValueError:
        raise StlVerifyError(f"--state {text!r}: expected {n} comma-separated numbers ({', '.join(labels)})") from None
    if len(vals) != n or not all(math.isfinite(v) for v in vals):
        raise StlVerifyError(f"--state has {len(vals)} value(s) but the state has {n} ({', '.join(labels)})")
    return np.array(vals)


def _law_for(spec: Any, a: Assessment, phase: int | None, t: float, state: np.ndarray) -> tuple[int, Any, np.ndarray]:
    from .control import phase_law

    if phase is None:
        phase = next((p.index for p in a.phases if p.start <= t < p.end), len(a.phases))
    if not 1 <= phase <= len(a.phases):
        raise StlVerifyError(f"--phase {phase}: the task has {len(a.phases)} phase(s)")
    # phase 1 starts from the spec's initial state; a later phase from the given state,
    # taken as the state at its switching time
    design_state = spec.x0 if phase == 1 else state
    return phase, phase_law(a, phase, design_state), design_state


def _atomic_write(path: str, text: str) -> None:
    import os
    import tempfile

    folder = os.path.dirname(os.path.abspath(path))
    fd, tmp = tempfile.mkstemp(dir=folder, prefix=".cert-", suffix=".tmp")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def _cmd_certify(args: argparse.Namespace) -> int:
    from .certify import certify

    spec = load_spec(args.spec)
    a = assess(spec)
    labels = spec.space.labels()
    state = spec.x0 if args.state is None else _parse_state(args.state, spec.space.dim, labels)
    t = float(args.time)
    if not math.isfinite(t) or t < 0:
        raise StlVerifyError(f"--time {args.time}: expected a finite time >= 0")
    phase, law, design_state = _law_for(spec, a, args.phase, t, state)
    if args.splits < 0 or args.splits > 64:
        raise StlVerifyError(f"--splits {args.splits}: expected 0 to 64 bisections")
    cert = certify(law, state, t, delta_u=spec.controller.delta_u, aniso=args.aniso,
                   noise_bound=spec.noise.bound, spec_sha256=spec.digest, phase=phase, design_state=design_state,
                   splits=args.splits, tangent=args.tangent)
    if args.out:
        try:
            _atomic_write(args.out, cert.dumps())
        except OSError as e:
            raise StlVerifyError(f"--out {args.out}: cannot write the certificate ({e})") from None
    summary = {"delta": cert.delta, "lipschitz": cert.lipschitz, "tau": cert.tau, "seconds": cert.seconds,
               "delta_x": dict(zip(labels, cert.delta_x.tolist())), "delta_t": cert.delta_t,
               "speed": dict(zip(labels, cert.speed.tolist())), "phase": phase, "t": t,
               "method": cert.method, "xi": [float(cert.enclosure.xi.lo), float(cert.enclosure.xi.hi)],
               "certificate": args.out}
    if args.json:
        print(json.dumps(_jsonable(summary), indent=2))
    else:
        print(f"phase {phase} at t = {t:g}: {cert.method} certificate")
        print(f"  L_z      {cert.lipschitz:.6g}   (xi in [{summary['xi'][0]:.4f}, {summary['xi'][1]:.4f}] on the box)")
        if args.aniso:
            for lab, d, v in zip(labels, cert.delta_x, cert.speed):
                print(f"  delta    {lab:10s} {d:.4g}   (speed <= {v:.4g})")
            print(f"  delta_t  {cert.delta_t:.4g}")
        else:
            print(f"  delta    {cert.delta:.6g}   = min(delta_u / L_z, dx, dt), delta_u = {spec.controller.delta_u:g}")
        print(f"  tau      {cert.tau:.6g}   (no trigger before t + tau)")
        print(f"  time     {cert.seconds * 1e3:.2f} ms")
        if args.out:
            print(f"  written  {args.out}")
    return 0


def _cmd_verify(args: argparse.Namespace) -> int:
    from .certify import CertificationError, parse_certificate, verify
    from .control import phase_law

    spec = load_spec(args.spec)
    try:
        with open(args.cert, encoding="utf-8") as fh:
            data = json.load(fh)
    except FileNotFoundError:
        raise StlVerifyError(f"{args.cert}: no such file") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        raise StlVerifyError(f"{args.cert}: not a readable JSON certificate ({e})") from None
    try:
        cert = parse_certificate(data, spec.space.dim)
    except CertificationError as e:
        raise StlVerifyError(f"{args.cert}: {e}") from None
    a = assess(spec)
    if not 1 <= cert["phase"] <= len(a.phases):
        raise StlVerifyError(f"{args.cert}: phase {cert['phase']} does not exist in {spec.source}")
    law = phase_law(a, cert["phase"], cert["design_state"])
    verdict = verify(cert, law, delta_u=spec.controller.delta_u, spec_sha256=spec.digest)
    if args.json:
        print(json.dumps({"holds": verdict.holds, "reasons": list(verdict.reasons)}))
    elif verdict.holds:
        print(f"{args.cert}: the certificate holds for {spec.source}")
    else:
        print(f"{args.cert}: the certificate does NOT hold for {spec.source}:")
        for r in verdict.reasons:
            print(f"  - {r}")
    return 0 if verdict.holds else 1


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
    cp_ = sub.add_parser("certify", help="certify the triggering threshold delta_i at a state and time")
    cp_.add_argument("spec", help="spec file (TOML)")
    cp_.add_argument("--state", help="comma-separated state (default: the spec's initial state)")
    cp_.add_argument("--time", type=float, default=0.0, help="absolute time t_i (default 0)")
    cp_.add_argument("--phase", type=int, help="phase number (default: the phase running at --time)")
    cp_.add_argument("--aniso", action="store_true", help="one threshold per state component (beyond the paper)")
    cp_.add_argument("--splits", type=int, default=0,
                     help="bisections of the box per bound (tighter L_z, slower; default 0)")
    cp_.add_argument("--tangent", action="store_true",
                     help="also bound rho by concavity and the mean-value form at the box centre (slower)")
    cp_.add_argument("--json", action="store_true", help="print delta, lipschitz, tau, seconds, ... as JSON")
    cp_.add_argument("--out", help="write the certificate (JSON) here")
    cp_.set_defaults(run=_cmd_certify)
    vp = sub.add_parser("verify-cert", help="recheck a certificate from the spec and its box (exit 0 holds, 1 not)")
    vp.add_argument("cert", help="certificate written by certify --out")
    vp.add_argument("--spec", required=True, help="the spec it was made for")
    vp.add_argument("--json", action="store_true")
    vp.set_defaults(run=_cmd_verify)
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
