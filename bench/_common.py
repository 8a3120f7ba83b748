"""Shared pieces of the benchmarks: machine description, repeat statistics, ROS process handling.

Every benchmark prints a header (:func:`machine`) and its timings as min and
median over repeats (:func:`stats`). Multi-process benchmarks run in their own
``ROS_DOMAIN_ID`` (200-230) with ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``
and end every process they started by its PID (:class:`Procs`, from :mod:`dobc_ros.procs`, which the
multi-process tests use too). Run a benchmark as ``python bench/<name>.py``: its own directory is then on
``sys.path``, so ``from _common import ...`` needs no path edit.
"""

from __future__ import annotations

import json
import os
import platform
import re
import statistics
import subprocess
import sys
import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from dobc_ros.procs import Procs as _Procs
from dobc_ros.procs import wait_for

__all__ = ["CONFIG", "HALT_POLL", "LIBRARY_GROUPS", "NODES", "PERF_HZ", "ROOT", "Procs", "config_with", "cpu_seconds", "cpu_ticks",
           "guest_halt_poll", "header", "library_group", "log_time", "machine", "node_cmd", "parse_perf_dso", "percentiles",
           "perf_record", "perf_split", "ros_env", "stats", "steal_pct", "timed", "wait_for"]

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "config" / "paper_sec5_working.yaml"
NODES = ("plant_simulator", "disturbance_observer", "adaptive_fuzzy_controller", "reference_generator")


#: library groups of a perf profile (``--perf`` of executor_floor and profile_nodes), by a pattern of the shared
#: object's file name, first match wins; unmatched: "other"
LIBRARY_GROUPS = (
    ("python", re.compile(r"^(libpython|python3)")),
    ("numpy", re.compile(r"^(_multiarray|_umath|_pocketfft|_generator|libscipy_openblas|libopenblas|numpy)")),
    ("ROS 2 + Fast DDS", re.compile(r"^(libfastdds|libfastrtps|libfastcdr|librmw|librcl|librcutils|libtracetools"
                                    r"|librosidl|_rclpy|lib\w+__rosidl|libament|librcpputils|libyaml)")),
    ("C/C++ runtime", re.compile(r"^(libc\.|libc-|libstdc\+\+|libm\.|libm-|libgcc|ld-linux|libpthread)")),
    ("kernel", re.compile(r"^\[(kernel|vdso)")),
)
#: perf's sampling frequency [Hz of the thread's CPU time]
PERF_HZ = 1999


def perf_record(tid: int, data: Path, seconds: float, fifo: int = 0) -> subprocess.Popen[bytes]:
    """Start ``perf record`` of thread ``tid`` (the main thread of a process: its pid) for ``seconds`` into ``data``:
    the software clock ``cpu-clock`` at :data:`PERF_HZ` (no hardware counters needed; the thread is not stopped).
    ``fifo``: perf itself under SCHED_FIFO at this priority (above SCHED_FIFO processes it records, or their
    load delays its start while the window runs)."""
    prefix = ["chrt", "-f", str(fifo)] if fifo else []
    return subprocess.Popen(prefix + ["perf", "record", "-q", "-e", "cpu-clock", "-F", str(PERF_HZ), "-t", str(tid), "-o",
                                      str(data), "--", "sleep", str(seconds)], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)


def library_group(dso: str) -> str:
    """The group of a shared object as ``perf report --sort dso`` names it (:data:`LIBRARY_GROUPS`)."""
    name = os.path.basename(dso.strip())
    return next((group for group, pattern in LIBRARY_GROUPS if pattern.search(name)), "other")


def parse_perf_dso(report: str) -> dict[str, int]:
    """Samples by shared object from ``perf report --sort dso --stdio -n`` (lines ``<pct>% <samples> <dso>``)."""
    out: dict[str, int] = {}
    for line in report.splitlines():
        m = re.match(r"\s*[\d.]+%\s+(\d+)\s+(\S.*?)\s*$", line)
        if m and not line.lstrip().startswith("#"):
            out[m.group(2)] = out.get(m.group(2), 0) + int(m.group(1))
    return out


def perf_split(data: Path) -> dict[str, int]:
    """Samples by :func:`library_group` of a ``perf record`` file (empty when perf cannot read it)."""
    rep = subprocess.run(["perf", "report", "-i", str(data), "--sort", "dso", "--stdio", "-n"],
                         capture_output=True, text=True)
    groups: dict[str, int] = {}
    for dso, n in parse_perf_dso(rep.stdout).items():
        group = library_group(dso)
        groups[group] = groups.get(group, 0) + n
    return groups


def machine() -> dict[str, Any]:
    """nproc, CPU model, load average and software versions of this run."""
    model = "unknown"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    import numpy

    return {"nproc": os.cpu_count(), "cpu": model, "loadavg": os.getloadavg(), "python": platform.python_version(),
            "numpy": numpy.__version__, "date": time.strftime("%Y-%m-%d %H:%M:%S %Z")}


class ForeignParticipant:
    """An rclpy node in this process's own context and domain (a participant foreign to the loop), spun on demand.

    Subclasses create their subscriptions on :attr:`node`; :meth:`spin` dispatches them for a while.
    """

    def __init__(self, domain_id: int, name: str) -> None:
        import rclpy

        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain_id)
        self.node = rclpy.create_node(name, context=self.context)
        self.executor = rclpy.executors.SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)

    def spin(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.05)

    def close(self) -> None:
        self.node.destroy_node()
        self.context.try_shutdown()


