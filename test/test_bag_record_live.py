"""``msg-tools bag record -a`` stopped by a signal while the loop runs at its real-time rate (200 Hz).

The loop is the four nodes with the shipped real-time config (as ``dobc-launch --mode realtime`` starts them),
so messages keep arriving all through the stop: the first SIGINT/SIGTERM must end the recording within 2 s with
exit 0, a bag with its metadata, and nothing in it received later than the signal + 1 s; a second signal right
after the first ends it at once, with the bag still readable. The stop itself (:meth:`BagRecorder.drain`: take
what had been received, up to the cutoff, within a time limit, or until a second signal) is also checked without
DDS, on queues whose contents the test sets.
"""

from __future__ import annotations

import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from dobc_ros.launch_table import node_table

from ros_helpers import ROOT, Processes, node_cmd, wait_for

REALTIME = ROOT / "config" / "paper_sec5_working_realtime.yaml"  # control_rate 200 Hz
LOOP_TOPICS = ("state", "reference", "tracking_error", "command", "applied_input", "virtual_control",
               "disturbance_estimate", "fuzzy_weights")
#: what every ROS 2 node of the loop adds to the graph
NODE_TOPICS = ("/diagnostics", "/rosout", "/parameter_events")
RECORD_TIME = 3.0  # s of recording before the signal
pytestmark = pytest.mark.timeout(180)


def _tool(*args: str) -> list[str]:
    return [sys.executable, "-m", "msg_tools.cli", *args]


def _start_loop(procs: Processes) -> None:
    """The four nodes in real time for 30 s, with the parameters dobc-launch gives them."""
    for entry in node_table("realtime", 30.0):
        overrides = [a for k, v in entry.parameters.items() for a in ("-p", f"{k}:={v}")]
        procs.start(entry.name, node_cmd(entry.name, "--params-file", str(REALTIME), *overrides))
    assert wait_for(lambda: "starting the real-time run" in procs.log("plant_simulator"), 60), procs.log("plant_simulator")


def _topics_recorded(log: str) -> int:
    """How many topics the recorder says it records (its last ``recording: N topics`` line)."""
    counts = re.findall(r"^recording: (\d+) topics", log, re.M)
    return int(counts[-1]) if counts else 0


def _read(bag: Path) -> dict[str, list[int]]:
    """``{topic: [log_time_ns, ...]}`` of a closed bag (rosbags' Reader needs its metadata.yaml)."""
    from rosbags.rosbag2 import Reader

    stamps: dict[str, list[int]] = {}
    with Reader(bag) as reader:
        for conn, t, _ in reader.messages():
            stamps.setdefault(conn.topic, []).append(t)
    return stamps


def _record_and_signal(tmp_path: Path, signals: list[tuple[float, int]]) -> tuple[Processes, Path, int, float, int]:
    """Record ``-a`` for :data:`RECORD_TIME` s of the running loop, then send ``signals`` ((delay s, signum), the
    first delay from the end of the recording time); returns (procs, bag, first signal's epoch ns, seconds from the
    last signal to the recorder's exit, its exit code)."""
    bag = tmp_path / "bag"
    procs = Processes(logdir=tmp_path)
    with procs:
        _start_loop(procs)
        rec = procs.start("recorder", _tool("bag", "record", "-a", "-o", str(bag)))
        # every topic of the graph subscribed: the loop's and the nodes' /diagnostics, /rosout, /parameter_events
        # (-a finds them over a few discovery rounds on a loaded machine). Not "more than the loop's": that let a
        # fresh-clone CI run start its 3 s with 10 of the 11 (applied_input found 2 s later, span 0.997 s, twice)
        everything = len(LOOP_TOPICS) + len(NODE_TOPICS)
        assert wait_for(lambda: _topics_recorded(procs.log("recorder")) >= everything, 30), procs.log("recorder")
        time.sleep(RECORD_TIME)
        first = None
        for delay, signum in signals:
            time.sleep(delay)
            first = first or time.time_ns()
            rec.send_signal(signum)
        sent = time.monotonic()
        try:
            code = rec.wait(10)
        except subprocess.TimeoutExpired:
            code = None
        took = time.monotonic() - sent
        # the loop was running all through the stop (so messages kept arriving)
        assert procs.procs["plant_simulator"].poll() is None, procs.log("plant_simulator")
    assert code is not None, f"the recorder was still running 10 s after the signal\n{procs.log('recorder')}"
    assert first is not None
    return procs, bag, first, took, code


