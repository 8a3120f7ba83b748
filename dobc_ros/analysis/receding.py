"""A causal receding-horizon controller with reference preview (issue 16 section 3, beyond the paper).

At every replanning instant ``t_k`` the controller solves, from the *measured*
state ``x(t_k)``, the input-constrained tracking problem of
:mod:`dobc_ros.analysis.optimal` on ``[t_k, t_k + H]`` (``H = N h``), applies
the first ``r`` intervals of the optimal input to the true plant and solves
again, warm started from the shifted previous solution. What it may use is
what a real controller knows:

- the model: ``model="nominal"`` is the known part ``F, G`` of eq. (3) plus the
  disturbance estimate ``Dhat(t_k)`` of the paper's observer, held constant over
  the horizon (``x_n' = F(x) + G(x) u + Dhat(t_k)``). The observer is eq. (16)
  driven by the applied input (``observer_drive: applied_input``,
  docs/BEYOND_THE_PAPER.md section 1): there is no virtual control ``u_r`` to
  drive eq. (46) with. ``model="true"`` gives the controller ``dF`` and ``d``
  exactly (a reference point, not a realisable controller): the gap to the
  omniscient bound then is what causality and the finite horizon cost;
  ``model="held"`` (a diagnostic, not realisable either) is ``nominal`` with the
  exact ``dF + d`` at ``(x(t_k), t_k)`` in place of ``Dhat(t_k)``: it separates the
  error of holding the disturbance constant over the horizon from the observer's;
  ``model="learned"`` is realisable like ``nominal`` and adds a state-dependent
  model of the lumped disturbance, ``Theta^T psi(x)`` with quadratic monomials
  ``psi``, fitted on line by recursive least squares with forgetting to the
  pairs ``(x(t), Dhat(t))`` (:mod:`dobc_ros.analysis.learned`); the plan uses
  ``F + G u + Theta^T psi(x) + (Dhat(t_k) - Theta^T psi(x(t_k)))``: equal to
  ``Dhat(t_k)`` at the measured state, changing with the predicted state;
- the reference ``y_d`` over the horizon (preview: it is a known signal,
  published by the reference generator);
- the band: **an assumption beyond the paper**, whose band is unknown to the
  controller.

The true plant (with ``dF``, ``d``) is integrated by
:func:`dobc_ros.core.integrate.rk4_step` at ``step`` with the input held, as
``dobc-sim`` does, and the observer runs at the same step.

With ``solver="ipopt"`` this is not real time: one replanning takes tens to
hundreds of milliseconds of IPOPT (reported per run). It answers "how close can
a causal controller with preview get to the bound". ``solver="rti"`` makes each
plan one Gauss-Newton step from the previous one (:mod:`dobc_ros.analysis.rti`),
a few milliseconds for H = 1 s; that one also runs as a node
(:class:`RecedingController`, :mod:`dobc_ros.nodes.receding_controller`).
"""

from __future__ import annotations

import copy
import time
from collections import Counter
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..core.build import build_observer, build_plant, build_reference
from ..core.errors import ConfigError
from ..core.integrate import rk4_step
from ..core.metrics import compute_metrics
from ..core.observer import DisturbanceObserver
from ..core.plants import Plant
from .learned import RecursiveLeastSquares, feature_count, polynomial_features
from .optimal import OBJECTIVES, Problem, Solution, solve
from .rti import RTIPlanner
from .symbolic import checked_dynamics, require_casadi
from .verify import initial_guesses, reference_states, saturated_fraction

Array = NDArray[np.float64]

MODELS = ("nominal", "true", "held", "learned")
SOLVERS = ("ipopt", "rti")


