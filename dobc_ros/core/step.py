"""The per-sample step functions shared by the simulator and the ROS nodes.

One control sample ``k`` at ``t_k = k T`` runs, in this order:

1. reference:  ``Yd_k = y_d^(0..n)(t_k)``                         (reference_generator)
2. observer:   ``Dhat_k = zhat_k + K x_n,k``                       (disturbance_observer)
3. controller: ``u_r,k, v_k`` from ``x_k, Yd_k, Dhat_k, W_k``;
               ``W_{k+1}`` by the exact ZOH of eq. (51)            (adaptive_fuzzy_controller)
4. plant:      ``u_k = sat(v_k)`` held; ``x_{k+1}`` by RK4 substeps (plant_simulator)
5. observer:   on ``x_{k+1}``: ``zhat_{k+1}`` from ``x_k, x_{k+1}, u_r,k``
               (:meth:`DisturbanceObserver.update`)                 (disturbance_observer)

:class:`dobc_ros.core.sampled.SampledLoop` composes these into one sample
(``dobc-sim --mode sampled``, the tests); the nodes call the same methods on the
values carried by their messages, so the two cannot drift apart.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .errors import DivergenceError
from .integrate import rk4_floats, rk4_step
from .plants import Plant
from .saturation import saturate

Array = NDArray[np.float64]


class PlantStepper:
    """The true plant behind its actuator: ZOH input, RK4 substeps, divergence check.

    Parameters
    ----------
    plant : Plant
    lower, upper : ndarray, shape (m,)
        Saturation band, eq. (40).
    step : float
        RK4 step ``H`` [s].
    substeps : int
        ``T / H``.
    bound : float
        Divergence bound on ``max |x_i|``.
    """

    def __init__(self, plant: Plant, lower: Array, upper: Array, step: float, substeps: int, bound: float) -> None:
        self.plant = plant
        self.lower = np.asarray(lower, dtype=float)
        self.upper = np.asarray(upper, dtype=float)
        self.step = float(step)
        self.substeps = int(substeps)
        self.bound = float(bound)
        #: the plant's float form and the RK4 step made from it (:func:`~dobc_ros.core.integrate.rk4_floats`)
        self._float_step: tuple[Any, Any] = (None, None)

    def set_limits(self, lower: Array, upper: Array) -> None:
        """Change the actuator band (the "unknown actuator" case); applies from the next sample."""
        self.lower = np.asarray(lower, dtype=float)
        self.upper = np.asarray(upper, dtype=float)

    def apply(self, v: Array) -> Array:
        """Applied input ``u = sat(v)``, eq. (40)."""
        return saturate(v, self.lower, self.upper)

    def advance(self, t: float, x: Array, u: Array) -> Array:
        """Integrate from ``t`` over one period with ``u`` held; returns ``x(t + T)``.

        With a plant that offers a float form (:attr:`~dobc_ros.core.plants.Plant.dynamics_floats`)
        the RK4 stages run on Python floats (:func:`~dobc_ros.core.integrate.rk4_floats`,
        the same arithmetic as :func:`~dobc_ros.core.integrate.rk4_step`, and the function the
        compiled loop compiles); if that raises (``math`` overflow), the period is repeated with
        the array path.
        """
        h = self.step
        plant = self.plant
        fast = plant.dynamics_floats
        if fast is not None:
            if self._float_step[0] is not fast:
                self._float_step = (fast, rk4_floats(fast))
            step = self._float_step[1]
            try:
                xs = np.asarray(x, dtype=float).tolist()
                us, p = np.asarray(u, dtype=float).tolist(), plant.dynamics_params
                for i in range(self.substeps):
                    xs = step(t + i * h, xs, us, p, h)
                return np.array(xs)
            except (OverflowError, ValueError):
                pass  # the array path below returns the inf/nan that the divergence check reports
        f = plant.dynamics
        for i in range(self.substeps):
            x = rk4_step(f, t + i * h, x, h, u)
        return x

    def check(self, t: float, x: Array, labels: list[str]) -> None:
        """Raise DivergenceError if ``x`` is non-finite or beyond the bound."""
        # the common case without a numpy call: sum |x_i| >= max |x_i| (also in floating point), and
        # NaN or inf make the sum fail the comparison
        if sum(map(abs, x.tolist() if isinstance(x, np.ndarray) else list(x))) <= self.bound:
            return
        top = np.abs(x).max()
        if top <= self.bound and top != np.inf:  # NaN fails the comparison
            return
        bad = ~np.isfinite(x)
        if bad.any():
            raise DivergenceError(t, f"non-finite state {labels[int(np.argmax(bad))]}")
        big = np.abs(x) > self.bound
        if big.any():
            i = int(np.argmax(big))
            raise DivergenceError(t, f"|{labels[i]}| = {abs(x[i]):.4g} exceeds divergence_bound {self.bound:g}")


def build_plant_stepper(values: Mapping[str, Any], plant: Plant) -> PlantStepper:
    """PlantStepper from parameters; a plant with its own integrator (``make_stepper``, e.g. MuJoCo) makes its own."""
    own = getattr(plant, "make_stepper", None)
    if own is not None:
        stepper: PlantStepper = own(values)
        return stepper
    T = 1.0 / float(values["control_rate"])
    H = float(values["integration_step"])
    return PlantStepper(plant, np.asarray(values["saturation_lower"]), np.asarray(values["saturation_upper"]),
                        H, int(round(T / H)), float(values["divergence_bound"]))


from .labels import state_labels  # noqa: E402,F401  (re-exported: the labels live in core/labels.py)
