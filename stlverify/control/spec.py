"""Spec files (TOML) to a validated :class:`Spec`.

The format is documented key by key in ``docs/spec-format.md``.  Every error names the
file, the field (``controller.phase[2].r``), the value found and what is expected.
Unknown keys are errors, so a typo never silently falls back to a default.
"""

from __future__ import annotations

import difflib
import hashlib
import math
import tomllib
from dataclasses import dataclass, field
from decimal import Decimal
from fractions import Fraction
from pathlib import Path
from typing import Any, Mapping

import numpy as np
from numpy.typing import NDArray

from ..core.errors import FragmentError, PlantError, SpecError
from ..core.validation import number_problem
from ..logic.formula import Formula, StateSpace
from .funnel import AUTO, SIDES, FunnelChoices
from .gain import Balanced, gain_matrix
from ..logic.parser import parse, parse_expression
from .plants import LinearDrift, Omnidirectional, Plant, SingleIntegrator, Stack, Unicycle
from .expression_plant import ExpressionPlant
from ..logic.task import Task, classify

__all__ = ["Spec", "ControllerSpec", "NoiseSpec", "load_spec", "loads_spec"]

NOISE_KINDS = ("zero", "piecewise_constant", "sinusoids", "worst_case")
PREDICATE_MODES = ("as_written", "split_bands", "smooth_equivalent")


@dataclass(frozen=True, slots=True)
class NoiseSpec:
    """Additive noise ``w(t)`` with ``||w||_inf <= bound`` (built by the simulator)."""

    kind: str = "zero"
    bound: float = 0.0
    seed: int = 0
    hold: float = 1.0  # piecewise_constant: seconds per knot
    frequencies: tuple[float, ...] = ()  # sinusoids: rad/s


@dataclass(frozen=True, slots=True)
class ControllerSpec:
    """``gain`` is a number (``K = k I``), the validated matrix ``K`` (m, m) (from one gain
    per input or a full matrix), or :class:`~stlverify.control.gain.Balanced`."""

    gain: float | NDArray[np.float64] | Balanced
    delta_u: float
    predicates: str
    phases: tuple[FunnelChoices, ...]


@dataclass(frozen=True, slots=True, eq=False)
class Spec:
    """A validated spec: state space, plant, task, controller, initial state, noise."""

    source: str
    space: StateSpace
    plant: Plant
    formula: Formula
    task: Task
    eta: float
    controller: ControllerSpec
    x0: NDArray[np.float64]
    noise: NoiseSpec
    text: str = field(repr=False, default="")

    @property
    def digest(self) -> str:
        """SHA-256 of the file's bytes: certificates and stored cases refer to it."""
        return hashlib.sha256(self.text.encode()).hexdigest()


# -- typed field access -----------------------------------------------------------------
def _kind(v: object) -> str:
    if isinstance(v, bool):
        return "true/false"
    if isinstance(v, (int, float)):
        return "a number"
    if isinstance(v, str):
        return "text"
    if isinstance(v, list):
        return "a list"
    if isinstance(v, dict):
        return "a table"
    return type(v).__name__


