"""The exception tree of stlverify.

Every error stlverify raises on purpose derives from :class:`StlVerifyError`, and each
subclass also derives from the builtin it refines, so callers can catch either.  Messages
say what was wrong, where (file, field, line and column), the offending value, and how to
fix it.  A library function names its own parameters (:class:`ParameterError` carries the
name, the value and the problem); the CLI maps a parameter to its flag, prints the message
and exits with code 2, or with 4 for a :class:`CertificationError` refusal (valid input
that has no certificate).  The structured fields (``reason``, ``parameter``, ``where``, the
failing verdict) are what callers decide on; the message is for people.
"""

from __future__ import annotations

import enum
from typing import Any

__all__ = [
    "StlVerifyError",
    "ParameterError",
    "SpecError",
    "ParseError",
    "FragmentError",
    "AssumptionError",
    "FunnelError",
    "PlantError",
    "DomainError",
    "TraceError",
    "OutsideFunnelError",
    "RefusalReason",
    "CertificationError",
    "ScenarioError",
    "CaseError",
    "PropertyFailure",
    "PlantCheckFailure",
]


class StlVerifyError(Exception):
    """Root of every error stlverify raises deliberately."""


class ParameterError(StlVerifyError, ValueError):
    """An argument of a library call that is out of its range.

    Parameters
    ----------
    parameter : str
        The argument's name as the function spells it (``max_examples``).
    value : object
        The value given (a list or tuple for a parameter that takes several).
    problem : str
        What it should be, or what went wrong with it (``expected at least 1``).
    """

    def __init__(self, parameter: str, value: Any, problem: str) -> None:
        self.parameter, self.value, self.problem = parameter, value, problem
        super().__init__(f"{parameter}={value!r}: {problem}")

    def __reduce__(self) -> tuple[Any, ...]:  # picklable across processes, fields and all
        return type(self), (self.parameter, self.value, self.problem)

    def as_flag(self, flag: str) -> str:
        """The message as the command line says it, with ``flag`` for the parameter
        (``--workers 0: expected at least 1``)."""
        shown = ", ".join(map(str, self.value)) if isinstance(self.value, (list, tuple)) else self.value
        return f"{flag} {shown}: {self.problem}"


class SpecError(StlVerifyError, ValueError):
    """A spec file or one of its fields is malformed or inconsistent."""


class ParseError(SpecError):
    """Formula text that does not follow the grammar.

    Parameters
    ----------
    message : str
        What was expected and what was found.
    text : str
        The whole formula text.
    position : int
        Offset of the offending character in ``text``.
    where : str, optional
        Where the text came from (``"examples/x.toml, task.formula"``).
    """

    def __init__(self, message: str, text: str, position: int, *, where: str = "") -> None:
        self.reason = message
        self.text = text
        self.position = max(0, min(position, len(text)))
        self.where = where
        before = text[: self.position]
        self.line = before.count("\n") + 1
        self.column = self.position - (before.rfind("\n") + 1) + 1
        line_text = text.split("\n")[self.line - 1]
        prefix = f"{where}: " if where else ""
        caret = " " * (self.column - 1) + "^"
        super().__init__(
            f"{prefix}line {self.line}, column {self.column}: {message}\n"
            f"    {line_text}\n    {caret}"
        )

    def located(self, where: str) -> "ParseError":
        """The same error, tagged with where the text came from."""
        return ParseError(self.reason, self.text, self.position, where=where)


class FragmentError(SpecError):
    """A formula outside the fragment the controller supports (paper eq. (3))."""


class AssumptionError(SpecError):
    """One of the paper's Assumptions 1 to 4 fails for the spec."""


class FunnelError(SpecError):
    """Funnel parameters that violate one of the paper's conditions (6) to (11)."""


class PlantError(SpecError):
    """A plant model that is malformed or violates Assumption 1."""