@dataclass
class RecedingSettings:
    """Discretisation of the receding-horizon controller.

    Attributes
    ----------
    interval : float
        ``h`` [s], hold interval of the planned input.
    horizon : int
        ``N``, intervals per plan (``H = N h``).
    replan : int
        ``r``, intervals applied before the next solve (replanning period ``r h``).
    substeps : int
        RK4 substeps per interval in the solver.
    objective : {"l2", "minimax"}
        Cost over the horizon (:mod:`dobc_ros.analysis.optimal`).
    model : {"nominal", "true", "held", "learned"}
        What the controller knows (module docstring).
    step : float
        RK4 step [s] of the true plant, and the observer's period.
    learn_memory : float
        ``model="learned"``: memory [s] of the least-squares fit (forgetting ``1 - learn_every step / learn_memory``).
    learn_every : int
        ``model="learned"``: plant steps between two observations of the fit.
    learn_degree : int
        ``model="learned"``: highest degree of the monomials of ``psi`` (2: quadratic).
    max_iter, tol : IPOPT options per solve.
    solver : {"ipopt", "rti"}
        ``ipopt``: every plan solved to convergence (:func:`dobc_ros.analysis.optimal.solve`); ``rti``: the
        real-time iteration of :mod:`dobc_ros.analysis.rti`, ``rti_iterations`` Gauss-Newton steps per plan from
        the shifted previous one (the first plan by IPOPT, to convergence), with ``rti_damping`` as the
        planner's Levenberg-Marquardt ``regularisation``.
    compute_delay : float
        [s] a plan made from ``x(t_k)`` reaches the plant only at ``t_k + compute_delay`` (the time to compute it);
        until then the previous input stays applied. 0: the plan acts at once (every run before this setting).
    compensate_delay : bool
        With a ``compute_delay``: plan from the state predicted at ``t_k + compute_delay`` (the planning model
        integrated by RK4 at ``step`` from ``x(t_k)`` with the input applied meanwhile, which the controller
        knows), on the grid starting there, so that each planned input acts for exactly one interval.
    """

    interval: float = 0.05
    horizon: int = 20
    replan: int = 1
    substeps: int = 4
    objective: str = "l2"
    model: str = "nominal"
    step: float = 1e-3
    max_iter: int = 500
    tol: float = 1e-8
    learn_memory: float = 10.0
    learn_every: int = 10
    learn_degree: int = 2
    solver: str = "ipopt"
    rti_iterations: int = 1
    rti_damping: float = 1e-9
    compute_delay: float = 0.0
    compensate_delay: bool = False

    def check(self) -> None:
        """Raise :class:`ConfigError` on inconsistent settings."""
        if self.objective not in OBJECTIVES:
            raise ConfigError(f"objective must be one of {', '.join(OBJECTIVES)}, got {self.objective!r}")
        if self.solver not in SOLVERS:
            raise ConfigError(f"solver must be one of {', '.join(SOLVERS)}, got {self.solver!r}")
        if self.solver == "rti" and self.objective != "l2":
            raise ConfigError("solver 'rti' is Gauss-Newton on the l2 cost: objective must be 'l2'")
        held = self.compute_delay / self.step
        if not (0.0 <= self.compute_delay < self.interval and abs(held - round(held)) < 1e-9):
            raise ConfigError(f"compute_delay {self.compute_delay:g} s must be a whole number of steps in [0, interval)")
        if self.rti_iterations < 1 or not self.rti_damping >= 0.0:
            raise ConfigError(f"need rti_iterations >= 1 and rti_damping >= 0, got {self.rti_iterations}, {self.rti_damping}")
        if self.model not in MODELS:
            raise ConfigError(f"model must be one of {', '.join(MODELS)}, got {self.model!r}")
        if not (self.interval > 0 and self.horizon >= 1 and 1 <= self.replan <= self.horizon and self.substeps >= 1):
            raise ConfigError("need interval > 0, horizon >= 1, 1 <= replan <= horizon, substeps >= 1")
        if not (self.learn_memory > self.learn_every * self.step > 0 and self.learn_degree >= 1):
            raise ConfigError("need learn_memory > learn_every * step > 0 and learn_degree >= 1")
        sub = self.interval / self.step
        if not (self.step > 0 and abs(sub - round(sub)) < 1e-9):
            raise ConfigError(f"step {self.step:g} s must divide the interval {self.interval:g} s")


@dataclass
class RecedingRun:
    """A closed-loop run of the receding-horizon controller on the true plant.

    Attributes
    ----------
    t : ndarray, shape (K,)
        Plant sample times [s] (every ``step``).
    x : ndarray, shape (K, n*m)
        True state.
    yd : ndarray, shape (K, m)
        Reference.
    u : ndarray, shape (K, m)
        Input applied on ``[t, t + step)`` (the last row repeats the one before).
    dhat : ndarray, shape (K, m)
        Observer estimate (``model="nominal"`` or ``"learned"``; zeros with ``model="true"``).
    plans : list of dict
        Per solve: ``t``, ``status`` (of the solve used: the retry's if there was one), ``success``,
        ``iterations``, ``seconds`` (both attempts), ``objective``, ``retried`` (the warm-started solve was not
        usable and was repeated with the nodes on the reference), ``fallback`` (neither was usable: the previous
        plan, shifted, was applied).
    diverged_at : float or None
        First time [s] the state left ``divergence_bound`` or became non-finite.
    first_plan : Solution or None
        The plan of the first solve (for tests).
    seconds : float
        Wall time of the run.
    """

    t: Array
    x: Array
    yd: Array
    u: Array
    dhat: Array
    plans: list[dict[str, Any]] = field(default_factory=list)
    diverged_at: float | None = None
    first_plan: Solution | None = None
    seconds: float = 0.0

    @property
    def e(self) -> Array:
        """Tracking error ``y_d - y``, shape (K, m)."""
        return self.yd - self.x[:, : self.yd.shape[1]]

    def metrics(self, lower: Array, upper: Array, transient: float) -> Any:
        """:func:`dobc_ros.core.metrics.compute_metrics` of the run (``v = u``: the plan is inside the band)."""
        return compute_metrics(self.t, self.e, self.u, self.u, lower, upper, transient)

    def status_counts(self) -> dict[str, int]:
        """How many solves ended with each IPOPT status."""
        return dict(Counter(str(p["status"]) for p in self.plans))

    def retries(self) -> int:
        """How many solves were repeated from nodes on the reference (the warm start failed)."""
        return sum(1 for p in self.plans if p.get("retried"))

    def fallbacks(self) -> int:
        """How many solves were not used (the previous plan, shifted, was applied instead)."""
        return sum(1 for p in self.plans if p.get("fallback"))

    def at_limit_fraction(self, lower: Array, upper: Array) -> Array:
        """Fraction of plant samples with ``u_i`` at a band end (:func:`~dobc_ros.analysis.verify.saturated_fraction`), (m,)."""
        return saturated_fraction(self.u, lower, upper)


