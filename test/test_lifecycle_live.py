"""Managed nodes (``managed: true``) driven through the standard lifecycle services, with real DDS.

The four nodes run in lockstep, the controller and the observer managed; this process drives them with
:class:`msg_tools.lifecycle.LifecycleClient` (the services ``ros2 lifecycle`` calls) and watches ``command`` and
``disturbance_estimate``: unconfigured -> configure -> inactive (nothing published, inputs counted as ignored)
-> activate (the lockstep loop runs: one command per period, stamps without a gap) -> deactivate (exactly one
zero command, then none) -> activate again (the loop resumes at the sample it paused at) -> cleanup (the
controller's endpoints are gone) -> shutdown (the process exits 0). A configure with a refused parameter fails
with the reason in the node's log; an unmanaged node has no lifecycle interface at all.
"""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from dobc_ros.exit_codes import ExitCode
from dobc_ros.messages import stamp_to_ns
from msg_tools.lifecycle import Transition, choose, set_state

from ros_helpers import ROOT, Processes, node_cmd, wait_for

CONFIG = ROOT / "config" / "paper_sec5_working.yaml"
CONTROLLER = "/dobc/adaptive_fuzzy_controller"
OBSERVER = "/dobc/disturbance_observer"
T_NS = 1_000_000  # the config's 1 kHz
pytestmark = pytest.mark.timeout(240)


class Watcher:
    """This test's own ROS session in the nodes' domain: lifecycle clients and the loop topics it records."""

    def __init__(self, domain_id: int, monkeypatch) -> None:
        from diagnostic_msgs.msg import DiagnosticArray
        from sensor_msgs.msg import JointState

        from dobc_ros.ros.topics import DIAGNOSTICS_QOS, LOOP_QOS
        from msg_tools.graph import RosSession

        monkeypatch.setenv("ROS_DOMAIN_ID", str(domain_id))
        monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
        self.session = RosSession(handle_signals=False).__enter__()
        self.got: dict[str, list[tuple[int, np.ndarray]]] = {"command": [], "disturbance_estimate": []}
        for topic in self.got:
            self.session.node.create_subscription(
                JointState, f"/dobc/{topic}",
                lambda m, t=topic: self.got[t].append((stamp_to_ns(m.header.stamp), np.array(m.position))), LOOP_QOS)
        self.diagnostics: dict[str, dict[str, str]] = {}
        self.session.node.create_subscription(DiagnosticArray, "/diagnostics", self._on_diagnostics, DIAGNOSTICS_QOS)

    def _on_diagnostics(self, msg) -> None:
        for st in msg.status:
            self.diagnostics[st.name] = {kv.key: kv.value for kv in st.values} | {"message": st.message}

    def client(self, node: str, timeout: float = 30.0):
        from msg_tools.lifecycle import LifecycleClient

        return LifecycleClient(self.session, node, timeout)

    def spin(self, seconds: float) -> None:
        self.session.spin_until(lambda: False, seconds)

    def spin_until(self, predicate, seconds: float) -> bool:
        return self.session.spin_until(predicate, seconds)

    def close(self) -> None:
        self.session.__exit__(None, None, None)


@pytest.fixture
def watcher_factory(monkeypatch):
    made: list[Watcher] = []

    def make(domain_id: int) -> Watcher:
        made.append(Watcher(domain_id, monkeypatch))
        return made[-1]

    yield make
    for w in made:
        w.close()


def transition(client, label: str) -> tuple[bool, str]:
    return set_state(client, label)


def lockstep_stamps(cmds: list[tuple[int, np.ndarray]]) -> list[int]:
    """The stamps of lockstep commands, each once: a command may repeat only as the same answer again (the plant
    re-sent its state before our answer reached it: README, lockstep), never with other values."""
    out: list[int] = []
    for i, (s, v) in enumerate(cmds):
        if out and s == out[-1]:
            assert np.array_equal(v, cmds[i - 1][1]), f"stamp {s} answered twice with different commands"
            continue
        out.append(s)
    return out


