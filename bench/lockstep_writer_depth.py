"""Cost of the lockstep writers' history depth: composed lockstep runs with a recorder, two source trees interleaved.

Each run: ``python -m dobc_ros.nodes.composed`` on ``config/paper_sec5_working.yaml`` for ``--duration`` simulated
seconds with ``test/collector.py`` as the recorder (the plant waits for it), timed from the start of the process to
its exit (start-up included), with the process's CPU time and max RSS from ``wait4``. ``--before TREE`` is a source
tree (e.g. ``git archive <commit> dobc_ros | tar -x -C TREE``) put first on PYTHONPATH for the "before" runs; the
"after" runs use the installed package.

Usage::

    python bench/lockstep_writer_depth.py --before /tmp/tree_before [--duration 10] [--repeats 4]
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import yaml
from _common import ROOT, header, ros_env

from dobc_ros.procs import end_process


def run(tree: str, duration: float, domain_id: int) -> tuple[float, float, float]:
    """(wall s, max RSS MB, CPU s) of one composed lockstep run with the collector recording."""
    with tempfile.TemporaryDirectory(prefix="dobc-bench-depth-") as tmp:
        plant = Path(tmp) / "plant.yaml"
        plant.write_text(yaml.safe_dump({"/dobc/plant_simulator": {"ros__parameters": {
            "stop_time": duration, "start_after_subscribers": 4}}}))
        env = ros_env(domain_id)
        if tree:
            env["PYTHONPATH"] = tree
        col = subprocess.Popen([sys.executable, str(ROOT / "test" / "collector.py"), str(Path(tmp) / "o.csv"), "120"],
                               env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        try:
            start = time.monotonic()
            comp = subprocess.Popen([sys.executable, "-m", "dobc_ros.nodes.composed", "--ros-args", "-r", "__ns:=/dobc",
                                     "--params-file", str(ROOT / "config" / "paper_sec5_working.yaml"), "--params-file",
                                     str(plant)], env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            _, _, usage = os.wait4(comp.pid, 0)
            wall = time.monotonic() - start
        finally:
            # the collector ends 1.5 s after its last sample; one that got none (a run shorter than its matching)
            # waits for its 120 s timeout: ended here, by its PID, instead (its CSV is not used)
            try:
                col.wait(10)
            except subprocess.TimeoutExpired:
                end_process(col)
    return wall, usage.ru_maxrss / 1024, usage.ru_utime + usage.ru_stime


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--before", required=True, help="source tree of the 'before' variant")
    ap.add_argument("--duration", type=float, default=10.0)
    ap.add_argument("--repeats", type=int, default=4)
    ap.add_argument("--domain-id", type=int, default=216)
    a = ap.parse_args(argv)
    header(f"lockstep_writer_depth: {a.duration:g} s composed lockstep runs, {a.repeats} repeats, before = {a.before}")
    res: dict[str, list[tuple[float, float, float]]] = {"before": [], "after": []}
    for _ in range(a.repeats):
        for label, tree in (("before", a.before), ("after", "")):
            r = run(tree, a.duration, a.domain_id)
            res[label].append(r)
            print(f"{label}: wall {r[0]:.2f} s, max RSS {r[1]:.0f} MB, CPU {r[2]:.2f} s, load {os.getloadavg()[0]:.1f}",
                  flush=True)
    for label, rows in res.items():
        wall, rss, cpu = (statistics.median(row[j] for row in rows) for j in range(3))
        print(f"{label}: median wall {wall:.2f} s, max RSS {rss:.0f} MB, CPU {cpu:.2f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
