"""Deliberate faults in the bound must be caught by the soundness property.

Each test plants one fault, by monkeypatching one term of the numpy reference in
:mod:`stlverify.certificate.enclosure` or by swapping in a patched copy of the compiled
kernel (:mod:`properties.kernel_mutants`), and runs the same
property as ``properties/test_certifier_soundness.py`` under a fixed, derandomized budget;
the property must fail.  A mutant that survives means the property is too weak to guard
that term of the bound.
"""

import contextlib
from pathlib import Path

import pytest
from hypothesis import HealthCheck, Phase, given, settings

import stlverify.certificate.enclosure as cert_mod
from stlverify.core.intervals import Interval
from stlverify.testing.strategies import law_cases

from . import kernel_mutants
from .test_certifier_soundness import certificate_holds


def _zero_like(x: Interval) -> Interval:
    import numpy as np

    return Interval(np.zeros(x.shape), np.zeros(x.shape))


def _eps_for_deps(factors):
    """``_scalar_factors`` with eps handed on where eps' belongs."""
    def wrong(*args, **kwargs):
        got = factors(*args, **kwargs)
        if isinstance(got, cert_mod.NoBox):
            return got
        xi, gamma, eps, _deps, inv, dlog = got
        return xi, gamma, eps, eps, inv, dlog
    return wrong


# name -> (the numpy reference's function, its faulty replacement given the original); the
# compiled kernel gets the same fault from properties/kernel_mutants.py
MUTANTS = {
    "drop the time column": ("_time_column", lambda f: lambda dlog, v, inv: _zero_like(v)),
    "drop the dg/dx term": ("_dg_term", lambda f: lambda dg, grad: _zero_like(dg.sum(axis=0))),
    "drop the covariance term of the Hessian": (
        "_hessian_covariance", lambda f: lambda w, grads, grad, shared: _zero_like(grad[:, None] * grad[None, :])),
    "use eps where eps' belongs": ("_scalar_factors", _eps_for_deps),
}


def test_every_kernel_mutant_is_one_of_these_and_its_edit_applies():
    assert set(kernel_mutants.EDITS) == set(MUTANTS)
    for name in kernel_mutants.EDITS:
        source = kernel_mutants.patched_source(name)
        assert source != Path(kernel_mutants.kernel.__file__).read_text()
        # the copy compiles the edited stage only; the others are the package's
        assert sum(f"def {stage}(" in source for stage in kernel_mutants.STAGES) == 1
        # ... and every compiled function that reaches it, each swapped in by planted()
        assert {"_kernel", "_search"} <= kernel_mutants.compiled_in_copy(name)


def _soundness(engine: str, checked: list | None = None):
    """The soundness property under the mutation tests' fixed budget (no shrinking: a failure
    is all they need to show); it raises :class:`_Unsound` carrying the failed check.
    ``checked`` collects one entry per draw that was certified and rechecked (a refusal,
    sound by definition, adds none)."""

    @settings(max_examples=150, derandomize=True, database=None, deadline=None, phases=[Phase.generate],
              suppress_health_check=[HealthCheck.too_slow])
    @given(case=law_cases())
    def prop(case):
        r = certificate_holds(case, aniso=False, engine=engine)
        if r is not None and checked is not None:
            checked.append(r)
        if r is not None and not r.holds:
            raise _Unsound(r)

    return prop


class _Unsound(AssertionError):
    """A certified bound that the sampling contradicts (the failure a mutant must cause; any
    other exception from the run is not a kill)."""


@pytest.mark.parametrize("engine", ["numpy", "kernel"])
def test_without_a_mutant_the_same_budget_finds_nothing(engine):
    checked: list = []
    _soundness(engine, checked)()  # the control: a kill below is the mutant's doing, not the budget's
    # ... and the budget rechecks real certificates, not refusals (148 of the 150 draws, 2026-12-18)
    assert len(checked) >= 120, f"only {len(checked)} of 150 draws were certified: the property sees too little"


@pytest.mark.parametrize("engine", ["numpy", "kernel"])
@pytest.mark.parametrize("name", sorted(MUTANTS))
def test_soundness_property_kills_the_mutant(name, engine, monkeypatch):
    attr, fault = MUTANTS[name]
    if engine == "numpy":
        monkeypatch.setattr(cert_mod, attr, fault(getattr(cert_mod, attr)))
        planted = contextlib.nullcontext()
    else:
        planted = kernel_mutants.planted(name)
    with planted, pytest.raises(_Unsound) as killed:
        _soundness(engine)()
    assert not killed.value.args[0].holds
