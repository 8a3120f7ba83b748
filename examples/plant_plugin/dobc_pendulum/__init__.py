"""A dobc_ros plant plug-in: a damped pendulum, n = 2, m = 1.

    theta'' = F(x) + G(x) u + dF(x) + d(x, t),   x = [theta, theta']

with the model F = -(g/l) sin(theta) - c theta', G = 1/(M l^2), an unmodelled
Coulomb friction dF = -0.2 tanh(10 theta') and a disturbance d = 0.3 sin(2 t).
"""

import numpy as np

from dobc_ros.core.plants import Plant


class Pendulum(Plant):
    """Damped pendulum; state [theta (rad), theta' (rad/s)], input torque u (N m)."""

    name = "pendulum"
    n = 2          # order: x = [y, y']
    m = 1          # one output, one input
    g_over_l = 9.81
    damping = 0.1
    inertia = 0.5  # M l^2 [kg m^2]

    def F(self, x):
        return np.array([-self.g_over_l * np.sin(x[0]) - self.damping * x[1]])

    def G(self, x):
        return np.array([[1.0 / self.inertia]])

    def delta_F(self, x):
        return np.array([-0.2 * np.tanh(10.0 * x[1])])

    def d(self, x, t):
        return np.array([0.3 * np.sin(2.0 * t)])