def test_transitions_drive_the_lockstep_loop(tmp_path, watcher_factory):
    with Processes(logdir=tmp_path) as procs:
        w = watcher_factory(procs.domain_id)
        managed = ["--params-file", str(CONFIG), "-p", "managed:=true"]
        procs.start("plant_simulator", node_cmd("plant_simulator", "--params-file", str(CONFIG)))
        procs.start("reference_generator", node_cmd("reference_generator", "--params-file", str(CONFIG)))
        obs = procs.start("disturbance_observer", node_cmd("disturbance_observer", *managed))
        ctrl = procs.start("adaptive_fuzzy_controller", node_cmd("adaptive_fuzzy_controller", *managed))
        c, o = w.client(CONTROLLER), w.client(OBSERVER)
        assert c.state() == ("unconfigured", 1) and o.state() == ("unconfigured", 1)
        assert {t.label for t in c.available()} == {"configure", "shutdown"}

        # configure: built, inactive; the plant starts (its peers are there) but nothing is computed
        assert transition(o, "configure") == (True, "inactive [2]"), procs.log("disturbance_observer")
        assert transition(c, "configure") == (True, "inactive [2]"), procs.log("adaptive_fuzzy_controller")
        assert wait_for(lambda: "peers matched" in procs.log("plant_simulator"), 30), procs.log("plant_simulator")
        w.spin_until(lambda: int(w.diagnostics.get(CONTROLLER, {}).get("ignored_while_inactive[state]", "0")) >= 2, 10)
        diag = w.diagnostics[CONTROLLER]
        assert diag["message"].startswith("inactive") and int(diag["ignored_while_inactive[state]"]) >= 2, diag
        assert w.got["command"] == [] and w.got["disturbance_estimate"] == []

        # activate: the lockstep loop runs, one command per period from x_0 on
        assert transition(o, "activate")[0] and transition(c, "activate") == (True, "active [3]")
        assert w.spin_until(lambda: len(w.got["command"]) >= 300, 60), procs.log("plant_simulator")
        stamps = lockstep_stamps(w.got["command"])
        assert stamps[0] == 0 and np.all(np.diff(stamps) == T_NS), "lockstep commands: 0, T, 2T ... without a gap"
        assert np.all([np.any(v != 0) for _, v in w.got["command"]])

        # deactivate the controller: exactly one zero command (stamped with its last answer), then none
        assert transition(c, "deactivate") == (True, "inactive [2]")
        w.spin(1.5)
        n_cmd = len(w.got["command"])
        w.spin(1.5)  # the plant re-sends its state every 0.25 s meanwhile: still nothing
        cmds = w.got["command"]
        assert len(cmds) == n_cmd
        zeros = [i for i, (_, v) in enumerate(cmds) if np.all(v == 0)]
        assert zeros == [len(cmds) - 1], "one zero command, the last one"
        assert cmds[-1][0] == cmds[-2][0], "the zero command repeats the stamp of the last command"
        paused_at = cmds[-2][0]
        # the observer, deactivated, stops publishing estimates
        assert transition(o, "deactivate")[0]
        w.spin(0.5)
        n_est = len(w.got["disturbance_estimate"])
        w.spin(1.0)
        assert len(w.got["disturbance_estimate"]) == n_est

        # activate again: the loop resumes at the sample it paused at
        assert transition(o, "activate")[0] and transition(c, "activate")[0]
        assert w.spin_until(lambda: len(w.got["command"]) >= n_cmd + 100, 60), procs.log("adaptive_fuzzy_controller")
        resumed = lockstep_stamps(w.got["command"][n_cmd:])
        assert resumed[0] == paused_at + T_NS and np.all(np.diff(resumed) == T_NS)

        # cleanup: back to unconfigured, the controller's loop endpoints are gone
        assert transition(c, "deactivate")[0] and transition(c, "cleanup") == (True, "unconfigured [1]")
        node = w.session.node
        assert w.spin_until(lambda: node.count_publishers("/dobc/command") == 0
                            and node.count_subscribers("/dobc/disturbance_estimate") == 1, 10)  # only this test's
        # configure again (parameters kept and checked again), then shut down from inactive: the process exits 0
        assert transition(c, "configure") == (True, "inactive [2]"), procs.log("adaptive_fuzzy_controller")
        assert c.change(choose(c.available(), "shutdown", "inactive"))  # no state query after: the process is ending
        assert ctrl.wait(10) == ExitCode.OK, procs.log("adaptive_fuzzy_controller")
        # the observer, active, shuts down directly
        assert o.change(choose(o.available(), "shutdown", "active"))
        assert obs.wait(10) == ExitCode.OK, procs.log("disturbance_observer")
    log = procs.log("adaptive_fuzzy_controller")
    assert "configured (inactive)" in log and "activated" in log and "shut down" in log, log