class _Section:
    """A TOML table with its dotted path, for messages; tracks which keys were read."""

    def __init__(self, src: str, path: str, data: object) -> None:
        if not isinstance(data, dict):
            raise SpecError(f"{src}: [{path}] must be a table, got {_kind(data)}")
        self.src, self.path, self.data = src, path, data
        self.used: set[str] = set()

    def where(self, key: str) -> str:
        return f"{self.src}: {self.path}.{key}" if self.path else f"{self.src}: {key}"

    def has(self, key: str) -> bool:
        return key in self.data

    def raw(self, key: str, *, required: bool = True, default: object = None) -> object:
        self.used.add(key)
        if key not in self.data:
            if required:
                near = difflib.get_close_matches(key, [k for k in self.data if k not in self.used], n=1, cutoff=0.6)
                hint = f"; the table has the unknown key `{near[0]}`: did you mean `{key}`?" if near else ""
                raise SpecError(f"{self.where(key)} is missing{hint}")
            return default
        return self.data[key]

    def number(self, key: str, *, default: float | None = None, positive: bool = False,
               nonneg: bool = False, auto: bool = False) -> Any:
        v = self.raw(key, required=default is None and not auto, default=AUTO if (auto and default is None) else default)
        if auto and v == AUTO:
            return AUTO
        problem = number_problem(v, positive=positive, nonnegative=nonneg)
        if problem is not None:
            if number_problem(v) is not None:  # not a (finite) number at all: say what it is
                alt = ' or "auto"' if auto else ""
                raise SpecError(f"{self.where(key)}: {problem}{alt}, got {v!r} ({_kind(v)})")
            raise SpecError(f"{self.where(key)}: {problem}, got {v!r}")
        return float(v)

    def text(self, key: str, *, default: str | None = None, choices: tuple[str, ...] | None = None) -> str:
        v = self.raw(key, required=default is None, default=default)
        if not isinstance(v, str):
            raise SpecError(f"{self.where(key)}: expected text, got {v!r} ({_kind(v)})")
        if choices is not None and v not in choices:
            raise SpecError(f"{self.where(key)}: {v!r} is not one of {', '.join(map(repr, choices))}")
        return v

    def sub(self, key: str, *, required: bool = True) -> "_Section | None":
        name = f"{self.path}.{key}" if self.path else key
        if required and key not in self.data:
            raise SpecError(f"{self.src}: the [{name}] section is missing; see docs/spec-format.md for its keys")
        v = self.raw(key, required=False)
        if v is None:
            return None
        return _Section(self.src, f"{self.path}.{key}" if self.path else key, v)

    def tables(self, key: str) -> list["_Section"]:
        v = self.raw(key)
        if not isinstance(v, list) or not v or not all(isinstance(e, dict) for e in v):
            raise SpecError(f"{self.where(key)}: expected one or more [[{self.path}.{key}]] tables, got {_kind(v)}")
        base = f"{self.path}.{key}" if self.path else key
        return [_Section(self.src, f"{base}[{i + 1}]", e) for i, e in enumerate(v)]

    def done(self) -> None:
        extra = sorted(set(self.data) - self.used)
        if extra:
            known = ", ".join(sorted(self.used)) or "none"
            near = [(k, difflib.get_close_matches(k, sorted(self.used), n=1, cutoff=0.6)) for k in extra]
            hints = "".join(f"; `{k}`: did you mean `{m[0]}`?" for k, m in near if m)
            raise SpecError(f"{self.src}: [{self.path or 'top level'}] has unknown key(s) {', '.join(extra)}{hints}; "
                            f"known keys here: {known}")


def _matrix(sec: _Section, key: str) -> NDArray[np.float64]:
    v = sec.raw(key)
    ok = isinstance(v, list) and v and all(isinstance(r, list) and r for r in v) and \
        all(isinstance(e, (int, float)) and not isinstance(e, bool) for r in v for e in r)  # type: ignore[union-attr]
    if not ok or len({len(r) for r in v}) != 1:  # type: ignore[union-attr, arg-type]
        raise SpecError(f"{sec.where(key)}: expected a matrix as a list of equally long rows of numbers, got {v!r}")
    return np.asarray(v, dtype=float)


# -- sections -----------------------------------------------------------------------------
MODELS = ("single_integrator", "linear", "omnidirectional", "unicycle", "expression")


def _exact_number(v: object) -> Fraction | None:
    """A TOML number read exactly (the spec is also read with decimals kept as written)."""
    if isinstance(v, bool):
        return None
    if isinstance(v, int):
        return Fraction(v)
    if isinstance(v, Decimal) and v.is_finite():
        return Fraction(v)
    return None


def _expression_text(v: object, where: str) -> str:
    """An expression entry: text, or a number written as one."""
    if isinstance(v, str):
        return v
    if _exact_number(v) is not None:
        return str(v)
    raise SpecError(f"{where}: expected an expression as text (e.g. \"0.5*cos(th)\") or a number, got {v!r}")


def _params(sec: _Section, exact: dict[str, Any]) -> dict[str, Fraction]:
    raw = sec.raw("params", required=False, default={})
    if not isinstance(raw, dict):
        raise SpecError(f"{sec.where('params')}: expected a table of name = number, e.g. {{ R = 0.02 }}, got {raw!r}")
    out: dict[str, Fraction] = {}
    for name in raw:
        value = _exact_number((exact.get("params") or {}).get(name))
        if not isinstance(name, str) or not name.isidentifier():
            raise SpecError(f"{sec.where('params')}: parameter name {name!r} is not an identifier")
        from ..logic.formula import RESERVED

        if name in RESERVED:
            raise SpecError(f"{sec.where('params')}: parameter name {name!r} is a reserved word of the syntax; rename it")
        if value is None:
            raise SpecError(f"{sec.where('params')}.{name}: expected a finite number, got {raw[name]!r}")
        out[name] = value
    return out