def nominal_plant(values: Mapping[str, Any]) -> Plant:
    """The plant with ``dF`` and ``d`` switched off: its ``dynamics`` is the known ``F(x) + G(x) u`` of eq. (3)."""
    return build_plant({**values, "uncertainty_gain": 0.0, "disturbance_gain": 0.0})


def model_function(f_known: Any, n: int, m: int, dhat: Array, theta: Array | None = None, degree: int = 2) -> Any:
    """``f(x, u, t) = f_known(x, u, t) + [0; dhat + theta^T psi(x)]`` (casadi): the known dynamics with a held
    disturbance estimate, plus a state-dependent part when ``theta`` (features, m) is given
    (:func:`dobc_ros.analysis.learned.polynomial_features` of ``degree``)."""
    ca = require_casadi()
    x, u, t = ca.SX.sym("x", n * m), ca.SX.sym("u", m), ca.SX.sym("t")
    lumped = ca.DM(np.asarray(dhat, dtype=float))
    if theta is not None:
        lumped = lumped + ca.mtimes(ca.DM(np.asarray(theta, dtype=float)).T, polynomial_features(x, degree))
    shift = ca.vertcat(ca.DM.zeros((n - 1) * m), lumped)
    return ca.Function("model", [x, u, t], [f_known(x, u, t) + shift], ["x", "u", "t"], ["xdot"])


def planning_model(st: RecedingSettings, f_known: Any, n: int, m: int, x: Array, dhat: Array,
                   fit: RecursiveLeastSquares | None) -> Any:
    """The model one plan is made with (module docstring): ``f_known`` itself (``true``), with ``dhat`` held
    (``nominal``, ``held``), or with the learned ``Theta^T psi`` and the residual at ``x`` held (``learned``)."""
    if st.model == "true":
        return f_known
    if fit is None:
        return model_function(f_known, n, m, dhat)
    residual = np.asarray(dhat, dtype=float) - fit.predict(polynomial_features(x, st.learn_degree))
    return model_function(f_known, n, m, residual, fit.theta, st.learn_degree)


def parametric_planning_model(st: RecedingSettings, f_known: Any, n: int, m: int) -> Any:
    """:func:`planning_model` with its held terms as a parameter: ``f(x, u, t, p) -> x'`` (casadi), built once.

    ``p`` is empty (``true``), the held disturbance (``nominal``, ``held``: size m), or the held residual then
    ``Theta`` row by row (``learned``: size m + features m). :func:`planning_parameters` gives ``p`` for a plan;
    the two together equal :func:`planning_model` (tested)."""
    ca = require_casadi()
    x, u, t = ca.SX.sym("x", n * m), ca.SX.sym("u", m), ca.SX.sym("t")
    if st.model == "true":
        p = ca.SX.sym("p", 0)
        return ca.Function("model_p", [x, u, t, p], [f_known(x, u, t)], ["x", "u", "t", "p"], ["xdot"])
    if st.model == "learned":
        q = feature_count(n * m, st.learn_degree)
        p = ca.SX.sym("p", m + q * m)
        theta = ca.reshape(p[m:], m, q).T  # (q, m): Theta stored row by row in p
        lumped = p[:m] + ca.mtimes(theta.T, polynomial_features(x, st.learn_degree))
    else:
        p = ca.SX.sym("p", m)
        lumped = p
    shift = ca.vertcat(ca.DM.zeros((n - 1) * m), lumped)
    return ca.Function("model_p", [x, u, t, p], [f_known(x, u, t) + shift], ["x", "u", "t", "p"], ["xdot"])


def planning_parameters(st: RecedingSettings, m: int, x: Array, dhat: Array,
                        fit: RecursiveLeastSquares | None) -> Array:
    """The ``p`` of :func:`parametric_planning_model` for a plan from state ``x`` with estimate ``dhat``."""
    if st.model == "true":
        return np.zeros(0)
    if fit is None:
        return np.asarray(dhat, dtype=float).reshape(m)
    residual = np.asarray(dhat, dtype=float) - fit.predict(polynomial_features(x, st.learn_degree))
    return np.concatenate([residual, np.asarray(fit.theta, dtype=float).ravel()])


