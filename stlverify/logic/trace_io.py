"""Reading traces from CSV: a header row, time first, then named state components.

A scalar component is one column named after it (``th1``); a vector component ``p1`` of
dimension d is the columns ``p1[0]`` ... ``p1[d-1]``.  Columns may come in any order.
"""

from __future__ import annotations

import csv
import math
import re
from pathlib import Path

import numpy as np

from ..core.errors import TraceError
from .formula import StateSpace
from .semantics import Signal

__all__ = ["read_csv_trace"]

_VEC = re.compile(r"^([A-Za-z_][A-Za-z0-9_]*)\[(\d+)\]$")


def _space_from_header(columns: list[str], src: str) -> StateSpace:
    dims: dict[str, set[int]] = {}
    order: list[str] = []
    for col in columns:
        m = _VEC.match(col)
        name, idx = (m.group(1), int(m.group(2))) if m else (col, -1)
        if not name.isidentifier():
            raise TraceError(f"{src}: column {col!r} is not a component name; use names like x or p[0]")
        if name not in dims:
            dims[name] = set()
            order.append(name)
        if idx in dims[name]:
            raise TraceError(f"{src}: column {col!r} appears twice")
        dims[name].add(idx)
    out: list[tuple[str, int]] = []
    for name in order:
        idx = dims[name]
        if idx == {-1}:
            out.append((name, 1))
        elif -1 in idx or idx != set(range(len(idx))):
            raise TraceError(f"{src}: the columns of {name!r} must be {name}[0] to {name}[d-1], "
                             f"got indices {sorted(i for i in idx if i >= 0)}")
        else:
            out.append((name, len(idx)))
    return StateSpace.from_dims(out, where=f"{src}: header")


def read_csv_trace(path: str | Path, space: StateSpace | None = None) -> tuple[StateSpace, Signal]:
    """Read a CSV trace; infer the state space from the header unless ``space`` is given.

    Parameters
    ----------
    path : str or Path
        The CSV file (UTF-8): a header row, the time column first (whatever its name), then
        the state columns, one sample per row; blank rows are skipped.
    space : StateSpace or None
        The state space to read: its columns (:meth:`StateSpace.labels`) are picked by name,
        in its order, and other columns are ignored.  ``None`` infers it from the header, every
        column after the first being a state column.

    Returns
    -------
    space : StateSpace
        ``space`` as given, or the one inferred from the header.
    signal : Signal
        The sample times and the states in the order of ``space``.

    Raises
    ------
    TraceError
        Naming the file, the line and the column of anything malformed.
    """
    src = str(path)
    try:
        with open(path, newline="", encoding="utf-8") as fh:
            reader = csv.reader(fh)
            rows = [(reader.line_num, r) for r in reader]  # each row with its line in the file
    except FileNotFoundError:
        raise TraceError(f"{src}: no such file") from None
    except (OSError, UnicodeDecodeError, csv.Error) as e:
        raise TraceError(f"{src}: cannot read the trace ({e})") from None
    rows = [(line, r) for line, r in rows if r and any(c.strip() for c in r)]
    if len(rows) < 2:
        raise TraceError(f"{src}: a trace needs a header row and at least one sample")
    header = [c.strip() for c in rows[0][1]]
    if len(header) < 2:
        raise TraceError(f"{src}: the header needs a time column and at least one state column")
    columns = header[1:]
    if space is None:
        space = _space_from_header(columns, src)
    labels = space.labels()
    missing = [lab for lab in labels if lab not in columns]
    if missing:
        raise TraceError(f"{src}: the header lacks column(s) {', '.join(missing)} for the spec's state "
                         f"({', '.join(labels)})")
    pick = [columns.index(lab) + 1 for lab in labels]
    data = _numbers(rows[1:], header, src)
    try:
        return space, Signal(data[:, 0], data[:, pick])
    except TraceError as e:
        raise TraceError(f"{src}: {e}") from None


def _numbers(numbered: list[tuple[int, list[str]]], header: list[str], src: str) -> np.ndarray:
    """The samples as an array, shape (len(numbered), len(header)), from ``(line, row)``
    pairs (each row with its line in the file); on anything malformed the rows are read one
    cell at a time, to say which line and column."""
    rows = [r for _, r in numbered]
    try:
        with np.errstate(all="ignore"):
            data = np.array(rows, dtype=float)
        if data.shape == (len(rows), len(header)) and np.all(np.isfinite(data)):
            return data
    except ValueError:  # a ragged row or a cell that is not a number
        pass
    data = np.empty((len(rows), len(header)))
    for k, (i, row) in enumerate(numbered):
        if len(row) != len(header):
            raise TraceError(f"{src}, line {i}: {len(row)} values for {len(header)} columns")
        for j, cell in enumerate(row):
            try:
                v = float(cell)
            except ValueError:
                raise TraceError(f"{src}, line {i}, column {header[j]!r}: {cell.strip()!r} is not a number") from None
            if not math.isfinite(v):
                raise TraceError(f"{src}, line {i}, column {header[j]!r}: {cell.strip()!r} is not finite")
            data[k, j] = v
    return data
