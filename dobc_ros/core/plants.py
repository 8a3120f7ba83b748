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

A plant whose true input gain differs from the model's (e.g. a manipulator with
a mass error, whose true ``M^-1`` is not the model's) also implements
``dG(x)``: the true plant is then ``x_n' = F + (G + dG) u + dF + d``. The
Section 5 observer lumps ``dG u`` into the compound disturbance like every other
unknown term (eq. 44); eq. (3) is the case ``dG = 0``, the default.

Plants are found by name (:func:`make_plant`): the built-in ones
(:data:`BUILTIN_PLANTS`, filled by this module and :mod:`.plant_library`) and
any class registered under the entry-point group ``dobc_ros.plants``
(docs/PLANTS.md shows a complete plug-in).
"""

from __future__ import annotations

import builtins
import math
import types
from collections.abc import Callable, Sequence
from importlib.metadata import entry_points
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .errors import ConfigError

Array = NDArray[np.float64]

#: plant-specific parameters every plant accepts, with the value that means "not used"
PLANT_PARAMETER_NEUTRAL = {"model_error": 0.0, "gain_determinant": 1.0}


class Plant:
    """Base class of eq. (3) plants.

    Subclasses set ``n`` and ``m`` and implement :meth:`F`, :meth:`G`,
    :meth:`delta_F` and :meth:`d` (and :meth:`delta_G` if the true input gain
    differs from ``G``). A subclass that defines ``__init__`` must accept
    ``**kwargs`` and pass them on to ``super().__init__``.

    Whether a subclass overrides :meth:`delta_G` is decided once per class
    (:attr:`has_delta_G`): an eq. (3) plant (no ``dG``) skips the ``dG(x) u``
    product and its zero matrix in every :meth:`dynamics` call.

    A plant with ``n * m = 4`` states may also offer its *float form*: set
    :attr:`dynamics_floats` to a function ``f(t, x, u, p) -> tuple`` computing
    :meth:`dynamics` on floats (``x`` 4 floats, ``u`` ``m`` floats, ``p`` the
    tuple :attr:`dynamics_params`) with the same arithmetic, written with
    :mod:`math` on scalars only, so that it runs as Python and compiles with numba
    unchanged (:mod:`dobc_ros.core.compiled`). :class:`dobc_ros.core.step.PlantStepper`
    then runs RK4 on floats (:func:`~dobc_ros.core.integrate.rk4_floats`). It
    may raise ``OverflowError``/``ValueError`` (``math.exp`` overflow,
    ``math.sin(inf)``), in which case the stepper repeats the period with the
    array path, whose ``inf``/``nan`` the divergence check then reports;
    :func:`numpy_version` gives that array path from the same source.

    Parameters
    ----------
    uncertainty_gain : float
        Multiplies ``dF`` and ``dG`` (1 = the model as written, 0 = no uncertainty).
    disturbance_gain : float
        Multiplies ``d`` (1 = as written, 0 = no disturbance).
    disturbance_frequency_scale : float
        Time scale ``s`` of the disturbance: the true plant sees ``d(x, s t)``, so
        every sinusoid of ``t`` in ``d`` has its frequency multiplied by ``s``.
    model_error : float
        Relative parametric error of the true plant against the model, for plants
        listing ``"model_error"`` in :attr:`uses` (its meaning is the plant's).
    gain_determinant : float
        ``det G`` level for plants listing ``"gain_determinant"`` in :attr:`uses`.

    Raises
    ------
    ConfigError
        A plant-specific parameter is set away from its neutral value
        (:data:`PLANT_PARAMETER_NEUTRAL`) on a plant that does not use it.
    """

    name = "plant"
    n: int = 0
    m: int = 0
    #: the plant-specific parameters (keys of :data:`PLANT_PARAMETER_NEUTRAL`) this plant uses
    uses: tuple[str, ...] = ()
    #: whether the class overrides :meth:`delta_G` (set per class by ``__init_subclass__``)
    has_delta_G: bool = False
    #: optional float form of :meth:`dynamics`, ``f(t, x, u, p) -> tuple`` (see the class notes); ``None``: none
    dynamics_floats: Callable[..., tuple[float, ...]] | None = None

    @property
    def dynamics_params(self) -> tuple[float, ...]:
        """The ``p`` of :attr:`dynamics_floats`: ``(uncertainty_gain, disturbance_gain, disturbance_frequency_scale)``,
        read at each call (a node may change the gains during a run)."""
        return (self.uncertainty_gain, self.disturbance_gain, self.disturbance_frequency_scale)

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        cls.has_delta_G = cls.delta_G is not Plant.delta_G

    def __init__(self, uncertainty_gain: float = 1.0, disturbance_gain: float = 1.0,
                 disturbance_frequency_scale: float = 1.0, model_error: float = 0.0,
                 gain_determinant: float = 1.0) -> None:
        self.uncertainty_gain = float(uncertainty_gain)
        self.disturbance_gain = float(disturbance_gain)
        self.disturbance_frequency_scale = float(disturbance_frequency_scale)
        self.model_error = float(model_error)
        self.gain_determinant = float(gain_determinant)
        for pname, neutral in PLANT_PARAMETER_NEUTRAL.items():
            if pname not in self.uses and getattr(self, pname) != neutral:
                users = ", ".join(sorted(k for k, c in BUILTIN_PLANTS.items() if pname in getattr(c, "uses", ()))) or "none"
                raise ConfigError(f"plant {self.name!r} has no parameter {pname} (leave it at {neutral:g}); "
                                  f"built-in plants that use it: {users}")

    def F(self, x: Array) -> Array:
        """Known drift ``F(x)``, shape (m,)."""
        raise NotImplementedError

    def G(self, x: Array) -> Array:
        """Known input gain ``G(x)``, shape (m, m); may be singular."""
        raise NotImplementedError

    def delta_F(self, x: Array) -> Array:
        """Unknown model uncertainty ``dF(x)`` (unscaled), shape (m,)."""
        return np.zeros(self.m)

    def delta_G(self, x: Array) -> Array:
        """Unknown input-gain error ``dG(x)`` (unscaled), shape (m, m); zero in eq. (3)."""
        return np.zeros((self.m, self.m))

    def d(self, x: Array, t: float) -> Array:
        """Unknown external disturbance ``d(x, t)`` (unscaled), shape (m,)."""
        return np.zeros(self.m)

    def true_lumped(self, x: Array, t: float, u: Array | None = None) -> Array:
        """What the observer should find, shape (m,).

        ``gain_dF (dF(x) + dG(x) u) + gain_d d(x, s t)``; the ``dG u`` term is
        included only when the applied input ``u`` (m,) is given.
        """
        unc = self.delta_F(x)
        if u is not None and self.has_delta_G:  # dG = 0 (eq. 3): no zero matrix, no product
            unc = unc + self.delta_G(x) @ u
        return self.uncertainty_gain * unc + self.disturbance_gain * self.d(x, self.disturbance_frequency_scale * t)

    def dynamics(self, t: float, x: Array, u: Array) -> Array:
        """State derivative of eq. (3), shape (n*m,), for applied input ``u`` (m,)."""
        m = self.m
        dx = np.empty_like(x)
        dx[:-m] = x[m:]
        dx[-m:] = self.F(x) + self.G(x) @ u + self.true_lumped(x, t, u)
        return dx


class Chen2014Plant(Plant):
    """The Section 6 example, eq. (52): ``n = 2``, ``m = 2``.

    State ``x = [x11, x12, x21, x22]``; ``y = [x11, x12]``, ``y' = [x21, x22]``.
    ``G(x)`` is singular on a set of states (e.g. ``x12 x22 = 0`` with
    ``x11 x22 = 0`` gives a zero first column).

    Eq. (52) is written once, as the scalar functions :func:`eq52_F`,
    :func:`eq52_G` and :func:`eq52_dynamics` (``math`` on floats): :meth:`F`,
    :meth:`G` and :meth:`dynamics` call them on Python floats (one array
    allocation per call instead of a dozen small numpy arrays and numpy-scalar
    ``sin``/``exp`` calls), :attr:`dynamics_floats` is :func:`eq52_dynamics`
    itself, and :mod:`dobc_ros.core.compiled` compiles them with numba. Where
    ``math`` raises (``exp`` overflow, ``sin(inf)``) the methods evaluate the same
    functions with numpy (:func:`numpy_version`: ``inf``/``nan`` for the
    divergence check); :meth:`F_array` and :meth:`G_array` are that evaluation
    (they also take object arrays of symbols, :mod:`dobc_ros.analysis.symbolic`).
    A subclass that overrides a term of eq. (52) gets the generic composition.
    """

    name = "chen2014_eq52"
    n = 2
    m = 2

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        cls = type(self)
        # the fused paths hold only while every term is eq. (52)'s; decided once
        self._fused = all(getattr(cls, term) is getattr(Chen2014Plant, term)
                          for term in ("F", "G", "delta_F", "delta_G", "d", "true_lumped"))
        if self._fused and cls.dynamics is Chen2014Plant.dynamics:
            self.dynamics_floats = eq52_dynamics

    def F(self, x: Array) -> Array:
        """Known drift of eq. (52), shape (2,)."""
        try:
            return np.array(eq52_F(*x.tolist()))
        except (OverflowError, ValueError, AttributeError, TypeError):  # overflow / sin(inf) / not an ndarray
            return self.F_array(x)

    def F_array(self, x: Array) -> Array:
        """:func:`eq52_F` evaluated with numpy (``inf``/``nan`` instead of exceptions), shape (2,)."""
        return np.array(_eq52_F_numpy(*np.asarray(x)))

    def G(self, x: Array) -> Array:
        """Known input gain of eq. (52), shape (2, 2); singular on a set of states."""
        try:
            g11, g12, g21, g22 = eq52_G(*x.tolist())
            return np.array([[g11, g12], [g21, g22]])
        except (OverflowError, ValueError, AttributeError, TypeError):
            return self.G_array(x)

    def G_array(self, x: Array) -> Array:
        """:func:`eq52_G` evaluated with numpy (``inf``/``nan`` instead of exceptions), shape (2, 2)."""
        g11, g12, g21, g22 = _eq52_G_numpy(*np.asarray(x))
        return np.array([[g11, g12], [g21, g22]])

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

    def dynamics(self, t: float, x: Array, u: Array) -> Array:
        """State derivative of eq. (52), shape (4,): ``[x21, x22, F + G u + c dF + c_d d(x, s t)]``."""
        if not self._fused:
            return super().dynamics(t, x, u)
        p = self.dynamics_params
        try:
            return np.array(eq52_dynamics(t, x.tolist(), u.tolist(), p))
        except (OverflowError, ValueError, AttributeError):  # overflow / sin(inf) / not an ndarray
            return np.array(_eq52_dynamics_numpy(t, np.asarray(x, dtype=float), np.asarray(u, dtype=float), p))


# Eq. (52) on floats: the one copy of the formulas. Chen2014Plant calls them on Python floats, numpy_version()
# evaluates the same code with numpy (the overflow path, symbols), and dobc_ros.core.compiled compiles them with
# numba unchanged: only ``math`` on scalars and arithmetic operators, tuples out.

def eq52_F(x11: float, x12: float, x21: float, x22: float) -> tuple[float, float]:
    """Known drift ``F(x)`` of eq. (52)."""
    return ((1.0 + x11**2) * x21 + x12 * math.exp(-0.5 * x22), math.sin(x11 * x22) + x21 * x12**2)


def eq52_G(x11: float, x12: float, x21: float, x22: float) -> tuple[float, float, float, float]:
    """Known input gain ``G(x)`` of eq. (52), row-major ``(G11, G12, G21, G22)``."""
    a, b = x12 * x22, x11 * x22
    return (-1.0 + math.cos(a) + math.sin(b), 1.0, 1.0 - math.exp(a), 1.0 - a * math.exp(-x11 * x21))


def eq52_dynamics(t: float, x: Sequence[float], u: Sequence[float],
                  p: Sequence[float]) -> tuple[float, float, float, float]:
    """State derivative of eq. (52): ``[x21, x22, F + G u + (ug dF + dg d(x, s t))]``.

    ``x = (x11, x12, x21, x22)``, ``u = (u1, u2)``, ``p = (ug, dg, s)`` (:attr:`Plant.dynamics_params`); the
    sum ``F + G u + (ug dF + dg d)`` is grouped term by term as :meth:`Plant.dynamics` composes it.
    """
    x11, x12, x21, x22 = x
    u1, u2 = u
    ug, dg, s = p
    a, b = x12 * x22, x11 * x22
    sb = math.sin(b)
    F1 = (1.0 + x11**2) * x21 + x12 * math.exp(-0.5 * x22)
    F2 = sb + x21 * x12**2
    G11 = -1.0 + math.cos(a) + sb
    G21 = 1.0 - math.exp(a)
    G22 = 1.0 - a * math.exp(-x11 * x21)
    dF1 = 0.2 * math.sin(0.1 * x11 * x21) + 0.3 * math.sin(0.2 * x12 * x22)
    dF2 = 0.2 * math.sin(0.1 * x12 * x21) + 0.3 * math.sin(0.2 * x11 * x22)
    ts = s * t
    d1 = 0.2 * math.sin(0.5 * x11 * x22) + 0.3 * math.sin(0.2 * math.sqrt(ts) * x12 * x21)
    d2 = 0.3 * math.sin(0.25 * x12 * x21) + 0.2 * math.sin(0.2 * math.sqrt(ts + 1.0) * x11 * x22)
    return (x21, x22, F1 + (G11 * u1 + u2) + (ug * dF1 + dg * d1),
            F2 + (G21 * u1 + G22 * u2) + (ug * dF2 + dg * d2))


#: what ``math`` means in :func:`numpy_version`'s copies: numpy's ufuncs, which return inf/nan (or act on symbols)
_NUMPY_MATH = types.SimpleNamespace(exp=np.exp, sin=np.sin, cos=np.cos, sqrt=np.sqrt)


def numpy_version(fn: Callable[..., Any]) -> Callable[..., Any]:
    """``fn`` (the same code object) with ``math`` bound to numpy's ufuncs.

    Called on numpy scalars, the eq. (52) functions then return ``inf``/``nan``
    where :mod:`math` raises (overflow, ``sin(inf)``), as a numpy expression of
    the same formula would; called on object arrays of symbols (CasADi) they
    build the expression. No second copy of the formula is written.
    """
    return types.FunctionType(fn.__code__, {"math": _NUMPY_MATH, "__builtins__": builtins}, fn.__name__,
                              fn.__defaults__, fn.__closure__)


_eq52_F_numpy = numpy_version(eq52_F)
_eq52_G_numpy = numpy_version(eq52_G)
_eq52_dynamics_numpy = numpy_version(eq52_dynamics)


BUILTIN_PLANTS: dict[str, Callable[..., Plant]] = {
    Chen2014Plant.name: Chen2014Plant,
}

ENTRY_POINT_GROUP = "dobc_ros.plants"


def _entry_points() -> dict[str, Any]:
    return {ep.name: ep for ep in entry_points(group=ENTRY_POINT_GROUP)}


def plant_names() -> list[str]:
    """Names of the built-in and entry-point plants, without importing any plug-in."""
    return sorted(set(BUILTIN_PLANTS) | set(_entry_points()))


def available_plants() -> dict[str, Callable[..., Plant]]:
    """Built-in plants plus those registered under the ``dobc_ros.plants`` entry point (all loaded)."""
    return {name: _load(name) for name in plant_names()}


def _load(name: str) -> Callable[..., Plant]:
    if name in BUILTIN_PLANTS:
        return BUILTIN_PLANTS[name]
    eps = _entry_points()
    if name not in eps:
        raise ConfigError(f"unknown plant {name!r}; available: {', '.join(plant_names())}")
    try:
        loaded: Callable[..., Plant] = eps[name].load()
        return loaded
    except Exception as exc:  # noqa: BLE001 - any failure of a plug-in's import is reported as a config error
        raise ConfigError(f"plant {name!r}: entry point {eps[name].value!r} of group {ENTRY_POINT_GROUP} "
                          f"failed to load: {type(exc).__name__}: {exc}") from None


def check_plant(plant: Plant, x: Array, t: float = 0.0) -> None:
    """Evaluate every term of ``plant`` once at ``(x, t)`` and check shapes and finiteness.

    Parameters
    ----------
    plant : Plant
    x : ndarray, shape (n*m,)
        A state at which the terms are defined (the configured ``x(0)``).
    t : float
        Time [s].

    Raises
    ------
    ConfigError
        A term has the wrong shape, is not finite, or raises.
    """
    n, m = plant.n, plant.m
    x = np.asarray(x, dtype=float)
    if x.shape != (n * m,):
        raise ConfigError(f"plant {plant.name!r}: the check state has shape {x.shape}, expected ({n * m},) = (n*m,)")
    u = np.zeros(m)
    terms: list[tuple[str, Callable[[], Any], tuple[int, ...]]] = [
        ("F(x)", lambda: plant.F(x), (m,)),
        ("G(x)", lambda: plant.G(x), (m, m)),
        ("dF(x)", lambda: plant.delta_F(x), (m,)),
        ("dG(x)", lambda: plant.delta_G(x), (m, m)),
        ("d(x, t)", lambda: plant.d(x, t), (m,)),
        ("dynamics(t, x, u)", lambda: plant.dynamics(t, x, u), (n * m,)),
    ]
    for label, term, shape in terms:
        try:
            value = np.asarray(term(), dtype=float)
        except ConfigError:
            raise
        except Exception as exc:  # noqa: BLE001 - a plug-in may raise anything; report it as a config error
            raise ConfigError(f"plant {plant.name!r}: {label} raised {type(exc).__name__}: {exc} at x = {x.tolist()}") from None
        if value.shape != shape:
            raise ConfigError(f"plant {plant.name!r}: {label} has shape {value.shape}, but n={n}, m={m} need {shape}")
        if not np.all(np.isfinite(value)):
            raise ConfigError(f"plant {plant.name!r}: {label} is not finite at x = {x.tolist()}")


def make_plant(name: str, n: int, m: int, x0: Array | None = None, **kwargs: Any) -> Plant:
    """Build the plant called ``name`` and check it against the configured orders.

    Parameters
    ----------
    name : str
        Built-in name or ``dobc_ros.plants`` entry-point name.
    n, m : int
        Configured order and number of outputs.
    x0 : ndarray, shape (n*m,), optional
        State at which :func:`check_plant` evaluates the terms once (default zeros).
    **kwargs
        Passed to the plant's constructor (:class:`Plant` parameters).

    Raises
    ------
    ConfigError
        Unknown name, a plug-in that fails to load or is not a :class:`Plant`,
        the plant's ``n``/``m`` differ from the configured ones, or a term of the
        wrong shape.
    """
    factory = _load(name)
    try:
        plant = factory(**kwargs)
    except ConfigError:
        raise
    except Exception as exc:  # noqa: BLE001 - a plug-in constructor may raise anything
        raise ConfigError(f"plant {name!r} could not be constructed: {type(exc).__name__}: {exc}") from None
    if not isinstance(plant, Plant):
        raise ConfigError(f"plant {name!r} is a {type(plant).__name__}, not a dobc_ros.core.plants.Plant subclass")
    if (plant.n, plant.m) != (n, m):
        raise ConfigError(f"plant {name!r} has n={plant.n}, m={plant.m} but the parameters say n={n}, m={m}")
    check_plant(plant, np.zeros(n * m) if x0 is None else np.asarray(x0, dtype=float))
    return plant
