"""The package surface checks itself: a package's ``__all__`` is exactly what its modules export."""

from __future__ import annotations

import sys
from collections.abc import Iterable

__all__ = ["check_exports"]


def check_exports(package: str, exported: Iterable[str], modules: Iterable[str]) -> None:
    """Raise :class:`ImportError` unless ``exported`` (a package's ``__all__``) is exactly the
    union of the ``__all__`` of ``modules`` (the modules it re-exports, by name), in sorted
    order.

    Called at the end of each subpackage's ``__init__``, as Hypothesis's
    ``strategies/__init__.py`` asserts its own ``__all__``: a name added to a module's
    ``__all__`` but not to its package's, or the reverse, fails at import.

    Parameters
    ----------
    package : str
        The package's ``__name__``, for the message.
    exported : iterable of str
        The package's ``__all__``.
    modules : iterable of str
        The names of the package's modules whose public names it re-exports (by name: the
        package's own attribute of that name may be a function it re-exports).
    """
    names = list(exported)
    declared = {name for m in modules for name in sys.modules[f"{package}.{m}"].__all__}
    missing, extra = sorted(declared - set(names)), sorted(set(names) - declared)
    if missing or extra or names != sorted(names) or len(set(names)) != len(names):
        raise ImportError(f"{package}.__all__ is out of step with its modules: add {missing}, remove {extra}, "
                          "and keep it sorted without repeats")
