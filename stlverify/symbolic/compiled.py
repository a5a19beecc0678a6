"""Generated modules on disk, loaded once per process: a bundle's compiled functions by address.

:func:`functions` returns the :class:`Functions` of a bundle.  The first time a bundle's
shape is met on a machine its module is derived and written
(:func:`stlverify.symbolic.codegen.generate`, which needs sympy), and numba compiles it; the
file is named by the digest of the bundle's key and of the sources that decide its text and
its compiled code (the generator, the trees, the interval primitives of ``core/_rounding.py``
that numba compiles into it), so a later run, in this process or
another, imports the same file and numba loads its compiled code from its cache instead
of compiling it again.  ``lambdify`` is not used: its functions have no file for numba to
cache them by.

The folder is ``$STLVERIFY_CACHE_DIR`` if set, else ``$XDG_CACHE_HOME/stlverify`` or
``~/.cache/stlverify``, under ``expressions/``.  A file is written once, to a temporary name
and then linked to its own, so processes that build the same bundle at once never see a
half-written file and never replace one another's (numba keys its cache by the file's
time stamp).  The modules stay loaded for the process's lifetime: the addresses the
kernels are given stay valid.
"""

from __future__ import annotations

import functools
import hashlib
import importlib.util
import os
import sys
import tempfile
import threading
from dataclasses import dataclass, field
from pathlib import Path
from types import ModuleType
from typing import Any

from . import codegen
from .codegen import INTERVAL_FUNCTIONS, Bundle, Operation
from .tree import Node

__all__ = ["Functions", "functions", "cache_dir", "loaded"]

_LOCK = threading.RLock()
_LOADED: dict[str, "Functions"] = {}


def cache_dir() -> Path:
    """The folder of the generated modules (created on first use)."""
    root = os.environ.get("STLVERIFY_CACHE_DIR")
    if root:
        base = Path(root)
    else:
        xdg = os.environ.get("XDG_CACHE_HOME")
        base = (Path(xdg) if xdg else Path.home() / ".cache") / "stlverify"
    folder = base / "expressions"
    try:
        folder.mkdir(parents=True, exist_ok=True)
        probe = folder / f".probe-{os.getpid()}"
        probe.write_text("")
        probe.unlink()
    except OSError:  # a read-only home: a private folder in the system's temporary folder instead
        folder = _private_temp() / "expressions"
        folder.mkdir(exist_ok=True, mode=0o700)
    return folder


@functools.lru_cache(maxsize=1)
def _private_temp() -> Path:
    """``$TMPDIR/stlverify-<uid>``, if it is a folder of this user's that no one else can
    write (the modules in it are imported: in a shared temporary folder anyone could have
    put a file by the predictable name first), else a new private folder for this process."""
    uid = os.getuid() if hasattr(os, "getuid") else None
    folder = Path(tempfile.gettempdir()) / f"stlverify-{uid if uid is not None else 0}"
    try:
        folder.mkdir(mode=0o700, exist_ok=True)
        st = os.lstat(folder)
        import stat

        if stat.S_ISDIR(st.st_mode) and (uid is None or st.st_uid == uid) and not st.st_mode & 0o022:
            expressions = folder / "expressions"
            if not expressions.exists():
                return folder
            st = os.lstat(expressions)
            if stat.S_ISDIR(st.st_mode) and (uid is None or st.st_uid == uid) and not st.st_mode & 0o022:
                return folder
    except OSError:
        pass  # the folder cannot be made or read: a new private one, below
    return Path(tempfile.mkdtemp(prefix="stlverify-"))


@dataclass(frozen=True, slots=True, eq=False)
class Functions:
    """A bundle's generated functions: each one's address (for the kernels,
    :mod:`stlverify.symbolic._calls`) and output width, and the checked operations of its
    interval function, numbered from 1 as the function's status reports them.  Each
    function is compiled (or loaded from numba's cache) when its address is first asked for:
    a monitor that only evaluates points never compiles the interval function."""

    bundle: Bundle
    widths: dict[str, int]
    operations: dict[str, tuple[Operation, ...]]
    feeds: dict[str, tuple[tuple[int, ...], ...]]  # per interval function and output, the operations it passes
    module: ModuleType
    path: Path
    compiled: dict[str, Any] = field(default_factory=dict)

    def address(self, name: str) -> int:
        """The address of the compiled function ``name`` (a key of :attr:`widths`)."""
        got = self.compiled.get(name)
        if got is None:
            with _LOCK:
                got = self.compiled.get(name)
                if got is None:
                    from numba import cfunc, types

                    p = types.CPointer(types.float64)
                    sig = types.int64(p, p, p, p, p, p) if name in INTERVAL_FUNCTIONS else types.void(p, p, p)
                    got = cfunc(sig, cache=True, error_model="numpy")(getattr(self.module, name))
                    self.compiled[name] = got
        return int(got.address)


@functools.lru_cache(maxsize=1)
def _sources() -> bytes:
    """The digest of the sources that decide a module's text and its compiled code (the
    generator, the trees, the primitives it calls), read once per process."""
    here = Path(__file__).resolve().parent
    h = hashlib.sha256()
    for source in (here / "codegen.py", here / "tree.py", here.parent / "core" / "_rounding.py"):
        h.update(source.read_bytes())
    return h.digest()


@functools.lru_cache(maxsize=4096)
def _digest(key: str) -> str:
    """The module's name: the bundle's key and the sources' digest."""
    h = hashlib.sha256(key.encode())
    h.update(_sources())
    return h.hexdigest()[:32]


def _write_once(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` unless it exists, atomically and without replacing a file
    another process linked there first."""
    if path.exists():
        return
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.stem, suffix=".tmp")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
        try:
            os.link(tmp, path)
        except FileExistsError:
            pass
        except OSError:  # a file system without hard links
            if not path.exists():
                os.replace(tmp, path)
                return
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def _import(path: Path, name: str) -> ModuleType:
    spec = importlib.util.spec_from_file_location(name, path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


def functions(bundle: Bundle, trees: tuple[Node, ...]) -> Functions:
    """The compiled functions of ``bundle``, generated from ``trees`` on first use.

    Parameters
    ----------
    bundle : Bundle
        The bundle (its key names the module).
    trees : tuple of Node
        The trees its shape was taken of: used only when the module must be generated.
    """
    digest = _digest(bundle.key)
    got = _LOADED.get(digest)
    if got is not None:
        return got
    with _LOCK:
        got = _LOADED.get(digest)
        if got is not None:
            return got
        path = cache_dir() / f"{bundle.kind}_{digest}.py"
        if not path.exists():
            _write_once(path, codegen.generate(bundle, trees).source)
        module = _import(path, f"_stlverify_expr_{digest}")
        names = bundle.functions
        got = Functions(bundle, dict(names), codegen.operations_of(module.OPERATIONS), dict(module.FEEDS), module, path)
        _LOADED[digest] = got
        return got


def loaded() -> dict[str, Any]:
    """The bundles loaded in this process, by digest (for tests and benchmarks)."""
    return dict(_LOADED)
