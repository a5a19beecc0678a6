"""Every public function documents its parameters, NumPy style (as python-control's
``docstrings_test.py`` checks its namespace).

Public means listed in a module's ``__all__`` and defined there.  A function with
parameters needs a ``Parameters`` section naming each of them (``a, b : float`` documents
both) and no parameter it does not have; every public class needs a docstring.
"""

import importlib
import inspect
import pkgutil
import re

import pytest

import stlverify

from .test_layers import LAYERS, PACKAGE

MODULES = [f"stlverify.{layer}.{m.name}" for layer in LAYERS for m in pkgutil.iter_modules([str(PACKAGE / layer)])] \
    + ["stlverify.cli", "stlverify.live", "stlverify.plots"]

_SECTION = re.compile(r"^Parameters\n-{3,}\n(.*?)(?=^\S[^\n]*\n-{3,}\n|\Z)", re.S | re.M)
_ENTRY = re.compile(r"^([*\w][\w, *]*?)\s*(?::.*)?$")


def documented_parameters(doc: str) -> set[str] | None:
    """The names a NumPy-style ``Parameters`` section documents; ``None`` without one."""
    m = _SECTION.search(doc)
    if m is None:
        return None
    names: set[str] = set()
    for line in m.group(1).splitlines():
        if line and not line[0].isspace():  # an entry; its description is indented
            entry = _ENTRY.match(line)
            if entry:
                names.update(n.strip().lstrip("*") for n in entry.group(1).split(","))
    return names


def problems(func) -> list[str]:
    """What is missing from ``func``'s docstring, or wrong in it."""
    doc = inspect.getdoc(func)
    if not doc:
        return ["no docstring"]
    params = [p for p in inspect.signature(func).parameters if p not in ("self", "cls")]
    if not params:
        return []
    names = documented_parameters(doc)
    if names is None:
        return [f"no Parameters section for {', '.join(params)}"]
    out = [f"parameter {p!r} is not documented" for p in params if p not in names]
    out += [f"documents {n!r}, which it does not have" for n in sorted(names - set(params))]
    return out


def _public(module_name: str):
    module = importlib.import_module(module_name)
    for name in getattr(module, "__all__", ()):
        obj = getattr(module, name)
        if (inspect.isfunction(obj) or inspect.isclass(obj)) and getattr(obj, "__module__", None) == module_name:
            yield name, obj


@pytest.mark.parametrize("module_name", MODULES)
def test_every_public_function_documents_its_parameters(module_name):
    found = {f"{module_name}.{name}": problems(obj) for name, obj in _public(module_name) if inspect.isfunction(obj)}
    assert {k: v for k, v in found.items() if v} == {}


@pytest.mark.parametrize("module_name", MODULES)
def test_every_public_class_has_a_docstring(module_name):
    assert [name for name, obj in _public(module_name) if inspect.isclass(obj) and not obj.__doc__] == []


def test_the_docstring_check_catches_a_missing_and_a_stale_parameter():
    def good(x, *, delta_u=1.0):
        """Do it.

        Parameters
        ----------
        x : array_like, shape (n,)
            The state.
        delta_u : float
            The bound.
        """

    def missing(x, t):
        """Do it.

        Parameters
        ----------
        x : array_like
        """

    def stale(x):
        """Do it.

        Parameters
        ----------
        x, y : float
        """

    def bare(x):
        """Do it."""

    assert problems(good) == []
    assert problems(missing) == ["parameter 't' is not documented"]
    assert problems(stale) == ["documents 'y', which it does not have"]
    assert problems(bare) == ["no Parameters section for x"]
