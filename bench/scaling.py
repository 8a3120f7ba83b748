"""Benchmark 4: cost of one control step as the fuzzy rule count and the number of outputs grow.

One "control step" is what ``dobc-sim --mode sampled`` does per sample (and the
four nodes do between them): reference, ``Dhat = zhat + K x_n``, the control
law (fuzzy basis, ``W^T phi``, eq. (41)), the exact-ZOH weight update, RK4 of
the plant over one period and the observer update. Cost = wall time of
:func:`dobc_ros.core.simulate.simulate` / number of samples (min and median
over repeats), plus the law alone and the weight update alone.

* rules: the paper plant (4 fuzzy inputs) with 7 rules (diagonal, the paper's),
  49 rules (diagonal, 49 centres) and 7^4 = 2401 rules (``fuzzy_rules: grid``,
  7 centres on each of the 4 inputs);
* outputs: a generic plant defined here (``n = 2``, any ``m``:
  ``x_2' = -x_2 - sin x_1 + G u + d(t)`` with a constant, well-conditioned ``G``),
  m = 2, 4, 8, 7 diagonal rules.

Usage::

    python bench/scaling.py [--duration 1] [--repeats 5]
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

import numpy as np
from _common import CONFIG, header, stats

from dobc_ros.core import plants
from dobc_ros.core.build import build_controller, build_observer, build_reference
from dobc_ros.core.config import load_params_file, validate
from dobc_ros.core.simulate import simulate


class GenericPlant(plants.Plant):
    """``n = 2``, any ``m``: ``x_2' = -x_2 - sin(x_1) + G u + 0.1 sin(t + j)``, ``G = I + 0.2 R`` (fixed R)."""

    name = "bench_generic"
    n = 2
    m = 2

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        rng = np.random.default_rng(3)
        self._G = np.eye(self.m) + 0.2 * rng.standard_normal((self.m, self.m)) / np.sqrt(self.m)
        self._phase = np.arange(self.m, dtype=float)

    def F(self, x: np.ndarray) -> np.ndarray:
        return -x[self.m:] - np.sin(x[:self.m])

    def G(self, x: np.ndarray) -> np.ndarray:
        return self._G

    def d(self, x: np.ndarray, t: float) -> np.ndarray:
        return 0.1 * np.sin(t + self._phase)


def generic_values(base: dict[str, Any], m: int) -> dict[str, Any]:
    """Parameters of the generic plant with ``m`` outputs (registered under ``bench_generic_m{m}``)."""
    name = f"bench_generic_m{m}"
    plants.BUILTIN_PLANTS[name] = type(f"GenericPlantM{m}", (GenericPlant,), {"name": name, "m": m})
    v = dict(base)
    v.update(plant=name, m=m, initial_state=[0.1] * m + [0.0] * m, saturation_lower=[-10.0] * m, saturation_upper=[10.0] * m,
             initial_disturbance_estimate=[0.0] * m, reference_amplitudes=[0.5] * m, reference_frequencies=[1.0] * m,
             reference_phases=[0.3 * j for j in range(m)], reference_offsets=[0.0] * m, initial_weights=[0.0])
    return validate(v)[0]


def per_step(values: dict[str, Any], duration: float, repeats: int) -> dict[str, float]:
    """Wall time per control step of the whole sampled loop, of the law and of the weight update [us]."""
    steps = int(round(duration * float(values["control_rate"]))) + 1
    loop = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        res = simulate(values, "sampled", duration)
        loop.append((time.perf_counter() - t0) / steps)
        if res.divergence is not None:
            raise RuntimeError(f"scaling case diverged: {res.divergence}")
    ctrl, obs, ref = build_controller(values), build_observer(values), build_reference(values)
    x = np.asarray(values["initial_state"], dtype=float)
    Yd, dhat = ref(0.1, int(values["n"])), obs.estimate(x)
    n_calls = max(20, min(2000, steps))
    law, upd = [], []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(n_calls):
            out = ctrl.law(x, Yd, dhat)
        law.append((time.perf_counter() - t0) / n_calls)
        t0 = time.perf_counter()
        for _ in range(n_calls):
            ctrl.update_weights(out)
        upd.append((time.perf_counter() - t0) / n_calls)
    (lmin, lmed), cmed, umed = stats(loop), stats(law)[1], stats(upd)[1]
    return dict(step_min_us=1e6 * lmin, step_median_us=1e6 * lmed, law_median_us=1e6 * cmed, weights_median_us=1e6 * umed,
                rules=ctrl.fuzzy.n_rules, m=int(values["m"]))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", type=Path, default=CONFIG)
    ap.add_argument("--duration", type=float, default=1.0, help="simulated seconds per timing (1 kHz)")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--json", type=Path)
    a = ap.parse_args(argv)
    header(f"scaling: {a.duration:g} s per timing, {a.repeats} repeats")
    base, _ = validate(load_params_file(a.config))
    centres7 = list(base["fuzzy_centres"])
    cases = {
        "paper plant, 7 rules (diagonal)": base,
        "paper plant, 49 rules (diagonal, 49 centres)": validate(dict(base, fuzzy_centres=list(np.linspace(-1.5, 1.5, 49))))[0],
        "paper plant, 2401 rules (grid 7^4)": validate(dict(base, fuzzy_rules="grid", fuzzy_centres=centres7))[0],
    }
    for m in (2, 4, 8):
        cases[f"generic plant, m = {m}, 7 rules"] = generic_values(base, m)
    rows = []
    print("\n| case | rules r | outputs m | step min [us] | step median [us] | law median [us] | weight update median [us] |")
    print("|---|---|---|---|---|---|---|")
    for name, values in cases.items():
        r = per_step(values, a.duration, a.repeats)
        rows.append(dict(case=name, **r))
        print(f"| {name} | {r['rules']} | {r['m']} | {r['step_min_us']:.0f} | {r['step_median_us']:.0f} | {r['law_median_us']:.0f} | "
              f"{r['weights_median_us']:.0f} |", flush=True)
    if a.json:
        a.json.write_text(json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
