"""Multi-process tests of the four nodes with real DDS on loopback (each test in its own domain)."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose

from dobc_ros.core.config import load_params_file, validate
from dobc_ros.core.records import read_csv
from dobc_ros.core.sampled import SampledLoop
from dobc_ros.core.simulate import simulate

from ros_helpers import NODES, ROOT, Processes, node_cmd, wait_for

PAPER = ROOT / "config" / "paper_sec5.yaml"
pytestmark = pytest.mark.timeout(180)


def run_lockstep(tmp_path: Path, config: Path, stop_time: float, extra: dict[str, list[str]] | None = None,
                 during=None) -> tuple[list[str], np.ndarray, Processes]:
    """Run the four nodes in lockstep plus the collector; return the collected CSV."""
    out = tmp_path / "lockstep.csv"
    procs = Processes(logdir=tmp_path)
    with procs:
        col = procs.start("collector", [sys.executable, str(ROOT / "test" / "collector.py"), str(out), "120"])
        for name in NODES:
            args = ["--params-file", str(config)]
            if name == "plant_simulator":
                args += ["-p", f"stop_time:={stop_time}", "-p", "start_after_subscribers:=4"]
            args += (extra or {}).get(name, [])
            procs.start(name, node_cmd(name, *args))
        if during is not None:
            during(procs)
        assert wait_for(lambda: procs.procs["plant_simulator"].poll() is not None, 150), procs.log("plant_simulator")
        assert procs.procs["plant_simulator"].returncode == 0, procs.log("plant_simulator")
        col.wait(30)
    cols, data = read_csv(out)
    return cols, data, procs


def test_lockstep_matches_sampled_simulation(tmp_path):
    cols, data, _ = run_lockstep(tmp_path, PAPER, 1.0)
    values, _ = validate(load_params_file(PAPER))
    sim = simulate(values, "sampled", 1.0)
    assert cols == sim.columns
    assert data.shape == sim.data.shape == (1001, 18)
    assert_allclose(data, sim.data, rtol=0, atol=1e-9)


def run_composed_lockstep(tmp_path: Path, config: Path, stop_time: float, during=None) -> tuple[list[str], np.ndarray, Processes]:
    """The composed process in lockstep plus the collector (``during(procs, collector)`` once the loop runs);
    returns the collected CSV; asserts exit 0 at stop_time."""
    import yaml

    out = tmp_path / "lockstep.csv"
    plant = tmp_path / "plant.yaml"
    plant.write_text(yaml.safe_dump({"/dobc/plant_simulator": {"ros__parameters": {"stop_time": stop_time,
                                                                                   "start_after_subscribers": 4}}}))
    with Processes(logdir=tmp_path) as procs:
        col = procs.start("collector", [sys.executable, str(ROOT / "test" / "collector.py"), str(out), "120"])
        comp = procs.start("composed", [sys.executable, "-m", "dobc_ros.nodes.composed", "--ros-args", "-r", "__ns:=/dobc",
                                        "--params-file", str(config), "--params-file", str(plant)])
        if during is not None:
            assert wait_for(lambda: "peers matched" in procs.log("composed"), 60), procs.log("composed")
            during(procs, col)
        assert comp.wait(150) == 0, procs.log("composed")
        col.wait(30)
    cols, data = read_csv(out)
    return cols, data, procs


def test_composed_process_lockstep_matches_sampled_simulation(tmp_path):
    """The four nodes in one process (``composed``, ``dobc-launch --composed``): the same run, and exit 0 at stop_time."""
    cols, data, procs = run_composed_lockstep(tmp_path, PAPER, 1.0)
    log = procs.log("composed")
    assert "[dobc.plant_simulator]: peers matched" in log and "[dobc.disturbance_observer]: estimate initialised" in log, log
    values, _ = validate(load_params_file(PAPER))
    sim = simulate(values, "sampled", 1.0)
    assert cols == sim.columns
    assert data.shape == sim.data.shape == (1001, 18)
    assert_allclose(data, sim.data, rtol=0, atol=1e-9)


def _sampled_with_gain_change(values, steps, k_change, new):
    """dobc-sim's sampled loop (core/sampled.SampledLoop) with a parameter change applied at step k_change."""
    loop = SampledLoop(values)
    x = loop.x0
    vs = []
    for k in range(steps + 1):
        if k == k_change:
            loop.set_params(new, x)
        s = loop.output(k, x)
        vs.append(s.out.v)
        x = loop.update(s)
    return np.array(vs)


