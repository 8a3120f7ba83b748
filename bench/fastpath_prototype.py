"""What the proposed fast paths in plants.py / controller.py / reference.py would buy (a measurement, not the fix).

Those files belong to another engineer; this script only *measures* the
proposals of docs/PERFORMANCE.md ("Proposals") by swapping prototypes in at run
time, and checks that the result is unchanged:

* ``plant``: :class:`FastChen2014Plant`, eq. (52) evaluated on Python floats
  with :mod:`math` in one fused ``dynamics`` (one array allocation instead of
  ~15 small numpy arrays and ~20 numpy-scalar transcendental calls);
* ``reginv``: eq. (41)'s ``G^T (G G^T + delta I)^-1 u_r`` as one ``solve``
  with a vector right-hand side and a cached ``delta I`` (closed form for m = 2);
* ``reference``: the sum of sines of all derivative orders in one ``sin`` call.

Usage::

    python bench/fastpath_prototype.py [--duration 5] [--repeats 5]
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _common import CONFIG, header, stats  # noqa: E402

from dobc_ros.core import controller, plants, reference  # noqa: E402
from dobc_ros.core.config import load_params_file, validate  # noqa: E402
from dobc_ros.core.simulate import simulate  # noqa: E402


class FastChen2014Plant(plants.Chen2014Plant):
    """Eq. (52) with a fused, float-based ``dynamics`` (same arithmetic as :class:`Chen2014Plant`)."""

    name = "chen2014_eq52_fastproto"

    def dynamics(self, t: float, x: Any, u: Any) -> Any:
        x11, x12, x21, x22 = x.tolist()
        u1, u2 = u.tolist()
        sin, exp = math.sin, math.exp
        F1 = (1.0 + x11**2) * x21 + x12 * exp(-0.5 * x22)
        F2 = sin(x11 * x22) + x21 * x12**2
        G11 = -1.0 + math.cos(x12 * x22) + sin(x11 * x22)
        G21 = 1.0 - exp(x12 * x22)
        G22 = 1.0 - x12 * x22 * exp(-x11 * x21)
        dF1 = 0.2 * sin(0.1 * x11 * x21) + 0.3 * sin(0.2 * x12 * x22)
        dF2 = 0.2 * sin(0.1 * x12 * x21) + 0.3 * sin(0.2 * x11 * x22)
        ts = self.disturbance_frequency_scale * t
        d1 = 0.2 * sin(0.5 * x11 * x22) + 0.3 * sin(0.2 * math.sqrt(ts) * x12 * x21)
        d2 = 0.3 * sin(0.25 * x12 * x21) + 0.2 * sin(0.2 * math.sqrt(ts + 1.0) * x11 * x22)
        ug, dg = self.uncertainty_gain, self.disturbance_gain
        return np.array([x21, x22, F1 + (G11 * u1 + u2) + (ug * dF1 + dg * d1), F2 + (G21 * u1 + G22 * u2) + (ug * dF2 + dg * d2)])


def fast_regularised_inverse_factory() -> Any:
    """``regularised_inverse`` returning a matrix as before, but without ``np.eye``/``np.linalg.solve`` overhead for m = 2."""
    original = controller.regularised_inverse

    def reginv(G: Any, delta: float) -> Any:
        if G.shape != (2, 2):
            return original(G, delta)
        A = G @ G.T
        a, b, c, d = A[0, 0] + delta, A[0, 1], A[1, 0], A[1, 1] + delta
        det = a * d - b * c
        inv = np.array([[d, -b], [-c, a]]) / det
        return G.T @ inv

    return reginv


def fast_sines_call(self: Any, t: float, order: int) -> Any:
    k = np.arange(order + 1)[:, None, None]
    out = np.sum(self.a * self.w ** k * np.sin(self.w * t + self.p + 0.5 * np.pi * k), axis=2)
    out[0] += self.offsets
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", type=Path, default=CONFIG)
    ap.add_argument("--duration", type=float, default=5.0)
    ap.add_argument("--repeats", type=int, default=5)
    a = ap.parse_args(argv)
    header(f"fastpath_prototype: {a.config.name}, {a.duration:g} s, {a.repeats} repeats")
    base, _ = validate(load_params_file(a.config))
    plants.BUILTIN_PLANTS[FastChen2014Plant.name] = FastChen2014Plant
    original_reginv, original_sines = controller.regularised_inverse, reference.SumOfSines.__call__

    def configure(plant: bool, reginv: bool, ref: bool) -> dict[str, Any]:
        controller.regularised_inverse = fast_regularised_inverse_factory() if reginv else original_reginv
        reference.SumOfSines.__call__ = fast_sines_call if ref else original_sines  # type: ignore[method-assign]
        return validate(dict(base, plant=FastChen2014Plant.name if plant else base["plant"]))[0]

    cases = {"as is": (False, False, False), "+ fused plant dynamics": (True, False, False),
             "+ eq. (41) closed form": (True, True, False), "+ vectorised reference": (True, True, True)}
    times: dict[str, list[float]] = {k: [] for k in cases}
    ref_data = None
    worst = 0.0
    for _ in range(a.repeats):
        for name, flags in cases.items():
            values = configure(*flags)
            t0 = time.perf_counter()
            data = simulate(values, "sampled", a.duration).data
            times[name].append(time.perf_counter() - t0)
            ref_data = data if ref_data is None else ref_data
            worst = max(worst, float(np.max(np.abs(data - ref_data))))
    configure(False, False, False)
    steps = int(round(a.duration * float(base["control_rate"]))) + 1
    md0 = stats(times["as is"])[1]
    print("\n| simulate() with | min [s] | median [s] | us/step | speed-up |")
    print("|---|---|---|---|---|")
    for name in cases:
        lo, md = stats(times[name])
        print(f"| {name} | {lo:.3f} | {md:.3f} | {1e6 * md / steps:.0f} | {md0 / md:.2f} |")
    print(f"\nmax abs difference of any run from 'as is' over every column: {worst:.2e}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
