"""Argument checks in one place, as Hypothesis's ``internal/validation.py``: what a number,
a count or a choice must be, said once, and raised as a :class:`ParameterError` naming the
parameter, or reported as a problem for a caller that says where the value came from (a spec
file's field, a stored case's key).
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Collection
from typing import Any

from .errors import ParameterError

__all__ = ["number_problem", "check_count", "check_choice"]


def number_problem(value: Any, *, positive: bool = False, nonnegative: bool = False) -> str | None:
    """What is wrong with ``value`` as a finite real number of that kind, or ``None``.

    Parameters
    ----------
    value : object
        The value to check (a ``bool`` is not a number here, though Python says it is).
    positive : bool
        It must be ``> 0``.
    nonnegative : bool
        It must be ``>= 0``.

    Returns
    -------
    str or None
        ``"expected a positive number"`` and the like, to follow the value's name.
    """
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(float(value)):
        return "expected a number"
    if positive and not value > 0:
        return "expected a positive number"
    if nonnegative and value < 0:
        return "expected a number >= 0"
    return None


def check_count(parameter: str, value: Any, *, at_least: int = 1) -> int:
    """``value`` as an int of at least ``at_least``, or :class:`ParameterError`.

    Parameters
    ----------
    parameter : str
        The argument's name, for the message.
    value : object
        What was given (an integer, numpy's too; a bool is not a count).
    at_least : int
        The smallest value allowed.
    """
    if type(value) is int and value >= at_least:  # the common case, without the ABC check below (30 us in a run)
        return value
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < at_least:
        raise ParameterError(parameter, value, f"expected at least {at_least}")
    return int(value)


def check_choice(parameter: str, value: Any, choices: Collection[Any], *, why: str = "") -> Any:
    """``value`` if it is one of ``choices``, else :class:`ParameterError` listing them.

    Parameters
    ----------
    parameter, value
        As for :func:`check_count`.
    choices : collection
        The values allowed, in the order the message lists them.
    why : str, optional
        What the choices mean, appended to the message.
    """
    if value not in choices:
        raise ParameterError(parameter, value, f"expected one of {', '.join(map(str, choices))}"
                             + (f" ({why})" if why else ""))
    return value