#: IPOPT statuses whose input is used even though ``success`` is false (a usable, not converged, iterate)
USABLE = ("Solved_To_Acceptable_Level", "Maximum_Iterations_Exceeded", "Search_Direction_Becomes_Too_Small")


def _usable(sol: Solution) -> bool:
    """Whether a solve's input is applied: converged, or one of :data:`USABLE` with finite values."""
    finite = bool(np.all(np.isfinite(sol.U)) and np.all(np.isfinite(sol.X)))
    return finite and (sol.success or sol.status in USABLE)


def _shifted(sol: Solution, r: int) -> tuple[Array, Array]:
    """The previous plan moved ``r`` intervals on, its last node and input repeated at the end."""
    X = np.vstack([sol.X[r:], np.repeat(sol.X[-1:], r, axis=0)])
    U = np.vstack([sol.U[r:], np.repeat(sol.U[-1:], r, axis=0)])
    return X, U


def predicted_state(model_p: Any, x: Array, u: Array, t: float, steps: int, step: float, p: Array) -> Array:
    """``x`` moved ``steps`` RK4 steps of ``step`` by the planning model ``model_p(x, u, t, p)`` with ``u`` held
    (:func:`parametric_planning_model`): where the plant will be when a plan made now reaches it."""
    def f(tt: float, xx: Array, uu: Array) -> Array:
        return np.asarray(model_p(xx, uu, tt, p), dtype=float).ravel()

    for i in range(steps):
        x = rk4_step(f, t + i * step, x, step, u)
    return np.asarray(x, dtype=float)


def _rti_plan(rti: RTIPlanner, st: RecedingSettings, x: Array, t: float, X: Array, U: Array, p: Array) -> Solution:
    """One plan after the first by real-time iteration (:mod:`dobc_ros.analysis.rti`): ``rti_iterations`` steps
    from ``(X, U)`` (the previous plan shifted), from ``x`` at ``t`` (the measured state, or the one predicted for
    when the plan acts), with the model parameters ``p`` (:func:`planning_parameters`, anchored at the measured
    state), as a :class:`Solution`. The first plan is IPOPT's (undamped Gauss-Newton from a far guess can cycle,
    :mod:`dobc_ros.analysis.rti`). Its status is ``"rti"``, or ``"rti: QP not converged"`` / ``"rti: not finite"``
    (then not usable: the run falls back to the previous plan shifted)."""
    plan = rti.plan(x, t, X, U, p, st.rti_iterations)
    finite = plan.finite and bool(np.all(np.isfinite(plan.X)) and np.all(np.isfinite(plan.U)))
    status = "rti" if plan.qp_converged and finite else ("rti: not finite" if not finite else "rti: QP not converged")
    grid_t = rti.grid_times(t)
    return Solution(status=status, success=status == "rti", objective=plan.objective, X=plan.X, U=plan.U,
                    grid_t=grid_t, grid_e=np.full((grid_t.size, rti.m), np.nan), iterations=plan.qp_iterations,
                    seconds=plan.seconds, guess="rti")


def settings_from_values(values: Mapping[str, Any]) -> RecedingSettings:
    """The :class:`RecedingSettings` of the ``receding_*`` parameters (:data:`dobc_ros.core.config.SCHEMA`): the
    real-time iteration, at the control period."""
    return RecedingSettings(interval=float(values["receding_interval"]), horizon=int(values["receding_horizon"]),
                            replan=int(values["receding_replan"]), substeps=int(values["receding_substeps"]),
                            model=str(values["receding_model"]), step=1.0 / float(values["control_rate"]),
                            learn_memory=float(values["receding_learn_memory"]),
                            learn_every=int(values["receding_learn_every"]), solver="rti",
                            rti_iterations=int(values["receding_iterations"]),
                            rti_damping=float(values["receding_damping"]),
                            compute_delay=float(values["receding_compute_delay"]),
                            compensate_delay=bool(values["receding_compensate_delay"]))


