"""``numpy.linspace`` and ``numpy.geomspace`` for two float end points, to the bit, without
their argument handling.

The first-order certificate samples 17 points of every candidate piece and brackets its
Zeno bound on two 33-point geometric grids, and the trace samples every hold: a few calls
per update, each spending about 15 microseconds (linspace) or 40 (geomspace) converting
and checking its arguments for every dtype and shape numpy accepts.  These make the same
float operations numpy 2 makes for float end points (``arange * step + start``, the last
point set to ``stop``; ``10 ** linspace(log10 start, log10 stop)`` with both ends set
exactly), so the grids are numpy's to the bit (``tests/test_spacing.py``).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

__all__ = ["linspace", "geomspace"]

_RANGES: dict[int, NDArray[np.float64]] = {}


def _arange(num: int) -> NDArray[np.float64]:
    r = _RANGES.get(num)
    if r is None:
        r = _RANGES[num] = np.arange(num, dtype=float)
        r.flags.writeable = False
    return r


def linspace(start: float, stop: float, num: int) -> NDArray[np.float64]:
    """``numpy.linspace(start, stop, num)`` for float ``start`` and ``stop`` and ``num >= 2``.

    Parameters
    ----------
    start, stop : float
        The end points, both included.
    num : int
        The number of points, at least 2.
    """
    div = num - 1
    delta = float(stop) - float(start)
    step = delta / div
    y = (_arange(num) / div) * delta if step == 0 else _arange(num) * step  # numpy's branch for a zero step
    y += start
    y[-1] = stop
    return y


def geomspace(start: float, stop: float, num: int) -> NDArray[np.float64]:
    """``numpy.geomspace(start, stop, num)`` for positive float ``start`` and ``stop`` and
    ``num >= 2``.

    Parameters
    ----------
    start, stop : float
        The end points, both positive, both included exactly.
    num : int
        The number of points, at least 2.
    """
    if not (start > 0 and stop > 0):
        raise ValueError(f"geomspace({start!r}, {stop!r}): both end points must be positive")
    y = np.power(10.0, linspace(float(np.log10(np.float64(start))), float(np.log10(np.float64(stop))), num))
    y[0], y[-1] = start, stop
    return y
