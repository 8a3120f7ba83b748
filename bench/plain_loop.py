"""The paper scenario's sampled closed loop written again, straightforwardly, from the equations.

This is the "what a user would otherwise write" peer of ``dobc-sim --mode
sampled``, independent of :mod:`dobc_ros.core` (only the parameter file is
shared), so it is also an independent check of the core's arithmetic. It
covers exactly the configuration of ``config/paper_sec5_working.yaml``:
plant eq. (52), Section 5 controller (41), (48), (51), observer (46)-(47)
driven by ``u_r``, diagonal fuzzy rules, sum-of-sines reference.

The same per-sample arithmetic is driven three ways:

* :func:`run_numpy`: a plain numpy loop, RK4 substeps for the plant;
* :func:`run_solve_ivp`: the plant between samples by ``scipy.integrate.solve_ivp``;
* :func:`run_control`: python-control's ``input_output_response`` on a
  discrete-time ``NonlinearIOSystem`` (``dt = T``) whose update integrates the
  plant over one period with RK4, as python-control has no hybrid
  continuous-plant / sampled-controller simulation.

Every run returns the rows of ``dobc-sim``'s CSV (same columns, same order).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]


def expm(A: Array) -> Array:
    """Matrix exponential of a symmetric matrix (K and beta Lambda are), by its eigen-decomposition."""
    lam, Q = np.linalg.eigh(A)
    return (Q * np.exp(lam)) @ Q.T


def _mat(v: Any, m: int) -> Array:
    a = np.asarray(v, dtype=float)
    return np.eye(m) * a[0] if a.size == 1 else (np.diag(a) if a.size == m else a.reshape(m, m))


class PlainLoop:
    """Constants and per-sample functions of the plain implementation.

    Parameters
    ----------
    values : mapping
        Validated parameters (:func:`dobc_ros.core.config.validate`) of the paper scenario.
    """

    def __init__(self, values: Mapping[str, Any]) -> None:
        need = dict(plant="chen2014_eq52", scheme="section5", fuzzy_rules="diagonal", observer_drive="virtual_control",
                    reference_type="sines", use_observer=True, use_fuzzy=True)
        for k, want in need.items():
            if values[k] != want:
                raise ValueError(f"the plain loop covers {k} = {want!r} only, got {values[k]!r}")
        self.n, self.m = 2, 2
        self.T = 1.0 / float(values["control_rate"])
        self.H = float(values["integration_step"])
        self.lower, self.upper = np.asarray(values["saturation_lower"], float), np.asarray(values["saturation_upper"], float)
        self.ug, self.dg, self.ds = float(values["uncertainty_gain"]), float(values["disturbance_gain"]), float(values["disturbance_frequency_scale"])
        self.K = _mat(values["observer_gain"], 2)
        self.k0, self.gamma, self.beta, self.delta = float(values["k"][0]), float(values["gamma"]), float(values["beta"]), float(values["delta"])
        self.c = np.asarray(values["fuzzy_centres"], float)
        w = np.asarray(values["fuzzy_widths"], float)
        self.sig2 = (np.full(self.c.size, w[0]) if w.size == 1 else w) ** 2
        r = self.c.size
        self.Lam = _mat(values["adaptation_gain"], r)
        w0 = np.asarray(values["initial_weights"], float)
        self.W0 = np.full((r, 2), w0[0]) if w0.size == 1 else w0.reshape(r, 2)
        self.x0 = np.asarray(values["initial_state"], float)
        self.zhat0 = np.asarray(values["initial_disturbance_estimate"], float) - self.K @ self.x0[2:]
        a = np.asarray(values["reference_amplitudes"], float).reshape(2, -1)
        self.ra, self.rw = a, np.asarray(values["reference_frequencies"], float).reshape(a.shape)
        self.rp, self.ro = np.asarray(values["reference_phases"], float).reshape(a.shape), np.asarray(values["reference_offsets"], float)
        # exact ZOH of the two linear laws, through the matrix exponential
        I2, Ir = np.eye(2), np.eye(r)
        self.PhiK = expm(-self.K * self.T)
        A = self.beta * self.Lam
        self.PhiW = expm(-A * self.T)
        self.GamW = np.linalg.inv(A) @ (Ir - self.PhiW)
        self.GamK = I2 - self.PhiK

    # ------------------------------------------------------------------ eq. (52)
    @staticmethod
    def F(x: Array) -> Array:
        x11, x12, x21, x22 = x
        return np.array([(1 + x11**2) * x21 + x12 * np.exp(-0.5 * x22), np.sin(x11 * x22) + x21 * x12**2])

    @staticmethod
    def G(x: Array) -> Array:
        x11, x12, x21, x22 = x
        return np.array([[-1 + np.cos(x12 * x22) + np.sin(x11 * x22), 1.0],
                         [1 - np.exp(x12 * x22), 1 - x12 * x22 * np.exp(-x11 * x21)]])

    def rhs(self, t: float, x: Array, u: Array) -> Array:
        """The true plant: ``x_n' = F + G u + dF + d``."""
        x11, x12, x21, x22 = x
        dF = np.array([0.2 * np.sin(0.1 * x11 * x21) + 0.3 * np.sin(0.2 * x12 * x22),
                       0.2 * np.sin(0.1 * x12 * x21) + 0.3 * np.sin(0.2 * x11 * x22)])
        ts = self.ds * t
        d = np.array([0.2 * np.sin(0.5 * x11 * x22) + 0.3 * np.sin(0.2 * np.sqrt(ts) * x12 * x21),
                      0.3 * np.sin(0.25 * x12 * x21) + 0.2 * np.sin(0.2 * np.sqrt(ts + 1) * x11 * x22)])
        acc = self.F(x) + self.G(x) @ u + self.ug * dF + self.dg * d
        return np.concatenate((x[2:], acc))

    def reference(self, t: float) -> Array:
        """``Yd[k] = y_d^(k)(t)``, k = 0..2."""
        Y = np.array([np.sum(self.ra * self.rw**k * np.sin(self.rw * t + self.rp + k * np.pi / 2), axis=1) for k in range(3)])
        Y[0] += self.ro
        return Y

    def law(self, t: float, x: Array, zhat: Array, W: Array, Yd: Array | None = None) -> tuple[Array, ...]:
        """Returns ``(row_without_t, ur, v, u, phi, es)`` at one sample."""
        Yd = self.reference(t) if Yd is None else Yd
        e = Yd[0] - x[:2]
        de = Yd[1] - x[2:]
        es = de + self.k0 * e                                        # eq. (28)
        tau = Yd[2] + self.gamma * es + self.k0 * de                 # eqs. (29), (31)
        mu = np.exp(-0.5 * (x[None, :] - self.c[:, None]) ** 2 / self.sig2[:, None])
        act = mu.prod(axis=1)
        phi = act / act.sum()                                        # eq. (5)
        dhat = zhat + self.K @ x[2:]                                 # eq. (47)
        ur = -self.F(x) - W.T @ phi + tau - dhat                     # eq. (48)
        G = self.G(x)
        v = G.T @ np.linalg.inv(G @ G.T + self.delta * np.eye(2)) @ ur   # eq. (41)
        u = np.clip(v, self.lower, self.upper)                       # eq. (40)
        row = np.concatenate((x, Yd[0], e, v, u, ur, dhat, [np.linalg.norm(W)]))
        return row, ur, v, u, phi, es

    def after(self, x: Array, x_next: Array, zhat: Array, W: Array, ur: Array, phi: Array, es: Array) -> tuple[Array, Array]:
        """Observer and weights from sample k to k+1 (exact ZOH); returns ``(zhat, W)``."""
        dhat = zhat + self.K @ x[2:]
        meas = (x_next[2:] - x[2:]) / self.T - self.F(x) - ur
        dhat_next = self.PhiK @ dhat + self.GamK @ meas
        W_next = self.PhiW @ W + self.GamW @ (-self.Lam @ np.outer(phi, es))
        return dhat_next - self.K @ x_next[2:], W_next

    def rk4(self, t: float, x: Array, u: Array, substeps: int) -> Array:
        h = self.T / substeps
        for i in range(substeps):
            ti = t + i * h
            k1 = self.rhs(ti, x, u)
            k2 = self.rhs(ti + h / 2, x + h / 2 * k1, u)
            k3 = self.rhs(ti + h / 2, x + h / 2 * k2, u)
            k4 = self.rhs(ti + h, x + h * k3, u)
            x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        return x


