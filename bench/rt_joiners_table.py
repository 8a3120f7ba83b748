"""One table from several ``rt_joiners.py --json`` files, grouped by transport (issue 15, goal 3).

``rt_joiners.py`` compares runs with and without joiners for one setting; comparing two transports on a shared
host needs them interleaved in time (one round = one repeat of each), so each round is its own call::

    for i in 1 2 3 4 5; do for T in default udp-loopback; do
      python bench/rt_joiners.py --layout processes --rate 500 --joins 10 --repeats 1 --chrt 20 --transport $T \\
        --json out/${T}_$i.json > out/${T}_$i.txt; done; done
    python bench/rt_joiners_table.py out/*.json

Printed per transport and per kind of run (without / with joiners): the runs, how many exited 0 (exit 3 = the
loop diverged), ticks seen and answered (min / median / max), the median p50 and p99 state -> command latency,
the watchdog trips and ``stale_since`` events per run, the joiners that received a message, and the load; then the
extra missed ticks with joiners per round (the goal: < 0.5 percentage points).
"""

from __future__ import annotations

import argparse
import json
import statistics
from pathlib import Path
from typing import Any


def _transport(argv: list[str]) -> str:
    return argv[argv.index("--transport") + 1] if "--transport" in argv else "default"


def _mmm(vals: list[float]) -> str:
    return " / ".join(f"{v:.2f}" for v in (min(vals), statistics.median(vals), max(vals)))


def rows(files: list[dict[str, Any]]) -> dict[tuple[str, str], list[dict[str, Any]]]:
    """The runs of every file's data, keyed by (transport, "without" | "with"), in the order of ``files``."""
    out: dict[tuple[str, str], list[dict[str, Any]]] = {}
    for data in files:
        for kind, runs in data["runs"].items():
            out.setdefault((_transport(data["argv"]), kind), []).extend(runs)
    return out


def extra_missed(files: list[dict[str, Any]]) -> dict[str, list[float]]:
    """Per transport, per file that has both kinds: ticks seen without minus with joiners [percentage points]."""
    out: dict[str, list[float]] = {}
    for data in files:
        for w, j in zip(data["runs"].get("without", []), data["runs"].get("with", [])):
            out.setdefault(_transport(data["argv"]), []).append(100.0 * (w["ticks_seen"] - j["ticks_seen"]))
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("json", nargs="+", type=Path)
    a = ap.parse_args(argv)
    files = [json.loads(path.read_text()) for path in a.json]
    print("| transport | joiners | runs (exit 0) | ticks seen [%] min / med / max | answered [%] | p50 / p99 [ms] med | "
          "watchdog trips per run | stale_since per run | joiners that received | load min / max |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for (transport, kind), runs in sorted(rows(files).items(), key=lambda kv: (kv[0][0], kv[0][1] != "without")):
        loads = [x for r in runs for x in r["load"]]
        received = [f"{sum(r['joiner_received'])}/{len(r['joiner_received'])}" for r in runs] if kind == "with" else "-"
        print(f"| {transport} | {kind} | {len(runs)} ({sum(r['code'] == 0 for r in runs)}) | "
              f"{_mmm([100 * r['ticks_seen'] for r in runs])} | {_mmm([100 * r['answered'] for r in runs])} | "
              f"{statistics.median(r['latency_ms']['p50'] for r in runs):.3f} / "
              f"{statistics.median(r['latency_ms']['p99'] for r in runs):.3f} | {[len(r['trips']) for r in runs]} | "
              f"{[len(r['stale']) for r in runs]} | {received} | {min(loads):.1f} / {max(loads):.1f} |")
    for transport, extra in sorted(extra_missed(files).items()):
        print(f"\n{transport}: extra missed ticks with joiners (without - with, per round) [pp]: "
              f"{[round(x, 3) for x in extra]}, median {statistics.median(extra):.3f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