def _domain(sec: _Section, space: StateSpace) -> tuple[tuple[float, float], ...]:
    raw = sec.raw("domain", required=False, default={})
    where = sec.where("domain")
    if not isinstance(raw, dict):
        raise SpecError(f"{where}: expected a table of component = [lo, hi], e.g. {{ th1 = [-10, 10] }}, got {raw!r}")
    bounds = [(-math.inf, math.inf)] * space.dim
    for name, v in raw.items():
        if name not in space:
            raise SpecError(f"{where}.{name}: not a component of this plant; its components are "
                            f"{', '.join(space.names)}")
        comp = space[name]
        pairs = v if (isinstance(v, list) and v and all(isinstance(e, list) for e in v)) else [v] * comp.dim
        if len(pairs) != comp.dim:
            raise SpecError(f"{where}.{name}: expected [lo, hi] or {comp.dim} such pairs (one per coordinate), got {v!r}")
        for k, pair in enumerate(pairs):
            ok = isinstance(pair, list) and len(pair) == 2 and all(
                isinstance(e, (int, float)) and not isinstance(e, bool) for e in pair)
            if not ok or not (float(pair[0]) < float(pair[1])) or any(math.isnan(float(e)) for e in pair):
                raise SpecError(f"{where}.{name}: expected an interval [lo, hi] with lo < hi, got {pair!r}")
            bounds[comp.start + k] = (float(pair[0]), float(pair[1]))
    return tuple(bounds)


def _expression_plant(sec: _Section, exact: dict[str, Any], comps: list[tuple[str, int]]) -> Plant:
    """``model = "expression"``: ``inputs``, ``f`` (optional), ``g``, ``params``, ``domain``."""
    space = StateSpace.from_dims(comps, where=sec.where("components"))
    n = space.dim
    m = sec.raw("inputs")
    if isinstance(m, bool) or not isinstance(m, int) or m < 1:
        raise SpecError(f"{sec.where('inputs')}: expected the number of inputs, a positive integer, got {m!r}")
    params = _params(sec, exact)
    ex_g, ex_f = exact.get("g"), exact.get("f")
    f_raw = sec.raw("f", required=False, default=None)
    g_raw = sec.raw("g")
    if not (isinstance(g_raw, list) and len(g_raw) == n and all(isinstance(r, list) and len(r) == m for r in g_raw)):
        raise SpecError(f"{sec.where('g')}: expected {n} rows (one per state coordinate: "
                        f"{', '.join(space.labels())}) of {m} expressions (one per input), got {g_raw!r}")
    if f_raw is not None and not (isinstance(f_raw, list) and len(f_raw) == n):
        raise SpecError(f"{sec.where('f')}: expected {n} expressions (one per state coordinate: "
                        f"{', '.join(space.labels())}), got {f_raw!r}")

    def tree(v: object, exact_v: object, where: str) -> Any:
        return parse_expression(_expression_text(exact_v if _exact_number(exact_v) is not None else v, where),
                                space, params=params, where=where)

    f = tuple(tree(f_raw[i], ex_f[i], f"{sec.where('f')}[{i}]") for i in range(n)) if f_raw is not None else \
        tuple(parse_expression("0", space) for _ in range(n))
    g = tuple(tuple(tree(g_raw[i][j], ex_g[i][j], f"{sec.where('g')}[{i}][{j}]") for j in range(m))
              for i in range(n))
    return ExpressionPlant(space, m, f, g, _domain(sec, space), sec.where("model").rsplit(".", 1)[0])


def _plant(sec: _Section, exact: dict[str, Any] | None = None) -> tuple[list[tuple[str, int]], Plant]:
    model = sec.text("model", choices=MODELS)
    comps_raw = sec.raw("components")
    if not isinstance(comps_raw, dict) or not comps_raw:
        raise SpecError(f"{sec.where('components')}: expected a table of name = dimension, e.g. {{ p = 2, th = 1 }}, "
                        f"got {comps_raw!r}")
    comps = list(comps_raw.items())
    for name, dim in comps:
        if isinstance(dim, bool) or not isinstance(dim, int) or dim < 1:
            raise SpecError(f"{sec.where('components')}.{name}: dimension must be a positive integer, got {dim!r}")
    n = sum(d for _, d in comps)
    plant: Plant
    if model == "single_integrator":
        plant = SingleIntegrator(n)
    elif model == "linear":
        a, b = _matrix(sec, "A"), _matrix(sec, "B")
        if a.shape != (n, n):
            raise SpecError(f"{sec.where('A')}: expected a {n} x {n} matrix for the {n} states of the components, "
                            f"got {a.shape[0]} x {a.shape[1]}")
        if b.shape[0] != n:
            raise SpecError(f"{sec.where('B')}: expected {n} rows (one per state), got {b.shape[0]}")
        plant = LinearDrift(a, b)
    elif model == "omnidirectional":
        if n != 3:
            raise SpecError(f"{sec.where('components')}: the omnidirectional robot has 3 states (position 2, heading 1), "
                            f"the components give {n}")
        plant = Omnidirectional(L=sec.number("L", default=0.2, positive=True), R=sec.number("R", default=0.02, positive=True))
    elif model == "expression":
        plant = _expression_plant(sec, exact or {}, comps)
    else:
        if n != 3:
            raise SpecError(f"{sec.where('components')}: the unicycle has 3 states, the components give {n}")
        plant = Unicycle()
    sec.done()
    return comps, plant


