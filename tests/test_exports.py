import stlverify


def test_public_names_are_exported_and_exist():
    assert sorted(stlverify.__all__) == stlverify.__all__
    for name in stlverify.__all__:
        assert hasattr(stlverify, name), name


def test_every_error_derives_from_the_root_and_a_builtin():
    for name in ["SpecError", "ParseError", "FragmentError", "AssumptionError", "FunnelError", "PlantError", "TraceError"]:
        cls = getattr(stlverify, name)
        assert issubclass(cls, stlverify.StlVerifyError) and issubclass(cls, ValueError)


def test_core_modules_do_not_import_test_or_plot_libraries():
    import subprocess
    import sys

    code = ("import sys, stlverify, stlverify.cli; "
            "bad = [m for m in ('hypothesis', 'pytest', 'matplotlib') if m in sys.modules]; print(bad)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True).stdout.strip()
    assert out == "[]"
