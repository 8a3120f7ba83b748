"""CPU time of the 1 Hz /diagnostics statistics with full windows (issue 15, goal 1: the once-a-second stall).

Times, in-process, ``LoopTiming.summary()`` (every node: jitter window 5000, three input ages) and the plant's
``PlantRealtime.diagnostics()`` (latency window 20 000) once their windows are full, median and p99 of 200 calls,
for the ``dobc_ros.sync`` of this tree or of another (``--tree PATH``: that source tree first on ``sys.path``).

    python bench/prototypes/diagnostics_cost.py                       # this tree
    python bench/prototypes/diagnostics_cost.py --tree /tmp/tree_before  # e.g. git archive HEAD dobc_ros | tar -x -C ...
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np


def timed(call, repeats: int = 200) -> tuple[float, float]:
    """Median and p99 [us] of ``repeats`` calls."""
    out = []
    for _ in range(repeats):
        t = time.perf_counter()
        call()
        out.append(time.perf_counter() - t)
    return 1e6 * float(np.median(out)), 1e6 * float(np.percentile(out, 99))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tree", type=Path, default=Path(__file__).resolve().parents[2])
    a = ap.parse_args(argv)
    sys.path.insert(0, str(a.tree))
    from dobc_ros import sync

    rng = np.random.default_rng(0)
    period = 1e-3
    timing = sync.LoopTiming(period)
    now = 0.0
    for _ in range(6000):
        now += period + 1e-5 * rng.standard_normal()
        timing.tick(now)
    for name in ("state", "reference", "disturbance_estimate"):
        timing.ages.observe(name, 0.5 * period, sync.Now(now, 0))
    plant = sync.PlantRealtime(None, 1_000_000, sync.LoopTiming(period))  # type: ignore[arg-type]
    for _ in range(25000):
        plant.latency.append(abs(3e-4 + 1e-4 * rng.standard_normal()))
    print(f"dobc_ros.sync from {Path(sync.__file__).parent.parent}")
    for label, call in (("LoopTiming.summary()", timing.summary), ("PlantRealtime.diagnostics()", plant.diagnostics)):
        med, p99 = timed(call)
        print(f"{label}: median {med:.1f} us, p99 {p99:.1f} us")
    return 0


if __name__ == "__main__":
    sys.exit(main())
