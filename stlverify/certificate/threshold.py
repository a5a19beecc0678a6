"""The paper's rule: the certified triggering threshold ``delta_i`` and its Zeno bound.

Over the trigger box ``Z = {x : |x_j - x_ij| <= d_j} x [t_i, t_i + d_t]`` the law's Jacobian
is enclosed factor by factor (:mod:`stlverify.certificate.enclosure`), and ``L_z``, the
exact interval inf-norm of the enclosure (max row sum of magnitudes), bounds
``||u(z) - u(z')||_inf <= L_z ||z - z'||_inf`` on the convex box.

:func:`certify` then searches the box size for the largest certified
``delta_i = min(delta_u / L_z, d_x, d_t)`` (``L_z`` is non-decreasing in the box), or, with
``aniso=True``, per-component thresholds ``delta_ij`` proportional to each component's speed
bound with ``sum_j mag(J_kj) delta_ij + mag(J_kt) delta_it <= delta_u`` for every row ``k``.
It never returns an uncertified number: where no box can be certified it raises
:class:`CertificationError` saying why.  :func:`verify` rechecks a stored certificate from
the spec's law and the stored box alone.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
import math
import time
from dataclasses import dataclass, field
from typing import Any, Callable, NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..control.law import PhaseLaw
from ..core.errors import CertificationError, OutsideFunnelError, RefusalReason
from ..core.validation import check_count
from ..core.intervals import Interval, row_sum_max_up
from .enclosure import LawEnclosure, NoBox, compiled_law, enclose_refined, kernel_module, point_magnitudes, speed_bound
from .records import (CERT_SCHEMA, Provenance, Verdict, provenance_reasons, read_matrix, read_number, read_vector,
                      weaker)

__all__ = ["Certificate", "BoxSearch", "certify", "from_compiled", "verify", "parse_certificate", "zeno_bound",
           "THRESHOLD_MARGIN"]

Array = NDArray[np.float64]


# -- the certificate -----------------------------------------------------------------------------
@dataclass(frozen=True, slots=True, eq=False)
class Certificate:
    """A certified threshold at ``z_i = (x_i, t_i)`` and everything needed to recheck it."""

    spec_sha256: str
    phase: int
    x: Array
    t: float
    box_lo: Array  # the certified box in x
    box_hi: Array
    t_hi: float  # the certified box in t is [t, t_hi]
    u_hat: Array
    lipschitz: float
    delta: float  # isotropic threshold (the min over components for aniso)
    delta_x: Array  # per-component thresholds (all equal to delta if isotropic)
    delta_t: float
    speed: Array  # v_ij: bounds of |x_j'| over the trigger region
    tau: float
    noise_bound: float
    seconds: float
    funnel: dict[str, float]
    design_state: Array
    #: the box's enclosure, or the function that computes it on first use (the compiled
    #: certificate needs only ``row_mag``; the enclosure is for the report)
    _enclosure: "LawEnclosure | Callable[[], LawEnclosure]" = field(repr=False)
    row_mag: Array = field(repr=False, default_factory=lambda: np.zeros((0, 0)))  # refined |J| bounds
    splits: int = 0
    tangent: bool = False
    aniso: bool = False  # one threshold per component (beyond the paper), else the paper's one

    @property
    def enclosure(self) -> LawEnclosure:
        """Every intermediate bound over the certified box (:class:`LawEnclosure`)."""
        got = self._enclosure
        if not isinstance(got, LawEnclosure):
            got = got()
            object.__setattr__(self, "_enclosure", got)
        return got

    def __reduce__(self) -> tuple[Any, ...]:
        self.enclosure  # computed first: the function that computes it on demand does not pickle
        return self.__class__, tuple(getattr(self, f.name) for f in dataclasses.fields(self))

    @property
    def method(self) -> str:
        """How it was certified, for people and the file: ``iso-interval``, ``aniso-interval-split2``..."""
        return (("aniso" if self.aniso else "iso") + "-interval" + (f"-split{self.splits}" if self.splits else "")
                + ("-tangent" if self.tangent else ""))

    def to_json(self) -> dict[str, Any]:
        return {
            "schema": CERT_SCHEMA,
            "kind": "stlverify-certificate",
            "spec_sha256": self.spec_sha256,
            "phase": self.phase,
            "z": {"x": self.x.tolist(), "t": self.t},
            "box": {"x_lo": self.box_lo.tolist(), "x_hi": self.box_hi.tolist(), "t_lo": self.t, "t_hi": self.t_hi},
            "u_hat": self.u_hat.tolist(),
            "lipschitz": self.lipschitz,
            "delta": self.delta,
            "delta_x": self.delta_x.tolist(),
            "delta_t": self.delta_t,
            "speed": self.speed.tolist(),
            "tau": self.tau,
            "noise_bound": self.noise_bound,
            "method": self.method,
            "seconds": self.seconds,
            "funnel": self.funnel,
            "design_state": self.design_state.tolist(),
            "bounds": self.enclosure.to_json(),
            "row_mag": self.row_mag.tolist(),
            "splits": self.splits,
            "tangent": self.tangent,
        }

    def dumps(self) -> str:
        return json.dumps(self.to_json(), indent=1)

    def digest(self) -> str:
        return hashlib.sha256(self.dumps().encode()).hexdigest()


def zeno_bound(delta_x: Array, delta_t: float, speed: Array) -> float:
    """``tau_i = min(delta_t, min_j delta_j / v_j)``, rounded down: no trigger comes sooner.

    With one threshold ``delta`` for all components this is the paper's Lemma 2 bound
    ``delta min(1, 1 / v)`` with ``v = max_j v_j``.

    Parameters
    ----------
    delta_x : ndarray, shape (n,)
        The per-component thresholds ``delta_j``, in the state's units.
    delta_t : float
        The threshold in time, in seconds.
    speed : ndarray, shape (n,)
        Bounds ``v_j`` of ``|x_j'|`` over the trigger region (:func:`speed_bound`); a
        component with ``v_j = 0`` sets no limit.
    """
    with np.errstate(divide="ignore", over="ignore"):
        per_comp = np.where(speed > 0, delta_x / np.maximum(speed, 1e-300), np.inf)
    return math.nextafter(float(min(delta_t, float(per_comp.min()))), 0.0)


def _box(x: Array, d: Array) -> Interval:
    return Interval.around(x, d)


@functools.lru_cache(maxsize=64)
def _funnel_json(law: PhaseLaw) -> dict[str, float]:
    """``law.funnel_json()``, once per law (each certificate stores its own copy)."""
    return law.funnel_json()


DEFAULT_SPLITS = 0
#: the search certifies ``delta_u / L (1 - THRESHOLD_MARGIN)``: room for the rounding of the
#: load's own evaluation
THRESHOLD_MARGIN = 64 * np.finfo(float).eps
#: :func:`certify`'s default search settings (``max_evals``, ``rel_tol``), which the closed
#: loop's compiled update (:func:`stlverify.sim.loop._fused_update`) uses too
_MAX_EVALS, _REL_TOL = 24, 0.05


@dataclass(frozen=True, slots=True)
class BoxSearch:
    """How :func:`certify` searches the box size and encloses each box.

    Parameters
    ----------
    splits : int
        Bisections of the box per evaluation (the tighter, slower tier; 0 by default, see
        docs/benchmarks.md for the measured trade-off).
    max_evals : int
        The most scales the search evaluates (each one box, enclosed with ``splits``
        bisections).
    rel_tol : float
        The search stops once the best certified scale is within this fraction of the upper
        end of its bracket.
    tangent : bool
        The tangent bound on rho of :func:`~stlverify.certificate.enclosure.enclose_law` for
        every box (numpy only, so it also sets the engine of the point evaluation to numpy).
    engine : {"auto", "numpy", "kernel"}
        The enclosure's implementation, as in :func:`~stlverify.certificate.enclosure.enclose_law`.
    """

    splits: int = DEFAULT_SPLITS
    max_evals: int = _MAX_EVALS
    rel_tol: float = _REL_TOL
    tangent: bool = False
    engine: str = "auto"


@dataclass(frozen=True, slots=True)
class _Request:
    """One certification's inputs, as each of its steps reads them (``started``: when it
    started, ``time.perf_counter``)."""

    law: PhaseLaw
    x: Array
    t: float
    delta_u: float
    aniso: bool
    noise_bound: float
    provenance: Provenance
    search: BoxSearch
    started: float

    def evaluate(self, c: float, weights: Array) -> "tuple[LawEnclosure, Array] | NoBox":
        """The enclosure of the box ``x +- c w[:n]`` x ``[t, t + c w[n]]`` (the search
        evaluates its scales with it)."""
        d = c * weights
        box = _box(self.x, d[:-1])
        return enclose_refined(self.law, box.lo, box.hi, self.t, self.t + d[-1], splits=self.search.splits,
                               weights=weights, tangent=self.search.tangent, engine=self.search.engine)

    def refused(self, reason: NoBox | None) -> CertificationError:
        return CertificationError(f"no box around the state at t = {self.t:g} can be certified: {reason}",
                                  RefusalReason.NO_BOX)


class _Found(NamedTuple):
    """A search's certified box, by the names of the compiled call's
    :class:`~stlverify.certificate._kernel.FusedCertificate` (:func:`_certificate` reads
    either)."""

    scale: float
    box_scale: float
    weights: Array
    thresholds: Array
    row_mag: Array
    speed: Array
    box_lo: Array
    box_hi: Array
    lipschitz: float
    tau: float
    u_hat: Array


def certify(law: PhaseLaw, x: ArrayLike, t: float, *, delta_u: float, aniso: bool = False,
            noise_bound: float = 0.0, scale_hint: float | None = None, provenance: Provenance = Provenance(),
            search: BoxSearch = BoxSearch()) -> Certificate:
    """The largest certified threshold at ``(x, t)`` that the box search finds.

    Parameters
    ----------
    law : PhaseLaw
    x : array_like, shape (n,)
    t : float
        Absolute time.
    delta_u : float
        The bound ``||u - u_hat||_inf <= delta_u`` to certify.
    aniso : bool
        Per-component thresholds (beyond the paper) instead of the paper's single one.
    noise_bound : float
        ``W`` with ``||w||_inf <= W``, for the Zeno bound.
    scale_hint : float, optional
        Where to start the box search, e.g. the previous trigger's scale in a closed loop.
    provenance : Provenance
        What the certificate records about where it comes from.
    search : BoxSearch
        How the box size is searched and each box enclosed.

    Raises
    ------
    CertificationError
        Outside the funnel, or where no positive box can be certified.
    """
    engine, tangent = search.engine, search.tangent
    law_kernel = compiled_law(law) if engine != "numpy" and not tangent else None
    kernel = kernel_module() if law_kernel is not None else None  # JIT compilation is start-up, not certification
    check_count("max_evals", search.max_evals)
    req = _Request(law, np.asarray(x, dtype=float), t, delta_u, aniso, noise_bound, provenance, search,
                   time.perf_counter())
    compiled = law_kernel if search.splits <= 0 else None
    if compiled is not None:
        fused = kernel.certify_point(law, compiled, req.x, float(t), delta_u, noise_bound, aniso, scale_hint,
                                     search.max_evals, search.rel_tol, THRESHOLD_MARGIN)
        if fused is not None:  # the whole certificate in one compiled call; the report's enclosure on demand
            if not fused.found:
                raise req.refused(req.evaluate(fused.failed_at, fused.weights))  # type: ignore[arg-type]
            return _from_fused(req, fused)
    return _searched(req, compiled, scale_hint)


def _searched(req: _Request, compiled: Any, scale_hint: float | None) -> Certificate:
    """:func:`certify` step by step in Python: ``u_hat``, the point's ``|J|``, the box's
    shape, the search (compiled where ``compiled`` is the kernel's law), the speed and Zeno
    bounds."""
    law, xa, t, n = req.law, req.x, req.t, req.x.size
    u_hat = _u_at_the_point(law, xa, float(t))
    j0 = point_magnitudes(law, xa, float(t), "numpy" if req.search.tangent else req.search.engine)
    if not np.all(np.isfinite(j0)):
        raise _not_finite(t)
    weights, c0 = _search_weights(law, xa, u_hat, j0, req.delta_u, req.noise_bound, req.aniso)
    if compiled is not None:
        best, reason = _compiled_search(req, compiled, weights, c0, scale_hint)
    else:
        best, reason = _search_scale(functools.partial(req.evaluate, weights=weights), weights, c0, req.delta_u,
                                     scale_hint, req.search.max_evals, req.search.rel_tol)
    if best is None:
        raise req.refused(reason)
    scale, box_scale, enc, mag = best
    thresholds = scale * weights
    speed = speed_bound(law, _box(xa, thresholds[:n]), u_hat, req.noise_bound)
    box = _box(xa, (box_scale * weights)[:n])
    found = _Found(scale, box_scale, weights, thresholds, mag, speed, box.lo, box.hi, row_sum_max_up(mag),
                   zeno_bound(thresholds[:n], float(thresholds[n]), speed), u_hat)
    return _certificate(req, found, enc)


def _certificate(req: _Request, found: Any, enclosure: "LawEnclosure | Callable[[], LawEnclosure]") -> Certificate:
    """The :class:`Certificate` of a search's result ``found`` (a :class:`_Found`, or the
    compiled call's :class:`~stlverify.certificate._kernel.FusedCertificate`)."""
    xa, t, w, th = req.x, req.t, found.weights, found.thresholds
    n, prov = xa.size, req.provenance
    # positionally, in the order of _CERTIFICATE_FIELDS (keywords cost 2 us more, at every update
    # of a closed loop; tests/test_certify.py holds that tuple to the class's fields)
    return Certificate(prov.spec_sha256, prov.phase, xa.copy(), float(t), found.box_lo, found.box_hi,
                       float(t + found.box_scale * w[n]), found.u_hat, found.lipschitz,
                       float(th.min()) if req.aniso else float(found.scale), th[:n].copy(), float(th[n]), found.speed,
                       found.tau, float(req.noise_bound), time.perf_counter() - req.started,
                       dict(_funnel_json(req.law)),
                       np.asarray(prov.design_state if prov.design_state is not None else xa, dtype=float),
                       enclosure, found.row_mag, req.search.splits, req.search.tangent, req.aniso)


#: :class:`Certificate`'s fields in the order :func:`_certificate` passes them
_CERTIFICATE_FIELDS = ("spec_sha256", "phase", "x", "t", "box_lo", "box_hi", "t_hi", "u_hat", "lipschitz", "delta",
                       "delta_x", "delta_t", "speed", "tau", "noise_bound", "seconds", "funnel", "design_state",
                       "_enclosure", "row_mag", "splits", "tangent", "aniso")


def _from_fused(req: _Request, fused: Any) -> Certificate:
    """The certificate from the compiled call's result ``fused`` (a
    :class:`~stlverify.certificate._kernel.FusedCertificate` that found a box); its report's
    enclosure is computed on first use."""
    return _certificate(req, fused, functools.partial(_enclosure_at, req, fused.box_scale, fused.weights))


def from_compiled(law: PhaseLaw, x: Array, t: float, fused: Any, noise_bound: float, aniso: bool,
                  started: float) -> Certificate:
    """:func:`certify`'s certificate from the compiled call's result ``fused``, with the
    closed loop's arguments (no spec digest, phase 1, no bisections, the default engine);
    for the closed loop's compiled update (:func:`stlverify.sim.loop._fused_update`), which
    certifies and scans in one call.  Its ``seconds`` include that call's scan.

    Parameters
    ----------
    law : PhaseLaw
    x : ndarray, shape (n,)
    t : float
        The update's state and absolute time.
    fused : FusedCertificate
        The compiled call's result (:class:`stlverify.certificate._kernel.FusedCertificate`),
        one that found a box.
    noise_bound : float
    aniso : bool
        As for :func:`certify`.
    started : float
        When the certification started (``time.perf_counter``).
    """
    return _from_fused(_Request(law, x, t, math.nan, aniso, noise_bound, Provenance(), BoxSearch(), started), fused)


def _enclosure_at(req: _Request, c: float, weights: Array) -> LawEnclosure:
    """The enclosure of the box of scale ``c`` that a compiled certificate certified."""
    return _enclosed(req.evaluate(c, weights))


def _enclosed(got: "tuple[LawEnclosure, Array] | NoBox") -> LawEnclosure:
    """The enclosure of a box the compiled search certified (a :class:`NoBox` there would be
    the two implementations disagreeing)."""
    if isinstance(got, NoBox):  # pragma: no cover - the kernel and this module disagree
        raise RuntimeError(f"the compiled certificate's box fails when enclosed again: {got}")
    return got[0]


def _not_finite(t: float) -> CertificationError:
    return CertificationError(f"the law or its Jacobian is not finite at t = {t:g} (eps saturated or a kink)",
                              RefusalReason.NOT_FINITE)


def _u_at_the_point(law: PhaseLaw, x: Array, t: float) -> Array:
    """``u_hat = u(x, t)``; :class:`CertificationError` where it is undefined (outside the
    funnel) or not finite."""
    try:
        u_hat = law.u(x, t)
    except OutsideFunnelError as e:
        raise CertificationError(f"cannot certify at t = {t:g}: {e}", RefusalReason.OUTSIDE_FUNNEL) from None
    if not np.all(np.isfinite(u_hat)):
        raise _not_finite(t)
    return u_hat


def _search_weights(law: PhaseLaw, x: Array, u_hat: Array, j0: Array, delta_u: float, noise_bound: float,
                    aniso: bool) -> tuple[Array, float]:
    """The box's shape ``w`` (n + 1,), its half-widths being ``c w``, and the search's upper
    end ``c0 = delta_u / L`` at the point: all ones for the paper's single threshold."""
    n = x.size
    l0 = float(np.abs(j0).sum(axis=1).max())
    s0 = delta_u / l0 if l0 > 0 else 1.0
    if not aniso:
        return np.ones(n + 1), s0
    # weights: how fast each component moves, over a box of the isotropic scale
    w = speed_bound(law, _box(x, np.full(n, s0)), u_hat, noise_bound)
    # d_j = c v_j and d_t = c make every component reach its threshold at the same time c
    # (time moves at speed 1); the floor keeps a still component's threshold positive
    w = np.append(np.maximum(w, 1e-6 * max(float(w.max()), 1.0)), 1.0)
    weights = w / w.max()
    # with d_j = c w_j, row k needs c * sum_j M_kj w_j <= delta_u; start at the point value
    return weights, delta_u / max(float((np.abs(j0) * weights).sum(axis=1).max()), 1e-300)


def _compiled_search(req: _Request, compiled: Any, weights: Array, c0: float, scale_hint: float | None
                     ) -> tuple[tuple[float, float, LawEnclosure, Array] | None, NoBox | None]:
    """:func:`_search_scale`'s answer from its compiled twin
    (:func:`stlverify.certificate._kernel.search`), which runs the same search on the
    kernel's enclosures without leaving compiled code; the chosen box (or, when none could
    be certified, the last that failed) is then enclosed once more here, for the
    certificate's factors or the failure's reason.  :func:`_search_scale` runs where the
    compiled search declines (a row of ``J`` longer than numpy's pairwise block)."""
    from . import _kernel

    evaluate = functools.partial(req.evaluate, weights=weights)
    got = _kernel.search(req.law, compiled, req.x, req.t, weights, c0, req.delta_u, scale_hint, req.search.max_evals,
                         req.search.rel_tol, THRESHOLD_MARGIN)
    if got is None:
        return _search_scale(evaluate, weights, c0, req.delta_u, scale_hint, req.search.max_evals, req.search.rel_tol)
    found, scale, c, failed_at = got[:4]
    if not found:
        reason = evaluate(failed_at)
        if not isinstance(reason, NoBox):  # pragma: no cover - the two searches disagree
            raise RuntimeError(f"the compiled search failed the box of scale {failed_at!r}, which encloses")
        return None, reason
    enc = evaluate(c)
    if isinstance(enc, NoBox):  # pragma: no cover - the two searches disagree
        raise RuntimeError(f"the compiled search certified the box of scale {c!r}, which fails: {enc}")
    return (scale, c, *enc), None


def _search_scale(evaluate: Callable[[float], "tuple[LawEnclosure, Array] | NoBox"], weights: Array, c0: float,
                  delta_u: float, scale_hint: float | None, max_evals: int, rel_tol: float
                  ) -> tuple[tuple[float, float, LawEnclosure, Array] | None, NoBox | None]:
    """The largest certified scale the search finds: ``(certified, evaluated scale, enclosure,
    |J|)`` or ``None``, and the last box's failure.

    Each evaluation at scale c brackets the optimum s* (where s = delta_u / L(s)): with
    cap = delta_u / L(c), s* lies between c and cap, because L is non-decreasing in the box.
    The certified value there is min(c, cap); the search stops once it is within ``rel_tol``
    of the bracket."""
    best: tuple[float, float, LawEnclosure, Array] | None = None
    reason: NoBox | None = None
    lo_b, hi_b = 0.0, c0
    c = 0.7 * c0  # L(s) > L0 for every box, so s* < c0
    if scale_hint is not None and 0 < scale_hint < c0:
        c = scale_hint
    prev: tuple[float, float] | None = None  # (log c, g) of the last evaluation, g = log c - log cap
    for _ in range(max_evals):
        got = evaluate(c)
        if isinstance(got, NoBox):
            reason = got
            hi_b = min(hi_b, c)
            c = math.sqrt(lo_b * c) if lo_b > 0 else 0.25 * c
            prev = None
            continue
        enc, mag = got
        load = row_sum_max_up(mag * weights)
        # rounded down, with room for the rounding of the thresholds cap * w_j and of the
        # products M_kj * delta_j when the bound is rechecked
        cap = math.nextafter(delta_u / load * (1.0 - THRESHOLD_MARGIN), 0.0)
        lo_b, hi_b = max(lo_b, min(c, cap)), min(hi_b, max(c, cap))
        if best is None or min(c, cap) > best[0]:
            best = (min(c, cap), c, enc, mag)
        if best[0] >= (1.0 - rel_tol) * hi_b:
            break
        # secant on g(log s) = log s - log cap(s), kept inside the bracket
        here = (math.log(c), math.log(c) - math.log(cap))
        nxt = math.log(cap)  # the fixed-point step, used until there are two points
        if prev is not None and here[1] != prev[1]:
            nxt = here[0] - here[1] * (here[0] - prev[0]) / (here[1] - prev[1])
        prev = here
        lo_l, hi_l = math.log(max(lo_b, 1e-300)), math.log(hi_b)
        if not (lo_l < nxt < hi_l) or lo_b == 0.0:
            nxt = 0.5 * (lo_l + hi_l) if lo_b > 0 else min(nxt, hi_l)
        c = math.exp(nxt)
    return best, reason


def parse_certificate(data: object, n: int) -> dict[str, Any]:
    """Validate the JSON form of a certificate; raise :class:`CertificationError` if malformed.

    Parameters
    ----------
    data : object
        The decoded JSON (an object with ``"kind": "stlverify-certificate"``).
    n : int
        The dimension of the spec's state; every per-component field must have this length.

    Returns
    -------
    dict
        The fields :func:`verify` reads, vectors as arrays.
    """
    if not isinstance(data, dict) or data.get("kind") != "stlverify-certificate":
        raise CertificationError("not an stlverify certificate (no \"kind\": \"stlverify-certificate\")")
    if data.get("schema") != CERT_SCHEMA:
        raise CertificationError(f"certificate schema {data.get('schema')!r} is not the supported {CERT_SCHEMA}")
    for key in ("z", "box", "funnel"):
        if not isinstance(data.get(key), dict):
            raise CertificationError(f"certificate field {key!r} is missing or not an object")
    out = {
        "x": read_vector(data["z"], "x", n), "t": read_number(data["z"], "t"),
        "box_lo": read_vector(data["box"], "x_lo", n), "box_hi": read_vector(data["box"], "x_hi", n),
        "t_hi": read_number(data["box"], "t_hi"), "u_hat": read_vector(data, "u_hat"),
        "lipschitz": read_number(data, "lipschitz"), "delta": read_number(data, "delta"),
        "delta_x": read_vector(data, "delta_x", n), "delta_t": read_number(data, "delta_t"), "tau": read_number(data, "tau"),
        "noise_bound": read_number(data, "noise_bound"), "design_state": read_vector(data, "design_state", n),
        "funnel": data["funnel"], "phase": data.get("phase"), "spec_sha256": data.get("spec_sha256"),
        "splits": data.get("splits", 0), "tangent": data.get("tangent", False),
    }
    out["row_mag"] = read_matrix(data, "row_mag")
    out["speed"] = read_vector(data, "speed", n)
    bounds = data.get("bounds")
    if not isinstance(bounds, dict):
        raise CertificationError("certificate field 'bounds' is missing or not an object")
    out["bounds"] = {}
    for name, iv in bounds.items():
        if not isinstance(iv, dict):
            raise CertificationError(f"certificate field 'bounds.{name}' must be an object with 'lo' and 'hi'")
        out["bounds"][name] = (read_matrix(iv, "lo", f"bounds.{name}.", finite=False),
                               read_matrix(iv, "hi", f"bounds.{name}.", finite=False))
    if not isinstance(out["tangent"], bool):
        raise CertificationError("certificate field 'tangent' must be true or false")
    if not isinstance(out["splits"], int) or isinstance(out["splits"], bool) or not 0 <= out["splits"] <= 64:
        raise CertificationError("certificate field 'splits' must be an integer from 0 to 64")
    if not isinstance(out["phase"], int) or isinstance(out["phase"], bool):
        raise CertificationError("certificate field 'phase' must be an integer")
    return out


def verify(cert: dict[str, Any], law: PhaseLaw, *, delta_u: float, spec_sha256: str,
           noise_bound: float | None = None) -> Verdict:
    """Recheck a parsed certificate from the spec's law and the stored box alone.

    The stored bounds are not trusted: the enclosure is recomputed on the stored box, and
    every claim must follow from the recomputed one: each stored enclosure (``bounds``)
    must contain the recomputed one, each stored magnitude (``row_mag``, ``speed``,
    ``lipschitz``) be at least the recomputed one, and ``delta``, the thresholds and
    ``tau`` follow from them.

    Parameters
    ----------
    cert : dict
        The certificate as :func:`parse_certificate` returns it.
    law : PhaseLaw
        The law the spec designs for the certificate's phase from its ``design_state``.
    delta_u : float
        The spec's bound on ``||u - u_hat||_inf``, which the thresholds must respect.
    spec_sha256 : str
        The spec's digest, which must equal the certificate's.
    noise_bound : float, optional
        The spec's ``W``, which the certificate's must cover; not checked if ``None``.

    Returns
    -------
    Verdict
        ``holds``, and a reason for every claim that does not follow.
    """
    reasons = provenance_reasons(cert["spec_sha256"], cert["noise_bound"], cert["funnel"], law, spec_sha256,
                                  noise_bound)
    x, t = cert["x"], cert["t"]
    lo, hi = cert["box_lo"], cert["box_hi"]
    dx, dt = cert["delta_x"], cert["delta_t"]
    if not (np.all(lo <= x - dx) and np.all(x + dx <= hi) and t + dt <= cert["t_hi"] and np.all(dx > 0) and dt > 0):
        reasons.append("the trigger region is not inside the certified box (or a threshold is not positive)")
    steps = np.append(dx, dt)
    got = enclose_refined(law, lo, hi, t, cert["t_hi"], splits=cert["splits"], weights=steps / steps.max(),
                          tangent=cert["tangent"])
    if isinstance(got, NoBox):
        return Verdict(False, tuple(reasons + [f"the box cannot be certified: {got}"]))
    whole, mag = got
    reasons += weaker("row_mag", cert["row_mag"], mag, "hi")
    for name, iv in whole.to_json().items():
        if name not in cert["bounds"]:
            reasons.append(f"bounds.{name} is missing")
            continue
        lo_s, hi_s = cert["bounds"][name]
        reasons += weaker(f"bounds.{name}.lo", lo_s, np.asarray(iv["lo"], dtype=float), "lo")
        reasons += weaker(f"bounds.{name}.hi", hi_s, np.asarray(iv["hi"], dtype=float), "hi")
    lz = row_sum_max_up(mag)
    if cert["lipschitz"] < lz:
        reasons.append(f"claimed L_z = {cert['lipschitz']:.6g} is below the recomputed bound {lz:.6g}")
    load = row_sum_max_up(mag * steps)
    if not load <= delta_u:
        reasons.append(f"the thresholds allow ||u - u_hat||_inf up to {load:.6g} > delta_u = {delta_u:g}")
    if cert["delta"] > float(min(dx.min(), dt)):
        reasons.append("claimed delta exceeds the per-component thresholds")
    try:
        u_hat = law.u(x, t)
    except OutsideFunnelError as e:
        return Verdict(False, tuple(reasons + [str(e)]))
    if u_hat.shape != cert["u_hat"].shape or not np.allclose(u_hat, cert["u_hat"], rtol=1e-9, atol=1e-12):
        reasons.append("u_hat is not u(x_i, t_i)")
    else:  # the speed bound is of the input the certificate holds: its own u_hat, shown to be u(x_i, t_i)
        u_hat = cert["u_hat"]
    region = Interval.around(x, dx)
    speed = speed_bound(law, region, u_hat, cert["noise_bound"])
    reasons += weaker("speed", cert["speed"], speed, "hi")
    tau = zeno_bound(dx, dt, speed)
    if cert["tau"] > tau:
        reasons.append(f"claimed tau = {cert['tau']:.6g} exceeds the recomputed Zeno bound {tau:.6g}")
    return Verdict(not reasons, tuple(reasons))
