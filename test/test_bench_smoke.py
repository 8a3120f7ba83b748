"""Every benchmark of bench/ runs once in a tiny configuration, so that none of them rots.

These are not timing tests: nothing here asserts a wall-clock time. The
multi-process ones use a ROS_DOMAIN_ID in 200-230 (the benchmarks' range).
"""

from __future__ import annotations

import importlib
import json
import shutil
import subprocess
import sys

import pytest

from ros_helpers import ROOT, module_domain_id

BENCH = ROOT / "bench"
DOMAIN = module_domain_id(220)


def _run(script: str, *args: str, timeout: float = 240) -> str:
    p = subprocess.run([sys.executable, str(BENCH / script), *args], cwd=ROOT, capture_output=True, text=True, timeout=timeout)
    assert p.returncode == 0, p.stdout[-3000:] + p.stderr[-3000:]
    assert "machine:" in p.stdout
    return p.stdout


def _bench_module(name: str):
    """A bench script imported as a module (for its pure functions; bench/ is not a package)."""
    sys.path.insert(0, str(BENCH))
    try:
        return importlib.import_module(name)
    finally:
        sys.path.remove(str(BENCH))


def _perf_usable() -> bool:
    """Linux perf is on PATH and may sample here (root, or perf_event_paranoid low enough)."""
    return shutil.which("perf") is not None and subprocess.run(
        ["perf", "stat", "-e", "cpu-clock", "true"], capture_output=True).returncode == 0


def test_sim_speed_smoke(tmp_path):
    out = _run("sim_speed.py", "--duration", "0.05", "--repeats", "1", "--ref-substeps", "2", "--workdir", str(tmp_path))
    assert "| dobc-sim simulate() |" in out and "| plain numpy loop |" in out


@pytest.mark.timeout(300)
def test_lockstep_throughput_smoke():
    out = _run("lockstep_throughput.py", "--duration", "0.2", "--repeats", "1", "--pings", "50", "--domain-id", DOMAIN)
    assert all(f"| {ex} {lay} |" in out for ex in ("single", "events") for lay in ("processes", "composed")), out


@pytest.mark.timeout(300)
def test_realtime_smoke():
    out = _run("realtime.py", "--rates", "100", "--duration", "1", "--repeats", "1", "--triggers", "sample", "timer",
               "--executors", "events", "--layouts", "processes", "composed", "--domain-id", DOMAIN)
    assert all(f"| 100 | events, {trig}, {lay} |" in out for trig in ("sample", "timer") for lay in ("processes", "composed")), out


@pytest.mark.timeout(300)
def test_kill_stall_smoke(tmp_path):
    out = _run("kill_stall.py", "--repeats", "1", "--before", "1", "--after", "2", "--restart-after", "1",
               "--transports", "DEFAULT", "UDPv4", "--domain-id", DOMAIN, "--work", str(tmp_path))
    assert "DEFAULT   median" in out and "UDPv4     median" in out, out


@pytest.mark.timeout(300)
def test_realtime_tracking_smoke(tmp_path):
    out = _run("realtime_tracking.py", "--duration", "3", "--repeats", "1", "--transient", "1", "--domain-id", DOMAIN,
               "--plot", str(tmp_path / "rt.png"))
    assert "| sample |" in out and "| timer |" in out and "| dobc-sim sampled |" in out and (tmp_path / "rt.png").exists()


@pytest.mark.timeout(300)
def test_rt_external_smoke(tmp_path):
    out = _run("rt_external.py", "--layouts", "composed", "processes", "--rates", "100", "--duration", "1.5", "--repeats", "1",
               "--skip", "0.5", "--transient", "0.5", "--domain-id", DOMAIN, "--json", str(tmp_path / "rt.json"))
    assert "| here composed 100 |" in out and "| here processes 100 |" in out, out
    assert set(json.loads((tmp_path / "rt.json").read_text())["summary"]) == {"here composed 100", "here processes 100"}


