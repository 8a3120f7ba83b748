"""Input-constrained optimal tracking by direct multiple shooting (CasADi + IPOPT).

The omniscient problem of issue 16: with the plant, its uncertainty ``dF`` and
disturbance ``d`` known exactly and the reference known in advance, find the
input ``u(t)`` inside the band ``lower <= u <= upper`` that minimises

- ``l2``: ``int_{T0}^{T} ||e||^2 dt``, or
- ``minimax``: ``max_{t >= T0} max_j |e_j(t)|`` (epigraph form: minimise ``s``
  subject to ``-s <= e_j(t_p) <= s`` at every grid point ``t_p >= T0``),

with ``e = y_d - y``. The input is piecewise constant over ``N`` intervals of
length ``h``; each interval is integrated with ``S`` classical RK4 substeps
(the formula of :func:`dobc_ros.core.integrate.rk4_step`), whose end states
are the grid points of the cost. Shooting nodes ``X_k`` are decision variables
tied by continuity constraints, so the unstable open-loop plant does not make
the problem ill-conditioned.

IPOPT is a local solver: an optimum is the best input *found*, an upper
estimate of the true infimum; several initial guesses and the verification in
:mod:`dobc_ros.analysis.verify` say how far it can be trusted.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..core.errors import ConfigError
from .symbolic import require_casadi

Array = NDArray[np.float64]

OBJECTIVES = ("l2", "minimax")
#: stand-in for an interval start at exactly t = 0 (:func:`_stage_times`)
T_ZERO = 1e-300


@dataclass
class Problem:
    """One optimal-tracking problem on ``[t_start, t_start + N h]``.

    Attributes
    ----------
    f : casadi.Function
        ``f(x, u, t) -> x'`` (:func:`dobc_ros.analysis.symbolic.checked_dynamics`).
    n, m : int
        Plant order and number of outputs (state size ``n*m``).
    reference : callable
        ``reference(t, order) -> ndarray (order + 1, m)`` (:mod:`dobc_ros.core.reference`).
    x_lower, x_upper : ndarray, shape (n*m,)
        Box of the initial state ``X_0`` (equal ends: ``x(t_start)`` fixed).
    lower, upper : ndarray, shape (m,)
        Input band.
    t_start : float
        Start time [s].
    intervals : int
        ``N``, number of piecewise-constant input intervals.
    interval : float
        ``h`` [s].
    substeps : int
        ``S``, RK4 substeps per interval.
    transient : float
        ``T0`` [s]: grid points with ``t >= T0`` enter the cost.
    objective : str
        ``"l2"`` or ``"minimax"``.
    state_bound : float
        ``|x_i| <= state_bound`` on every shooting node (the simulator's divergence bound).
    """

    f: Any
    n: int
    m: int
    reference: Any
    x_lower: Array
    x_upper: Array
    lower: Array
    upper: Array
    t_start: float
    intervals: int
    interval: float
    substeps: int
    transient: float
    objective: str
    state_bound: float = 1e3

    def grid_times(self) -> Array:
        """Times of the cost grid: the start and every substep end, shape (N*S + 1,)."""
        hh = self.interval / self.substeps
        return np.asarray(self.t_start + hh * np.arange(self.intervals * self.substeps + 1), dtype=np.float64)

    def node_times(self) -> Array:
        """Shooting-node times, shape (N + 1,)."""
        return np.asarray(self.t_start + self.interval * np.arange(self.intervals + 1), dtype=np.float64)


@dataclass
class Solution:
    """What one IPOPT run found.

    Attributes
    ----------
    status : str
        IPOPT's return status (``"Solve_Succeeded"``, ``"Solved_To_Acceptable_Level"``, ...).
    success : bool
        Whether IPOPT reports convergence.
    objective : float
        The NLP's objective: ``s`` (minimax) or ``int ||e||^2 dt`` over the grid (l2).
    X : ndarray, shape (N + 1, n*m)
        Shooting-node states.
    U : ndarray, shape (N, m)
        Input on each interval.
    grid_t : ndarray, shape (N*S + 1,)
        Cost-grid times.
    grid_e : ndarray, shape (N*S + 1, m)
        Error ``y_d - y`` on the cost grid, from the solver's own integration.
    iterations : int
    seconds : float
        Wall time of the solve.
    guess : str
        Name of the initial guess.
    """

    status: str
    success: bool
    objective: float
    X: Array
    U: Array
    grid_t: Array
    grid_e: Array
    iterations: int
    seconds: float
    guess: str = ""

    def max_abs_error(self, transient: float) -> Array:
        """The solver's max ``|e_j|`` over grid points ``t >= transient``, shape (m,)."""
        return np.max(np.abs(self.grid_e[self.grid_t >= transient - 1e-12]), axis=0)


def _trapezoid_weights(t: Array, transient: float) -> Array:
    """Trapezoid weights of ``int_{T0}^{T}`` on the grid ``t`` (points before ``T0`` get 0), shape (len(t),)."""
    w = np.zeros(t.size)
    inside = np.flatnonzero(t >= transient - 1e-12)
    if inside.size >= 2:
        dt = np.diff(t[inside])
        w[inside[:-1]] += 0.5 * dt
        w[inside[1:]] += 0.5 * dt
    return w


def _stage_times(t: Array) -> Array:
    """Interval start times with an exact ``t = 0`` replaced by ``T_ZERO``.

    A disturbance with ``sqrt(t)`` (eq. 52's ``d1``) has an infinite derivative at
    ``t = 0``; CasADi's forward mode multiplies it by the zero seed of the (constant)
    time input and gets ``nan``. Starting at ``T_ZERO = 1e-300`` s changes ``d`` by
    about ``1e-151``.
    """
    return np.where(t == 0.0, T_ZERO, t)


def _interval_function(p: Problem) -> Any:
    """``step(x, u, t0) -> [x after substep 1, ..., x after substep S]`` (n*m, S), RK4."""
    ca = require_casadi()
    nm = p.n * p.m
    x0, u, t0 = ca.SX.sym("x0", nm), ca.SX.sym("u", p.m), ca.SX.sym("t0")
    hh = p.interval / p.substeps
    half = 0.5 * hh
    x, outs = x0, []
    for s in range(p.substeps):
        t = t0 + s * hh
        k1 = p.f(x, u, t)
        k2 = p.f(x + half * k1, u, t + half)
        k3 = p.f(x + half * k2, u, t + half)
        k4 = p.f(x + hh * k3, u, t + hh)
        x = x + (hh / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        outs.append(x)
    return ca.Function("interval", [x0, u, t0], [ca.horzcat(*outs)])


def solve(p: Problem, X_guess: Array, U_guess: Array, guess: str = "", max_iter: int = 3000,
          tol: float = 1e-9, print_level: int = 0) -> Solution:
    """Solve ``p`` by IPOPT from ``(X_guess, U_guess)``.

    Parameters
    ----------
    p : Problem
    X_guess : ndarray, shape (N + 1, n*m)
    U_guess : ndarray, shape (N, m)
        Clipped into the band before use.
    guess : str
        Label stored in the solution.
    max_iter, tol, print_level : IPOPT options.

    Returns
    -------
    Solution

    Raises
    ------
    ConfigError
        Unknown objective, or guesses of the wrong shape.
    """
    if p.objective not in OBJECTIVES:
        raise ConfigError(f"objective must be one of {', '.join(OBJECTIVES)}, got {p.objective!r}")
    ca = require_casadi()
    N, S, m, nm = p.intervals, p.substeps, p.m, p.n * p.m
    if X_guess.shape != (N + 1, nm) or U_guess.shape != (N, m):
        raise ConfigError(f"initial guess shapes {X_guess.shape}, {U_guess.shape}; expected {(N + 1, nm)}, {(N, m)}")
    step = _interval_function(p).map(N)
    X = ca.MX.sym("X", nm, N + 1)
    U = ca.MX.sym("U", m, N)
    sub = step(X[:, :N], U, ca.DM(_stage_times(p.node_times()[:N])).T)  # (nm, N*S)
    continuity = X[:, 1:] - sub[:, S - 1::S]
    states = ca.horzcat(X[:, 0], sub)  # (nm, N*S + 1) on the cost grid
    tg = p.grid_times()
    yd = np.array([p.reference(t, 0)[0] for t in tg])  # (N*S + 1, m)
    err = ca.DM(yd).T - states[:m, :]
    cols = np.flatnonzero(tg >= p.transient - 1e-12)
    if cols.size == 0:
        raise ConfigError(f"no grid point at t >= transient = {p.transient:g} s (window ends at {tg[-1]:g} s)")
    w = [X.reshape((-1, 1)), U.reshape((-1, 1))]
    g = [continuity.reshape((-1, 1))]
    lbg, ubg = [np.zeros(nm * N)], [np.zeros(nm * N)]
    if p.objective == "minimax":
        s = ca.MX.sym("s")
        w.append(s)
        e_in = err[:, cols.tolist()]
        for sign in (1.0, -1.0):
            g.append((sign * e_in - s).reshape((-1, 1)))
            lbg.append(np.full(m * cols.size, -np.inf))
            ubg.append(np.zeros(m * cols.size))
        J = s
    else:
        weights = _trapezoid_weights(tg, p.transient)
        J = ca.sum2(ca.sum1(err**2) * ca.DM(weights).T)
    xl = np.tile(np.full(nm, -p.state_bound), (N + 1, 1))
    xu = -xl
    xl[0], xu[0] = p.x_lower, p.x_upper
    ul, uu = np.tile(p.lower, (N, 1)), np.tile(p.upper, (N, 1))
    lbx = [xl.ravel(), ul.ravel()]  # X is stored column-major: node by node, i.e. X_guess row by row
    ubx = [xu.ravel(), uu.ravel()]
    U0 = np.clip(U_guess, p.lower, p.upper)
    X0 = np.clip(X_guess, xl, xu)
    x0 = [X0.ravel(), U0.ravel()]
    if p.objective == "minimax":
        lbx.append(np.zeros(1))
        ubx.append(np.full(1, np.inf))
        x0.append(np.full(1, 1.0))
    nlp = {"x": ca.vertcat(*w), "f": J, "g": ca.vertcat(*g)}
    # MX with the mapped SX interval function, not expanded: building the NLP costs ~0 s instead of ~8 s
    # for N = 200, and the solve is as fast (the exact Hessian dominates either way)
    # bound_relax_factor 0: IPOPT otherwise relaxes the bounds by 1e-8 and returns inputs just outside the band
    opts = {"expand": False, "print_time": False,
            "ipopt": {"print_level": print_level, "max_iter": max_iter, "tol": tol, "sb": "yes", "bound_relax_factor": 0.0}}
    solver = ca.nlpsol("bound", "ipopt", nlp, opts)
    start = time.perf_counter()
    res = solver(x0=np.concatenate(x0), lbx=np.concatenate(lbx), ubx=np.concatenate(ubx),
                 lbg=np.concatenate(lbg), ubg=np.concatenate(ubg))
    seconds = time.perf_counter() - start
    stats = solver.stats()
    z = np.asarray(res["x"], dtype=float).ravel()
    Xs = z[:nm * (N + 1)].reshape(N + 1, nm)
    Us = z[nm * (N + 1):nm * (N + 1) + m * N].reshape(N, m)
    grid_states = np.asarray(ca.Function("grid", [X, U], [states])(Xs.T, Us.T), dtype=float).T
    return Solution(status=str(stats.get("return_status", "unknown")), success=bool(stats.get("success", False)),
                    objective=float(res["f"]), X=Xs, U=Us, grid_t=tg, grid_e=yd - grid_states[:, :m],
                    iterations=int(stats.get("iter_count", -1)), seconds=seconds, guess=guess)