def _loop(p: PlainLoop, duration: float, advance: Any) -> Array:
    steps = int(round(duration / p.T))
    x, zhat, W = p.x0.copy(), p.zhat0.copy(), p.W0.copy()
    rows = []
    for k in range(steps + 1):
        t = k * p.T
        row, ur, v, u, phi, es = p.law(t, x, zhat, W)
        rows.append(np.concatenate(([t], row)))
        if k == steps:
            break
        x_next = advance(t, x, u)
        zhat, W = p.after(x, x_next, zhat, W, ur, phi, es)
        x = x_next
    return np.array(rows)


def run_numpy(values: Mapping[str, Any], duration: float, substeps: int | None = None) -> Array:
    """The plain numpy loop; ``substeps`` RK4 steps per period (default ``T / H``)."""
    p = PlainLoop(values)
    s = substeps or int(round(p.T / p.H))
    return _loop(p, duration, lambda t, x, u: p.rk4(t, x, u, s))


def run_solve_ivp(values: Mapping[str, Any], duration: float, rtol: float, atol: float, method: str = "RK45") -> Array:
    """The plant between samples by ``solve_ivp`` (one call per control period, ``u`` held)."""
    from scipy.integrate import solve_ivp

    p = PlainLoop(values)

    def advance(t: float, x: Array, u: Array) -> Array:
        sol = solve_ivp(p.rhs, (t, t + p.T), x, method=method, rtol=rtol, atol=atol, args=(u,))
        return sol.y[:, -1]

    return _loop(p, duration, advance)


