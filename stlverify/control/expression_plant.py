"""A user's own plant written as expressions: :class:`ExpressionPlant`, with every derivative,
enclosure and flow generated and compiled from its ``f`` and ``g``
(docs/expressions.md)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from fractions import Fraction
from typing import Any, Callable, ClassVar, Sequence

import numpy as np
from numpy.typing import NDArray

from ..core.errors import DomainError, PlantError
from ..core.intervals import Interval, sum_up
from ..logic.formula import StateSpace
from ..symbolic import tree as ex
from ..symbolic.codegen import gram_bundle, plant_bundle
from ..symbolic.model import Model, box_text
from .plants import Plant

__all__ = ["ExpressionPlant"]

Array = NDArray[np.float64]


#: boxes the Assumption-1 bound of an expression plant may bisect its domain into
GRAM_BOXES = 4096
#: Assumption 1 holds when the lower bound of ``lambda_min(g g^T)`` exceeds this
GRAM_TOL = 1e-12


@dataclass(frozen=True, slots=True, eq=False)
class ExpressionPlant(Plant):
    """One agent ``x' = f(x) + g(x) u`` whose ``f`` and ``g`` are expressions of its own state.

    The expressions are exact trees (:mod:`stlverify.symbolic.tree`, from
    :func:`~stlverify.logic.parser.parse_expression`); their Jacobians, point values and
    outward-rounded enclosures are generated and compiled from them
    (:class:`~stlverify.symbolic.model.Model`), and a held input is integrated by a compiled
    Runge-Kutta method (:mod:`stlverify.control._integrator`).  Nothing is hand-written per
    model, so nothing per model can be wrong by hand.

    Parameters
    ----------
    space : StateSpace
        The agent's named components; the trees' coordinates index it.
    inputs : int
        ``m``, the number of inputs.
    f_exprs : tuple of Node
        ``n`` trees (``0`` for no drift).
    g_exprs : tuple of tuple of Node
        ``n`` rows of ``m`` trees.
    bounds : tuple of (float, float)
        The domain, one ``(lo, hi)`` per coordinate (``-inf``, ``inf`` where unbounded): where
        Assumption 1 and the expressions' definedness are checked, and every certified box
        must lie.
    where : str
        Where the model came from, for messages (``spec.toml: system.plant[1]``).
    """

    expressions: ClassVar[bool] = True
    space: StateSpace
    inputs: int
    f_exprs: tuple[ex.Node, ...]
    g_exprs: tuple[tuple[ex.Node, ...], ...]
    bounds: tuple[tuple[float, float], ...]
    where: str = ""
    model: Model = field(init=False, repr=False)
    _facts: dict[str, Any] = field(init=False, repr=False)
    name: ClassVar[str] = "expression"

    def __post_init__(self) -> None:
        n, m = self.space.dim, self.inputs
        if isinstance(m, bool) or not isinstance(m, int) or m < 1:
            raise PlantError(f"{self.where}: inputs = {m!r} must be a positive integer (the number of inputs m)")
        if len(self.f_exprs) != n or len(self.g_exprs) != n or any(len(r) != m for r in self.g_exprs):
            raise PlantError(f"{self.where}: f needs {n} expressions and g {n} rows of {m} (the state has {n} "
                             f"coordinates, the plant {m} inputs)")
        if len(self.bounds) != n or not all(lo < hi for lo, hi in self.bounds):
            raise PlantError(f"{self.where}: the domain needs one interval lo < hi per coordinate")
        labels = tuple(self.space.labels())
        object.__setattr__(self, "model", Model(plant_bundle(self.f_exprs, self.g_exprs, n, m),
                                                tuple(self.f_exprs) + tuple(e for r in self.g_exprs for e in r),
                                                labels))
        object.__setattr__(self, "_facts", {})

    def __reduce__(self) -> tuple[Any, ...]:  # the defining fields: the compiled side is looked up again
        return ExpressionPlant, (self.space, self.inputs, self.f_exprs, self.g_exprs, self.bounds, self.where)

    @classmethod
    def from_expressions(cls, components: dict[str, int], *, inputs: int, g: Sequence[Sequence[Any]],
                         f: Sequence[Any] | None = None, params: dict[str, Any] | None = None,
                         domain: dict[str, Any] | None = None, where: str = "plant") -> "ExpressionPlant":
        """An expression plant from text or sympy expressions, as a spec's
        ``model = "expression"`` table gives them.

        Parameters
        ----------
        components : dict of str to int
            The named state components and their dimensions (``{"p": 2, "th": 1}``).
        inputs : int
            ``m``.
        g : sequence of sequences
            ``n`` rows of ``m`` entries, each expression text (``"0.5*cos(th)"``), a number, or
            a sympy expression whose symbols are the state's labels (``th``, ``p[0]``) or
            parameters.
        f : sequence, optional
            ``n`` entries as for ``g`` (default: no drift).
        params : dict of str to number, optional
            Named constants; text numbers and ``Fraction`` are exact, a float its double's value.
        domain : dict of str to [lo, hi], optional
            A box per component (or one ``[lo, hi]`` per coordinate), as the spec's ``domain``.
        where : str
            The model's name in messages.

        Raises
        ------
        SpecError
            For a malformed entry, naming it (:class:`ParseError` for text).
        """
        from fractions import Fraction

        from ..logic.parser import parse_expression

        space = StateSpace.from_dims(components, where=f"{where}: components")
        exact = {k: (Fraction(str(v)) if isinstance(v, str) else Fraction(v)) for k, v in (params or {}).items()}
        labels = space.labels()
        variables = {lab: (i, lab) for i, lab in enumerate(labels)}

        def tree(v: Any, at: str) -> ex.Node:
            if isinstance(v, str):
                return parse_expression(v, space, params=exact, where=at)
            try:
                return ex.from_sympy(v, variables, exact)
            except ValueError as e:
                raise PlantError(f"{at}: {e}") from None

        n = space.dim
        if len(g) != n:
            raise PlantError(f"{where}: g needs {n} rows (one per coordinate: {', '.join(labels)}), got {len(g)}")
        g_t = tuple(tuple(tree(e, f"{where}: g[{i}][{j}]") for j, e in enumerate(row)) for i, row in enumerate(g))
        f_t = tuple(tree(e, f"{where}: f[{i}]") for i, e in enumerate(f)) if f is not None else \
            tuple(ex.number(0) for _ in range(n))
        bounds = [(-math.inf, math.inf)] * n
        for name, v in (domain or {}).items():
            if name not in space:
                raise PlantError(f"{where}: domain.{name} is not a component ({', '.join(space.names)})")
            comp = space[name]
            pairs = v if (len(v) and isinstance(v[0], (list, tuple))) else [v] * comp.dim
            for k, (lo, hi) in enumerate(pairs):
                bounds[comp.start + k] = (float(lo), float(hi))
        return cls(space, inputs, f_t, g_t, tuple(bounds), where)

    @property
    def params(self) -> dict[str, Fraction]:
        """The model's named constants and their exact values."""
        out: dict[str, Any] = {}
        for t in (*self.f_exprs, *(e for r in self.g_exprs for e in r)):
            out.update(ex.parameters(t))
        return out

    def with_params(self, values: dict[str, Any]) -> "ExpressionPlant":
        """The same model with some named constants given other values (the same shape: no
        new code is compiled).

        Parameters
        ----------
        values : dict of str to number
            New values by parameter name; each must be one of :attr:`params`.
        """
        from fractions import Fraction

        unknown = sorted(set(values) - set(self.params))
        if unknown:
            raise PlantError(f"{self.where}: no parameter {', '.join(unknown)}; its parameters are "
                             f"{', '.join(self.params) or 'none'}")
        exact = {k: Fraction(v) if not isinstance(v, str) else Fraction(v) for k, v in values.items()}
        return ExpressionPlant(self.space, self.inputs, tuple(ex.substitute(t, exact) for t in self.f_exprs),
                               tuple(tuple(ex.substitute(t, exact) for t in r) for r in self.g_exprs), self.bounds,
                               self.where)

    @property
    def n(self) -> int:  # type: ignore[override]
        return self.space.dim

    @property
    def m(self) -> int:  # type: ignore[override]
        return self.inputs

    @property
    def domain(self) -> tuple[Array, Array]:
        lo = np.array([b[0] for b in self.bounds], dtype=float)
        hi = np.array([b[1] for b in self.bounds], dtype=float)
        return lo, hi

    # -- points -------------------------------------------------------------------------------
    def _point(self, name: str, xs: Array) -> Array:
        return self.model.point(name, np.asarray(xs, dtype=float).reshape(-1, self.n))

    def f(self, x: Array) -> Array:
        return self._point("point_fg", x)[0, : self.n]

    def g(self, x: Array) -> Array:
        n, m = self.n, self.m
        return self._point("point_fg", x)[0, n:n + n * m].reshape(n, m)

    def f_many(self, xs: Array) -> Array:
        return self._point("point_fg", xs)[:, : self.n] if len(xs) else np.zeros((0, self.n))

    def g_many(self, xs: Array) -> Array:
        n, m = self.n, self.m
        if not len(xs):
            return np.zeros((0, n, m))
        return self._point("point_fg", xs)[:, n:n + n * m].reshape(-1, n, m)

    def dg_dx(self, x: Array) -> Array:
        n, m = self.n, self.m
        o = n + n * m
        return self._point("point_full", x)[0, o:o + n * m * n].reshape(n, m, n)

    def jac_f(self, x: Array) -> Array:
        n, m = self.n, self.m
        o = n + n * m + n * m * n
        return self._point("point_full", x)[0, o:o + n * n].reshape(n, n)

    # -- boxes ----------------------------------------------------------------------------------
    def _enclosures(self, box: Interval) -> tuple[Array, Array]:
        return self.model.enclose(box.lo, box.hi, what=f"the plant {self.where or self.describe()}")

    def enclose_f(self, box: Interval) -> Interval:
        lo, hi = self._enclosures(box)
        return Interval._new(lo[: self.n].copy(), hi[: self.n].copy())

    def enclose_g(self, box: Interval) -> Interval:
        return self.enclose_g_dg(box)[0]

    def enclose_dg_dx(self, box: Interval) -> Interval:
        return self.enclose_g_dg(box)[1]

    def enclose_g_dg(self, box: Interval) -> tuple[Interval, Interval]:
        lo, hi = self._enclosures(box)
        n, m = self.n, self.m
        a, b = n, n + n * m
        return (Interval._new(lo[a:b].reshape(n, m), hi[a:b].reshape(n, m)),
                Interval._new(lo[b:b + n * m * n].reshape(n, m, n), hi[b:b + n * m * n].reshape(n, m, n)))

    def _gu(self, lo: Array, hi: Array, u: Array) -> tuple[Interval, Interval, Interval, Interval]:
        """The generated ``gu`` over ``[lo, hi]`` with the point ``u``: ``f``, ``g u`` (grouped
        by the functions of the state it multiplies), ``df/dx`` and ``d(g u)/dx``."""
        n = self.n
        ua = np.asarray(u, dtype=float).reshape(self.m)
        olo, ohi = self.model.enclose(np.concatenate([lo, ua]), np.concatenate([hi, ua]),
                                      what=f"the plant {self.where or self.describe()}", name="gu")
        a, b = 2 * n, 2 * n + n * n
        return (Interval._new(olo[:n], ohi[:n]), Interval._new(olo[n:a], ohi[n:a]),
                Interval._new(olo[a:b].reshape(n, n), ohi[a:b].reshape(n, n)),
                Interval._new(olo[b:].reshape(n, n), ohi[b:].reshape(n, n)))

    def enclose_velocity(self, box: Interval, u: Array) -> Interval:
        """``f(B) + (g u)(B)`` (``g u`` grouped by the functions of the state it multiplies)
        intersected with its mean-value form ``v(c) + J_v(B) (B - c)`` (``c`` the box's
        centre), coordinate by coordinate, as the kernels compute it
        (:func:`stlverify.certificate._kernel._expression_velocity`)."""
        f, gu, jf, dgu = self._gu(box.lo, box.hi, u)
        centre = np.clip(0.5 * box.lo + 0.5 * box.hi, box.lo, box.hi)
        try:
            fc, guc, _, _ = self._gu(centre, centre, u)
        except DomainError:
            return f + gu
        rad = np.maximum(np.nextafter(box.hi - centre, np.inf), np.nextafter(centre - box.lo, np.inf))
        mean = fc + guc + ((jf + dgu) * Interval(-rad, rad)[None, :]).sum(axis=1)
        return (f + gu).intersect(mean)

    def enclose_input_map(self, box: Interval, gain: Array) -> tuple[Interval, Interval]:
        """``g K`` (n, m) and ``d(g K)/dx`` (n, m, n) over ``box``, column by column of ``K``
        (m, m) from the generated ``gu``, as the kernels compute them."""
        n, m = self.n, self.m
        lo, hi = np.empty((n, m)), np.empty((n, m))
        dlo, dhi = np.empty((n, m, n)), np.empty((n, m, n))
        for c in range(m):
            _, gu, _, dgu = self._gu(box.lo, box.hi, np.asarray(gain, dtype=float)[:, c])
            lo[:, c], hi[:, c] = gu.lo, gu.hi
            dlo[:, c, :], dhi[:, c, :] = dgu.lo, dgu.hi
        return Interval._new(lo, hi), Interval._new(dlo, dhi)

    # -- Assumption 1 -------------------------------------------------------------------------
    def gram_lambda_min(self) -> float:
        """A sound lower bound of ``lambda_min(g(x) g(x)^T)`` over the domain: the
        Gershgorin bound of an enclosure of ``g g^T`` (derived and simplified symbolically,
        so ``cos^2 + sin^2`` is 1, not an interval around it), the domain bisected along the
        coordinates it reads (up to :data:`GRAM_BOXES` boxes) until the bound is positive
        everywhere or a box is found where it is not (:meth:`why_singular` says where)."""
        if "lambda" not in self._facts:
            self._facts["lambda"], self._facts["why"] = _gram_bound(self)
        return float(self._facts["lambda"])

    def why_singular(self) -> str:
        self.gram_lambda_min()
        return str(self._facts["why"])

    # -- flows --------------------------------------------------------------------------------
    def held(self, x0: Array, u: Array, w: Array, *, compiled: bool = False) -> Callable[[Array], Array]:
        """The flow of ``x' = f(x) + g(x) u + w`` from ``x0``, integrated on demand by the
        compiled Runge-Kutta method (:class:`~stlverify.control._integrator.IntegratedFlow`)."""
        return _integrated(((self, 0, 0),), x0, u, w)

    @staticmethod
    def held_together(agents: tuple[tuple["ExpressionPlant", int, int], ...], x0: Array, u: Array,
                      w: Array) -> Callable[[Array], Array]:
        """The flow of several expression agents side by side, in one compiled integration.

        Parameters
        ----------
        agents : tuple of (ExpressionPlant, int, int)
            Each agent with the offsets of its states in ``x`` and of its inputs in ``u``.
        x0, u, w : ndarray
            The whole team's initial state, held input and noise.
        """
        return _integrated(agents, x0, u, w)

    def describe(self) -> str:
        return f"{self.name} (n={self.n}, m={self.m})"


