"""The public surface checks itself.

Each layer's ``__init__`` re-exports the ``__all__`` of its modules and checks at import that
its own ``__all__`` is exactly their union (:func:`stlverify.core.surface.check_exports`);
these tests check the rest: every public definition of a module is in that module's
``__all__``, every module of a layer is either re-exported or named as imported by path, and
the top re-exports the pipeline's entry points.
"""

import ast
import importlib
import importlib.util
import pkgutil
import subprocess
import sys
from pathlib import Path

import pytest

import stlverify
from stlverify.core.surface import check_exports

PACKAGE = Path(stlverify.__file__).parent
LAYERS = ("core", "logic", "control", "certificate", "sim", "testing")


def unlisted(module) -> list[str]:
    """The public functions and classes that ``module`` defines but leaves out of its ``__all__``."""
    tree = ast.parse(Path(module.__file__).read_text())
    defined = [n.name for n in tree.body if isinstance(n, (ast.FunctionDef, ast.ClassDef)) and not n.name.startswith("_")]
    return [name for name in defined if name not in getattr(module, "__all__", ())]


def _modules(layer: str) -> list[str]:
    return sorted(m.name for m in pkgutil.iter_modules([str(PACKAGE / layer)]))


def test_public_names_are_exported_and_exist():
    assert sorted(stlverify.__all__) == stlverify.__all__
    for name in stlverify.__all__:
        assert hasattr(stlverify, name), name


def test_the_pipeline_entry_points_are_at_the_top():
    for name in ("load_spec", "assess", "phase_law", "certify", "certify_path", "simulate", "Trace", "judge"):
        assert name in stlverify.__all__, name
    assert stlverify.certify is importlib.import_module("stlverify.certificate.threshold").certify
    assert stlverify.judge is importlib.import_module("stlverify.testing.verdicts").judge


@pytest.mark.parametrize("layer", LAYERS)
def test_each_layer_re_exports_every_module_or_names_it_standalone(layer):
    package = importlib.import_module(f"stlverify.{layer}")
    standalone = getattr(package, "STANDALONE", ())
    assert sorted(package.__all__) == list(package.__all__)
    for name in _modules(layer):
        module = importlib.import_module(f"stlverify.{layer}.{name}")
        assert unlisted(module) == [], f"stlverify.{layer}.{name}: add these to its __all__ or make them private"
        if name.startswith("_") or name in standalone:
            continue
        missing = sorted(set(module.__all__) - set(package.__all__))
        assert missing == [], f"stlverify.{layer} does not re-export {missing} of its module {name}"
        for exported in module.__all__:
            assert getattr(package, exported) is getattr(module, exported), (layer, exported)


@pytest.mark.parametrize("name", ["cli", "live", "plots"])
def test_the_top_modules_list_what_they_define(name):
    assert unlisted(importlib.import_module(f"stlverify.{name}")) == []


def test_the_surface_checks_catch_a_planted_omission(tmp_path):
    # a module with a public function left out of its __all__
    path = tmp_path / "planted.py"
    path.write_text('__all__ = ["kept"]\n\ndef kept():\n    pass\n\ndef forgotten():\n    pass\n')
    spec = importlib.util.spec_from_file_location("planted", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    assert unlisted(module) == ["forgotten"]
    # a package whose __all__ misses a name of a module it re-exports, or names one no module has
    sys.modules["planted_pkg.planted"] = module
    try:
        check_exports("planted_pkg", ["kept"], ["planted"])  # in step: no error
        with pytest.raises(ImportError, match=r"add \['forgotten'\]"):
            module.__all__ = ["forgotten", "kept"]
            check_exports("planted_pkg", ["kept"], ["planted"])
        with pytest.raises(ImportError, match=r"remove \['extra'\]"):
            check_exports("planted_pkg", ["extra", "forgotten", "kept"], ["planted"])
        with pytest.raises(ImportError, match="sorted"):
            check_exports("planted_pkg", ["kept", "forgotten"], ["planted"])
    finally:
        del sys.modules["planted_pkg.planted"]


def test_every_error_derives_from_the_root_and_a_builtin():
    for name in ["SpecError", "ParseError", "FragmentError", "AssumptionError", "FunnelError", "PlantError", "TraceError"]:
        cls = getattr(stlverify, name)
        assert issubclass(cls, stlverify.StlVerifyError) and issubclass(cls, ValueError)


def test_core_modules_do_not_import_test_or_plot_libraries():
    code = ("import sys, stlverify, stlverify.cli; "
            "bad = [m for m in ('hypothesis', 'pytest', 'matplotlib') if m in sys.modules]; print(bad)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True).stdout.strip()
    assert out == "[]"
