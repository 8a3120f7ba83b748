"""One control sample of the suite as an object: an output and an update function over a params mapping.

In python-control's terms (``outfcn(t, x, u, params)``, ``updfcn(t, x, u, params)``)
a sample ``k`` of the sampled closed loop is

* :meth:`SampledLoop.output` ``(k, x_k)``: the reference ``Yd_k``, the estimate
  ``Dhat_k`` (eq. 47), the control law (eqs. 28-31, 41, 48) and the applied input
  ``u_k = sat(v_k)`` (eq. 40), as a :class:`Sample`;
* :meth:`SampledLoop.update` ``(sample)``: ``W_{k+1}`` (eq. 51, exact ZOH),
  ``x_{k+1}`` (RK4 under the held ``u_k``), the divergence check, and
  ``zhat_{k+1}`` (eqs. 46-47, exact ZOH), returning ``x_{k+1}``;

with the observer's ``zhat`` and the controller's ``W`` held by the objects
they belong to, and the parameters in :attr:`SampledLoop.params` (changed during
a run by :meth:`SampledLoop.set_params`, which the nodes' parameter changes do
through the same ``apply_*_changes`` functions).

The steps are the methods the four nodes call on their messages
(:class:`~dobc_ros.core.step.PlantStepper`, :class:`~dobc_ros.core.observer.DisturbanceObserver`,
:class:`~dobc_ros.core.controller.AdaptiveFuzzyController`, the reference), in the
order of :mod:`dobc_ros.core.step`: ``dobc-sim --mode sampled``
(:func:`dobc_ros.core.simulate.simulate`), the tests and the nodes run the same
code. :mod:`dobc_ros.core.compiled` is this sample compiled (numba) for the
configurations it covers, built from the same scalar functions.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

from .build import build_controller, build_observer, build_plant, build_reference, controller_gains, observer_gain, period
from .config import SCHEMA, validate
from .controller import AdaptiveFuzzyController, ControlOutput
from .errors import ConfigError, DivergenceError, SingularGainError
from .labels import state_labels
from .observer import DisturbanceObserver, drive_signal
from .step import PlantStepper, build_plant_stepper

Array = NDArray[np.float64]

#: samples of the reference evaluated at once (references with a ``table`` method)
REFERENCE_BLOCK = 1000
#: samples between two calls of a run's ``progress`` callback
PROGRESS_EVERY = 500

#: controller parameters that :func:`apply_controller_changes` installs with ``set_gains``
GAIN_PARAMS = ("k", "gamma", "beta", "adaptation_gain", "delta")


class Sample(NamedTuple):
    """The signals of control sample ``k`` (:meth:`SampledLoop.output`).

    Attributes
    ----------
    k : int
        Sample index; ``t = k T``.
    t : float
        Time [s].
    x : ndarray, shape (n*m,)
        Measured state ``x_k``.
    Yd : ndarray, shape (n+1, m)
        ``y_d^(0..n)(t_k)``.
    dhat : ndarray, shape (m,)
        ``Dhat_k``, eq. (47).
    out : ControlOutput
        ``u_r``, ``v``, error signals and the fuzzy basis (eqs. 28-31, 41, 48).
    u : ndarray, shape (m,)
        Applied input ``sat(v_k)``, eq. (40).
    """

    k: int
    t: float
    x: Array
    Yd: Array
    dhat: Array
    out: ControlOutput
    u: Array


def apply_controller_changes(ctrl: AdaptiveFuzzyController, values: Mapping[str, Any], changed: Iterable[str]) -> None:
    """Install the changed controller parameters from ``values`` (they apply from the next law on; ``W`` is kept)."""
    changed = set(changed)
    if changed & set(GAIN_PARAMS):
        ctrl.set_gains(controller_gains(values))
    if "use_observer" in changed:
        ctrl.use_observer = bool(values["use_observer"])


def apply_plant_changes(stepper: PlantStepper, values: Mapping[str, Any], changed: Iterable[str]) -> None:
    """Install the changed plant parameters: the actuator band, the uncertainty / disturbance gains, the bound."""
    changed = set(changed)
    if changed & {"saturation_lower", "saturation_upper"}:
        stepper.set_limits(np.asarray(values["saturation_lower"]), np.asarray(values["saturation_upper"]))
    if changed & {"uncertainty_gain", "disturbance_gain"}:
        stepper.plant.uncertainty_gain = float(values["uncertainty_gain"])
        stepper.plant.disturbance_gain = float(values["disturbance_gain"])
    if "divergence_bound" in changed:
        stepper.bound = float(values["divergence_bound"])


def apply_observer_changes(obs: DisturbanceObserver, values: Mapping[str, Any], changed: Iterable[str], x: Array) -> None:
    """Install a changed observer gain at the state ``x``, keeping ``Dhat`` continuous."""
    if "observer_gain" in set(changed):
        obs.set_gain(observer_gain(values), x)


class SampledLoop:
    """The sampled closed loop of one parameter set, one control period per :meth:`output` / :meth:`update` pair.

    Parameters
    ----------
    values : mapping
        Validated parameters (:func:`dobc_ros.core.config.validate`).

    Attributes
    ----------
    params : dict
        The parameters in force.
    stepper, obs, ctrl, ref
        The plant behind its actuator, the observer, the controller and the reference, as
        :mod:`dobc_ros.core.build` makes them for the nodes.
    x0 : ndarray, shape (n*m,)
        ``initial_state``.
    """

    def __init__(self, values: Mapping[str, Any]) -> None:
        self.params = dict(values)
        self.n, self.m = int(values["n"]), int(values["m"])
        self.T = period(values)
        self.stepper = build_plant_stepper(values, build_plant(values))
        self.obs = build_observer(values)
        self.ctrl = build_controller(values)
        self.ref = build_reference(values)
        self.x0 = np.asarray(values["initial_state"], dtype=float).copy()
        self.labels = state_labels(self.n, self.m)
        self._table = getattr(self.ref, "table", None)  # a reference that can be evaluated on the time grid in blocks
        self._block: Array = np.empty(0)
        self._block_start = -1
        # the per-sample calls, bound once (the objects stay the same for the whole run; set_params changes them
        # in place): a sample costs ~40 us in Python, of which attribute look-ups would otherwise be ~1 us
        self._estimate, self._law, self._apply = self.obs.estimate, self.ctrl.law, self.stepper.apply
        self._update_weights, self._advance, self._check = self.ctrl.update_weights, self.stepper.advance, self.stepper.check
        self._update_observer = self.obs.update

    def reference(self, k: int) -> Array:
        """``Yd_k = y_d^(0..n)(k T)``, shape (n+1, m): from a block of :data:`REFERENCE_BLOCK` samples when the
        reference has a ``table`` (the values of a single evaluation, bit for bit), else one evaluation."""
        if self._table is None:
            return np.asarray(self.ref(k * self.T, self.n))
        j = k % REFERENCE_BLOCK
        start = k - j
        if start != self._block_start:
            self._block = self._table(np.arange(start, start + REFERENCE_BLOCK) * self.T, self.n)
            self._block_start = start
        return self._block[j]

    def output(self, k: int, x: Array) -> Sample:
        """The signals of sample ``k`` at the measured state ``x_k``; changes no state.

        Raises
        ------
        DivergenceError
            The Section 4 law meets a singular ``G(x)``.
        """
        t = k * self.T
        j = k % REFERENCE_BLOCK
        Yd = self._block[j] if k - j == self._block_start else self.reference(k)
        dhat = self._estimate(x)
        try:
            out = self._law(x, Yd, dhat)
        except SingularGainError as exc:
            raise DivergenceError(t, str(exc)) from None
        return Sample(k, t, x, Yd, dhat, out, self._apply(out.v))

    def update(self, sample: Sample) -> Array:
        """Advance one control period from ``sample``: ``W_{k+1}``, ``x_{k+1}`` (checked), ``zhat_{k+1}``.

        Returns
        -------
        ndarray, shape (n*m,)
            ``x_{k+1}``.

        Raises
        ------
        DivergenceError
            ``x_{k+1}`` is non-finite or beyond ``divergence_bound``.
        """
        _, t, x, _, _, out, u = sample
        W = self.ctrl.W  # W_k (update_weights replaces it)
        self._update_weights(out)
        x_next = self._advance(t, x, u)
        self._check(t + self.T, x_next, self.labels)
        obs = self.obs
        drive = out.ur if obs.drive == "virtual_control" else drive_signal(obs.drive, out.ur, out.v, u)
        if obs.fuzzy_drive:  # beyond the paper: no double counting of W^T phi (docs/BEYOND_THE_PAPER.md)
            self._update_observer(x, x_next, drive, 1, W.T @ out.phi)
        else:
            self._update_observer(x, x_next, drive)
        return x_next

    def set_params(self, changes: Mapping[str, Any], x: Array) -> None:
        """Change parameters during a run at the state ``x`` (from the next :meth:`output` on), as the nodes do.

        Raises
        ------
        ConfigError
            An unknown or read-only (structural) parameter, or a value :func:`~dobc_ros.core.config.validate`
            refuses; nothing is changed then.
        """
        for name in changes:
            spec = SCHEMA.get(name)
            if spec is None or spec.read_only:
                raise ConfigError(f"{name} is {'unknown' if spec is None else 'read-only (structural)'}; "
                                  "it cannot change during a run")
        values, _ = validate({**self.params, **changes})
        self.params = values
        apply_controller_changes(self.ctrl, values, changes)
        apply_plant_changes(self.stepper, values, changes)
        apply_observer_changes(self.obs, values, changes, x)

    def row(self, s: Sample) -> list[float]:
        """One CSV row of :func:`dobc_ros.core.simulate.csv_columns` as Python floats (``|W|_F`` as
        ``np.linalg.norm``)."""
        return sample_row(s.t, s.x, s.Yd, s.out, s.u, s.dhat, self.ctrl.W)

    def run(self, rows: list[list[float]], steps: int, k0: int = 0, x: Array | None = None,
            progress: Callable[[float], None] | None = None) -> None:
        """Append the rows of samples ``k0..steps`` to ``rows`` (from ``x``, default ``x0``).

        ``progress(t)``, if given, is called with the simulated time [s] every
        :data:`PROGRESS_EVERY` samples (a progress bar; it cannot change the run).

        Raises
        ------
        DivergenceError
            At the first non-finite row or diverged state (the rows before it are in ``rows``).
        """
        x = self.x0 if x is None else x
        output, update, append, ctrl = self.output, self.update, rows.append, self.ctrl
        for k in range(k0, steps + 1):
            s = output(k, x)
            r = sample_row(s.t, x, s.Yd, s.out, s.u, s.dhat, ctrl.W)
            if not finite(r):
                raise DivergenceError(s.t, "non-finite control signal")
            append(r)
            if k < steps:
                x = update(s)
            if progress is not None and k % PROGRESS_EVERY == 0:
                progress(s.t)


def sample_row(t: float, x: Array, Yd: Array, out: ControlOutput, u: Array, dhat: Array, W: Array) -> list[float]:
    """One CSV row as Python floats: ``t, x.., yd_j, e_j, v_j, u_j, ur_j, dhat_j, |W|_F`` (``|W|_F`` as
    ``np.linalg.norm``)."""
    w = W.ravel()
    return [t, *x.tolist(), *Yd[0].tolist(), *out.signals.E[0].tolist(), *out.v.tolist(), *u.tolist(),
            *out.ur.tolist(), *dhat.tolist(), math.sqrt(w.dot(w))]


def finite(row: list[float]) -> bool:
    """Whether every value of ``row`` is finite (one ``sum`` in the common case)."""
    return math.isfinite(sum(row)) or all(map(math.isfinite, row))
