"""numba's cache of a module that calls compiled functions of another file follows edits of
that file (:func:`stlverify.core._numba_cache.depend_on`)."""

import subprocess
import sys
import textwrap

CALLEE = "from numba import njit\n\n\n@njit(cache=True)\ndef f():\n    return {value}\n"

CALLER = textwrap.dedent("""
    from numba import njit

    import callee
    from callee import f
    {depend}

    @njit(cache=True)
    def g():
        return f() + 10

    {call}
""")


def _run(folder, module: str) -> int:
    out = subprocess.run([sys.executable, "-c", f"import {module}; print({module}.g())"], cwd=folder,
                         capture_output=True, text=True, env={"NUMBA_CACHE_DIR": str(folder / "cache"),
                                                              "PYTHONPATH": str(folder), "PATH": ""})
    assert out.returncode == 0, out.stderr
    return int(out.stdout.split()[-1])


def test_an_edit_of_a_called_file_recompiles_the_callers_cache(tmp_path):
    (tmp_path / "callee.py").write_text(CALLEE.format(value=1))
    (tmp_path / "caller.py").write_text(CALLER.format(
        depend="from stlverify.core._numba_cache import depend_on", call="depend_on(globals(), callee.__file__)"))
    (tmp_path / "plain.py").write_text(CALLER.format(depend="", call=""))
    assert _run(tmp_path, "caller") == 11 and _run(tmp_path, "plain") == 11  # compiled and cached
    (tmp_path / "callee.py").write_text(CALLEE.format(value=2))
    assert _run(tmp_path, "caller") == 12  # the edit is seen
    # numba's own key (the caller's file alone) would still serve the old callee; recorded,
    # not asserted: it is numba's behaviour, which a later numba may change
    print("without depend_on:", _run(tmp_path, "plain"))
