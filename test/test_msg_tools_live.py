"""msg-tools against real processes over DDS on loopback, each test in its own domain.

Run as a script, this file is also the small helper processes the tests start
(``publish-counter``, ``publish-rate``, ``wait-subscribers``).
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from ros_helpers import ROOT, Processes, node_cmd, wait_for

PAPER = ROOT / "config" / "paper_sec5.yaml"
LOOP_TOPICS = ("reference", "state", "disturbance_estimate", "virtual_control", "command", "applied_input",
               "tracking_error", "fuzzy_weights")
STOP_TIME = 0.3
SAMPLES = 301  # k = 0 .. 300 at T = 1 ms
T_NS = 1_000_000
CTRL = "/dobc/adaptive_fuzzy_controller"
pytestmark = pytest.mark.timeout(120)


def tool(*args: str) -> list[str]:
    """The ``msg-tools`` command line (the console script runs the same function)."""
    return [sys.executable, "-m", "msg_tools.cli", *args]


def helper(*args: str) -> list[str]:
    return [sys.executable, __file__, *args]


def run(procs: Processes, cmd: list[str], timeout: float = 30) -> subprocess.CompletedProcess:
    """Run a bounded command in the test's domain (killed by subprocess.run on timeout)."""
    return subprocess.run(cmd, env=procs.env, cwd=ROOT, capture_output=True, text=True, timeout=timeout)


def start_split(procs: Processes, name: str, cmd: list[str]) -> subprocess.Popen:
    """Like ``procs.start`` (ended by PID on exit) but stdout and stderr in separate files, ``<name>.out``/``.err``."""
    with open(procs.logdir / f"{name}.out", "w") as out, open(procs.logdir / f"{name}.err", "w") as err:
        p = subprocess.Popen(cmd, env=procs.env, stdout=out, stderr=err, cwd=ROOT, start_new_session=True)
    procs.procs[name] = p
    return p


def stdout_of(procs: Processes, name: str) -> str:
    return (procs.logdir / f"{name}.out").read_text()


def ours(stderr: str) -> str:
    """stderr without the middleware's own log lines (Fast DDS prints e.g. shared-memory port warnings there)."""
    return "".join(line for line in stderr.splitlines(keepends=True) if "RTPS_" not in line and "\x1b[" not in line)


def logs(procs: Processes, name: str) -> str:
    """Everything ``name`` printed (one log, or its .out and .err)."""
    files = [procs.logdir / f"{name}{ext}" for ext in (".log", ".out", ".err")]
    return "".join(f.read_text() for f in files if f.exists())


def wait_exit(procs: Processes, name: str, timeout: float) -> int:
    p = procs.procs[name]
    assert wait_for(lambda: p.poll() is not None, timeout), f"{name} still running:\n{logs(procs, name)}"
    return p.returncode


def wait_line(procs: Processes, name: str, pattern: str, timeout: float = 30) -> None:
    assert wait_for(lambda: re.search(pattern, procs.log(name)) is not None, timeout), \
        f"{name} never printed {pattern!r}:\n{procs.log(name)}"


def start_nodes(procs: Processes, names: tuple[str, ...] = ("disturbance_observer", "adaptive_fuzzy_controller",
                                                            "reference_generator"), *extra: str) -> None:
    for name in names:
        procs.start(name, node_cmd(name, "--params-file", str(PAPER), *extra))


def start_plant(procs: Processes, subscribers: int = 3) -> None:
    procs.start("plant_simulator", node_cmd("plant_simulator", "--params-file", str(PAPER), "-p", f"stop_time:={STOP_TIME}",
                                            "-p", f"start_after_subscribers:={subscribers}"))


# ------------------------------------------------------------------ topic echo / hz

X0 = """\
header:
  stamp:
    sec: 0
    nanosec: 0
  frame_id: ''
name:
- x1_1
- x1_2
- x2_1
- x2_2
position:
- 0.0
- 0.1
- -0.1
- 0.1
velocity: []
effort: []
---
"""


