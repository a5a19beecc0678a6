"""The exception tree of stlverify.

Every error stlverify raises on purpose derives from :class:`StlVerifyError`, and each
subclass also derives from the builtin it refines, so callers can catch either.  Messages
say what was wrong, where (file, field, line and column), the offending value, and how to
fix it; the CLI prints them as they are and exits with code 2.
"""

from __future__ import annotations

__all__ = [
    "StlVerifyError",
    "SpecError",
    "ParseError",
    "FragmentError",
    "AssumptionError",
    "FunnelError",
    "PlantError",
    "TraceError",
]


class StlVerifyError(Exception):
    """Root of every error stlverify raises deliberately."""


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


class TraceError(StlVerifyError, ValueError):
    """A trace (CSV or array) that cannot be monitored."""