@pytest.mark.live
def test_rt_external_receding_smoke(tmp_path):
    """--controller receding (the receding controller node, its plans in a child process; casadi needed), then
    the section 6.8 table script on its JSON. Marked live: with its plan process it is the heaviest smoke run, and in
    the live group it does not run beside a live test (two CI runs with it beside them reran the SIGKILL test, whose
    watchdog-onset bounds a loaded second core can break; docs/RELIABILITY.md)."""
    pytest.importorskip("casadi")
    out = _run("rt_external.py", "--controller", "receding", "--config", str(ROOT / "config" / "receding_working.yaml"),
               "--layouts", "processes", "--rates", "100", "--duration", "1.5", "--repeats", "1", "--skip", "0.5",
               "--transient", "0.5", "--domain-id", DOMAIN, "--json", str(tmp_path / "rt.json"))
    assert "run_receding 100 Hz" in out and "| here processes 100 |" in out and "receding plans: plans" in out, out
    table = subprocess.run([sys.executable, str(ROOT / "docs" / "ablations" / "beyond" / "receding" / "rt_table.py"),
                            str(tmp_path / "rt.json")], capture_output=True, text=True, timeout=60)
    assert table.returncode == 0 and "| rt 100 Hz |" in table.stdout, table.stdout + table.stderr


@pytest.mark.timeout(300)
def test_rt_joiners_smoke(tmp_path):
    """rt_joiners with the nodes on the udp-loopback transport, then rt_joiners_table on its JSON."""
    out = _run("rt_joiners.py", "--rate", "100", "--duration", "6", "--joins", "1", "--first-join", "2", "--life", "2",
               "--repeats", "1", "--transport", "udp-loopback", "--domain-id", DOMAIN, "--json", str(tmp_path / "j.json"))
    assert "| without |" in out and "| with |" in out and "extra missed ticks" in out, out
    assert "transport udp-loopback (joiners: default)" in out, out
    p = subprocess.run([sys.executable, str(BENCH / "rt_joiners_table.py"), str(tmp_path / "j.json")], cwd=ROOT,
                       capture_output=True, text=True, timeout=60)
    assert p.returncode == 0 and "| udp-loopback | without | 1 (" in p.stdout and "| udp-loopback | with | 1 (" in p.stdout, p.stdout + p.stderr


def test_core_parts_smoke():
    out = _run("core_parts.py", "--repeats", "1", "--scale", "0.01")
    assert "| ctrl.law" in out and "| write_csv" in out


def test_sim_profile_smoke():
    out = _run("sim_profile.py", "--duration", "0.05")
    assert "| control law" in out and "cumulative" in out


def test_scaling_smoke():
    out = _run("scaling.py", "--duration", "0.01", "--repeats", "1")
    assert "2401" in out and "m = 8" in out


@pytest.mark.timeout(300)
def test_profile_nodes_smoke():
    out = _run("profile_nodes.py", "--mode", "realtime", "--rate", "100", "--settle", "2", "--seconds", "1", "--domain-id", DOMAIN)
    assert "plant_simulator" in out


@pytest.mark.skipif(not _perf_usable(), reason="Linux perf is not usable here")
def test_profile_nodes_perf_smoke():
    out = _run("profile_nodes.py", "--mode", "realtime", "--rate", "200", "--settle", "2.5", "--seconds", "1.5", "--perf",
               "--domain-id", DOMAIN)
    rows = [line.split("|") for line in out.splitlines() if line.startswith("| ") and "%" in line]
    assert sorted(r[1].strip() for r in rows) == sorted(["plant_simulator", "disturbance_observer", "adaptive_fuzzy_controller",
                                                         "reference_generator"]), out
    # every node's main thread was sampled (a perf / proc ratio, not nan) and spends some of it in the interpreter
    assert all(float(r[-3]) > 0 and float(r[2].strip(" %")) > 0 for r in rows), out


