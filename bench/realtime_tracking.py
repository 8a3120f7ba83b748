"""Real-time tracking against the sampled simulation: the four nodes in real time vs ``dobc-sim --mode sampled``.

For each trigger (``--triggers sample timer``) and repeat, ``dobc-launch --mode realtime`` runs the config
for ``--duration`` seconds with ``--csv`` (a recorded bag exported to dobc-sim's columns); the same config
is simulated with ``--mode sampled``. Reported per run: the share of periods with a command (CSV rows per
period of the covered span), RMS and max |e| after ``--transient`` s, and the exit code; medians over the
repeats. ``--plot FILE`` draws e_1, e_2 of the first run of each trigger over the simulation's.

Usage::

    python bench/realtime_tracking.py [--config config/paper_sec5_working_realtime.yaml] [--duration 8]
        [--repeats 5] [--triggers sample timer] [--plot docs/figures/realtime_vs_sampled.png]
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

import numpy as np
from _common import ROOT, config_with, header, ros_env

from dobc_ros.core.config import load_params_file, validate
from dobc_ros.core.records import read_csv
from dobc_ros.core.simulate import simulate

DEFAULT_CONFIG = ROOT / "config" / "paper_sec5_working_realtime.yaml"


def run_once(config: Path, duration: float, domain_id: int, workdir: Path) -> dict[str, Any]:
    """One real-time run exported to CSV: (code, time [s] from the first row, e (N, m))."""
    csv = workdir / "rt.csv"
    p = subprocess.run([sys.executable, "-m", "dobc_ros.launcher", "--config", str(config), "--mode", "realtime",
                        "--duration", str(duration), "--csv", str(csv), "--log-dir", str(workdir / "logs")],
                       env=ros_env(domain_id), capture_output=True, text=True, timeout=duration + 120)
    if not csv.exists():
        return dict(code=p.returncode, t=np.zeros(0), e=np.zeros((0, 2)))
    cols, data = read_csv(csv)
    e = data[:, [i for i, c in enumerate(cols) if c.startswith("e_")]]
    return dict(code=p.returncode, t=data[:, 0] - data[0, 0], e=e)


def figures(run: dict[str, Any], rate: float, transient: float) -> dict[str, Any]:
    """Share of periods answered, RMS and max |e| after ``transient``."""
    t, e = run["t"], run["e"]
    if len(t) < 2:
        return dict(code=run["code"], answered=0.0, rms=[float("nan")] * e.shape[1], max=[float("nan")] * e.shape[1])
    after = e[t >= transient]
    return dict(code=run["code"], answered=len(t) / (t[-1] * rate), rms=np.sqrt(np.mean(after ** 2, axis=0)).tolist(),
                max=np.abs(after).max(axis=0).tolist())


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", type=Path, default=DEFAULT_CONFIG)
    ap.add_argument("--duration", type=float, default=8.0)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--transient", type=float, default=2.0, help="s excluded from RMS and max")
    ap.add_argument("--triggers", nargs="+", default=["sample", "timer"], choices=["sample", "timer"])
    ap.add_argument("--domain-id", type=int, default=217)
    ap.add_argument("--plot", type=Path)
    a = ap.parse_args(argv)
    values = validate(load_params_file(a.config))[0]
    rate = float(values["control_rate"])
    header(f"realtime_tracking: {a.config.name} ({rate:g} Hz), {a.duration:g} s per run, {a.repeats} repeats, triggers {a.triggers}")
    sim = simulate(values, "sampled", a.duration)
    t_sim, e_sim = sim.data[:, 0], sim.column("e")
    sim_rms = np.sqrt(np.mean(e_sim[t_sim >= a.transient] ** 2, axis=0))
    sim_max = np.abs(e_sim[t_sim >= a.transient]).max(axis=0)
    results: dict[str, list[dict[str, Any]]] = {tr: [] for tr in a.triggers}
    first: dict[str, dict[str, Any]] = {}
    with tempfile.TemporaryDirectory(prefix="dobc-bench-track-") as tmp:
        for rep in range(a.repeats):
            for tr in a.triggers:
                work = Path(tmp) / f"{tr}-{rep}"
                work.mkdir()
                run = run_once(config_with(a.config, work / "config.yaml", realtime_trigger=tr), a.duration, a.domain_id, work)
                first.setdefault(tr, run)
                f = figures(run, rate, a.transient)
                results[tr].append(f)
                print(f"repeat {rep + 1} {tr}: exit {f['code']}, answered {100 * f['answered']:.1f} %, "
                      f"RMS e {np.round(f['rms'], 4).tolist()}, max |e| {np.round(f['max'], 4).tolist()}", flush=True)
    print(f"\nsampled simulation: RMS e {np.round(sim_rms, 4).tolist()}, max |e| {np.round(sim_max, 4).tolist()}")
    print("\n| trigger | runs completed | periods answered [%] (median) | RMS e after transient (median) | max abs e (median) |")
    print("|---|---|---|---|---|")
    for tr, fs in results.items():
        med = lambda key, j=None: statistics.median(f[key] if j is None else f[key][j] for f in fs)  # noqa: E731
        m = len(sim_rms)
        print(f"| {tr} | {sum(f['code'] == 0 for f in fs)} of {len(fs)} | {100 * med('answered'):.1f} | "
              + " / ".join(f"{med('rms', j):.4f}" for j in range(m)) + " | "
              + " / ".join(f"{med('max', j):.4f}" for j in range(m)) + " |")
    print("| dobc-sim sampled | - | 100 | " + " / ".join(f"{v:.4f}" for v in sim_rms) + " | "
          + " / ".join(f"{v:.4f}" for v in sim_max) + " |")
    if a.plot:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        m = e_sim.shape[1]
        fig, axes = plt.subplots(m, 1, figsize=(8, 2.6 * m), sharex=True)
        for j, ax in enumerate(np.atleast_1d(axes)):
            ax.plot(t_sim, e_sim[:, j], color="black", lw=2.2, label="dobc-sim --mode sampled")
            for tr, run in first.items():
                if len(run["t"]):
                    ax.plot(run["t"], run["e"][:, j], lw=1.0, label=f"four nodes, real time, trigger {tr}")
            ax.set_ylabel(f"e_{j + 1}")
            ax.grid(alpha=0.3)
        np.atleast_1d(axes)[0].legend(fontsize=8)
        np.atleast_1d(axes)[0].set_title(f"Tracking error, real time at {rate:g} Hz vs sampled simulation", fontsize=10)
        np.atleast_1d(axes)[-1].set_xlabel("time [s] (real time: from the first recorded sample)")
        fig.tight_layout()
        a.plot.parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(a.plot, dpi=110)
        print(f"wrote {a.plot}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
