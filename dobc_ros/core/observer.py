"""Nonlinear disturbance observers, eqs. (14)-(17) and (46)-(47).

With the auxiliary variable ``z = D - K x_n`` (eq. 14) the observer is

    zhat' = -K (F(x) + b + zhat + K x_n),      Dhat = zhat + K x_n

where the drive ``b`` is ``G(x) u`` in Section 3 (eq. 16) and the virtual
control ``u_r`` in Section 5 (eq. 46), whose compound disturbance (eq. 44) also
holds the saturation and regularisation errors.

The class keeps ``zhat`` and offers both the continuous right-hand side (for the
``continuous`` mode) and a sampled update over one control period (for the
``sampled`` mode and the ROS node, see :meth:`DisturbanceObserver.update`),
which is stable for any ``K T``.
"""

from __future__ import annotations

from itertools import repeat

import numpy as np
from numpy.typing import NDArray

from .integrate import LinearZOH
from .plants import Plant

Array = NDArray[np.float64]

#: ``applied_input`` (beyond the paper): eq. (16) with the input the plant actually received, ``b = G(x) sat(v)``
DRIVES = ("virtual_control", "plant_input", "applied_input")


def drive_signal(drive: str, ur: Array, v: Array, u: Array) -> Array:
    """The vector the observer's drive ``b`` is formed from: ``u_r`` (``virtual_control``, eq. 46), the demanded
    ``v`` (``plant_input``, eq. 16) or the applied ``u = sat(v)`` (``applied_input``); shape (m,)."""
    if drive == "virtual_control":
        return ur
    return v if drive == "plant_input" else u


def diagonal_update(decay: float, gain: float, k: float, zhat: float, xn: float, xn_next: float, f: float,
                    b: float, span: float) -> float:
    """One output of :meth:`DisturbanceObserver.update` for a diagonal ``K`` (eqs. 46-47 by their exact ZOH).

    ``zhat_{k+1} = e^{-kT} (zhat_k + k x_n,k) + (1 - e^{-kT})/k * k ((x_n,k+1 - x_n,k)/T - (F_k + b_k)) - k x_n,k+1``
    with ``decay = e^{-kT}`` and ``gain = (1 - e^{-kT})/k`` (:class:`~dobc_ros.core.integrate.LinearZOH`),
    ``span = T``. Scalars and operators only: the Python observer calls it on floats and
    :mod:`dobc_ros.core.compiled` compiles it.
    """
    return decay * (zhat + k * xn) + gain * (k * ((xn_next - xn) / span - (f + b))) - k * xn_next


