"""The package's layers: each subpackage imports only from the layers before it.

The folder list reads as the pipeline: ``core`` (errors, intervals) -> ``symbolic`` (a user's
expressions, their derivatives and generated code) -> ``logic`` (formulas, semantics) ->
``control`` (plants, funnels, the law) ->
``certificate`` (certified bounds) -> ``sim`` (rules, the closed loop, traces) ->
``testing`` (verdicts, scenarios, the store), with the command line at the top.  Every
``import`` counts, at module level or inside a function: a lazy import that runs upward is
still a dependency that runs upward.
"""

import ast
import re
import shutil
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "stlverify"

#: the layers, lowest first; a module may import from its own layer and the ones before it
LAYERS = ("core", "symbolic", "logic", "control", "certificate", "sim", "testing")
#: the top: the command line and what only it uses, free to import any layer
TOP = ("__init__", "__main__", "cli", "cli_certificates", "live", "plots")


def _imported(path: Path, package_root: Path) -> list[tuple[int, str]]:
    """``(line, absolute module)`` of every module that ``path`` imports, relative imports
    resolved against ``package_root`` (the folder ``path`` lies in, or above it)."""
    parts = list(path.relative_to(package_root.parent).with_suffix("").parts)
    here = parts[:-1]  # the package the module is in (a package's __init__ is in itself)
    out = []
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.ImportFrom):
            base = here[: len(here) - (node.level - 1)] if node.level else []
            module = ".".join(base + (node.module.split(".") if node.module else []))
            if node.module is None:  # from . import x: x is a module of the package (or a name in it)
                out += [(node.lineno, f"{module}.{a.name}") for a in node.names]
            else:
                out.append((node.lineno, module))
        elif isinstance(node, ast.Import):
            out += [(node.lineno, a.name) for a in node.names]
    return out


def _stlverify(path: Path, package_root: Path) -> list[tuple[int, str]]:
    return [(line, t) for line, t in _imported(path, package_root) if t == "stlverify" or t.startswith("stlverify.")]


def _layer(module: str) -> int | None:
    """The layer index of ``stlverify.<layer>...``; ``None`` for the top and the package."""
    parts = module.split(".")
    if len(parts) > 1 and parts[1] in LAYERS:
        return LAYERS.index(parts[1])
    return None


def violations(package_root: Path) -> list[str]:
    """Every import in ``package_root`` that runs upward or out of the layering, as
    ``file:line: module imports target``."""
    bad = []
    for path in sorted(package_root.rglob("*.py")):
        rel = path.relative_to(package_root)
        if len(rel.parts) == 1:
            if rel.stem not in TOP:
                bad.append(f"{rel}: a module at the top that is neither the command line nor the package; "
                           f"move it into one of {', '.join(LAYERS)}")
            continue
        if rel.parts[0] not in LAYERS:
            bad.append(f"{rel}: {rel.parts[0]} is not a layer ({', '.join(LAYERS)})")
            continue
        mine = LAYERS.index(rel.parts[0])
        for line, target in _stlverify(path, package_root):
            theirs = _layer(target)
            if theirs is None:
                what = "the top" if target != "stlverify" else "the package's root"
                bad.append(f"{rel}:{line}: imports {target}, {what}, from layer {LAYERS[mine]}")
            elif theirs > mine:
                bad.append(f"{rel}:{line}: imports {target} (layer {LAYERS[theirs]}) from the lower layer "
                           f"{LAYERS[mine]}")
    return bad


def test_each_layer_imports_only_from_the_layers_before_it():
    assert violations(PACKAGE) == []


def test_every_layer_exists_and_every_module_is_in_one():
    assert sorted(p.name for p in PACKAGE.iterdir() if p.is_dir() and (p / "__init__.py").exists()) \
        == sorted(LAYERS)
    assert {p.stem for p in PACKAGE.glob("*.py")} == set(TOP)


