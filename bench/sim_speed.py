"""Benchmark 1: simulator speed of ``dobc-sim --mode sampled`` against its peers, at equal accuracy.

Every peer runs the same sampled-data closed loop (plant eq. (52) under a
zero-order hold, laws updated once per control period) of the 25 s paper
scenario at 1 kHz:

* ``dobc-sim`` in process (:func:`dobc_ros.core.simulate.simulate`) and as the
  command line (start-up, YAML, CSV writing included);
* with numba installed, the same with ``engine="numba"`` (:mod:`dobc_ros.core.compiled`), in process and
  as ``dobc-sim --engine numba``;
* optionally the same code at another checkout (``--baseline-tree``, e.g. the
  commit before an optimisation), timed in a subprocess, with both engines, and
  this tree timed the same way beside it;
* ``bench/plain_loop.py``: a straightforward numpy loop, ``solve_ivp`` (RK45,
  one call per period, the loosest tolerance of a ladder that is at least as
  accurate as dobc-sim) and python-control's ``input_output_response``.

Accuracy: every run is compared with a reference, the plain loop with the
plant integrated by RK4 at ``H / 8`` (error ~8^4 smaller than at ``H``); the
table gives the max abs difference over every CSV column and sample.
Repeats are interleaved (peer after peer, repeat after repeat) so that the
ratios are measured side by side on a shared machine.

Usage::

    python bench/sim_speed.py [--duration 25] [--repeats 5] [--baseline-tree DIR [--trees-only]] [--json out.json]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import plain_loop
from _common import CONFIG, ROOT, header, stats, timed

from dobc_ros.core.config import load_params_file, validate
from dobc_ros.core.simulate import simulate

TOLERANCES = (1e-6, 1e-8, 1e-10, 1e-12)

_TREE_TIMER = (
    "import sys, time\n"
    "from dobc_ros.core.config import load_params_file, validate\n"
    "from dobc_ros.core.simulate import simulate\n"
    "v, _ = validate(load_params_file(sys.argv[1]))\n"
    "kw = {} if sys.argv[4] == 'python' else {'engine': sys.argv[4]}\n"
    "simulate(v, 'sampled', 0.01, **kw)  # numba: compiled (or loaded) before the timing\n"
    "t0, c0 = time.perf_counter(), time.process_time()\n"
    "r = simulate(v, 'sampled', float(sys.argv[2]), **kw)\n"
    "print(time.perf_counter() - t0, time.process_time() - c0)\n"
    "import numpy as np; np.save(sys.argv[3], r.data)\n"
)


def tree_run(tree: Path, config: Path, duration: float, out: Path, engine: str = "python",
             cpu: bool = False) -> tuple[float, np.ndarray]:
    """``simulate()`` of another checkout, timed inside its own process (after a 10-sample warm-up run); returns
    (seconds, data): wall time, or with ``cpu`` the process's CPU time (``time.process_time``, which a loaded
    host's waits for a core do not inflate). The numba cache goes to ``NUMBA_CACHE_DIR`` (a read-only tree
    cannot hold it)."""
    env = {"PYTHONPATH": str(tree), "PATH": "", "NUMBA_CACHE_DIR": str(out.parent / "numba-cache")}
    p = subprocess.run([sys.executable, "-c", _TREE_TIMER, str(config), str(duration), str(out), engine], env=env,
                       capture_output=True, text=True, check=True, cwd=tree)
    wall, proc = (float(v) for v in p.stdout.strip().splitlines()[-1].split())
    return proc if cpu else wall, np.load(out)


def cli_run(config: Path, duration: float, out: Path, engine: str = "python") -> tuple[float, np.ndarray]:
    """``dobc-sim --mode sampled`` as a command, timed (the process only); returns (seconds, CSV data)."""
    from dobc_ros.core.records import read_csv

    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "dobc_ros.sim", "--config", str(config), "--mode", "sampled", "--duration",
                    str(duration), "-o", str(out), "-q", "--engine", engine], check=True, cwd=ROOT)
    return time.perf_counter() - t0, read_csv(out)[1]


def error(data: np.ndarray, ref: np.ndarray) -> float:
    """Max abs difference over every column and sample (inf if the shapes differ)."""
    return float(np.max(np.abs(data - ref))) if data.shape == ref.shape else float("inf")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", type=Path, default=CONFIG)
    ap.add_argument("--duration", type=float, default=25.0)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--baseline-tree", type=Path, help="another checkout of dobc_ros to time side by side")
    ap.add_argument("--ref-substeps", type=int, default=8, help="RK4 substeps per period of the reference run")
    ap.add_argument("--json", type=Path, help="write the results here")
    ap.add_argument("--workdir", type=Path, default=Path("/tmp/dobc-bench-sim"))
    ap.add_argument("--trees-only", action="store_true",
                    help="only this tree and --baseline-tree, each in its own process, both engines (more repeats in "
                         "the same time); the error column is then the difference from this tree's Python run")
    a = ap.parse_args(argv)
    if a.trees_only and not a.baseline_tree:
        ap.error("--trees-only needs --baseline-tree")
    header(f"sim_speed: {a.config.name}, {a.duration:g} s, {a.repeats} repeats")
    a.workdir.mkdir(parents=True, exist_ok=True)
    values, _ = validate(load_params_file(a.config))
    D = a.duration
    have = {}
    for mod in ("scipy", "control", "numba"):
        try:
            __import__(mod)  # imported before timing: python-control's import takes seconds
            have[mod] = True
        except ImportError:
            have[mod] = False
            print(f"{mod} not installed (pip install -r bench/requirements.txt): its peer is skipped")

    if a.trees_only:
        return trees_only(a, values)
    t_ref, ref = timed(lambda: plain_loop.run_numpy(values, D, a.ref_substeps))
    print(f"reference: plain loop, RK4 at H/{a.ref_substeps}, {t_ref:.1f} s")
    base_rk4 = plain_loop.run_numpy(values, D)
    target = error(simulate(values, "sampled", D).data, ref)
    print(f"dobc-sim error vs reference: {target:.3g}; plain loop at H: {error(base_rk4, ref):.3g}")
    tol_rows = []
    chosen = TOLERANCES[-1]
    for tol in TOLERANCES if have["scipy"] else ():
        t_ivp, d_ivp = timed(lambda tol=tol: plain_loop.run_solve_ivp(values, D, tol, tol))
        err = error(d_ivp, ref)
        tol_rows.append((tol, err, t_ivp))
        print(f"solve_ivp RK45 rtol=atol={tol:g}: error {err:.3g}, {t_ivp:.2f} s")
        if err <= target:
            chosen = tol
            break
    if have["scipy"]:
        print(f"solve_ivp tolerance chosen: {chosen:g} (the loosest at least as accurate as dobc-sim)")
    sys.stdout.flush()

    peers: dict[str, Callable[[], tuple[float, np.ndarray]]] = {
        "dobc-sim simulate()": lambda: timed(lambda: simulate(values, "sampled", D).data),
        "dobc-sim CLI (whole process)": lambda: cli_run(a.config, D, a.workdir / "cli.csv"),
    }
    if have["numba"]:
        # compiled once here, outside the timing (numba caches the kernel on disk for later processes too)
        t_jit, _ = timed(lambda: simulate(values, "sampled", min(D, 0.01), engine="numba"))
        print(f"numba: first call (compile or load from cache) {t_jit:.2f} s")
        peers["dobc-sim simulate(engine=numba)"] = lambda: timed(lambda: simulate(values, "sampled", D, engine="numba").data)
        peers["dobc-sim CLI --engine numba (whole process)"] = lambda: cli_run(a.config, D, a.workdir / "cli_nb.csv", "numba")
    if a.baseline_tree:
        peers["baseline tree simulate()"] = lambda: tree_run(a.baseline_tree, a.config, D, a.workdir / "base.npy")
        peers["this tree simulate(), own process"] = lambda: tree_run(ROOT, a.config, D, a.workdir / "this.npy")
        if have["numba"]:
            peers["baseline tree simulate(engine=numba)"] = lambda: tree_run(a.baseline_tree, a.config, D,
                                                                             a.workdir / "base_nb.npy", "numba")
            peers["this tree simulate(engine=numba), own process"] = lambda: tree_run(ROOT, a.config, D,
                                                                                      a.workdir / "this_nb.npy", "numba")
    peers["plain numpy loop"] = lambda: timed(lambda: plain_loop.run_numpy(values, D))
    if have["scipy"]:
        peers[f"scipy solve_ivp RK45 tol {chosen:g}"] = lambda: timed(lambda: plain_loop.run_solve_ivp(values, D, chosen, chosen))
    if have["control"] and have["scipy"]:
        peers["python-control input_output_response"] = lambda: timed(lambda: plain_loop.run_control(values, D))
    times: dict[str, list[float]] = {k: [] for k in peers}
    errs: dict[str, float] = {}
    for rep in range(a.repeats):
        for name, fn in peers.items():
            t, data = fn()
            times[name].append(t)
            errs[name] = error(data, ref)
            print(f"repeat {rep + 1}: {name}: {t:.3f} s", flush=True)
    main_name = "dobc-sim simulate()"
    mn, md = stats(times[main_name])
    print("\n| run | min [s] | median [s] | median / dobc-sim simulate() | max abs error vs reference |")
    print("|---|---|---|---|---|")
    rows: list[dict[str, Any]] = []
    for name in peers:
        lo, med = stats(times[name])
        print(f"| {name} | {lo:.3f} | {med:.3f} | {med / md:.2f} | {errs[name]:.2e} |")
        rows.append(dict(run=name, min=lo, median=med, ratio=med / md, error=errs[name], times=times[name]))
    print(f"\nsteps: {int(round(D * float(values['control_rate'])))}; dobc-sim {1e6 * md / (D * float(values['control_rate'])):.1f} us/step (median)")
    if a.json:
        a.json.write_text(json.dumps(dict(rows=rows, tolerances=tol_rows, target=target, when=time.time()), indent=1))
    return 0


def trees_only(a: argparse.Namespace, values: dict[str, Any]) -> int:
    """``--trees-only``: this tree and the baseline tree alternating, each ``simulate()`` in its own process;
    tables of the wall time and of the process's CPU time."""
    D = a.duration
    ref = simulate(values, "sampled", D).data
    engines = ["python"] + (["numba"] if compiled_available() else [])
    peers = {f"{tree} simulate({'' if e == 'python' else 'engine=numba'})": (path, e)
             for e in engines for tree, path in (("baseline tree", a.baseline_tree), ("this tree", ROOT))}
    times: dict[str, dict[str, list[float]]] = {"wall": {k: [] for k in peers}, "cpu": {k: [] for k in peers}}
    errs: dict[str, float] = {}
    for rep in range(a.repeats):
        for name, (tree, engine) in peers.items():
            out = a.workdir / "tree.npy"
            env = {"PYTHONPATH": str(tree), "PATH": "", "NUMBA_CACHE_DIR": str(a.workdir / "numba-cache")}
            p = subprocess.run([sys.executable, "-c", _TREE_TIMER, str(a.config), str(D), str(out), engine], env=env,
                               capture_output=True, text=True, check=True, cwd=tree)
            wall, cpu = (float(v) for v in p.stdout.strip().splitlines()[-1].split())
            times["wall"][name].append(wall)
            times["cpu"][name].append(cpu)
            errs[name] = error(np.load(out), ref)
            print(f"repeat {rep + 1}: {name}: wall {wall:.3f} s, cpu {cpu:.3f} s", flush=True)
    rows = []
    for clock in ("wall", "cpu"):
        print(f"\n{clock} time of simulate()\n")
        print("| run (own process each) | min [s] | median [s] | min / baseline's | median / baseline's "
              "| max abs difference from this tree's Python run |")
        print("|---|---|---|---|---|---|")
        for name in peers:
            lo, med = stats(times[clock][name])
            blo, bmed = stats(times[clock][name.replace("this tree", "baseline tree")])
            print(f"| {name} | {lo:.4f} | {med:.4f} | {lo / blo:.3f} | {med / bmed:.3f} | {errs[name]:.2e} |")
            rows.append(dict(clock=clock, run=name, min=lo, median=med, error=errs[name], times=times[clock][name]))
    if a.json:
        a.json.write_text(json.dumps(dict(rows=rows, when=time.time()), indent=1))
    return 0


def compiled_available() -> bool:
    try:
        __import__("numba")
        return True
    except ImportError:
        return False


if __name__ == "__main__":
    raise SystemExit(main())
