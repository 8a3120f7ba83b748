"""Real-time iteration (RTI) of the receding-horizon tracking problem: one Gauss-Newton QP per plan.

:mod:`dobc_ros.analysis.receding` solves each plan to convergence with IPOPT
(0.3-1.5 s per plan against a 0.05 s replanning period: not real time). This
module solves the same problem -- the transcription of
:mod:`dobc_ros.analysis.optimal` (multiple shooting, input held on ``N``
intervals of ``h``, ``S`` RK4 substeps each, the l2 cost on the substep grid
with trapezoid weights, the band as box constraints) -- by the real-time
iteration scheme of Diehl, Bock & Schloeder (2005): at every replanning
instant, *one* (or a few) Gauss-Newton step(s) from the previous plan shifted
by ``r`` intervals, with the measured state entering as the linearised
initial-value constraint ``X_0 = x(t_k)``.

One step, at the current nodes ``(X, U)``:

    X_{k+1} + dX_{k+1} ~ Phi_k(X_k, U_k) + A_k dX_k + B_k dU_k         (continuity, linearised)
    y_{k,s} + dy_{k,s} ~ y_{k,s}(X_k, U_k) + C_{k,s} dX_k + D_{k,s} dU_k (grid outputs, linearised)
    dX_0 = x(t_k) - X_0

``dX`` is eliminated (condensing), leaving the box-constrained least squares

    min_dU  sum_p w_p ||y_d(t_p) - y_p - J_p dU||^2   s.t.  lower - U <= dU <= upper - U

(``N m`` unknowns), solved exactly by :func:`box_qp`. The Jacobians come from
CasADi's algorithmic differentiation of the plant's own functions
(:func:`dobc_ros.analysis.symbolic.checked_dynamics`), built once per run; the
model's disturbance terms are parameters, so nothing is rebuilt per plan.

The step is a full Gauss-Newton step (no line search), as in the real-time iteration: warm started from the
previous plan it tracks the optimum from one replanning to the next, but iterated from a far guess near the
singular set of ``G`` it can cycle between two points (``regularisation`` below; the closed loop's first plan
is IPOPT's for that reason, :mod:`dobc_ros.analysis.receding`).

Beyond the paper, like all of the receding controller (the band is known to
it, the reference previewed). State bounds of :class:`~dobc_ros.analysis.optimal.Problem`
(``|x| <= state_bound``) are not imposed: a plan that leaves them is reported
by the closed-loop run's divergence check instead.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..core.errors import ConfigError
from .optimal import _stage_times, _trapezoid_weights
from .symbolic import require_casadi

Array = NDArray[np.float64]


@dataclass
class BoxQPResult:
    """What :func:`box_qp` found: ``x``, the iterations, and whether the KKT conditions hold to ``tol``."""

    x: Array
    iterations: int
    converged: bool


def box_qp(H: Array, g: Array, lower: Array, upper: Array, x0: Array | None = None, tol: float = 1e-10,
           max_iter: int | None = None) -> BoxQPResult:
    """``min 0.5 x^T H x + g^T x`` subject to ``lower <= x <= upper``, ``H`` symmetric positive definite.

    The primal active-set method for bounds (Nocedal & Wright, *Numerical Optimization*, 2nd ed., Algorithm
    16.3): the working set holds variables fixed at a bound; each iteration minimises over the others, moves
    towards that minimiser up to the first bound in the way (which joins the set), or, at the minimiser,
    releases the fixed variable whose multiplier has the wrong sign. For a strictly convex QP it ends at the
    unique minimiser in finitely many iterations.

    Parameters
    ----------
    H : ndarray, shape (q, q)
    g : ndarray, shape (q,)
    lower, upper : ndarray, shape (q,)
        ``lower <= upper`` (``-inf`` / ``inf`` allowed).
    x0 : ndarray, shape (q,), optional
        Start (clipped into the box); default the origin clipped into the box.
    tol : float
        KKT tolerance: on the step, and on the multipliers relative to ``1 + |g|_inf``.
    max_iter : int, optional
        Default ``10 q + 50``.

    Returns
    -------
    BoxQPResult
        ``converged`` is whether the KKT conditions hold to ``tol`` at the end (false, with the last iterate, also
        when a free-set Hessian is numerically singular).
    """
    q = g.size
    limit = 10 * q + 50 if max_iter is None else int(max_iter)
    x = np.clip(np.zeros(q) if x0 is None else np.asarray(x0, dtype=float), lower, upper)
    scale = tol * (1.0 + float(np.max(np.abs(g), initial=0.0)))
    fixed = (x <= lower) | (x >= upper)
    for it in range(1, limit + 1):
        free = ~fixed
        target = x.copy()
        if free.any():
            rhs = -(g[free] + H[np.ix_(free, fixed)] @ x[fixed])
            try:
                target[free] = np.linalg.solve(H[np.ix_(free, free)], rhs)
            except np.linalg.LinAlgError:  # numerically singular (e.g. a linearisation far outside the plant's range)
                return BoxQPResult(x, it, False)
        d = target - x
        if float(np.max(np.abs(d), initial=0.0)) <= tol * (1.0 + float(np.max(np.abs(x), initial=0.0))):
            grad = H @ x + g
            # multiplier of a variable at its lower end is grad_i, at its upper end -grad_i: both must be >= 0
            wrong = np.where(fixed, np.where(x <= lower, -grad, grad), 0.0)
            i = int(np.argmax(wrong))
            if wrong[i] <= scale:
                return BoxQPResult(x, it, True)
            fixed[i] = False
            continue
        with np.errstate(divide="ignore", invalid="ignore"):
            room = np.where(d > 0.0, (upper - x) / d, np.where(d < 0.0, (lower - x) / d, np.inf))
        room[fixed] = np.inf
        j = int(np.argmin(room))
        if room[j] < 1.0:
            x = x + room[j] * d
            x[j] = upper[j] if d[j] > 0.0 else lower[j]
            fixed[j] = True
        else:
            x = target
    return BoxQPResult(np.clip(x, lower, upper), limit, False)


def reference_outputs(reference: Any, times: Array) -> Array:
    """``y_d`` at ``times``, shape (len(times), m): one vectorised call where the reference has ``table``
    (:class:`dobc_ros.core.reference.SumOfSines`: the same element-wise operations as a call per time), else
    one call per time."""
    table = getattr(reference, "table", None)
    if table is not None:
        return np.asarray(table(times, 0)[:, 0, :], dtype=float)
    return np.array([reference(t, 0)[0] for t in times])


@dataclass
class RTIPlan:
    """One plan of :class:`RTIPlanner`: nodes ``X`` (N+1, n*m), inputs ``U`` (N, m), the cost of the linearised
    problem at the new point (``objective``, int ||e||^2 dt as predicted), QP iterations and wall time [s];
    ``finite`` is false when the prediction or its derivatives were not finite (no step was taken)."""

    X: Array
    U: Array
    objective: float
    qp_iterations: int
    qp_converged: bool
    seconds: float
    finite: bool = True


class RTIPlanner:
    """Gauss-Newton real-time iteration for the l2 tracking problem on a moving window (module docstring).

    Parameters
    ----------
    f : casadi.Function
        ``f(x, u, t, p) -> x'``: the planning model with a parameter vector ``p`` (e.g. the held ``Dhat``).
    n, m : int
        Plant order and outputs (state size ``n*m``).
    reference : callable
        ``reference(t, order) -> ndarray (order + 1, m)``.
    lower, upper : ndarray, shape (m,)
        Input band.
    intervals, interval, substeps : int, float, int
        ``N``, ``h`` [s], ``S``.
    regularisation : float
        ``rho`` of a Levenberg-Marquardt term ``rho ||dU||^2`` added to the Gauss-Newton Hessian [cost / input^2];
        the default 1e-9 only keeps the Hessian positive definite where an input does not reach the outputs (at a
        singular ``G``). Larger values damp the steps in input directions the outputs hardly see, where the
        undamped step can overshoot: iterated on the problem of ``test_rti.py`` (H = 0.5 s, u1 at a band end most
        of the horizon) 0 and 1e-9 cycle between two points, 1e-7 leaves defects of 3.5e-5, 1e-6 to 1e-4 converge
        to IPOPT's cost. In the closed loop (one step per plan, warm started) 1e-6 costs accuracy at the singular
        passes (docs/BEYOND_THE_PAPER.md section 6.6), so it is not the default.
    """

    def __init__(self, f: Any, n: int, m: int, reference: Any, lower: Array, upper: Array, intervals: int,
                 interval: float, substeps: int, regularisation: float = 1e-9) -> None:
        if not (intervals >= 1 and interval > 0 and substeps >= 1 and regularisation >= 0):
            raise ConfigError("need intervals >= 1, interval > 0, substeps >= 1, regularisation >= 0")
        ca = require_casadi()
        self.n, self.m, self.N, self.h, self.S = n, m, int(intervals), float(interval), int(substeps)
        self.reference = reference
        self.lower, self.upper = np.asarray(lower, dtype=float), np.asarray(upper, dtype=float)
        self.rho = float(regularisation)
        nm = n * m
        self.nm = nm
        x0, u, t0 = ca.SX.sym("x0", nm), ca.SX.sym("u", m), ca.SX.sym("t0")
        p = ca.SX.sym("p", f.size1_in(3))
        hh = self.h / self.S
        half = 0.5 * hh
        x, outs = x0, []
        for s in range(self.S):
            t = t0 + s * hh
            k1 = f(x, u, t, p)
            k2 = f(x + half * k1, u, t + half, p)
            k3 = f(x + half * k2, u, t + half, p)
            k4 = f(x + hh * k3, u, t + hh, p)
            x = x + (hh / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
            outs.append(x)
        states = ca.vertcat(*outs)  # (S nm,): substep ends, the last is Phi(x0, u)
        one = ca.Function("rti_interval", [x0, u, t0, p],
                          [states, ca.jacobian(states, x0), ca.jacobian(states, u)])
        self._one = one
        self._interval = one.map(self.N)
        self._p_size = int(f.size1_in(3))

    def cost(self, x_start: Array, t_start: float, U: Array, p: Array) -> float:
        """The l2 cost of ``U`` by single shooting from ``x_start``: the same grid, weights and RK4 as a plan, no
        nodes (so no defects); what a plan's input actually costs under the planning model."""
        N, S, m, nm = self.N, self.S, self.m, self.nm
        _, yd, w, t_nodes = self._grid(t_start)
        x = np.asarray(x_start, dtype=float)
        y = [x[:m]]
        for k in range(N):
            states = np.asarray(self._one(x, U[k], t_nodes[k], p)[0], dtype=float).reshape(S, nm)
            y.extend(states[:, :m])
            x = states[-1]
        return float(np.sum(w * np.sum((yd - np.asarray(y)) ** 2, axis=1)))

    def _grid(self, t_start: float) -> tuple[Array, Array, Array, Array]:
        """A plan's cost grid from ``t_start``: times (N*S + 1,), ``y_d`` there (N*S + 1, m), trapezoid weights
        (N*S + 1,), and the intervals' start times for the model (N,)."""
        tg = self.grid_times(t_start)
        return (tg, reference_outputs(self.reference, tg), _trapezoid_weights(tg, t_start),
                _stage_times(t_start + self.h * np.arange(self.N)))

    def grid_times(self, t_start: float) -> Array:
        """Cost-grid times of a plan starting at ``t_start``: the start and every substep end, (N*S + 1,)."""
        return np.asarray(t_start + (self.h / self.S) * np.arange(self.N * self.S + 1), dtype=np.float64)

    def plan(self, x_meas: Array, t_start: float, X: Array, U: Array, p: Array, iterations: int = 1) -> RTIPlan:
        """``iterations`` Gauss-Newton steps of the plan on ``[t_start, t_start + N h]`` from ``(X, U)``.

        Parameters
        ----------
        x_meas : ndarray, shape (n*m,)
            Measured state at ``t_start`` (``X_0`` is driven to it by the first step).
        t_start : float
            [s].
        X : ndarray, shape (N + 1, n*m)
            Current nodes (the previous plan shifted; or an initial guess).
        U : ndarray, shape (N, m)
            Current inputs (clipped into the band).
        p : ndarray, shape (len_p,)
            Model parameters for this plan (held over the horizon).
        iterations : int
            1 is the real-time iteration; more approach the converged optimum.

        Returns
        -------
        RTIPlan
        """
        start = time.perf_counter()
        N, S, m, nm = self.N, self.S, self.m, self.nm
        X = np.array(X, dtype=float, copy=True)
        U = np.clip(np.array(U, dtype=float, copy=True), self.lower, self.upper)
        if X.shape != (N + 1, nm) or U.shape != (N, m):
            raise ConfigError(f"plan shapes {X.shape}, {U.shape}; expected {(N + 1, nm)}, {(N, m)}")
        pv = np.asarray(p, dtype=float).reshape(-1)
        if pv.size != self._p_size:
            raise ConfigError(f"model parameter of size {pv.size}, expected {self._p_size}")
        _, yd, w, t_nodes = self._grid(t_start)
        sw = np.sqrt(w)[:, None]
        P = np.tile(pv[:, None], (1, N))
        qp_iter, qp_ok, objective = 0, True, np.nan
        for _ in range(max(1, int(iterations))):
            st, jx, ju = (np.asarray(v, dtype=float) for v in self._interval(X[:N].T, U.T, t_nodes[None, :], P))
            # st: (S nm, N); jx: (S nm, nm N); ju: (S nm, m N), interval k in column block k
            st = st.T.reshape(N, S, nm)
            jx = jx.reshape(S * nm, N, nm).transpose(1, 0, 2).reshape(N, S, nm, nm)
            ju = ju.reshape(S * nm, N, m).transpose(1, 0, 2).reshape(N, S, nm, m)
            # condensing: dX_k = a_k + M_k dU, (nm,) and (nm, N m)
            q = N * m
            rows = np.zeros(((N * S + 1) * m, q))
            r0 = np.zeros((N * S + 1) * m)
            a = x_meas - X[0]
            M = np.zeros((nm, q))
            r0[:m] = (X[0, :m] + a[:m]) - yd[0]          # y - y_d at the start (fixed by x_meas)
            for k in range(N):
                cols = slice(k * m, (k + 1) * m)
                block = slice((1 + k * S) * m, (1 + (k + 1) * S) * m)  # the S grid points of interval k
                C, D = jx[k, :, :m], ju[k, :, :m]  # (S, m, nm), (S, m, m)
                r0[block] = (st[k, :, :m] + C @ a - yd[1 + k * S:1 + (k + 1) * S]).ravel()
                rows[block] = (C @ M).reshape(S * m, q)
                rows[block, cols] += D.reshape(S * m, m)
                A, B = jx[k, S - 1], ju[k, S - 1]
                a = st[k, S - 1] + A @ a - X[k + 1]   # X_{k+1} + dX_{k+1} = Phi_k + A dX_k + B dU_k: the defect is absorbed
                M = A @ M
                M[:, cols] += B
            sw_rows = np.repeat(sw, m, axis=0)  # (rows, 1): sqrt of each grid point's trapezoid weight
            J = sw_rows * rows
            r = sw_rows[:, 0] * r0
            H = J.T @ J + self.rho * np.eye(q)
            g = J.T @ r
            if not (np.all(np.isfinite(H)) and np.all(np.isfinite(g))):  # a prediction that escaped: no step
                return RTIPlan(X, U, np.nan, qp_iter, False, time.perf_counter() - start, finite=False)
            res = box_qp(H, g, (self.lower - U).ravel(), (self.upper - U).ravel(), x0=np.zeros(q))
            qp_iter += res.iterations
            qp_ok = qp_ok and res.converged
            dU = res.x.reshape(N, m)
            # new nodes from the linearised prediction
            dX = np.zeros((N + 1, nm))
            dX[0] = x_meas - X[0]
            for k in range(N):
                A, B = jx[k, S - 1], ju[k, S - 1]
                dX[k + 1] = st[k, S - 1] + A @ dX[k] + B @ dU[k] - X[k + 1]
            X = X + dX
            U = np.clip(U + dU, self.lower, self.upper)
            resid = J @ res.x + r
            objective = float(resid @ resid)
        return RTIPlan(X, U, objective, qp_iter, qp_ok, time.perf_counter() - start)
