"""Seeded faults for the closed-loop suite (issue 5): each is a context manager that plants
one fault by monkeypatching, so tests and ``python -m properties.mutants`` share them.

* ``sign of u``: the law returns ``-u``;
* ``delta_i times 10``: every certified threshold is ten times what was certified;
* ``time term dropped from L_z``: the certifier ignores ``du/dt`` (numpy seam and kernel bit);
* ``gamma' with the wrong sign``: the funnel grows, ``gamma(t) = (g0 - ginf) e^{+l t} + ginf``;
* ``no re-certification after a trigger``: the first certificate of a phase is reused;
* ``W dropped from the first-order bound`` (``etc-path``): every piece claims
  ``|u - u_hat| <= |d + J (z - a)|``, the linearisation alone;
* ``J taken at the wrong point`` (``etc-path``): each piece's ``J`` is the Jacobian at its
  box's far corner, while ``W`` was measured from the anchor's.
"""

from __future__ import annotations

import contextlib
from unittest import mock
import dataclasses
import time
from typing import Iterator

import numpy as np

import stlverify.certificate.enclosure as cert_mod
import stlverify.sim.rules as rules_mod

from stlverify.control.law import PhaseLaw
from stlverify.control.funnel import Funnel
from stlverify.core.intervals import Interval

from . import kernel_mutants


_patch = mock.patch.object  # plants one fault for the length of a with block


@contextlib.contextmanager
def sign_of_u() -> Iterator[None]:
    # every place the law is evaluated: u (the rules' held input), u_many (the trace) and _u
    # (the continuous law's right-hand side).  Patching _u alone became a no-op for the
    # triggered rules once u stopped calling it, and this mutant survived the suite: the
    # suite's own mutation test caught that.
    u, u_many, u_xi = PhaseLaw.u, PhaseLaw.u_many, PhaseLaw._u
    with _patch(PhaseLaw, "u", lambda self, x, t: -u(self, x, t)), \
            _patch(PhaseLaw, "u_many", lambda self, xs, ts, grad=None: -u_many(self, xs, ts, grad)), \
            _patch(PhaseLaw, "_u", lambda self, x, xi: -u_xi(self, x, xi)):
        yield


@contextlib.contextmanager
def delta_times_10() -> Iterator[None]:
    original = rules_mod.certify

    def certify(*a, **kw):
        c = original(*a, **kw)
        return dataclasses.replace(c, delta=10 * c.delta, delta_x=10 * c.delta_x, delta_t=10 * c.delta_t)

    with _patch(rules_mod, "certify", certify):
        yield


@contextlib.contextmanager
def time_term_dropped() -> Iterator[None]:
    def zero(dlog, v, inv):
        return Interval(np.zeros(v.shape), np.zeros(v.shape))

    with _patch(cert_mod, "_time_column", zero), kernel_mutants.planted("drop the time column"):
        yield


@contextlib.contextmanager
def gamma_dot_wrong_sign() -> Iterator[None]:
    def gamma(self, t):
        return (self.gamma0 - self.gamma_inf) * np.exp(self.decay * np.asarray(t, dtype=float)) + self.gamma_inf

    def dgamma(self, t):
        return self.decay * (self.gamma0 - self.gamma_inf) * np.exp(self.decay * np.asarray(t, dtype=float))

    with _patch(Funnel, "gamma", gamma), _patch(Funnel, "dgamma", dgamma):
        yield


@contextlib.contextmanager
def no_recertification() -> Iterator[None]:
    original = rules_mod.certify
    first: dict[int, object] = {}

    def certify(law, x, t, **kw):
        if id(law) not in first:
            first[id(law)] = original(law, x, t, **kw)
        c = first[id(law)]
        return dataclasses.replace(c, x=np.asarray(x, dtype=float).copy(), t=float(t), u_hat=law.u(x, t))

    with _patch(rules_mod, "certify", certify):
        yield


def _pieces_edited(edit):
    original = rules_mod.certify_path

    def certify_path(law, *a, **kw):
        c = original(law, *a, **kw)
        return dataclasses.replace(c, pieces=tuple(edit(law, p) for p in c.pieces))

    return _patch(rules_mod, "certify_path", certify_path)


@contextlib.contextmanager
def remainder_dropped() -> Iterator[None]:
    with _pieces_edited(lambda law, p: dataclasses.replace(p, rem=np.zeros_like(p.rem))):
        yield


@contextlib.contextmanager
def jacobian_at_the_wrong_point() -> Iterator[None]:
    with _pieces_edited(lambda law, p: dataclasses.replace(p, jac=law.jacobian(p.hi[:-1], float(p.hi[-1])))):
        yield


#: each mutant and the rule whose suite must kill it
MUTANTS = {
    "sign of u": (sign_of_u, "etc"),
    "delta_i times 10": (delta_times_10, "etc"),
    "time term dropped from L_z": (time_term_dropped, "etc"),
    "gamma' with the wrong sign": (gamma_dot_wrong_sign, "etc"),
    "no re-certification after a trigger": (no_recertification, "etc"),
    "W dropped from the first-order bound": (remainder_dropped, "etc-path"),
    "J taken at the wrong point": (jacobian_at_the_wrong_point, "etc-path"),
}


def first_counterexample(mutant: str, *, max_examples: int = 60, controller: str | None = None):
    """Run the suite of the mutant's rule (the default suite, ``etc``, for the paper's rule)
    with ``mutant`` planted, derandomized, without shrinking; returns ``(killed, examples
    run, seconds, failure or None)``."""
    plant, rule = MUTANTS[mutant]
    controller = controller or rule
    from hypothesis import HealthCheck, Phase, given, settings

    from stlverify.testing.pytest_plugin import check_scenario
    from stlverify.core.errors import PropertyFailure
    from stlverify.testing.strategies import scenarios

    count = [0]

    @settings(max_examples=max_examples, derandomize=True, deadline=None, database=None, phases=[Phase.generate],
              suppress_health_check=[HealthCheck.too_slow], print_blob=False)
    @given(scenarios(controller=controller))
    def suite(scenario):
        count[0] += 1
        check_scenario("mutant", scenario)

    started = time.perf_counter()
    with plant():
        try:
            suite()
        except PropertyFailure as e:
            return True, count[0], time.perf_counter() - started, e
    return False, count[0], time.perf_counter() - started, None


if __name__ == "__main__":  # the table in docs/development.md
    print("| mutant | suite | killed | examples to the first counterexample | seconds | failed check |")
    print("|---|---|---|---|---|---|")
    for name, (_, rule) in MUTANTS.items():
        killed, n, secs, e = first_counterexample(name)
        print(f"| {name} | `{rule}` | {'yes' if killed else 'NO'} | {n} | {secs:.1f} | {e.verdict.check if e else '-'} |")
