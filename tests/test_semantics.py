import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from stlverify.core.errors import TraceError
from stlverify.logic.formula import AffineExpr, And, Bounds, StateSpace, Term
from stlverify.logic.predicates import Affine
from stlverify.logic.parser import parse
from stlverify.logic.semantics import Signal, SoftMin, _sliding, _sparse_reduce, _window_reduce, robustness, time_tolerance

from stlverify.testing.rtamt_bridge import rtamt_robustness, same_robustness

from .formula_strategies import SPACE, formulas, traces


@settings(max_examples=150)
@given(formulas(), traces(min_len=2))  # rtamt 0.4.10 crashes on a one-sample trace (UnboundLocalError)
def test_exact_robustness_equals_rtamt_offline_monitor(f, x):
    ours = robustness(f, Signal(np.arange(x.shape[0], dtype=float), x))
    theirs = rtamt_robustness(f, x, SPACE)
    assert same_robustness(ours, theirs) <= 1e-9, (str(f), ours, theirs)


def _naive(v, t, b, op, ident):
    tol = time_tolerance(t)  # the documented inclusion rule for window ends
    out = []
    for ti in t:
        sel = v[(t >= ti + b.a - tol) & (t <= ti + b.b + tol)]
        out.append(op.reduce(sel) if sel.size else ident)
    return np.array(out)


@given(st.lists(st.floats(-100, 100), min_size=1, max_size=60), st.integers(0, 70), st.integers(0, 70),
       st.sampled_from(["max", "min"]))
def test_sliding_window_matches_brute_force_on_uniform_grid(vals, a, b, which):
    v = np.array(vals)
    t = 0.25 * np.arange(v.size)
    bd = Bounds(0.25 * min(a, b), 0.25 * max(a, b))
    op, ident = (np.maximum, -np.inf) if which == "max" else (np.minimum, np.inf)
    np.testing.assert_array_equal(_window_reduce(v, t, bd, op, ident), _naive(v, t, bd, op, ident))


@given(st.lists(st.tuples(st.floats(-100, 100), st.floats(0.01, 3)), min_size=1, max_size=60),
       st.floats(0, 5), st.floats(0, 5))
def test_sparse_table_matches_brute_force_on_nonuniform_grid(rows, a, b):
    v = np.array([r[0] for r in rows])
    t = np.cumsum([r[1] for r in rows])
    bd = Bounds(min(a, b), max(a, b))
    np.testing.assert_array_equal(_window_reduce(v, t, bd, np.maximum, -np.inf), _naive(v, t, bd, np.maximum, -np.inf))


def test_sliding_window_edge_cases():
    v = np.array([3.0, 1.0, 4.0, 1.0, 5.0])
    np.testing.assert_array_equal(_sliding(v, 1, np.maximum, -np.inf), v)
    np.testing.assert_array_equal(_sliding(v, 5, np.maximum, -np.inf), [5, 5, 5, 5, 5])
    np.testing.assert_array_equal(_sliding(v, 9, np.minimum, np.inf), [1, 1, 1, 1, 5])
    lo, hi = np.array([0, 2, 4, 0, 1]), np.array([0, 4, 5, 5, 2])
    np.testing.assert_array_equal(_sparse_reduce(v, lo, hi, np.minimum, np.inf), [np.inf, 1.0, 5.0, 1.0, 1.0])


def test_window_past_the_end_is_cut_and_empty_windows_give_identities():
    sp = StateSpace.from_dims({"a": 1})
    sig = Signal(np.arange(5.0), np.array([0.0, 1, 2, 3, 4]))
    np.testing.assert_array_equal(robustness(parse("F[2,3] a >= 0", sp), sig), [3, 4, 4, -np.inf, -np.inf])
    np.testing.assert_array_equal(robustness(parse("G[2,3] a >= 0", sp), sig), [2, 3, 4, np.inf, np.inf])
    np.testing.assert_array_equal(robustness(parse("G[1,inf] a >= 0", sp), sig), [1, 2, 3, 4, np.inf])


@settings(max_examples=200)
@given(formulas(), traces(min_len=1), st.sampled_from([1.0, 0.1, 0.25]))
def test_sparse_table_path_agrees_with_sliding_window_path(f, x, dt):
    import stlverify.logic.semantics as sem

    sig = Signal(dt * np.arange(x.shape[0]), x)
    fast = robustness(f, sig)
    original = sem._uniform_step
    sem._uniform_step = lambda t: None  # force the non-uniform (sparse table) path
    try:
        slow = robustness(f, sig)
    finally:
        sem._uniform_step = original
    assert same_robustness(fast, slow) == 0.0


leaf_sets = st.lists(st.tuples(st.floats(-3, 3), st.floats(-3, 3), st.floats(-20, 20)), min_size=1, max_size=8)


@given(leaf_sets, st.floats(0.05, 50), st.tuples(st.floats(-10, 10), st.floats(-10, 10)))
def test_softmin_lies_between_min_minus_log_n_over_eta_and_min(rows, eta, x):
    sp = StateSpace.from_dims({"x": 1, "y": 1})
    cx, cy = sp["x"], sp["y"]
    preds = tuple(Affine(AffineExpr((Term(a, cx), Term(b, cy)), (c,), 2)) for a, b, c in rows)
    rho = SoftMin(And(preds), eta)
    xs = np.array(x)
    v = float(rho.value(xs))
    h = float(rho.exact(xs))
    n = len(rows)
    assert h - math.log(n) / eta - 1e-9 * (1 + abs(h)) <= v <= h + 1e-9 * (1 + abs(h))