def _integrated(agents: tuple[tuple["ExpressionPlant", int, int], ...], x0: Array, u: Array,
                w: Array) -> Callable[[Array], Array]:
    """One compiled integration of several expression agents side by side (offsets into
    ``x`` and ``u``)."""
    from ._integrator import IntegratedFlow

    k = max(max(a.model.slots.size for a, _, _ in agents), 1)
    addrs = np.array([a.model.address("point_fg") for a, _, _ in agents], dtype=np.int64)
    consts = np.zeros((len(agents), k))
    for i, (a, _, _) in enumerate(agents):
        consts[i, : a.model.slots.size] = a.model.slots
    blocks = np.array([(o, uo, a.n, a.m) for a, o, uo in agents], dtype=np.int64)
    return IntegratedFlow(addrs, consts, blocks, x0, u, w)


def _expression_block_arrays(agents: Sequence[Plant]) -> tuple[Array, ...]:
    """The expression agents' compiled side, one row per agent (zeros for the others), as
    the kernels take it: ``(addresses (B, 2) int64 [point f and g, gu], numbers (B, K),
    their lower and upper enclosures (B, K), the widest output (B,) int64)``: the two
    functions the kernels call (the others are compiled when the numpy side asks for them).  The addresses are this process's: never store or send them.

    Parameters
    ----------
    agents : sequence of Plant
        The plant's agents, in order.
    """
    models = [a.model if isinstance(a, ExpressionPlant) else None for a in agents]
    k = max([mo.slots.size for mo in models if mo is not None] + [1])
    addr = np.zeros((len(agents), 2), dtype=np.int64)
    c, clo, chi = (np.zeros((len(agents), k)) for _ in range(3))
    width = np.zeros(len(agents), dtype=np.int64)
    for i, mo in enumerate(models):
        if mo is None:
            continue
        addr[i] = [mo.address(name) for name in ("point_fg", "gu")]
        c[i, : mo.slots.size], clo[i, : mo.slots.size], chi[i, : mo.slots.size] = mo.slots, mo.slots_lo, mo.slots_hi
        width[i] = max(mo.functions().widths.values())
    return addr, c, clo, chi, width