def run_control(values: Mapping[str, Any], duration: float) -> Array:
    """python-control: ``input_output_response`` of a discrete-time ``NonlinearIOSystem``.

    States ``[x (4), zhat (2), vec W (14)]``, inputs the six reference signals
    ``y_d^(k)_j`` (a time series, python-control's habit), outputs the CSV row.
    """
    import control as ct

    p = PlainLoop(values)
    r = p.c.size
    substeps = int(round(p.T / p.H))

    def split(s: Array) -> tuple[Array, Array, Array]:
        return s[:4], s[4:6], s[6:].reshape(r, 2)

    def updfcn(t: float, s: Array, ref: Array, params: dict[str, Any]) -> Array:
        x, zhat, W = split(s)
        _, ur, v, u, phi, es = p.law(t, x, zhat, W, ref.reshape(3, 2))
        x_next = p.rk4(t, x, u, substeps)
        zhat_next, W_next = p.after(x, x_next, zhat, W, ur, phi, es)
        return np.concatenate((x_next, zhat_next, W_next.ravel()))

    def outfcn(t: float, s: Array, ref: Array, params: dict[str, Any]) -> Array:
        x, zhat, W = split(s)
        return p.law(t, x, zhat, W, ref.reshape(3, 2))[0]

    sys = ct.nlsys(updfcn, outfcn, inputs=6, outputs=17, states=6 + 2 * r, dt=p.T, name="dobc_closed_loop")
    steps = int(round(duration / p.T))
    tk = np.arange(steps + 1) * p.T
    U = np.stack([p.reference(t).ravel() for t in tk], axis=1)
    resp = ct.input_output_response(sys, tk, U, np.concatenate((p.x0, p.zhat0, p.W0.ravel())))
    return np.column_stack((resp.time, resp.outputs.T))