def test_echo_once_prints_the_first_samples_exactly(tmp_path):
    from dobc_ros.core.config import load_params_file, validate
    from dobc_ros.core.simulate import simulate

    sim = simulate(validate(load_params_file(PAPER))[0], "sampled", 0.001)
    u0, w0 = sim.column("u")[0].tolist(), float(sim.column("w_norm")[0, 0])
    expected = {  # sample 0 of four topics, in four output shapes
        "state": ([], X0),
        "applied_input": (["--csv"], f"0,0,,u_1,u_2,{u0[0]!r},{u0[1]!r},,\n"),
        "tracking_error": (["--field", "header.stamp"], "sec: 0\nnanosec: 0\n---\n"),
        "fuzzy_weights": (["--field", "position"], f"array('d', [{', '.join(repr(v) for v in [w0] + [0.2] * 14)}])\n---\n"),
    }
    with Processes(logdir=tmp_path) as procs:
        start_nodes(procs)
        for name, (extra, _) in expected.items():
            start_split(procs, f"echo_{name}", tool("topic", "echo", f"dobc/{name}", "--once", "--timeout", "40", *extra))
        # the plant starts once the echo of state is matched and every loop topic has a reader besides the loop's
        # nodes (start_after_subscribers = 4: one recorder); the echoes are four of those readers, a plain
        # subscriber takes the other loop topics
        procs.start("other_readers", helper("subscribe", "/dobc/reference", "/dobc/disturbance_estimate",
                                            "/dobc/virtual_control", "/dobc/command"))
        waited = run(procs, helper("wait-subscribers", "/dobc/state", "4", "40"), timeout=60)
        assert waited.returncode == 0, waited.stdout + waited.stderr
        start_plant(procs, subscribers=4)
        for name in expected:
            assert wait_exit(procs, f"echo_{name}", 40) == 0, logs(procs, f"echo_{name}")
        for name, (_, text) in expected.items():
            assert stdout_of(procs, f"echo_{name}") == text, name


def test_hz_of_a_50_hz_publisher(tmp_path):
    with Processes(logdir=tmp_path) as procs:
        procs.start("pub", helper("publish-rate", "/mt_rate", "50"))
        r = run(procs, tool("topic", "hz", "/mt_rate", "--duration", "3.5", "--window", "20", "--timeout", "20"), timeout=60)
    assert r.returncode == 0, r.stdout + r.stderr
    reports = re.findall(r"average rate: ([\d.]+)\n\tmin: ([\d.]+)s max: ([\d.]+)s std dev: ([\d.]+)s window: (\d+)\n", r.stdout)
    assert len(reports) >= 2, r.stdout
    rate, lo, hi, _, window = reports[-1]
    assert 40 < float(rate) < 60 and float(lo) <= 0.02 <= float(hi) and window == "20", r.stdout


# ------------------------------------------------------------------ bag record of a lockstep run

@pytest.fixture(scope="module")
def lockstep_bag(tmp_path_factory):
    """A recorded lockstep run (paper config, stop_time 0.3, the plant waiting for the recorder) and dobc-sim's CSV."""
    tmp = tmp_path_factory.mktemp("lockstep")
    out = tmp / "run"
    with Processes(logdir=tmp) as procs:
        start_nodes(procs)
        topics = [f"/dobc/{t}" for t in LOOP_TOPICS] + ["/clock"]
        procs.start("recorder", tool("bag", "record", "-o", str(out), *topics, "--timeout", "40"))
        start_plant(procs, subscribers=4)
        wait_line(procs, "recorder", r"recording: 9 topics", 45)
        assert wait_exit(procs, "plant_simulator", 60) == 0, procs.log("plant_simulator")
        assert procs.stop("recorder", timeout=40) == 0, procs.log("recorder")
        sim = run(procs, [sys.executable, "-m", "dobc_ros.sim", "--config", str(PAPER), "--mode", "sampled",
                          "--duration", str(STOP_TIME), "-o", str(tmp / "sim.csv")], timeout=60)
        assert sim.returncode == 0, sim.stderr
        return out, tmp / "sim.csv", procs.log("recorder")


def _read_rosbags(path: Path) -> dict[str, list]:
    from rosbags.rosbag2 import Reader

    from msg_tools.bag import typestore

    store, msgs = typestore(), {}
    with Reader(path) as reader:
        for conn, t, raw in reader.messages():
            msgs.setdefault(conn.topic, []).append((conn.msgtype, t, store.deserialize_cdr(raw, conn.msgtype)))
    return msgs


