"""The sampled loop compiled with numba (optional): ``dobc-sim --engine numba``.

The sample of :class:`dobc_ros.core.sampled.SampledLoop` (the module docstring
of :mod:`dobc_ros.core.step` lists it), for the configurations it covers, as one
compiled function over the whole run:

* the built-in eq. (52) plant (:class:`~dobc_ros.core.plants.Chen2014Plant`, any
  uncertainty / disturbance gains and frequency scale);
* the Section 5 controller and the computed-torque baseline (eq. 41, 48), with
  or without observer and fuzzy terms; the fuzzy system's diagonal rule layout;
  a diagonal adaptation gain ``Lambda`` (eq. 51 by its exact ZOH, element-wise);
* a diagonal observer gain ``K`` (eqs. 46-47 by the exact ZOH of
  :meth:`~dobc_ros.core.observer.DisturbanceObserver.update`), either drive;
* a reference with a ``table`` (evaluated on the time grid with numpy first).

One fast path, not two: the kernel is built from the scalar functions that the
Python objects run on their float paths, compiled unchanged (not copies):

=====================================  =====================================================
eq. (52) ``F``, ``G``, ``x'``          :func:`~dobc_ros.core.plants.eq52_F`, :func:`~dobc_ros.core.plants.eq52_G`,
                                       :func:`~dobc_ros.core.plants.eq52_dynamics`
RK4 over one period                    :func:`~dobc_ros.core.integrate.rk4_floats`
eqs. (28), (29), (31)                  :func:`~dobc_ros.core.controller.second_order_errors`
eq. (41), 2 x 2 closed form            :func:`~dobc_ros.core.controller.closed_form_solve`
eq. (51), exact ZOH, diagonal          :func:`~dobc_ros.core.controller.diagonal_weight_update`
eqs. (46)-(47), exact ZOH, diagonal    :func:`~dobc_ros.core.observer.diagonal_update`
=====================================  =====================================================

Written here are only the loops that numpy vectorises on the Python side (the
diagonal fuzzy basis, ``W^T phi``, ``|W|_F``), saturation (``min``/``max``)
and the row. Those reduce in another order than numpy's (and ``math.exp`` may
differ from numpy's SIMD ``exp`` by an ulp), so ``test/test_core_compiled.py``
holds the kernel to the Python loop (every covered shipped configuration and
option: 1e-9 absolute or 1e-12 relative; measured 4.5e-11 on 5 s and 1.4e-10 on
25 s of the default scenario, where rounding-level differences grow along the
closed loop). Whatever the kernel cannot do exactly as the Python loop does, it
hands back: a sample where eq. (41)'s 2 x 2 closed form is not used (an
ill-conditioned ``G G^T + delta I``), a non-finite value, or a state whose
``sum |x_i|`` passes ``divergence_bound`` ends the kernel before that sample,
and the Python loop runs the rest of the run from the kernel's state (so
divergence is reported by the same code, with the same message). A
configuration it does not cover runs in Python entirely (:func:`unsupported`
says why).

numba is not a dependency of dobc_ros: ``pip install numba`` (the ``fast``
extra); without it this module imports and :func:`available` says no. The first
run compiles the kernel (a few seconds) and caches it next to this file (or in
``NUMBA_CACHE_DIR``); later runs load it.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .controller import CLOSED_FORM_CONDITION, closed_form_solve, diagonal_weight_update, second_order_errors
from .integrate import rk4_floats
from .observer import diagonal_update
from .plants import Chen2014Plant, eq52_dynamics, eq52_F, eq52_G

Array = NDArray[np.float64]


def available() -> bool:
    """Whether numba is installed (the kernel is compiled)."""
    return numba is not None


def unsupported(stepper: Any, obs: Any, ctrl: Any, ref: Any) -> str | None:
    """Why this loop cannot run compiled, or ``None`` if it can."""
    plant = stepper.plant
    if type(plant) is not Chen2014Plant or plant.dynamics_floats is None:
        return f"plant {getattr(plant, 'name', type(plant).__name__)!r} (the kernel has the built-in eq. (52) plant only)"
    if ctrl.scheme not in ("section5", "computed_torque"):
        return f"controller scheme {ctrl.scheme!r} (the kernel has section5 and computed_torque)"
    if ctrl.fuzzy.layout != "diagonal":
        return f"fuzzy rule layout {ctrl.fuzzy.layout!r} (the kernel has diagonal)"
    if ctrl.fuzzy_active and ctrl._w_factors is None:
        return "a non-diagonal adaptation gain Lambda"
    if obs._K_diag is None:
        return "a non-diagonal observer gain K"
    if obs.drive == "applied_input" or obs.fuzzy_drive or ctrl.weight_bound > 0.0:
        return "the beyond-the-paper options (observer_drive applied_input, observer_fuzzy_drive, weight_bound)"
    if getattr(ref, "table", None) is None:
        return "a reference without a table method"
    return None


# The shared functions, by the global names the kernel calls; replaced by their compiled versions below when numba
# is there (numba compiles the calls and can cache the kernel).
_dyn: Any = eq52_dynamics
_f52: Any = eq52_F
_g52: Any = eq52_G
_errors: Any = second_order_errors
_solve: Any = closed_form_solve
_weight: Any = diagonal_weight_update
_observe: Any = diagonal_update
_rk4: Any = rk4_floats(eq52_dynamics)



def _sampled_kernel(steps: int, T: float, H: float, substeps: int, x: Array, zhat: Array, W: Array, Yd: Array,
                    k0gain: float, gamma: float, delta: float, cond_limit: float, centres: Array, a_set: Array,
                    w_neg_lambda: Array, w_decay: Array, w_gain: Array, K: Array, o_decay: Array, o_gain: Array,
                    drive_virtual: bool, use_fuzzy: bool, use_observer: bool, lower: Array, upper: Array, bound: float,
                    p: tuple[float, float, float], rows: Array) -> int:
    """Samples ``0..steps`` into ``rows``, updating ``x``, ``zhat`` and ``W`` in place; returns the first sample
    not computed: ``steps + 1`` when the run is complete, else the sample the Python loop must run next."""
    r = centres.size
    logact = np.empty(r)
    phi = np.empty(r)
    for k in range(steps + 1):
        t = k * T
        x11, x12, x21, x22 = x[0], x[1], x[2], x[3]
        # observer estimate, eq. (47): Dhat = zhat + K x_n
        dh1 = zhat[0] + K[0] * x21
        dh2 = zhat[1] + K[1] * x22
        # error signals, eqs. (27)-(29), (31) (n = 2)
        e1 = Yd[k, 0, 0] - x11
        e2 = Yd[k, 0, 1] - x12
        ed1 = Yd[k, 1, 0] - x21
        ed2 = Yd[k, 1, 1] - x22
        es1, tau1 = _errors(ed1, k0gain * e1, k0gain * ed1, Yd[k, 2, 0], gamma)
        es2, tau2 = _errors(ed2, k0gain * e2, k0gain * ed2, Yd[k, 2, 1], gamma)
        # fuzzy basis, eq. (5), diagonal rules in the log domain (numpy's FuzzySystem.basis: vectorised)
        lo = math.inf
        for j in range(r):
            c, a = centres[j], a_set[j]
            d0, d1, d2, d3 = x11 - c, x12 - c, x21 - c, x22 - c
            la = a * (d0 * d0) + a * (d1 * d1) + a * (d2 * d2) + a * (d3 * d3)
            logact[j] = la
            if la < lo:
                lo = la
        tot = 0.0
        for j in range(r):
            phi[j] = math.exp(lo - logact[j])
            tot += phi[j]
        for j in range(r):
            phi[j] = phi[j] / tot
        # u_r, eq. (48)
        F1, F2 = _f52(x11, x12, x21, x22)
        ur1 = tau1 - F1
        ur2 = tau2 - F2
        if use_fuzzy:
            y1 = 0.0
            y2 = 0.0
            for j in range(r):
                y1 += W[j, 0] * phi[j]
                y2 += W[j, 1] * phi[j]
            ur1 -= y1
            ur2 -= y2
        if use_observer:
            ur1 -= dh1
            ur2 -= dh2
        # v, eq. (41): the 2 x 2 closed form of regularised_solve, or hand the sample over
        g11, g12, g21, g22 = _g52(x11, x12, x21, x22)
        ok, v1, v2 = _solve(g11, g12, g21, g22, delta, ur1, ur2, cond_limit)
        if not ok:
            return k
        # saturation, eq. (40)
        u1 = min(max(v1, lower[0]), upper[0])
        u2 = min(max(v2, lower[1]), upper[1])
        wsum = 0.0
        for j in range(r):
            wsum += W[j, 0] * W[j, 0] + W[j, 1] * W[j, 1]
        row = rows[k]
        row[0] = t
        row[1], row[2], row[3], row[4] = x11, x12, x21, x22
        row[5], row[6] = Yd[k, 0, 0], Yd[k, 0, 1]
        row[7], row[8] = e1, e2
        row[9], row[10] = v1, v2
        row[11], row[12] = u1, u2
        row[13], row[14] = ur1, ur2
        row[15], row[16] = dh1, dh2
        row[17] = math.sqrt(wsum)
        s = 0.0
        for i in range(18):
            s += row[i]
        if not math.isfinite(s):
            return k
        if k == steps:
            return k + 1
        # the plant over one period, RK4 substeps with u held (PlantStepper.advance's float path)
        y = (x11, x12, x21, x22)
        u = (u1, u2)
        for i in range(substeps):
            y = _rk4(t + i * H, y, u, p, H)
        y0, y1_, y2_, y3 = y
        if not abs(y0) + abs(y1_) + abs(y2_) + abs(y3) <= bound:
            return k  # non-finite or near the bound: the Python loop checks and reports
        # commit the sample: weights (eq. 51, exact ZOH), observer (eqs. 46-47, exact ZOH), state
        if use_fuzzy:
            for j in range(r):
                W[j, 0] = _weight(w_decay[j], W[j, 0], phi[j] * es1, w_neg_lambda[j], w_gain[j])
                W[j, 1] = _weight(w_decay[j], W[j, 1], phi[j] * es2, w_neg_lambda[j], w_gain[j])
        if drive_virtual:
            b1, b2 = ur1, ur2
        else:
            b1 = g11 * v1 + g12 * v2
            b2 = g21 * v1 + g22 * v2
        zhat[0] = _observe(o_decay[0], o_gain[0], K[0], zhat[0], x21, y2_, F1, b1, T)
        zhat[1] = _observe(o_decay[1], o_gain[1], K[1], zhat[1], x22, y3, F2, b2, T)
        x[0], x[1], x[2], x[3] = y0, y1_, y2_, y3
    return steps + 1


numba: Any
try:
    import numba
except ImportError:  # the kernel stays a (slow) Python function; simulate() refuses engine numba
    numba = None
if numba is not None:
    _dyn, _f52, _g52, _errors, _solve, _weight, _observe = (
        numba.njit(cache=True)(f) for f in (_dyn, _f52, _g52, _errors, _solve, _weight, _observe))
    # the RK4 of PlantStepper's float path around the compiled eq. (52): the same closure, compiled
    _rk4 = numba.njit(cache=True)(rk4_floats(_dyn))
    _kernel: Any = numba.njit(cache=True)(_sampled_kernel)
else:
    _kernel = _sampled_kernel


def run(steps: int, T: float, x: Array, stepper: Any, obs: Any, ctrl: Any, ref: Any) -> tuple[Array, int, Array]:
    """Run samples ``0..steps`` compiled until done or handed over.

    Updates ``obs.zhat`` and ``ctrl.W`` in place of the Python loop. Returns the
    rows computed (shape (k, 18)), the first sample ``k`` not computed
    (``steps + 1`` when done) and the state ``x_k``.
    """
    plant, fz = stepper.plant, ctrl.fuzzy
    g = ctrl.gains
    Yd = np.ascontiguousarray(ref.table(np.arange(steps + 1) * T, 2), dtype=float)
    r = fz.n_rules
    if ctrl.fuzzy_active:
        neg_lambda, decay, gain = (np.ascontiguousarray(f[:, 0]) for f in ctrl._w_factors)
    else:
        neg_lambda = decay = gain = np.zeros(r)
    zoh = obs._zoh
    xs = np.array(x, dtype=float)
    zhat = np.array(obs.zhat, dtype=float)
    W = np.ascontiguousarray(ctrl.W, dtype=float).copy()
    rows = np.empty((steps + 1, 18))
    k = _kernel(steps, float(T), float(stepper.step), int(stepper.substeps), xs, zhat, W, Yd,
                   float(np.asarray(g.k, dtype=float)[0]), float(g.gamma), float(g.delta), float(CLOSED_FORM_CONDITION),
                   np.ascontiguousarray(fz.centres, dtype=float), np.ascontiguousarray(fz._a_set, dtype=float),
                   neg_lambda, decay, gain, np.asarray(obs._K_diag, dtype=float), np.asarray(zoh.decay_list),
                   np.asarray(zoh.gain_list), obs.drive == "virtual_control", bool(ctrl.fuzzy_active),
                   bool(ctrl.observer_active), np.asarray(stepper.lower, dtype=float), np.asarray(stepper.upper, dtype=float),
                   float(stepper.bound), tuple(float(v) for v in plant.dynamics_params), rows)
    obs.zhat = zhat
    ctrl.W = W
    return rows[:k], k, xs
