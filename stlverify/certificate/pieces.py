"""The first-order certificate as data: its pieces, the bound its claims are checked against,
and its JSON (:func:`parse_path_certificate`); :mod:`stlverify.certificate.path` makes and
rechecks it."""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .records import CERT_SCHEMA, read_number as _number
from ..core.errors import CertificationError

__all__ = ["Piece", "PathCertificate", "parse_path_certificate", "RULE", "BOUND_MARGIN"]

Array = NDArray[np.float64]

#: the ``rule`` field of the certificate's JSON
RULE = "first-order"
#: the rule fires at ``bound >= (1 - BOUND_MARGIN) delta_u``: room for the rounding of the
#: bound's own evaluation (a few ulp of its terms, far below this)
BOUND_MARGIN = 1e-12
#: the most matrix entries one batch of :meth:`PathCertificate.bound` gathers (points times
#: ``m (n + 1)``): a team's trace asked for 4,000 points at once, 2.7 GB per temporary with
#: 96 robots
TERMS_CHUNK = 1 << 21


@dataclass(frozen=True, slots=True, eq=False)
class Piece:
    """One piece ``[s0, s1)`` (absolute times) of a first-order certificate.

    ``anchor`` (n + 1,) is ``a = (x, t)``; ``d_lo, d_hi`` (m,) enclose ``u(a) - u_hat``;
    ``jac`` (m, n + 1) is ``J``; ``rem`` (m, n + 1) is ``W``; ``lo, hi`` (n + 1,) are the box
    in ``z``, whose time range is ``[s0, s1]``; ``vel_lo, vel_hi`` (n,) enclose ``x'`` over it.
    """

    s0: float
    s1: float
    anchor: Array
    d_lo: Array
    d_hi: Array
    jac: Array
    rem: Array
    lo: Array
    hi: Array
    vel_lo: Array  # an enclosure (n,) of x' over the box, noise included
    vel_hi: Array

    def bound(self, ts: Array, xs: Array) -> Array:
        """``|d + J (z - a)|_k + (W |z - a|)_k`` (N, m) at ``z = (xs, ts)``."""
        dz = np.column_stack([xs - self.anchor[:-1], ts - self.anchor[-1]])
        lin = dz @ self.jac.T
        return np.maximum(np.abs(self.d_lo + lin), np.abs(self.d_hi + lin)) + np.abs(dz) @ self.rem.T

    def reach_bound(self, ts: Array, xs: Array, reach: Array) -> Array:
        """The largest :meth:`bound` (N, m) over the boxes ``z +- reach`` (N, n + 1): the
        first term moves by at most ``|J| reach``, the remainder by ``W reach``."""
        return self.bound(ts, xs) + reach @ (np.abs(self.jac) + self.rem).T

    def to_json(self) -> dict[str, Any]:
        return {"t": [self.s0, self.s1], "anchor": self.anchor.tolist(),
                "d": {"lo": self.d_lo.tolist(), "hi": self.d_hi.tolist()},
                "jacobian": self.jac.tolist(), "remainder": self.rem.tolist(),
                "box": {"lo": self.lo.tolist(), "hi": self.hi.tolist()},
                "velocity": {"lo": self.vel_lo.tolist(), "hi": self.vel_hi.tolist()}}


