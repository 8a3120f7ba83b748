"""Tools joining and leaving a running real-time loop (issue 15, goal 3): no divergence, no stale input (composed).

Runs bench/rt_joiners.py once with joiners only (``--no-baseline``): 10 joins and leaves of ``msg-tools topic
echo``, ``msg-tools topic hz``, ``msg-tools bag record -a`` and a plain rclpy subscriber during a 200 Hz
real-time run, and checks its raw JSON. Where the OS allows it (root or CAP_SYS_NICE) the loop runs
SCHED_FIFO (``chrt -f 20``, as docs/PERFORMANCE.md recommends for real time on a shared machine; the joiners
stay SCHED_OTHER), so what is tested is the joins, not the other processes of a loaded host.

The composed layout (the real-time layout of choice): the run completes (no divergence), tracking within
1.5x of ``dobc-sim --mode sampled``'s RMS, no ``stale_since_*`` is set between the first join and
``stop_time``, and CI-safe floors of 90 % on ticks seen and answered.

Watchdog trips (a degraded status for more than 5 periods) are printed, not asserted: on the shared host the
loop trips as often without joiners as with them, even SCHED_FIFO (bench/rt_joiners.py, composed 200 Hz:
[0, 3] trips per 40 s run without joiners, [0, 2] with), so a trip-free assertion would fail for the host's
reasons, not the joins'. Whether joins add trips is the bench's comparison with a baseline run.

Not tested here, because the goal is not met there: one process per node. With joiners, graph changes still
stall that layout for more than 5 periods now and then, and one of the runs diverged (measured with
bench/rt_joiners.py, docs/PERFORMANCE.md "Real time at the paper's rate", raw output in bench/results/). With
``--transport udp-loopback`` (no shared memory) the stalls became rare (2 trips in 8 runs at 500 Hz) but not
absent, and a run without them is not something a CI test on a shared host can require; test_transport_live.py
checks that the transport is applied and leaves the loop unchanged.
The goal's < 0.5 percentage points of extra missed ticks is the bench's to assert (``--max-extra-miss 0.5``).
"""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from ros_helpers import ROOT, module_domain_id

DOMAIN = module_domain_id(200)


def _fifo_allowed() -> bool:
    try:
        return subprocess.run(["chrt", "-f", "20", "true"], capture_output=True, timeout=10).returncode == 0
    except (OSError, subprocess.TimeoutExpired):
        return False


@pytest.mark.timeout(300)
def test_joiners_at_200_hz_composed(tmp_path):
    layout = "composed"
    out = tmp_path / "joiners.json"
    fifo = ["--chrt", "20"] if _fifo_allowed() else []
    p = subprocess.run([sys.executable, str(ROOT / "bench" / "rt_joiners.py"), "--layout", layout, "--rate", "200",
                        "--duration", "40", "--joins", "10", "--no-baseline", "--repeats", "1", *fifo,
                        "--domain-id", DOMAIN, "--json", str(out)], cwd=ROOT, capture_output=True, text=True, timeout=280)
    assert p.returncode == 0, p.stdout[-3000:] + p.stderr[-3000:]
    joined = json.loads(out.read_text())["runs"]["with"][0]
    assert len(joined["joins"]) == 10, joined["joins"]
    assert joined["code"] == 0, p.stdout[-2000:]
    assert joined["rms_ratio"] < 1.5, joined["rms_ratio"]
    assert joined["ticks_seen"] > 0.9 and joined["answered"] > 0.9, (joined["ticks_seen"], joined["answered"])
    # on failure: when the input went stale against the joins' start times, and the run's trips (docs/RELIABILITY.md, "Open")
    assert joined["stale"] == [], (joined["stale"], joined["joins"], joined["trips"], p.stdout[-1500:])
    print("watchdog trips with joiners (not asserted, see the module docstring):", joined["trips"])
