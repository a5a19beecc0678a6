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

from .test_layers import LAYERS, PACKAGE
from stlverify.core.surface import check_exports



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
    import stlverify.core.errors as errors

    classes = [getattr(errors, n) for n in errors.__all__ if isinstance(getattr(errors, n), type)
               and issubclass(getattr(errors, n), BaseException)]
    assert len(classes) >= 14
    for cls in classes:
        builtin = [b for b in cls.__mro__ if b.__module__ == "builtins" and b not in (Exception, BaseException, object)]
        assert issubclass(cls, stlverify.StlVerifyError) and (cls is stlverify.StlVerifyError or builtin), cls
        assert getattr(stlverify, cls.__name__) is cls  # every error is at the top as well


def exceptions_outside_errors(package: Path) -> list[str]:
    """Exception classes defined anywhere but ``core/errors.py``: a class whose base is a
    builtin exception or a name ending in Error, Exception or Failure."""
    import builtins

    found = []
    for path in sorted(package.rglob("*.py")):
        if path.relative_to(package).as_posix() == "core/errors.py":
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ClassDef):
                names = [b.id if isinstance(b, ast.Name) else getattr(b, "attr", "") for b in node.bases]
                if any(n.endswith(("Error", "Exception", "Failure")) or isinstance(getattr(builtins, n, None), type)
                       and issubclass(getattr(builtins, n), BaseException) for n in names):
                    found.append(f"{path.relative_to(package)}:{node.lineno} {node.name}")
    return found


def test_every_exception_is_defined_in_the_error_tree(tmp_path):
    assert exceptions_outside_errors(PACKAGE) == []
    planted = tmp_path / "stlverify" / "sim"
    planted.mkdir(parents=True)
    (planted / "loop.py").write_text("class HoldError(ValueError):\n    pass\n\nclass Fine:\n    pass\n")
    assert exceptions_outside_errors(tmp_path / "stlverify") == ["sim/loop.py:1 HoldError"]


def test_a_parameter_error_names_the_parameter_and_the_cli_its_flag(capsys):
    from stlverify.cli import main
    from stlverify.core.validation import check_count

    with pytest.raises(stlverify.ParameterError, match=r"^workers=0: expected at least 1$") as e:
        check_count("workers", 0)
    assert (e.value.parameter, e.value.value) == ("workers", 0) and isinstance(e.value, ValueError)
    assert main(["check", str(PACKAGE.parent / "examples" / "paper_three_robots.toml"), "--workers", "0"]) == 2
    assert capsys.readouterr().err.strip() == "error: --workers 0: expected at least 1"


def test_core_modules_do_not_import_test_or_plot_libraries():
    code = ("import sys, stlverify, stlverify.cli; "
            "bad = [m for m in ('hypothesis', 'pytest', 'matplotlib') if m in sys.modules]; print(bad)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True).stdout.strip()
    assert out == "[]"


def test_the_errors_with_fields_survive_pickling_as_they_cross_processes():
    import pickle

    from stlverify.core.errors import CertificationError, OutsideFunnelError, ParameterError, RefusalReason

    for e in (ParameterError("workers", 0, "expected at least 1"), OutsideFunnelError("xi = 0.1", xi=0.1, t=2.0),
              CertificationError("no box", RefusalReason.NO_BOX)):
        back = pickle.loads(pickle.dumps(e))
        assert type(back) is type(e) and str(back) == str(e) and vars(back) == vars(e)
