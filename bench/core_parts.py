"""Cost of each part of a control step, this tree against a baseline checkout, side by side.

Each part is timed with ``timeit`` in a child process per tree (``PYTHONPATH``
= the tree), the trees alternating repeat after repeat, on the paper scenario's
objects at a representative state (``config/paper_sec5_working.yaml``):

* ``plant.dynamics`` (eq. 52, one call) and ``PlantStepper.advance`` (RK4, one period);
* ``ctrl.law`` (eqs. 28-31, 41, 48) and eq. (41) alone;
* ``ctrl.update_weights`` (eq. 51) with 7 rules and with the 2401-rule grid;
* ``obs.update`` (eqs. 46-47);
* the reference ``y_d^(0..2)(t)``: one call, and per sample when evaluated on the time grid in blocks;
* ``write_csv`` of a 25 001-row run.

Usage::

    python bench/core_parts.py [--baseline-tree DIR] [--repeats 5] [--json out.json]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

from _common import CONFIG, ROOT, header, stats

# Runs inside the child: prints one JSON line {part: seconds per call}.
_CHILD = r'''
import json, sys, timeit, tempfile, os
import numpy as np
from dobc_ros.core import controller as C
from dobc_ros.core.build import build_controller, build_observer, build_plant, build_reference
from dobc_ros.core.config import load_params_file, validate
from dobc_ros.core.records import write_csv
from dobc_ros.core.step import build_plant_stepper
scale = float(sys.argv[2])
v, _ = validate(load_params_file(sys.argv[1]))
plant, ctrl, obs, ref = build_plant(v), build_controller(v), build_observer(v), build_reference(v)
stepper = build_plant_stepper(v, plant)
x = np.array([0.35, -0.2, 0.6, 0.25]); Yd = ref(0.3, 2); dhat = obs.estimate(x)
out = ctrl.law(x, Yd, dhat); u = stepper.apply(out.v); x1 = stepper.advance(0.3, x, u)
G = ctrl.plant.G(x)
solve = (lambda: C.regularised_solve(G, 5e-4, out.ur)) if hasattr(C, "regularised_solve") else \
        (lambda: C.regularised_inverse(G, 5e-4) @ out.ur)
grid = build_controller(validate(dict(v, fuzzy_rules="grid"))[0])
gout = grid.law(x, Yd, dhat)
W0, G0 = ctrl.W.copy(), grid.W.copy()
ts = np.arange(1000) * 1e-3
table = (lambda: ref.table(ts, 2)) if hasattr(ref, "table") else (lambda: [ref(t, 2) for t in ts])
data = np.random.default_rng(0).standard_normal((25001, 18))
tmp = os.path.join(tempfile.mkdtemp(), "run.csv")
parts = {
    "plant.dynamics (eq. 52)": (lambda: plant.dynamics(0.3, x, u), 20000),
    "PlantStepper.advance (RK4, one period)": (lambda: stepper.advance(0.3, x, u), 5000),
    "ctrl.law (eqs. 28-31, 41, 48)": (lambda: ctrl.law(x, Yd, dhat), 5000),
    "eq. (41) alone, m = 2": (solve, 20000),
    "ctrl.update_weights, 7 rules": (lambda: ctrl.update_weights(out), 10000),
    "ctrl.update_weights, 2401 rules": (lambda: grid.update_weights(gout), 20),
    "obs.update (eqs. 46-47)": (lambda: obs.update(x, x1, out.ur), 10000),
    "reference y_d^(0..2), one call": (lambda: ref(0.3, 2), 10000),
    "reference per sample, blocks of 1000": (table, 20),
    "write_csv, 25001 x 18": (lambda: write_csv(tmp, ["c"] * 18, data), 1),
}
res = {}
for name, (fn, number) in parts.items():
    number = max(1, int(number * scale))
    res[name] = min(timeit.repeat(fn, number=number, repeat=3)) / number / (1000 if "blocks" in name else 1)
ctrl.W, grid.W = W0, G0
print(json.dumps(res))
'''


def child(tree: Path, config: Path, scale: float) -> dict[str, float]:
    env = dict(os.environ, PYTHONPATH=str(tree))
    p = subprocess.run([sys.executable, "-c", _CHILD, str(config), str(scale)], env=env, cwd=tree, capture_output=True,
                       text=True, check=True)
    result: dict[str, float] = json.loads(p.stdout.strip().splitlines()[-1])
    return result


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", type=Path, default=CONFIG)
    ap.add_argument("--baseline-tree", type=Path, help="another checkout of dobc_ros (the 'before')")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--scale", type=float, default=1.0, help="multiplies the number of calls per timing")
    ap.add_argument("--json", type=Path)
    a = ap.parse_args(argv)
    header(f"core_parts: {a.config.name}, {a.repeats} repeats")
    trees = {"after": ROOT} | ({"before": a.baseline_tree} if a.baseline_tree else {})
    runs: dict[str, list[dict[str, float]]] = {k: [] for k in trees}
    for _ in range(a.repeats):
        for name, tree in trees.items():
            runs[name].append(child(tree, a.config, a.scale))
    parts = list(runs["after"][0])
    cols = ["before min", "before median"] if "before" in trees else []
    print("\n| part | " + " | ".join(c + " [us]" for c in cols + ["after min", "after median"])
          + (" | speed-up (medians) |" if cols else " |"))
    print("|---" * (2 + len(cols) + (1 if cols else 0)) + "|")
    rows = []
    for part in parts:
        cells, row = [], {"part": part}
        meds = {}
        for name in ("before", "after"):
            if name in runs:
                lo, md = stats([r[part] for r in runs[name]])
                cells += [f"{1e6 * lo:.2f}", f"{1e6 * md:.2f}"]
                row[name] = [1e6 * r[part] for r in runs[name]]
                meds[name] = md
        speed = f" | {meds['before'] / meds['after']:.1f}x" if "before" in meds else ""
        print(f"| {part} | " + " | ".join(cells) + speed + " |")
        rows.append(row)
    if a.json:
        a.json.write_text(json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