@pytest.mark.parametrize("storm,flood,ok", [(0.9, 0.95, True), (0.7, 0.95, False), (0.9, 0.79, False)])
def test_faults_rate_judges_against_80_percent(tmp_path, storm, flood, ok):
    """bench/faults_rate.py on results like the fault tests write (its runs take minutes: docs/RELIABILITY.md has them):
    it exits 1 when the storm or any flood left the loop less than 80 % of its rate."""
    run = tmp_path / "run0" / "test_x0"
    run.mkdir(parents=True)
    (run / "bad_summary.json").write_text(json.dumps({"/fi_plant/command": {"beat_ratio": flood}, "/fi_plant/state": {}}))
    (run / "storm.json").write_text(json.dumps({"sets_per_s": 100.0, "base_hz": 200.0, "storm_hz": 200.0 * storm}))
    p = subprocess.run([sys.executable, str(BENCH / "faults_rate.py"), "--results", str(tmp_path)], cwd=ROOT,
                       capture_output=True, text=True, timeout=60)
    assert p.returncode == (0 if ok else 1), p.stdout + p.stderr
    assert f"| storm | {storm:.0%} |" in p.stdout and f"| flood /fi_plant/command | {flood:.0%} |" in p.stdout
    assert ("below 80%" in p.stderr) != ok


@pytest.mark.timeout(300)
def test_lockstep_cpu_smoke():
    out = _run("lockstep_cpu.py", "--repeats", "1", "--short", "0.1", "--long", "0.3", "--domain-id", DOMAIN)
    assert "| processes |" in out and "| composed |" in out, out


@pytest.mark.timeout(300)
def test_rt_external_pin_variant_smoke(tmp_path):
    """The pin= variant finds and pins every named node process (it raises when one is not seen within 10 s)."""
    out = _run("rt_external.py", "--layouts", "processes", "--rates", "100", "--duration", "1.5", "--repeats", "1",
               "--skip", "0.5", "--transient", "0.5", "--domain-id", DOMAIN,
               "--variant", "pinned:pin=plant_simulator@0+adaptive_fuzzy_controller@0+disturbance_observer@0-1",
               "--json", str(tmp_path / "rt.json"))
    assert "| pinned processes 100 | 1 (1) |" in out, out


@pytest.mark.timeout(300)
def test_rt_external_variant_with_parameter_and_recorder_smoke(tmp_path):
    out = _run("rt_external.py", "--layouts", "composed", "--rates", "100", "--duration", "1.5", "--repeats", "1",
               "--skip", "0.5", "--transient", "0.5", "--domain-id", DOMAIN, "--set", "time_mode=realtime",
               "--variant", "mon:record=1,param.monitor_rate=10", "--json", str(tmp_path / "rt.json"))
    assert "| mon composed 100 | 1 (1) |" in out, out


@pytest.mark.timeout(300)
def test_lockstep_writer_depth_smoke():
    out = _run("lockstep_writer_depth.py", "--before", str(ROOT), "--duration", "0.3", "--repeats", "1", "--domain-id", DOMAIN)
    assert "before: median wall" in out and "after: median wall" in out, out


@pytest.mark.parametrize("mode", [[], ["--spin"]], ids=["sleep", "spin"])
def test_host_wakeup_smoke(tmp_path, mode):
    out = _run("host_wakeup.py", "--seconds", "0.05", "--repeats", "1", *mode, "--json", str(tmp_path / "w.json"))
    run = json.loads((tmp_path / "w.json").read_text())["runs"][0]
    assert "median of 1: late > T" in out and 0 <= run["steal_pct"] <= 100 and run["max_ms"] >= run["p50_ms"] >= 0, out


