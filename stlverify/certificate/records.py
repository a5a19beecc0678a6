"""What every certificate file shares, whichever rule made it: the schema version, the
verdict of a recheck, the readers of its fields (each refusing a malformed one by name) and
the provenance check against the spec."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..control.law import PhaseLaw
from ..core.errors import CertificationError

__all__ = ["CERT_SCHEMA", "Provenance", "Verdict", "read_vector", "read_matrix", "read_number", "weaker",
           "provenance_reasons"]

Array = NDArray[np.float64]
CERT_SCHEMA = 1


@dataclass(frozen=True, slots=True)
class Provenance:
    """Where a certificate comes from, as it records it (so that a recheck can tell it was
    made for the spec it is checked against, and design the same law again); both rules'
    certificates record it.

    Parameters
    ----------
    spec_sha256 : str
        The spec's digest.
    phase : int
        The index (from 1) of the phase the law belongs to.
    design_state : array_like, shape (n,), optional
        The state the phase's funnel was designed from (the spec's initial state for phase 1,
        the state at the switch for a later one); the certified state if not given.
    """

    spec_sha256: str = ""
    phase: int = 1
    design_state: ArrayLike | None = None


@dataclass(frozen=True, slots=True)
class Verdict:
    holds: bool
    reasons: tuple[str, ...]


def read_vector(data: dict[str, Any], key: str, n: int | None = None) -> Array:
    """The field ``key`` as a vector of ``n`` (or any number of) finite numbers.

    Parameters
    ----------
    data : dict
        The certificate's decoded JSON (or a part of it).
    key : str
    n : int, optional
        The length it must have.

    Raises
    ------
    CertificationError
        Naming the field, where it is missing, not numbers, or of another length.
    """
    v = data.get(key)
    try:
        a = np.asarray(v, dtype=float)
    except (TypeError, ValueError):
        raise CertificationError(f"certificate field {key!r} is not a list of numbers") from None
    if a.ndim != 1 or (n is not None and a.size != n) or not np.all(np.isfinite(a)):
        raise CertificationError(f"certificate field {key!r} must hold {n if n is not None else 'some'} finite numbers")
    return a


def read_matrix(data: dict[str, Any], key: str, where: str = "", *, finite: bool = True) -> Array:
    """The field ``key`` as an array of numbers of any shape (an enclosure's bound may be
    infinite, never NaN).

    Parameters
    ----------
    data : dict
    key : str
    where : str
        A prefix for the field's name in a message (``"bounds.jacobian."``).
    finite : bool
        Whether infinite entries are refused too.
    """
    try:
        a = np.asarray(data.get(key), dtype=float)
    except (TypeError, ValueError):
        raise CertificationError(f"certificate field {where + key!r} is not an array of numbers") from None
    if a.dtype != np.float64 or np.any(np.isnan(a)) or (finite and not np.all(np.isfinite(a))):
        raise CertificationError(f"certificate field {where + key!r} must hold {'finite ' if finite else ''}numbers")
    return a


def read_number(data: dict[str, Any], key: str) -> float:
    """The field ``key`` as a finite number (not a boolean).

    Parameters
    ----------
    data : dict
    key : str
    """
    v = data.get(key)
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise CertificationError(f"certificate field {key!r} must be a finite number, got {v!r}")
    return float(v)


def weaker(name: str, stored: Array, recomputed: Array, side: str) -> list[str]:
    """Where ``stored`` claims more than ``recomputed`` supports: a lower end above the
    recomputed one (``side="lo"``) or an upper bound below it (``"hi"``); one reason naming
    the first such entry and how many there are.

    Parameters
    ----------
    name : str
        The field, for the message.
    stored, recomputed : ndarray
        The certificate's bound and the recomputed one, of the same shape (else one reason
        saying so).
    side : {"lo", "hi"}
    """
    if stored.shape != recomputed.shape:
        return [f"{name} has shape {stored.shape}, the recomputed bound {recomputed.shape}"]
    with np.errstate(invalid="ignore"):
        bad = stored > recomputed if side == "lo" else stored < recomputed
    if not np.any(bad):
        return []
    k = tuple(int(i) for i in np.argwhere(bad)[0])
    index = "".join(f"[{i}]" for i in k)
    word = "above the recomputed lower end" if side == "lo" else "below the recomputed bound"
    more = f" ({int(bad.sum())} entries)" if bad.sum() > 1 else ""
    return [f"{name}{index} = {float(stored[k]):.17g} is {word} {float(recomputed[k]):.17g}{more}"]


def provenance_reasons(cert_sha256: str, cert_noise: float, cert_funnel: dict[str, Any], law: PhaseLaw,
                        spec_sha256: str, noise_bound: float | None) -> list[str]:
    """What of a certificate's provenance does not match the spec: its digest, the noise it
    assumes, and the funnel it was certified in (every certificate kind records them).

    Parameters
    ----------
    cert_sha256, cert_noise, cert_funnel
        What the certificate records: the spec's digest, the noise bound, the funnel.
    law : PhaseLaw
        The spec's law of the certificate's phase.
    spec_sha256 : str
    noise_bound : float or None
        The spec's noise bound (``None``: not checked).
    """
    reasons: list[str] = []
    if cert_sha256 != spec_sha256:
        reasons.append("the certificate was made for another spec (sha256 differs)")
    if noise_bound is not None and cert_noise < noise_bound:
        reasons.append(f"the certificate assumes noise up to {cert_noise:g}, less than the spec's {noise_bound:g}")
    mine = law.funnel_json()
    if any(not isinstance(cert_funnel.get(k), (int, float)) or float(cert_funnel[k]) != v for k, v in mine.items()):
        reasons.append("the funnel in the certificate is not the one the spec designs from its design_state")
    return reasons
