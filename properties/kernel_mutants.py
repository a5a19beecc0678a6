"""Faults planted in a patched copy of the compiled kernel (``stlverify/certificate/_kernel.py``).

The kernel has no switch for faults: each mutant here is one textual edit of its source,
written to a module of its own outside the package, compiled by numba, and swapped in for
the kernel function for the duration of a ``with`` block (:func:`planted`).  Each edit must
match its line exactly once, so a change to the kernel that moves a term fails loudly here
(``properties/test_certifier_mutations.py`` checks every edit applies) instead of leaving a
mutant that plants nothing.

A copy compiles only the function its edit is in and the functions that call it (the
kernel's short driver ``_kernel`` and the threshold search ``_search`` that calls it); every
other function is the package's own, already compiled, and :func:`planted` swaps in each
function the copy compiled, so every compiled entry point runs the fault.  The copies are kept under the system's
temporary folder, named by the hash of their text, so numba's cache serves later runs on
the same machine.
"""

from __future__ import annotations

import ast
import contextlib
import hashlib
import importlib.util
import re
import sys
import tempfile
from pathlib import Path
from types import ModuleType
from typing import Iterator

import stlverify.certificate._kernel as kernel
from stlverify.testing.store import atomic_write

#: name -> (the kernel's line, its replacement): the same faults as the numpy reference's
#: seams in properties/test_certifier_mutations.py
EDITS = {
    "drop the time column": ("        J_lo[kk, n], J_hi[kk, n] = -phi, -plo  # the time column\n",
                             "        J_lo[kk, n], J_hi[kk, n] = 0.0, 0.0\n"),
    "drop the dg/dx term": ("                if 0 <= q < col_n[kk] and (D_lo[i, kk, q] != 0.0 or D_hi[i, kk, q] != 0.0):  "
                            "# the dg/dx term\n",
                            "                if False:\n"),
    "drop the covariance term of the Hessian": ("    if nl > 1:  # the covariance term of the soft-min's Hessian, sum_{i<j} w_i w_j "
                                                "(g_i - g_j)(g_i - g_j)^T\n",
                                                "    if False:\n"),
    "use eps where eps' belongs": ("    a_lo, a_hi = _mul(de_lo, de_hi, rglo, rghi)  # eps'(xi) / gamma\n",
                                   "    a_lo, a_hi = _mul(eps_lo, eps_hi, rglo, rghi)\n"),
}

_BUILT: dict[str, ModuleType] = {}


def _functions(source: str) -> dict[str, ast.FunctionDef]:
    return {n.name: n for n in ast.parse(source).body if isinstance(n, ast.FunctionDef)}


def _compiled(node: ast.FunctionDef) -> bool:
    """Whether the function is compiled (decorated with numba's ``njit``)."""
    return any("njit" in ast.unparse(d) for d in node.decorator_list)


def _callers(source: str, name: str) -> set[str]:
    """``name`` and every compiled function that calls it, directly or through others (the
    Python functions around them look the compiled ones up in the module at each call)."""
    functions = {f: node for f, node in _functions(source).items() if _compiled(node)}
    calls = {f: {c.func.id for c in ast.walk(node) if isinstance(c, ast.Call) and isinstance(c.func, ast.Name)}
             for f, node in functions.items()}
    found, grew = {name}, True
    while grew:
        more = {f for f, called in calls.items() if called & found} - found
        found, grew = found | more, bool(more)
    return found


def _stages() -> tuple[str, ...]:
    """The kernel's compiled stages: the module's functions that ``_kernel`` calls; every
    edit must be in one."""
    functions = _functions(Path(kernel.__file__).read_text())
    called = {c.func.id for c in ast.walk(functions["_kernel"])
              if isinstance(c, ast.Call) and isinstance(c.func, ast.Name)}
    return tuple(sorted(called & set(functions)))


STAGES = _stages()


def _edited(name: str) -> tuple[str, str]:
    """The kernel's source with the edit ``name`` applied, and the function it is in."""
    source = Path(kernel.__file__).read_text()
    line, replacement = EDITS[name]
    if source.count(line) != 1:
        raise ValueError(f"kernel mutant {name!r}: its line occurs {source.count(line)} times in "
                         f"{kernel.__file__}, expected once: update properties/kernel_mutants.py")
    at = source[: source.index(line)].count("\n") + 1
    edited = next((f.name for f in _functions(source).values() if f.lineno <= at <= f.end_lineno), None)
    if edited not in STAGES:
        raise ValueError(f"kernel mutant {name!r}: its line is in {edited!r}, not in one of the stages {STAGES}")
    return source.replace(line, replacement), edited


def compiled_in_copy(name: str) -> set[str]:
    """The functions the copy with the edit ``name`` compiles: the edited stage and its callers."""
    source, edited = _edited(name)
    return _callers(source, edited)


def patched_source(name: str) -> str:
    """The kernel's source with the edit ``name`` applied, its relative imports made absolute
    (the copy lives outside the package), and every function but the edited stage and its
    callers imported from the package instead of defined again; ``ValueError`` if the edit's
    line is not in the source exactly once or not inside a stage."""
    source, edited = _edited(name)
    keep = _callers(source, edited)
    lines = source.splitlines(keepends=True)
    for f in sorted((f for f in _functions(source).values() if f.name not in keep), key=lambda f: -f.lineno):
        first = min([d.lineno for d in f.decorator_list] + [f.lineno]) - 1
        lines[first:f.end_lineno] = [f"from stlverify.certificate._kernel import {f.name}  # unchanged\n"]
    return re.sub(r"^from \.\.(\w+)", r"from stlverify.\1", "".join(lines), flags=re.M)


def build(name: str) -> ModuleType:
    """The compiled copy of the kernel with the fault ``name`` (built once per process)."""
    if name in _BUILT:
        return _BUILT[name]
    text = patched_source(name)
    # the copy imports the unedited stages, whose compiled code numba's cache keeps inside the copy's
    # own entries: the key must change with any edit of the kernel, not only of the copy
    digest = hashlib.sha256((Path(kernel.__file__).read_text() + text).encode()).hexdigest()[:16]
    folder = Path(tempfile.gettempdir()) / "stlverify-kernel-mutants"
    folder.mkdir(exist_ok=True)
    path = folder / f"kernel_{digest}.py"
    if not path.exists():
        atomic_write(path, text)  # several test workers may build the same copy at once
    module_name = f"_stlverify_kernel_mutant_{digest}"
    spec = importlib.util.spec_from_file_location(module_name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[module_name] = module
    spec.loader.exec_module(module)
    _BUILT[name] = module
    return module


@contextlib.contextmanager
def planted(name: str) -> Iterator[None]:
    """Run the block with every function the faulty copy compiled in place of the package's
    (``_kernel``, ``_search`` and the edited stage), so each compiled entry point runs it."""
    copy = build(name)
    names = sorted(compiled_in_copy(name))
    originals = {f: getattr(kernel, f) for f in names}
    for f in names:
        setattr(kernel, f, getattr(copy, f))
    try:
        yield
    finally:
        for f, original in originals.items():
            setattr(kernel, f, original)
