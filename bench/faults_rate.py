"""The loop's rate under a flood and under a parameter storm, against the stated 80 % (exit 1 below it).

    python bench/faults_rate.py [--repeats 3] [--tolerance 0.8]
    python bench/faults_rate.py --results DIR      # judge the results of runs already made

The scenarios are those of CI's fault tests, run unchanged (pytest in a child process, each in its own
ROS_DOMAIN_ID, every process ended by PID): ``test_bad_input_...`` floods each input of four isolated 50 Hz
nodes at 100x their rate for 0.5 s and writes, per flooded topic, the outputs its node published during the
flood over those its rate gives (``bad_summary.json``: ``beat_ratio``); ``test_parameter_abuse_...`` sets
``gamma`` 100 times a second from two clients and writes the controller's command rate during the storm and
before it (``storm.json``). CI asserts only floors there (50 % / 60 %), which a loaded shared host must still
meet; the stated figure, >= 80 % of the rate, is asserted here, with the machine's load printed beside it.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

from _common import ROOT, header

TESTS = "test/test_faults_live.py"
SELECT = "bad_input_on_every_subscribed_topic or parameter_abuse"


def run_scenarios(basetemp: Path) -> int:
    """Run the two fault tests once into ``basetemp``; their pytest exit code."""
    cmd = [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", TESTS, "-k", SELECT, "--basetemp", str(basetemp)]
    return subprocess.run(cmd, cwd=ROOT).returncode


def ratios(results: Path) -> dict[str, list[float]]:
    """Every rate ratio found under ``results``: ``{"flood <topic>": [...], "storm": [...]}``, one value per run."""
    out: dict[str, list[float]] = {}
    for f in sorted(results.rglob("bad_summary.json")):
        for topic, t in json.loads(f.read_text()).items():
            if "beat_ratio" in t:
                out.setdefault(f"flood {topic}", []).append(float(t["beat_ratio"]))
    for f in sorted(results.rglob("storm.json")):
        s = json.loads(f.read_text())
        out.setdefault("storm", []).append(s["storm_hz"] / s["base_hz"])
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3, help="runs of the two scenarios (default 3)")
    ap.add_argument("--tolerance", type=float, default=0.8, help="the stated fraction of the rate (default 0.8)")
    ap.add_argument("--results", type=Path, help="judge the JSON results under this folder instead of running")
    a = ap.parse_args(argv)
    header("loop rate under a flood and a parameter storm")
    failed_runs = 0
    with tempfile.TemporaryDirectory(prefix="dobc-faults-rate-") as tmp:
        if a.results is None:
            results = Path(tmp)
            for rep in range(a.repeats):
                failed_runs += run_scenarios(results / f"run{rep}") != 0
                print(f"run {rep + 1}/{a.repeats} done, load average {os.getloadavg()[0]:.1f}", flush=True)
        else:
            results = a.results
        found = ratios(results)
    if not found:
        print("faults_rate: no results found", file=sys.stderr)
        return 1
    print(f"\n| what | fraction of the rate, per run | min | >= {a.tolerance:.0%} |\n|---|---|---|---|")
    low = []
    for what, vals in found.items():
        ok = min(vals) >= a.tolerance
        low += [] if ok else [what]
        print(f"| {what} | {', '.join(f'{v:.0%}' for v in vals)} | {min(vals):.0%} | {'yes' if ok else 'NO'} |")
    print(f"load average after: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    if failed_runs:
        print(f"faults_rate: {failed_runs} run(s) of the fault tests failed (their floors or another check)", file=sys.stderr)
    for what in low:
        print(f"faults_rate: {what} below {a.tolerance:.0%} of the rate", file=sys.stderr)
    return 1 if low or failed_runs else 0


if __name__ == "__main__":
    sys.exit(main())
