"""Plants beyond the paper's example: a manipulator, a near-singular plant, a third-order plant.

All three are of the class eq. (3) (the arm with the input-gain error ``dG`` of
:mod:`.plants`) and are registered in :data:`.plants.BUILTIN_PLANTS` when
:mod:`dobc_ros.core` is imported. docs/PLANTS.md describes each one and shows
how to write and register a plant of one's own.

``two_link_arm`` / ``two_link_arm_vertical``
    The two-link planar manipulator of Slotine & Li (Applied Nonlinear Control,
    1991, Example 9.2), ``q'' = M(q)^-1 (tau - C(q, q') q' - g(q))``, with
    ``m1 = 1, me = 2, l1 = 1, lc1 = 0.5, lce = 0.6, I1 = 0.12, Ie = 0.25,
    delta_e = pi/6``. Horizontal plane (``g = 0``, as in Slotine & Li) or
    vertical plane (``g = 9.81``). The controller's model is the nominal arm;
    the true arm carries a payload error: ``me`` and ``Ie`` are
    ``(1 + model_error)`` times nominal. So ``dF`` and ``dG`` are the true minus
    the model terms, and ``d = M_true^-1 tau_d(t)`` is a torque disturbance.
``near_singular_2dof``
    Two coupled damped pendulums with ``G(x) = R(phi) diag(1, eps) R(phi)^T``,
    ``phi = x11 + x12``: ``det G = eps`` (the ``gain_determinant`` parameter) at
    every state, smallest singular value ``eps``, and the weak input direction
    turns with the state. ``eps = 1`` is the well-posed plant ``G = I``.
``third_order_2dof``
    ``n = 3, m = 2``: ``y''' = F(x) + G(x) u + dF + d`` with an always-invertible
    ``G`` (``det G >= 1.38``), to exercise ``e_s = e'' + k_1 e' + k_0 e``.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from .plants import BUILTIN_PLANTS, Plant

Array = NDArray[np.float64]


# --------------------------------------------------------------------------- two-link arm

def _inv2(A: Array) -> Array:
    """Inverse of a 2 x 2 matrix (closed form)."""
    det = A[0, 0] * A[1, 1] - A[0, 1] * A[1, 0]
    return np.array([[A[1, 1], -A[0, 1]], [-A[1, 0], A[0, 0]]]) / det


class ArmParameters:
    """Physical parameters of the two-link arm [SI units] and the terms built from them.

    Link 1: mass ``m1`` [kg], length ``l1`` [m], centre of mass at ``lc1`` [m],
    inertia ``I1`` [kg m^2] about its centre of mass. Link 2 with the end
    effector ("e"): mass ``me``, inertia ``Ie``, centre of mass at distance
    ``lce`` from joint 2 at the angle ``q1 + q2 - delta_e`` from the x-axis
    (the sign that gives Slotine & Li's ``+2 a4 sin q2``). Gravity ``grav``
    [m/s^2] acts along -y (0: horizontal plane).
    """

    def __init__(self, m1: float = 1.0, me: float = 2.0, l1: float = 1.0, lc1: float = 0.5, lce: float = 0.6,
                 I1: float = 0.12, Ie: float = 0.25, delta_e: float = np.pi / 6, grav: float = 0.0) -> None:
        self.m1, self.me, self.l1, self.lc1, self.lce, self.I1, self.Ie = m1, me, l1, lc1, lce, I1, Ie
        self.delta_e, self.grav = delta_e, grav
        self.a1 = I1 + m1 * lc1**2 + Ie + me * lce**2 + me * l1**2
        self.a2 = Ie + me * lce**2
        self.a3 = me * l1 * lce * np.cos(delta_e)
        self.a4 = me * l1 * lce * np.sin(delta_e)

    def scaled_payload(self, factor: float) -> ArmParameters:
        """The same arm with ``me`` and ``Ie`` multiplied by ``factor`` (a heavier or lighter payload)."""
        return ArmParameters(self.m1, self.me * factor, self.l1, self.lc1, self.lce, self.I1, self.Ie * factor,
                             self.delta_e, self.grav)

    def M(self, q: Array) -> Array:
        """Inertia matrix ``M(q)``, shape (2, 2) [kg m^2], symmetric positive definite."""
        c, s = np.cos(q[1]), np.sin(q[1])
        h12 = self.a2 + self.a3 * c + self.a4 * s
        return np.array([[self.a1 + 2.0 * self.a3 * c + 2.0 * self.a4 * s, h12], [h12, self.a2]])

    def C(self, q: Array, qd: Array) -> Array:
        """Coriolis/centripetal matrix ``C(q, q')``, shape (2, 2) (Christoffel form: ``M' - 2C`` skew)."""
        h = self.a3 * np.sin(q[1]) - self.a4 * np.cos(q[1])
        return np.array([[-h * qd[1], -h * (qd[0] + qd[1])], [h * qd[0], 0.0]])

    def gravity(self, q: Array) -> Array:
        """Gravity torque ``g(q) = dV/dq``, shape (2,) [N m]."""
        if self.grav == 0.0:
            return np.zeros(2)
        c12 = self.me * self.lce * self.grav * np.cos(q[0] + q[1] - self.delta_e)
        return np.array([(self.m1 * self.lc1 + self.me * self.l1) * self.grav * np.cos(q[0]) + c12, c12])

    def potential(self, q: Array) -> float:
        """Potential energy ``V(q)`` [J] (zero on the x-axis)."""
        return float(self.grav * (self.m1 * self.lc1 * np.sin(q[0])
                                  + self.me * (self.l1 * np.sin(q[0]) + self.lce * np.sin(q[0] + q[1] - self.delta_e))))

    def energy(self, q: Array, qd: Array) -> float:
        """Total energy ``q'^T M q' / 2 + V`` [J]."""
        return float(0.5 * qd @ self.M(q) @ qd) + self.potential(q)

    def drift(self, q: Array, qd: Array) -> tuple[Array, Array]:
        """``(M^-1, -M^-1 (C q' + g))``: input gain and drift of ``q''``."""
        Minv = _inv2(self.M(q))
        return Minv, -Minv @ (self.C(q, qd) @ qd + self.gravity(q))


class TwoLinkArm(Plant):
    """Slotine & Li's two-link planar arm in the horizontal plane, ``n = 2``, ``m = 2``.

    State ``x = [q1, q2, q1', q2']`` [rad, rad/s]; input ``u = tau`` [N m].
    Model: ``F = -M^-1 (C q' + g)``, ``G = M^-1`` of the nominal arm. True arm:
    payload ``me, Ie`` scaled by ``1 + model_error``, so
    ``dF = F_true - F``, ``dG = M_true^-1 - M^-1`` and
    ``d = M_true^-1 tau_d(t)`` with the torque disturbance [N m]

        tau_d(t) = [0.5 sin(2 t) + 0.3 sin(0.7 t + 1),  0.4 sin(1.5 t) + 0.2 cos(3 t)].
    """

    name = "two_link_arm"
    n = 2
    m = 2
    uses = ("model_error",)
    grav = 0.0

    def __init__(self, **kwargs: float) -> None:
        super().__init__(**kwargs)
        self.model = ArmParameters(grav=self.grav)
        self.true = self.model if self.model_error == 0.0 else self.model.scaled_payload(1.0 + self.model_error)

    def F(self, x: Array) -> Array:
        return self.model.drift(x[:2], x[2:])[1]

    def G(self, x: Array) -> Array:
        return _inv2(self.model.M(x[:2]))

    def delta_F(self, x: Array) -> Array:
        return self.true.drift(x[:2], x[2:])[1] - self.F(x)

    def delta_G(self, x: Array) -> Array:
        return _inv2(self.true.M(x[:2])) - self.G(x)

    @staticmethod
    def torque_disturbance(t: float) -> Array:
        """``tau_d(t)`` [N m], shape (2,)."""
        return np.array([0.5 * np.sin(2.0 * t) + 0.3 * np.sin(0.7 * t + 1.0), 0.4 * np.sin(1.5 * t) + 0.2 * np.cos(3.0 * t)])

    def d(self, x: Array, t: float) -> Array:
        return _inv2(self.true.M(x[:2])) @ self.torque_disturbance(t)

    def dynamics(self, t: float, x: Array, u: Array) -> Array:
        """Eq. (3) with ``dG``, as :meth:`Plant.dynamics`, computed with one model and one true-arm evaluation.

        ``q'' = (1 - c) (F + G u) + c M_t^-1 (u - C_t q' - g_t) + c_d M_t^-1 tau_d(s t)`` with
        ``c = uncertainty_gain``, ``c_d = disturbance_gain``; ``c = 1`` is the true arm.
        """
        q, qd = x[:2], x[2:]
        Minv, f = self.model.drift(q, qd)
        Mtinv, ft = (Minv, f) if self.true is self.model else self.true.drift(q, qd)
        c = self.uncertainty_gain
        acc = (1.0 - c) * (f + Minv @ u) + c * (ft + Mtinv @ u)
        acc += self.disturbance_gain * (Mtinv @ self.torque_disturbance(self.disturbance_frequency_scale * t))
        return np.concatenate((qd, acc))


class TwoLinkArmVertical(TwoLinkArm):
    """:class:`TwoLinkArm` in the vertical plane, ``g = 9.81 m/s^2`` along -y (gravity is part of the model ``F``)."""

    name = "two_link_arm_vertical"
    grav = 9.81


# --------------------------------------------------------------------------- near-singular plant

class NearSingularPlant(Plant):
    """Two coupled damped pendulums with a near-singular input gain, ``n = 2``, ``m = 2``.

    ``F = [-sin x11 - 0.2 x21 + 0.5 (x12 - x11),  -sin x12 - 0.2 x22 + 0.5 (x11 - x12)]``,
    ``G(x) = R(phi) diag(1, eps) R(phi)^T`` with ``phi = x11 + x12`` and
    ``eps = gain_determinant``: ``det G = eps`` and ``sigma_min(G) = eps`` at
    every state. ``dF = [0.2 sin(x11 x22), 0.2 cos(x12) x21]`` and
    ``d = [0.3 sin(1.3 t) + 0.1 x21 cos(0.7 t),  0.25 cos(0.9 t) + 0.1 sin x11]``.
    """

    name = "near_singular_2dof"
    n = 2
    m = 2
    uses = ("gain_determinant",)

    def F(self, x: Array) -> Array:
        x11, x12, x21, x22 = x
        return np.array([-np.sin(x11) - 0.2 * x21 + 0.5 * (x12 - x11), -np.sin(x12) - 0.2 * x22 + 0.5 * (x11 - x12)])

    def G(self, x: Array) -> Array:
        phi = x[0] + x[1]
        c, s = np.cos(phi), np.sin(phi)
        R = np.array([[c, -s], [s, c]])
        return np.asarray((R * np.array([1.0, self.gain_determinant])) @ R.T, dtype=float)

    def delta_F(self, x: Array) -> Array:
        x11, x12, x21, x22 = x
        return np.array([0.2 * np.sin(x11 * x22), 0.2 * np.cos(x12) * x21])

    def d(self, x: Array, t: float) -> Array:
        x11, x12, x21, x22 = x
        return np.array([0.3 * np.sin(1.3 * t) + 0.1 * x21 * np.cos(0.7 * t), 0.25 * np.cos(0.9 * t) + 0.1 * np.sin(x11)])


# --------------------------------------------------------------------------- third-order plant

class ThirdOrderPlant(Plant):
    """A third-order MIMO plant, ``n = 3``, ``m = 2``; state ``[y1, y2, y1', y2', y1'', y2'']``.

    ``F = [-x11 - 1.5 x21 - x31 + 0.5 sin x12,  -0.8 x12 - x22 - 1.2 x32 + 0.3 x11 x21]``,
    ``G = [[2 + 0.5 cos x11, 0.4], [0.3 sin x12, 1.5 + 0.5 cos x22]]``
    (``det G >= 1.5 * 1.0 - 0.4 * 0.3 = 1.38 > 0`` everywhere),
    ``dF = [0.3 sin(x21 x12) + 0.2 x31 cos x11,  0.2 sin(x11 + x32)]``,
    ``d = [0.4 sin t + 0.2 sin 3t,  0.3 cos 2t + 0.1 x21 sin t]``.
    """

    name = "third_order_2dof"
    n = 3
    m = 2

    def F(self, x: Array) -> Array:
        x11, x12, x21, x22, x31, x32 = x
        return np.array([-x11 - 1.5 * x21 - x31 + 0.5 * np.sin(x12), -0.8 * x12 - x22 - 1.2 * x32 + 0.3 * x11 * x21])

    def G(self, x: Array) -> Array:
        x11, x12, _, x22, _, _ = x
        return np.array([[2.0 + 0.5 * np.cos(x11), 0.4], [0.3 * np.sin(x12), 1.5 + 0.5 * np.cos(x22)]])

    def delta_F(self, x: Array) -> Array:
        x11, x12, x21, _, x31, x32 = x
        return np.array([0.3 * np.sin(x21 * x12) + 0.2 * x31 * np.cos(x11), 0.2 * np.sin(x11 + x32)])

    def d(self, x: Array, t: float) -> Array:
        x21 = x[2]
        return np.array([0.4 * np.sin(t) + 0.2 * np.sin(3.0 * t), 0.3 * np.cos(2.0 * t) + 0.1 * x21 * np.sin(t)])


LIBRARY_PLANTS: dict[str, Callable[..., Plant]] = {
    cls.name: cls for cls in (TwoLinkArm, TwoLinkArmVertical, NearSingularPlant, ThirdOrderPlant)
}
BUILTIN_PLANTS.update(LIBRARY_PLANTS)
