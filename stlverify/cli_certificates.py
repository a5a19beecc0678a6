"""The command line's certificate commands: ``stlverify certify`` (a threshold certificate, a
first-order one, or one per agent) and ``stlverify verify-cert`` (the recheck of a stored
file against the spec), with what they print."""

from __future__ import annotations

import argparse
import json
import math
from typing import Any

import numpy as np

from .control.assessment import Assessment, assess
from .core.errors import StlVerifyError
from .control.spec import load_spec

__all__ = ["cmd_certify", "cmd_verify", "jsonable", "atomic_write", "CERT_RULES", "AGENT_BUNDLE"]


def atomic_write(path: str, text: str) -> None:
    """Write ``text`` to ``path`` whole or not at all (:func:`stlverify.testing.store.atomic_write`,
    imported on first use: the store is not needed to start the command line)."""
    from .testing.store import atomic_write as write

    write(path, text)


def jsonable(v: Any) -> Any:
    """``v`` with what JSON cannot hold made plain: non-finite floats as ``null``, numpy
    scalars as Python numbers, tuples as lists (recursively)."""
    if isinstance(v, float) and not math.isfinite(v):
        return None
    if isinstance(v, dict):
        return {k: jsonable(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [jsonable(x) for x in v]
    if isinstance(v, np.generic):
        return jsonable(v.item())
    return v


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
    from .control.law import phase_law

    if phase is None:
        phase = next((p.index for p in a.phases if p.start <= t < p.end), len(a.phases))
    if not 1 <= phase <= len(a.phases):
        raise StlVerifyError(f"--phase {phase}: the task has {len(a.phases)} phase(s)")
    # phase 1 starts from the spec's initial state; a later phase from the given state,
    # taken as the state at its switching time
    design_state = spec.x0 if phase == 1 else state
    return phase, phase_law(a, phase, design_state), design_state


CERT_RULES = ("etc", "etc-aniso", "etc-linear", "etc-path", "etc-path-agents")
#: the ``kind`` of the file ``certify --rule etc-path-agents`` writes: one certificate per agent
AGENT_BUNDLE = "stlverify-agent-certificates"


def cmd_certify(args: argparse.Namespace) -> int:
    from .certificate.records import Provenance
    from .certificate.threshold import BoxSearch, certify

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
    rule = "etc-aniso" if args.aniso else args.rule
    if rule in ("etc-linear", "etc-path", "etc-path-agents"):
        if args.splits or args.tangent:
            raise StlVerifyError(f"--splits and --tangent apply to the threshold rules (--rule etc or etc-aniso), not "
                                 f"to --rule {rule}")
        return _certify_first_order(args, spec, a, rule, phase, law, state, t, design_state)
    cert = certify(law, state, t, delta_u=spec.controller.delta_u, aniso=rule == "etc-aniso",
                   noise_bound=spec.noise.bound, provenance=Provenance(spec.digest, phase, design_state),
                   search=BoxSearch(splits=args.splits, tangent=args.tangent))
    if args.out:
        try:
            atomic_write(args.out, cert.dumps())
        except OSError as e:
            raise StlVerifyError(f"--out {args.out}: cannot write the certificate ({e})") from None
    summary = {"delta": cert.delta, "lipschitz": cert.lipschitz, "tau": cert.tau, "seconds": cert.seconds,
               "delta_x": dict(zip(labels, cert.delta_x.tolist())), "delta_t": cert.delta_t,
               "speed": dict(zip(labels, cert.speed.tolist())), "phase": phase, "t": t,
               "method": cert.method, "xi": [float(cert.enclosure.xi.lo), float(cert.enclosure.xi.hi)],
               "certificate": args.out}
    if args.json:
        print(json.dumps(jsonable(summary), indent=2))
    else:
        print(f"phase {phase} at t = {t:g}: {cert.method} certificate")
        print(f"  L_z      {cert.lipschitz:.6g}   (xi in [{summary['xi'][0]:.4f}, {summary['xi'][1]:.4f}] on the box)")
        if args.aniso:
            for lab, d, v in zip(labels, cert.delta_x, cert.speed):
                print(f"  delta    {lab:10s} {d:.4g}   (speed <= {v:.4g})")
            print(f"  delta_t  {cert.delta_t:.4g}")
        else:
            print(f"  delta    {cert.delta:.6g}   = min(delta_u / L_z, dx, dt), delta_u = {spec.controller.delta_u:g}")
        _print_tail(cert, args.out)
    return 0


def _print_tail(cert: Any, out: str | None) -> None:
    print(f"  tau      {cert.tau:.6g}   (no trigger before t + tau)")
    print(f"  time     {cert.seconds * 1e3:.2f} ms")
    if out:
        print(f"  written  {out}")


def _certify_first_order(args: argparse.Namespace, spec: Any, a: Assessment, rule: str, phase: int, law: Any,
                         state: np.ndarray, t: float, design_state: np.ndarray) -> int:
    from .certificate.path import certify_agents, certify_path
    from .certificate.records import CERT_SCHEMA, Provenance

    end = a.phases[phase - 1].end
    kw = dict(delta_u=spec.controller.delta_u, t_end=end, noise_bound=spec.noise.bound,
              max_pieces=1 if rule == "etc-linear" else 64, provenance=Provenance(spec.digest, phase, design_state))
    if rule == "etc-path-agents":
        certs = certify_agents(law, state, t, None, range(len(law.plant.agent_blocks())), **kw)
        text = json.dumps({"schema": CERT_SCHEMA, "kind": AGENT_BUNDLE, "rule": rule,
                           "certificates": [c.to_json() for c in certs]}, indent=1)
        cert = min(certs, key=lambda c: c.tau)
    else:
        cert = certify_path(law, state, t, **kw)
        certs, text = (cert,), cert.dumps()
    if args.out:
        try:
            atomic_write(args.out, text)
        except OSError as e:
            raise StlVerifyError(f"--out {args.out}: cannot write the certificate ({e})") from None
    if len(certs) > 1:
        return _print_agents(args, rule, phase, t, certs)
    summary = {"rule": rule, "pieces": len(cert.pieces), "horizon": cert.horizon, "tau": cert.tau,
               "expected_end": cert.expected_end, "seconds": cert.seconds, "phase": phase, "t": t,
               "method": cert.method, "certificate": args.out}
    if args.json:
        print(json.dumps(jsonable(summary), indent=2))
    else:
        print(f"phase {phase} at t = {t:g}: {cert.method} certificate ({rule})")
        print(f"  pieces   {len(cert.pieces)} along the predicted motion, covering [{t:g}, {cert.horizon:.6g}] s")
        print(f"  claim    |u_k - u_hat_k| <= |d + J (z - a)|_k + (W |z - a|)_k in each piece's box; the rule fires "
              f"at delta_u = {spec.controller.delta_u:g}")
        if math.isfinite(cert.expected_end):
            print(f"  expected to fire at t = {cert.expected_end:.6g} on the motion predicted without noise")
        _print_tail(cert, args.out)
    return 0


def _print_agents(args: argparse.Namespace, rule: str, phase: int, t: float, certs: Any) -> int:
    rows = [{"agent": c.agent[0] + 1, "pieces": len(c.pieces), "horizon": c.horizon, "tau": c.tau,
             "expected_end": c.expected_end} for c in certs]
    seconds = sum(c.seconds for c in certs)
    if args.json:
        print(json.dumps(jsonable({"rule": rule, "phase": phase, "t": t, "agents": rows, "seconds": seconds,
                                    "certificate": args.out}), indent=2))
        return 0
    print(f"phase {phase} at t = {t:g}: {len(certs)} agents' first-order certificates ({rule}), each on its own inputs")
    for r in rows:
        fire = f", expected to fire at t = {r['expected_end']:.6g}" if math.isfinite(r["expected_end"]) else ""
        print(f"  agent {r['agent']:<4d} {r['pieces']:3d} pieces to t = {r['horizon']:.6g}, tau {r['tau']:.3g} s{fire}")
    print(f"  time     {seconds * 1e3:.2f} ms")
    if args.out:
        print(f"  written  {args.out}")
    return 0


def cmd_verify(args: argparse.Namespace) -> int:
    from .certificate.threshold import parse_certificate, verify
    from .core.errors import CertificationError
    from .control.law import phase_law

    spec = load_spec(args.spec)
    try:
        with open(args.cert, encoding="utf-8") as fh:
            data = json.load(fh)
    except FileNotFoundError:
        raise StlVerifyError(f"{args.cert}: no such file") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        raise StlVerifyError(f"{args.cert}: not a readable JSON certificate ({e})") from None
    from .certificate.path import verify_path
    from .certificate.pieces import RULE, parse_path_certificate

    if isinstance(data, dict) and data.get("kind") == AGENT_BUNDLE:
        return _verify_agents(args, spec, data)
    first_order = isinstance(data, dict) and data.get("rule") == RULE and data.get("kind") == "stlverify-certificate"
    try:
        cert = (parse_path_certificate(data, spec.space.dim, spec.plant.m) if first_order
                else parse_certificate(data, spec.space.dim))
    except CertificationError as e:
        raise StlVerifyError(f"{args.cert}: {e}") from None
    a = assess(spec)
    phase = cert.phase if first_order else cert["phase"]
    if not 1 <= phase <= len(a.phases):
        raise StlVerifyError(f"{args.cert}: phase {phase} does not exist in {spec.source}")
    law = phase_law(a, phase, cert.design_state if first_order else cert["design_state"])
    check = verify_path if first_order else verify
    verdict = check(cert, law, delta_u=spec.controller.delta_u, spec_sha256=spec.digest, noise_bound=spec.noise.bound)
    if args.json:
        print(json.dumps({"holds": verdict.holds, "reasons": list(verdict.reasons)}))
    elif verdict.holds:
        print(f"{args.cert}: the certificate holds for {spec.source}")
    else:
        print(f"{args.cert}: the certificate does NOT hold for {spec.source}:")
        for r in verdict.reasons:
            print(f"  - {r}")
    return 0 if verdict.holds else 1


def _verify_agents(args: argparse.Namespace, spec: Any, data: dict[str, Any]) -> int:
    """verify-cert on the agents' certificates ``certify --rule etc-path-agents`` writes: each
    is rechecked on its own, and the file holds when every one does."""
    from .certificate.path import verify_path
    from .certificate.pieces import parse_path_certificate
    from .core.errors import CertificationError
    from .control.law import phase_law

    raw = data.get("certificates")
    if not isinstance(raw, list) or not raw or not all(isinstance(c, dict) for c in raw):
        raise StlVerifyError(f"{args.cert}: field 'certificates' must be a non-empty list of certificates")
    certs = []
    for i, c in enumerate(raw):
        try:
            certs.append(parse_path_certificate(c, spec.space.dim, spec.plant.m))
        except CertificationError as e:
            raise StlVerifyError(f"{args.cert}: certificates[{i}]: {e}") from None
    a = assess(spec)
    reasons: list[str] = []
    for i, cert in enumerate(certs):
        if not 1 <= cert.phase <= len(a.phases):
            raise StlVerifyError(f"{args.cert}: certificates[{i}]: phase {cert.phase} does not exist in {spec.source}")
        law = phase_law(a, cert.phase, cert.design_state)
        v = verify_path(cert, law, delta_u=spec.controller.delta_u, spec_sha256=spec.digest,
                        noise_bound=spec.noise.bound)
        who = f"agent {cert.agent[0] + 1}" if cert.agent is not None else f"certificates[{i}]"
        reasons += [f"{who}: {r}" for r in v.reasons]
    holds = not reasons
    if args.json:
        print(json.dumps({"holds": holds, "reasons": reasons, "certificates": len(certs)}))
    elif holds:
        print(f"{args.cert}: all {len(certs)} agents' certificates hold for {spec.source}")
    else:
        print(f"{args.cert}: the agents' certificates do NOT hold for {spec.source}:")
        for r in reasons:
            print(f"  - {r}")
    return 0 if holds else 1