def _system(top: _Section, exact: dict[str, Any]) -> tuple[StateSpace, Plant]:
    sys = top.sub("system")
    assert sys is not None
    comps: list[tuple[str, int]] = []
    agents: list[Plant] = []
    exact_tables = (exact.get("system") or {}).get("plant") or []
    for i, psec in enumerate(sys.tables("plant")):
        c, p = _plant(psec, exact_tables[i] if i < len(exact_tables) and isinstance(exact_tables[i], dict) else {})
        comps.extend(c)
        agents.append(p)
    sys.done()
    space = StateSpace.from_dims(comps, where=f"{top.src}: system.plant components")
    plant = agents[0] if len(agents) == 1 else Stack(tuple(agents))
    return space, plant


def _formula_text(sec: _Section, key: str, space: StateSpace, defs: Mapping[str, Formula]) -> Formula:
    text = sec.raw(key)
    if not isinstance(text, str):
        raise SpecError(f"{sec.where(key)}: expected formula text, got {text!r} ({_kind(text)})")
    return parse(text, space, definitions=defs, where=sec.where(key))


def _task(top: _Section, space: StateSpace) -> tuple[Formula, float, Task]:
    sec = top.sub("task")
    assert sec is not None
    defs: dict[str, Formula] = {}
    dsec = sec.sub("define", required=False)
    if dsec is not None:
        for name in list(dsec.data):
            if not name.isidentifier() or name in space:
                raise SpecError(f"{dsec.where(name)}: definition name {name!r} must be an identifier that is not "
                                "a state component")
            defs[name] = _formula_text(dsec, name, space, defs)
        dsec.done()
    formula = _formula_text(sec, "formula", space, defs)
    eta = sec.number("eta", default=1.0, positive=True)
    sec.done()
    try:
        task = classify(formula)
    except FragmentError as e:
        raise FragmentError(f"{top.src}: task.formula: {e}") from None
    return formula, eta, task


GAIN_FORMS = "a number k > 0, one number > 0 per input, a symmetric positive definite matrix, or { balanced = c }"


def _gain(sec: _Section, m: int) -> float | NDArray[np.float64] | Balanced:
    v = sec.raw("gain", required=False, default=1.0)
    where = sec.where("gain")
    if isinstance(v, dict):
        if set(v) != {"balanced"}:
            raise SpecError(f"{where}: a gain table must be {{ balanced = c }} with the rate c > 0, got keys "
                            f"{', '.join(sorted(v)) or 'none'}")
        c = v["balanced"]
        if number_problem(c, positive=True) is not None:
            raise SpecError(f"{where}.balanced: expected a number > 0 (the rate of each state component in rho), "
                            f"got {c!r}")
        return Balanced(float(c))
    if isinstance(v, list):
        return gain_matrix(v, m, where=where)
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise SpecError(f"{where}: expected {GAIN_FORMS}, got {v!r} ({_kind(v)})")
    return float(gain_matrix(v, m, where=where)[0, 0])


