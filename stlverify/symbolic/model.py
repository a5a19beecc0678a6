"""A bundle with its numbers and names: the compiled side of one predicate or one agent.

:class:`Model` is what an expression predicate (:class:`~stlverify.logic.predicates.ExprPredicate`)
and an expression plant's agent (:class:`~stlverify.control.expression_plant.ExpressionPlant`) hold: the
trees, their :class:`~stlverify.symbolic.codegen.Bundle`, the exact values of its number
slots as floats (for the point functions) and as enclosing pairs of floats (for the
interval function), and the names of its coordinates for messages.  The compiled
functions are looked up on first use, per process (:func:`~stlverify.symbolic.compiled.functions`);
a model itself holds only data, so it pickles and compares by its trees.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..core.errors import DomainError
from .codegen import Bundle
from .tree import Node, decimal_text, enclose_fraction

__all__ = ["Model", "box_text", "OPERATION_FIXES"]

Array = NDArray[np.float64]

#: what each checked operation needs of its argument, and the usual fix
OPERATION_FIXES = {
    "division": ("the divisor {arg} may be 0", "keep it away from 0"),
    "sqrt": ("the argument {arg} of sqrt may be negative (or 0, where its derivative is needed)",
             "keep it positive"),
    "log": ("the argument {arg} of log may be 0 or negative", "keep it positive"),
    "tan": ("the argument {arg} of tan may reach a pole pi/2 + k pi", "keep it between two poles"),
    "power": ("the base {arg} of a real power may be negative (or 0 with an exponent <= 0)", "keep it positive"),
}


def box_text(names: tuple[str, ...], lo: Array, hi: Array) -> str:
    """``x in [lo, hi], y in [...]`` for messages.

    Parameters
    ----------
    names : tuple of str
        The coordinates' names.
    lo, hi : ndarray
        The box's bounds, one per name.
    """
    return ", ".join(f"{n} in [{a:.6g}, {b:.6g}]" for n, a, b in zip(names, np.asarray(lo).tolist(),
                                                                      np.asarray(hi).tolist()))


@dataclass(frozen=True, slots=True, eq=False)
class Model:
    """One bundle's trees, numbers and coordinate names.

    Parameters
    ----------
    bundle : Bundle
        What is compiled (its shape holds the slots' exact values).
    trees : tuple of Node
        The trees the bundle's shape was taken of.
    names : tuple of str
        The bundle's coordinates as the user wrote them, in its order.
    """

    bundle: Bundle
    trees: tuple[Node, ...]
    names: tuple[str, ...]
    slots: Array = field(init=False, repr=False)
    slots_lo: Array = field(init=False, repr=False)
    slots_hi: Array = field(init=False, repr=False)
    _functions: Any = field(init=False, repr=False, default=None)  # this process's, on first use

    def __post_init__(self) -> None:
        values = self.bundle.shape.slots
        pairs = [enclose_fraction(v) for v in values]
        object.__setattr__(self, "slots", np.array([float(v) for v in values], dtype=float))
        object.__setattr__(self, "slots_lo", np.array([p[0] for p in pairs], dtype=float))
        object.__setattr__(self, "slots_hi", np.array([p[1] for p in pairs], dtype=float))

    def __reduce__(self) -> tuple[Any, ...]:  # the derived arrays are rebuilt, the functions looked up again
        return Model, (self.bundle, self.trees, self.names)

    def functions(self) -> Any:
        """The compiled functions (:class:`~stlverify.symbolic.compiled.Functions`), loaded
        or generated on first use in this process."""
        got = self._functions
        if got is None:
            from .compiled import functions

            got = functions(self.bundle, self.trees)
            object.__setattr__(self, "_functions", got)
        return got

    def address(self, name: str) -> int:
        return self.functions().address(name)

    def point(self, name: str, ys: Array) -> Array:
        """The point function ``name`` at each row of ``ys`` (N, k): shape (N, width)."""
        from ._calls import point_rows

        fns = self.functions()
        rows = np.ascontiguousarray(np.asarray(ys, dtype=float).reshape(-1, max(self.bundle.nb, 1)))
        return point_rows(fns.address(name), rows, np.ascontiguousarray(self.slots), fns.widths[name])

    def interval(self, lo: Array, hi: Array, name: str = "interval") -> tuple[int, Array, Array]:
        """The interval function ``name`` over the box ``[lo, hi]`` (its arguments): its status
        (0 or the failed operation's number) and the outputs' bounds."""
        from ._calls import interval_once

        fns = self.functions()
        k = max(self.bundle.arguments(name), 1)
        blo = np.ascontiguousarray(np.asarray(lo, dtype=float).reshape(k))
        bhi = np.ascontiguousarray(np.asarray(hi, dtype=float).reshape(k))
        return interval_once(fns.address(name), blo, bhi, np.ascontiguousarray(self.slots_lo),
                             np.ascontiguousarray(self.slots_hi), fns.widths[name])

    def enclose(self, lo: Array, hi: Array, *, what: str, name: str = "interval") -> tuple[Array, Array]:
        """:meth:`interval`'s bounds, or :class:`DomainError` naming the operation, its
        argument, ``what`` (the expression in words) and the box."""
        status, out_lo, out_hi = self.interval(lo, hi, name)
        if status != 0:
            raise self.refusal(int(status), lo, hi, what=what, name=name)
        return out_lo, out_hi

    def render(self, text: str) -> str:
        """Text in the bundle's symbols (``y0``, ``c0``) in the user's names and numbers."""
        slots = self.bundle.shape.slots

        def number(m: re.Match[str]) -> str:
            v = slots[int(m.group(1))]
            d = decimal_text(v)
            return d if d is not None else f"({v.numerator}/{v.denominator})"

        out = re.sub(r"\by(\d+)\b", lambda m: self.names[int(m.group(1))], text)
        out = re.sub(r"\bc(\d+)\b", number, out)
        return out.replace("**", "^")

    def refusal(self, status: int, lo: Array, hi: Array, *, what: str, name: str = "interval") -> DomainError:
        """The :class:`DomainError` of the interval function's status ``status`` on the box."""
        ops = self.functions().operations.get(name, ())
        k = self.bundle.nb
        box = box_text(self.names, np.asarray(lo).reshape(-1)[:k], np.asarray(hi).reshape(-1)[:k])
        if not 1 <= status <= len(ops):
            return DomainError(f"{what}: its enclosure is not a number on the box {box} (an overflow); "
                               "make the box smaller or scale the expression", operation="overflow")
        op = ops[status - 1]
        arg = self.render(op.argument)
        problem, fix = OPERATION_FIXES[op.kind]
        fed = [k for k, used in enumerate(self.functions().feeds.get(name, ())) if status in used]
        where = ""
        if fed:
            label, tree = self.bundle.output(name, fed[0])
            where = f"{label} = {self.trees[tree]}: " if tree is not None and tree < len(self.trees) else f"{label}: "
        return DomainError(
            f"{what}: {where}{problem.format(arg=arg)} on the box {box} (in {self.render(op.expression)}); "
            f"{fix}: declare a domain for the plant's components that does (domain = {{ name = [lo, hi] }}), "
            "or rewrite the expression", operation=op.kind, argument=arg)
