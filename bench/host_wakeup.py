"""The host's own floor for a periodic Python loop: how late a thread that does nothing wakes for its period.

A ``cyclictest`` in Python: one thread sleeps to absolute deadlines t0 + k T (``time.sleep`` to the deadline on
the monotonic clock) and records how late it woke. No rclpy, no DDS, no work: whatever fraction of periods it
wakes more than one period late, a loop at that rate on this host loses at least that fraction of its ticks,
whatever its code. ``--fifo PRIO`` runs it SCHED_FIFO (needs CAP_SYS_NICE / ``ulimit -r``), as the real-time
benches' ``chrt`` variants do. Report the load average beside it: the floor is the host's at that load.

Usage::

    python bench/host_wakeup.py [--rate 1000] [--seconds 10] [--repeats 3] [--fifo 20] [--json OUT]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
from pathlib import Path

import numpy as np


def lateness(rate: float, seconds: float) -> np.ndarray:
    """Wake-up lateness [ms] of ``rate * seconds`` periods."""
    period = int(round(1e9 / rate))
    count = int(rate * seconds)
    late = np.empty(count, dtype=np.int64)
    deadline = time.monotonic_ns() + period
    for i in range(count):
        while (left := deadline - time.monotonic_ns()) > 0:
            time.sleep(left / 1e9)
        late[i] = time.monotonic_ns() - deadline
        deadline += period
    return late / 1e6


def figures(late: np.ndarray, period_ms: float) -> dict[str, float]:
    return {"p50_ms": float(np.percentile(late, 50)), "p99_ms": float(np.percentile(late, 99)),
            "p99_9_ms": float(np.percentile(late, 99.9)), "max_ms": float(late.max()),
            "late_half_period_pct": float(100 * np.mean(late > period_ms / 2)),
            "late_one_period_pct": float(100 * np.mean(late > period_ms))}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rate", type=float, default=1000.0)
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--fifo", type=int, default=0, help="SCHED_FIFO priority (0: normal scheduling)")
    ap.add_argument("--json", type=Path)
    a = ap.parse_args(argv)
    if a.fifo:
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(a.fifo))
        except PermissionError:
            print("host_wakeup: SCHED_FIFO not permitted (CAP_SYS_NICE or ulimit -r)", file=sys.stderr)
            return 1
    period_ms = 1e3 / a.rate
    runs = []
    for rep in range(a.repeats):
        load0 = os.getloadavg()[0]
        f = figures(lateness(a.rate, a.seconds), period_ms)
        f["load"] = [load0, os.getloadavg()[0]]
        runs.append(f)
        print(f"repeat {rep + 1} {'SCHED_FIFO ' + str(a.fifo) if a.fifo else 'SCHED_OTHER'} {a.rate:g} Hz: lateness p50/p99/p99.9/max "
              f"{f['p50_ms']:.3f}/{f['p99_ms']:.3f}/{f['p99_9_ms']:.3f}/{f['max_ms']:.3f} ms, late > T/2 "
              f"{f['late_half_period_pct']:.3f} %, late > T {f['late_one_period_pct']:.3f} %, load {load0:.1f}-{f['load'][1]:.1f}",
              flush=True)
    med = {k: statistics.median(r[k] for r in runs) for k in runs[0] if k != "load"}
    print(f"median of {a.repeats}: late > T {med['late_one_period_pct']:.3f} % (min {min(r['late_one_period_pct'] for r in runs):.3f}, "
          f"max {max(r['late_one_period_pct'] for r in runs):.3f}), p99 {med['p99_ms']:.3f} ms, p99.9 {med['p99_9_ms']:.3f} ms")
    if a.json:
        a.json.write_text(json.dumps({"argv": sys.argv[1:], "runs": runs, "median": med}, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
