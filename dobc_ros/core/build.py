"""Build the core objects from a validated parameter set.

Every node and the simulator go through these functions, so a parameter means
the same thing everywhere.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from .config import n_rules, square_matrix
from .controller import AdaptiveFuzzyController, ControllerGains
from .fuzzy import FuzzySystem
from .observer import DisturbanceObserver
from .plants import Plant, make_plant
from .reference import SmoothStep, SumOfSines
from .robots import robot_parameters, true_plant_name


def period(values: Mapping[str, Any]) -> float:
    """Control period ``T = 1 / control_rate`` [s]."""
    return 1.0 / float(values["control_rate"])


def build_plant(values: Mapping[str, Any]) -> Plant:
    """The true plant (with its uncertainty, disturbance and plant-specific parameters).

    It is ``true_plant`` when that is set (e.g. ``mujoco``, with ``plant: urdf`` the
    controller's model; :mod:`dobc_ros.core.robots`), else ``plant``.
    Its terms are checked once at ``initial_state`` (:func:`dobc_ros.core.plants.check_plant`).
    """
    n, m = int(values["n"]), int(values["m"])
    x0 = np.asarray(values["initial_state"], dtype=float)
    name = true_plant_name(values)
    return make_plant(name, n, m, x0=x0 if x0.size == n * m else None,
                      uncertainty_gain=values["uncertainty_gain"], disturbance_gain=values["disturbance_gain"],
                      disturbance_frequency_scale=values["disturbance_frequency_scale"],
                      model_error=values["model_error"], gain_determinant=values["gain_determinant"],
                      **robot_parameters(name, values))


def build_model(values: Mapping[str, Any]) -> Plant:
    """The controller's and observer's model: only ``F`` and ``G`` are used from it (``gain_determinant`` is part of ``G``)."""
    return make_plant(values["plant"], int(values["n"]), int(values["m"]), gain_determinant=values["gain_determinant"],
                      **robot_parameters(values["plant"], values))


def observer_gain(values: Mapping[str, Any]) -> np.ndarray:
    """``K`` as an (m, m) matrix."""
    return square_matrix("observer_gain", values["observer_gain"], int(values["m"]))


def build_observer(values: Mapping[str, Any], model: Plant | None = None) -> DisturbanceObserver:
    """Observer at its initial condition ``Dhat(0)``, ``x(0)``."""
    model = model or build_model(values)
    obs = DisturbanceObserver(model, observer_gain(values), np.asarray(values["initial_disturbance_estimate"]),
                              np.asarray(values["initial_state"]), period(values), values["observer_drive"])
    obs.fuzzy_drive = bool(values.get("observer_fuzzy_drive", False))
    return obs


def build_fuzzy(values: Mapping[str, Any]) -> FuzzySystem:
    """Fuzzy basis on ``Z = x`` (n*m inputs)."""
    return FuzzySystem(int(values["n"]) * int(values["m"]), np.asarray(values["fuzzy_centres"]),
                       np.asarray(values["fuzzy_widths"]), values["fuzzy_rules"])


def controller_gains(values: Mapping[str, Any]) -> ControllerGains:
    """The tunable gains as arrays."""
    return ControllerGains(k=np.asarray(values["k"], dtype=float), gamma=float(values["gamma"]),
                           beta=float(values["beta"]),
                           Lambda=square_matrix("adaptation_gain", values["adaptation_gain"], n_rules(values)),
                           delta=float(values["delta"]))


def initial_weights(values: Mapping[str, Any]) -> np.ndarray:
    """``W(0)``, shape (r, m)."""
    r, m = n_rules(values), int(values["m"])
    w = np.asarray(values["initial_weights"], dtype=float)
    return np.full((r, m), w[0]) if w.size == 1 else w.reshape(r, m)


def build_controller(values: Mapping[str, Any], model: Plant | None = None) -> AdaptiveFuzzyController:
    """Controller at ``W(0)``."""
    model = model or build_model(values)
    ctrl = AdaptiveFuzzyController(model, build_fuzzy(values), controller_gains(values), initial_weights(values),
                                   period(values), values["scheme"], bool(values["use_observer"]),
                                   bool(values["use_fuzzy"]))
    ctrl.weight_bound = float(values.get("weight_bound", 0.0))
    return ctrl


def build_reference(values: Mapping[str, Any]) -> SumOfSines | SmoothStep:
    """The reference ``y_d`` with derivatives."""
    m = int(values["m"])
    if values["reference_type"] == "smooth_step":
        return SmoothStep(np.asarray(values["step_start"]), np.asarray(values["step_end"]),
                          float(values["step_time"]), float(values["step_rise"]), int(values["n"]))
    a = np.asarray(values["reference_amplitudes"], dtype=float).reshape(m, -1)
    return SumOfSines(a, np.asarray(values["reference_frequencies"], dtype=float).reshape(a.shape),
                      np.asarray(values["reference_phases"], dtype=float).reshape(a.shape),
                      np.asarray(values["reference_offsets"], dtype=float))