def test_recorded_bag_reads_back_with_rosbags_and_mcap(lockstep_bag):
    from mcap_ros2.reader import read_ros2_messages

    bag, _, log = lockstep_bag
    msgs = _read_rosbags(bag)
    assert set(msgs) == {f"/dobc/{t}" for t in LOOP_TOPICS} | {"/clock"}
    printed = dict(re.findall(r"^  (/\S+): (\d+)$", log, re.M))
    for topic, got in msgs.items():
        assert printed[topic] == str(len(got)), log  # the counts it printed are the counts in the bag
        assert [t for _, t, _ in got] == sorted(t for _, t, _ in got)  # receive-time stamps, in order
        assert {m for m, _, _ in got} == {"rosgraph_msgs/msg/Clock" if topic == "/clock" else "sensor_msgs/msg/JointState"}
        stamps = [(msg.clock if topic == "/clock" else msg.header.stamp) for _, _, msg in got]
        # every sample 0..300 was published once (a re-send after a stall would repeat one, never skip one)
        assert sorted({s.sec * 10**9 + s.nanosec for s in stamps}) == [k * T_NS for k in range(SAMPLES)], topic
    x0 = msgs["/dobc/state"][0][2]
    assert list(x0.name) == ["x1_1", "x1_2", "x2_1", "x2_2"] and x0.position.tolist() == [0.0, 0.1, -0.1, 0.1]
    mcaps = list(bag.glob("*.mcap"))
    assert len(mcaps) == 1
    by_topic: dict[str, list] = {}
    for m in read_ros2_messages(str(mcaps[0])):
        by_topic.setdefault(m.channel.topic, []).append(m)
    assert {t: len(v) for t, v in by_topic.items()} == {t: len(v) for t, v in msgs.items()}
    for topic, got in msgs.items():
        for (msgtype, t, ours), theirs in zip(got, by_topic[topic]):
            assert theirs.schema.name == msgtype and theirs.log_time_ns == t
            if topic != "/clock":
                assert list(theirs.ros_msg.name) == list(ours.name)
                assert list(theirs.ros_msg.position) == ours.position.tolist()


def test_bag_info_of_the_run(lockstep_bag):
    bag, _, _ = lockstep_bag
    with Processes() as procs:
        r = run(procs, tool("bag", "info", str(bag)))
    assert r.returncode == 0, r.stderr
    assert "Storage id:        mcap" in r.stdout
    assert re.search(r"Topic: /dobc/state \| Type: sensor_msgs/msg/JointState \| Count: \d+ \| Serialization Format: cdr", r.stdout)


def test_export_of_lockstep_run_equals_dobc_sim_sampled(lockstep_bag, tmp_path):
    from dobc_ros.core.records import read_csv

    bag, sim_csv, _ = lockstep_bag
    with Processes() as procs:
        r = run(procs, tool("bag", "export", str(bag), "-o", str(tmp_path / "run.csv")))
    assert r.returncode == 0, r.stderr
    cols, data = read_csv(tmp_path / "run.csv")
    sim_cols, sim = read_csv(sim_csv)
    assert cols == sim_cols and data.shape == sim.shape == (SAMPLES, 18)
    diff = np.abs(data - sim)
    bad = [(cols[j], data[int(np.argmax(diff[:, j] > 1e-9)), 0], float(diff[:, j].max())) for j in range(len(cols))
           if diff[:, j].max() > 1e-9]
    assert not bad, f"columns differing by > 1e-9 (column, first t, max |diff|): {bad}"


# ------------------------------------------------------------------ nothing received is lost on a signal

@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_signal_loses_nothing_received(tmp_path, sig):
    """The publisher signals the recorder the moment its reader has acknowledged the last of a burst,
    so most of the burst is still waiting in the reader when the signal lands."""
    from msg_tools.bag import RECORD_DEPTH

    n = RECORD_DEPTH
    out = tmp_path / "counter"
    with Processes(logdir=tmp_path) as procs:
        rec = procs.start("recorder", tool("bag", "record", "-a", "-o", str(out)))
        wait_line(procs, "recorder", r"recording: \d+ topics")
        procs.start("pub", helper("publish-counter", "/mt_counter", str(n), str(rec.pid), str(int(sig))))
        assert wait_exit(procs, "recorder", 60) == 0, procs.log("recorder") + procs.log("pub")
        assert f"published {n} acked True" in procs.log("pub")
    assert "new: /mt_counter" in procs.log("recorder")  # -a found the topic that appeared after it started
    assert re.search(rf"^  /mt_counter: {n}$", procs.log("recorder"), re.M), procs.log("recorder")
    got = _read_rosbags(out)["/mt_counter"]
    assert [msg.data for _, _, msg in got] == list(range(n))


# ------------------------------------------------------------------ param

