"""The best tracking any controller could achieve under the input band (issue 16, section 1).

:func:`compute_bound` solves the omniscient input-constrained optimal-tracking
problem of :mod:`dobc_ros.analysis.optimal` for a validated parameter set and
checks what it found:

1. **several initial guesses** (IPOPT is local): the best is kept, and the report
   says how many reached the same objective (within ``AGREE_REL``);
2. **re-simulation** of the best input with :func:`dobc_ros.core.integrate.rk4_step`
   at a fine step (:func:`dobc_ros.analysis.verify.resimulate`): the errors in
   the report are the re-simulated ones, with the solver's beside them;
3. **discretisation**: the problem is solved again with half the interval, warm
   started, and the change is reported;
4. **windowed bounds**: on windows ``[a, a + L]`` with ``x(a)`` free in the box
   ``x_d(a) +- window_box``, the least ``max |e|`` on the window is a lower bound,
   on that window, for every controller whose state at ``a`` lies in the box,
   whatever it did before; the largest over the run is reported.

What the number means: the optimum over inputs piecewise constant on ``h`` found
by a local solver is an *achievable* error (an upper estimate of the omniscient
infimum, which a finer input or a better local optimum could lower). The
halving check and the agreement of the starts say by how much, and the
windowed bounds give a value under which no controller can go on a window.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..core.build import build_plant, build_reference
from ..core.errors import ConfigError
from .optimal import OBJECTIVES, Problem, Solution, solve
from .symbolic import check_against_plant, checked_dynamics
from .verify import Resimulation, initial_guesses, reference_states, resimulate, saturated_fraction

Array = NDArray[np.float64]

#: two starts agree when their objectives differ by at most this fraction of the best
AGREE_REL = 0.02


@dataclass
class BoundSettings:
    """Discretisation and verification settings of :func:`compute_bound`.

    Attributes
    ----------
    interval : float
        ``h`` [s], input hold interval (the duration is rounded to a whole number of them).
    substeps : int
        RK4 substeps per interval in the solver.
    starts : int
        Number of initial guesses.
    halving : bool
        Solve again with ``h / 2`` and report the change.
    window, window_step : float
        Window length ``L`` and spacing [s] of the windowed bounds; ``window = 0`` disables them.
    window_box : float
        Half-width of the box of ``x(a)`` around ``x_d(a)`` (every state component, state units).
    resim_step : float
        Fine RK4 step [s] of the re-simulation.
    """

    interval: float = 0.05
    substeps: int = 4
    starts: int = 3
    halving: bool = True
    window: float = 2.0
    window_step: float = 1.0
    window_box: float = 1.0
    resim_step: float = 1e-3


@dataclass
class BoundReport:
    """Everything :func:`compute_bound` found (see :meth:`as_json` for the pinned keys)."""

    objective: str
    duration: float
    transient: float
    lower: Array
    upper: Array
    band_scale: list[float]
    settings: BoundSettings
    best: Solution
    resim: Resimulation
    starts: list[Solution]
    saturated: Array
    symbolic_check: float
    halved: dict[str, Any] | None = None
    windows: list[dict[str, Any]] = field(default_factory=list)
    seconds: float = 0.0

    def starts_agreeing(self) -> int:
        """How many starts reached the best objective within :data:`AGREE_REL` (converged ones only)."""
        best = self.best.objective
        return sum(1 for s in self.starts if s.success and s.objective <= best + AGREE_REL * abs(best) + 1e-12)

    def window_bound(self) -> float | None:
        """The largest converged windowed bound, or ``None`` without windows."""
        vals = [w["bound"] for w in self.windows if w["success"]]
        return max(vals) if vals else None

    def as_json(self) -> dict[str, Any]:
        """The report as JSON-serialisable data; keys of issue 16 first."""
        p_time = self.duration - self.transient
        out: dict[str, Any] = {
            "objective": self.objective,
            "solver_status": self.best.status,
            "max_abs_error": self.resim.max_abs_error.tolist(),
            "rms_error": self.resim.rms_error.tolist(),
            "solver_max_abs_error": self.best.max_abs_error(self.transient).tolist(),
            "saturated_fraction": self.saturated.tolist(),
            "band": [self.lower.tolist(), self.upper.tolist()],
            "band_scale": self.band_scale,
            "duration": self.duration,
            "transient": self.transient,
            "solver_objective": self.best.objective,
            "time_at_saturation": (self.saturated * self.duration).tolist(),
            "window_after_transient": p_time,
            "interval": self.settings.interval,
            "substeps": self.settings.substeps,
            "resim_step": self.resim.step,
            "resim_defect": self.resim.defect,
            "open_loop_departure": None if not np.isfinite(self.resim.open_loop_departure) else self.resim.open_loop_departure,
            "symbolic_check_max_difference": self.symbolic_check,
            "best_start": self.best.guess,
            "starts": [{"guess": s.guess, "status": s.status, "objective": s.objective, "iterations": s.iterations,
                        "seconds": round(s.seconds, 2)} for s in self.starts],
            "starts_agreeing": self.starts_agreeing(),
            "agree_rel": AGREE_REL,
            "halved": self.halved,
            "windows": self.windows,
            "window_bound_max": self.window_bound(),
            "window_box": self.settings.window_box,
            "seconds": round(self.seconds, 1),
        }
        return out


def scaled_band(values: Mapping[str, Any], band_scale: Sequence[float]) -> tuple[Array, Array]:
    """The configured band with each input's ends multiplied by its scale (one value: every input).

    Raises
    ------
    ConfigError
        Not 1 or m scales, or a scale that is not > 0.
    """
    lower = np.asarray(values["saturation_lower"], dtype=float)
    upper = np.asarray(values["saturation_upper"], dtype=float)
    s = np.asarray(list(band_scale), dtype=float)
    if s.size not in (1, lower.size) or not np.all(s > 0):
        raise ConfigError(f"--band-scale needs 1 or {lower.size} values > 0, got {list(band_scale)}")
    return lower * s, upper * s


def _halved(p: Problem, plant: Any, best: Solution, resim_step: float) -> dict[str, Any]:
    """Solve with ``h / 2`` from the best solution (inputs repeated, nodes interpolated)."""
    q = Problem(**{**p.__dict__, "intervals": 2 * p.intervals, "interval": 0.5 * p.interval})
    tq = q.node_times()
    X = np.column_stack([np.interp(tq, p.node_times(), best.X[:, i]) for i in range(best.X.shape[1])])
    sol = solve(q, X, np.repeat(best.U, 2, axis=0), "halved, warm")
    rs = resimulate(plant, q, sol, resim_step)
    return {"interval": q.interval, "status": sol.status, "solver_objective": sol.objective,
            "max_abs_error": rs.max_abs_error.tolist(), "rms_error": rs.rms_error.tolist(),
            "objective_change": sol.objective - best.objective, "seconds": round(sol.seconds, 2)}


def windowed_bounds(plant: Any, values: Mapping[str, Any], f: Any, reference: Any, lower: Array, upper: Array,
             duration: float, transient: float, st: BoundSettings) -> list[dict[str, Any]]:
    """Minimax bounds on ``[a, a + L]`` with ``x(a)`` free in ``x_d(a) +- window_box``."""
    n, m = int(values["n"]), int(values["m"])
    out = []
    N = max(1, int(round(st.window / st.interval)))
    a = transient
    while a + st.window <= duration + 1e-9:
        xd = reference_states(reference, np.array([a]), n, m)[0]
        p = Problem(f, n, m, reference, xd - st.window_box, xd + st.window_box, lower, upper, a, N, st.interval,
                    st.substeps, a, "minimax", float(values["divergence_bound"]))
        name, X, U = initial_guesses(plant, p, 1)[0]
        sol = solve(p, X, U, name)
        out.append({"start": round(a, 9), "length": st.window, "bound": sol.objective, "status": sol.status,
                    "success": sol.success, "seconds": round(sol.seconds, 2)})
        a += st.window_step
    return out


def compute_bound(values: Mapping[str, Any], objective: str = "minimax", duration: float = 25.0,
                  transient: float = 5.0, band_scale: Sequence[float] = (1.0,),
                  settings: BoundSettings | None = None,
                  progress: Callable[[str], None] | None = None) -> BoundReport:
    """The omniscient input-constrained optimal tracking for a validated parameter set.

    Parameters
    ----------
    values : mapping
        Validated parameters (:func:`dobc_ros.core.config.validate`): plant, its
        gains, ``initial_state``, the band, the reference, ``divergence_bound``.
    objective : {"l2", "minimax"}
        ``int_{T0}^{T} ||e||^2 dt`` or ``max_{t >= T0} max_j |e_j|``.
    duration : float
        ``T`` [s].
    transient : float
        ``T0`` [s], start of the cost window (``0 <= T0 < T``).
    band_scale : sequence of float
        One scale for every input or one per input (:func:`scaled_band`).
    settings : BoundSettings, optional
    progress : callable, optional
        Called with one line per finished step.

    Returns
    -------
    BoundReport

    Raises
    ------
    ConfigError
        Bad arguments, or a plant that does not evaluate symbolically.
    dobc_ros.analysis.symbolic.MissingExtraError
        casadi is not installed.
    """
    st = settings or BoundSettings()
    say = progress or (lambda _line: None)
    if objective not in OBJECTIVES:
        raise ConfigError(f"objective must be one of {', '.join(OBJECTIVES)}, got {objective!r}")
    if not (duration > 0 and 0 <= transient < duration):
        raise ConfigError(f"need duration > 0 and 0 <= transient < duration, got {duration:g}, {transient:g}")
    if not (st.interval > 0 and st.substeps >= 1 and st.starts >= 1):
        raise ConfigError("need interval > 0, substeps >= 1, starts >= 1")
    start = time.perf_counter()
    n, m = int(values["n"]), int(values["m"])
    plant = build_plant(values)
    reference = build_reference(values)
    x0 = np.asarray(values["initial_state"], dtype=float)
    f = checked_dynamics(plant, x0)
    check = check_against_plant(plant, f, x0, seed=1)
    lower, upper = scaled_band(values, band_scale)
    N = max(1, int(round(duration / st.interval)))
    duration = N * st.interval
    p = Problem(f, n, m, reference, x0, x0, lower, upper, 0.0, N, st.interval, st.substeps, transient, objective,
                float(values["divergence_bound"]))
    sols = []
    for name, X, U in initial_guesses(plant, p, st.starts):
        sol = solve(p, X, U, name)
        say(f"start {name!r}: {sol.status}, objective {sol.objective:.6g}, {sol.iterations} it, {sol.seconds:.1f} s")
        sols.append(sol)
    ok = [s for s in sols if s.success] or sols
    best = min(ok, key=lambda s: s.objective)
    rs = resimulate(plant, p, best, st.resim_step)
    say(f"re-simulated (RK4 {rs.step:g} s): max |e| {np.round(rs.max_abs_error, 6).tolist()}, defect {rs.defect:.2g}")
    report = BoundReport(objective, duration, transient, lower, upper, [float(s) for s in band_scale], st, best, rs, sols,
                         saturated_fraction(best.U, lower, upper), check)
    if st.halving:
        report.halved = _halved(p, plant, best, st.resim_step)
        say(f"h/2: {report.halved['status']}, objective {report.halved['solver_objective']:.6g}")
    if st.window > 0:
        report.windows = windowed_bounds(plant, values, f, reference, lower, upper, duration, transient, st)
        say(f"windows: {len(report.windows)}, largest bound {report.window_bound()}")
    report.seconds = time.perf_counter() - start
    return report
