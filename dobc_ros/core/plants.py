"""Plant models of the class eq. (3).

A plant of order ``n`` with ``m`` outputs has the state
``x = [x_1; ...; x_n]`` (flat, shape ``(n*m,)``) with ``x_i`` the ``(i-1)``-th
derivative of the output ``y = x_1``, and

    x_i' = x_{i+1}                                  (i = 1..n-1)
    x_n' = F(x) + G(x) u + dF(x) + d(x, t)

``F`` and ``G`` are known to the controller; ``dF`` (model uncertainty) and
``d`` (external disturbance) are not. Every plant implements the four terms and
``dynamics(t, x, u)``, python-control's ``f(t, x, u)`` habit. Nothing outside this
module hard-wires ``n``, ``m``, ``F`` or ``G``.
"""

from __future__ import annotations

from collections.abc import Callable
from importlib.metadata import entry_points
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .errors import ConfigError

Array = NDArray[np.float64]


class Plant:
    """Base class of eq. (3) plants.

    Subclasses set ``n`` and ``m`` and implement :meth:`F`, :meth:`G`,
    :meth:`delta_F` and :meth:`d`.

    Parameters
    ----------
    uncertainty_gain : float
        Multiplies ``dF`` (1 = the model as written, 0 = no uncertainty).
    disturbance_gain : float
        Multiplies ``d`` (1 = as written, 0 = no disturbance).
    """

    name = "plant"
    n: int = 0
    m: int = 0

    def __init__(self, uncertainty_gain: float = 1.0, disturbance_gain: float = 1.0) -> None:
        self.uncertainty_gain = float(uncertainty_gain)
        self.disturbance_gain = float(disturbance_gain)

    def F(self, x: Array) -> Array:
        """Known drift ``F(x)``, shape (m,)."""
        raise NotImplementedError

    def G(self, x: Array) -> Array:
        """Known input gain ``G(x)``, shape (m, m); may be singular."""
        raise NotImplementedError

    def delta_F(self, x: Array) -> Array:
        """Unknown model uncertainty ``dF(x)`` (unscaled), shape (m,)."""
        return np.zeros(self.m)

    def d(self, x: Array, t: float) -> Array:
        """Unknown external disturbance ``d(x, t)`` (unscaled), shape (m,)."""
        return np.zeros(self.m)

    def true_lumped(self, x: Array, t: float) -> Array:
        """``gain_dF * dF(x) + gain_d * d(x, t)``, shape (m,): what the observer should find."""
        return self.uncertainty_gain * self.delta_F(x) + self.disturbance_gain * self.d(x, t)

    def dynamics(self, t: float, x: Array, u: Array) -> Array:
        """State derivative of eq. (3), shape (n*m,), for applied input ``u`` (m,)."""
        m = self.m
        dx = np.empty_like(x)
        dx[:-m] = x[m:]
        dx[-m:] = self.F(x) + self.G(x) @ u + self.true_lumped(x, t)
        return dx


class Chen2014Plant(Plant):
    """The Section 6 example, eq. (52): ``n = 2``, ``m = 2``.

    State ``x = [x11, x12, x21, x22]``; ``y = [x11, x12]``, ``y' = [x21, x22]``.
    ``G(x)`` is singular on a set of states (e.g. ``x12 x22 = 0`` with
    ``x11 x22 = 0`` gives a zero first column).
    """

    name = "chen2014_eq52"
    n = 2
    m = 2

    def F(self, x: Array) -> Array:
        x11, x12, x21, x22 = x
        return np.array([
            (1.0 + x11**2) * x21 + x12 * np.exp(-0.5 * x22),
            np.sin(x11 * x22) + x21 * x12**2,
        ])

    def G(self, x: Array) -> Array:
        x11, x12, x21, x22 = x
        return np.array([
            [-1.0 + np.cos(x12 * x22) + np.sin(x11 * x22), 1.0],
            [1.0 - np.exp(x12 * x22), 1.0 - x12 * x22 * np.exp(-x11 * x21)],
        ])

    def delta_F(self, x: Array) -> Array:
        x11, x12, x21, x22 = x
        return np.array([
            0.2 * np.sin(0.1 * x11 * x21) + 0.3 * np.sin(0.2 * x12 * x22),
            0.2 * np.sin(0.1 * x12 * x21) + 0.3 * np.sin(0.2 * x11 * x22),
        ])

    def d(self, x: Array, t: float) -> Array:
        x11, x12, x21, x22 = x
        return np.array([
            0.2 * np.sin(0.5 * x11 * x22) + 0.3 * np.sin(0.2 * np.sqrt(t) * x12 * x21),
            0.3 * np.sin(0.25 * x12 * x21) + 0.2 * np.sin(0.2 * np.sqrt(t + 1.0) * x11 * x22),
        ])


BUILTIN_PLANTS: dict[str, Callable[..., Plant]] = {
    Chen2014Plant.name: Chen2014Plant,
}

ENTRY_POINT_GROUP = "dobc_ros.plants"


def available_plants() -> dict[str, Callable[..., Plant]]:
    """Built-in plants plus those registered under the ``dobc_ros.plants`` entry point."""
    found: dict[str, Callable[..., Plant]] = dict(BUILTIN_PLANTS)
    for ep in entry_points(group=ENTRY_POINT_GROUP):
        if ep.name not in found:
            found[ep.name] = ep.load()
    return found


def make_plant(name: str, n: int, m: int, **kwargs: Any) -> Plant:
    """Build the plant called ``name`` and check it has the configured orders.

    Raises
    ------
    ConfigError
        Unknown name, or the plant's ``n``/``m`` differ from the configured ones.
    """
    plants = available_plants()
    if name not in plants:
        raise ConfigError(f"unknown plant {name!r}; available: {', '.join(sorted(plants))}")
    plant = plants[name](**kwargs)
    if (plant.n, plant.m) != (n, m):
        raise ConfigError(f"plant {name!r} has n={plant.n}, m={plant.m} but the parameters say n={n}, m={m}")
    return plant
