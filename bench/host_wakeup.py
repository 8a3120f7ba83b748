"""The host's own floor for a periodic Python loop: how late a thread that does nothing wakes for its period.

A ``cyclictest`` in Python: one thread sleeps to absolute deadlines t0 + k T (``time.sleep`` to the deadline on
the monotonic clock) and records how late it woke. No rclpy, no DDS, no work: whatever fraction of periods it
wakes more than one period late, a loop at that rate on this host loses at least that fraction of its ticks,
whatever its code. ``--fifo PRIO`` runs it SCHED_FIFO (needs CAP_SYS_NICE / ``ulimit -r``), as the real-time
benches' ``chrt`` variants do. ``--spin`` busy-waits to each deadline instead of sleeping: a loop that never
sleeps can only be late when its CPU is taken from it (by the kernel, or on a virtual machine by the
hypervisor), so the two modes separate a slow timer wake-up from a lost CPU. The CPU time the hypervisor
took (``steal`` in /proc/stat, 0 on bare metal) is read over each repeat. Report the load average beside it:
the floor is the host's at that load.

Usage::

    python bench/host_wakeup.py [--rate 1000] [--seconds 10] [--repeats 3] [--fifo 20] [--spin] [--json OUT]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
from _common import cpu_ticks, guest_halt_poll, header, steal_pct


def lateness(rate: float, seconds: float, spin: bool = False) -> np.ndarray:
    """Wake-up lateness [ms] of ``rate * seconds`` periods (sleeping to each deadline, or busy-waiting)."""
    period = int(round(1e9 / rate))
    count = int(rate * seconds)
    late = np.empty(count, dtype=np.int64)
    deadline = time.monotonic_ns() + period
    for i in range(count):
        while (left := deadline - time.monotonic_ns()) > 0:
            if not spin:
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
    ap.add_argument("--spin", action="store_true", help="busy-wait to each deadline instead of sleeping")
    ap.add_argument("--haltpoll", type=int, metavar="NS",
                    help="the guest's halt-polling limit [ns] for the run, restored after (cpuidle-haltpoll, a KVM guest, root)")
    ap.add_argument("--json", type=Path)
    a = ap.parse_args(argv)
    try:
        with guest_halt_poll(a.haltpoll):
            return _measure(a)
    except OSError as exc:
        print(f"host_wakeup: cannot set the guest's halt polling: {exc}", file=sys.stderr)
        return 1


def _measure(a: argparse.Namespace) -> int:
    if a.fifo:
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(a.fifo))
        except PermissionError:
            print("host_wakeup: SCHED_FIFO not permitted (CAP_SYS_NICE or ulimit -r)", file=sys.stderr)
            return 1
    policy = f"SCHED_FIFO {a.fifo}" if a.fifo else "SCHED_OTHER"
    mode = "spin" if a.spin else "sleep"
    header(f"host_wakeup: {a.rate:g} Hz, {a.seconds:g} s per repeat, {a.repeats} repeats, {policy}, {mode}, "
           f"guest_halt_poll_ns {'unchanged' if a.haltpoll is None else a.haltpoll}")
    period_ms = 1e3 / a.rate
    runs = []
    for rep in range(a.repeats):
        load0, ticks0 = os.getloadavg()[0], cpu_ticks()
        f: dict[str, Any] = dict(figures(lateness(a.rate, a.seconds, a.spin), period_ms))
        f["steal_pct"] = steal_pct(ticks0, cpu_ticks())
        f["load"] = [load0, os.getloadavg()[0]]
        runs.append(f)
        print(f"repeat {rep + 1} {policy} {mode} "
              f"{a.rate:g} Hz: lateness p50/p99/p99.9/max "
              f"{f['p50_ms']:.3f}/{f['p99_ms']:.3f}/{f['p99_9_ms']:.3f}/{f['max_ms']:.3f} ms, late > T/2 "
              f"{f['late_half_period_pct']:.3f} %, late > T {f['late_one_period_pct']:.3f} %, steal {f['steal_pct']:.2f} %, "
              f"load {load0:.1f}-{f['load'][1]:.1f}", flush=True)
    med = {k: statistics.median(r[k] for r in runs) for k in runs[0] if k != "load"}
    print(f"median of {a.repeats}: late > T {med['late_one_period_pct']:.3f} % (min {min(r['late_one_period_pct'] for r in runs):.3f}, "
          f"max {max(r['late_one_period_pct'] for r in runs):.3f}), p99 {med['p99_ms']:.3f} ms, p99.9 {med['p99_9_ms']:.3f} ms, "
          f"steal {med['steal_pct']:.2f} %")
    if a.json:
        a.json.write_text(json.dumps({"argv": sys.argv[1:], "runs": runs, "median": med}, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