def _gram_bound(plant: ExpressionPlant) -> tuple[float, str]:
    """(lower bound of lambda_min(g g^T) on the domain, why it is not positive)."""
    n = plant.n
    trees = tuple(e for r in plant.g_exprs for e in r)
    gram = Model(gram_bundle(trees, n, plant.m), trees, tuple(plant.space.labels()))
    reads = gram.functions().module.READS  # the coordinates g g^T depends on
    lo0, hi0 = plant.domain
    iu, ju = np.triu_indices(n)
    off = iu != ju

    def bound(lo: Array, hi: Array) -> float:
        glo, ghi = gram.enclose(lo, hi, what=plant.where or plant.describe())
        mag = Interval._new(glo, ghi).mag
        full = np.zeros((n, n))
        full[iu[off], ju[off]] = mag[off]
        full[ju[off], iu[off]] = mag[off]
        rows = sum_up(full, axis=1)  # each row's off-diagonal mass, rounded up
        diag = glo[iu == ju]
        return float(min(math.nextafter(float(d) - float(r), -math.inf) for d, r in zip(diag, rows)))

    boxes = [(bound(lo0, hi0), lo0, hi0)]
    done: list[float] = []
    while boxes:
        boxes.sort(key=lambda b: b[0])
        worst, lo, hi = boxes.pop(0)
        if worst > GRAM_TOL:
            done.append(worst)
            continue
        widths = np.where(np.isin(np.arange(n), reads) & np.isfinite(hi - lo), hi - lo, 0.0)
        j = int(np.argmax(widths))
        if len(boxes) + len(done) >= GRAM_BOXES or widths[j] <= 1e-9 * max(1.0, abs(lo[j]) + abs(hi[j])):
            centre = np.where(np.isfinite(lo) & np.isfinite(hi), 0.5 * (lo + hi),
                              np.where(np.isfinite(lo), lo, np.where(np.isfinite(hi), hi, 0.0)))
            g = plant.g(centre)
            lam = float(np.linalg.eigvalsh(g @ g.T).min()) if g.shape[1] >= g.shape[0] else 0.0
            labels = plant.space.labels()
            box = box_text(tuple(labels), lo, hi)
            state = ", ".join(f"{a} = {v:.6g}" for a, v in zip(labels, centre.tolist()))
            if lam <= GRAM_TOL:
                why = (f"g(x) g(x)^T is singular or nearly so at {state} (lambda_min = {lam:.3g}): every state "
                       "needs an independent input direction there; restrict the domain to where it has one")
            else:
                why = (f"no positive lower bound of lambda_min(g g^T) could be proven on the box {box} (the bound "
                       f"there is {worst:.3g}, lambda_min at its centre {state} is {lam:.3g}); declare a bounded "
                       "domain for the components g depends on, or a smaller one")
            return worst, why
        mid = 0.5 * (lo[j] + hi[j])
        a_hi, b_lo = hi.copy(), lo.copy()
        a_hi[j], b_lo[j] = mid, mid
        boxes += [(bound(lo, a_hi), lo, a_hi), (bound(b_lo, hi), b_lo, hi)]
    return min(done), ""
