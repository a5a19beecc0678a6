"""A closed-loop scenario as plain data: what a property suite draws and a counterexample stores.

A :class:`Scenario` holds a complete spec as TOML text (plant, formula, gain, ``delta_u``,
funnels, initial state), the controller configuration, and the noise as explicit knots, so
that it can be written to JSON, read back, re-validated and rerun bit for bit.  Reading a
scenario goes through the same spec loader as ``stlverify simulate``: a stored case that no
longer parses or no longer satisfies the assumptions is reported as such, never run.
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np

from ..core.errors import ScenarioError, StlVerifyError
from ..sim.noise import Noise, PiecewiseConstant, ZeroNoise
from ..control.spec import Spec, loads_spec

__all__ = ["Scenario", "plant_toml", "expression_plant_toml", "spec_text", "gain_toml", "box_spec", "settle_process"]


#: triggers per phase after which a scenario's run is ended and judged not Zeno-free
MAX_TRIGGERS = 20_000


def _num(v: float) -> str:
    if not math.isfinite(v):
        raise ScenarioError(f"non-finite number {v!r} in a scenario")
    return repr(float(v))


def _vec(v: Any) -> str:
    return "[" + ", ".join(_num(x) for x in np.asarray(v, dtype=float).ravel()) + "]"


def _mat(m: Any) -> str:
    return "[" + ", ".join(_vec(r) for r in np.atleast_2d(np.asarray(m, dtype=float))) + "]"


def plant_toml(plant: Any, component: str = "x") -> str:
    """The ``[[system.plant]]`` table of a plant over one component of its dimension.

    Parameters
    ----------
    plant : Plant
        A single integrator, a linear plant (its ``A`` and ``B`` are written), the
        omnidirectional robot (its ``L`` and ``R``) or the unicycle; any other model raises
        :class:`ScenarioError`.
    component : str
        The name of the one state component, of dimension ``plant.n``.
    """
    name = plant.name
    if name == "expression":
        return expression_plant_toml(plant)
    head = f'[[system.plant]]\nmodel = "{"linear" if name == "linear" else name}"\ncomponents = {{ {component} = {plant.n} }}\n'
    if name == "linear":
        return head + f"A = {_mat(plant.A)}\nB = {_mat(plant.B)}\n"
    if name == "omnidirectional":
        return head + f"L = {_num(plant.L)}\nR = {_num(plant.R)}\n"
    if name in ("single_integrator", "unicycle"):
        return head
    raise ScenarioError(f"plant {name!r} cannot be written as a spec table")


def _exact_toml(v: Any) -> str:
    from ..symbolic.tree import decimal_text

    text = decimal_text(v)
    if text is None:
        raise ScenarioError(f"the parameter value {v} has no exact decimal form; give it one (a decimal number)")
    return text


def expression_plant_toml(plant: Any) -> str:
    """The ``[[system.plant]]`` table of an expression plant (its own components, its inputs,
    its parameters at their exact decimal values, ``f``, ``g`` and its domain), which reads
    back to the same trees.

    Parameters
    ----------
    plant : ExpressionPlant
        The model.
    """
    comps = ", ".join(f"{c.name} = {c.dim}" for c in plant.space.components)
    lines = ['[[system.plant]]', 'model = "expression"', f"components = {{ {comps} }}", f"inputs = {plant.m}"]
    if plant.params:
        lines.append("params = { " + ", ".join(f"{k} = {_exact_toml(v)}" for k, v in sorted(plant.params.items()))
                     + " }")
    quoted = lambda t: '"' + str(t) + '"'  # noqa: E731 - the trees print text the grammar reads back
    lines.append("f = [" + ", ".join(quoted(t) for t in plant.f_exprs) + "]")
    lines.append("g = [" + ", ".join("[" + ", ".join(quoted(t) for t in row) + "]" for row in plant.g_exprs) + "]")
    bounded = []
    for c in plant.space.components:
        pairs = [plant.bounds[c.start + k] for k in range(c.dim)]
        if all(math.isinf(a) and math.isinf(b) for a, b in pairs):
            continue
        if any(math.isinf(a) or math.isinf(b) for a, b in pairs):
            raise ScenarioError(f"{plant.where}: a domain bounded on one side only has no spec form; bound it")
        bounded.append(f"{c.name} = [" + ", ".join(f"[{_num(a)}, {_num(b)}]" for a, b in pairs) + "]")
    if bounded:
        lines.append("domain = { " + ", ".join(bounded) + " }")
    return "\n".join(lines) + "\n"


def gain_toml(gain: Any) -> str:
    """A gain as the TOML value of ``controller.gain``: a number, a list (one per input), a
    matrix, or ``{ balanced = c }``.

    Parameters
    ----------
    gain : float, array_like or Balanced
        A scalar ``k``, one gain per input, shape (m,), a matrix ``K``, shape (m, m), or a
        :class:`~stlverify.control.gain.Balanced` gain.
    """
    from ..control.gain import Balanced

    if isinstance(gain, Balanced):
        return f"{{ balanced = {_num(gain.scale)} }}"
    a = np.asarray(gain, dtype=float)
    if a.ndim == 0:
        return repr(float(a))
    return _vec(a) if a.ndim == 1 else _mat(a)


def spec_text(plant: Any, formula: str, *, eta: float, gain: Any, delta_u: float, x0: Any,
              noise_bound: float = 0.0, rho_max_side: str = "below") -> str:
    """A spec as TOML text for a plant over one component ``x`` and a task formula.

    The controller climbs the C^1 equivalents of the predicates (the paper's Assumption 1
    asks for C^1 predicates): a ball's centre or a band's kink can be the maximiser the law
    drives to, where no Lipschitz bound exists and the certified thresholds collapse to
    rounding (found by the random suite: delta_t = 1e-16 at a band's kink).  ``rho_max_side``
    is written only when it is not the default "below", so the text of a case stored
    before the key existed is the text it is replayed from.

    Parameters
    ----------
    plant : Plant
        The plant, written by :func:`plant_toml` over the one component ``x``.
    formula : str
        The task formula over ``x`` in the spec's syntax (``task.formula``); written between
        double quotes as it is, so it must not contain one.
    eta : float
        The soft-min's smoothing parameter (``task.eta``), > 0.
    gain : float, array_like or Balanced
        ``controller.gain``, as :func:`gain_toml` takes it.
    delta_u : float
        The bound ``||u - u_hat||_inf <= delta_u`` (``controller.delta_u``).
    x0 : array_like, shape (n,)
        The initial state.
    noise_bound : float
        ``W``: if > 0, a ``[noise]`` table of piecewise-constant noise with
        ``||w||_inf <= W``; 0 writes none.
    rho_max_side : {"below", "above"}
        The side of ``rho_opt`` an ``"auto"`` ``rho_max`` takes (``controller.rho_max_side``).
    """
    text = (plant_toml(plant)
            + f'\n[task]\nformula = "{formula}"\neta = {float(eta)!r}\n'
            + f'\n[controller]\ngain = {gain_toml(gain)}\ndelta_u = {float(delta_u)!r}\npredicates = "smooth_equivalent"\n'
            + (f'rho_max_side = "{rho_max_side}"\n' if rho_max_side != "below" else "")
            + "\n[initial]\nx = " + _vec(x0) + "\n")
    if noise_bound > 0:
        text += f'\n[noise]\nkind = "piecewise_constant"\nbound = {float(noise_bound)!r}\n'
    return text


def box_spec(horizon: float) -> str:
    """The smallest complete spec: a single integrator in the plane, from the origin into
    the box ``[1, 5]^2`` within ``horizon`` seconds, gain 1, ``delta_u = 1`` (the spec of the
    store's and the plugin's tests, and of the closed-loop benchmark).

    Parameters
    ----------
    horizon : float
        The deadline of ``F[0, horizon]``, in seconds.
    """
    return f"""[[system.plant]]
model = "single_integrator"
components = {{ x = 2 }}

[task]
formula = "F[0,{horizon:g}] (x[0] > 1 & x[1] > 1 & x[0] < 5 & x[1] < 5)"
eta = 1.0

[controller]
gain = 1.0
delta_u = 1.0

[initial]
x = [0.0, 0.0]
"""


_SETTLED = False


def settle_process() -> None:
    """Once per process, after its first run: collect, then move every object alive to the
    cyclic garbage collector's permanent generation (``gc.freeze``), so that its collections
    during the runs after it traverse only what those runs allocate.

    A suite's process holds about 130,000 objects the collector tracks once numpy, scipy,
    cvxpy, numba's compiled code and Hypothesis are loaded, all of them as long-lived as the
    process; each run allocates thousands more (its segments and certificates), and every
    full collection walked all of them: the suite benchmark's 20 examples ran 10 to 20 %
    faster frozen (2026-12-19).  Frozen objects are still freed by reference counting; only
    a cycle among them would never be collected.  The runners call it (:func:`~stlverify.testing.capture.judge_scenario`,
    and through it the property suites and replays, and ``stlverify check``'s examples), so a
    program that runs scenarios itself keeps its collector as it was."""
    global _SETTLED
    if _SETTLED:
        return
    _SETTLED = True
    import gc

    gc.collect()
    gc.freeze()


@dataclass(frozen=True, slots=True)
class Scenario:
    """A spec (TOML text), a controller configuration and explicit piecewise-constant noise.

    ``noise_times`` (K,) and ``noise_values`` (K, n) with ``||values||_inf <= noise_bound``;
    ``controller`` is a name of :data:`stlverify.sim.loop.CONTROLLERS`, ``threshold`` is for
    ``fixed``.
    """

    spec_text: str
    controller: str = "etc"
    threshold: float | None = None
    noise_bound: float = 0.0
    noise_times: tuple[float, ...] = ()
    noise_values: tuple[tuple[float, ...], ...] = ()
    source: str = "scenario"
    x0: tuple[float, ...] | None = None  # replaces the spec's initial state if given
    meta: dict[str, Any] = field(default_factory=dict, compare=False)
    period: float = 0.01  # check period of the periodic rules and of sampled
    #: new values of expression plants' parameters, ``(plant number from 1, name, exact decimal text)``
    params: tuple[tuple[int, str, str], ...] = ()

    # -- building -----------------------------------------------------------------------
    def spec(self) -> Spec:
        spec = loads_spec(self.spec_text, source=self.source)
        if self.params:
            spec = dataclasses.replace(spec, plant=self._with_params(spec.plant))
        if self.x0 is None:
            return spec
        x0 = np.asarray(self.x0, dtype=float)
        if x0.shape != spec.x0.shape or not np.all(np.isfinite(x0)):
            raise ScenarioError(f"{self.source}: x0 must be {spec.x0.size} finite numbers, got {list(self.x0)}")
        return dataclasses.replace(spec, x0=x0)

    def _with_params(self, plant: Any) -> Any:
        from fractions import Fraction

        from ..control.plants import Stack
        from ..control.expression_plant import ExpressionPlant

        agents = list(plant.agents) if isinstance(plant, Stack) else [plant]
        for index, name, value in self.params:
            if not 1 <= index <= len(agents) or not isinstance(agents[index - 1], ExpressionPlant):
                raise ScenarioError(f"{self.source}: params: plant {index} is not an expression plant of the spec")
            try:
                agents[index - 1] = agents[index - 1].with_params({name: Fraction(value)})
            except (ValueError, ZeroDivisionError) as e:
                raise ScenarioError(f"{self.source}: params: {name} = {value!r}: {e}") from None
        return agents[0] if len(agents) == 1 else Stack(tuple(agents))

    def noise(self, n: int) -> Noise:
        if not self.noise_times:
            return ZeroNoise(n)
        vals = np.asarray(self.noise_values, dtype=float)
        if vals.shape != (len(self.noise_times), n):
            raise ScenarioError(f"{self.source}: noise_values must have shape ({len(self.noise_times)}, {n}), "
                                f"got {vals.shape}")
        if not (math.isfinite(self.noise_bound) and self.noise_bound >= 0):
            raise ScenarioError(f"{self.source}: noise_bound must be a finite number >= 0, got {self.noise_bound!r}")
        if np.any(np.abs(vals) > self.noise_bound):
            raise ScenarioError(f"{self.source}: a noise value exceeds noise_bound = {self.noise_bound:g}")
        times = np.asarray(self.noise_times, dtype=float)
        if not (np.all(np.isfinite(times)) and np.all(np.diff(times) > 0)):
            raise ScenarioError(f"{self.source}: noise_times must be finite and strictly increasing")
        return PiecewiseConstant(times, vals, float(self.noise_bound))

    def run(self, *, dt: float = 0.005, max_triggers: int = MAX_TRIGGERS,
            progress: Callable[[int, float, int], None] | None = None) -> tuple[Spec, Any]:
        """Load, validate and simulate; returns the spec and the :class:`~stlverify.sim.traces.Trace`.

        More than ``max_triggers`` in one phase ends the run as a failure (the ``zeno`` check
        reports it): a suite must not hang on a controller that triggers without end.
        ``progress(phase, t, updates)`` is called at every update."""
        from ..sim.loop import controller_named, simulate

        spec = self.spec()
        controller = controller_named(self.controller, threshold=self.threshold, period=self.period)
        return spec, simulate(spec, controller, dt=dt, noise=self.noise(spec.space.dim), max_triggers=max_triggers,
                              progress=progress)

    # -- size, for reports on shrinking --------------------------------------------------
    def size(self) -> dict[str, int]:
        from ..logic.semantics import leaves

        spec = self.spec()
        preds = sum(len(leaves(p.psi)) for p in spec.task.phases)
        return {"predicates": preds, "dimension": spec.space.dim, "phases": len(spec.task.phases),
                "noise_knots": len(self.noise_times)}

    # -- JSON ----------------------------------------------------------------------------
    def to_json(self) -> dict[str, Any]:
        out = {"spec_text": self.spec_text, "controller": self.controller, "threshold": self.threshold,
               "noise_bound": self.noise_bound, "noise_times": list(self.noise_times),
               "noise_values": [list(v) for v in self.noise_values], "source": self.source}
        if self.x0 is not None:  # absent otherwise, so the content hashes of older cases stay
            out["x0"] = list(self.x0)
        if self.period != 0.01:  # likewise
            out["period"] = self.period
        if self.params:  # likewise
            out["params"] = [{"plant": i, "name": k, "value": v} for i, k, v in self.params]
        return out

    @classmethod
    def from_json(cls, data: Any, *, where: str = "scenario") -> "Scenario":
        from ..sim.loop import CONTROLLERS

        if not isinstance(data, dict):
            raise ScenarioError(f"{where}: expected an object, got {type(data).__name__}")
        known = {"spec_text", "controller", "threshold", "noise_bound", "noise_times", "noise_values", "source", "x0",
                 "period", "params"}
        extra = sorted(set(data) - known)
        if extra:
            raise ScenarioError(f"{where}: unknown key(s) {', '.join(extra)}")
        text = data.get("spec_text")
        if not isinstance(text, str) or not text.strip():
            raise ScenarioError(f"{where}.spec_text: expected the spec as TOML text")
        ctl = data.get("controller", "etc")
        if ctl not in CONTROLLERS:
            raise ScenarioError(f"{where}.controller: expected one of {', '.join(CONTROLLERS)}, got {ctl!r}")
        thr = data.get("threshold")
        if thr is not None and (isinstance(thr, bool) or not isinstance(thr, (int, float))):
            raise ScenarioError(f"{where}.threshold: expected a number or null, got {thr!r}")
        bound = data.get("noise_bound", 0.0)
        if isinstance(bound, bool) or not isinstance(bound, (int, float)):
            raise ScenarioError(f"{where}.noise_bound: expected a number, got {bound!r}")
        times, values = data.get("noise_times", []), data.get("noise_values", [])
        if not (isinstance(times, list) and all(isinstance(t, (int, float)) and not isinstance(t, bool) for t in times)):
            raise ScenarioError(f"{where}.noise_times: expected a list of numbers")
        if not (isinstance(values, list) and len(values) == len(times)
                and all(isinstance(v, list) and all(isinstance(c, (int, float)) and not isinstance(c, bool) for c in v)
                        for v in values)):
            raise ScenarioError(f"{where}.noise_values: expected one list of numbers per noise time")
        src = data.get("source", where)
        x0 = data.get("x0")
        if x0 is not None and not (isinstance(x0, list) and all(isinstance(c, (int, float)) and not isinstance(c, bool)
                                                                 for c in x0)):
            raise ScenarioError(f"{where}.x0: expected a list of numbers or null")
        period = data.get("period", 0.01)
        if isinstance(period, bool) or not isinstance(period, (int, float)) or not (math.isfinite(period) and period > 0):
            raise ScenarioError(f"{where}.period: expected a check period > 0 in seconds, got {period!r}")
        params = data.get("params", [])
        if not (isinstance(params, list) and all(
                isinstance(e, dict) and set(e) == {"plant", "name", "value"} and isinstance(e["plant"], int)
                and not isinstance(e["plant"], bool) and isinstance(e["name"], str) and isinstance(e["value"], str)
                for e in params)):
            raise ScenarioError(f"{where}.params: expected a list of {{plant, name, value}} objects (value: exact "
                                "decimal text)")
        return cls(text, ctl, None if thr is None else float(thr), float(bound), tuple(float(t) for t in times),
                   tuple(tuple(float(c) for c in v) for v in values), str(src),
                   None if x0 is None else tuple(float(c) for c in x0), period=float(period),
                   params=tuple((int(e["plant"]), str(e["name"]), str(e["value"])) for e in params))

    def dumps(self) -> str:
        return json.dumps(self.to_json(), indent=2, sort_keys=True)
