"""A library plant's eq. (3) right-hand side as a CasADi function.

There is no second copy of the plant's formulas: the plant's own numpy methods
(``F`` / ``G`` -- or their ``F_array`` / ``G_array`` versions where a plant has
fast ``math`` paths, which cannot take symbols --, ``true_lumped`` with
``delta_F``, ``delta_G`` and ``d``) are evaluated on object arrays of CasADi
symbols, composed as :meth:`dobc_ros.core.plants.Plant.dynamics` composes them:

    x' = [x_2; ...; x_n; F(x) + G(x) u + c_dF (dF(x) + dG(x) u) + c_d d(x, s t)]

with ``c_dF = uncertainty_gain``, ``c_d = disturbance_gain`` and
``s = disturbance_frequency_scale`` applied by ``true_lumped`` exactly as in the
simulator. :func:`check_against_plant` compares the result with
``plant.dynamics`` (the path the simulator integrates) at random states; a plant
whose methods do not evaluate symbolically (``math`` on a symbol gives ``nan``)
fails that check and is refused.
"""

from __future__ import annotations

from types import ModuleType
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..core.errors import ConfigError
from ..core.plants import Plant

Array = NDArray[np.float64]

MISSING_CASADI = "the bound needs casadi: pip install 'dobc_ros[analysis]' (or pip install casadi)"


class MissingExtraError(ImportError):
    """An optional extra (here casadi) is not installed."""


def require_casadi() -> ModuleType:
    """Import casadi lazily; raise :class:`MissingExtraError` with a one-line hint if it is missing."""
    try:
        import casadi
    except ImportError:
        raise MissingExtraError(MISSING_CASADI) from None
    try:  # numpy ufuncs on SX keep casadi's legacy behaviour (result type follows input), without the notice
        casadi.GlobalOptions.setNumpyMode(-1)
    except AttributeError:
        pass
    return casadi


def _term(plant: Plant, name: str) -> Any:
    """``plant.<name>_array`` if the plant has one (its numpy version), else ``plant.<name>``."""
    return getattr(plant, f"{name}_array", getattr(plant, name))


def symbolic_dynamics(plant: Plant) -> Any:
    """``f(x, u, t) -> x'`` of eq. (3) as a ``casadi.Function`` (SX), from the plant's own methods.

    Parameters
    ----------
    plant : Plant
        A built plant (its gains and disturbance time scale are used as set).

    Returns
    -------
    casadi.Function
        Inputs ``x`` (n*m,), ``u`` (m,), ``t`` (scalar, s); output ``x'`` (n*m,).
    """
    ca = require_casadi()
    n, m = plant.n, plant.m
    xs, us, ts = ca.SX.sym("x", n * m), ca.SX.sym("u", m), ca.SX.sym("t")
    x = np.array([xs[i] for i in range(n * m)], dtype=object)
    u = np.array([us[i] for i in range(m)], dtype=object)
    F = _term(plant, "F")(x)
    G = _term(plant, "G")(x)
    accel = F + G @ u + plant.true_lumped(x, ts, u)
    out = [xs[i] for i in range(m, n * m)] + [accel[i] for i in range(m)]
    return ca.Function("eq3_dynamics", [xs, us, ts], [ca.vertcat(*out)], ["x", "u", "t"], ["xdot"])


def check_against_plant(plant: Plant, f: Any, centre: Array, spread: float = 1.0, count: int = 50,
                        seed: int = 0) -> float:
    """Largest ``|f(x, u, t) - plant.dynamics(t, x, u)|`` over random ``(x, u, t)``.

    Parameters
    ----------
    plant : Plant
    f : casadi.Function
        From :func:`symbolic_dynamics`.
    centre : ndarray, shape (n*m,)
        States are drawn uniformly in ``centre +- spread``.
    spread : float
        Half-width of the state box.
    count : int
        Number of random points.
    seed : int
        RNG seed.

    Returns
    -------
    float
        The largest absolute difference over all points and components.
    """
    rng = np.random.default_rng(seed)
    worst = 0.0
    for _ in range(count):
        x = centre + rng.uniform(-spread, spread, centre.size)
        u = rng.uniform(-3.0, 3.0, plant.m)
        t = float(rng.uniform(0.0, 30.0))
        sym = np.asarray(f(x, u, t), dtype=float).ravel()
        ref = plant.dynamics(t, x, u)
        worst = max(worst, float(np.max(np.abs(sym - ref))))
    return worst


def checked_dynamics(plant: Plant, centre: Array, tolerance: float = 1e-9) -> Any:
    """:func:`symbolic_dynamics`, refused (:class:`ConfigError`) if it disagrees with the plant beyond ``tolerance``."""
    f = symbolic_dynamics(plant)
    worst = check_against_plant(plant, f, np.asarray(centre, dtype=float))
    if not worst <= tolerance:
        raise ConfigError(f"plant {plant.name!r} does not evaluate symbolically (largest difference {worst:.3g} "
                          f"against plant.dynamics); the bound supports plants whose F/G/dF/dG/d use numpy operations")
    return f
