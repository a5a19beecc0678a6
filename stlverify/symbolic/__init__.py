"""A user's own expressions: exact trees, their derivatives, and compiled point and interval
code generated from them.

:mod:`~stlverify.symbolic.tree` holds the trees the grammar builds (numbers exact, no text
ever evaluated as Python); :mod:`~stlverify.symbolic.codegen` differentiates them with sympy
and writes numba source for points and for outward-rounded boxes;
:mod:`~stlverify.symbolic.compiled` keeps that source on disk, named by what it computes, and
loads it once per process; :mod:`~stlverify.symbolic.model` pairs a bundle with its numbers
and names, which is what a predicate or a plant holds.
"""

from __future__ import annotations

from .codegen import (CODEGEN_VERSION, INTERVAL_FUNCTIONS, Bundle, Generated, Operation, generate, gram_bundle,
    operations_of, plant_bundle, predicate_bundle)
from .compiled import Functions, cache_dir, functions, loaded
from .model import OPERATION_FIXES, Model, box_text
from .tree import (FUNCTIONS, BinOp, Call, Neg, Node, Num, Pi, Pow, Shape, Var, add, call, decimal_text, div,
    enclose_fraction, evaluate, from_sympy, mpmath_backend, mul, neg, number, parameters, power, real_functions, shape,
    slot_key, sub, substitute)
from ..core.surface import check_exports

__all__ = [
    "BinOp", "Bundle", "CODEGEN_VERSION", "Call", "FUNCTIONS", "Functions", "Generated", "INTERVAL_FUNCTIONS", "Model",
    "Neg", "Node", "Num", "OPERATION_FIXES", "Operation", "Pi", "Pow", "Shape", "Var", "add", "box_text", "cache_dir",
    "call", "decimal_text", "div", "enclose_fraction", "evaluate", "from_sympy", "functions", "generate", "gram_bundle",
    "loaded",
    "mpmath_backend", "mul", "neg", "number", "operations_of", "parameters", "plant_bundle", "power",
    "predicate_bundle", "real_functions", "shape", "slot_key", "sub", "substitute",
]

check_exports(__name__, __all__, ("codegen", "compiled", "model", "tree"))
