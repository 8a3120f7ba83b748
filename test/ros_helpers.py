"""Helpers for multi-process tests with real DDS on loopback.

Every test gets its own ROS_DOMAIN_ID (from the pytest-xdist worker and a
counter, in 100..199) and ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST, and every
process started through :class:`Processes` is ended by its PID.
"""

from __future__ import annotations

import itertools
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
NODES = ("plant_simulator", "disturbance_observer", "adaptive_fuzzy_controller", "reference_generator")
_counter = itertools.count()


def fresh_domain_id() -> int:
    """A domain id no other test of this session uses (pid-salted so parallel sessions differ too)."""
    return 100 + (os.getpid() * 7 + next(_counter)) % 100


def ros_env(domain_id: int) -> dict[str, str]:
    env = dict(os.environ)
    env.update(ROS_DOMAIN_ID=str(domain_id), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", PYTHONUNBUFFERED="1")
    env.pop("ROS_LOCALHOST_ONLY", None)
    return env


def node_cmd(name: str, *ros_args: str, namespace: str = "/dobc") -> list[str]:
    """Command line of one node as a module run (the console script does the same)."""
    return [sys.executable, "-m", f"dobc_ros.nodes.{name}", "--ros-args", "-r", f"__ns:={namespace}", *ros_args]


class Processes:
    """Start processes in one domain; end each by PID on exit (SIGINT, then SIGKILL)."""

    def __init__(self, domain_id: int | None = None, logdir: Path | None = None) -> None:
        self.domain_id = fresh_domain_id() if domain_id is None else domain_id
        self.env = ros_env(self.domain_id)
        self.procs: dict[str, subprocess.Popen] = {}
        self.logdir = logdir

    def start(self, name: str, cmd: list[str]) -> subprocess.Popen:
        out = open(self.logdir / f"{name}.log", "w") if self.logdir else subprocess.DEVNULL
        p = subprocess.Popen(cmd, env=self.env, stdout=out, stderr=subprocess.STDOUT, cwd=ROOT, start_new_session=True)
        self.procs[name] = p
        return p

    def log(self, name: str) -> str:
        return (self.logdir / f"{name}.log").read_text() if self.logdir else ""

    def stop(self, name: str, timeout: float = 5.0) -> int | None:
        p = self.procs[name]
        if p.poll() is None:
            p.send_signal(signal.SIGINT)
            try:
                p.wait(timeout)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait(5)
        return p.returncode

    def __enter__(self) -> Processes:
        return self

    def __exit__(self, *exc: object) -> None:
        for name in list(self.procs):
            self.stop(name)


def wait_for(predicate, timeout: float, interval: float = 0.05) -> bool:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if predicate():
            return True
        time.sleep(interval)
    return predicate()
