"""From expression trees to the source of compiled point and interval functions.

A *bundle* is what one generated module computes for one model: a predicate's ``h`` with
its gradient and Hessian, or an agent's ``f`` and ``g`` with their Jacobians.  The steps:

1. the trees become sympy expressions (:meth:`~stlverify.symbolic.tree.Node.to_sympy`) in
   real symbols ``y0 ...`` for the coordinates and ``c0 ...`` for the number slots of their
   :func:`~stlverify.symbolic.tree.shape` (so models that differ only in their numbers share
   one module); integer exponents stay literal;
2. sympy differentiates them, and ``cse`` shares their common subexpressions;
3. each function of the bundle is written as Python source for a numba ``cfunc`` (compiled
   on first use, :mod:`stlverify.symbolic.compiled`): a point function in
   floats (the C library's ``sin``, ``exp``...) and an interval function that calls the
   outward-rounded primitives of :mod:`stlverify.core._rounding` for every operation, with
   sympy's exact numbers enclosed between two floats (``1/3``, ``pi``) and the slots
   enclosed by the caller.  Every division, ``sqrt``, ``log``, ``tan`` and real power first
   checks that its argument's enclosure lies in its domain and otherwise returns the
   operation's number, so a box on which the expression is not defined is refused, never
   answered with a NaN; :attr:`Generated.operations` says what each number is.

Nothing here runs user text: the trees come from the grammar (:mod:`stlverify.logic.parser`),
and the source is written from sympy's expression objects by this module's printers.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction
from typing import Any, Iterable

from .tree import Node, Shape, enclose_fraction, real_functions, slot_key

__all__ = ["Bundle", "Generated", "Operation", "predicate_bundle", "plant_bundle", "gram_bundle", "generate",
           "CODEGEN_VERSION", "INTERVAL_FUNCTIONS", "operations_of"]

#: bumped whenever the generated source changes for the same trees
CODEGEN_VERSION = 13
#: the functions that take boxes (the rest take points)
INTERVAL_FUNCTIONS = ("interval", "gu")


@dataclass(frozen=True, slots=True)
class Operation:
    """An operation of an interval function that can leave its domain: what it checks
    (``"division"``, ``"sqrt"``, ``"log"``, ``"tan"``, ``"power"``) and its argument's text
    in the bundle's symbols (``y0`` for the first coordinate, ``c0`` for the first number)."""

    kind: str
    argument: str
    expression: str