def header(title: str) -> None:
    """Print the benchmark title and the machine as one JSON line."""
    print(f"# {title}")
    print("machine:", json.dumps(machine()))
    sys.stdout.flush()


def stats(samples: Sequence[float]) -> tuple[float, float]:
    """``(min, median)`` of the samples."""
    return min(samples), statistics.median(samples)


def timed(fn: Callable[[], Any]) -> tuple[float, Any]:
    """Wall time [s] of one call and its result."""
    t0 = time.perf_counter()
    out = fn()
    return time.perf_counter() - t0, out


def percentiles(values: Sequence[float]) -> dict[str, float]:
    """p50, p99 and max."""
    import numpy as np

    a = np.asarray(values, dtype=float)
    if a.size == 0:
        return {"p50": float("nan"), "p99": float("nan"), "max": float("nan")}
    return {"p50": float(np.percentile(a, 50)), "p99": float(np.percentile(a, 99)), "max": float(a.max())}


CLK_TCK = os.sysconf("SC_CLK_TCK")


def cpu_seconds(pid: int, tid: int | None = None) -> float:
    """utime + stime [s] of process ``pid``, or of its thread ``tid`` (0 if it is gone)."""
    path = f"/proc/{pid}/stat" if tid is None else f"/proc/{pid}/task/{tid}/stat"
    try:
        fields = Path(path).read_text().rsplit(")", 1)[1].split()
    except OSError:
        return 0.0
    return (int(fields[11]) + int(fields[12])) / CLK_TCK


def cpu_ticks() -> tuple[int, int]:
    """(steal, total) jiffies of all CPUs from /proc/stat; (0, 0) where there is none."""
    try:
        fields = [int(v) for v in Path("/proc/stat").read_text().split("\n", 1)[0].split()[1:9]]
    except (OSError, ValueError):
        return 0, 0
    return fields[7], sum(fields)


def steal_pct(before: tuple[int, int], after: tuple[int, int]) -> float:
    """Share [%] of all CPU time over the interval that the hypervisor took (steal)."""
    total = after[1] - before[1]
    return 100.0 * (after[0] - before[0]) / total if total > 0 else 0.0


#: the guest's halt-polling limit [ns] of Linux's cpuidle-haltpoll driver (a KVM guest; absent elsewhere)
HALT_POLL = Path("/sys/module/haltpoll/parameters/guest_halt_poll_ns")


@contextmanager
def guest_halt_poll(ns: int | None) -> Iterator[None]:
    """Set the guest's halt-polling limit to ``ns`` for the block and restore it after (``None``: leave it).

    On a virtual machine an idle vCPU halts, and its next timer wake-up waits for the hypervisor to run it again;
    polling up to ``ns`` before halting keeps a vCPU that wakes every period on its CPU (docs/PERFORMANCE.md,
    "A virtual machine's floor"). Needs root and the cpuidle-haltpoll driver; raises ``OSError`` otherwise."""
    if ns is None:
        yield
        return
    before = HALT_POLL.read_text().strip()
    HALT_POLL.write_text(str(int(ns)))
    try:
        yield
    finally:
        HALT_POLL.write_text(before)


def ros_env(domain_id: int, executor: str | None = None) -> dict[str, str]:
    """The environment of one multi-process run: own domain, localhost discovery, unbuffered output."""
    if not 200 <= domain_id <= 230:
        raise ValueError("benchmarks use ROS_DOMAIN_ID 200-230")
    env = dict(os.environ)
    env.update(ROS_DOMAIN_ID=str(domain_id), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", PYTHONUNBUFFERED="1")
    env.pop("ROS_LOCALHOST_ONLY", None)
    if executor is not None:
        env["DOBC_EXECUTOR"] = executor
    return env


def config_with(config: Path, out: Path, **params: Any) -> Path:
    """A copy of the ROS 2 params file ``config`` at ``out`` with ``params`` set for every node: in ``/**``, and
    also in a node's own section where that section sets the name (it would win over ``/**``: e.g. the plant's
    ``integration_step`` in ``config/paper_sec5_working.yaml``)."""
    import yaml

    doc = yaml.safe_load(config.read_text())
    doc["/**"]["ros__parameters"].update(params)
    for section in doc.values():
        section["ros__parameters"].update({k: v for k, v in params.items() if k in section["ros__parameters"]})
    out.write_text(yaml.safe_dump(doc))
    return out


def node_cmd(name: str, *ros_args: str) -> list[str]:
    """Command line of one node (as ``dobc-launch`` starts it)."""
    return [sys.executable, "-m", f"dobc_ros.nodes.{name}", "--ros-args", "-r", "__ns:=/dobc", *ros_args]


class Procs(_Procs):
    """:class:`dobc_ros.procs.Procs` with the repository root as the children's working directory."""

    def __init__(self, env: dict[str, str], logdir: Path | None) -> None:
        super().__init__(env, logdir, cwd=ROOT)


_LOG_STAMP = re.compile(r"\[(\d+\.\d+)\]")


def log_time(log: str, needle: str) -> float | None:
    """The rclpy log timestamp [s] of the first line containing ``needle``."""
    for line in log.splitlines():
        if needle in line:
            m = _LOG_STAMP.search(line)
            if m:
                return float(m.group(1))
    return None