def test_configure_with_a_refused_parameter_fails_with_the_reason(tmp_path, watcher_factory):
    """Through the CLI: ``msg-tools lifecycle set`` exits 1, the node stays unconfigured and says why. A raw
    request with a transition id not valid from the state (no label) is answered ``success: false`` too (rclpy 7.1
    would end the process; see dobc_ros/ros/lifecycle.py)."""
    bad = tmp_path / "bad.yaml"  # keyed by the full name: the config's /**/adaptive_fuzzy_controller key beats -p
    bad.write_text(f"{CONTROLLER}:\n  ros__parameters:\n    gamma: 0.1\n")
    with Processes(logdir=tmp_path) as procs:
        ctrl = procs.start("adaptive_fuzzy_controller", node_cmd(
            "adaptive_fuzzy_controller", "--params-file", str(CONFIG), "--params-file", str(bad), "-p", "managed:=true"))

        def tool(*args: str) -> subprocess.CompletedProcess[str]:
            return subprocess.run([sys.executable, "-m", "msg_tools.cli", "lifecycle", *args, "--timeout", "30"],
                                  env=procs.env, cwd=ROOT, capture_output=True, text=True, timeout=90)

        got = tool("get", CONTROLLER)
        assert (got.returncode, got.stdout.strip()) == (0, "unconfigured [1]"), got.stderr
        for _ in range(2):  # refused again on a retry, nothing half-built left behind
            got = tool("set", CONTROLLER, "configure")
            assert got.returncode == ExitCode.ERROR and "Transitioning failed (now unconfigured [1]" in got.stderr, got
        listed = tool("list", CONTROLLER)
        assert listed.returncode == 0 and "- configure [1]" in listed.stdout and "- shutdown [5]" in listed.stdout
        not_now = tool("set", CONTROLLER, "activate")
        assert not_now.returncode == ExitCode.ERROR and "not available from state unconfigured" in not_now.stderr
        c = watcher_factory(procs.domain_id).client(CONTROLLER)
        assert c.change(Transition(3, "", "", "")) is False  # activate's id, from unconfigured, without its label
        assert c.state() == ("unconfigured", 1)
        assert ctrl.poll() is None, "a refused configure does not end the process"
    log = procs.log("adaptive_fuzzy_controller")
    assert log.count("configure refused:") == 2 and "gamma must be > 0.5 (Theorem 2, eq. (39)), got 0.1" in log, log


def test_an_unmanaged_node_has_no_lifecycle_interface(tmp_path, watcher_factory):
    """managed: false (the default) is today's plain node: no lifecycle services, no transition_event topic."""
    with Processes(logdir=tmp_path) as procs:
        w = watcher_factory(procs.domain_id)
        procs.start("plain", node_cmd("adaptive_fuzzy_controller", "--params-file", str(CONFIG)))
        procs.start("managed", node_cmd("disturbance_observer", "--params-file", str(CONFIG), "-p", "managed:=true"))
        node = w.session.node

        def endpoints(name: str) -> tuple[set[str], set[str]]:
            pubs = {t for t, _ in node.get_publisher_names_and_types_by_node(name, "/dobc")}
            srvs = {s for s, _ in node.get_service_names_and_types_by_node(name, "/dobc")}
            return pubs, srvs

        def discovered() -> bool:
            try:
                return "/dobc/command" in endpoints("adaptive_fuzzy_controller")[0] and \
                    "/dobc/disturbance_observer/change_state" in endpoints("disturbance_observer")[1]
            except Exception:  # noqa: BLE001 - the node is not in the graph yet
                return False

        assert w.spin_until(discovered, 30), procs.log("plain") + procs.log("managed")
        pubs, srvs = endpoints("adaptive_fuzzy_controller")
        assert not any("transition_event" in p for p in pubs) and not any(
            s.rsplit("/", 1)[1] in ("change_state", "get_state", "get_available_transitions") for s in srvs), (pubs, srvs)
        pubs, srvs = endpoints("disturbance_observer")
        assert "/dobc/disturbance_observer/transition_event" in pubs and "/dobc/disturbance_observer/get_state" in srvs
        from msg_tools.errors import NotFoundError

        with pytest.raises(NotFoundError, match="no lifecycle services"):
            w.client(CONTROLLER, timeout=3.0)


