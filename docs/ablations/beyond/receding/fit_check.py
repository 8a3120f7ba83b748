"""How well a state-dependent model predicts the lumped disturbance along a run (docs/BEYOND_THE_PAPER.md §6.4).

Reads a case CSV of run.py (states, Dhat; every 20 ms; up to ``--until`` s, before any escape), computes the
true lumped disturbance dF + d of eq. (52) at the recorded (x, t), and compares two predictions of it tau s
ahead made at every time t_k after 5 s: *held* (Dhat(t_k), what model ``nominal`` plans with) and *learned*
(Dhat(t_k) + Theta_k^T (psi(x(t_k + tau)) - psi(x(t_k))), what model ``learned`` plans with, Theta_k fitted on
line by :class:`dobc_ros.analysis.learned.RecursiveLeastSquares` to the pairs (x, Dhat) seen up to t_k, every
20 ms here against every 10 ms in the controller). The predicted path here is the one the plant took, so this
isolates the model's error from the plan's. Also: the residual of a batch least-squares fit over the whole
run with polynomial bases of degree 1-4 (in-sample), i.e. how much of dF + d such a basis can hold at all.

    python docs/ablations/beyond/receding/fit_check.py docs/ablations/beyond/receding/printed_learned_N40_r1.csv --until 23
    python docs/ablations/beyond/receding/fit_check.py printed_learned_N100_r1_from-printed_learned_N100_r1.csv \
        --learn-from printed_learned_N100_r1.csv --between 5 12     # the fit started from an earlier run's log (§6.5)
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from dobc_ros.analysis.learned import RecursiveLeastSquares, feature_count, monomials, quadratic_features, replayed_fit_from_csv
from dobc_ros.core.build import build_plant
from dobc_ros.core.config import load_params_file, validate
from dobc_ros.core.labels import state_labels
from dobc_ros.core.records import columns_of, read_csv

ROOT = Path(__file__).resolve().parents[4]
TAUS = (0.5, 1.0, 2.0, 4.0)


def polynomial(x: np.ndarray, degree: int) -> np.ndarray:
    """:func:`dobc_ros.analysis.learned.polynomial_features` of every row of ``x``, shape (N, features)."""
    return np.column_stack([np.ones(len(x))] + [np.prod(x[:, list(c)], axis=1) for c in monomials(x.shape[1], degree)])


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("csv", type=Path)
    ap.add_argument("--until", type=float, default=25.0, help="use t < UNTIL only (before an escape)")
    ap.add_argument("--between", type=float, nargs=2, metavar=("A", "B"), default=None,
                    help="predictions made at t_k in (A, B] only (default: t_k > 5 s)")
    ap.add_argument("--learn-from", type=Path, default=None, metavar="CSV",
                    help="also the fit started from this earlier log, as run.py --learn-from")
    a = ap.parse_args(argv)
    plant = build_plant(validate(load_params_file(ROOT / "config" / "paper_sec5.yaml"))[0])
    cols, data = read_csv(a.csv)
    data = data[data[:, 0] < a.until]
    t, x, dhat = data[:, 0], data[:, [cols.index(c) for c in state_labels(2, 2)]], columns_of(cols, data, "dhat")
    step = float(np.median(np.diff(t)))
    lumped = np.array([plant.true_lumped(xx, tt) for xx, tt in zip(x, t)])
    psi = np.array([quadratic_features(xx) for xx in x])
    rms = lambda v: np.sqrt(np.mean(np.square(v), axis=0))  # noqa: E731
    print(f"{a.csv.name}, t < {a.until:g} s: std of dF + d {np.round(lumped.std(axis=0), 4).tolist()}, "
          f"observer error rms {np.round(rms(dhat - lumped), 4).tolist()}")
    window = f"t in ({a.between[0]:g}, {a.between[1]:g}] s" if a.between else "t > 5 s"
    lo, hi = a.between if a.between else (5.0, np.inf)
    starts: list[tuple[str, RecursiveLeastSquares]] = [
        (f"memory {memory:g} s", RecursiveLeastSquares(feature_count(x.shape[1]), dhat.shape[1], 1.0 - step / memory))
        for memory in (5.0, 10.0, 25.0)]
    if a.learn_from:  # the fit of run.py --learn-from: replayed over the earlier log, then on with this one
        prior = replayed_fit_from_csv(a.learn_from, 10.0)
        prior.forgetting = 1.0 - step / 10.0
        starts.append((f"memory 10 s, started from {a.learn_from.name}", prior))
    for label, fit in starts:
        errs: dict[float, tuple[list[np.ndarray], list[np.ndarray]]] = {tau: ([], []) for tau in TAUS}
        for k in range(len(t)):
            if lo < t[k] <= hi:
                for tau, (held, learned) in errs.items():
                    j = k + int(round(tau / step))
                    if j < len(t):
                        held.append(dhat[k] - lumped[j])
                        change = fit.predict(psi[j] - psi[k])
                        learned.append(dhat[k] + change - lumped[j])
            fit.update(psi[k], dhat[k])
        print(f"{label}, rms prediction error over {window} (e1 / e2): " + "; ".join(
            f"tau {tau:g} s held {fmt(rms(np.array(h)))} learned {fmt(rms(np.array(lr)))}" for tau, (h, lr) in errs.items()))
    for degree in (1, 2, 3, 4):
        P = polynomial(x, degree)
        theta, *_ = np.linalg.lstsq(P, lumped, rcond=None)
        print(f"batch fit, degree {degree} ({P.shape[1]} features): residual rms {fmt(rms(lumped - P @ theta))}")
    return 0


def fmt(v: np.ndarray) -> str:
    return " / ".join(f"{x:.3f}" for x in v)


if __name__ == "__main__":
    sys.exit(main())