class ParamSetter:
    """A parameter client in its own process, started (and its services found) before the run, so that a set
    lands within milliseconds of the request, however fast the lockstep loop runs."""

    CODE = (
        "import json, sys, rclpy\n"
        "from rclpy.parameter import Parameter\n"
        "from rclpy.parameter_client import AsyncParameterClient\n"
        "from sensor_msgs.msg import JointState\n"
        "rclpy.init()\n"
        "n = rclpy.create_node('setter')\n"
        "c = AsyncParameterClient(n, sys.argv[1])\n"
        "commands = []\n"
        "n.create_subscription(JointState, '/dobc/command', commands.append, 10)\n"
        "assert c.wait_for_services(30.0)\n"
        "print('ready', flush=True)\n"
        "for line in sys.stdin:\n"
        "    if line.strip() == 'wait':\n"
        "        while not commands:\n"
        "            rclpy.spin_once(n, timeout_sec=0.1)\n"
        "        print(json.dumps(len(commands)), flush=True)\n"
        "        continue\n"
        "    f = c.set_parameters([Parameter(k, value=v) for k, v in json.loads(line).items()])\n"
        "    rclpy.spin_until_future_complete(n, f, timeout_sec=10.0)\n"
        "    print(json.dumps([[r.successful, r.reason] for r in f.result().results]), flush=True)\n"
    )

    def __init__(self, domain_id: int, node: str) -> None:
        from ros_helpers import ros_env

        self.p = subprocess.Popen([sys.executable, "-c", self.CODE, node], env=ros_env(domain_id), stdin=subprocess.PIPE,
                                  stdout=subprocess.PIPE, text=True)
        assert self.p.stdout is not None and self.p.stdout.readline().strip() == "ready"

    def set(self, assignments: dict) -> list:
        return self._ask(json.dumps(assignments))

    def wait_for_command(self) -> int:
        """Return once the setter has received a ``/dobc/command`` (the loop has computed a step)."""
        return self._ask("wait")

    def _ask(self, line: str):
        assert self.p.stdin is not None and self.p.stdout is not None
        self.p.stdin.write(line + "\n")
        self.p.stdin.flush()
        return json.loads(self.p.stdout.readline())

    def close(self) -> None:
        self.p.kill()
        self.p.wait(10)


def test_parameter_set_during_run_applies_from_next_step_and_refusals_give_reasons(tmp_path):
    results = {}

    def during(procs):
        setter = ParamSetter(procs.domain_id, "/dobc/adaptive_fuzzy_controller")
        try:
            # after the loop's first step (a fixed sleep after the plant's start was not enough on a loaded host:
            # the change then landed before step 0's command and the check k > 0 below failed)
            setter.wait_for_command()
            results["good"] = setter.set({"gamma": 60})  # an integer literal for a double
            results["bad"] = setter.set({"gamma": 0.1})
            results["hurwitz"] = setter.set({"k": [-2.0]})
            results["readonly"] = setter.set({"fuzzy_rules": "grid"})
        finally:
            setter.close()

    cols, data, procs = run_lockstep(tmp_path, PAPER, 1.2, during=during)
    assert results["bad"] == [[False, "gamma must be > 0.5 (Theorem 2, eq. (39)), got 0.1"]]
    assert results["hurwitz"][0][0] is False and "Hurwitz" in results["hurwitz"][0][1]
    assert results["readonly"][0][0] is False and "read-only" in results["readonly"][0][1]
    assert results["good"] == [[True, ""]]
    log = (tmp_path / "adaptive_fuzzy_controller.log").read_text()
    assert "parameter gamma: 50 -> 60 (applied at this step)" in log  # floats as %.6g
    values, _ = validate(load_params_file(PAPER))
    v_rec = data[:, [cols.index("v_1"), cols.index("v_2")]]
    unchanged = simulate(values, "sampled", 1.2).column("v")
    differs = np.flatnonzero(np.any(np.abs(v_rec - unchanged) > 1e-9, axis=1))
    assert differs.size, "the gain change had no effect"
    k = int(differs[0])
    assert 0 < k < len(v_rec) - 1
    # every step from k on is exactly the loop with gamma = 60 from step k: the change took effect at one step boundary
    assert_allclose(v_rec, _sampled_with_gain_change(values, len(v_rec) - 1, k, {"gamma": 60.0}), rtol=0, atol=1e-9)


