"""BEYOND_THE_PAPER section 6.8's real-time table from ``bench/rt_external.py --json`` outputs.

Per rate: runs completed, answered and state->command p99 (min / median / max over the runs), max |e| after the
bench's ``--transient`` per output as a ratio to the working band's bound (min / median / max over the completed
runs), and for the receding controller its plans over the compute delay and plan time p50 / p99 (medians over
the runs, from each run's ``plan summary``).

Usage (from the repository root)::

    python docs/ablations/beyond/receding/rt_table.py bench/results/rt_external_receding.json \\
        bench/results/rt_external_receding_paper_baseline.json
"""

from __future__ import annotations

import json
import statistics
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[4]
BOUND = json.loads((ROOT / "docs" / "reproduction" / "bound" / "working_minimax.json").read_text())["max_abs_error"]


def mmm(values: list[float], fmt: str = "{:.2f}") -> str:
    """min / median / max, or a dash."""
    v = [x for x in values if x == x]
    return " / ".join(fmt.format(x) for x in (min(v), statistics.median(v), max(v))) if v else "—"


def summary_field(text: str, key: str) -> float:
    """One ``key value`` of a ``plan summary`` line."""
    parts = dict(item.strip().split(" ", 1) for item in text.split(",") if item.strip())
    return float(parts[key]) if key in parts else float("nan")


def rows(path: Path) -> list[str]:
    data = json.loads(path.read_text())
    out = []
    for key, runs in data["runs"].items():
        done = [r for r in runs if r["code"] == 0]
        eff = [[r["max_abs_error"][j] / BOUND[j] for r in done] for j in range(2)]
        plans = [r.get("plans", "") for r in done if r.get("plans")]
        over = mmm([summary_field(p, "plans_over_compute_delay") for p in plans], "{:.0f}") if plans else ""
        p50 = statistics.median([summary_field(p, "plan_p50_ms") for p in plans]) if plans else float("nan")
        p99 = statistics.median([summary_field(p, "plan_p99_ms") for p in plans]) if plans else float("nan")
        out.append(f"| {path.stem} {key.split()[-1]} Hz | {len(done)} of {len(runs)} | "
                   f"{mmm([100 * r['answered'] for r in done], '{:.1f}')} | {mmm([r['latency_ms']['p99'] for r in done])} | "
                   f"e1 {mmm(eff[0])}; e2 {mmm(eff[1])} | {over} | "
                   + (f"{p50:.1f} / {p99:.1f}" if plans else "") + " |")
    return out


def main(argv: list[str]) -> int:
    print("| run, rate | completed | answered [%] | p99 state→command [ms] | max \\|e\\| after 5 s / bound, e1 / e2 "
          "(min / med / max) | plans over the delay (of ~500) | plan ms p50 / p99 (median) |")
    print("|---|---|---|---|---|---|---|")
    for path in argv:
        for row in rows(Path(path)):
            print(row)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
