"""Bounded additive noise ``w(t)`` with ``||w(t)||_inf <= W`` (paper eq. (1)).

Every noise is a callable ``w(t, x) -> (n,)`` with a ``bound`` and the times where it jumps
(``breakpoints``), so an integrator can stop there instead of stepping over a jump:

* :class:`ZeroNoise`;
* :class:`PiecewiseConstant`: explicit knots ``(times, values)``, or seeded knots every
  ``hold`` seconds drawn uniformly in ``[-W, W]^n``;
* :class:`Sinusoids`: ``w_j(t) = W sum_k a_jk sin(omega_k t + phi_jk)`` with
  ``sum_k |a_jk| <= 1``, so the bound holds at every t;
* :class:`WorstCase`: ``w = -W sign(grad rho(x))``, the input of norm W that lowers rho
  fastest (it maximises ``-grad rho . w`` over the inf-ball); it needs the gradient of the
  phase being run and is piecewise constant in x.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable, ClassVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..core.errors import SpecError
from ..control.spec import NoiseSpec

__all__ = ["Noise", "ZeroNoise", "PiecewiseConstant", "Sinusoids", "WorstCase", "noise_from_spec"]

Array = NDArray[np.float64]


class Noise:
    """Base class: ``w(t, x)``, its bound ``W`` and its jump times.

    ``constant_between_jumps`` says that ``w`` depends on neither ``t`` nor ``x`` between two
    :meth:`breakpoints`, so a held input's flow has the plant's closed form on each span.
    """

    bound: float
    n: int
    constant_between_jumps: ClassVar[bool] = False

    def __call__(self, t: float, x: Array) -> Array:
        raise NotImplementedError  # pragma: no cover - abstract: every noise model defines it

    def breakpoints(self, t0: float, t1: float) -> Array:
        """Times in ``(t0, t1)`` where ``w`` jumps."""
        return np.zeros(0)


@dataclass(frozen=True, slots=True)
class ZeroNoise(Noise):
    n: int
    bound: float = 0.0
    constant_between_jumps: ClassVar[bool] = True

    def __call__(self, t: float, x: Array) -> Array:
        return np.zeros(self.n)


@dataclass(frozen=True, slots=True, eq=False)
class PiecewiseConstant(Noise):
    """``w(t) = values[k]`` for ``times[k] <= t < times[k+1]`` (the last value holds on).

    Parameters
    ----------
    times : array_like, shape (K,)
        Strictly increasing knot times; ``w`` is zero before ``times[0]``.
    values : array_like, shape (K, n)
        Each row within ``[-bound, bound]``.
    bound : float
    """

    times: Array
    values: Array
    bound: float
    n: int = field(init=False)
    constant_between_jumps: ClassVar[bool] = True

    def __post_init__(self) -> None:
        t = np.asarray(self.times, dtype=float)
        v = np.asarray(self.values, dtype=float)
        if t.ndim != 1 or v.ndim != 2 or v.shape[0] != t.size or t.size == 0:
            raise SpecError(f"piecewise-constant noise: {t.size} knot times need a ({t.size}, n) array of values, "
                            f"got shape {v.shape}")
        if t.size > 1 and not np.all(np.diff(t) > 0):
            raise SpecError("piecewise-constant noise: knot times must be strictly increasing")
        if not (math.isfinite(self.bound) and self.bound >= 0):
            raise SpecError(f"noise bound W = {self.bound!r} must be a finite number >= 0")
        if np.any(np.abs(v) > self.bound):
            raise SpecError(f"piecewise-constant noise: a knot value exceeds the bound W = {self.bound:g} "
                            f"(largest |value| {float(np.abs(v).max()):g})")
        object.__setattr__(self, "times", t)
        object.__setattr__(self, "values", v)
        object.__setattr__(self, "n", int(v.shape[1]))

    @classmethod
    def seeded(cls, n: int, bound: float, *, hold: float, horizon: float, seed: int) -> "PiecewiseConstant":
        """Knots every ``hold`` seconds on ``[0, horizon]``, uniform in ``[-W, W]^n``."""
        if not (hold > 0 and math.isfinite(hold)):
            raise SpecError(f"noise hold = {hold!r} must be a positive number of seconds")
        k = max(1, int(math.ceil(horizon / hold)))
        rng = np.random.default_rng(seed)
        return cls(hold * np.arange(k), rng.uniform(-bound, bound, size=(k, n)), bound)

    def __call__(self, t: float, x: Array) -> Array:
        k = int(np.searchsorted(self.times, t, side="right")) - 1
        return np.zeros(self.n) if k < 0 else self.values[k].copy()

    def breakpoints(self, t0: float, t1: float) -> Array:
        return self.times[(self.times > t0) & (self.times < t1)]


@dataclass(frozen=True, slots=True, eq=False)
class Sinusoids(Noise):
    """``w_j(t) = bound * sum_k amp[j, k] sin(freq[k] t + phase[j, k])``, ``sum_k |amp[j, k]| <= 1``."""

    freq: Array
    amp: Array
    phase: Array
    bound: float
    n: int = field(init=False)

    def __post_init__(self) -> None:
        f = np.asarray(self.freq, dtype=float)
        a = np.asarray(self.amp, dtype=float)
        p = np.asarray(self.phase, dtype=float)
        if f.ndim != 1 or a.shape != (a.shape[0], f.size) or p.shape != a.shape:
            raise SpecError(f"sinusoid noise: amplitudes and phases must have shape (n, {f.size})")
        if np.any(np.abs(a).sum(axis=1) > 1 + 1e-12):
            raise SpecError("sinusoid noise: the amplitudes of each component must sum to at most 1 in absolute value")
        object.__setattr__(self, "freq", f)
        object.__setattr__(self, "amp", a)
        object.__setattr__(self, "phase", p)
        object.__setattr__(self, "n", int(a.shape[0]))

    @classmethod
    def seeded(cls, n: int, bound: float, freqs: ArrayLike, *, seed: int) -> "Sinusoids":
        f = np.asarray(freqs, dtype=float)
        rng = np.random.default_rng(seed)
        raw = rng.uniform(0.2, 1.0, size=(n, f.size))
        return cls(f, raw / raw.sum(axis=1, keepdims=True), rng.uniform(0, 2 * np.pi, size=(n, f.size)), bound)

    def __call__(self, t: float, x: Array) -> Array:
        w = self.bound * (self.amp * np.sin(self.freq * t + self.phase)).sum(axis=1)
        return np.clip(w, -self.bound, self.bound)  # rounding could exceed W by an ulp


@dataclass(frozen=True, slots=True, eq=False)
class WorstCase(Noise):
    """``w(x) = -W sign(grad rho(x))``: pushes rho down as fast as the bound allows."""

    gradient: Callable[[Array], Array]
    n: int
    bound: float

    def __call__(self, t: float, x: Array) -> Array:
        return -self.bound * np.sign(self.gradient(x))


def noise_from_spec(spec: NoiseSpec, n: int, *, horizon: float,
                    gradient: Callable[[Array], Array] | None = None) -> Noise:
    """The noise a spec's ``[noise]`` section describes, for a state of dimension ``n``.

    Parameters
    ----------
    spec : NoiseSpec
        The section: its kind, bound ``W``, seed and the kind's own settings.
    n : int
        The dimension of the state (and of ``w``).
    horizon : float
        The run's end, in seconds: piecewise-constant noise draws its knots on
        ``[0, horizon]`` (the last value holds on after it); the other kinds ignore it.
    gradient : callable, optional
        ``grad rho`` of the phase being run, ``x -> (n,)``; worst-case noise needs it (a
        :class:`~stlverify.core.errors.SpecError` without it), the other kinds ignore it.
    """
    if spec.kind == "zero":
        return ZeroNoise(n)
    if spec.kind == "piecewise_constant":
        return PiecewiseConstant.seeded(n, spec.bound, hold=spec.hold, horizon=horizon, seed=spec.seed)
    if spec.kind == "sinusoids":
        return Sinusoids.seeded(n, spec.bound, spec.frequencies, seed=spec.seed)
    if gradient is None:
        raise SpecError("worst-case noise needs the gradient of the phase being run")
    return WorstCase(gradient, n, spec.bound)
