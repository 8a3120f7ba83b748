"""Initial guesses for the optimal-tracking NLP and the re-simulation of its optimum.

The re-simulation uses the project's integrator (:func:`dobc_ros.core.integrate.rk4_step`)
and the plant's own ``dynamics`` (the path ``dobc-sim`` integrates), at a fine step,
with the optimal input held over each of the solver's intervals.

The open-loop plant of eq. (52) is unstable (``x11'' = (1 + x11^2) x21 + ...``):
integrated open loop over 25 s, any difference of order 1e-12 between two
integrators grows by ``e^{25}`` or more, so an open-loop replay of an optimal
input on a long horizon tells nothing about the optimum. :func:`resimulate`
therefore restarts every interval at the solver's shooting node (what the
multiple-shooting solution claims) and reports, next to the re-simulated
errors, the largest mismatch between the fine integration's end state and the
next node (the *defect*). It also replays the input fully open loop and
reports when that replay leaves the solver's trajectory.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..core.integrate import rk4_step
from ..core.metrics import compute_metrics
from ..core.plants import Plant
from .optimal import Problem, Solution

Array = NDArray[np.float64]


def reference_states(reference: Any, times: Array, n: int, m: int) -> Array:
    """``x_d(t) = [y_d, y_d', ..., y_d^(n-1)]`` at ``times``, shape (len(times), n*m)."""
    return np.array([np.asarray(reference(t, n - 1)).ravel() for t in times])


def exact_tracking_input(plant: Plant, reference: Any, times: Array, lower: Array, upper: Array) -> Array:
    """The input that would make ``x = x_d`` exactly, clipped to the band, shape (len(times), m).

    ``u* = G^+ (y_d^(n) - F - c_dF dF - c_d d)`` along ``x_d(t)`` (least squares where
    ``G`` is singular), then ``clip(u*, lower, upper)``; a starting guess, not a controller.
    """
    n, m = plant.n, plant.m
    out = np.empty((times.size, m))
    for i, t in enumerate(times):
        Y = np.asarray(reference(t, n))
        x = Y[:n].ravel()
        rhs = Y[n] - plant.F(x) - plant.true_lumped(x, float(t))
        out[i] = np.linalg.lstsq(plant.G(x), rhs, rcond=1e-10)[0]
    return np.clip(out, lower, upper)


def initial_guesses(plant: Plant, p: Problem, count: int, seed: int = 0) -> list[tuple[str, Array, Array]]:
    """Up to ``count`` labelled guesses ``(name, X, U)``.

    States on the reference in every guess; inputs: the clipped exact-tracking
    input, zero, then uniform random inside the band (seeded).
    """
    tn = p.node_times()
    X = reference_states(p.reference, tn, p.n, p.m)
    X[0] = np.clip(X[0], p.x_lower, p.x_upper)
    mid = 0.5 * (tn[:-1] + tn[1:])
    rng = np.random.default_rng(seed)
    out = [("exact-tracking, clipped", X, exact_tracking_input(plant, p.reference, mid, p.lower, p.upper)),
           ("zero input", X, np.zeros((p.intervals, p.m)))]
    k = 0
    while len(out) < count:
        k += 1
        out.append((f"random {k}", X, rng.uniform(p.lower, p.upper, (p.intervals, p.m))))
    return out[:count]


@dataclass
class Resimulation:
    """The optimal input replayed by RK4 at a fine step.

    Attributes
    ----------
    t : ndarray, shape (K,)
        Fine time grid [s].
    y, yd : ndarray, shape (K, m)
        Output (restarted at each shooting node) and reference.
    u : ndarray, shape (K, m)
        Input held on each interval (the value of the interval starting at ``t``).
    max_abs_error, rms_error : ndarray, shape (m,)
        Over ``t >= transient`` (:func:`dobc_ros.core.metrics.compute_metrics`).
    defect : float
        Largest ``|x_fine(t_{k+1}) - X_{k+1}|`` over intervals (state units).
    open_loop_departure : float
        First time [s] at which the pure open-loop replay differs from the
        shooting nodes by more than ``1e-3`` (``inf``: never).
    step : float
        Fine step [s].
    """

    t: Array
    y: Array
    yd: Array
    u: Array
    max_abs_error: Array
    rms_error: Array
    defect: float
    open_loop_departure: float
    step: float


def resimulate(plant: Plant, p: Problem, sol: Solution, step: float = 1e-3) -> Resimulation:
    """Replay ``sol.U`` on ``plant`` with :func:`rk4_step` at ``step`` (rounded to divide ``h``).

    Parameters
    ----------
    plant : Plant
        The true plant (``plant.dynamics``, as ``dobc-sim`` integrates it).
    p : Problem
    sol : Solution
    step : float
        Fine step [s].
    """
    sub = max(1, int(round(p.interval / step)))
    hf = p.interval / sub
    nm, m = p.n * p.m, p.m
    tn = p.node_times()
    ts, xs, us = [], [], []
    defect = 0.0
    x_ol = sol.X[0].copy()
    departure = np.inf
    for k in range(p.intervals):
        x = sol.X[k].copy()
        u = sol.U[k]
        for j in range(sub):
            t = tn[k] + j * hf
            ts.append(t)
            xs.append(x)
            us.append(u)
            x = rk4_step(plant.dynamics, t, x, hf, u)
            if np.isfinite(departure):
                continue
            x_ol = rk4_step(plant.dynamics, t, x_ol, hf, u)
        defect = max(defect, float(np.max(np.abs(x - sol.X[k + 1]))))
        if not np.isfinite(departure) and not (np.max(np.abs(x_ol - sol.X[k + 1])) <= 1e-3):
            departure = float(tn[k + 1])
    ts.append(tn[-1])
    xs.append(x)
    us.append(sol.U[-1])
    t_arr = np.array(ts)
    X = np.array(xs).reshape(-1, nm)
    U = np.array(us)
    yd = np.array([np.asarray(p.reference(t, 0))[0] for t in t_arr])
    y = X[:, :m]
    met = compute_metrics(t_arr, yd - y, U, U, p.lower, p.upper, p.transient)
    return Resimulation(t=t_arr, y=y, yd=yd, u=U, max_abs_error=met.max_after, rms_error=met.rms_after,
                        defect=defect, open_loop_departure=departure, step=hf)


def saturated_fraction(U: Array, lower: Array, upper: Array, rel_tol: float = 1e-4) -> Array:
    """Fraction of intervals with ``u_i`` within ``rel_tol (upper_i - lower_i)`` of a band end, shape (m,)."""
    tol = rel_tol * (upper - lower)
    at_edge = (U <= lower + tol) | (U >= upper - tol)
    return np.asarray(np.mean(at_edge, axis=0), dtype=float)