@dataclass(frozen=True, slots=True, eq=False)
class PathCertificate:
    """A first-order certificate at ``z_i = (x, t)``: pieces covering ``[t, horizon]``.

    While the measured state at time ``s`` lies in the box of the piece that holds ``s``,
    ``|u_k(x(s), s) - u_hat_k| <= bound_k``; the rule fires when the bound reaches
    ``delta_u`` or the state leaves the box, and the hold ends at ``horizon`` at the latest.
    ``tau`` is the certified Zeno bound: no trigger comes sooner.
    """

    spec_sha256: str
    phase: int
    x: Array
    t: float
    u_hat: Array
    delta_u: float
    noise_bound: float
    pieces: tuple[Piece, ...]
    tau: float
    funnel: dict[str, float]
    design_state: Array
    gain: Array
    seconds: float
    method: str
    #: where the rule is predicted to fire on the motion predicted without noise (a hint for
    #: locating it; not part of the claim, so not written to the certificate's file)
    expected_end: float = math.nan
    #: an agent's certificate (:func:`certify_agents`): ``(index, inputs, states)``, the
    #: agent's index and its ranges ``(start, stop)`` of inputs and states.  Its ``u_hat``,
    #: ``d``, ``J`` and ``W`` are then the agent's rows alone, and its velocity enclosures
    #: hold whatever the other agents hold (see :func:`certify_agents`); ``None``: the whole input
    agent: tuple[int, tuple[int, int], tuple[int, int]] | None = None
    _stack: dict[str, Array] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        ps = self.pieces
        names = {"s0": "s0", "s1": "s1", "a": "anchor", "dlo": "d_lo", "dhi": "d_hi", "j": "jac", "w": "rem",
                 "lo": "lo", "hi": "hi", "vlo": "vel_lo", "vhi": "vel_hi"}
        object.__setattr__(self, "_stack", {k: np.array([getattr(p, v) for p in ps]) for k, v in names.items()})

    @property
    def horizon(self) -> float:
        return self.pieces[-1].s1

    @property
    def speed(self) -> Array:
        """``|x_j'|`` bound (n,) over all the boxes."""
        return np.maximum(np.abs(self._stack["vlo"]), np.abs(self._stack["vhi"])).max(axis=0)

    @property
    def threshold(self) -> float:
        return self.delta_u * (1.0 - BOUND_MARGIN)

    def _piece_of(self, ts: Array) -> Array:
        return np.clip(np.searchsorted(self._stack["s0"], ts, side="right") - 1, 0, len(self.pieces) - 1)

    def _terms(self, k: Array, lo: Array, hi: Array) -> Array:
        """:meth:`_terms_reference`'s answer, computed by its compiled twin
        (:func:`stlverify.certificate._pathkernel.terms`, the same float operations in the
        same order), which gathers no matrix per point: a team's trace asked for 8,000
        points of a 144 x 145 ``J``."""
        from ._pathkernel import terms

        st = self._stack
        return terms(np.ascontiguousarray(k, dtype=np.int64), np.ascontiguousarray(lo, dtype=float),
                     np.ascontiguousarray(hi, dtype=float), st["j"], st["w"], st["dlo"], st["dhi"])

    def _terms_reference(self, k: Array, lo: Array, hi: Array) -> Array:
        """The largest bound (N, m) of piece ``k[q]`` over ``z - a`` in ``[lo_q, hi_q]``:
        ``d + J (z - a)`` in midpoint-radius form keeps the sign of ``J dz``."""
        # the products are summed by numpy's pairwise sum along a contiguous row, which the
        # compiled look-ahead reproduces (einsum's order depends on the CPU's vector unit)
        st = self._stack
        m, width = st["j"].shape[1], st["j"].shape[2]
        step = max(1, TERMS_CHUNK // (m * width))  # points per chunk: each gathers an (m, n + 1) matrix
        if k.size > step:  # in chunks of points, each point's floats as in one call
            return np.concatenate([self._terms_reference(k[i:i + step], lo[i:i + step], hi[i:i + step])
                                   for i in range(0, k.size, step)])
        mid, rad = 0.5 * (lo + hi), 0.5 * (hi - lo)
        jac = st["j"][k]
        centre = (jac * mid[:, None, :]).sum(axis=-1) + 0.5 * (st["dlo"][k] + st["dhi"][k])
        radius = (np.abs(jac) * rad[:, None, :]).sum(axis=-1) + 0.5 * (st["dhi"][k] - st["dlo"][k])
        far = np.maximum(np.abs(lo), np.abs(hi))
        return np.abs(centre) + radius + (st["w"][k] * far[:, None, :]).sum(axis=-1)

    def _at(self, ts: Array, xs: Array) -> tuple[Array, Array, Array]:
        k = self._piece_of(ts)
        dz = np.column_stack([xs, ts]) - self._stack["a"][k]
        return k, dz, self._terms(k, dz, dz)

    def bound(self, ts: ArrayLike, xs: ArrayLike) -> Array:
        """The claim at each ``(t, x)`` (N, m): NaN where ``x`` is outside the box of the
        piece that holds ``t``, or ``t`` outside ``[t_i, horizon]``."""
        ts, xs = np.asarray(ts, dtype=float), np.atleast_2d(np.asarray(xs, dtype=float))
        k, _, out = self._at(ts, xs)
        st = self._stack
        inside = _inside(xs, st["lo"][k, :-1], st["hi"][k, :-1]) & (ts >= st["s0"][k]) & (ts <= st["s1"][k])
        out[~inside] = np.nan
        return out

    def margin(self, ts: ArrayLike, xs: ArrayLike) -> Array:
        """Positive while the rule holds at ``(t, x)`` (N,): ``delta_u`` minus the bound, or
        the distance to the box's faces, whichever is smaller."""
        ts, xs = np.asarray(ts, dtype=float), np.atleast_2d(np.asarray(xs, dtype=float))
        k, _, terms = self._at(ts, xs)
        st = self._stack
        face = np.minimum(xs - st["lo"][k, :-1], st["hi"][k, :-1] - xs).min(axis=1)
        return np.minimum(self.threshold - terms.max(axis=1), face)

    def safe(self, ts: ArrayLike, xs: ArrayLike, h: ArrayLike) -> Array:
        """Whether, from each measured ``(t, x)``, the rule cannot fire within ``h`` (N,):
        :meth:`safe_reference`'s answer, computed by its compiled twin
        (:func:`stlverify.certificate._pathkernel.reach_safe`), which performs the same float
        operations in the same order, one point at a time."""
        from ._pathkernel import reach_safe

        ts = np.ascontiguousarray(ts, dtype=float).reshape(-1)
        xs = np.ascontiguousarray(np.broadcast_to(np.atleast_2d(np.asarray(xs, dtype=float)), (ts.size, self.x.size)))
        hs = np.ascontiguousarray(np.broadcast_to(np.asarray(h, dtype=float), ts.shape))
        if np.any(hs < 0):
            raise ValueError("safe(): a look-ahead h must be >= 0")
        st = self._stack
        return reach_safe(ts, xs, hs, st["s0"], st["s1"], st["vlo"], st["vhi"], st["lo"], st["hi"], st["a"],
                          st["j"], st["w"], st["dlo"], st["dhi"], float(self.horizon), float(self.threshold))

    def safe_reference(self, ts: ArrayLike, xs: ArrayLike, h: ArrayLike) -> Array:
        """Whether, from each measured ``(t, x)``, the rule cannot fire within ``h`` (N,).

        For every piece ``k`` that ``[t, t + h]`` meets, during its part ``[t + e_a, t + e_b]``
        the state has moved by ``e V`` with ``e`` in ``[e_a, e_b]`` and ``V`` the hull of the
        velocity enclosures of the pieces it has passed through (valid while it stays in their
        boxes, which is what is checked); that reach box must lie in piece ``k``'s box, and
        the bound over it (the first-order term with its sign, by midpoint and radius) must
        stay below ``delta_u``.  Beyond ``horizon`` nothing is safe."""
        ts, xs = np.asarray(ts, dtype=float), np.atleast_2d(np.asarray(xs, dtype=float))
        n_q = ts.size
        hs = np.broadcast_to(np.asarray(h, dtype=float), ts.shape)
        ok = ts + hs <= self.horizon
        k0, k1 = self._piece_of(ts), self._piece_of(np.minimum(ts + hs, self.horizon))
        width = int((k1 - k0).max()) + 1 if n_q else 1
        ks = np.minimum(k0[:, None] + np.arange(width)[None, :], k1[:, None])  # (N, C), the last piece repeated
        st = self._stack
        vlo = np.minimum.accumulate(st["vlo"][ks], axis=1)  # the hull of the velocities passed through
        vhi = np.maximum.accumulate(st["vhi"][ks], axis=1)
        ea = np.maximum(st["s0"][ks] - ts[:, None], 0.0)
        eb = np.maximum(np.minimum(st["s1"][ks], (ts + hs)[:, None]) - ts[:, None], ea)
        rlo = np.minimum(ea[..., None] * vlo, eb[..., None] * vlo)
        rhi = np.maximum(ea[..., None] * vhi, eb[..., None] * vhi)
        base = xs[:, None, :]
        inside = np.all((base + rlo >= st["lo"][ks][..., :-1]) & (base + rhi <= st["hi"][ks][..., :-1]), axis=2)
        dx = base - st["a"][ks][..., :-1]
        dt = ts[:, None] - st["a"][ks][..., -1]
        lo = np.concatenate([dx + rlo, (dt + ea)[..., None]], axis=2).reshape(-1, xs.shape[1] + 1)
        hi = np.concatenate([dx + rhi, (dt + eb)[..., None]], axis=2).reshape(-1, xs.shape[1] + 1)
        low = (self._terms_reference(ks.ravel(), lo, hi).max(axis=1) <= self.threshold).reshape(ks.shape)
        return ok & np.all(inside & low, axis=1)

    def to_json(self) -> dict[str, Any]:
        return {
            "schema": CERT_SCHEMA, "kind": "stlverify-certificate", "rule": RULE, "method": self.method,
            "spec_sha256": self.spec_sha256, "phase": self.phase,
            "z": {"x": self.x.tolist(), "t": self.t}, "u_hat": self.u_hat.tolist(),
            "delta_u": self.delta_u, "noise_bound": self.noise_bound, "horizon": self.horizon, "tau": self.tau,
            "funnel": self.funnel, "design_state": self.design_state.tolist(), "gain": self.gain.tolist(),
            "seconds": self.seconds, "pieces": [p.to_json() for p in self.pieces],
            **({} if self.agent is None else
               {"agent": {"index": self.agent[0], "inputs": list(self.agent[1]), "states": list(self.agent[2])}}),
        }

    @property
    def rows(self) -> slice:
        """The inputs the claim speaks of: the agent's, or all."""
        return slice(*self.agent[1]) if self.agent is not None else slice(0, self.u_hat.size)

    def dumps(self) -> str:
        return json.dumps(self.to_json(), indent=1)

    def digest(self) -> str:
        return hashlib.sha256(self.dumps().encode()).hexdigest()


def _inside(xs: Array, lo: Array, hi: Array) -> Array:
    return np.all((xs >= lo) & (xs <= hi), axis=1)


# -- reading and rechecking --------------------------------------------------------------------------
def _vec(data: dict[str, Any], key: str, size: int, where: str) -> Array:
    try:
        a = np.asarray(data.get(key), dtype=float)
    except (TypeError, ValueError):
        raise CertificationError(f"certificate field {where}{key!r} is not a list of numbers") from None
    if a.shape != (size,) or not np.all(np.isfinite(a)):
        raise CertificationError(f"certificate field {where}{key!r} must hold {size} finite numbers")
    return a


def _mat(data: Any, shape: tuple[int, int], where: str) -> Array:
    try:
        a = np.asarray(data, dtype=float)
    except (TypeError, ValueError):
        raise CertificationError(f"certificate field {where} is not a matrix of numbers") from None
    if a.shape != shape or not np.all(np.isfinite(a)):
        raise CertificationError(f"certificate field {where} must be a {shape[0]} x {shape[1]} matrix of finite numbers")
    return a


def _velocity(data: dict[str, Any], n: int, where: str) -> tuple[Array, Array]:
    v = data.get("velocity")
    if not isinstance(v, dict):
        raise CertificationError(f"certificate field {where}velocity is missing or not an object with 'lo' and 'hi'")
    return _vec(v, "lo", n, where + "velocity."), _vec(v, "hi", n, where + "velocity.")


def parse_path_certificate(data: dict[str, Any], n: int, m: int) -> PathCertificate:
    """The :class:`PathCertificate` a JSON object stands for; raises
    :class:`~stlverify.certificate.threshold.CertificationError` naming the first malformed field.

    Parameters
    ----------
    data : dict
        The decoded JSON of a first-order certificate.
    n : int
        The dimension of the spec's state.
    m : int
        The number of the plant's inputs.
    """
    if data.get("schema") != CERT_SCHEMA:
        raise CertificationError(f"certificate schema {data.get('schema')!r} is not the supported {CERT_SCHEMA}")
    full_m = m
    for key in ("z", "funnel"):
        if not isinstance(data.get(key), dict):
            raise CertificationError(f"certificate field {key!r} is missing or not an object")
    raw = data.get("pieces")
    if not isinstance(raw, list) or not raw:
        raise CertificationError("certificate field 'pieces' must be a non-empty list")
    agent = _agent_field(data.get("agent"), n, m)
    if agent is not None:
        m = agent[1][1] - agent[1][0]  # the agent's rows alone
    pieces = []
    for i, p in enumerate(raw):
        w = f"pieces[{i}]."
        if not isinstance(p, dict) or not isinstance(p.get("d"), dict) or not isinstance(p.get("box"), dict):
            raise CertificationError(f"certificate field pieces[{i}] must be an object with 'd' and 'box'")
        span = _vec(p, "t", 2, w)
        pieces.append(Piece(float(span[0]), float(span[1]), _vec(p, "anchor", n + 1, w), _vec(p["d"], "lo", m, w + "d."),
                            _vec(p["d"], "hi", m, w + "d."), _mat(p.get("jacobian"), (m, n + 1), w + "jacobian"),
                            _mat(p.get("remainder"), (m, n + 1), w + "remainder"), _vec(p["box"], "lo", n + 1, w + "box."),
                            _vec(p["box"], "hi", n + 1, w + "box."), *_velocity(p, n, w)))
    phase = data.get("phase")
    if not isinstance(phase, int) or isinstance(phase, bool):
        raise CertificationError("certificate field 'phase' must be an integer")
    return PathCertificate(str(data.get("spec_sha256", "")), phase, _vec(data["z"], "x", n, "z."),
                           _number(data["z"], "t"), _vec(data, "u_hat", m, ""), _number(data, "delta_u"),
                           _number(data, "noise_bound"), tuple(pieces), _number(data, "tau"),
                           dict(data["funnel"]), _vec(data, "design_state", n, ""),
                           _mat(data.get("gain"), (full_m, full_m), "gain"), float(data.get("seconds", 0.0) or 0.0),
                           str(data.get("method", RULE)), math.nan, agent)


def _agent_field(raw: Any, n: int, m: int) -> tuple[int, tuple[int, int], tuple[int, int]] | None:
    """The ``agent`` field of an agent's certificate: its index and its ranges of inputs and
    states, each inside the spec's; ``None`` where absent (a certificate of the whole input)."""
    if raw is None:
        return None
    ok = isinstance(raw, dict) and isinstance(raw.get("index"), int) and not isinstance(raw.get("index"), bool)
    spans = []
    for key, size in (("inputs", m), ("states", n)):
        v = raw.get(key) if isinstance(raw, dict) else None
        good = (isinstance(v, list) and len(v) == 2 and all(isinstance(e, int) and not isinstance(e, bool) for e in v)
                and 0 <= v[0] < v[1] <= size)
        ok = ok and good
        spans.append((int(v[0]), int(v[1])) if good else (0, 0))
    if not ok or raw["index"] < 0:
        raise CertificationError("certificate field 'agent' must be an object with an 'index' >= 0 and 'inputs' and "
                                 f"'states' ranges [start, stop) inside the spec's {m} inputs and {n} states")
    return int(raw["index"]), spans[0], spans[1]