def test_softmin_does_not_overflow_for_huge_robustness():
    sp = StateSpace.from_dims({"x": 1})
    rho = SoftMin(parse("x - 1e6 >= 0 & 2e6 - x >= 0", sp), 100.0)
    v = rho.value(np.array([1.5e6]))
    assert math.isfinite(float(v)) and abs(float(v) - (5e5 - math.log(2) / 100)) < 1e-9
    g = rho.gradient(np.array([1.0]))
    assert np.all(np.isfinite(g)) and abs(g[0] - 1.0) < 1e-12


def _fd_grad(fun, x, h=1e-6):
    g = np.zeros_like(x)
    for j in range(x.size):
        e = np.zeros_like(x)
        e[j] = h
        g[j] = (fun(x + e) - fun(x - e)) / (2 * h)
    return g


smooth_psi = st.lists(st.sampled_from([
    "p[0] - 2*a + 1 >= 0",
    "norm(p - [1, 2])^2 < 9",
    "norm(p - [0.5, -1]) < 4",
    "-a + 0.5*b + 3 >= 0",
    "norm(p - [a_dummy])^2 < 1",
]).filter(lambda s: "dummy" not in s), min_size=1, max_size=4, unique=True)


@given(smooth_psi, st.floats(0.2, 5), st.lists(st.floats(-3, 3), min_size=4, max_size=4))
def test_softmin_gradient_and_hessian_match_central_differences(texts, eta, x):
    rho = SoftMin(parse(" & ".join(texts), SPACE), eta)
    xs = np.array(x)
    if "norm(p - [0.5, -1]) < 4" in texts and np.linalg.norm(xs[2:] - [0.5, -1]) < 0.05:
        return  # the ball's kink at its centre: no derivative to compare with
    g = rho.gradient(xs)
    np.testing.assert_allclose(g, _fd_grad(lambda z: float(rho.value(z)), xs), rtol=1e-5, atol=1e-6)
    hess = rho.hessian(xs)
    fd = np.stack([_fd_grad(lambda z, j=j: float(rho.gradient(z)[j]), xs) for j in range(xs.size)])
    np.testing.assert_allclose(hess, fd, rtol=1e-4, atol=1e-5)
    np.testing.assert_allclose(hess, hess.T, atol=1e-12)


def test_softmin_hessian_pairwise_form_equals_covariance_form():
    rho = SoftMin(parse("norm(p - [1, 2])^2 < 9 & p[0] - 2*a + 1 >= 0 & norm(p - [0.5, -1]) < 4", SPACE), 1.7)
    x = np.array([0.3, -0.2, 1.1, 0.4])
    h = np.array([p.value(x) for p in rho.leaves])
    w = np.exp(-rho.eta * (h - h.min()))
    w /= w.sum()
    gs = np.array([p.gradient(x) for p in rho.leaves])
    hs = np.array([p.hessian(x) for p in rho.leaves])
    gbar = w @ gs
    cov = np.einsum("i,ij,ik->jk", w, gs, gs) - np.outer(gbar, gbar)
    np.testing.assert_allclose(rho.hessian(x), np.einsum("i,ijk->jk", w, hs) - rho.eta * cov, atol=1e-12)
    pairs = sum(w[i] * w[j] * np.outer(gs[i] - gs[j], gs[i] - gs[j])
                for i in range(len(w)) for j in range(i + 1, len(w)))
    np.testing.assert_allclose(rho.hessian(x), np.einsum("i,ijk->jk", w, hs) - rho.eta * pairs, atol=1e-12)
    # a batch of points gives each point's Hessian
    xs = np.stack([x, x[::-1], 2.0 * x])
    np.testing.assert_allclose(rho.hessian(xs), np.stack([rho.hessian(v) for v in xs]), atol=1e-12)


def test_smooth_robustness_on_a_trace_uses_softmin_only_for_non_temporal_conjunctions():
    sp = StateSpace.from_dims({"x": 1})
    f = parse("F[0,2](x >= 0 & 1 - x >= 0)", sp)
    sig = Signal(np.arange(4.0), np.array([0.5, 0.2, 0.9, 0.5]))
    exact = robustness(f, sig)
    smooth = robustness(f, sig, eta=2.0)
    assert exact[0] == pytest.approx(0.5)
    vals = -np.log(np.exp(-2 * sig.states[:, 0]) + np.exp(-2 * (1 - sig.states[:, 0]))) / 2
    assert smooth[0] == pytest.approx(vals[:3].max())


@pytest.mark.parametrize("times, states, message", [
    ([], [], "times must be a non-empty 1-d array, got shape (0,)"),
    ([0, 1, 1], [1, 2, 3], "times must be strictly increasing; sample 2 (t = 1.0) does not follow t = 1.0"),
    ([0, 1], [[1.0], [np.nan]], "the trace holds NaN or infinite values; every sample must be a finite number"),
    ([0, 1], [[1.0, 2.0]], "states must have shape (2, n) to match the 2 times, got (1, 2)"),
])
def test_signal_rejects_malformed_traces(times, states, message):
    with pytest.raises(TraceError) as e:
        Signal(times, states)
    assert str(e.value) == message


def test_robustness_rejects_trace_of_wrong_width():
    f = parse("a >= 0", SPACE)
    with pytest.raises(TraceError, match="the formula is over 4 state coordinates but the trace has 2"):
        robustness(f, Signal([0.0], [[1.0, 2.0]]))
