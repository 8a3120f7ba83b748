"""CPU time per lockstep step of the node suite, from outside, robust to a loaded machine.

Wall-clock throughput (bench/lockstep_throughput.py) swings by 2x on a shared 2-core host; the CPU
time the node processes spend per step does not depend on how long they waited for a core. This
runs ``dobc-launch --mode lockstep`` for a short and a long duration and reads the CPU time
(user + system) of every child process from ``getrusage(RUSAGE_CHILDREN)``; the difference of the
two runs divided by the difference of their steps is the CPU cost of one step of the whole loop
(start-up, imports and discovery cancel out).

With ``--tree DIR`` (repeatable) the same measurement runs for each source tree (``PYTHONPATH=DIR``),
interleaved, so a before/after comparison sees the same load. Output: one line per run and a table
of min/median per tree and layout; ``--json`` writes the raw runs.

    python bench/lockstep_cpu.py --tree /path/to/old --tree . --repeats 5
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

from _common import CONFIG, ROOT, header


def children_cpu() -> float:
    """User + system CPU time [s] of every waited-for child so far."""
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def one_run(tree: Path, config: Path, duration: float, composed: bool, domain_id: int) -> float:
    """CPU seconds of one ``dobc-launch`` lockstep run (the launcher and its nodes)."""
    env = dict(os.environ, PYTHONPATH=str(tree), ROS_DOMAIN_ID=str(domain_id), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    cmd = [sys.executable, "-m", "dobc_ros.launcher", "--config", str(config), "--mode", "lockstep",
           "--duration", str(duration), "--domain-id", str(domain_id)] + (["--composed"] if composed else [])
    before = children_cpu()
    with tempfile.TemporaryDirectory() as tmp:
        p = subprocess.run(cmd, cwd=tmp, env=env, capture_output=True, text=True, timeout=600)
    if p.returncode != 0:
        raise SystemExit(f"dobc-launch failed ({p.returncode}) in {tree}: {p.stderr[-500:]}")
    return children_cpu() - before


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--tree", action="append", type=Path, help="source tree (repeatable; default: this one)")
    ap.add_argument("--config", type=Path, default=CONFIG)
    ap.add_argument("--short", type=float, default=1.0, help="simulated seconds of the short run")
    ap.add_argument("--long", type=float, default=5.0, help="simulated seconds of the long run")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--layouts", nargs="+", choices=("processes", "composed"), default=["processes", "composed"])
    ap.add_argument("--domain-id", type=int, default=221)
    ap.add_argument("--json", type=Path)
    a = ap.parse_args(argv)
    trees = [t.resolve() for t in (a.tree or [ROOT])]
    rate = 1000.0  # steps per simulated second of the shipped configs; read from the file below
    import yaml

    for section in yaml.safe_load(a.config.read_text()).values():
        rate = float(section.get("ros__parameters", {}).get("control_rate", rate))
    steps = (a.long - a.short) * rate
    runs = []
    header("lockstep CPU time per step (getrusage of the launcher and its nodes)")
    for rep in range(a.repeats):
        for layout in a.layouts:
            for tree in trees:
                composed = layout == "composed"
                cpu_short = one_run(tree, a.config, a.short, composed, a.domain_id)
                cpu_long = one_run(tree, a.config, a.long, composed, a.domain_id)
                per_step = (cpu_long - cpu_short) / steps
                runs.append(dict(tree=str(tree), layout=layout, repeat=rep, cpu_short_s=cpu_short, cpu_long_s=cpu_long,
                                 cpu_per_step_us=1e6 * per_step, load=os.getloadavg()[0]))
                print(f"repeat {rep} {layout:9s} {tree}: {1e6 * per_step:.0f} us CPU per step "
                      f"({cpu_short:.2f} s for {a.short:g} s, {cpu_long:.2f} s for {a.long:g} s; load {os.getloadavg()[0]:.1f})",
                      flush=True)
    print("\n| tree | layout | CPU per step min [us] | median [us] |\n|---|---|---|---|")
    for tree in trees:
        for layout in a.layouts:
            v = [r["cpu_per_step_us"] for r in runs if r["tree"] == str(tree) and r["layout"] == layout]
            print(f"| {tree} | {layout} | {min(v):.0f} | {statistics.median(v):.0f} |")
    if a.json:
        a.json.write_text(json.dumps(dict(runs=runs, steps=steps), indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
