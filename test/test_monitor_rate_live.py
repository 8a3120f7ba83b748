"""``monitor_rate``: the real-time controller thins out its monitor topics, and a live change takes effect.

The four nodes run the shipped 200 Hz real-time config with ``monitor_rate: 20`` (every 10th sample) on the
controller. A bag of ``state``, ``command`` and the two monitor topics recorded during the run must hold, on
``tracking_error`` and ``fuzzy_weights``, the answered samples (those with a ``command``) of index k = c mod 10
only and all of those (the same samples on both, so a recorder can join them); after ``msg-tools param set ...
monitor_rate 0`` the monitors are back on every answered sample. The check is against the commands, not the
states: a real-time controller that misses a state on a loaded host publishes neither its command nor its
monitors, and that is not the thinning (on a second host, a KVM guest, 16 % of the states went unanswered in one
CI run and a check against the states failed). Lockstep refuses ``monitor_rate > 0`` at start, with the reason.
"""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from dobc_ros.launch_table import node_table

from ros_helpers import ROOT, Processes, node_cmd, wait_for

REALTIME = ROOT / "config" / "paper_sec5_working_realtime.yaml"  # control_rate 200 Hz
PERIOD_NS = 5_000_000
pytestmark = pytest.mark.timeout(240)


def _tool(*args: str) -> list[str]:
    return [sys.executable, "-m", "msg_tools.cli", *args]


def _header_stamps(bag: Path) -> dict[str, list[int]]:
    """``{topic name: [header stamp ns, ...]}`` of a closed bag."""
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_HUMBLE)
    stamps: dict[str, list[int]] = {}
    with Reader(bag) as reader:
        for conn, _, raw in reader.messages():
            stamp = store.deserialize_cdr(raw, conn.msgtype).header.stamp
            stamps.setdefault(conn.topic.rsplit("/", 1)[-1], []).append(stamp.sec * 1_000_000_000 + stamp.nanosec)
    return stamps


def _record(procs: Processes, name: str, bag: Path, seconds: float) -> dict[str, list[int]]:
    rec = procs.start(name, _tool("bag", "record", "-o", str(bag), "--duration", str(seconds),
                                  "/dobc/state", "/dobc/command", "/dobc/tracking_error", "/dobc/fuzzy_weights"))
    assert rec.wait(60) == 0, procs.log(name)
    return _header_stamps(bag)


def test_monitors_at_monitor_rate_then_every_sample_after_a_live_change(tmp_path):
    procs = Processes(logdir=tmp_path)
    with procs:
        for entry in node_table("realtime", 60.0):
            overrides = [a for k, v in entry.parameters.items() for a in ("-p", f"{k}:={v}")]
            if entry.name == "adaptive_fuzzy_controller":
                overrides += ["-p", "monitor_rate:=20.0"]
            procs.start(entry.name, node_cmd(entry.name, "--params-file", str(REALTIME), *overrides))
        assert wait_for(lambda: "starting the real-time run" in procs.log("plant_simulator"), 60), procs.log("plant_simulator")

        thinned = _record(procs, "rec1", tmp_path / "thinned", 5.0)
        setp = subprocess.run(_tool("param", "set", "/dobc/adaptive_fuzzy_controller", "monitor_rate", "0.0"),
                              env=procs.env, capture_output=True, text=True, timeout=60)
        assert setp.returncode == 0, setp.stdout + setp.stderr
        time.sleep(0.5)  # applied at the next control step; a margin for the set's round trip
        full = _record(procs, "rec2", tmp_path / "full", 4.0)
        assert procs.procs["plant_simulator"].poll() is None, procs.log("plant_simulator")

    # each topic of a recorder is matched at its own moment (a participant that missed the recorder's first
    # announcements finds it at the next one, up to ~2 s later: state started 1.6-2.1 s after tracking_error in 2
    # of 6 runs here), and --duration counts from the recorder's start: every check is over the span in which the
    # bag has all three topics
    thinned = _common_span(thinned)
    state, command = np.array(thinned["state"]), np.array(thinned["command"])
    span = (state.max() - state.min()) / 1e9
    assert span > 1.0 and len(command) > 200 * span / 3, (len(command), span)  # a third of 200 Hz at the least
    assert set(command.tolist()) <= set(state.tolist())  # answers to published states only
    k0 = command // PERIOD_NS  # the sample index up to a constant offset (stamps are t0 + k T)
    for topic in ("tracking_error", "fuzzy_weights"):
        got = np.array(thinned[topic])
        k = got // PERIOD_NS
        assert len(got) > 5, (topic, len(got))
        assert set(got.tolist()) <= set(command.tolist()), topic  # monitors of answered samples only
        phase = (k[0] - k0[0]) % 10
        assert np.all((k - k0[0]) % 10 == phase), (topic, np.unique((k - k0[0]) % 10))
        due = command[(k0 - k0[0]) % 10 == phase]  # the answered samples of that index
        assert len(got) >= 0.98 * len(due) - 1, (topic, len(got), len(due))  # ... all of them
    assert thinned["tracking_error"] == thinned["fuzzy_weights"]  # the same samples on both monitors

    full = _common_span(full)
    state, command, error = np.array(full["state"]), np.array(full["command"]), np.array(full["tracking_error"])
    span = (state.max() - state.min()) / 1e9
    assert span > 0.5 and len(command) > 200 * span / 3, (len(command), span)
    assert set(error.tolist()) <= set(command.tolist())
    assert len(error) >= 0.98 * len(command), (len(error), len(command))  # every answered sample again
    assert np.any(np.diff(error // PERIOD_NS) % 10 != 0)


def _common_span(stamps: dict[str, list[int]]) -> dict[str, list[int]]:
    """Each topic's stamps within the span where every topic of the bag has messages."""
    lo = max(min(s) for s in stamps.values())
    hi = min(max(s) for s in stamps.values())
    return {t: [x for x in s if lo <= x <= hi] for t, s in stamps.items()}


def test_lockstep_refuses_monitor_rate_with_the_reason(tmp_path):
    procs = Processes(logdir=tmp_path)
    with procs:
        p = procs.start("ctrl", node_cmd("adaptive_fuzzy_controller", "-p", "monitor_rate:=20.0"))
        code = p.wait(60)
    assert code != 0
    assert "monitor_rate > 0 is refused in lockstep" in procs.log("ctrl"), procs.log("ctrl")
