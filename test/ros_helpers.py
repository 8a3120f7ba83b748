"""Helpers for multi-process tests with real DDS on loopback.

Every test gets its own ROS_DOMAIN_ID (from the pytest-xdist worker and a
counter, in 100..199: each worker has its own part of the range) and
ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST, and every process started through
:class:`Processes` is ended by its PID.
"""

from __future__ import annotations

import itertools
import os
import sys
from pathlib import Path

from dobc_ros.procs import Procs, wait_for  # the process set the benchmarks use too; wait_for is re-exported

ROOT = Path(__file__).resolve().parents[1]
__all__ = ["NODES", "ROOT", "Processes", "fresh_domain_id", "module_domain_id", "node_cmd", "ros_env", "wait_for"]
NODES = ("plant_simulator", "disturbance_observer", "adaptive_fuzzy_controller", "reference_generator")
_counter = itertools.count()


def _worker() -> tuple[int, int]:
    """(index, count) of this pytest-xdist worker; (0, 1) without xdist."""
    name = os.environ.get("PYTEST_XDIST_WORKER", "gw0")
    return int(name[2:] or 0), max(1, int(os.environ.get("PYTEST_XDIST_WORKER_COUNT", "1")))


def fresh_domain_id() -> int:
    """A domain id no other test of this session uses: in 100..199, each xdist worker in its own part of the range
    (two workers cannot meet), pid-salted within it so that parallel sessions differ too."""
    index, count = _worker()
    size = 100 // count
    return 100 + index * size + (os.getpid() * 7 + next(_counter)) % size


def module_domain_id(base: int) -> str:
    """The domain id of a module that runs benchmarks with one fixed id: ``base`` + 0..9, each of up to two xdist
    workers in its own half (pid-salted within it)."""
    index, _ = _worker()
    return str(base + 5 * (index % 2) + os.getpid() % 5)


def ros_env(domain_id: int) -> dict[str, str]:
    env = dict(os.environ)
    env.update(ROS_DOMAIN_ID=str(domain_id), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", PYTHONUNBUFFERED="1")
    env.pop("ROS_LOCALHOST_ONLY", None)
    return env


def node_cmd(name: str, *ros_args: str, namespace: str = "/dobc") -> list[str]:
    """Command line of one node as a module run (the console script does the same)."""
    return [sys.executable, "-m", f"dobc_ros.nodes.{name}", "--ros-args", "-r", f"__ns:={namespace}", *ros_args]


class Processes(Procs):
    """Start processes in one domain (its own unless given); end each by PID on exit (SIGINT, then SIGKILL)."""

    def __init__(self, domain_id: int | None = None, logdir: Path | None = None) -> None:
        self.domain_id = fresh_domain_id() if domain_id is None else domain_id
        super().__init__(ros_env(self.domain_id), logdir, cwd=ROOT)
