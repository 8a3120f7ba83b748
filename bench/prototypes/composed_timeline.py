"""Timeline of one sample in the composed real-time loop (issue 15, goal 1: what the state -> command path is made of).

Runs ``composed`` (the four nodes in one process, ``dobc-launch --composed``'s command and parameters, real time)
with the nodes' handlers wrapped by timestamps (``time.perf_counter_ns``, ~1 us per event), then prints, for the
samples after a warm-up: the path from the plant's ``publish_state`` to the end of the controller's ``compute``
(p50/p90/p99), the events of the median sample in order, and each handler's own duration over all calls. Every
handler runs on the one executor thread, so the path is the sum of what runs between the state and the command,
including handlers of other samples' timers (the observer's and controller's watchdogs tick every period at a
phase fixed when their timers were created).

Usage (from the repository root; root for ``--chrt`` and ``--haltpoll``, see bench/host_wakeup.py)::

    python bench/prototypes/composed_timeline.py --seconds 6 --chrt 20 [--haltpoll 1000000] [--runs 3]

A probe, not a benchmark with a smoke test: it monkeypatches the node classes in the child process only.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "bench"))

#: (class module, class, method, code in, code out, label)
WRAPPED = (
    ("plant_simulator", "PlantSimulator", "realtime_tick", 1, 2, "plant tick"),
    ("plant_simulator", "PlantSimulator", "publish_state", 3, 4, "plant publish_state"),
    ("plant_simulator", "PlantSimulator", "on_command", 5, 6, "plant on_command"),
    ("disturbance_observer", "DisturbanceObserverNode", "on_input", 10, 11, "observer on_input"),
    ("disturbance_observer", "DisturbanceObserverNode", "process", 12, 13, "observer process"),
    ("disturbance_observer", "DisturbanceObserverNode", "on_tick", 14, 15, "observer watchdog tick"),
    ("adaptive_fuzzy_controller", "AdaptiveFuzzyControllerNode", "on_input", 20, 21, "controller on_input"),
    ("adaptive_fuzzy_controller", "AdaptiveFuzzyControllerNode", "compute", 22, 23, "controller compute"),
    ("adaptive_fuzzy_controller", "AdaptiveFuzzyControllerNode", "on_tick", 24, 25, "controller watchdog tick"),
    ("reference_generator", "ReferenceGenerator", "on_state", 30, 31, "reference on_state"),
)
LABEL = {code: f"{label} {'in' if code == cin else 'out'}" for _, _, _, cin, cout, label in WRAPPED for code in (cin, cout)}

CHILD = r'''
import importlib, sys, time
import numpy as np
events = []
clock = time.perf_counter_ns
def wrap(cls, name, cin, cout):
    f = getattr(cls, name)
    def timed(self, *a, **k):
        events.append((clock(), cin))
        try:
            return f(self, *a, **k)
        finally:
            events.append((clock(), cout))
    setattr(cls, name, timed)
for module, cls, name, cin, cout in WRAPPED:
    wrap(getattr(importlib.import_module("dobc_ros.nodes." + module), cls), name, cin, cout)
from dobc_ros.nodes import composed
code = composed.main(sys.argv[2:])
np.save(sys.argv[1], np.array(events, dtype=np.int64))
sys.exit(code)
'''


def run_child(seconds: float, chrt: int | None, out: Path, domain_id: int) -> int:
    """One composed real-time run of ``seconds`` with the handlers timed; events saved to ``out`` (.npy)."""
    from dobc_ros.launcher import Launch

    launch = Launch(str(ROOT / "config" / "paper_sec5_working.yaml"), "realtime", seconds, domain_id=domain_id, composed=True)
    launch._write_overrides()
    cmd = launch._cmd("composed")
    args = cmd[cmd.index("-m") + 2:]
    code = "WRAPPED = " + repr([w[:5] for w in WRAPPED]) + "\n" + CHILD
    pre = ["chrt", "-f", str(chrt)] if chrt else []
    try:
        p = subprocess.run(pre + [sys.executable, "-c", code, str(out), *args], env=launch.env, capture_output=True,
                           text=True, timeout=seconds + 60, cwd=ROOT)
    finally:
        launch._overrides.unlink(missing_ok=True)  # the parameters file Launch.stop() would remove
    return p.returncode


def analyse(events: np.ndarray, warmup: int = 2000) -> list[str]:
    """The report of one run's events (time [ns], code)."""
    t, c = events[:, 0], events[:, 1]
    paths = []
    for s in np.flatnonzero(c == 3)[warmup:-10]:
        end = np.flatnonzero(c[s:s + 80] == 23)
        if end.size:
            seg = np.arange(s, s + end[0] + 1)
            paths.append(((t[seg] - t[s]) / 1e3, c[seg]))
    lines = []
    if not paths:
        return ["no complete sample path recorded"]
    total = np.array([p[0][-1] for p in paths])
    p50, p90, p99 = np.percentile(total, [50, 90, 99])
    lines.append(f"samples {len(paths)}: plant publish_state -> controller compute end [us] p50 {p50:.1f} p90 {p90:.1f} p99 {p99:.1f}")
    # (a longer path is likelier to contain a tick: this count is not a measure of the ticks' cost)
    watch = sum(any(code in (14, 24) for code in p[1]) for p in paths)
    lines.append(f"paths with a watchdog tick inside them: {watch} of {len(paths)}")
    times, codes = paths[int(np.argsort(total)[len(total) // 2])]
    lines.append("the median sample's events [us after publish_state]:")
    lines += [f"  {x:8.1f}  {LABEL[int(k)]}" for x, k in zip(times, codes)]
    lines.append("each handler over all its calls [us] p10 / p50 / p90 / p99 (calls):")
    for _, _, _, cin, cout, label in WRAPPED:
        ti, to = t[c == cin], t[c == cout]
        n = min(len(ti), len(to))
        if n:
            d = (to[:n] - ti[:n]) / 1e3
            q = np.percentile(d, [10, 50, 90, 99])
            lines.append(f"  {label:26s} {q[0]:7.1f} {q[1]:7.1f} {q[2]:7.1f} {q[3]:7.1f}  ({n})")
    return lines


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=6.0)
    ap.add_argument("--chrt", type=int, default=None, help="SCHED_FIFO priority of the loop (chrt -f)")
    ap.add_argument("--haltpoll", type=int, default=None, help="guest_halt_poll_ns for the runs (restored after)")
    ap.add_argument("--runs", type=int, default=1)
    ap.add_argument("--domain-id", type=int, default=214, help="benchmarks use 200-230")
    a = ap.parse_args()
    from _common import guest_halt_poll, header

    header(f"composed_timeline: {a.runs} run(s) of {a.seconds:g} s, chrt {a.chrt}, haltpoll {a.haltpoll}")
    with guest_halt_poll(a.haltpoll), tempfile.TemporaryDirectory() as tmp:
        for r in range(a.runs):
            out = Path(tmp) / f"run{r}.npy"
            code = run_child(a.seconds, a.chrt, out, a.domain_id)
            print(f"# run {r + 1}: composed {a.seconds:g} s real time, chrt {a.chrt}, haltpoll {a.haltpoll}: exit {code}")
            if out.exists():
                print("\n".join(analyse(np.load(out))))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
