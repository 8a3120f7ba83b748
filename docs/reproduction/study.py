#!/usr/bin/env python
"""Why the literal Section 6 of Chen, Chen & Wu (2014) fails, and what does work.

Run from the repository root (/work/main) with the project venv:

    python docs/reproduction/study.py            # full study (~15 min on 2 cores)
    python docs/reproduction/study.py --quick    # reduced sweeps (~3 min)

Every number quoted in docs/reproduction/FINDINGS.md is printed by this script.
Simulations go through the public core API only (validate + simulate); the
kinematic analyses (reference path, observer loop gain, "oracle" controller)
reuse the core's plant, reference, regularised inverse and RK4 step.

Results of individual simulations are cached in $DOBC_STUDY_CACHE
(default /tmp/dobc_study_cache), keyed by the parameters, mode, duration and an
md5 of dobc_ros/core/*.py, so a change of the core invalidates the cache.
Use --no-cache to ignore it.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import pickle
import platform
import sys
import time
from multiprocessing import Pool
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from dobc_ros.core.config import load_params_file, validate  # noqa: E402
from dobc_ros.core.controller import regularised_inverse  # noqa: E402
from dobc_ros.core.integrate import rk4_step  # noqa: E402
from dobc_ros.core.plants import Chen2014Plant  # noqa: E402
from dobc_ros.core.reference import chen2014_reference  # noqa: E402
from dobc_ros.core.simulate import simulate  # noqa: E402

OUT = Path(__file__).resolve().parent
CONFIG = ROOT / "config" / "paper_sec5_working.yaml"
DUR = 25.0
TRANSIENT = 5.0
LO0 = np.array([-2.0, -1.5])
HI0 = np.array([1.8, 1.2])
NOSAT = dict(saturation_lower=[-1e9, -1e9], saturation_upper=[1e9, 1e9])
X0_REF = [0.0, 0.0, 0.55, 0.75]     # [yd(0), yd'(0)]

# The chosen working configuration (also written, with comments, to config/paper_sec5_working.yaml)
WORKING = dict(k=[3.0], gamma=3.0, delta=0.0005,
               saturation_lower=[-30.0, -3.75], saturation_upper=[27.0, 3.0])


def band(s1: float, s2: float) -> dict:
    """Paper band with input 1 scaled by s1 and input 2 by s2."""
    return dict(saturation_lower=[float(LO0[0] * s1), float(LO0[1] * s2)],
                saturation_upper=[float(HI0[0] * s1), float(HI0[1] * s2)])


# --------------------------------------------------------------------------- core hash / cache

def core_md5() -> dict[str, str]:
    return {p.name: hashlib.md5(p.read_bytes()).hexdigest()
            for p in sorted((ROOT / "dobc_ros" / "core").glob("*.py"))}


CORE_HASH = hashlib.md5(json.dumps(core_md5(), sort_keys=True).encode()).hexdigest()
CACHE = Path(os.environ.get("DOBC_STUDY_CACHE", "/tmp/dobc_study_cache"))
USE_CACHE = True


def _key(ov: dict, mode: str, dur: float) -> str:
    return hashlib.sha1(json.dumps([ov, mode, dur, CORE_HASH], sort_keys=True).encode()).hexdigest()


# --------------------------------------------------------------------------- metrics

def metrics(ov: dict, mode: str = "sampled", dur: float = DUR, keep: bool = False) -> dict:
    """Simulate ``ov`` (overrides on the paper defaults) and summarise the run."""
    vals, _ = validate(ov)
    t0 = time.time()
    r = simulate(vals, mode, dur)
    cpu = time.time() - t0
    d = r.data
    t = d[:, 0]
    e, v, u = r.column("e"), r.column("v"), r.column("u")
    dh, ur, w = r.column("dhat"), r.column("ur"), r.column("w_norm")[:, 0]
    x = d[:, 1:5]
    lo, hi = np.asarray(vals["saturation_lower"]), np.asarray(vals["saturation_upper"])
    late = t >= TRANSIENT
    nan2 = np.full(2, np.nan)
    m = dict(
        ov=ov, mode=mode, tend=float(t[-1]), diverged=r.divergence is not None,
        why=str(r.divergence) if r.divergence else "",
        emax5=np.abs(e[late]).max(0) if late.any() else nan2,
        emin5s=e[late].min(0) if late.any() else nan2,     # signed range after the transient
        emax5s=e[late].max(0) if late.any() else nan2,
        rms5=np.sqrt((e[late] ** 2).mean(0)) if late.any() else nan2,
        mean5=e[late].mean(0) if late.any() else nan2,
        emax_all=np.abs(e).max(0),
        sat=((v < lo) | (v > hi)).mean(0),
        wmax=float(w.max()), wmin=float(w.min()), wend=float(w[-1]),
        dmax=float(np.abs(dh).max()), urmax=float(np.abs(ur).max()), vmax=float(np.abs(v).max()),
        umax=np.abs(u).max(0), xmax=float(np.abs(x).max()), cpu=cpu,
    )
    m["bounded"] = (not m["diverged"]) and m["tend"] >= dur - 1e-9
    m["meets"] = bool(m["bounded"] and np.all(m["emax5"] <= 0.3) and np.all(m["sat"] >= 0.01))
    if keep:
        m["columns"], m["data"], m["values"] = r.columns, d, vals
    return m


def _job(args: tuple) -> dict:
    ov, mode, dur = args
    path = CACHE / (_key(ov, mode, dur) + ".pkl")
    if USE_CACHE and path.exists():
        with open(path, "rb") as fh:
            return pickle.load(fh)
    m = metrics(ov, mode, dur)
    if USE_CACHE:
        CACHE.mkdir(parents=True, exist_ok=True)
        with open(path, "wb") as fh:
            pickle.dump(m, fh)
    return m


def run_all(cases: list[dict], mode: str = "sampled", dur: float = DUR, jobs: int = 2) -> list[dict]:
    args = [(c, mode, dur) for c in cases]
    if jobs <= 1:
        return [_job(a) for a in args]
    with Pool(jobs) as p:
        return list(p.imap(_job, args))


# --------------------------------------------------------------------------- printing

def f3(a) -> str:
    a = np.atleast_1d(np.asarray(a, dtype=float))
    return "[" + ", ".join("  nan" if not np.isfinite(z) else f"{z:.3f}" for z in a) + "]"


def short(ov: dict) -> str:
    if not ov:
        return "(printed settings)"
    parts = []
    for k, v in ov.items():
        if isinstance(v, list):
            v = "[" + ",".join(f"{z:g}" for z in v) + "]"
        parts.append(f"{k}={v}")
    s = " ".join(parts)
    return (s.replace("saturation_lower", "lo").replace("saturation_upper", "hi")
             .replace("observer_gain", "K").replace("initial_weights", "W0")
             .replace("initial_state", "x0").replace("control_rate", "rate")
             .replace("integration_step", "H"))


HEAD = (f"{'configuration':58s} {'mode':4s} {'t_end':>6s} {'max|e| t>=5':>16s} {'RMS e t>=5':>16s} "
        f"{'sat frac':>14s} {'max|W|':>6s} {'max|Dh|':>8s} {'max|v|':>8s}")


def row(m: dict, label: str | None = None) -> str:
    lab = label if label is not None else short(m["ov"])
    flag = "*" if m["meets"] else ("b" if m["bounded"] else " ")
    return (f"{lab[:58]:58s} {m['mode'][:4]:4s} {m['tend']:6.2f}{flag} {f3(m['emax5']):>16s} {f3(m['rms5']):>16s} "
            f"{f3(m['sat']):>14s} {m['wmax']:6.3f} {m['dmax']:8.3g} {m['vmax']:8.3g}")


def table(ms: list[dict], title: str, labels: list[str] | None = None) -> None:
    print(f"\n### {title}")
    print("flag after t_end: * = bounded and meets the Fig. 3 criteria, b = bounded only")
    print(HEAD)
    for i, m in enumerate(ms):
        print(row(m, labels[i] if labels else None))


# --------------------------------------------------------------------------- kinematic analyses

P = Chen2014Plant()
REF = chen2014_reference()


def box_ls(G: np.ndarray, a: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> tuple[float, np.ndarray]:
    """Exact min ||G u - a|| over the box lo <= u <= hi (m = 2)."""
    try:
        u = np.linalg.solve(G, a)
        if np.all(u >= lo) and np.all(u <= hi):
            return 0.0, u
    except np.linalg.LinAlgError:
        pass
    best, ub = np.inf, np.zeros(2)
    for i in range(2):
        j = 1 - i
        for fix in (lo[i], hi[i]):
            gj = G[:, j]
            r = a - G[:, i] * fix
            uj = np.clip(gj @ r / max(gj @ gj, 1e-300), lo[j], hi[j])
            u = np.empty(2)
            u[i], u[j] = fix, uj
            c = float(np.linalg.norm(G @ u - a))
            if c < best:
                best, ub = c, u
    return best, ub


def reference_analysis(dt: float = 0.001) -> dict:
    """det G, sigma_min, exact input u* and acceleration shortfall along x = [yd, yd']."""
    ts = np.arange(0.0, DUR + 1e-9, dt)
    det, smin, us, vs = [], [], [], []
    for t in ts:
        Y = REF(t, 2)
        x = np.concatenate([Y[0], Y[1]])
        G = P.G(x)
        a = Y[2] - P.F(x) - P.true_lumped(x, t)
        det.append(np.linalg.det(G))
        smin.append(np.linalg.svd(G, compute_uv=False)[-1])
        try:
            us.append(np.linalg.solve(G, a))
        except np.linalg.LinAlgError:
            us.append([np.inf, np.inf])
        vs.append(regularised_inverse(G, 0.05) @ a)
    return dict(t=ts, det=np.array(det), smin=np.array(smin), ustar=np.array(us), vstar=np.array(vs))


def shortfall(ts: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    out = []
    for t in ts:
        Y = REF(t, 2)
        x = np.concatenate([Y[0], Y[1]])
        a = Y[2] - P.F(x) - P.true_lumped(x, t)
        out.append(box_ls(P.G(x), a, lo, hi)[0])
    return np.array(out)


def oracle(args: tuple) -> tuple:
    """Perfect-knowledge pointwise-optimal saturated tracker (NOT the paper's scheme).

    u = argmin_{u in band} || F + G u + dF + d - (yd'' + kd e' + kp e) ||, true dF and d,
    RK4 with H = 1 ms, ZOH at 1 kHz. Returns (args, t_end, max|e| t>=5 or None).
    """
    np.seterr(all="ignore")
    kp, kd, x0, lo, hi = args
    x = np.array(x0, float)
    lo, hi = np.asarray(lo), np.asarray(hi)
    dt = 0.001
    E = []
    for k in range(int(round(DUR / dt))):
        t = k * dt
        Y = REF(t, 2)
        a = Y[2] + kd * (Y[1] - x[2:]) + kp * (Y[0] - x[:2]) - P.F(x) - P.true_lumped(x, t)
        _, u = box_ls(P.G(x), a, lo, hi)
        E.append(Y[0] - x[:2])
        x = rk4_step(lambda tt, xx: P.dynamics(tt, xx, u), t, x, dt)
        if not np.all(np.isfinite(x)) or np.abs(x).max() > 1e3:
            return args, t + dt, None
    E = np.abs(np.array(E))
    return args, DUR, E[int(TRANSIENT / dt):].max(0)


def oracle_trace(kp: float = 4.0, kd: float = 4.0, x0=X0_REF, t_from: float = 3.0, t_to: float = 5.1) -> None:
    """Print the oracle's state, drift F1 and input near its escape with the printed band."""
    np.seterr(all="ignore")
    x = np.array(x0, float)
    dt = 0.001
    print(f"  oracle trace, printed band, kp={kp:g}, kd={kd:g}, x0={list(x0)}:")
    print(f"  {'t':>5s} {'x11':>7s} {'x21':>7s} {'yd1':>7s} {'yd1dot':>7s} {'F1':>8s} {'g11':>7s} {'u':>16s} {'shortfall':>9s}")
    for k in range(int(round(t_to / dt))):
        t = k * dt
        Y = REF(t, 2)
        a = Y[2] + kd * (Y[1] - x[2:]) + kp * (Y[0] - x[:2]) - P.F(x) - P.true_lumped(x, t)
        G = P.G(x)
        res, u = box_ls(G, a, LO0, HI0)
        if t >= t_from - 1e-9 and k % 200 == 0:
            print(f"  {t:5.2f} {x[0]:7.3f} {x[2]:7.3f} {Y[0, 0]:7.3f} {Y[1, 0]:7.3f} {P.F(x)[0]:8.3f} {G[0, 0]:7.3f}"
                  f" {f3(u):>16s} {res:9.3f}")
        x = rk4_step(lambda tt, xx: P.dynamics(tt, xx, u), t, x, dt)
        if not np.all(np.isfinite(x)) or np.abs(x).max() > 1e3:
            print(f"  diverged at t={t + dt:.3f}")
            return


def loop_gain(m: dict) -> dict:
    """Restoring gain of the observer loop along a recorded run.

    With u_r = R - Dhat (eq. 48), v = M u_r (eq. 41), u = sat(v), the observer (46)-(47) gives
    Dhat' = K (F + G sat(M (R - Dhat)) + dF + d - R): Dhat cancels except through the plant,
    and dDhat'/dDhat = -K G S M, S = diag(input i unsaturated). Eigenvalues of G S M are the
    fraction of an observer correction the actuator delivers (1 = full, 0 = pure integrator).
    """
    d, vals = m["data"], m["values"]
    lo, hi = np.asarray(vals["saturation_lower"]), np.asarray(vals["saturation_upper"])
    delta = float(vals["delta"])
    cols = m["columns"]
    iv = [cols.index("v_1"), cols.index("v_2")]
    eig = []
    for rowv in d:
        x, v = rowv[1:5], rowv[iv]
        G = P.G(x)
        S = np.diag(((v >= lo) & (v <= hi)).astype(float))
        ev = np.linalg.eigvals(G @ S @ regularised_inverse(G, delta))
        eig.append(np.sort(np.abs(ev)))
    eig = np.array(eig)
    return dict(t=d[:, 0], eig=eig)


# --------------------------------------------------------------------------- sections

def section_env() -> None:
    print("# dobc_ros reproduction study of Chen, Chen & Wu (2014), Section 6")
    print(f"python {platform.python_version()}, numpy {np.__version__}, {time.strftime('%Y-%m-%d %H:%M:%S')}")
    print("core file md5 (the numbers below belong to this core):")
    for k, v in core_md5().items():
        print(f"  {v}  dobc_ros/core/{k}")


def section_literal(plots: bool) -> dict:
    print("\n## 1. The literal Section 6 settings")
    res = {}
    for mode in ("sampled", "continuous"):
        m = metrics({}, mode, DUR, keep=True)
        res[mode] = m
        print(f"\n{mode}: {m['why'] or 'no divergence'}")
        d, c = m["data"], m["columns"]
        t = d[:, 0]
        col = lambda p: d[:, [i for i, n in enumerate(c) if n.rsplit('_', 1)[0] == p]]  # noqa: E731
        dh, ur, v, e, x = col("dhat"), col("ur"), col("v"), col("e"), d[:, 1:5]
        sat = (v < LO0) | (v > HI0)

        def first(sig, thr):
            idx = np.nonzero(np.abs(sig).max(1) > thr)[0]
            return f"{t[idx[0]]:.3f}" if idx.size else "never"
        print("  first time [s] that a signal's inf-norm exceeds a threshold:")
        print(f"  {'signal':18s}" + "".join(f"{thr:>9g}" for thr in (0.1, 1, 10, 100, 1e3, 1e4, 1e5)))
        for name, sig in (("|Dhat|", dh), ("|u_r|", ur), ("|v|", v), ("|e|", e), ("|x|", x)):
            print(f"  {name:18s}" + "".join(f"{first(sig, thr):>9s}" for thr in (0.1, 1, 10, 100, 1e3, 1e4, 1e5)))
        print(f"  fraction of samples with u1 / u2 saturated: {sat[:, 0].mean():.3f} / {sat[:, 1].mean():.3f};"
              f" first sample with an input inside its band: "
              f"{(f'{t[np.nonzero(~sat.all(1))[0][0]]:.3f} s' if (~sat.all(1)).any() else 'none')}")
        for tt in (0.0, 0.05, 0.1, 0.5, 1.0):
            k = int(round(tt * 1000))
            if k < len(t):
                G = P.G(x[k])
                print(f"  t={tt:4.2f}: x={f3(x[k])} e={f3(e[k])} v={f3(v[k])} Dhat={f3(dh[k])}"
                      f" detG={np.linalg.det(G):.4f} smin={np.linalg.svd(G, compute_uv=False)[-1]:.4f}")
    # initial quantities
    Y = REF(0.0, 2)
    x0 = np.array([0.0, 0.1, -0.1, 0.1])
    e0, ed0 = Y[0] - x0[:2], Y[1] - x0[2:]
    es0 = ed0 + 200 * e0
    tau0 = Y[2] + 50 * es0 + 200 * ed0
    G0 = P.G(x0)
    print(f"\n  at t=0: e={f3(e0)} e'={f3(ed0)} e_s=e'+k0 e={f3(es0)} tau={f3(tau0)}"
          f" (accelerations the band can give are O(1));")
    print(f"  G(x0)={np.array2string(G0, precision=4)}, det={np.linalg.det(G0):.5f},"
          f" sigma_min={np.linalg.svd(G0, compute_uv=False)[-1]:.5f} < sqrt(delta)={np.sqrt(0.05):.3f}")
    # observer identity: Dhat' = K (x_n' - (tau - W^T phi)),  tau - W^T phi = u_r + F + Dhat
    m = res["sampled"]
    d, c = m["data"], m["columns"]
    idx = lambda p: [c.index(f"{p}_1"), c.index(f"{p}_2")]  # noqa: E731
    print("\n  observer as an integrator of the acceleration deficit (sampled literal run):")
    print("  a_dem = tau - W^T phi = u_r + F + Dhat (what the law asks for), a_act = (x2(t+T)-x2(t))/T")
    print(f"  {'t':>5s} {'a_dem':>22s} {'a_act':>18s} {'K(a_act-a_dem)':>22s} {'dDhat/dt observed':>22s}")
    T = 1e-3
    for tt in (0.0, 0.02, 0.05, 0.1, 0.3, 0.6):
        k = int(round(tt / T))
        x = d[k, 1:5]
        a_dem = d[k, idx("ur")] + P.F(x) + d[k, idx("dhat")]
        a_act = (d[k + 1, 3:5] - d[k, 3:5]) / T
        pred = 200.0 * (a_act - a_dem)
        obs = (d[k + 1, idx("dhat")] - d[k, idx("dhat")]) / T
        print(f"  {tt:5.2f} {f3(a_dem):>22s} {f3(a_act):>18s} {f3(pred):>22s} {f3(obs):>22s}")
    print(f"  (observed/predicted = (1-exp(-KT))/(KT) = {-np.expm1(-0.2) / 0.2:.3f}: the sampled observer is the exact"
          " ZOH solution of Dhat' = K(a_act - a_dem) - no Dhat on the right: a pure integrator while u is pinned)")
    dets = np.array([np.linalg.det(P.G(x)) for x in d[:, 1:5]])
    ch = np.nonzero(np.diff(np.sign(dets)) != 0)[0]
    print(f"  det G(x(t)) changes sign along the literal trajectory at t = {', '.join(f'{d[i + 1, 0]:.3f}' for i in ch)} s")
    lg = loop_gain(m)
    ev = lg["eig"]
    print(f"\n  observer loop gain eig(G S M) along the sampled literal run: fraction of samples with both"
          f" eigenvalues < 1e-9 (observer = pure integrator): {(ev.max(1) < 1e-9).mean():.3f}")
    return res


def section_nosat() -> dict:
    print("\n## 2. Literal settings with the saturation removed (band +-1e9)")
    m = metrics(dict(NOSAT), "sampled", DUR, keep=True)
    print(f"  {m['why'] or 'no divergence'}")
    lg = loop_gain(m)
    t, ev = lg["t"], lg["eig"]
    for tt in (0.0, 0.1, 0.3, 0.5):
        k = int(round(tt * 1000))
        if k < len(t):
            x = m["data"][k, 1:5]
            s = np.linalg.svd(P.G(x), compute_uv=False)[-1]
            print(f"  t={tt:.2f}: sigma_min(G)={s:.4f}, eig(G M)={f3(ev[k])} (theory sigma^2/(sigma^2+delta)="
                  f"{s**2 / (s**2 + 0.05):.4f}); |Dhat|={np.abs(m['data'][k, 15:17]).max():.4g}")
    print("  -> in the weak direction of G the delivered fraction is ~1e-3, so the observer integrates the"
          " regularisation error delta (G G^T + delta I)^-1 u_r (eq. 42-44) and Dhat, u_r wind up.")
    return m


def section_reference(quick: bool, jobs: int) -> dict:
    print("\n## 3. The reference path itself (x = [yd, yd'], true dF and d)")
    ra = reference_analysis()
    t, det, us, vs, smin = ra["t"], ra["det"], ra["ustar"], ra["vstar"], ra["smin"]
    sc = np.nonzero(np.diff(np.sign(det)) != 0)[0]
    print(f"  det G changes sign {sc.size} times in 0-25 s (plus det G = 0 exactly at t = 0):"
          f" t = {', '.join(f'{t[i + 1]:.2f}' for i in sc)}")
    print(f"  fraction of time sigma_min(G) < sqrt(delta) = {np.sqrt(0.05):.3f}: {(smin < np.sqrt(0.05)).mean():.3f};"
          f" < 0.1: {(smin < 0.1).mean():.3f}")
    fin = np.isfinite(us[:, 0])
    out = (us < LO0) | (us > HI0)
    print(f"  exact input u* = G^-1 (yd'' - F - dF - d): outside the band {out[:, 0].mean():.3f} (u1),"
          f" {out[:, 1].mean():.3f} (u2) of the time; median |u*| = {f3(np.median(np.abs(us[fin]), 0))},"
          f" max |u*| = {f3(np.abs(us[fin]).max(0))}")
    outv = (vs < LO0) | (vs > HI0)
    print(f"  regularised v* = G^T(GG^T+0.05I)^-1 a: outside the band {outv[:, 0].mean():.3f} / {outv[:, 1].mean():.3f}"
          f" (it stays small because it does NOT deliver a near singular points)")
    ts = np.arange(0.0, DUR + 1e-9, 0.01)
    print("  acceleration shortfall min_{u in band} ||F+Gu+dF+d-yd''|| on the reference (0 = exactly trackable):")
    print(f"  {'band (u1 x s1, u2 x s2)':26s} {'median':>7s} {'p90':>7s} {'max':>7s} {'frac>0.1':>9s} {'frac>0.5':>9s}")
    sf1 = None
    for s1, s2 in ((1, 1), (2, 2), (5, 2), (10, 2), (15, 2.5), (10, 10)):
        sf = shortfall(ts, LO0 * s1, HI0 * s2)
        if (s1, s2) == (1, 1):
            sf1 = sf
        print(f"  {f'x{s1:g}, x{s2:g}':26s} {np.median(sf):7.3f} {np.quantile(sf, .9):7.3f} {sf.max():7.3f}"
              f" {(sf > 0.1).mean():9.3f} {(sf > 0.5).mean():9.3f}")
    print("  paper band, mean shortfall per second: " +
          " ".join(f"{k}:{sf1[(ts >= k) & (ts < k + 1)].mean():.2f}" for k in range(0, 25)))
    print("\n  'oracle' = perfect knowledge of dF and d, u = box-constrained least squares of the desired"
          " acceleration yd'' + kd e' + kp e (not the paper's scheme, a bound-free sanity check):")
    cases = []
    gains = [(4, 4), (100, 20)] if quick else [(1, 2), (4, 4), (25, 10), (100, 20), (10000, 250)]
    bands = [(1, 1)] if quick else [(1, 1), (2, 2), (15, 2.5)]
    for s1, s2 in bands:
        for kp, kd in gains:
            for x0 in ([0.0, 0.1, -0.1, 0.1], X0_REF):
                cases.append((kp, kd, x0, list(LO0 * np.array([s1, s2])), list(HI0 * np.array([s1, s2]))))
    with Pool(jobs) as p:
        for (kp, kd, x0, lo, hi), tend, em in p.imap(oracle, cases):
            print(f"    band lo={f3(lo)} hi={f3(hi)} kp={kp:<6g} kd={kd:<4g} x0={x0}: "
                  + (f"bounded, max|e| t>=5 = {f3(em)}" if em is not None else f"diverged at t={tend:.2f}"))
    print("  x11'' = (1 + x11^2) x21 + ... : once y1 lags near its minimum (yd1 = -1.17 at t = 4.4 s) the drift F1"
          " outgrows what g11 u1 + u2 can give (u1 acts on x21' only through g11 ~ 0.1-0.2, u2 is shared with output 2):")
    oracle_trace()
    return ra


def section_ablations(jobs: int) -> list[dict]:
    cases = [
        {}, dict(NOSAT), dict(NOSAT, delta=0.005), dict(use_fuzzy=False), dict(use_observer=False),
        dict(use_observer=False, use_fuzzy=False, uncertainty_gain=0.0, disturbance_gain=0.0),
        dict(observer_drive="plant_input"), dict(initial_weights=[0.0]), dict(initial_state=X0_REF),
        dict(observer_gain=[2.0]), dict(delta=0.5), dict(delta=0.0005), dict(k=[3.0], gamma=3.0),
        dict(control_rate=2000.0, integration_step=0.0005), band(10, 10), band(15, 2.5),
    ]
    ms = run_all(cases, "sampled", DUR, jobs)
    ms.append(_job(({}, "continuous", DUR)))
    ms.append(_job((dict(NOSAT), "continuous", DUR)))
    table(ms, "4. One lever at a time from the printed settings")
    return ms


GAINS_A = [(200.0, 50.0), (50.0, 20.0), (20.0, 10.0), (5.0, 5.0), (3.0, 3.0), (2.0, 2.0), (1.0, 1.0)]


def section_sweep_a(quick: bool, jobs: int) -> list[dict]:
    gains = [(200.0, 50.0), (5.0, 5.0), (3.0, 3.0)] if quick else GAINS_A
    Ks = [200.0, 20.0] if quick else [200.0, 20.0, 2.0]
    deltas = [0.05, 0.0005] if quick else [0.05, 0.005, 0.0005]
    W0s = [0.2] if quick else [0.2, 0.0]
    x0s = [[0.0, 0.1, -0.1, 0.1], X0_REF]
    cases = [dict(k=[k0], gamma=g, observer_gain=[K], delta=dl, initial_weights=[w], initial_state=x0)
             for k0, g in gains for K in Ks for dl in deltas for w in W0s for x0 in x0s]
    ms = run_all(cases, "sampled", DUR, jobs)
    print(f"\n### 5. Sweep A: printed saturation band, {len(ms)} runs "
          f"(k0,gamma) in {gains} x K in {Ks} x delta in {deltas} x W0 in {W0s} x x0 in {{printed, on reference}}")
    nb = sum(m["bounded"] for m in ms)
    te = np.array([m["tend"] for m in ms])
    print(f"  bounded over 0-25 s: {nb} of {len(ms)}; survival time median {np.median(te):.2f} s, max {te.max():.2f} s")
    best = sorted(ms, key=lambda m: -m["tend"])[:8]
    table(best, "Sweep A, the 8 longest-surviving runs")
    return ms


def section_sweep_b(quick: bool, jobs: int) -> list[dict]:
    bands_ = [(5, 2), (10, 2), (15, 2.5)] if quick else [(2, 2), (5, 2), (10, 1), (10, 2), (15, 2.5), (1e9, 1e9)]
    gains = [(200.0, 50.0), (3.0, 3.0)] if quick else [(200.0, 50.0), (20.0, 10.0), (5.0, 5.0), (3.0, 3.0), (1.0, 1.0)]
    Ks = [200.0] if quick else [200.0, 20.0]
    deltas = [0.05, 0.0005] if quick else [0.05, 0.005, 0.0005]
    cases = [dict(k=[k0], gamma=g, observer_gain=[K], delta=dl, **band(s1, s2))
             for s1, s2 in bands_ for k0, g in gains for K in Ks for dl in deltas]
    ms = run_all(cases, "sampled", DUR, jobs)
    print(f"\n### 6. Sweep B: widened bands, {len(ms)} runs; band (u1 x s1, u2 x s2) in {bands_},"
          f" (k0,gamma) in {gains}, K in {Ks}, delta in {deltas}")
    print(f"  {'band':14s} {'runs':>5s} {'bounded':>8s} {'meets':>6s}   bounded (k0,gamma,K,delta)")
    for s1, s2 in bands_:
        sub = [m for m in ms if m["ov"]["saturation_upper"] == band(s1, s2)["saturation_upper"]]
        ok = [m for m in sub if m["bounded"]]
        lab = ", ".join(f"({m['ov']['k'][0]:g},{m['ov']['gamma']:g},{m['ov']['observer_gain'][0]:g},{m['ov']['delta']:g})"
                        + ("*" if m["meets"] else "") for m in ok)
        print(f"  {f'x{s1:g},x{s2:g}':14s} {len(sub):5d} {len(ok):8d} {sum(m['meets'] for m in sub):6d}   {lab}")
    table([m for m in ms if m["bounded"]], "Sweep B, bounded runs")
    return ms


def section_working(quick: bool, jobs: int, plots: bool) -> dict:
    print("\n## 7. The chosen working configuration")
    vals_file = load_params_file(CONFIG)
    vals, warn = validate(vals_file)
    print(f"  {CONFIG.relative_to(ROOT)} loads and validates; warnings: {warn or 'none'}")
    ov_file = {k: v for k, v in vals_file.items()}
    chk, _ = validate(WORKING)
    same = all(chk[k] == vals[k] for k in chk)
    print(f"  the file equals the defaults + {short(WORKING)}: {same}")
    runs = {}
    for label, ov, mode in (("sampled 1 kHz", ov_file, "sampled"), ("continuous", ov_file, "continuous")):
        runs[label] = metrics(ov, mode, DUR, keep=True)
    extra = [("sampled 2 kHz (H=0.5 ms)", dict(ov_file, control_rate=2000.0, integration_step=0.0005), "sampled")]
    if not quick:
        extra.append(("continuous, H=0.5 ms", dict(ov_file, control_rate=2000.0, integration_step=0.0005), "continuous"))
    for label, ov, mode in extra:
        runs[label] = _job((ov, mode, DUR))
    labels = list(runs)
    table([runs[k] for k in labels], "Working configuration, metrics", labels)
    print(f"\n  {'run':28s} {'e range t>=5 (e1)':>20s} {'e range t>=5 (e2)':>20s} {'mean e t>=5':>16s}"
          f" {'max|u|':>14s} {'||W|| min..max':>14s}")
    for k in labels:
        m = runs[k]
        r1 = "[{:.3f}, {:.3f}]".format(m["emin5s"][0], m["emax5s"][0])
        r2 = "[{:.3f}, {:.3f}]".format(m["emin5s"][1], m["emax5s"][1])
        wr = "{:.3f}..{:.3f}".format(m["wmin"], m["wmax"])
        print(f"  {k:28s} {r1:>20s} {r2:>20s} {f3(m['mean5']):>16s} {f3(m['umax']):>14s} {wr:>14s}")
    for k in labels:
        m = runs[k]
        if "data" in m:
            ee = np.abs(m["data"][:, 7:9])
            kk = ee.argmax(0)
            print(f"  {k:28s} max|e| over 0-25 s incl. transient = {f3(ee.max(0))} at t = {f3(m['data'][kk, 0])}")
    a, b = runs["sampled 1 kHz"], runs["continuous"]
    n = min(len(a["data"]), len(b["data"]))
    ea, eb = a["data"][:n, 7:9], b["data"][:n, 7:9]
    print(f"  sampled vs continuous: max |e_sampled - e_continuous| = {np.abs(ea - eb).max(0)}")
    k0, g = WORKING["k"][0], WORKING["gamma"]
    print(f"  double-counted fuzzy term: W(0)^T phi = 0.2 for each output (uniform W, sum phi = 1) is not"
          f" seen by the observer, so it leaves a bias e -> W^T phi/(k0 gamma) = {0.2 / (k0 * g):.4f};"
          f" measured mean e (t>=5) = {f3(a['mean5'])}")
    for lab, ov in (("W0 = 0", dict(ov_file, initial_weights=[0.0])), ("use_fuzzy = false", dict(ov_file, use_fuzzy=False))):
        mm = _job((ov, "sampled", DUR))
        print(f"    {lab:18s}: mean e (t>=5) = {f3(mm['mean5'])}, max|e| t>=5 = {f3(mm['emax5'])},"
              f" RMS = {f3(mm['rms5'])}, max||W|| = {mm['wmax']:.4f}")
    print(f"  ||W|| with the printed W0 = 0.2: from {a['data'][0, -1]:.4f} to {a['wend']:.4f}"
          f" (sigma-modification time constant 1/(Lambda beta) = {1 / (0.01 * 0.002):.0f} s); Fig. 6 shows 0..0.1")
    if plots:
        plot_working(runs)
    return runs


def section_robust(quick: bool, jobs: int) -> list[dict]:
    W = WORKING
    vary = []
    for g in ([2.0, 5.0] if quick else [1.0, 2.0, 5.0, 7.0]):
        vary.append(dict(W, k=[g], gamma=g))
    if not quick:
        vary += [dict(W, k=[1.5]), dict(W, k=[6.0]), dict(W, gamma=1.5), dict(W, gamma=6.0)]
    for K in ([20.0, 1000.0] if quick else [2.0, 20.0, 100.0, 400.0, 1000.0]):
        vary.append(dict(W, observer_gain=[K]))
    for dl in ([0.0002, 0.002] if quick else [0.0001, 0.0002, 0.001, 0.002, 0.005, 0.05]):
        vary.append(dict(W, delta=dl))
    for s1, s2 in ([(10, 2.5), (15, 2)] if quick else [(7, 2.5), (10, 2.5), (20, 2.5), (15, 1.5), (15, 2), (15, 3)]):
        vary.append(dict(W, **band(s1, s2)))
    vary += [dict(W, initial_weights=[0.0]), dict(W, use_fuzzy=False), dict(W, initial_state=X0_REF)]
    if not quick:
        vary += [dict(W, adaptation_gain=[0.1]), dict(W, adaptation_gain=[0.001]), dict(W, beta=0.02),
                 dict(W, observer_drive="plant_input"), dict(W, use_observer=False),
                 dict(W, uncertainty_gain=0.0, disturbance_gain=0.0)]
    ms = run_all(vary, "sampled", DUR, jobs)
    labels = [short({k: v for k, v in m["ov"].items() if W.get(k) != v}) for m in ms]
    table(ms, "8. Robustness: one lever at a time around the working configuration (sampled 1 kHz)", labels)
    if not quick:
        cont = run_all([dict(W, k=[2.0], gamma=2.0), dict(W, k=[5.0], gamma=5.0), dict(W, delta=0.001),
                        dict(W, observer_gain=[100.0]), dict(W, **band(10, 2.5)), dict(W, initial_weights=[0.0])],
                       "continuous", DUR, jobs)
        table(cont, "8b. Robustness in continuous mode",
              [short({k: v for k, v in m["ov"].items() if W.get(k) != v}) for m in cont])
        ms += cont
    return ms


# --------------------------------------------------------------------------- plots

def _plt():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def plot_literal(res: dict, nosat: dict) -> None:
    plt = _plt()
    fig, ax = plt.subplots(4, 1, figsize=(8, 10), sharex=True)
    for mode, ls in (("sampled", "-"), ("continuous", "--")):
        d, c = res[mode]["data"], res[mode]["columns"]
        t = d[:, 0]
        g = lambda p: d[:, [c.index(f"{p}_1"), c.index(f"{p}_2")]]  # noqa: E731
        for j in range(2):
            lab = f"{j + 1} {mode}"
            ax[0].plot(t, g("e")[:, j], ls, color=f"C{j}", label=f"e{lab}")
            ax[1].plot(t, g("v")[:, j], ls, color=f"C{j}", label=f"v{lab}")
            ax[2].plot(t, g("dhat")[:, j], ls, color=f"C{j}", label=f"Dhat{lab}")
        ax[3].plot(t, [np.linalg.det(P.G(x)) for x in d[:, 1:5]], ls, color="k")
    d = nosat["data"]
    ax[2].plot(d[:, 0], d[:, 15:17], ":", color="k", lw=1)
    ax[0].set_ylabel("e = yd - y")
    ax[1].set_ylabel("demand v")
    ax[1].set_yscale("symlog", linthresh=2)
    ax[2].set_ylabel("Dhat")
    ax[2].set_yscale("symlog", linthresh=1)
    ax[3].set_ylabel("det G(x)")
    ax[3].set_xlabel("t [s]")
    ax[3].set_yscale("symlog", linthresh=0.01)
    for a_ in ax[:3]:
        a_.legend(fontsize=7, ncol=2)
    ax[1].axhspan(-2, 1.8, color="0.85", label="band of u1")
    ax[0].set_title("Literal Section 6 (solid sampled, dashed continuous); dotted black in the\n"
                    "Dhat panel: same settings without saturation (sampled, diverges at 0.53 s)", fontsize=10)
    fig.tight_layout()
    fig.savefig(OUT / "fig_literal_failure.png", dpi=90)
    plt.close(fig)


def plot_reference(ra: dict) -> None:
    plt = _plt()
    t = ra["t"]
    fig, ax = plt.subplots(3, 1, figsize=(8, 8), sharex=True)
    ax[0].plot(t, ra["det"])
    ax[0].axhline(0, color="k", lw=0.5)
    ax[0].set_ylabel("det G(yd, yd')")
    ax[1].plot(t, ra["ustar"][:, 0], color="C0", label="u1*")
    ax[1].plot(t, ra["ustar"][:, 1], color="C1", label="u2*")
    ax[1].set_yscale("symlog", linthresh=2)
    ax[1].axhspan(-2, 1.8, color="C0", alpha=0.15, label="printed band u1")
    ax[1].axhspan(-1.5, 1.2, color="C1", alpha=0.15, label="printed band u2")
    ax[1].legend(fontsize=7, ncol=2)
    ax[1].set_ylabel("u* = G^-1(yd''-F-dF-d)")
    ts = np.arange(0, DUR + 1e-9, 0.01)
    ax[2].plot(ts, shortfall(ts, LO0, HI0), label="printed band")
    ax[2].plot(ts, shortfall(ts, LO0 * np.array([15, 2.5]), HI0 * np.array([15, 2.5])), label="working band")
    ax[2].set_ylabel("accel. shortfall")
    ax[2].set_xlabel("t [s]")
    ax[2].legend()
    ax[0].set_title("Along the reference: singular G, required input vs band")
    fig.tight_layout()
    fig.savefig(OUT / "fig_reference_path.png", dpi=90)
    plt.close(fig)


def plot_working(runs: dict) -> None:
    plt = _plt()
    fig, ax = plt.subplots(3, 2, figsize=(11, 9), sharex=True)
    ax = ax.ravel()
    for label, ls in (("sampled 1 kHz", "-"), ("continuous", "--")):
        m = runs[label]
        d, c = m["data"], m["columns"]
        t = d[:, 0]
        g = lambda p: d[:, [c.index(f"{p}_1"), c.index(f"{p}_2")]]  # noqa: E731
        if ls == "-":
            ax[0].plot(t, g("yd")[:, 0], "k", lw=1, label="y1d")
            ax[1].plot(t, g("yd")[:, 1], "k", lw=1, label="y2d")
        ax[0].plot(t, d[:, 1], ls, label=f"y1 {label}")
        ax[1].plot(t, d[:, 2], ls, label=f"y2 {label}")
        ax[2].plot(t, g("e")[:, 0], ls, color="C2", label=f"e1 {label}")
        ax[2].plot(t, g("e")[:, 1], ls, color="C3", label=f"e2 {label}")
        ax[3].plot(t, g("u")[:, 0], ls)
        ax[4].plot(t, g("u")[:, 1], ls)
        ax[5].plot(t, d[:, c.index("w_norm")], ls)
    ax[0].legend(fontsize=7)
    ax[1].legend(fontsize=7)
    ax[2].legend(fontsize=7, ncol=2)
    ax[2].set_ylabel("e1, e2")
    ax[2].axhline(0.2, color="k", lw=0.5)
    ax[2].axhline(-0.3, color="k", lw=0.5)
    ax[3].set_ylabel("u1 (applied)")
    ax[4].set_ylabel("u2 (applied)")
    ax[5].set_ylabel("||W||")
    fig.suptitle("config/paper_sec5_working.yaml: analogues of Figs 1-6 (solid sampled 1 kHz, dashed continuous);"
                 " e panel lines at +0.2 / -0.3 = Fig. 3 range", fontsize=9)
    for a in ax[4:]:
        a.set_xlabel("t [s]")
    fig.tight_layout()
    fig.savefig(OUT / "fig_working.png", dpi=90)
    plt.close(fig)


# --------------------------------------------------------------------------- main

def main() -> None:
    global USE_CACHE
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="reduced sweeps")
    ap.add_argument("--no-cache", action="store_true", help="recompute every simulation")
    ap.add_argument("--no-plots", action="store_true")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--only", default="", help="comma list of sections to run: env,literal,nosat,ref,abl,a,b,work,robust")
    a = ap.parse_args()
    USE_CACHE = not a.no_cache
    only = set(filter(None, a.only.split(",")))
    want = lambda s: not only or s in only  # noqa: E731
    t0 = time.time()
    plots = not a.no_plots
    if want("env"):
        section_env()
    if want("literal") or want("nosat"):
        lit = section_literal(plots)
        nos = section_nosat()
        if plots:
            plot_literal(lit, nos)
    if want("ref"):
        ra = section_reference(a.quick, a.jobs)
        if plots:
            plot_reference(ra)
    if want("abl"):
        section_ablations(a.jobs)
    if want("a"):
        section_sweep_a(a.quick, a.jobs)
    if want("b"):
        section_sweep_b(a.quick, a.jobs)
    if want("work"):
        section_working(a.quick, a.jobs, plots)
    if want("robust"):
        section_robust(a.quick, a.jobs)
    print(f"\n(total wall time {time.time() - t0:.0f} s)")


if __name__ == "__main__":
    main()