def _assert_complete_bag(bag: Path, procs: Processes) -> dict[str, list[int]]:
    assert (bag / "metadata.yaml").is_file(), procs.log("recorder")
    info = subprocess.run(_tool("bag", "info", str(bag)), env=procs.env, capture_output=True, text=True, timeout=60)
    assert info.returncode == 0, info.stderr
    assert "Recovered" not in info.stdout  # closed properly, not read back from a killed recorder's stream
    stamps = _read(bag)
    total = int(re.search(r"^Messages:\s+(\d+)$", info.stdout, re.M).group(1))
    assert total == sum(map(len, stamps.values()))
    return stamps


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_one_signal_stops_the_recorder_within_2_s(tmp_path, sig):
    procs, bag, t_signal, took, code = _record_and_signal(tmp_path, [(0.0, sig)])
    log = procs.log("recorder")
    assert code == 0, log
    assert took < 2.0, f"exit {took:.2f} s after the signal\n{log}"
    stamps = _assert_complete_bag(bag, procs)
    late = {t: (max(s) - t_signal) / 1e9 for t, s in stamps.items() if max(s) > t_signal + 1_000_000_000}
    assert not late, f"received later than the signal + 1 s (s after the signal): {late}"
    for name in LOOP_TOPICS:
        got = stamps.get(f"/dobc/{name}", [])
        assert got, (name, log)
        # it recorded the loop at its rate up to the signal, from the topic's first message on (the recorder
        # subscribes when the graph shows the topic, which a subscriber of it can show before the writer is
        # matched: one CI run, on a loaded machine, had 178 state messages at 5 ms spacing against 596 on the
        # other topics, ~2 s of state missing, not known whether at the start): a third of 200 Hz over
        # that span at the least (the run shares 2 cores), over 1 s of it, and the last message within 0.5 s
        # before the signal
        span = (t_signal - min(got)) / 1e9
        assert span > 1.0, (name, span, log)
        assert len(got) > 200 * span / 3, (name, len(got), span, log)
        assert max(got) > t_signal - 500_000_000, (name, (max(got) - t_signal) / 1e9)
    # what it says it wrote is what the bag holds
    for topic, s in stamps.items():
        assert re.search(rf"^  {re.escape(topic)}: {len(s)}$", log, re.M), (topic, len(s), log)


def test_second_signal_ends_it_at_once_with_a_readable_bag(tmp_path):
    procs, bag, t_signal, took, code = _record_and_signal(tmp_path, [(0.0, signal.SIGINT), (0.01, signal.SIGINT)])
    assert code == 0, procs.log("recorder")
    # the bound of one signal: what is left after the taking is cut (closing the bag, ending the process) is the
    # same, and takes > 1 s on a loaded 2-core machine (1.47 s measured at load 11)
    assert took < 2.0, f"exit {took:.2f} s after the second signal\n{procs.log('recorder')}"
    stamps = _assert_complete_bag(bag, procs)
    assert stamps.get("/dobc/state"), stamps.keys()
    assert max(max(s) for s in stamps.values()) <= t_signal + 1_000_000_000


# ------------------------------------------------------------------ the stop without DDS

class _Queue:
    """A subscription's queue as the recorder takes from it (``handle.take_message``): ``(raw, info)`` items."""

    def __init__(self, items):
        self.items = iter(items)
        self.handle = self
        self.msg_type = None
        self.taken = 0

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False

    def take_message(self, msg_type, raw):
        assert raw
        item = next(self.items, None)
        self.taken += item is not None
        return item


def _recorder_with_queue(tmp_path: Path, items):
    import types

    from msg_tools.bag import BagRecorder

    destroyed = []
    session = types.SimpleNamespace(node=types.SimpleNamespace(destroy_subscription=destroyed.append))
    recorder = BagRecorder(session, tmp_path / "bag")
    conn = recorder.writer.add_connection("/t", "std_msgs/msg/Int64", typestore=recorder.store)
    queue = _Queue(items)
    recorder._connections["/t"], recorder._subscriptions["/t"], recorder.counts["/t"] = conn, queue, 0
    return recorder, queue, destroyed


def _int64(store, i: int) -> bytes:
    msg = store.types["std_msgs/msg/Int64"](data=i)
    return bytes(store.serialize_cdr(msg, "std_msgs/msg/Int64"))


def test_drain_takes_what_was_received_before_the_cutoff_and_unsubscribes(tmp_path):
    from msg_tools.bag import typestore

    store = typestore()
    cutoff = 5_000
    # five received before the cutoff, then one after it, then more before it (from another writer, say): the
    # taking stops at the first one after the cutoff, as everything behind it in the queue arrived later
    items = [(_int64(store, i), {"received_timestamp": 1_000 + i}) for i in range(5)]
    items += [(_int64(store, 99), {"received_timestamp": cutoff + 1})]
    items += [(_int64(store, 7), {"received_timestamp": 2_000})] * 3
    recorder, queue, destroyed = _recorder_with_queue(tmp_path, items)
    recorder.cutoff = cutoff
    assert recorder.drain() is True
    assert (recorder.counts["/t"], recorder.late, queue.taken) == (5, 1, 6)
    assert destroyed == [queue] and not recorder._subscriptions
    recorder.close()
    stamps = _read(tmp_path / "bag")
    assert stamps == {"/t": [1_000, 1_001, 1_002, 1_003, 1_004]}


def test_drain_is_bounded_in_time_and_by_a_second_signal(tmp_path):
    import itertools

    from msg_tools.bag import typestore

    raw = _int64(typestore(), 1)
    endless = ((raw, {"received_timestamp": 1}) for _ in itertools.count())  # a backlog that never empties
    recorder, queue, _ = _recorder_with_queue(tmp_path / "a", endless)
    recorder.cutoff = 10
    start = time.monotonic()
    assert recorder.drain(limit=0.3) is False
    assert 0.3 <= time.monotonic() - start < 1.0 and queue.taken > 10
    recorder.close()

    recorder, queue, destroyed = _recorder_with_queue(tmp_path / "b", ((raw, {"received_timestamp": 1})
                                                                       for _ in itertools.count()))
    recorder.cutoff = 10
    start = time.monotonic()
    assert recorder.drain(limit=30.0, abandon=lambda: queue.taken >= 3) is False
    assert time.monotonic() - start < 0.5 and queue.taken == 3 and destroyed == [queue]
    recorder.close()
