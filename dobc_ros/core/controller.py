"""Adaptive fuzzy tracking controllers, Sections 4 and 5.

Shared pieces (general order ``n``; ``E[i] = e^(i)`` with ``e = y_d - y``):

    e_s    = e^(n-1) + k_{n-2} e^(n-2) + ... + k_0 e                 eq. (28)
    ebar_s = k_{n-2} e^(n-1) + ... + k_0 e'  ( = e_s' - e^(n) )     eq. (29)
    tau    = y_d^(n) + gamma e_s + ebar_s                            eq. (31)
    W'     = -Lambda (phi(Z) e_s^T + beta W)                         eq. (34)/(51)

Section 4 (invertible ``G``):  u = G^-1 (-F - W^T phi + tau - Dhat)          eq. (30)
Section 5 (any ``G``):         u_r = -F - W^T phi + tau - Dhat                eq. (48)
                               v = G^T (G G^T + delta I)^-1 u_r              eq. (41)

Baseline ``computed_torque`` (not in the paper): feedback linearisation with the
known model only, ``u_r = -F + tau`` and the eq. (41) inverse, i.e. Section 5 with
``Dhat = 0`` and ``W = 0``. With the same ``k``, ``gamma`` its nominal error
dynamics are the adaptive scheme's: for ``n = 2``,
``e'' + (k_0 + gamma) e' + k_0 gamma e = 0``, a PD on ``e`` with
``Kp = k_0 gamma`` and ``Kd = k_0 + gamma`` plus the model terms.

Baseline ``pd`` (not in the paper, ``n = 2``): that PD alone, ``v = M_0 (Kp e + Kd e')`` with
``Kp e + Kd e' = gamma e_s + ebar_s`` (= ``tau - y_d''``) and the constant decoupling matrix
``M_0 = G(x_0)^-1`` of the model at the first state (the eq. (41) inverse of ``G(x_0)``): no feedforward,
no model terms after the first sample, no observer, no fuzzy system; the nominal error poles of the other
schemes at ``x_0`` only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .errors import ConfigError, SingularGainError
from .fuzzy import FuzzySystem
from .integrate import LinearZOH
from .plants import Plant

Array = NDArray[np.float64]

SCHEMES = ("section5", "section4", "computed_torque", "pd")
#: the baselines: neither ``Dhat`` nor ``W`` enters them, whatever ``use_observer`` and ``use_fuzzy`` say
BASELINES = ("computed_torque", "pd")

#: condition number above which the Section 4 controller treats G(x) as singular
SINGULAR_CONDITION = 1e12

#: :func:`regularised_solve` uses the 2 x 2 closed form while ``(tr A)^2 < this * det A`` (cond(A) < ~1e4)
CLOSED_FORM_CONDITION = 1e4


def hurwitz_problem(k: Array) -> str | None:
    """Why ``s^{n-1} + k_{n-2} s^{n-2} + ... + k_0`` is not Hurwitz, or ``None`` if it is.

    ``k = [k_0, ..., k_{n-2}]`` (ascending powers); an empty ``k`` (``n = 1``) is Hurwitz.
    """
    k = np.asarray(k, dtype=float)
    if k.size == 0:
        return None
    if not np.all(np.isfinite(k)):
        return "k must be finite"
    roots = np.roots(np.concatenate(([1.0], k[::-1])))
    worst = float(np.max(roots.real))
    if worst >= -1e-9 * max(1.0, float(np.max(np.abs(roots)))):  # roots on the imaginary axis are not Hurwitz
        return f"s^{k.size} + k_{k.size - 1} s^{k.size - 1} + ... + k_0 with k = {k.tolist()} is not Hurwitz (a root has real part {worst:.3g} >= 0)"
    return None


def regularised_inverse(G: Array, delta: float) -> Array:
    """``G^T (G G^T + delta I)^-1``, eq. (41); shape (m, m), defined for any ``G`` when ``delta > 0``."""
    m = G.shape[0]
    return np.linalg.solve(G @ G.T + delta * np.eye(m), G).T


def closed_form_solve(g11: float, g12: float, g21: float, g22: float, delta: float, r1: float, r2: float,
                      condition: float) -> tuple[bool, float, float]:
    """Eq. (41) for ``m = 2`` in closed form on floats: ``(ok, v1, v2)``.

    ``A = G G^T + delta I``, ``v = G^T A^-1 u_r`` with ``A^-1 = [[a22, -a12], [-a12, a11]] / det A``;
    ``ok`` is false (and ``v`` not computed) unless ``0 < det A < inf`` and ``(tr A)^2 < condition det A``.
    Scalars and operators only: :func:`regularised_solve` calls it on floats and
    :mod:`dobc_ros.core.compiled` compiles it.
    """
    a11 = g11 * g11 + g12 * g12 + delta
    a12 = g11 * g21 + g12 * g22
    a22 = g21 * g21 + g22 * g22 + delta
    det = a11 * a22 - a12 * a12
    tr = a11 + a22
    if not (0.0 < det < math.inf and tr * tr < condition * det):
        return False, 0.0, 0.0
    y1 = (a22 * r1 - a12 * r2) / det
    y2 = (a11 * r2 - a12 * r1) / det
    return True, g11 * y1 + g21 * y2, g12 * y1 + g22 * y2


def regularised_solve(G: Array, delta: float, ur: Array, delta_I: Array | None = None) -> Array:
    """``v = G^T (G G^T + delta I)^-1 u_r``, eq. (41) applied to one vector; shape (m,).

    Equals ``regularised_inverse(G, delta) @ ur`` up to rounding. For ``m = 2``
    and a well-conditioned ``A = G G^T + delta I`` it uses the closed form on
    Python floats (``A^-1 = [[a22, -a12], [-a12, a11]] / det A``), several times
    cheaper than ``np.linalg.solve``. Like the pivoted LU it loses about
    ``cond(A)`` ulps (here to the cancellation in ``det A``); it is used while
    ``(tr A)^2 < 1e4 det A`` (``cond(A) < ~1e4``, error below ~1e-12 relative).
    Beyond that, and for ``m != 2``, ``np.linalg.solve`` computes
    ``regularised_inverse(G, delta) @ ur`` exactly as that function does.

    Parameters
    ----------
    G : ndarray, shape (m, m)
        Input gain, possibly singular.
    delta : float
        Regularisation, > 0.
    ur : ndarray, shape (m,)
        Virtual control, eq. (48).
    delta_I : ndarray, shape (m, m), optional
        ``delta * I``, when the caller keeps it (saves one allocation per call).
    """
    if G.shape == (2, 2):
        (g11, g12), (g21, g22) = G.tolist()
        r1, r2 = ur.tolist()
        ok, v1, v2 = closed_form_solve(g11, g12, g21, g22, delta, r1, r2, CLOSED_FORM_CONDITION)
        if ok:
            return np.array([v1, v2])
    dI = delta * np.eye(G.shape[0]) if delta_I is None else delta_I
    return np.asarray(np.linalg.solve(G @ G.T + dI, G).T @ ur, dtype=float)


def diagonal_weight_update(decay: Any, W: Any, phi_es: Any, neg_lambda: Any, gain: Any) -> Any:
    """Eq. (51) by its exact ZOH for a diagonal ``Lambda``, element-wise: ``decay W + (phi e_s) (-lambda) gain``.

    ``decay = e^{-beta lambda T}``, ``gain = (1 - e^{-beta lambda T}) / (beta lambda)`` per rule
    (:class:`~dobc_ros.core.integrate.LinearZOH`), ``phi_es = phi_j e_s,i``. Operators only: the (r, m)
    arrays of :meth:`AdaptiveFuzzyController.update_weights` and the floats of
    :mod:`dobc_ros.core.compiled` (compiled) go through this one function.
    """
    return decay * W + phi_es * neg_lambda * gain


@dataclass
class ErrorSignals:
    """Tracking signals at one instant.

    Attributes
    ----------
    E : ndarray, shape (n, m)
        ``E[i] = e^(i) = y_d^(i) - x_{i+1}``.
    es : ndarray, shape (m,)
        Filtered error, eq. (28).
    es_bar : ndarray, shape (m,)
        The part of ``e_s'`` free of ``e^(n)``, eq. (29).
    tau : ndarray, shape (m,)
        Eq. (31).
    """

    E: Array
    es: Array
    es_bar: Array
    tau: Array


def second_order_errors(ed: Any, k0e: Any, es_bar: Any, ydd: Any, gamma: float) -> tuple[Any, Any]:
    """``(e_s, tau)`` of eqs. (28), (31) for ``n = 2``: ``e_s = e' + k_0 e``, ``tau = y_d'' + gamma e_s + ebar_s``,
    from ``e'``, ``k_0 e`` and ``ebar_s = k_0 e'`` (eq. 29).

    Operators only, so one function serves arrays of shape (m,) (:func:`error_signals`, which forms ``k_0 e``
    and ``k_0 e'`` with one product) and the floats of one output (:mod:`dobc_ros.core.compiled`, compiled).
    """
    es = ed + k0e
    return es, ydd + gamma * es + es_bar


def error_signals(x: Array, Yd: Array, k: Array, gamma: float, n: int, m: int) -> ErrorSignals:
    """Compute ``e``, ``e_s``, ``ebar_s`` and ``tau`` (eqs. 27-29, 31).

    Parameters
    ----------
    x : ndarray, shape (n*m,)
        State.
    Yd : ndarray, shape (n+1, m)
        ``Yd[i] = y_d^(i)``.
    k : ndarray, shape (n-1,)
        ``[k_0, ..., k_{n-2}]``.
    gamma : float
        Gain of eq. (31), > 0.
    """
    E = Yd[:n] - np.asarray(x, dtype=float).reshape(n, m)
    if n == 1:
        es, es_bar = E[0].copy(), np.zeros(m)
    elif n == 2:  # one product gives both k_0 e (for e_s) and k_0 e' (= ebar_s)
        kE = float(k[0]) * E
        es_bar = kE[1]
        es, tau = second_order_errors(E[1], kE[0], es_bar, Yd[2], gamma)
        return ErrorSignals(E=E, es=es, es_bar=es_bar, tau=tau)
    else:
        kf = k.tolist() if isinstance(k, np.ndarray) else [float(ki) for ki in k]
        es = E[n - 1] + kf[0] * E[0]
        es_bar = kf[0] * E[1]
        for i in range(1, n - 1):
            es = es + kf[i] * E[i]
            es_bar = es_bar + kf[i] * E[i + 1]
    tau = Yd[n] + gamma * es + es_bar
    return ErrorSignals(E=E, es=es, es_bar=es_bar, tau=tau)


@dataclass
class ControlOutput:
    """Everything one evaluation of the control law produces.

    Attributes
    ----------
    ur : ndarray, shape (m,)
        Virtual control (eq. 48); for Section 4 it is ``G(x) v``.
    v : ndarray, shape (m,)
        Demanded input sent to the actuator.
    signals : ErrorSignals
    phi : ndarray, shape (r,)
        Fuzzy basis at ``Z = x``.
    """

    ur: Array
    v: Array
    signals: ErrorSignals
    phi: Array


@dataclass
class ControllerGains:
    """Tunable gains of the controller (every one may change during a run).

    ``k`` shape (n-1,), ``Lambda`` shape (r, r) symmetric positive definite.
    """

    k: Array
    gamma: float
    beta: float
    Lambda: Array
    delta: float


class AdaptiveFuzzyController:
    """Section 4/5 adaptive fuzzy tracking controller with its weight state ``W``.

    Parameters
    ----------
    plant : Plant
        Supplies ``F``, ``G``, ``n``, ``m``.
    fuzzy : FuzzySystem
        Basis ``phi(Z)`` with ``Z = x``.
    gains : ControllerGains
    W0 : ndarray, shape (r, m)
        Initial weights.
    period : float
        Control period ``T`` [s] for :meth:`update_weights`.
    scheme : {"section5", "section4", "computed_torque", "pd"}
        The baselines ``computed_torque`` and ``pd`` ignore ``Dhat`` and ``W`` whatever
        ``use_observer`` and ``use_fuzzy`` say.
    use_observer, use_fuzzy : bool
        Ablations: ``False`` forces ``Dhat = 0`` / ``W = 0`` with no adaptation.
    """

    def __init__(self, plant: Plant, fuzzy: FuzzySystem, gains: ControllerGains, W0: Array,
                 period: float, scheme: str = "section5", use_observer: bool = True,
                 use_fuzzy: bool = True) -> None:
        if scheme not in SCHEMES:
            raise ConfigError(f"controller scheme must be one of {SCHEMES}, got {scheme!r}")
        self.plant = plant
        self.fuzzy = fuzzy
        self.n, self.m = plant.n, plant.m
        self.scheme = scheme
        self.period = float(period)
        self.use_observer = use_observer
        self.use_fuzzy = use_fuzzy
        #: beyond the paper: radius of the Frobenius ball W is projected onto (0: off; parameter weight_bound)
        self.weight_bound = 0.0
        self.W = np.asarray(W0, dtype=float).reshape(fuzzy.n_rules, self.m).copy()
        self._pd_G: Array | None = None  # the pd baseline's G(x_0), from its first call
        if not self.fuzzy_active:
            self.W[:] = 0.0
        self.set_gains(gains)

    @property
    def observer_active(self) -> bool:
        """Whether ``Dhat`` enters the law: ``use_observer`` and not the ``computed_torque`` baseline."""
        return self.use_observer and self.scheme not in BASELINES

    @property
    def fuzzy_active(self) -> bool:
        """Whether ``W^T phi`` enters the law and ``W`` adapts: ``use_fuzzy`` and not ``computed_torque``."""
        return self.use_fuzzy and self.scheme not in BASELINES

    def set_gains(self, gains: ControllerGains) -> None:
        """Install new gains; they apply from the next call on. ``W`` is kept.

        What the laws need per step is derived here once: ``delta I`` for eq. (41),
        and, when ``Lambda`` is diagonal (the paper's ``0.01 I`` and every scalar or
        length-r ``adaptation_gain``), its negated diagonal as a column, so that
        eq. (51) costs O(r m) element-wise products instead of a dense r x r product.
        """
        self.gains = gains
        Lam = np.asarray(gains.Lambda, dtype=float)
        self._zoh = LinearZOH(gains.beta * Lam, self.period)
        self._delta_I = float(gains.delta) * np.eye(self.m)
        lam = np.diag(Lam)
        diagonal = bool(np.count_nonzero(Lam - np.diag(lam)) == 0)
        self._neg_lambda_col = -lam[:, None] if diagonal else None
        # for the diagonal case, -Lambda and the ZOH's diag(Phi), diag(Gamma) tiled to W's (r, m) shape:
        # same-shape products are cheaper than broadcast ones, and give the same values
        self._w_factors: tuple[Array, Array, Array] | None = None
        if diagonal and self._zoh.decay_col is not None and self._zoh.gain_col is not None:
            self._w_factors = (np.repeat(-lam[:, None], self.m, axis=1), np.repeat(self._zoh.decay_col, self.m, axis=1),
                               np.repeat(self._zoh.gain_col, self.m, axis=1))

    def law(self, x: Array, Yd: Array, dhat: Array, W: Array | None = None) -> ControlOutput:
        """Evaluate the control law at state ``x`` (eqs. 30-31 or 41, 48).

        Raises
        ------
        SingularGainError
            Section 4 only, when ``G(x)`` is singular (condition > 1e12).
        """
        W = self.W if W is None else W
        g = self.gains
        sig = error_signals(x, Yd, g.k, g.gamma, self.n, self.m)
        phi = self.fuzzy.basis(x)
        if self.scheme == "pd":  # Kp e + Kd e' through the model's G(x_0) only (module docstring)
            if self._pd_G is None:
                self._pd_G = np.asarray(self.plant.G(x), dtype=float)
            pd = g.gamma * sig.es + sig.es_bar
            return ControlOutput(ur=pd, v=regularised_solve(self._pd_G, g.delta, pd, self._delta_I), signals=sig, phi=phi)
        ur = sig.tau - self.plant.F(x)  # = -F + tau, eq. (48), bit for bit
        if self.fuzzy_active:
            ur -= W.T @ phi
        if self.observer_active:
            ur -= dhat
        G = self.plant.G(x)
        if self.scheme != "section4":
            v: Array = regularised_solve(G, g.delta, ur, self._delta_I)
        else:
            cond = np.linalg.cond(G)
            if not np.isfinite(cond) or cond > SINGULAR_CONDITION:
                raise SingularGainError(f"G(x) is singular (condition number {cond:.3g}) at x={np.array2string(x, precision=4)}; "
                                        "the Section 4 controller (eq. 30) needs an invertible G, use scheme section5")
            v = np.asarray(np.linalg.solve(G, ur), dtype=float)
        return ControlOutput(ur=ur, v=v, signals=sig, phi=phi)

    def weight_rate(self, W: Array, out: ControlOutput) -> Array:
        """``W' = -Lambda (phi e_s^T + beta W)``, eq. (34)/(51); shape (r, m)."""
        if not self.fuzzy_active:
            return np.zeros_like(W)
        g = self.gains
        inner = out.phi[:, None] * out.signals.es + g.beta * W
        if self._neg_lambda_col is not None:  # diagonal Lambda: element-wise, O(r m)
            rate = np.asarray(self._neg_lambda_col * inner, dtype=float)
        else:
            rate = np.asarray(-g.Lambda @ inner, dtype=float)
        return self.project_rate(W, rate) if self.weight_bound > 0.0 else rate

    def project_rate(self, W: Array, rate: Array) -> Array:
        """Projection of ``W'`` (beyond the paper): on the sphere ``|W|_F = weight_bound`` or outside it, remove
        the outward part ``<W, W'> W / |W|_F^2`` when ``<W, W'> > 0``; shapes (r, m). ``d|W|_F^2/dt <= 0`` there."""
        wn2 = float(np.sum(W * W))
        outward = float(np.sum(W * rate))
        if wn2 >= self.weight_bound ** 2 and outward > 0.0:
            return rate - (outward / wn2) * W
        return rate

    def project(self) -> None:
        """Projection of ``W`` onto the ball ``|W|_F <= weight_bound`` (beyond the paper; after each sampled update)."""
        norm = float(np.linalg.norm(self.W))
        if norm > self.weight_bound:
            self.W = self.W * (self.weight_bound / norm)

    def update_weights(self, out: ControlOutput) -> None:
        """Advance ``W`` one period with ``phi`` and ``e_s`` held (exact ZOH of eq. 51).

        ``W_{k+1} = e^{-beta Lambda T} W_k + (beta Lambda)^-1 (I - e^{-beta Lambda T}) c_k`` with
        ``c_k = -Lambda phi_k e_s,k^T``; for a diagonal ``Lambda`` every factor is element-wise.
        """
        if not self.fuzzy_active:
            return
        outer = out.phi[:, None] * out.signals.es          # phi e_s^T, (r, m)
        if self._w_factors is not None:  # diagonal Lambda: element-wise, the ZOH's call inlined
            neg_lambda, decay, gain = self._w_factors
            self.W = diagonal_weight_update(decay, self.W, outer, neg_lambda, gain)
        else:
            c = -self.gains.Lambda @ outer
            self.W = np.asarray(self._zoh(self.W, c), dtype=float)
        if self.weight_bound > 0.0:
            self.project()