@pytest.mark.parametrize("plant, expected", [
    # the law's module reaching up into the closed loop
    (("control/law.py", "from ..sim.loop import run_phase\n"), "control/law.py:"),
    # a lazy import inside a function counts as much as one at the top
    (("logic/formula.py", "def _late():\n    from stlverify.testing import store\n"), "logic/formula.py:"),
    # a layer may not lean on the command line either
    (("core/errors.py", "import stlverify.cli\n"), "core/errors.py:"),
    # nor may a stray module sit at the top
    (("helpers.py", "X = 1\n"), "helpers.py:"),
])
def test_the_layer_check_catches_a_planted_violation(tmp_path, plant, expected):
    copy = tmp_path / "stlverify"
    shutil.copytree(PACKAGE, copy, ignore=shutil.ignore_patterns("__pycache__"))
    name, code = plant
    target = copy / name
    target.write_text((target.read_text() if target.exists() else "") + "\n" + code)
    found = violations(copy)
    assert len(found) == 1 and found[0].startswith(expected), found


def _imports_of(folder: Path) -> list[tuple[str, str]]:
    """``(file, top-level package)`` of every import in ``folder`` (relative ones resolve to it)."""
    return [(path.name, target.split(".")[0]) for path in sorted(folder.rglob("*.py"))
            for _, target in _imported(path, folder)]


def test_the_suites_share_helpers_through_the_package_not_through_each_other():
    # tests/ (fast unit tests) stand alone; properties/ and benchmarks/ may use the property
    # suites' mutants, but nothing reaches into tests/, and tests/ into neither
    root = PACKAGE.parent
    assert [i for i in _imports_of(root / "tests") if i[1] in ("properties", "benchmarks")] == []
    assert [i for i in _imports_of(root / "benchmarks") if i[1] == "tests"] == []
    assert [i for i in _imports_of(root / "properties") if i[1] in ("tests", "benchmarks")] == []


def test_the_layout_tree_names_every_layer_and_module():
    # the Layout section's tree (docs/development.md) is the map a newcomer reads: it must not
    # fall behind the folders
    readme = (PACKAGE.parent / "docs" / "development.md").read_text()
    tree = readme[readme.index("```\nstlverify\n"):]
    tree = tree[: tree.index("\ntests/")]
    blocks = re.split(r"\n[├└]── ", tree)
    for layer in LAYERS:
        block = next((b for b in blocks if b.startswith(f"{layer}/")), None)
        assert block is not None, f"the layout tree lacks {layer}/"
        modules = {p.stem for p in (PACKAGE / layer).glob("*.py") if p.stem != "__init__"}
        missing = sorted(m for m in modules if not re.search(rf"(?<![\w.]){re.escape(m)}(?!\w)", block))
        assert missing == [], f"the layout tree's entry for {layer}/ does not name {missing}"
    for name in TOP[2:]:
        assert f"── {name}.py" in tree, name


def cycles(package_root: Path) -> list[list[str]]:
    """Every import cycle among the package's modules, counting imports inside functions (a
    lazy import hides a cycle from the interpreter, not from a reader).  An import of a
    package's ``__init__`` from one of its own modules is not counted: the package is the
    modules' namespace, loaded before them."""
    modules = {}
    for path in package_root.rglob("*.py"):
        parts = list(path.relative_to(package_root.parent).with_suffix("").parts)
        modules[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = path
    graph: dict[str, set[str]] = {m: set() for m in modules}
    for name, path in modules.items():
        for _, target in _imported(path, package_root):
            while target not in modules and "." in target:  # from a.b import c: the module a.b
                target = target.rsplit(".", 1)[0]
            if target in modules and target != name and not name.startswith(target + "."):
                graph[name].add(target)
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    found: list[list[str]] = []

    def visit(v: str) -> None:  # Tarjan's strongly connected components
        index[v] = low[v] = len(index)
        stack.append(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while (w := stack.pop()) != v:
                component.append(w)
            if component:
                found.append(sorted(component + [v]))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return found


def test_no_import_cycle_even_counting_the_imports_inside_functions():
    assert cycles(PACKAGE) == []


def test_the_cycle_check_catches_a_planted_cycle_behind_a_lazy_import(tmp_path):
    copy = tmp_path / "stlverify"
    shutil.copytree(PACKAGE, copy, ignore=shutil.ignore_patterns("__pycache__"))
    target = copy / "sim" / "noise.py"
    target.write_text(target.read_text() + "\n\ndef _late():\n    from .loop import simulate\n")
    found = cycles(copy)
    assert len(found) == 1 and {"stlverify.sim.loop", "stlverify.sim.noise"} <= set(found[0]), found