def _controller(top: _Section, nphases: int, m: int) -> ControllerSpec:
    sec = top.sub("controller")
    assert sec is not None
    gain = _gain(sec, m)
    delta_u = sec.number("delta_u", positive=True)
    mode = sec.text("predicates", default="as_written", choices=PREDICATE_MODES)
    side = sec.text("rho_max_side", default="below", choices=SIDES)
    phases: list[FunnelChoices] = []
    if sec.has("phase"):
        tables = sec.tables("phase")
        if len(tables) != nphases:
            raise SpecError(f"{sec.where('phase')}: the task has {nphases} phase(s) but {len(tables)} "
                            "[[controller.phase]] table(s) are given; give one per temporal operator, in time order")
        for ps in tables:
            choice = FunnelChoices(
                rho_max=ps.number("rho_max", auto=True), r=ps.number("r", auto=True),
                t_star=ps.number("t_star", auto=True, nonneg=True), gamma0=ps.number("gamma0", auto=True),
                gamma_inf=ps.number("gamma_inf", auto=True), decay=ps.number("decay", auto=True),
                xi0=ps.number("xi0", auto=True), side=ps.text("rho_max_side", default=side, choices=SIDES))
            if choice.xi0 != AUTO and not -1.0 < float(choice.xi0) < 0.0:
                raise SpecError(f"{ps.where('xi0')}: expected a number in (-1, 0), the funnel's inside (xi0 = -1/2 is "
                                f"what \"auto\" gamma0 gives), got {choice.xi0!r}")
            if choice.xi0 != AUTO and choice.gamma0 != AUTO:
                raise SpecError(f"{ps.where('xi0')}: give gamma0 or xi0, not both (xi0 sets gamma0 = "
                                "(rho_max - rho0) / -xi0)")
            phases.append(choice)
            ps.done()
    else:
        phases = [FunnelChoices(side=side) for _ in range(nphases)]
    sec.done()
    return ControllerSpec(gain, delta_u, mode, tuple(phases))


def _noise(top: _Section) -> NoiseSpec:
    sec = top.sub("noise", required=False)
    if sec is None:
        return NoiseSpec()
    kind = sec.text("kind", default="zero", choices=NOISE_KINDS)
    bound = sec.number("bound", default=0.0, nonneg=True)
    seed = sec.raw("seed", required=False, default=0)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise SpecError(f"{sec.where('seed')}: expected a non-negative integer, got {seed!r}")
    hold = sec.number("hold", default=1.0, positive=True)
    freqs = sec.raw("frequencies", required=False, default=[])
    if not isinstance(freqs, list) or not all(isinstance(f, (int, float)) and not isinstance(f, bool) and f > 0 for f in freqs):
        raise SpecError(f"{sec.where('frequencies')}: expected a list of positive numbers (rad/s), got {freqs!r}")
    if kind == "sinusoids" and not freqs:
        raise SpecError(f"{sec.where('frequencies')}: noise kind 'sinusoids' needs at least one frequency")
    if kind != "zero" and bound == 0.0:
        raise SpecError(f"{sec.where('bound')}: noise kind {kind!r} needs a positive bound W")
    sec.done()
    return NoiseSpec(kind, bound, seed, hold, tuple(float(f) for f in freqs))


def loads_spec(text: str, *, source: str = "<spec>") -> Spec:
    """Parse and validate spec text (TOML).

    Parameters
    ----------
    text : str
        The spec, in TOML (the format of ``docs/spec-format.md``); it is kept as
        :attr:`Spec.text`, whose SHA-256 is :attr:`Spec.digest`.
    source : str
        Where the text comes from (a file name); it starts every error message and is
        kept as :attr:`Spec.source`.

    Raises
    ------
    SpecError
        For invalid TOML or a missing, unknown or malformed field; the subclasses
        :class:`ParseError` for formula text, :class:`FragmentError` for a task outside the
        control fragment and :class:`PlantError` for a malformed plant.
    """
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise SpecError(f"{source}: not valid TOML: {e}") from None
    top = _Section(source, "", data)
    exact = tomllib.loads(text, parse_float=Decimal)  # an expression plant's numbers, as written
    space, plant = _system(top, exact)
    formula, eta, task = _task(top, space)
    controller = _controller(top, len(task.phases), plant.m)
    init = top.sub("initial")
    assert init is not None
    x0 = space.pack(init.data, where=f"{source}: initial")
    init.used.update(init.data)
    noise = _noise(top)
    top.done()
    if plant.n != space.dim:  # pragma: no cover - both come from the same components
        raise PlantError(f"{source}: the plant has {plant.n} states but the components give {space.dim}")
    return Spec(source, space, plant, formula, task, eta, controller, x0, noise, text)


def load_spec(path: str | Path) -> Spec:
    """Read and validate a spec file.

    Parameters
    ----------
    path : str or Path
        The spec file, TOML in UTF-8; its path is the spec's ``source``.

    Raises
    ------
    SpecError
        If the file cannot be read, or as :func:`loads_spec`.
    """
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise SpecError(f"{p}: no such file") from None
    except (OSError, UnicodeDecodeError) as e:
        raise SpecError(f"{p}: cannot read the file ({e})") from None
    return loads_spec(text, source=str(p))