class RecedingController:
    """The receding-horizon controller, one plant sample at a time: what :func:`run_receding` and the
    ``receding_controller`` node (:mod:`dobc_ros.nodes.receding_controller`) both call, so they cannot drift apart.

    At sample ``J = round((t - t_start) / step)``: with ``model="learned"``, every ``learn_every``-th sample
    (``J > 0``) first adds the pair ``(x, dhat)`` to the fit; at a replanning instant (every ``replan * interval``
    from ``t_start``; the first sample at or after it, if a real-time caller skipped it) it plans (the first plan
    by IPOPT, later ones by ``settings.solver``, with the retry and fallback of the module docstring); then it
    returns the input for ``[t, t + step)``: the plan's interval input clipped to the band, or, during the
    ``compute_delay`` after a replanning instant, the input of the sample before (the plan has not arrived).

    Parameters
    ----------
    values : mapping
        Validated parameters: plant and its model parameters, ``initial_state`` (the symbolic model is
        checked there), the reference, ``divergence_bound``.
    lower, upper : ndarray, shape (m,)
        Input band (known to the controller: an assumption beyond the paper).
    settings : RecedingSettings
        ``step`` is the sample period [s] the caller calls :meth:`step` at.
    t_start : float
        Time [s] of the first sample (the first replanning instant).
    initial_fit : RecursiveLeastSquares, optional
        ``model="learned"``: start the fit from a copy of this one (:func:`run_receding`).
    known : Plant, optional
        The plant whose ``dynamics`` the plans use (default: :func:`nominal_plant`; ``model="true"`` passes the
        true plant).
    keep_plans : bool
        Keep every plan's record in :attr:`plans` (an offline run's log); False for a controller that runs for
        hours (the node): only the counts are kept.

    Attributes
    ----------
    plans : list of dict
        Per plan (with ``keep_plans``): ``t``, ``t_plan``, ``x_plan``, ``status``, ``success``, ``iterations``,
        ``seconds``, ``objective``, ``retried``, ``fallback`` (:class:`RecedingRun`).
    plan_count, fallback_count : int
        Plans committed, and those of them not usable (the previous plan, shifted, applied instead).
    later_statuses : Counter
        The statuses of the plans after the first.
    first_plan : Solution or None
    """

    def __init__(self, values: Mapping[str, Any], lower: Array, upper: Array, settings: RecedingSettings,
                 t_start: float = 0.0, initial_fit: RecursiveLeastSquares | None = None,
                 known: Plant | None = None, keep_plans: bool = True) -> None:
        st = settings
        st.check()
        self.st = st
        self.n, self.m = n, m = int(values["n"]), int(values["m"])
        self.lower, self.upper = np.asarray(lower, dtype=float), np.asarray(upper, dtype=float)
        self.reference = build_reference(values)
        self.known = known if known is not None else nominal_plant(values)
        self.f_known = checked_dynamics(self.known, np.asarray(values["initial_state"], dtype=float))
        forgetting = 1.0 - st.learn_every * st.step / st.learn_memory
        self.fit = (RecursiveLeastSquares(feature_count(n * m, st.learn_degree), m, forgetting)
                    if st.model == "learned" else None)
        if initial_fit is not None:
            if self.fit is None or initial_fit.theta.shape != self.fit.theta.shape:
                raise ConfigError(f"initial_fit needs model 'learned' and Theta of shape "
                                  f"{None if self.fit is None else self.fit.theta.shape}, got model {st.model!r} and "
                                  f"{initial_fit.theta.shape}")
            self.fit = copy.deepcopy(initial_fit)
            self.fit.forgetting = forgetting
        self.bound = float(values["divergence_bound"])
        self.sub = int(round(st.interval / st.step))
        self.period = self.sub * st.replan  # samples between two replanning instants
        self.held = int(round(st.compute_delay / st.step))  # samples the previous input stays applied after t_k
        # the model with its held terms as a parameter: RTI's plans and the delay's prediction (built once)
        self.model_p = (parametric_planning_model(st, self.f_known, n, m)
                        if st.solver == "rti" or (st.compensate_delay and self.held) else None)
        self.rti = (RTIPlanner(self.model_p, n, m, self.reference, self.lower, self.upper, st.horizon, st.interval,
                               st.substeps, st.rti_damping) if st.solver == "rti" else None)
        self.t_start = float(t_start)
        self.keep_plans = bool(keep_plans)
        self.plans: list[dict[str, Any]] = []
        self.plan_count = 0
        self.fallback_count = 0
        self.later_statuses: Counter[str] = Counter()
        self.first_plan: Solution | None = None
        self.prev: Solution | None = None  # the plan in force
        self.plan_index = 0  # the sample the plan in force was made at
        self.next_plan = 0  # the sample index of the next replanning instant
        self.u_prev: Array | None = None  # the input of the sample before
        self.prepared: tuple[Array, Array] | None = None  # (x, dhat) of the first plan made by prepare(), until the first step
        self.pending: PlanRequest | None = None  # a plan requested and not committed yet

    def prepare(self, x: Array, dhat: Array) -> None:
        """Make the first plan now, from ``x`` and ``dhat`` at ``t_start`` (an MPC is initialised before the loop
        starts: IPOPT's first plan takes far longer than a real-time one). The first :meth:`step` uses it if it
        is sample 0 with this state and estimate to 1e-9 (an observer's ``Dhat(0)`` comes back through ``zhat + K
        x_n``, so rounded); otherwise (a real-time caller whose first sample is a later one) it plans at once,
        from the prepared plan shifted, as from any previous plan."""
        req = self.request(self.t_start, x, dhat)
        assert req is not None
        self.commit(req, self.make_plan(req))
        self.prepared = (np.array(x, dtype=float), np.array(dhat, dtype=float))

    def rehearsal(self) -> PlanRequest:
        """A request like the second plan's, from the plan in force (prepared) at its own first state, without
        changing anything: for a plan process to make once before the loop starts, so that its first real plan
        does not pay first-call costs."""
        assert self.prev is not None, "prepare() first"
        x = np.asarray(self.prev.X[0], dtype=float)
        dhat = np.asarray(self.prepared[1] if self.prepared is not None else np.zeros(self.m), dtype=float)
        Xg, Ug = _shifted(self.prev, self.st.replan)
        return PlanRequest(self.plan_index + self.period, self.t_start + self.period * self.st.step, x, dhat,
                           planning_parameters(self.st, self.m, x, dhat, self.fit),
                           np.clip(self.prev.U[0], self.lower, self.upper), Xg, Ug)

    def set_band(self, lower: Array, upper: Array) -> None:
        """Plan inside ``[lower, upper]`` (m,) from the next plan on, and clip to it from the next sample."""
        lower, upper = np.asarray(lower, dtype=float), np.asarray(upper, dtype=float)
        if lower.shape != self.lower.shape or upper.shape != self.upper.shape or np.any(lower > upper):
            raise ConfigError(f"band must be two arrays of {self.m} with lower <= upper, got {lower}, {upper}")
        self.lower, self.upper = lower, upper
        if self.rti is not None:
            self.rti.lower, self.rti.upper = lower, upper

    def set_reference(self, reference: Any) -> None:
        """Plan with ``reference`` from the next plan on (a live change of the reference parameters)."""
        self.reference = reference
        if self.rti is not None:
            self.rti.reference = reference

    def set_iteration(self, iterations: int, damping: float) -> None:
        """The real-time iteration's Gauss-Newton steps per plan and Levenberg-Marquardt term, from the next plan."""
        if iterations < 1 or not damping >= 0.0:
            raise ConfigError(f"need iterations >= 1 and damping >= 0, got {iterations}, {damping}")
        self.st.rti_iterations, self.st.rti_damping = int(iterations), float(damping)
        if self.rti is not None:
            self.rti.rho = float(damping)

    def index(self, t: float) -> int:
        """The sample index ``J`` of time ``t`` [s]."""
        return int(round((t - self.t_start) / self.st.step))

    def step(self, t: float, x: Array, dhat: Array) -> Array:
        """The input for ``[t, t + step)`` given the state ``x`` (n*m,) and disturbance estimate ``dhat`` (m,) at
        ``t`` (class docstring), shape (m,); a plan due at this sample is made here, before the input is chosen.
        :meth:`request`, :meth:`make_plan`, :meth:`commit` and :meth:`input_at` in one call."""
        req = self.request(t, x, dhat)
        if req is not None:
            self.commit(req, self.make_plan(req))
        return self.input_at(self.index(t))

    def request(self, t: float, x: Array, dhat: Array) -> PlanRequest | None:
        """Sample ``t``'s bookkeeping (the fit's observation), and the plan due at it, if one is and none is
        pending: then the plan is pending until :meth:`commit` (meanwhile :meth:`input_at` holds the previous
        input). Cheap; a caller in real time computes the request's :meth:`make_plan` in another thread."""
        J = self.index(t)
        prepared, self.prepared = self.prepared, None
        if prepared is not None and not (J == 0 and np.allclose(prepared[0], x, rtol=1e-9, atol=1e-9)
                                         and np.allclose(prepared[1], dhat, rtol=1e-9, atol=1e-9)):
            self.next_plan = J  # not the sample it was prepared for: plan now, from the prepared plan shifted
        if self.fit is not None and J > 0 and J % self.st.learn_every == 0:
            self.fit.update(polynomial_features(np.asarray(x, dtype=float), self.st.learn_degree), np.asarray(dhat, dtype=float))
        if self.pending is not None or not (self.prev is None or J >= self.next_plan):
            return None
        x, dhat = np.array(x, dtype=float), np.array(dhat, dtype=float)  # the request's own copies
        st, prev = self.st, self.prev
        Xg, Ug = _shifted(prev, (J - self.plan_index) // self.sub) if prev is not None else (None, None)
        req = PlanRequest(J, float(t), x, dhat, planning_parameters(st, self.m, x, dhat, self.fit),
                          None if self.u_prev is None else self.u_prev.copy(), Xg, Ug,
                          copy.deepcopy(self.fit) if self.fit is not None and (self.rti is None or prev is None) else None)
        self.pending = req
        return req

    def make_plan(self, req: PlanRequest) -> tuple[Solution, dict[str, Any]]:
        """The plan of ``req`` (by IPOPT for the first or with ``solver="ipopt"``, else one real-time iteration),
        with its record for :attr:`plans`. Reads only ``req``, the settings, band, reference and planners: safe
        in another thread while the caller goes on with :meth:`request` (which then returns None) and
        :meth:`input_at`."""
        st, n, m = self.st, self.n, self.m
        x, dhat, prev = req.x, req.dhat, req.Xg is not None
        x_plan, t_plan = x, req.t
        if st.compensate_delay and self.held and req.u_prev is not None:  # plan from the state the plan acts on
            x_plan = predicted_state(self.model_p, x, req.u_prev, req.t, self.held, st.step, req.p_now)
            t_plan = req.t + self.held * st.step
        Xg, Ug = req.Xg, req.Ug
        if self.rti is not None and prev:
            assert Xg is not None and Ug is not None
            sol = _rti_plan(self.rti, st, x_plan, t_plan, Xg, Ug, req.p_now)
            retried = False
        else:  # IPOPT: every plan with solver "ipopt", the first with "rti" (an MPC is initialised before it starts)
            f = planning_model(st, self.f_known, n, m, x, dhat, req.fit)  # anchored at the measured state, as dhat
            p = Problem(f, n, m, self.reference, x_plan.copy(), x_plan.copy(), self.lower, self.upper, t_plan,
                        st.horizon, st.interval, st.substeps, t_plan, st.objective, self.bound)
            if not prev:
                _, Xg, Ug = initial_guesses(self.known, p, 1)[0]
            assert Xg is not None and Ug is not None
            sol = solve(p, Xg, Ug, "warm" if prev else "exact-tracking", max_iter=st.max_iter, tol=st.tol)
            retried = not _usable(sol)
        if retried:  # once more with the nodes on the reference (a warm start near an escape can give nan)
            Xr = reference_states(self.reference, p.node_times(), n, m)
            again = solve(p, Xr, Ug, "retry: nodes on the reference", max_iter=st.max_iter, tol=st.tol)
            again.seconds += sol.seconds
            sol = again
        fallback = prev and not _usable(sol)
        record = {"t": req.t, "t_plan": t_plan, "x_plan": x_plan.tolist(), "status": sol.status,
                  "success": sol.success, "iterations": sol.iterations, "seconds": sol.seconds,
                  "objective": sol.objective, "retried": retried, "fallback": fallback}
        if fallback:  # keep the previous plan, moved on (what an MPC does when a solve fails)
            assert Xg is not None and Ug is not None
            sol = Solution(sol.status, False, np.nan, Xg, np.clip(Ug, self.lower, self.upper), sol.grid_t, sol.grid_e,
                           sol.iterations, sol.seconds, "fallback: previous plan shifted")
        return sol, record

    def commit(self, req: PlanRequest, planned: tuple[Solution, dict[str, Any]]) -> None:
        """Put the plan of ``req`` (:meth:`make_plan`'s result) in force, from ``req``'s sample on: the first
        ``compute_delay`` after it stays the previous input, and a plan committed later than that acts from the
        sample it is committed at, on its own time grid."""
        sol, record = planned
        self.plan_count += 1
        self.fallback_count += int(bool(record["fallback"]))
        if self.plan_count > 1:
            self.later_statuses[str(record["status"])] += 1
        if self.keep_plans:
            self.plans.append(record)
        if self.first_plan is None:
            self.first_plan = sol
        self.prev = sol
        self.plan_index = req.J
        self.next_plan = req.J + self.period
        self.pending = None

    def drop(self, req: PlanRequest) -> None:
        """Give up the pending plan of ``req`` (it failed to compute): the plan in force stays, and the next plan
        is due a replanning period after ``req``'s sample."""
        self.pending = None
        self.next_plan = req.J + self.period

    def input_at(self, J: int) -> Array:
        """The input of sample ``J`` (m,), clipped to the band: the previous input while a plan is pending or
        within ``compute_delay`` of its sample, else the plan's interval input."""
        assert self.prev is not None or self.u_prev is not None, "no plan yet: prepare() or step() first"
        i, j = divmod(J - self.plan_index, self.sub)
        if self.u_prev is not None and (self.pending is not None or (i == 0 and j < self.held)):
            u = np.clip(self.u_prev, self.lower, self.upper)  # inside the band already, unless it just changed
        else:
            assert self.prev is not None
            u = np.clip(self.prev.U[min(i, self.st.horizon - 1)], self.lower, self.upper)
        self.u_prev = u
        return u


@dataclass
class PlanRequest:
    """What a plan is made from (:meth:`RecedingController.request`): sample ``J`` at ``t`` [s], the measured
    ``x`` (n*m,) and ``dhat`` (m,), the planning model's parameters ``p_now``, the input applied meanwhile
    ``u_prev`` (m,), the previous plan shifted ``Xg`` (N+1, n*m) / ``Ug`` (N, m) (None for the first), and a
    copy of the fit for a plan by IPOPT (``model="learned"``)."""

    J: int
    t: float
    x: Array
    dhat: Array
    p_now: Array
    u_prev: Array | None
    Xg: Array | None
    Ug: Array | None
    fit: RecursiveLeastSquares | None = None


def run_receding(values: Mapping[str, Any], lower: Array, upper: Array, duration: float,
                 settings: RecedingSettings | None = None, t_start: float = 0.0, x_start: Array | None = None,
                 progress: Callable[[str], None] | None = None,
                 initial_fit: RecursiveLeastSquares | None = None) -> RecedingRun:
    """Simulate the receding-horizon controller (:class:`RecedingController`) on the true plant of ``values``.

    Parameters
    ----------
    values : mapping
        Validated parameters: plant and its gains, ``initial_state``, the reference,
        ``observer_gain`` and ``initial_disturbance_estimate`` (used with ``model="nominal"`` and ``"learned"``),
        ``divergence_bound``.
    lower, upper : ndarray, shape (m,)
        Input band (known to the controller: an assumption beyond the paper).
    duration : float
        Simulated time [s] from ``t_start`` (rounded down to whole replanning periods).
    settings : RecedingSettings, optional
    t_start : float
        Start time [s].
    x_start : ndarray, shape (n*m,), optional
        State at ``t_start`` (default ``initial_state``).
    progress : callable, optional
        Called with a line about every 50 solves.
    initial_fit : RecursiveLeastSquares, optional
        ``model="learned"``: start the fit from this one (a copy; e.g.
        :func:`dobc_ros.analysis.learned.replayed_fit` of an earlier run's log) instead of from ``Theta = 0``;
        it continues with the run's own forgetting.

    Returns
    -------
    RecedingRun
    """
    st = settings or RecedingSettings()
    st.check()
    n, m = int(values["n"]), int(values["m"])
    plant = build_plant(values)
    x = np.asarray(values["initial_state"] if x_start is None else x_start, dtype=float).copy()
    ctrl = RecedingController({**values, "initial_state": x}, lower, upper, st, t_start, initial_fit,
                              known=plant if st.model == "true" else None)
    observer: DisturbanceObserver | None = None
    if st.model in ("nominal", "learned"):
        observer = build_observer({**values, "observer_drive": "applied_input", "control_rate": 1.0 / st.step})
        observer.zhat = np.asarray(values["initial_disturbance_estimate"], dtype=float) - observer.K @ x[-m:]
    bound = float(values["divergence_bound"])
    samples = int(duration / (st.replan * st.interval) + 1e-9) * ctrl.period
    ts: list[float] = []
    xs: list[Array] = []
    us: list[Array] = []
    ds: list[Array] = []
    run = RecedingRun(t=np.zeros(0), x=np.zeros((0, n * m)), yd=np.zeros((0, m)), u=np.zeros((0, m)),
                      dhat=np.zeros((0, m)), plans=ctrl.plans)
    start = time.perf_counter()
    t = float(t_start)
    dhat = observer.estimate(x) if observer is not None else np.zeros(m)
    for J in range(samples):
        if st.model == "held" and J % ctrl.period == 0:  # diagnostic: the exact dF + d at (x(t_k), t_k), held
            dhat = np.asarray(plant.true_lumped(x, t), dtype=float)
        u = ctrl.step(t, x, dhat)
        ts.append(t)
        xs.append(x)
        us.append(u)
        ds.append(dhat)
        x_next = rk4_step(plant.dynamics, t, x, st.step, u)
        if observer is not None and np.all(np.isfinite(x_next)):
            observer.update(x, x_next, u)
            dhat = observer.estimate(x_next)
        x = x_next
        t = t_start + len(ts) * st.step
        if not (np.all(np.isfinite(x)) and np.max(np.abs(x)) <= bound):
            run.diverged_at = t
            break
        if progress is not None and len(ts) % (50 * ctrl.period) == 0:
            secs = [q["seconds"] for q in run.plans[-50:]]
            e = np.abs(np.asarray(ctrl.reference(t, 0))[0] - x[:m])
            progress(f"t = {t:.2f} s: |e| {np.round(e, 5).tolist()}, last 50 solves mean {np.mean(secs):.3f} s")
    run.first_plan = ctrl.first_plan
    if run.diverged_at is None:
        ts.append(t)
        xs.append(x)
        us.append(us[-1])
        ds.append(observer.estimate(x) if observer is not None else ds[-1])
    run.t = np.asarray(ts, dtype=float)
    run.x = np.asarray(xs, dtype=float).reshape(-1, n * m)
    run.yd = np.array([np.asarray(ctrl.reference(tt, 0))[0] for tt in run.t], dtype=float).reshape(-1, m)
    run.u = np.asarray(us, dtype=float).reshape(-1, m)
    run.dhat = np.asarray(ds, dtype=float).reshape(-1, m)
    run.seconds = time.perf_counter() - start
    return run