def test_perf_library_groups():
    common = _bench_module("_common")
    report = """# Samples: 8K of event 'cpu-clock'
#
# Overhead       Samples  Shared Object
# ........  ............  .....................
#
    56.83%          5094  libpython3.11.so.1.0
    15.21%          1363  _multiarray_umath.cpython-311-x86_64-linux-gnu.so
     8.19%           734  libfastdds.so.3.2
     6.10%           547  libc.so.6
     4.80%           430  _rclpy_pybind11.cpython-311-x86_64-linux-gnu.so
     3.78%           339  [kernel.kallsyms]
     0.22%            20  _struct.cpython-311-x86_64-linux-gnu.so
     0.07%             6  librmw_security_common.so
"""
    samples = common.parse_perf_dso(report)
    assert samples["libpython3.11.so.1.0"] == 5094 and samples["[kernel.kallsyms]"] == 339 and len(samples) == 8, samples
    groups = {dso: common.library_group(dso) for dso in samples}
    assert groups == {"libpython3.11.so.1.0": "python", "_multiarray_umath.cpython-311-x86_64-linux-gnu.so": "numpy",
                      "libfastdds.so.3.2": "ROS 2 + Fast DDS", "libc.so.6": "C/C++ runtime",
                      "_rclpy_pybind11.cpython-311-x86_64-linux-gnu.so": "ROS 2 + Fast DDS", "[kernel.kallsyms]": "kernel",
                      "_struct.cpython-311-x86_64-linux-gnu.so": "other", "librmw_security_common.so": "ROS 2 + Fast DDS"}, groups
    assert common.library_group("/usr/lib/x86_64-linux-gnu/libstdc++.so.6.0.30") == "C/C++ runtime"


def test_executor_floor_run_that_ends_early_is_marked():
    """A process gone before the window's end (a diverged loop) is marked, not counted as 0 us per sample."""
    executor_floor = _bench_module("executor_floor")
    gone = executor_floor.measure([sys.executable, "-c", "pass"], {}, None, settle=0.3, window=0.3, rate=100)
    assert gone["ended_early"] and gone["code"] == 0, gone
    lasting = executor_floor.measure([sys.executable, "-c", "import time; time.sleep(1.5)"], {}, None, settle=0.2,
                                     window=0.3, rate=100)
    assert not lasting["ended_early"], lasting


@pytest.mark.timeout(300)
@pytest.mark.skipif(not _perf_usable(), reason="Linux perf is not usable here")
def test_executor_floor_perf_smoke(tmp_path):
    out = _run("executor_floor.py", "--rate", "200", "--seconds", "5", "--settle", "2.5", "--window", "1.5", "--repeats", "1",
               "--perf", "--domain-id", DOMAIN, "--json", str(tmp_path / "f.json"))
    assert "us/sample by library" in out, out
    composed = json.loads((tmp_path / "f.json").read_text())["rows"]["composed"][0]
    # the loop's own code runs in the interpreter: perf sees it there; perf's CPU and /proc's agree (10 ms ticks of /proc)
    assert composed["perf_samples"].get("python", 0) > 0, composed
    assert 0.5 < sum(composed["perf_us"].values()) / composed["main_us"] < 1.5, composed


@pytest.mark.timeout(300)
def test_executor_floor_smoke(tmp_path):
    out = _run("executor_floor.py", "--rate", "100", "--seconds", "3", "--settle", "2", "--window", "1", "--repeats", "1",
               "--domain-id", DOMAIN, "--json", str(tmp_path / "f.json"))
    rows = json.loads((tmp_path / "f.json").read_text())["rows"]
    assert "| composed |" in out and "| floor |" in out and "composed / floor" in out, out
    assert set(rows) == {"composed", "floor"} and all(r[0]["code"] == 0 for r in rows.values()), rows
    # CPU is read in clock ticks (10 ms): the floor at 100 Hz may use less than one in a 1 s window, the loop does not
    assert rows["composed"][0]["main_us"] > 0 and rows["floor"][0]["main_us"] >= 0, rows