def test_realtime_activate_commands_deactivate_one_zero(tmp_path, watcher_factory):
    """Real time (200 Hz): inactive -> nothing commanded while the plant runs; active -> commands flow (their rate
    is not asserted: this is a loaded shared machine); deactivate -> exactly one zero command, then none."""
    realtime = ROOT / "config" / "paper_sec5_working_realtime.yaml"
    with Processes(logdir=tmp_path) as procs:
        w = watcher_factory(procs.domain_id)
        args = ["--params-file", str(realtime), "-p", "time_mode:=realtime"]
        for name in ("plant_simulator", "reference_generator", "disturbance_observer"):
            procs.start(name, node_cmd(name, *args))
        procs.start("adaptive_fuzzy_controller", node_cmd("adaptive_fuzzy_controller", *args, "-p", "managed:=true"))
        c = w.client(CONTROLLER)
        assert transition(c, "configure") == (True, "inactive [2]"), procs.log("adaptive_fuzzy_controller")
        assert wait_for(lambda: "peers matched" in procs.log("plant_simulator"), 30), procs.log("plant_simulator")
        assert w.spin_until(lambda: len(w.got["disturbance_estimate"]) >= 50, 20), procs.log("disturbance_observer")
        assert w.got["command"] == []  # the loop runs, uncommanded
        assert transition(c, "activate")[0]
        assert w.spin_until(lambda: len(w.got["command"]) >= 50, 20), procs.log("adaptive_fuzzy_controller")
        assert transition(c, "deactivate")[0]
        w.spin(1.0)
        n_cmd = len(w.got["command"])
        w.spin(1.0)
        cmds = w.got["command"]
        assert len(cmds) == n_cmd and [i for i, (_, v) in enumerate(cmds) if np.all(v == 0)] == [len(cmds) - 1]
        assert cmds[-1][0] == cmds[-2][0]


@pytest.mark.timeout(300)
def test_dobc_launch_managed_runs_the_loop_like_dobc_sim(tmp_path):
    """``dobc-launch --managed``: configure and activate before the plant starts, so the lockstep run is the
    sampled simulation's (to 1e-9 on every CSV column)."""
    from dobc_ros.core.config import load_params_file, validate
    from dobc_ros.core.records import read_csv
    from dobc_ros.core.simulate import simulate

    from ros_helpers import fresh_domain_id

    out = tmp_path / "run.csv"
    run = subprocess.run([sys.executable, "-m", "dobc_ros.launcher", "--managed", "--config", str(CONFIG), "--duration",
                          "0.5", "--domain-id", str(fresh_domain_id()), "--quiet", "--csv", str(out), "--log-dir",
                          str(tmp_path / "logs")], cwd=ROOT, capture_output=True, text=True, timeout=280)
    assert run.returncode == ExitCode.OK, run.stdout + run.stderr
    log = (tmp_path / "logs" / "adaptive_fuzzy_controller.log").read_text()
    assert "configured (inactive)" in log and "activated" in log, log
    cols, data = read_csv(out)
    values, _ = validate(load_params_file(CONFIG))
    sim = simulate(values, "sampled", 0.5)
    assert cols == sim.columns and data.shape == sim.data.shape
    np.testing.assert_allclose(data, sim.data, rtol=0, atol=1e-9)