class DisturbanceObserver:
    """Observer state and laws.

    Parameters
    ----------
    plant : Plant
        Supplies the known ``F(x)`` and ``G(x)``.
    K : ndarray, shape (m, m)
        Symmetric gain, ``K - I > 0`` (Theorem 1).
    dhat0 : ndarray, shape (m,)
        Initial estimate ``Dhat(0)``.
    x0 : ndarray, shape (n*m,)
        Initial state, to set ``zhat(0) = Dhat(0) - K x_n(0)``.
    period : float
        Control period ``T`` [s] for :meth:`update`.
    drive : {"virtual_control", "plant_input", "applied_input"}
        Eq. (46) (``b = u_r``) or eq. (16) (``b = G(x) u`` with ``u`` the demanded ``v`` or, beyond the paper,
        the applied ``sat(v)``: observer anti-windup, docs/BEYOND_THE_PAPER.md).

    Attributes
    ----------
    fuzzy_drive : bool
        Beyond the paper (no double counting, docs/BEYOND_THE_PAPER.md): the loop adds the controller's
        ``W^T phi`` to ``b``, so that ``Dhat`` estimates ``D - W^T phi`` (parameter ``observer_fuzzy_drive``).
    """

    def __init__(self, plant: Plant, K: Array, dhat0: Array, x0: Array, period: float,
                 drive: str = "virtual_control") -> None:
        if drive not in DRIVES:
            raise ValueError(f"observer drive must be one of {DRIVES}, got {drive!r}")
        self.plant = plant
        self.m = plant.m
        self.drive = drive
        self.fuzzy_drive = False
        self.period = float(period)
        self.K = np.asarray(K, dtype=float)
        self._zoh = LinearZOH(self.K, self.period)
        self.zhat = np.asarray(dhat0, dtype=float) - self.K @ self._xn(x0)

    @property
    def K(self) -> Array:
        """Observer gain, shape (m, m)."""
        return self._K

    @K.setter
    def K(self, value: Array) -> None:
        self._K = np.asarray(value, dtype=float)
        d = np.diag(self._K).copy()
        # a diagonal K (the paper's 200 I) multiplies element-wise: the same values as K @ v for finite v
        self._K_diag: Array | None = d if np.count_nonzero(self._K - np.diag(d)) == 0 else None
        self._K_diag_list = d.tolist()

    def _gain(self, v: Array) -> Array:
        """``K v`` for a vector ``v`` (m,)."""
        return self._K_diag * v if self._K_diag is not None else self._K @ v

    def _xn(self, x: Array) -> Array:
        return np.asarray(x, dtype=float)[-self.m:]

    def set_gain(self, K: Array, x: Array) -> None:
        """Change ``K`` at state ``x`` keeping ``Dhat = zhat + K x_n`` unchanged."""
        dhat = self.estimate(x)
        self.K = np.asarray(K, dtype=float)
        self._zoh = LinearZOH(self.K, self.period)
        self.zhat = dhat - self.K @ self._xn(x)

    def estimate(self, x: Array, zhat: Array | None = None) -> Array:
        """``Dhat = zhat + K x_n``, eq. (17)/(47); shape (m,)."""
        z = self.zhat if zhat is None else zhat
        return z + self._gain(self._xn(x))

    def drive_term(self, x: Array, drive_input: Array, known: Array | None = None) -> Array:
        """``F(x) + b``: ``b = u_r`` (eq. 46) or ``b = G(x) u`` (eq. 16), plus ``known`` when given (the
        ``W^T phi`` of :attr:`fuzzy_drive`, added after ``G``); shape (m,)."""
        if self.drive == "virtual_control":
            b = drive_input
        else:
            b = self.plant.G(x) @ drive_input
        return self.plant.F(x) + (b if known is None else b + known)

    def rate(self, zhat: Array, x: Array, drive_input: Array, known: Array | None = None) -> Array:
        """``zhat'`` of eq. (16)/(46); shape (m,). ``known``: as in :meth:`drive_term`."""
        return -self.K @ (self.drive_term(x, drive_input, known) + zhat + self.K @ self._xn(x))

    def update(self, x: Array, x_next: Array, drive_input: Array, periods: int = 1, known: Array | None = None) -> None:
        """Advance one control period, from sample ``x`` to the newly measured ``x_next``.

        In terms of the estimate, eq. (46)-(47) read ``Dhat' = K (x_n' - F(x) - b - Dhat)``.
        Over one period with ``b`` held (ZOH) and ``x_n'`` replaced by the measured
        increment ``(x_n,k+1 - x_n,k) / T`` this is solved exactly:

            Dhat_{k+1} = e^{-KT} Dhat_k + (I - e^{-KT}) ((x_n,k+1 - x_n,k)/T - F(x_k) - b_k)

        and ``zhat_{k+1} = Dhat_{k+1} - K x_n,k+1``. Unlike integrating eq. (46) with
        ``x`` held, this has no O(KT) bias for a constant disturbance, and it is
        stable for any ``K T``. It tends to eq. (46) as ``T -> 0``.

        ``periods > 1`` spans that many control periods (a real-time sample was missed). ``known`` (m,), when
        given, is added to ``b`` after ``G`` (the ``W^T phi`` of :attr:`fuzzy_drive`).
        """
        m = self.m
        xn = np.asarray(x, dtype=float)[-m:]
        xn_next = np.asarray(x_next, dtype=float)[-m:]
        span = self.period * periods
        if periods == 1 and self._K_diag is not None:
            # diagonal K (so the ZOH is diagonal too): output by output on floats, the function the compiled
            # loop compiles
            F = np.asarray(self.plant.F(x), dtype=float).tolist()
            b = np.asarray(drive_input, dtype=float)
            b = self.plant.G(x) @ b if self.drive != "virtual_control" else b
            b = (b if known is None else b + known).tolist()
            zoh = self._zoh
            self.zhat = np.array(list(map(diagonal_update, zoh.decay_list, zoh.gain_list, self._K_diag_list,
                                          np.asarray(self.zhat, dtype=float).tolist(), xn.tolist(), xn_next.tolist(),
                                          F, b, repeat(span, m))))
            return
        zoh = self._zoh if periods == 1 else LinearZOH(self._K, span)
        measured = (xn_next - xn) / span - self.drive_term(x, drive_input, known)
        gain = self._gain
        dhat_next = zoh(self.zhat + gain(xn), gain(measured))
        self.zhat = dhat_next - gain(xn_next)

    def hold(self, x_next: Array, dhat: Array) -> None:
        """Move to sample ``x_next`` keeping the estimate at ``dhat`` (no drive was available)."""
        self.zhat = np.asarray(dhat, dtype=float) - self.K @ self._xn(x_next)
