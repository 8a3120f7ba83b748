"""The monolithic closed-loop simulation (no ROS), in two modes.

``continuous`` (the paper's setting): observer, adaptive law and control law are
evaluated inside the ODE right-hand side; the augmented state
``[x, zhat, vec(W)]`` is integrated by RK4 with step ``H``.

``sampled`` (what the node suite computes): :class:`dobc_ros.core.sampled.SampledLoop`,
the sample the nodes compute, once per control period ``T``; the plant is
integrated by RK4 substeps of ``H`` under a zero-order hold on ``u``. With
``engine="numba"`` the same sample compiled (:mod:`dobc_ros.core.compiled`)
runs first, for the configurations it covers.

Both record one row per control sample ``t_k = k T``.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .build import period
from .controller import AdaptiveFuzzyController, ControlOutput
from .errors import ConfigError, DivergenceError, SingularGainError
from .integrate import rk4_step
from .labels import state_labels
from .observer import DisturbanceObserver, drive_signal
from .records import columns_of
from .sampled import PROGRESS_EVERY, SampledLoop, finite, sample_row
from .step import PlantStepper

Array = NDArray[np.float64]
MODES = ("continuous", "sampled")
#: ``python``: the loop of this module; ``numba``: :mod:`dobc_ros.core.compiled` (sampled mode, optional numba)
ENGINES = ("python", "numba")

def csv_columns(n: int, m: int) -> list[str]:
    """The output columns: ``t, x.., yd_j, e_j, v_j, u_j, ur_j, dhat_j, w_norm``."""
    cols = ["t"] + state_labels(n, m)
    for prefix in ("yd", "e", "v", "u", "ur", "dhat"):
        cols += [f"{prefix}_{j + 1}" for j in range(m)]
    return cols + ["w_norm"]


@dataclass
class SimResult:
    """A simulation run.

    Attributes
    ----------
    columns : list of str
        Column names, :func:`csv_columns`.
    data : ndarray, shape (samples, len(columns))
        One row per recorded control sample, finite.
    divergence : DivergenceError or None
        Why the run stopped early, if it did.
    values : dict
        The parameters used.
    engine : str
        What computed it: ``python``, ``numba`` or ``numba to sample k, then python``, or
        ``python (numba does not cover ...)``.
    """

    columns: list[str]
    data: Array
    divergence: DivergenceError | None = None
    values: dict[str, Any] = field(default_factory=dict)
    engine: str = "python"

    def column(self, prefix: str) -> Array:
        """All columns ``prefix_1..prefix_m`` (or the single column ``prefix``), shape (samples, k)."""
        return columns_of(self.columns, self.data, prefix)


def simulate(values: Mapping[str, Any], mode: str, duration: float, engine: str = "python",
             progress: Callable[[float], None] | None = None) -> SimResult:
    """Run the closed loop for ``duration`` seconds.

    Parameters
    ----------
    values : mapping
        Validated parameters (:func:`dobc_ros.core.config.validate`).
    mode : {"continuous", "sampled"}
    duration : float
        Simulated time [s].
    engine : {"python", "numba"}
        ``numba`` (sampled mode only) runs the loop compiled where :mod:`dobc_ros.core.compiled`
        covers it and in Python from where it hands over (the result says which in ``engine``).
    progress : callable, optional
        ``progress(t)`` with the simulated time [s], called every few hundred samples (and once
        after the compiled part); for a progress bar, it does not change the run.

    Raises
    ------
    ConfigError
        ``engine="numba"`` in continuous mode or without numba installed.

    Returns
    -------
    SimResult
        Rows up to the last finite sample; ``divergence`` set if it stopped early.
    """
    if mode not in MODES:
        raise ValueError(f"mode must be one of {MODES}")
    if engine not in ENGINES:
        raise ValueError(f"engine must be one of {ENGINES}")
    if engine == "numba":
        from . import compiled

        if mode != "sampled":
            raise ConfigError("engine numba runs the sampled mode only")
        if not compiled.available():
            raise ConfigError("engine numba needs numba (pip install numba, or the 'fast' extra)")
    n, m = int(values["n"]), int(values["m"])
    T = period(values)
    steps = int(round(duration / T))
    loop = SampledLoop(values)
    stepper, obs, ctrl, ref = loop.stepper, loop.obs, loop.ctrl, loop.ref
    x = loop.x0
    labels = loop.labels
    rows: list[list[float]] = []
    divergence: DivergenceError | None = None
    width = len(csv_columns(n, m))
    head: Array = np.empty((0, width))
    used = engine
    k0 = 0
    if engine == "numba":
        why = compiled.unsupported(stepper, obs, ctrl, ref)
        if why is None:
            head, k0, x = compiled.run(steps, T, x, stepper, obs, ctrl, ref)
            used = "numba" if k0 > steps else f"numba to sample {k0}, then python"
            if progress is not None:
                progress(min(k0, steps) * T)
        else:
            used = f"python (numba does not cover {why})"
    try:
        with np.errstate(all="ignore"):  # divergence is detected and reported, not warned about
            if mode == "sampled":
                if k0 <= steps:
                    loop.run(rows, steps, k0, x, progress)
            else:
                _run_continuous(rows, steps, T, n, x, stepper, obs, ctrl, ref, labels, progress)
    except DivergenceError as exc:
        divergence = exc
    data = np.array(rows).reshape(len(rows), width)
    return SimResult(csv_columns(n, m), np.concatenate((head, data)) if len(head) else data, divergence, dict(values), used)


def _law(ctrl: AdaptiveFuzzyController, t: float, x: Array, Yd: Array, dhat: Array, W: Array | None = None) -> ControlOutput:
    try:
        return ctrl.law(x, Yd, dhat, W)
    except SingularGainError as exc:
        raise DivergenceError(t, str(exc)) from None


def _run_continuous(rows: list[list[float]], steps: int, T: float, n: int, x: Array, stepper: PlantStepper,
                    obs: DisturbanceObserver, ctrl: AdaptiveFuzzyController, ref: Any, labels: list[str],
                    progress: Callable[[float], None] | None = None) -> None:
    N, m = x.size, obs.m
    r = ctrl.W.shape[0]

    def unpack(s: Array) -> tuple[Array, Array, Array]:
        return s[:N], s[N:N + m], s[N + m:].reshape(r, m)

    def rhs(t: float, s: Array) -> Array:
        xs, zhat, W = unpack(s)
        Yd = ref(t, n)
        out = _law(ctrl, t, xs, Yd, obs.estimate(xs, zhat), W)
        u = stepper.apply(out.v)
        drive = drive_signal(obs.drive, out.ur, out.v, u)
        known = W.T @ out.phi if obs.fuzzy_drive else None  # beyond the paper: no double counting (docs/BEYOND_THE_PAPER.md)
        return np.concatenate((stepper.plant.dynamics(t, xs, u), obs.rate(zhat, xs, drive, known),
                               ctrl.weight_rate(W, out).ravel()))

    s = np.concatenate((x, obs.zhat, ctrl.W.ravel()))
    h = stepper.step
    for k in range(steps + 1):
        t = k * T
        xs, zhat, W = unpack(s)
        Yd = ref(t, n)
        dhat = obs.estimate(xs, zhat)
        out = _law(ctrl, t, xs, Yd, dhat, W)
        row = sample_row(t, xs, Yd, out, stepper.apply(out.v), dhat, W)
        if not finite(row):
            raise DivergenceError(t, "non-finite control signal")
        rows.append(row)
        if k == steps:
            break
        for i in range(stepper.substeps):
            s = rk4_step(rhs, t + i * h, s, h)
        stepper.check(t + T, s[:N], labels)
        if not np.all(np.isfinite(s)):
            raise DivergenceError(t + T, "non-finite observer or weight state")
        if progress is not None and k % PROGRESS_EVERY == 0:
            progress(t)
    obs.zhat, ctrl.W = unpack(s)[1].copy(), unpack(s)[2].copy()