def test_plant_saturation_limits_change_during_run(tmp_path):
    def during(procs):
        setter = ParamSetter(procs.domain_id, "/dobc/plant_simulator")
        try:
            assert wait_for(lambda: "starting the lockstep run" in (tmp_path / "plant_simulator.log").read_text(), 60)
            time.sleep(0.3)  # past the first 50 steps (the check below) at any rate up to ~1000 steps/s: 1200 take >= 1.2 s
            r = setter.set({"saturation_lower": [-0.5, -0.5], "saturation_upper": [0.5, 0.5]})
        finally:
            setter.close()
        assert r == [[True, ""], [True, ""]]

    cols, data, _ = run_lockstep(tmp_path, PAPER, 1.2, during=during)
    u = data[:, [cols.index("u_1"), cols.index("u_2")]]
    assert np.abs(u[:50]).max() > 1.0  # the paper's limits at the start
    assert np.abs(u[-50:]).max() <= 0.5 + 1e-12  # the new limits at the end


def test_bad_parameters_at_launch_are_refused_with_the_reason(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("/dobc/adaptive_fuzzy_controller:\n  ros__parameters:\n    gamma: 0.2\n")
    with Processes(logdir=tmp_path) as procs:
        p = procs.start("ctrl", node_cmd("adaptive_fuzzy_controller", "--params-file", str(PAPER), "--params-file", str(bad)))
        p.wait(30)
    assert p.returncode == 1
    assert "gamma must be > 0.5" in procs.log("ctrl")


# colcon from the PATH, or beside this interpreter (a venv that is not activated, as in .ci/run)
COLCON = shutil.which("colcon") or shutil.which("colcon", path=str(Path(sys.executable).parent))


@pytest.mark.skipif(COLCON is None, reason="colcon not installed")
def test_colcon_build_layout_and_executables_start(tmp_path):
    src = tmp_path / "ws" / "src" / "dobc_ros"
    files = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True).stdout.split()
    for f in files:
        (src / f).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(ROOT / f, src / f)
    b = subprocess.run([str(COLCON), "build"], cwd=tmp_path / "ws", capture_output=True, text=True, timeout=300)
    assert b.returncode == 0, b.stdout + b.stderr
    lib = tmp_path / "ws" / "install" / "dobc_ros" / "lib" / "dobc_ros"
    assert (tmp_path / "ws" / "install" / "dobc_ros" / "share" / "ament_index" / "resource_index" / "packages" / "dobc_ros").exists()
    assert (tmp_path / "ws" / "install" / "dobc_ros" / "share" / "dobc_ros" / "package.xml").exists()
    # the Fast DDS profile of --transport udp-loopback / transport:=udp-loopback is installed with the configs
    assert (tmp_path / "ws" / "install" / "dobc_ros" / "share" / "dobc_ros" / "config" / "fastdds_udp_loopback.xml").is_file()
    for exe in (*NODES, "composed", "receding_controller", "composed_receding", "dobc-sim", "dobc-launch", "msg-tools"):
        assert os.access(lib / exe, os.X_OK), exe
    # the installed executables run the installed package (what `ros2 run dobc_ros <name>` does)
    site = next((tmp_path / "ws" / "install" / "dobc_ros" / "lib").glob("python3*/site-packages"))
    env_extra = {"PYTHONPATH": f"{site}"}
    with Processes(logdir=tmp_path) as procs:
        procs.env.update(env_extra)
        for exe in NODES:
            procs.start(exe, [str(lib / exe), "--ros-args", "-r", "__ns:=/dobc", "--params-file", str(PAPER)])
        time.sleep(3.0)
        for exe in NODES:
            assert procs.procs[exe].poll() is None, procs.log(exe)
        for exe in NODES:
            assert procs.stop(exe) in (0, -2), procs.log(exe)
    h = subprocess.run([str(lib / "dobc-sim"), "--help"], capture_output=True, text=True, env=os.environ | env_extra, timeout=60)
    assert h.returncode == 0 and "dobc-sim" in h.stdout


REALTIME = ROOT / "config" / "paper_sec5_working_realtime.yaml"  # the default scenario at 200 Hz: see the head of that file


