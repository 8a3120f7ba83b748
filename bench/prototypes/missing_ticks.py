"""Where the missing ticks of a real-time run fall (issue 15, goal 1: the once-a-second stall).

Runs ``dobc-launch --mode realtime`` (composed by default) as bench/rt_external.py does, watched by its foreign
observer, and prints per run the state samples the plant did not publish (gaps in the stamps, t0 = the first
sample seen): how many, where (s after t0, and the phase within the second, which shows a 1 Hz timer), and how
late the next published one left the plant. Variants interleave per repeat, as rt_external's (``tree=PATH``: that
source tree first on PYTHONPATH).

Usage (from the repository root; root for ``--chrt`` and ``--haltpoll``)::

    python bench/prototypes/missing_ticks.py --repeats 4 --chrt 20 --haltpoll 1000000 \\
        --variant before:tree=/tmp/tree_before --variant after

A probe, not a benchmark with a smoke test: it asserts nothing and its counts are the host's as much as the loop's.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "bench"))

import rt_external as rx  # noqa: E402


def gaps(stamps_ns: list[int], period_ns: int) -> list[tuple[float, int]]:
    """``(t, missing)`` per gap: the samples missing before the sample stamped ``t`` [s after the first]."""
    s = np.asarray(sorted(stamps_ns), dtype=np.int64)
    k = (s - s[0] + period_ns // 2) // period_ns
    where = np.nonzero(np.diff(k) > 1)[0]
    return [(float(k[g + 1] * period_ns * 1e-9), int(k[g + 1] - k[g] - 1)) for g in where]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rate", type=float, default=1000.0)
    ap.add_argument("--duration", type=float, default=10.0)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--processes", action="store_true", help="one process per node instead of composed")
    ap.add_argument("--chrt", type=int, default=0)
    ap.add_argument("--haltpoll", type=int, default=None)
    ap.add_argument("--skip", type=float, default=2.5, help="gaps before this [s] are counted apart (start-up)")
    ap.add_argument("--variant", action="append", default=[], metavar="LABEL[:tree=PATH]")
    ap.add_argument("--domain-id", type=int, default=217)
    a = ap.parse_args(argv)
    variants = [rx.parse_variant(v) for v in (a.variant or ["here"])]
    base = ({"chrt": str(a.chrt)} if a.chrt else {}) | ({"haltpoll": str(a.haltpoll)} if a.haltpoll is not None else {})
    period_ns = int(round(1e9 / a.rate))
    obs = rx.Observer(a.domain_id)
    try:
        with tempfile.TemporaryDirectory(prefix="dobc-missing-ticks-") as tmp:
            cfg = rx.config_with(rx.CONFIG, Path(tmp) / "rate.yaml", control_rate=a.rate)
            for rep in range(a.repeats):
                for label, env in variants:
                    r = rx.run_once(obs, cfg, a.duration, a.domain_id, not a.processes, base | env,
                                    Path(tmp) / f"log-{label}-{rep}")
                    found = gaps(list(obs.states), period_ns)
                    early = sum(n for t, n in found if t < a.skip)
                    late = [(round(t, 3), n, round(t % 1.0, 3)) for t, n in found if t >= a.skip]
                    print(f"{label} run {rep + 1}: exit {r['code']}, {len(obs.states)} samples seen, missing {early} "
                          f"before {a.skip:g} s, {sum(n for _, n, _ in late)} after; (t, missing, phase in the second): "
                          f"{late}", flush=True)
    finally:
        obs.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
