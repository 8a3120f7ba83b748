"""The ``pd`` baseline scheme (core/controller.py): v = M_0 (Kp e + Kd e'), M_0 the model's inertia at x_0.

The expected torque is computed here from the arm's inertia matrix M(q) (plant_library.ArmParameters.M, not the
controller's G = M^-1 path) and the PD gains Kp = k_0 gamma, Kd = k_0 + gamma written out.
"""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose

from dobc_ros.core.build import build_controller
from dobc_ros.core.config import validate
from dobc_ros.core.errors import ConfigError


def _values(**over):
    base = {"plant": "two_link_arm", "n": 2, "m": 2, "scheme": "pd", "k": [5.0], "gamma": 4.0, "delta": 1e-9,
            "initial_weights": [0.3], "initial_state": [0.2, -0.4, 0.0, 0.0]}
    return validate({**base, **over})[0]


def _yd(t: float) -> np.ndarray:
    """[y_d; y_d'; y_d''] (3, 2), any smooth values."""
    return np.array([[np.sin(t), 0.5 * np.cos(t)], [np.cos(t), -0.5 * np.sin(t)], [-np.sin(t), -0.5 * np.cos(t)]])


def test_pd_is_kp_e_plus_kd_edot_through_the_inertia_at_the_first_state():
    ctrl = build_controller(_values())
    arm = ctrl.plant.model  # the library arm's physical parameters
    kp, kd = 5.0 * 4.0, 5.0 + 4.0
    x0 = np.array([0.2, -0.4, 0.0, 0.0])
    M0 = arm.M(x0[:2])
    for k, x in enumerate((x0, np.array([1.0, 0.9, 0.3, -0.2]), np.array([-0.5, 1.4, -1.0, 0.7]))):
        Yd = _yd(0.3 * k)
        e, de = Yd[0] - x[:2], Yd[1] - x[2:]
        out = ctrl.law(x, Yd, dhat=np.array([5.0, -5.0]))
        assert_allclose(out.v, M0 @ (kp * e + kd * de), rtol=1e-6, atol=1e-9)
        if k:  # not the inertia at the current state: a constant decoupling matrix
            assert not np.allclose(out.v, arm.M(x[:2]) @ (kp * e + kd * de), rtol=1e-3)


def test_pd_ignores_the_observer_and_the_fuzzy_system():
    ctrl = build_controller(_values(use_observer=True, use_fuzzy=True))
    assert not ctrl.observer_active and not ctrl.fuzzy_active and not np.any(ctrl.W)
    x, Yd = np.array([0.2, -0.4, 0.1, 0.0]), _yd(0.0)
    v = ctrl.law(x, Yd, np.zeros(2)).v
    assert_allclose(ctrl.law(x, Yd, np.array([100.0, -100.0])).v, v, rtol=0, atol=0)


def test_pd_is_a_scheme_choice():
    with pytest.raises(ConfigError, match="scheme must be one of"):
        validate({"scheme": "p_d"})
