"""The counterexample store: ``counterexamples/<property>/<hash>.json``.

Every file is one shrunk failure: the scenario (see :mod:`stlverify.testing.scenario`), the verdict
that failed (check, phase, time, margin, message), whether the failure is *expected* (a
documented known-unsafe configuration) and whether it was *flaky* (it did not fail again
when rerun), with the schema version and the versions of the tools that found it.

Writes are atomic (a temporary file in the same directory, then ``os.replace``), and the
name is the SHA-256 of the scenario's canonical JSON and the property, so two processes
that find the same case (``pytest -n 2``) write the same bytes to the same name and
neither file can be torn or lost.  Reading validates everything and raises
:class:`CaseError` with the file and the reason; one bad file never stops the others.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..core.errors import CaseError, StlVerifyError, ScenarioError
from .scenario import Scenario
from .verdicts import Verdict

__all__ = ["SCHEMA", "Case", "atomic_write", "write_case", "read_case", "case_files", "DEFAULT_ROOT"]

SCHEMA = 1
KIND = "stlverify-counterexample"
DEFAULT_ROOT = Path("counterexamples")
_NAME = re.compile(r"^[a-z][a-z0-9_-]{0,63}$")


@dataclass(frozen=True, slots=True)
class Case:
    prop: str  # the property (suite test) that failed
    scenario: Scenario
    verdict: Verdict  # the failing check's verdict
    expected: bool = False  # a documented known-unsafe configuration
    flaky: bool = False
    note: str = ""
    versions: dict[str, str] | None = None
    path: Path | None = None

    @property
    def digest(self) -> str:
        canon = json.dumps({"property": self.prop, "scenario": self.scenario.to_json()}, sort_keys=True,
                           separators=(",", ":"))
        return hashlib.sha256(canon.encode()).hexdigest()

    def to_json(self) -> dict[str, Any]:
        return {"schema": SCHEMA, "kind": KIND, "property": self.prop, "expected_failure": self.expected,
                "flaky": self.flaky, "note": self.note, "verdict": self.verdict.to_json(),
                "scenario": self.scenario.to_json(), "versions": self.versions or _versions()}


def _versions() -> dict[str, str]:
    import numpy
    import scipy

    from ..core.version import __version__

    out = {"stlverify": __version__, "numpy": numpy.__version__, "scipy": scipy.__version__}
    try:
        import hypothesis

        out["hypothesis"] = hypothesis.__version__
    except ImportError:  # pragma: no cover - hypothesis is a dependency
        pass
    return out


def atomic_write(path: str | os.PathLike[str], text: str) -> None:
    """Write ``text`` to ``path`` so that readers see the old file or the whole new one
    (a temporary file in the same folder, flushed to disk, then renamed over ``path``), with
    the mode a plain ``open`` would give (0666 less the umask; a temporary file is 0600).

    Parameters
    ----------
    path : str or os.PathLike
        The file to write; its folder must exist.
    text : str
        The whole new content, written as UTF-8.
    """
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=".tmp-", suffix=path.suffix, dir=path.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise


def _umask() -> int:
    mask = os.umask(0)  # the only way to read it; set back at once
    os.umask(mask)
    return mask


def write_case(case: Case, root: str | os.PathLike[str] = DEFAULT_ROOT) -> tuple[Path, bool]:
    """Write ``case`` atomically; returns its path and whether it is new (False: the same
    case was stored already and is left as it is).

    Parameters
    ----------
    case : Case
        The case; its property must be lower-case letters, digits, '-' or '_', starting with
        a letter (else :class:`CaseError`).
    root : str or os.PathLike
        The store: the case is written to ``<root>/<property>/<hash>.json`` (the folders are
        created if needed), ``<hash>`` the first 16 hex digits of :attr:`Case.digest`.
    """
    if not _NAME.match(case.prop):
        raise CaseError(f"property name {case.prop!r} must be lower-case letters, digits, '-' or '_'")
    folder = Path(root) / case.prop
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{case.digest[:16]}.json"
    if path.exists():
        return path, False
    atomic_write(path, json.dumps(case.to_json(), indent=2, sort_keys=True) + "\n")
    return path, True


def _not_json(p: Path, text: str, e: json.JSONDecodeError) -> str:
    """Why a file is not a readable case: another kind of file, or a case that was damaged."""
    import tomllib

    if not text.lstrip().startswith("{"):
        try:
            tomllib.loads(text)
            kind = "a TOML file (a spec? `stlverify check` and `simulate` take specs)"
        except tomllib.TOMLDecodeError:
            kind = "not JSON"
        return (f"{p}: not a counterexample file: {kind}; replay and inspect take a case written by a suite, "
                "a .json file under counterexamples/<property>/")
    return (f"{p}: a damaged counterexample file: not valid JSON (line {e.lineno}, column {e.colno}: {e.msg}); "
            "restore it from version control, or rerun the suite that wrote it")


def read_case(path: str | os.PathLike[str]) -> Case:
    """Read and validate one stored case; :class:`CaseError` names the file and the fault.

    Parameters
    ----------
    path : str or os.PathLike
        The case file, ``counterexamples/<property>/<hash>.json``.
    """
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
        data = json.loads(text)
    except FileNotFoundError:
        raise CaseError(f"{p}: no such file") from None
    except (OSError, UnicodeDecodeError) as e:
        raise CaseError(f"{p}: cannot be read ({e}); a counterexample is a JSON file under counterexamples/") from None
    except json.JSONDecodeError as e:
        raise CaseError(_not_json(p, text, e)) from None
    if not isinstance(data, dict) or data.get("kind") != KIND:
        raise CaseError(f"{p}: not a stlverify counterexample (the key 'kind' must be {KIND!r})")
    if data.get("schema") != SCHEMA:
        raise CaseError(f"{p}: schema {data.get('schema')!r}, but this stlverify reads schema {SCHEMA}; "
                        "rerun the suite that wrote it to regenerate the case")
    prop = data.get("property")
    if not isinstance(prop, str) or not _NAME.match(prop):
        raise CaseError(f"{p}: 'property' must be a property name, got {prop!r}")
    verdict = Verdict.from_json(data.get("verdict"), where=f"{p}: verdict")
    for key in ("expected_failure", "flaky"):
        if not isinstance(data.get(key, False), bool):
            raise CaseError(f"{p}: '{key}' must be true or false")
    try:
        scenario = Scenario.from_json(data.get("scenario"), where=f"{p}: scenario")
    except ScenarioError as e:
        raise CaseError(str(e)) from None
    return Case(prop, scenario, verdict, bool(data.get("expected_failure", False)), bool(data.get("flaky", False)),
                str(data.get("note", "")), data.get("versions") if isinstance(data.get("versions"), dict) else None, p)


def case_files(root: str | os.PathLike[str] = DEFAULT_ROOT) -> list[Path]:
    """Every stored case file under ``root``, sorted (temporary files excluded).

    Parameters
    ----------
    root : str or os.PathLike
        The store; its cases are the ``<root>/<property>/*.json`` files (none if it is not a
        folder).
    """
    r = Path(root)
    if not r.is_dir():
        return []
    return sorted(q for q in r.glob("*/*.json") if not q.name.startswith(".tmp-"))
