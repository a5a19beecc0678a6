"""Deliberate faults in the bound must be caught by the soundness property.

Each test plants one fault at a seam of :mod:`stlverify.certificate.threshold` and runs the same
property as ``properties/test_certifier_soundness.py`` under a fixed, derandomized budget;
the property must fail.  A mutant that survives means the property is too weak to guard
that term of the bound.
"""

import pytest
from hypothesis import HealthCheck, Phase, given, settings

import stlverify.certificate.threshold as cert_mod
from stlverify.core.intervals import Interval
from stlverify.testing.strategies import law_cases

from .test_certifier_soundness import certificate_holds


def _zero_like(x: Interval) -> Interval:
    import numpy as np

    return Interval(np.zeros(x.shape), np.zeros(x.shape))


# (numpy seam, replacement, bit of the compiled kernel's fault mask)
MUTANTS = {
    "drop the time column": ("_time_column", lambda dlog, v, inv: _zero_like(v), 1),
    "drop the dg/dx term": ("_dg_term", lambda dg, grad: _zero_like(dg.sum(axis=0)), 2),
    "drop the covariance term of the Hessian": ("_hessian_covariance",
                                                lambda w, grads: _zero_like((grads[0][:, None] * grads[0][None, :])), 4),
    "use eps where eps' belongs": ("_xi_gain", lambda eps, deps: eps, 8),
}


@pytest.mark.parametrize("engine", ["numpy", "kernel"])
@pytest.mark.parametrize("name", sorted(MUTANTS))
def test_soundness_property_kills_the_mutant(name, engine, monkeypatch):
    attr, fault, bit = MUTANTS[name]
    if engine == "numpy":
        monkeypatch.setattr(cert_mod, attr, fault)
    else:
        monkeypatch.setattr(cert_mod, "_KERNEL_FAULTS", bit)

    # no shrinking: a failure is all this needs to show
    @settings(max_examples=150, derandomize=True, database=None, deadline=None, phases=[Phase.generate],
              suppress_health_check=[HealthCheck.too_slow])
    @given(case=law_cases())
    def prop(case):
        r = certificate_holds(case, aniso=False, engine=engine)
        if r is not None:
            assert r.holds, r

    with pytest.raises(AssertionError):
        prop()