class DomainError(SpecError):
    """An expression that is not defined on a box where it must be enclosed: a divisor, a
    ``sqrt`` or ``log`` argument, a real power's base or a ``tan`` argument whose enclosure
    leaves that operation's domain.

    Parameters
    ----------
    message : str
        The operation, its argument, the box and the likely fix, in words.
    operation : str
        ``"division"``, ``"sqrt"``, ``"log"``, ``"tan"`` or ``"power"``.
    argument : str
        The argument's text, in the expression's own names.
    """

    def __init__(self, message: str, *, operation: str = "", argument: str = "") -> None:
        super().__init__(message)
        self.operation, self.argument = operation, argument

    def __reduce__(self) -> tuple[Any, ...]:  # picklable across processes, fields and all
        return _domain_error, (str(self), self.operation, self.argument)


class TraceError(StlVerifyError, ValueError):
    """A trace (CSV or array) that cannot be monitored."""


class OutsideFunnelError(StlVerifyError, ValueError):
    """The law is evaluated where ``xi`` is not in (-1, 0): eps is undefined there.

    Parameters
    ----------
    message : str
        The state's ``xi`` and time in words.
    xi : float
        The normalised error found there.
    t : float
        The absolute time.
    """

    def __init__(self, message: str, *, xi: float, t: float) -> None:
        super().__init__(message)
        self.xi, self.t = xi, t

    def __reduce__(self) -> tuple[Any, ...]:  # picklable across processes, fields and all
        return _outside_funnel, (str(self), self.xi, self.t)


class RefusalReason(enum.Enum):
    """Why a certificate was refused (or a stored one could not be read)."""

    OUTSIDE_FUNNEL = "the state is outside the funnel"
    NOT_FINITE = "the law or its Jacobian is not finite"
    NO_BOX = "no box around the state can be certified"
    PERIOD_TOO_LONG = "the certified hold is shorter than the check period"
    MALFORMED = "the certificate file is malformed"


class CertificationError(StlVerifyError, ValueError):
    """No certificate at this state and time (or a malformed stored one).

    Parameters
    ----------
    message : str
        Why, in words.
    reason : RefusalReason
        Which kind of refusal; :attr:`RefusalReason.MALFORMED` is bad input (a certificate
        file), every other reason is valid input that has no certificate.
    """

    def __init__(self, message: str, reason: RefusalReason = RefusalReason.MALFORMED) -> None:
        super().__init__(message)
        self.reason = reason

    @property
    def refused(self) -> bool:
        """Whether this is the certifier declining valid input (not a malformed file)."""
        return self.reason is not RefusalReason.MALFORMED


class ScenarioError(StlVerifyError, ValueError):
    """A scenario (e.g. the one of a stored counterexample) is malformed."""


class CaseError(StlVerifyError, ValueError):
    """A stored counterexample cannot be read (corrupt, wrong schema, invalid scenario)."""


class PropertyFailure(StlVerifyError, AssertionError):
    """A property's check failed on a scenario: an assertion of a suite, carrying what the
    store needs to keep the case.

    Parameters
    ----------
    prop : str
        The property (the suite's name for it).
    scenario : stlverify.testing.Scenario
        The scenario it failed on.
    verdict : stlverify.testing.Verdict
        The failed check's verdict.
    """

    def __init__(self, prop: str, scenario: Any, verdict: Any) -> None:
        super().__init__(f"{prop}: {verdict.check} fails: {verdict.message}")
        self.prop, self.scenario, self.verdict = prop, scenario, verdict


class PlantCheckFailure(StlVerifyError, AssertionError):
    """A plant model's enclosure or derivative that
    :func:`~stlverify.testing.plantcheck.check_plant` found wrong (what, where, by how much)."""


def _outside_funnel(message: str, xi: float, t: float) -> OutsideFunnelError:
    return OutsideFunnelError(message, xi=xi, t=t)


def _domain_error(message: str, operation: str, argument: str) -> DomainError:
    return DomainError(message, operation=operation, argument=argument)

