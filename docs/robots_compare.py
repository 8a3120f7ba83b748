"""The comparison of docs/ROBOTS.md ("Schemes on the MuJoCo arm"): dobc-compare on config/two_link_urdf.yaml.

    python docs/robots_compare.py -o docs/robots            # ~1 min on 2 cores

Runs ``dobc-compare --ablations --save-runs`` on the URDF/MuJoCo example with a 1 N m torque pulse at the
shoulder (``wrench_body: link1``, ``wrench: [0, 0, 0, 0, 0, 1]``: a torque about z on link 1 is [1, 0] N m
at the joints, tested in test_robots_core.py) for ``--pulse-duration`` s from ``--pulse-start``, instead of
the config's push on the payload; plus the scheme without observer and without fuzzy term at once and the
``pd`` baseline (core/controller.py). Then,
from each run's CSV, per joint: RMS and max |e| after the transient (outside the pulse's window), ∫‖u‖² dt,
the fraction of samples whose demanded v lies outside the saturation band, the peak |e| in the pulse's
window and the recovery time (below).

The pulse's effect is isolated by running every scheme twice, with the pulse and with
``disturbance_gain: 0`` (no wrench): the runs are deterministic, so ``de = e(pulse) - e(no pulse)`` is the
response to the pulse alone. Per joint: its peak |de|, and the recovery time = from the pulse's start to the
last sample with |de_j| > 10 % of that peak. Figures: dobc-compare's ``errors.png``/``inputs.png`` (the pulse
runs, ``<out>/pulse``) and ``pulse_response.png`` (de around the pulse, every scheme). Prints a markdown table.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "config" / "two_link_urdf.yaml"
WINDOW = 5.0  # s: the calm window before the pulse and the window after it


def _run_compare(out: Path, duration: float, transient: float, start: float, length: float, pulse: bool) -> None:
    wrench = ["--set", "wrench_body=link1", "--set", "wrench=[0.0, 0.0, 0.0, 0.0, 0.0, 1.0]", "--set", "wrench_profile=pulse",
              "--set", f"wrench_start={start}", "--set", f"wrench_duration={length}"] + ([] if pulse else ["--set", "disturbance_gain=0.0"])
    cmd = [sys.executable, "-m", "dobc_ros.compare", str(CONFIG), f"{CONFIG}@use_observer=false@use_fuzzy=false@label=no observer, no fuzzy",
           f"{CONFIG}@scheme=pd@label=pd",
           "--ablations", "--save-runs", "--quiet", "-o", str(out), "--duration", str(duration), "--transient", str(transient), *wrench]
    print("$ python", " ".join(cmd[1:]))
    subprocess.run(cmd, check=True, cwd=ROOT)


def _labels(out: Path) -> list[str]:
    rows = [line for line in (out / "metrics.md").read_text().splitlines() if line.startswith("| ") and "---" not in line]
    return [r.split("|")[1].strip() for r in rows[1:]]


def _row(label: str, data: np.ndarray, calm_data: np.ndarray, cols: list[str], lower: np.ndarray, upper: np.ndarray,
         transient: float, start: float) -> tuple[str, np.ndarray, np.ndarray]:
    t = data[:, 0]
    ecols = [cols.index("e_1"), cols.index("e_2")]
    e, de = data[:, ecols], data[:, ecols] - calm_data[:, ecols]
    v = data[:, [cols.index("v_1"), cols.index("v_2")]]
    u = data[:, [cols.index("u_1"), cols.index("u_2")]]
    dt = float(t[1] - t[0])
    calm = (t >= transient) & ((t < start) | (t >= start + WINDOW))
    rms = np.sqrt(np.mean(e[calm] ** 2, axis=0))
    top = np.max(np.abs(e[calm]), axis=0)
    effort = float(np.sum(u ** 2) * dt)
    sat = np.mean((v < lower) | (v > upper), axis=0)
    peak = np.max(np.abs(de), axis=0)
    rec = []
    for j in range(2):
        over = np.nonzero(np.abs(de[:, j]) > 0.1 * peak[j])[0]
        rec.append(float(t[over[-1]] - start) if over.size and peak[j] > 0 else 0.0)

    def f(a: np.ndarray | list[float], fmt: str = "{:.2g}") -> str:
        return ", ".join(fmt.format(x) for x in a)

    return (f"| {label} | {f(rms)} | {f(top)} | {effort:.0f} | {f(100 * sat, '{:.2f} %')} | {f(peak)} | {f(rec, '{:.2f}')} |",
            t, de)


def _plot(path: Path, curves: list[tuple[str, np.ndarray, np.ndarray]], start: float) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
    for label, t, de in curves:
        keep = (t >= start - 0.5) & (t < start + WINDOW)
        for j, ax in enumerate(axes):
            ax.plot(t[keep], de[keep, j], label=label)
    for j, (ax, name) in enumerate(zip(axes, ("shoulder", "elbow"))):
        ax.axvspan(start, start + 0.5, color="0.9")
        ax.set_ylabel(f"de_{j + 1} ({name}) [rad]")
        ax.grid(True)
    axes[0].set_title("response to a 1 N m shoulder torque pulse: e(pulse) - e(no pulse)")
    axes[1].set_xlabel("t [s]")
    axes[0].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=100)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("-o", "--output", required=True)
    ap.add_argument("--duration", type=float, default=25.0)
    ap.add_argument("--transient", type=float, default=5.0)
    ap.add_argument("--pulse-start", type=float, default=12.0)
    ap.add_argument("--pulse-duration", type=float, default=0.5)
    ap.add_argument("--keep-runs", action="store_true", help="keep each run's CSV (deleted by default)")
    a = ap.parse_args()
    out = Path(a.output)
    _run_compare(out / "pulse", a.duration, a.transient, a.pulse_start, a.pulse_duration, True)
    _run_compare(out / "no_pulse", a.duration, a.transient, a.pulse_start, a.pulse_duration, False)
    sys.path.insert(0, str(ROOT))
    from dobc_ros.core.config import load_params_file, validate
    from dobc_ros.core.records import read_csv

    values, _ = validate(load_params_file(CONFIG))
    lower, upper = np.asarray(values["saturation_lower"]), np.asarray(values["saturation_upper"])
    print(f"\n1 N m at the shoulder on [{a.pulse_start:g}, {a.pulse_start + a.pulse_duration:g}) s; RMS and max after "
          f"{a.transient:g} s outside [{a.pulse_start:g}, {a.pulse_start + WINDOW:g}) s; per joint (shoulder, elbow)\n")
    print("| scheme | RMS e [rad] | max \\|e\\| [rad] | ∫‖u‖² dt [N² m² s] | v outside the band | peak \\|de\\| of the pulse "
          "[rad] | recovery to 10 % [s] |")
    print("|---|---|---|---|---|---|---|")
    curves = []
    for k, label in enumerate(_labels(out / "pulse")):
        cols, data = read_csv(out / "pulse" / f"run_{k + 1:02d}.csv")
        _, calm = read_csv(out / "no_pulse" / f"run_{k + 1:02d}.csv")
        row, t, de = _row(label, data, calm, cols, lower, upper, a.transient, a.pulse_start)
        print(row)
        curves.append((label, t, de))
    _plot(out / "pulse_response.png", curves, a.pulse_start)
    if not a.keep_runs:  # 14 CSVs of 25 000 samples: not for the repository
        for f in [*out.glob("pulse/run_*.csv"), *out.glob("no_pulse/run_*.csv")]:
            f.unlink()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
