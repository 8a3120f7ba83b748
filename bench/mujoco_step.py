"""Cost of the MuJoCo plant per 1 kHz control period against the nodes' work per period.

A closed-loop run of ``config/two_link_urdf.yaml`` (URDF model via Pinocchio in the observer and
the controller, MuJoCo as the true plant), timed part by part on every sample with
``time.perf_counter``:

* plant: ``MujocoStepper.advance`` over one period (``T / timestep`` ``mj_step`` calls with the
  wrench and the ZOH input, plus reading x back) -- what the plant simulator node does per period;
* nodes' work: reference ``y_d(t)`` + observer ``estimate`` / ``update`` + controller ``law`` /
  ``update_weights`` -- the core compute of the reference generator, observer and controller nodes
  per period (without rclpy's message handling, which docs/PERFORMANCE.md measures separately);
* for comparison, the same loop with the library arm (``plant: two_link_arm``, closed-form model,
  RK4 plant with ``model_error: 0.2``), i.e. what Pinocchio and MuJoCo cost against our numpy code;
* ``mujoco.mj_step`` alone and one ``UrdfPlant`` evaluation at a new state (Pinocchio ``crba`` +
  ``nonLinearEffects`` + the 2 x 2 inverse), with ``timeit``.

Per-sample times are summarised as min / median / 99th percentile over all samples of all repeats.

Usage::

    python bench/mujoco_step.py [--duration 5] [--repeats 3] [--json out.json]
"""

from __future__ import annotations

import argparse
import json
import os
import time
import timeit
from typing import Any

import numpy as np
from _common import ROOT, header, stats

ROBOT_CONFIG = ROOT / "config" / "two_link_urdf.yaml"


def _values(library: bool) -> dict[str, Any]:
    from dobc_ros.core.config import load_params_file, validate

    params = load_params_file(ROBOT_CONFIG)
    if library:  # the same loop with the closed-form arm: model two_link_arm, RK4 true plant with a 20 % payload error
        params.update(plant="two_link_arm", true_plant="", model_error=0.2, mjcf_file="", urdf_file="",
                      wrench_body="", wrench=[0.0] * 6)
    return validate(params)[0]


def closed_loop(values: dict[str, Any], duration: float) -> dict[str, np.ndarray]:
    """One sampled closed-loop run; per-sample seconds of the plant period and of the nodes' work."""
    from dobc_ros.core.build import build_controller, build_observer, build_plant, build_reference, period
    from dobc_ros.core.step import build_plant_stepper

    stepper = build_plant_stepper(values, build_plant(values))
    obs, ctrl, ref = build_observer(values), build_controller(values), build_reference(values)
    T = period(values)
    x = np.asarray(values["initial_state"], dtype=float).copy()
    steps = int(round(duration / T))
    plant_s, nodes_s = np.empty(steps), np.empty(steps)
    clock = time.perf_counter
    for k in range(steps):
        t = k * T
        t0 = clock()
        Yd = ref(t, 2)
        dhat = obs.estimate(x)
        out = ctrl.law(x, Yd, dhat)
        u = stepper.apply(out.v)
        ctrl.update_weights(out)
        t1 = clock()
        x_next = stepper.advance(t, x, u)
        t2 = clock()
        obs.update(x, x_next, out.ur)
        t3 = clock()
        x = x_next
        plant_s[k], nodes_s[k] = t2 - t1, (t1 - t0) + (t3 - t2)
    if not np.all(np.isfinite(x)):
        raise RuntimeError("the benchmark run diverged")
    return {"plant": plant_s, "nodes": nodes_s}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=5.0, help="simulated seconds per run (default 5)")
    ap.add_argument("--repeats", type=int, default=3, help="runs per loop, alternating (default 3)")
    ap.add_argument("--json", help="write the numbers here")
    a = ap.parse_args()
    os.chdir(ROOT)  # the config's model paths are relative to the repository root
    import mujoco

    from dobc_ros.core.build import build_model, build_plant

    header("MuJoCo plant vs the nodes' work per 1 kHz period (config/two_link_urdf.yaml)")
    print(f"mujoco {mujoco.__version__}; duration {a.duration:g} s x {a.repeats} repeats per loop")
    loops = {"urdf + mujoco": _values(False), "library arm (numpy)": _values(True)}
    samples: dict[str, dict[str, list[float]]] = {name: {"plant": [], "nodes": []} for name in loops}
    for _ in range(a.repeats):  # the loops alternate, repeat after repeat
        for name, values in loops.items():
            run = closed_loop(values, a.duration)
            for part, s in run.items():
                samples[name][part].extend(s.tolist())
    rows: dict[str, Any] = {}
    print("\n| loop | part | min [us] | median [us] | p99 [us] | median / 1 ms period |")
    print("|---|---|---|---|---|---|")
    for name, parts in samples.items():
        for part, s in parts.items():
            arr = np.asarray(s)
            lo, med = stats(s)
            p99 = float(np.percentile(arr, 99))
            rows[f"{name}: {part}"] = {"min_s": lo, "median_s": med, "p99_s": p99, "samples": arr.size}
            print(f"| {name} | {part} | {lo * 1e6:.1f} | {med * 1e6:.1f} | {p99 * 1e6:.1f} | {med / 1e-3:.1%} |")
    # the two library calls alone
    values = loops["urdf + mujoco"]
    stepper_plant = build_plant(values)
    model, data = stepper_plant.robot.model, mujoco.MjData(stepper_plant.robot.model)
    urdf = build_model(values)
    rng = np.random.default_rng(0)
    xs = rng.uniform(-1.0, 1.0, (1000, 4))
    it = iter(range(10**9))

    def urdf_eval() -> None:
        x = xs[next(it) % 1000]
        urdf.F(x)
        urdf.G(x)

    single = {"mujoco.mj_step (one 1 ms step)": (lambda: mujoco.mj_step(model, data), 5000),
              "UrdfPlant F + G at a new x (Pinocchio)": (urdf_eval, 5000)}
    print("\n| call | min [us] | median [us] |")
    print("|---|---|---|")
    for label, (fn, number) in single.items():
        times = [t / number for t in timeit.repeat(fn, number=number, repeat=max(3, a.repeats))]
        lo, med = stats(times)
        rows[label] = {"min_s": lo, "median_s": med}
        print(f"| {label} | {lo * 1e6:.2f} | {med * 1e6:.2f} |")
    print("loadavg after:", open("/proc/loadavg").read().split()[:3])
    if a.json:
        with open(a.json, "w") as f:
            json.dump(rows, f, indent=1)


if __name__ == "__main__":
    main()
