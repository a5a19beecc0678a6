"""The threshold rule's whole update in one compiled (numba) call.

An update of the certified threshold rule is three compiled steps with Python between them:
the certificate (:func:`stlverify.certificate._kernel._certify`), the hold's closed-form
flow (:mod:`stlverify.control._flows`) and the scan for the hold's end
(:func:`stlverify.sim._scankernel.locate_held`).  The Python around them (the hold, its
flow, the scan's arguments, three calls' argument checks and results) cost about as much
as the compiled work.  :func:`threshold_update` makes the same three steps, with the same
float operations in the same order, in one call; the closed loop
(:func:`stlverify.sim.loop._fused_update`) builds the certificate, the hold and the
segment from what it returns, so they are the general path's to the bit
(``tests/test_updatekernel.py`` runs both).

It covers the holds the loop scans compiled anyway: a certified threshold rule without
bisections, a law with a compiled rho and kernel, no noise, and a plant whose held flow is
the single integrator's or the omnidirectional robots' (the linear plant's flow needs its
modal coordinates from numpy, so it keeps the general path).  It returns a status other
than 0 wherever the general path must speak (no certificate, or one that fails): the loop
then takes the general path, which says why.

It stands for the general path's functions (the rule's ``certify``, the kernel's
``_certify`` and ``certify_point``, the loop's segment, locate and scan functions, the
scan kernel's ``locate_held``), so the loop uses it only while each is the package's own:
a fault planted in one (``properties/mutants.py``, ``properties/kernel_mutants.py``) or a
test's spy runs the general path, which calls it
(:func:`stlverify.sim.loop._general_path_intact`).  It is compiled from the kernels'
``CERTIFY`` and ``LOCATE_HELD``, names nothing replaces.

It calls compiled functions of four other files (``certificate/_kernel.py``,
``sim/_scankernel.py``, ``control/_flows.py``, ``logic/_softmin.py``), which numba compiles
into this file's cache entries: :func:`stlverify.core._numba_cache.depend_on` keys them by
those files' sources too, so an edit of one of them recompiles them.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..certificate import _kernel as _kernel_module
from ..certificate._kernel import CERTIFY as _certify
from ..control import _flows as _flows_module
from ..control._flows import TEAM, body_velocities
from ..core._numba_cache import depend_on
from ..logic import _softmin as _softmin_module
from . import _scankernel as _scankernel_module
from ._scankernel import LOCATE_HELD as locate_held
from ._scankernel import _tolerance

__all__ = ["threshold_update"]

@njit(cache=True)
def threshold_update(x, t, t_end, delta_u, noise_bound, aniso, hint, max_evals, rel_tol, margin, gamma, tiny, leaves,
                     funnel, blocks, velocity, point_map, kind, bases, w, previous_length, steps, shrink, locate_ulps,
                     refine_rel, scan_funnel, kinds, dims, mats, shifts, params, ex, eta, band, lam, vec, state_ulps):
    """One update at ``(x, t)`` of a phase ending at ``t_end``: the certificate
    (``_certify``'s arguments ``x .. point_map``), the flow of the held input (``kind``:
    ``TEAM`` with the robots' ``bases``, else the single integrator; ``w`` the noise, all
    zeros), the scan's first step (:func:`stlverify.sim.loop._first_step`, ``previous_length``
    negative for the first hold) and the scan (``locate_held``'s arguments ``steps .. band``;
    ``lam``, ``vec``: empty complex arrays, the flow's unused modal data) and the hold's
    resolution (:func:`_resolution`, with ``state_ulps``).

    Returns ``(certificate, v, stop, scan, resolution)``: ``_certify``'s tuple; the flow's
    velocity data ``v`` (``M u_hat`` for the robots, ``u_hat + w`` for the integrator); the
    hold's end ``min(t + delta_t, t_end)``; ``locate_held``'s tuple; the hold's resolution.
    When the certificate's status is not 0 or it found no box, ``v`` is empty and the
    scan's status is -1."""
    cert = _certify(x, t, delta_u, noise_bound, aniso, hint, max_evals, rel_tol, margin, gamma, tiny, leaves, funnel,
                    blocks, velocity, point_map)
    n = x.size
    none = np.empty(0)
    if cert[0] != 0 or not cert[1]:
        return cert, none, math.nan, (-1, math.nan, math.nan, math.nan, math.nan, none), 0.0
    thresholds, speed, tau, u_hat = cert[6], cert[8], cert[12], cert[13]
    horizon = t + thresholds[n]
    stop = horizon if horizon <= t_end else t_end  # min(hold.horizon, t_end) for the finite delta_t of a box found
    if kind == TEAM:
        v = body_velocities(bases, u_hat)
    else:
        v = u_hat + w
    # _first_step: the hold's expected firing is NaN for this rule, its tau finite or not
    span = stop - t
    h = span * 2.0 ** -12 if previous_length < 0.0 else previous_length / (2 * steps)
    if math.isfinite(tau):
        q = tau / steps
        h = h if h >= q else q
    q = span / steps
    h = h if h <= q else q
    q = _tolerance(t, t, locate_ulps, refine_rel)
    h0 = h if h >= q else q
    scan = locate_held(t, stop, h0, steps, shrink, locate_ulps, refine_rel, t, kind, x, v, w, lam, vec, lam, lam, x,
                       thresholds[:n].copy(), speed, scan_funnel, kinds, dims, mats, shifts, params, ex, eta, band)
    return cert, v, stop, scan, _resolution(thresholds, speed, x, tau, state_ulps)


@njit(cache=True)
def _resolution(thresholds, speed, x, tau, state_ulps):
    """:func:`stlverify.sim.rules._resolution` with its Python floats' operations: ``math.ulp``
    of a positive finite float is its distance to the next one up (and infinite for an
    infinity), and ``min`` and ``max`` keep their first argument unless the other is
    strictly smaller or larger."""
    n = x.size
    earliest = math.inf
    for j in range(n):
        d, v = thresholds[j], speed[j]
        if v > 0:
            a = abs(x[j]) + d
            ulp = np.nextafter(a, math.inf) - a if math.isfinite(a) else math.inf
            r = (d - state_ulps * ulp) / v
            if r < earliest:
                earliest = r
    delta_t = thresholds[n]
    low = delta_t if delta_t < earliest else earliest
    y = tau - low
    return y if y > 0.0 else 0.0


# numba's cache of this module's compiled functions also depends on the files they call into
depend_on(globals(), _kernel_module, _scankernel_module, _flows_module, _softmin_module)