@pytest.mark.parametrize("layout", ["processes", "composed"])
def test_realtime_run_tracks_within_tolerance_of_sampled_simulation(tmp_path, layout):
    """Real time with the shipped real-time config (sample-driven nodes, the default): the loop completes, and its
    tracking error after the 2 s transient has an RMS within 1.5x + 0.01 of the sampled simulation's and a max
    inside 0.15 (half of Fig. 3's band). The two differ by the plant's late ticks (the input held over more than
    one period) and commands later than a period; they must not differ in kind."""
    import re

    from ros_helpers import fresh_domain_id, ros_env

    cfg = REALTIME
    rate = validate(load_params_file(cfg))[0]["control_rate"]
    out = tmp_path / "rt.csv"
    duration = 8.0
    p = subprocess.run([sys.executable, "-m", "dobc_ros.launcher", "--config", str(cfg), "--mode", "realtime", "--duration",
                        str(duration), "--csv", str(out), "--log-dir", str(tmp_path / "logs"),
                        *(["--composed"] if layout == "composed" else [])],
                       env=ros_env(fresh_domain_id()), capture_output=True, text=True, timeout=150)
    assert p.returncode == 0, p.stdout + p.stderr
    cols, rt = read_csv(out)
    span = rt[-1, 0] - rt[0, 0]  # wall time covered (real-time stamps are ROS time; the plant's time is locked to it)
    plant_log = (tmp_path / "logs" / ("composed.log" if layout == "composed" else "plant_simulator.log")).read_text()
    reached = re.search(r"stop_time reached at t=([0-9.eE+-]+)", plant_log)
    assert reached and abs(float(reached.group(1)) - duration) < 1e-6, plant_log[-2000:]
    answered = len(rt) / (span * rate)  # samples with a state, a command and every output, per period
    print(f"real time {rate:g} Hz, {layout}: {100 * answered:.1f} % of the periods answered, load average {os.getloadavg()[0]:.1f}")
    assert answered > 0.5, f"only {100 * answered:.0f} % of the periods have a command: the loop starved"
    sim = simulate(validate(load_params_file(cfg))[0], "sampled", duration)
    t_rt = rt[:, 0] - rt[0, 0]
    e_rt = rt[:, [cols.index("e_1"), cols.index("e_2")]][t_rt >= 2.0]
    e_sim = sim.column("e")[sim.data[:, 0] >= 2.0]
    assert span > 0.95 * duration, f"the recorded rows cover {span:.2f} s from t = {rt[0, 0]:.3f} of a {duration:g} s run"
    # the plant's time is locked to the wall clock: samples are stamped t0 + kT, so stamps differ by whole periods
    periods = np.diff(rt[:, 0]) * rate
    assert np.all(periods > 0.5) and np.allclose(periods, np.round(periods), rtol=0, atol=1e-3), periods[:10]
    assert np.all(np.isfinite(rt))
    rms_rt, rms_sim = np.sqrt(np.mean(e_rt ** 2, axis=0)), np.sqrt(np.mean(e_sim ** 2, axis=0))
    print(f"RMS e after 2 s: real time {rms_rt}, sampled simulation {rms_sim}; max |e| {np.abs(e_rt).max(axis=0)}")
    assert np.all(rms_rt <= 1.5 * rms_sim + 0.01), (rms_rt, rms_sim)
    assert np.all(np.abs(e_rt).max(axis=0) <= 0.15)


def test_lockstep_recorder_paused_loses_no_sample(tmp_path):
    """A recorder descheduled for a while (SIGSTOP 0.3 s, as a loaded host does) still gets every sample of a lockstep
    run: the loop's writers keep the last LOCKSTEP_WRITER_DEPTH samples for it (with the real-time depth of 100 it
    lost the samples of the pause: the composed loop runs ~1000-1700 steps/s)."""
    import signal

    def pause(procs, collector):
        time.sleep(0.2)
        collector.send_signal(signal.SIGSTOP)
        time.sleep(0.3)
        collector.send_signal(signal.SIGCONT)

    config = ROOT / "config" / "paper_sec5_working.yaml"
    cols, data, procs = run_composed_lockstep(tmp_path, config, 3.0, during=pause)
    values, _ = validate(load_params_file(config))
    sim = simulate(values, "sampled", 3.0)
    assert data.shape == sim.data.shape == (3001, 18), (data.shape, procs.log("collector"))
    assert_allclose(data, sim.data, rtol=0, atol=1e-9)