@dataclass(frozen=True, slots=True)
class Bundle:
    """The functions one generated module holds, for trees of one shape.

    Parameters
    ----------
    kind : {"predicate", "plant", "gram"}
        A predicate's ``h(y)`` (one tree), one agent's ``f`` (``nb`` trees) and ``g``
        (``nb * mb`` trees, row by row), in its own coordinates ``y``, or the upper triangle
        of an agent's ``g g^T`` (from its ``g``), simplified with its numbers exact (no
        slots: whether ``cos^2 + sin^2`` cancels depends on them).
    shape : Shape
        The trees' shape (:func:`~stlverify.symbolic.tree.shape`).
    nb, mb : int
        The coordinates and, for a plant, the inputs.
    """

    kind: str
    shape: Shape
    nb: int
    mb: int = 0

    @property
    def functions(self) -> dict[str, int]:
        """Each function's name and output width."""
        k = self.nb
        if self.kind == "gram":
            return {"interval": k * (k + 1) // 2}
        if self.kind == "predicate":
            full = 1 + k + k * (k + 1) // 2
            return {"point_vg": 1 + k, "point_full": full, "interval": full}
        n, m = self.nb, self.mb
        full = n + n * m + n * m * n + n * n
        return {"point_fg": n + n * m, "point_full": full, "interval": full, "gu": 2 * n + 2 * n * n}

    def arguments(self, name: str) -> int:
        """How many coordinates function ``name`` takes: the bundle's, and for ``gu`` a
        vector ``u`` of the agent's input size after them (points, as degenerate intervals)."""
        return self.nb + (self.mb if name == "gu" else 0)

    def output(self, name: str, k: int) -> tuple[str, int | None]:
        """What output ``k`` of function ``name`` is, in words (``"g[0][1]"``, ``"dh/dy1"``),
        and the index of the tree it comes from (``None`` for a derivative of one)."""
        n, m = self.nb, self.mb
        if self.kind == "predicate":
            if k == 0:
                return "h", 0
            if k <= n:
                return f"the derivative of h in its coordinate {k - 1}", None
            return "the second derivative of h", None
        if self.kind == "gram":
            return "g g^T", None
        if k < n:
            return f"f[{k}]", k
        if name == "interval" and k < n + n * m:
            i, j = divmod(k - n, m)
            return f"g[{i}][{j}]", n + i * m + j
        if name == "gu" and k < 2 * n:
            return f"row {k - n} of g u", None
        return "a derivative of f or g", None

    @property
    def key(self) -> str:
        """The text that identifies the generated module (its file is named by its digest)."""
        return f"v{CODEGEN_VERSION}|{self.kind}|{self.nb}|{self.mb}|{len(self.shape.slots)}|{self.shape.text}"


def predicate_bundle(h: Node) -> Bundle:
    """The bundle of a predicate ``h``, in the coordinates it reads (sorted).

    Parameters
    ----------
    h : Node
        The predicate's function (``h >= 0`` is the predicate).
    """
    from .tree import shape

    s = shape((h,))
    return Bundle("predicate", s, len(s.variables))


def plant_bundle(f: tuple[Node, ...], g: tuple[tuple[Node, ...], ...], nb: int, mb: int) -> Bundle:
    """The bundle of one agent: ``f`` (nb trees) and ``g`` (nb rows of mb trees) in the
    agent's own coordinates ``0 .. nb - 1``.

    Parameters
    ----------
    f : tuple of Node
        The drift, one tree per coordinate.
    g : tuple of tuple of Node
        The input matrix, row by row.
    nb, mb : int
        The agent's coordinates and inputs.
    """
    from .tree import shape

    trees = tuple(f) + tuple(e for row in g for e in row)
    return Bundle("plant", shape(trees, tuple(range(nb))), nb, mb)


def gram_bundle(g: tuple[Node, ...], nb: int, mb: int) -> Bundle:
    """The bundle of ``g g^T`` (upper triangle, row by row) of one agent's ``g``: its shape is
    the exact text of ``g``, so it is compiled per model.

    Parameters
    ----------
    g : tuple of Node
        The input matrix's ``nb * mb`` trees, row by row.
    nb, mb : int
        The agent's coordinates and inputs.
    """
    from .tree import Shape

    exact = ";".join(_exact_text(t) for t in g)
    return Bundle("gram", Shape(f"{exact}|{nb}x{mb}", (), tuple(range(nb))), nb, mb)


def _exact_text(t: Node) -> str:
    """A tree's text with its coordinates by index (``$2``) and its numbers exact."""
    from .tree import shape

    s = shape((t,), tuple(range(max(t.variables(), default=-1) + 1)))
    out = s.text
    for j in range(len(s.slots) - 1, -1, -1):
        v = s.slots[j]
        out = out.replace(f"#{j}", f"({v.numerator}/{v.denominator})")
    return out


@dataclass(frozen=True, slots=True)
class Generated:
    """A bundle's module source and, per interval function, its checked operations in order."""

    source: str
    operations: tuple[Operation, ...]


# -- 1 and 2: sympy --------------------------------------------------------------------------------
def _sympy_outputs(bundle: Bundle, trees: tuple[Node, ...]) -> tuple[list[Any], list[Any], dict[str, list[Any]]]:
    """The bundle's symbols and every function's outputs as sympy expressions (a plant's
    ``velocity`` also reads the inputs ``u0 ...``, after the coordinates)."""
    import sympy

    ys = list(sympy.symbols(f"y0:{bundle.nb}", real=True)) if bundle.nb else []
    ys += list(sympy.symbols(f"u0:{bundle.mb}", real=True)) if bundle.kind == "plant" and bundle.mb else []
    if bundle.kind == "gram":
        return _gram_outputs(bundle, trees, ys)
    cs = list(sympy.symbols(f"c0:{len(bundle.shape.slots)}", real=True)) if bundle.shape.slots else []
    place = {v: k for k, v in enumerate(bundle.shape.variables)}
    keys: dict[Any, int] = {}

    def slot(num: Any) -> Any:  # numbered as shape() numbers them: in order of first occurrence, per key
        return cs[keys.setdefault(slot_key(num), len(keys))]

    exprs = [t.to_sympy(lambda v: ys[place[v.index]], slot) for t in trees]
    if len(keys) != len(cs):  # pragma: no cover - the two traversals must agree
        raise AssertionError("the sympy conversion met other numbers than the shape numbered")
    out: dict[str, list[Any]] = {"guards": _guards(trees, lambda t: t.to_sympy(lambda v: ys[place[v.index]], slot))}
    if bundle.kind == "predicate":
        h = exprs[0]
        grad = [sympy.diff(h, y) for y in ys]
        hess = [_sign_squares(sympy.diff(grad[i], ys[j])) for i in range(len(ys)) for j in range(i, len(ys))]
        out["point_vg"] = [h, *grad]
        out["point_full"] = out["interval"] = [h, *grad, *hess]
    else:
        n, m = bundle.nb, bundle.mb
        f, g = exprs[:n], exprs[n:]
        dg = [_sign_squares(sympy.diff(g[i * m + j], ys[k])) for i in range(n) for j in range(m) for k in range(n)]
        jf = [_sign_squares(sympy.diff(f[i], ys[k])) for i in range(n) for k in range(n)]
        out["point_fg"] = [*f, *g]
        out["point_full"] = out["interval"] = [*f, *g, *dg, *jf]
        gu = _grouped_product(g, ys[:n], ys[n:], n, m)
        out["gu"] = [*f, *gu, *jf, *(_sign_squares(sympy.diff(gu[i], ys[k])) for i in range(n) for k in range(n))]
    return ys, cs, out


def _sign_squares(e: Any) -> Any:
    """``e`` with every even power of ``sign(u)`` (abs's derivative) read as 1.

    ``sign(u)^2`` is 1 off ``u = 0`` and tends to 1 there from both sides.  It enters the
    derivatives of ``F(|u|)`` through the chain rule, ``d2/du2 F(|u|) = F''(|u|) sign(u)^2
    + 2 F'(|u|) delta(u)``, and where that derivative exists at the kink (``F'(0) = 0``, as
    for ``cos(|u|)`` or ``|u|^2``) it is ``F''(0)``; reading the square as ``sign(0)^2 = 0``
    would give 0 (a wrong point value, and an enclosure that misses it on a box ``[0, 0]``).
    Where ``F'(0) != 0`` the delta term is unbounded on any box that meets the kink, and the
    kernels read it as a kink in the box whatever the square is."""
    import sympy

    sign = real_functions()[1]
    return e.replace(lambda w: w.is_Pow and isinstance(w.base, sign) and w.exp.is_Integer and int(w.exp) % 2 == 0,
                     lambda w: sympy.Integer(1))


#: an entry of g is regrouped for the velocity only while its expansion stays this many
#: times its own size (plus a few operations)
_EXPANSION_GROWTH = 4


def _grouped_product(g: list[Any], ys: list[Any], us: list[Any], n: int, m: int) -> list[Any]:
    """``g u`` with each row's terms grouped by the functions of the state they multiply:
    ``(g u)_r = sum_k a_k(x) (sum_j C_rjk u_j)``, from ``g_rj = sum_k C_rjk a_k(x)`` after
    ``expand`` and ``expand_trig``.  The sums over ``u`` are then points, up to rounding, and
    only the ``a_k`` are intervals: a robot's ``Rot(th) (M u)`` is enclosed as tightly as its
    closed form, where ``sum_j g_rj(B) u_j`` pays for every wheel speed that cancels another.
    The kernels use it for the velocity ``f + g u_hat`` and, column by column of the gain,
    for the law's input map ``g K``.  A row whose expansion would grow too much keeps
    ``sum_j g_rj u_j``."""
    import sympy

    rows = []
    for r in range(n):
        groups: dict[Any, Any] = {}
        grouped = True
        for j in range(m):
            entry = g[r * m + j]
            expanded = sympy.expand(sympy.expand_trig(entry))
            if sympy.count_ops(expanded) > _EXPANSION_GROWTH * sympy.count_ops(entry) + 8:
                grouped = False
                break
            for term in sympy.Add.make_args(expanded):
                coeff, dep = term.as_independent(*ys, as_Add=False)
                groups[dep] = groups.get(dep, sympy.Integer(0)) + coeff * us[j]
        if grouped:  # and each input sum with its common factors taken out: c (u0 + u1), not c u0 + c u1
            rows.append(sympy.Add(*(dep * sympy.factor_terms(w) for dep, w in groups.items())))
        else:
            rows.append(sympy.Add(*(g[r * m + j] * us[j] for j in range(m))))
    return rows


def _gram_outputs(bundle: Bundle, trees: tuple[Node, ...], ys: list[Any]) -> tuple[list[Any], list[Any], dict[str, list[Any]]]:
    """``g g^T``'s upper triangle from ``g`` with exact numbers, each entry in the form with
    the fewest operations of: as multiplied, simplified (``trigsimp``), and expanded then
    simplified (where the rotations of a robot's ``g`` cancel to constants); expanding
    ``1/(x - 1)^2`` would lose what its enclosure needs."""
    import sympy

    n, m = bundle.nb, bundle.mb
    exact = [t.to_sympy(lambda v: ys[v.index], lambda num: sympy.Rational(num.value.numerator, num.value.denominator))
             for t in trees]
    gm = sympy.Matrix(n, m, exact)
    gg = gm * gm.T

    def simplest(e: Any) -> Any:  # the form with the fewest operations: usually the tightest to enclose
        forms = [e, sympy.trigsimp(e), sympy.trigsimp(sympy.expand(e))]
        return min(forms, key=sympy.count_ops)

    guards = _guards(trees, lambda t: t.to_sympy(lambda v: ys[v.index], lambda num: sympy.Rational(
        num.value.numerator, num.value.denominator)))
    return ys, [], {"interval": [simplest(gg[i, j]) for i in range(n) for j in range(i, n)], "guards": guards}


def _guards(trees: tuple[Node, ...], convert: Any) -> list[tuple[int, Any]]:
    """The operations of the trees that can leave their domain (a division by an expression
    of the state, ``sqrt``, ``log``, ``tan``, a power that is not a natural number), each as
    a sympy expression whose enclosure checks its argument.  sympy simplifies as it builds
    (``sqrt(x)^2`` is ``x``, ``log(x)/log(x)`` is 1), which would drop these checks from the
    outputs; the interval functions therefore enclose each of them first, from the tree as
    written, so a box on which the expression is not defined is refused.  Each comes with
    the index of its tree."""
    from .tree import BinOp, Call, Num, Pow

    out: list[tuple[int, Any]] = []
    for k, tree in enumerate(trees):
        for node in tree.walk():
            if node.constant:
                continue
            match node:
                case BinOp(op="/", right=b) if not b.constant:
                    out.append((k, convert(b) ** -1))
                case Call(fn="sqrt" | "log" | "tan"):
                    out.append((k, convert(node)))
                case Pow(exponent=e) if not (isinstance(e, Num) and e.value.denominator == 1 and e.value >= 0):
                    out.append((k, convert(node)))
    return list(dict.fromkeys(out))


# -- 3: printers ---------------------------------------------------------------------------------
class _Printer:
    """Common: the symbols' roles (coordinate, number slot, shared subexpression)."""

    def __init__(self, ys: list[Any], cs: list[Any]) -> None:
        self.ys = {y: i for i, y in enumerate(ys)}
        self.cs = {c: i for i, c in enumerate(cs)}


def _float(v: float) -> str:
    return repr(float(v)) if math.isfinite(v) else ("math.inf" if v > 0 else "-math.inf")


class _PointPrinter(_Printer):
    """Python float expressions for numba (the point functions)."""

    def __init__(self, ys: list[Any], cs: list[Any]) -> None:
        super().__init__(ys, cs)
        self.temps: dict[Any, str] = {}

    def __call__(self, e: Any) -> str:
        import sympy

        if e in self.temps:
            return self.temps[e]
        if e in self.ys:
            return f"x[{self.ys[e]}]"
        if e in self.cs:
            return f"c[{self.cs[e]}]"
        if e is sympy.pi:
            return "math.pi"
        if e.is_Number:
            return _float(float(Fraction(int(e.p), int(e.q)))) if e.is_Rational else _float(float(e))
        if e.is_Add:
            return "(" + " + ".join(self(a) for a in e.args) + ")"
        if e.is_Mul:
            args = list(e.args)
            if args[0] == -1:
                return "(-" + self(sympy.Mul(*args[1:])) + ")"
            return "(" + " * ".join(self(a) for a in args) + ")"
        if e.is_Pow:
            b, p = e.args
            if p.is_Integer:
                k = int(p)
                base = self(b)
                if k == 0:
                    return "1.0"
                mag = abs(k)
                pos = " * ".join([base] * mag) if mag <= 3 else f"{base} ** {mag}"
                return f"({pos})" if k > 0 else f"(1.0 / ({pos}))"
            if p == sympy.Rational(1, 2):
                return f"math.sqrt({self(b)})"
            if p == sympy.Rational(-1, 2):
                return f"(1.0 / math.sqrt({self(b)}))"
            return f"({self(b)} ** {self(p)})"
        fn = type(e).__name__
        calls = {"sin": "math.sin", "cos": "math.cos", "tan": "math.tan", "exp": "math.exp", "log": "math.log",
                 "tanh": "math.tanh", "atan": "math.atan", "Abs": "abs", "RealAbs": "abs", "sign": "_point_sign",
                 "RealSign": "_point_sign"}
        if fn in calls:
            return f"{calls[fn]}({self(e.args[0])})"
        if fn == "DiracDelta":
            return "0.0"  # the kink's curvature is taken as 0 at points, as the norm's and abs's
        raise TypeError(f"no point code for the sympy node {fn} in {e}")


class _IntervalPrinter(_Printer):
    """Statements that enclose each subexpression, one outward-rounded operation each."""

    def __init__(self, ys: list[Any], cs: list[Any], operations: list[Operation], expand: Any) -> None:
        super().__init__(ys, cs)
        self.lines: list[str] = []
        self.done: dict[Any, tuple[str, str]] = {}
        self.operations = operations
        self.expand = expand  # sympy expression with shared subexpressions substituted back
        self.count = 0
        self.deps: dict[Any, frozenset[int]] = {}  # the checked operations each expression's value passes

    def fresh(self) -> tuple[str, str]:
        self.count += 1
        return f"v{self.count}_lo", f"v{self.count}_hi"

    def emit(self, call: str) -> tuple[str, str]:
        lo, hi = self.fresh()
        self.lines.append(f"{lo}, {hi} = {call}")
        return lo, hi

    def check(self, condition: str, kind: str, arg: Any, whole: Any) -> None:
        """Refuse the box where ``condition`` (on the argument's bounds) fails."""
        self.operations.append(Operation(kind, str(self.expand(arg)), str(self.expand(whole))))
        self.lines.append(f"if not ({condition}):")
        self.lines.append(f"    return {len(self.operations)}")

    def number(self, e: Any) -> tuple[str, str]:
        import sympy

        if e is sympy.pi:
            return "PI_LO", "PI_HI"
        if e.is_Rational:
            lo, hi = enclose_fraction(Fraction(int(e.p), int(e.q)))
        else:  # an irrational constant sympy made (sqrt(2), E): enclosed from 30 digits
            v = Fraction(str(sympy.N(e, 30)))
            lo, hi = enclose_fraction(v)
            lo, hi = math.nextafter(lo, -math.inf), math.nextafter(hi, math.inf)
        return _float(lo), _float(hi)

    def __call__(self, e: Any) -> tuple[str, str]:
        if e in self.done:
            return self.done[e]
        start = len(self.operations)
        got = self._enclose(e)
        deps = set(range(start + 1, len(self.operations) + 1))
        for a in getattr(e, "args", ()):
            deps |= self.deps.get(a, frozenset())
        self.deps[e] = frozenset(deps)
        self.done[e] = got
        return got

    def _enclose(self, e: Any) -> tuple[str, str]:
        import sympy

        if e in self.ys:
            i = self.ys[e]
            got = (f"lo[{i}]", f"hi[{i}]")
        elif e in self.cs:
            j = self.cs[e]
            got = (f"clo[{j}]", f"chi[{j}]")
        elif e.is_Number or e is sympy.pi or e.is_NumberSymbol:
            got = self.number(e)
        elif e.is_Add:
            got = self.sum(e)
        elif e.is_Mul:
            got = self.product(e)
        elif e.is_Pow:
            got = self.power(e)
        else:
            got = self.function(e)
        return got

    def sum(self, e: Any) -> tuple[str, str]:
        import sympy

        terms = list(e.args)
        acc = None
        for t in terms:
            negative = t.is_Mul and t.args[0] == -1
            part = self(sympy.Mul(*t.args[1:]) if negative else t)
            if acc is None:
                acc = part if not negative else self.emit(f"(-{part[1]}, -{part[0]})")
            else:
                acc = self.emit(f"_{'sub' if negative else 'add'}({acc[0]}, {acc[1]}, {part[0]}, {part[1]})")
        assert acc is not None
        return acc

    def product(self, e: Any) -> tuple[str, str]:
        import sympy

        args = list(e.args)
        negate = args[0] == -1
        if negate:
            args = args[1:]
        points = [a for a in args if a.is_Rational and Fraction(int(a.p), int(a.q)) == Fraction(float(a))]
        rest = [a for a in args if a not in points]
        acc = self(rest[0]) if rest else ("1.0", "1.0")
        for a in rest[1:]:
            b = self(a)
            acc = self.emit(f"_mul({acc[0]}, {acc[1]}, {b[0]}, {b[1]})")
        k = 1.0
        for a in points:
            k *= float(a)  # products of exactly representable factors may round: enclosed below
        if points:
            exact = Fraction(1)
            for a in points:
                exact *= Fraction(int(a.p), int(a.q))
            if Fraction(k) == exact:
                acc = self.emit(f"_pmul({_float(k)}, {acc[0]}, {acc[1]})")
            else:
                lo, hi = enclose_fraction(exact)
                acc = self.emit(f"_mul({_float(lo)}, {_float(hi)}, {acc[0]}, {acc[1]})")
        if negate:
            acc = self.emit(f"(-{acc[1]}, -{acc[0]})")
        return acc

    def power(self, e: Any) -> tuple[str, str]:
        import sympy

        b, p = e.args
        if p.is_Integer:
            k = int(p)
            base = self(b)
            if k >= 0:
                return self.emit(f"_ipow({base[0]}, {base[1]}, {k})")
            self.check(f"{base[0]} > 0.0 or {base[1]} < 0.0", "division", b, e)
            mag = self.emit(f"_ipow({base[0]}, {base[1]}, {-k})") if k != -1 else base
            return self.emit(f"_recip({mag[0]}, {mag[1]})")
        if p.is_Rational and int(p.q) == 2:
            base = self(b)
            k = int(p.p)
            self.check(f"{base[0]} {'>=' if k > 0 else '>'} 0.0", "sqrt", b, e)
            root = self.emit(f"_sqrt({base[0]}, {base[1]})")
            mag = self.emit(f"_ipow({root[0]}, {root[1]}, {abs(k)})") if abs(k) != 1 else root
            return mag if k > 0 else self.emit(f"_recip({mag[0]}, {mag[1]})")
        base, expo = self(b), self(p)
        self.check(f"{base[0]} > 0.0 or ({base[0]} >= 0.0 and {expo[0]} > 0.0)", "power", b, e)
        return self.emit(f"_rpow({base[0]}, {base[1]}, {expo[0]}, {expo[1]})")

    def function(self, e: Any) -> tuple[str, str]:
        fn = type(e).__name__
        arg = e.args[0]
        a = self(arg)
        if fn == "log":
            self.check(f"{a[0]} > 0.0", "log", arg, e)
        elif fn == "tan":
            self.check(f"not _tan_pole({a[0]}, {a[1]})", "tan", arg, e)
        prims = {"sin": "_sin", "cos": "_cos", "tan": "_tan", "exp": "_exp", "log": "_log", "tanh": "_tanh",
                 "atan": "_atan", "Abs": "_abs", "RealAbs": "_abs", "sign": "_sign", "RealSign": "_sign",
                 "DiracDelta": "_delta"}
        if fn not in prims or (fn == "DiracDelta" and len(e.args) != 1):
            raise TypeError(f"no interval code for the sympy node {fn} in {e}")
        return self.emit(f"{prims[fn]}({a[0]}, {a[1]})")


def _cse(outputs: list[Any]) -> tuple[list[tuple[Any, Any]], list[Any]]:
    import sympy

    return sympy.cse(outputs, symbols=sympy.numbered_symbols("t"), order="none")


def _point_function(name: str, outputs: list[Any], ys: list[Any], cs: list[Any]) -> list[str]:
    shared, reduced = _cse(outputs)
    pr = _PointPrinter(ys, cs)
    body = [f"def {name}(xp, cp, op):"]
    body.append(f"    x = carray(xp, ({max(len(ys), 1)},))")
    if cs:
        body.append(f"    c = carray(cp, ({len(cs)},))")
    body.append(f"    out = carray(op, ({len(outputs)},))")
    for sym, expr in shared:
        body.append(f"    {sym} = {pr(expr)}")
        pr.temps[sym] = str(sym)
    for k, expr in enumerate(reduced):
        body.append(f"    out[{k}] = {pr(expr)}")
    return body


def _interval_function(name: str, outputs: list[Any], ys: list[Any], cs: list[Any], guards: list[tuple[int, Any]],
                       tree_of: Any) -> tuple[list[str], list[Operation], tuple[tuple[int, ...], ...]]:
    """The interval function's source, its checked operations, and per output the numbers
    of the checks its value depends on (a guard's checks count for the outputs of its tree:
    ``tree_of(k)`` is output ``k``'s tree, or None)."""
    shared, reduced = _cse(outputs)
    subs = dict(shared)

    def expand(e: Any) -> Any:  # the shared subexpressions substituted back, innermost last
        for _ in range(len(shared) + 1):
            nxt = e.xreplace(subs)
            if nxt == e:
                return e
            e = nxt
        return e

    operations: list[Operation] = []
    pr = _IntervalPrinter(ys, cs, operations, expand)
    guarded: dict[int, set[int]] = {}
    for k, g in guards:  # the domain of the trees as written (:func:`_guards`); the values are not used
        start = len(operations)
        pr(g)
        guarded.setdefault(k, set()).update(pr.deps.get(g, frozenset()) | set(range(start + 1, len(operations) + 1)))
    for sym, expr in shared:
        pr.done[sym] = pr(expr)
        pr.deps[sym] = pr.deps[expr]
    results = [pr(expr) for expr in reduced]
    feeds = tuple(tuple(sorted(pr.deps.get(expr, frozenset()) | guarded.get(tree_of(k), set())))
                  for k, expr in enumerate(reduced))
    body = [f"def {name}(lop, hip, clop, chip, olop, ohip):"]
    body.append(f"    lo = carray(lop, ({max(len(ys), 1)},))")
    body.append(f"    hi = carray(hip, ({max(len(ys), 1)},))")
    if cs:
        body.append(f"    clo = carray(clop, ({len(cs)},))")
        body.append(f"    chi = carray(chip, ({len(cs)},))")
    body.append(f"    out_lo = carray(olop, ({len(outputs)},))")
    body.append(f"    out_hi = carray(ohip, ({len(outputs)},))")
    body += [f"    {line}" for line in pr.lines]
    nan = len(operations) + 1
    for k, (lo, hi) in enumerate(results):
        body.append(f"    out_lo[{k}], out_hi[{k}] = {lo}, {hi}")
        body.append(f"    if out_lo[{k}] != out_lo[{k}] or out_hi[{k}] != out_hi[{k}]:")
        body.append(f"        return {nan}")
    body.append("    return 0")
    return body, operations, feeds


_HEADER = '''"""Generated by stlverify (stlverify.symbolic.codegen, version {version}): do not edit.

Bundle: {kind}, {nb} coordinate(s), {mb} input(s), {slots} number slot(s).
Shape: {shape}
"""

import math

from numba import carray, njit

from stlverify.core._rounding import (PI_HI, PI_LO, _abs, _add, _atan, _cos, _delta, _exp, _ipow, _log, _mul,
                                      _pmul, _recip, _rpow, _sign, _sin, _sqrt, _sub, _tan, _tan_pole, _tanh)


@njit(cache=True, inline="always", error_model="numpy")
def _point_sign(v):
    return 1.0 if v > 0.0 else (-1.0 if v < 0.0 else (0.0 if v == 0.0 else v))

'''


def generate(bundle: Bundle, trees: tuple[Node, ...]) -> Generated:
    """The source of ``bundle``'s module from its trees (the ones its shape was taken of).

    Parameters
    ----------
    bundle : Bundle
        What to generate (:func:`predicate_bundle`, :func:`plant_bundle`).
    trees : tuple of Node
        The trees, in the bundle's order.
    """
    ys, cs, outputs = _sympy_outputs(bundle, trees)
    chunks = [_HEADER.format(version=CODEGEN_VERSION, kind=bundle.kind, nb=bundle.nb, mb=bundle.mb,
                             slots=len(bundle.shape.slots), shape=_wrap(bundle.shape.text))]
    operations: dict[str, tuple[Operation, ...]] = {}
    feeds: dict[str, tuple[tuple[int, ...], ...]] = {}
    for name in bundle.functions:
        args = ys[: bundle.arguments(name)]
        if name in INTERVAL_FUNCTIONS:
            lines, ops, feeds[name] = _interval_function(name, outputs[name], args, cs, outputs["guards"],
                                                         lambda k, name=name: bundle.output(name, k)[1])
            operations[name] = tuple(ops)
        else:
            lines = _point_function(name, outputs[name], args, cs)
        chunks.append("\n".join(lines) + "\n\n")
    raw = {name: tuple((o.kind, o.argument, o.expression) for o in ops) for name, ops in operations.items()}
    chunks.append(f"OPERATIONS = {raw!r}\n")
    chunks.append(f"FEEDS = {feeds!r}  # per output, the checked operations its value passes\n")
    reads = sorted({ys.index(y) for e in outputs["interval"] for y in e.free_symbols if y in ys})
    chunks.append(f"READS = {tuple(reads)!r}  # the coordinates the interval function's outputs depend on\n")
    return Generated("\n".join(chunks), operations.get("interval", ()))


def _wrap(text: str, width: int = 100) -> str:
    return "\n    ".join(text[i:i + width] for i in range(0, len(text), width)) if text else "(none)"


def operations_of(raw: dict[str, Iterable[tuple[str, str, str]]]) -> dict[str, tuple[Operation, ...]]:
    """The :class:`Operation` records of each interval function, from a generated module's
    ``OPERATIONS``.

    Parameters
    ----------
    raw : dict of str to tuples
        ``OPERATIONS``: per function, ``(kind, argument, expression)`` triples.
    """
    return {name: tuple(Operation(*r) for r in ops) for name, ops in raw.items()}
