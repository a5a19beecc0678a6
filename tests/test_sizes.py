"""How large the package's pieces may grow: modules of at most 800 lines, Python functions of
at most 80 lines and 10 parameters (a function that takes more options takes a settings
object).  The compiled kernels (``_*kernel*.py``) are exempt: numba needs their arguments
flat, and their stages are long loops that read best whole.

The functions that were over a limit when the limits were set are listed in
:data:`OVER`, each with its size then: they may shrink, never grow, and a new function over
a limit fails.  The list is the work left (docs/development.md, "Size"); a function that
comes under its limit must leave it, so the list cannot go stale.
"""

import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "stlverify"
MODULE_LINES, FUNCTION_LINES, PARAMETERS = 800, 80, 10

#: ``module:function`` -> (lines, parameters) when the limits were set
OVER = {
    "testing/runner.py:run_check": (99, 12),
    "certificate/path.py:certify_agents": (49, 11),
    "sim/loop.py:run_phase": (92, 12),
}


def _kernel(path: Path) -> bool:
    return path.name.startswith("_") and "kernel" in path.name


def _compiled(node: ast.AST) -> bool:
    return any("njit" in ast.unparse(d) for d in getattr(node, "decorator_list", ()))


def _parameters(node: ast.FunctionDef | ast.AsyncFunctionDef) -> int:
    a = node.args
    names = [p.arg for p in a.posonlyargs + a.args + a.kwonlyargs]
    names += [p.arg for p in (a.vararg, a.kwarg) if p is not None]
    return len([n for n in names if n not in ("self", "cls")])


def _functions():
    """``(key, lines, parameters)`` of every Python (not compiled) function of the package
    outside the compiled kernels' modules."""
    for path in sorted(p for p in PACKAGE.rglob("*.py") if not _kernel(p)):
        rel = path.relative_to(PACKAGE).as_posix()
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) and not _compiled(node):
                yield f"{rel}:{node.name}", node.end_lineno - node.lineno + 1, _parameters(node)


def test_no_module_is_over_800_lines_outside_the_compiled_kernels():
    over = {p.relative_to(PACKAGE).as_posix(): n for p in PACKAGE.rglob("*.py")
            if not _kernel(p) and (n := p.read_text().count("\n")) > MODULE_LINES}
    assert over == {}, f"split these modules (at most {MODULE_LINES} lines): {over}"


def test_no_function_grows_over_80_lines_or_10_parameters():
    found = {}
    for key, lines, params in _functions():
        if lines > FUNCTION_LINES or params > PARAMETERS:
            found.setdefault(key, (lines, params))
            found[key] = max(found[key], (lines, params))
    new = {k: v for k, v in found.items() if k not in OVER}
    assert new == {}, f"functions over {FUNCTION_LINES} lines or {PARAMETERS} parameters: {new}"
    grown = {k: (v, OVER[k]) for k, v in found.items() if k in OVER and (v[0] > max(OVER[k][0], FUNCTION_LINES)
                                                                     or v[1] > max(OVER[k][1], PARAMETERS))}
    assert grown == {}, f"functions past their size when the limits were set (now, then): {grown}"
    done = sorted(set(OVER) - set(found))
    assert done == [], f"these are within the limits now: take them off OVER: {done}"


def test_the_limits_see_what_they_count():
    """The counting itself: a planted function of 81 lines and one of 11 parameters are over,
    a compiled one is not."""
    src = "def long():\n" + "    x = 1\n" * 80 + "\n\ndef wide(a, b, c, d, e, f, g, h, i, j, k):\n    pass\n"
    src += "\n\n@njit(cache=True)\ndef kernel(a, b, c, d, e, f, g, h, i, j, k):\n    pass\n"
    nodes = [n for n in ast.parse(src).body if isinstance(n, ast.FunctionDef)]
    sizes = {n.name: (n.end_lineno - n.lineno + 1, _parameters(n), _compiled(n)) for n in nodes}
    assert sizes["long"][0] > FUNCTION_LINES and sizes["wide"][1] > PARAMETERS and sizes["kernel"][2]