def test_param_set_get_dump_load_on_a_live_controller(tmp_path):
    from dobc_ros.core.config import load_params_file

    dump = tmp_path / "ctrl.yaml"
    with Processes(logdir=tmp_path) as procs:
        start_nodes(procs, ("adaptive_fuzzy_controller",))

        def ok(*args: str, code: int = 0) -> subprocess.CompletedProcess:
            r = run(procs, tool("param", *args, "--timeout", "20"))
            assert r.returncode == code, f"{args}: {r.stdout}{r.stderr}"
            return r

        assert ok("set", CTRL, "gamma", "60").stdout == "Set parameter successful\n"  # an int for a double
        refused = ok("set", CTRL, "gamma", "0.1", code=1)
        assert refused.stdout == "" and ours(refused.stderr).startswith("Setting parameter failed: gamma must be > 0.5")
        assert ok("get", CTRL, "gamma").stdout == "Double value is: 60.0\n"
        assert ok("set", CTRL, "k", "[150]").stdout == "Set parameter successful\n"
        assert ok("get", CTRL, "k").stdout == "Double values are: array('d', [150.0])\n"
        assert "  gamma\n" in ok("list", CTRL).stdout
        ok("dump", CTRL, "-o", str(dump))
        text = dump.read_text()
        assert text.startswith(f"{CTRL}:\n  ros__parameters:\n") and "    gamma: 60.0\n" in text and "    k:\n    - 150.0\n" in text
        dumped = yaml_load(dump)[CTRL]["ros__parameters"]
        dumped["beta"] = 0.003
        changed = tmp_path / "changed.yaml"
        changed.write_text(yaml_dump({CTRL: {"ros__parameters": dumped}}))
        loaded = ok("load", CTRL, str(changed)).stdout
        assert "Set parameter beta successful\n" in loaded and "Set parameter n successful: unchanged (read-only)\n" in loaded
        assert ok("get", CTRL, "beta").stdout == "Double value is: 0.003\n"
        procs.stop("adaptive_fuzzy_controller")
        # the dump is a --params-file the node starts from
        procs.start("restarted", node_cmd("adaptive_fuzzy_controller", "--params-file", str(dump)))
        assert ok("get", CTRL, "gamma").stdout == "Double value is: 60.0\n"
        assert procs.procs["restarted"].poll() is None, procs.log("restarted")
    values = load_params_file(dump)  # dobc-sim reads a node's dump too (rclpy's own parameters are skipped)
    assert values["gamma"] == 60.0 and values["k"] == [150.0]


def yaml_load(path: Path) -> dict:
    import yaml

    return yaml.safe_load(path.read_text())


def yaml_dump(doc: dict) -> str:
    import yaml

    return yaml.safe_dump(doc, default_flow_style=False)


# ------------------------------------------------------------------ helper processes

def _helper_main(argv: list[str]) -> int:
    import rclpy
    from rclpy.executors import ExternalShutdownException
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

    rclpy.init()
    node = rclpy.create_node("mt_helper")
    try:
        mode, topic = argv[0], argv[1]
        if mode == "wait-subscribers":
            end = time.monotonic() + float(argv[3])
            while node.count_subscribers(topic) < int(argv[2]):
                if time.monotonic() > end:
                    print(f"{topic}: {node.count_subscribers(topic)} subscribers", flush=True)
                    return 1
                time.sleep(0.05)
            return 0
        if mode == "subscribe":  # a plain reader of the JointState topics given
            from sensor_msgs.msg import JointState

            for t in argv[1:]:
                node.create_subscription(JointState, t, lambda _m: None, 100)  # the node keeps them
            rclpy.spin(node)
            return 0
        from std_msgs.msg import Int64

        if mode == "publish-rate":
            pub = node.create_publisher(Int64, topic, 10)
            node.create_timer(1.0 / float(argv[2]), lambda: pub.publish(Int64(data=1)))
            rclpy.spin(node)
        elif mode == "publish-counter":
            n = int(argv[2])
            pub = node.create_publisher(Int64, topic, QoSProfile(history=HistoryPolicy.KEEP_ALL, depth=n,
                                                                 reliability=ReliabilityPolicy.RELIABLE))
            end = time.monotonic() + 30
            while pub.get_subscription_count() < 1 and time.monotonic() < end:
                time.sleep(0.05)
            for i in range(n):
                pub.publish(Int64(data=i))
            acked = pub.wait_for_all_acked(rclpy.duration.Duration(seconds=20))
            if len(argv) > 3:  # signal the recorder at once
                os.kill(int(argv[3]), int(argv[4]))
            print(f"published {n} acked {acked}", flush=True)
            rclpy.spin(node)
        return 0
    except (KeyboardInterrupt, ExternalShutdownException):
        return 0
    finally:
        node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()


if __name__ == "__main__":
    sys.exit(_helper_main(sys.argv[1:]))
