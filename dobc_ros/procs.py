"""A set of child processes, each ended by its PID, and a polling wait: shared by bench/ and test/.

The multi-process benchmarks (``bench/_common.py``) and tests (``test/ros_helpers.py``) both start
nodes and helper programs as OS processes and must end every one of them by its PID, never by name.
This module never imports rclpy.
"""

from __future__ import annotations

import signal
import subprocess
import time
from collections.abc import Callable
from pathlib import Path


def end_process(p: subprocess.Popen[bytes], grace: float = 5.0) -> int | None:
    """End one child by its PID: SIGINT, then SIGKILL if it has not exited after ``grace`` seconds.

    Parameters
    ----------
    p : subprocess.Popen
        The child (already exited children are left alone).
    grace : float
        Seconds [s] to wait after SIGINT before SIGKILL.

    Returns
    -------
    int or None
        Its exit code (negative: the signal that ended it).
    """
    if p.poll() is None:
        p.send_signal(signal.SIGINT)
        try:
            p.wait(grace)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait(5)
    return p.returncode


class Procs:
    """Child processes of one run; each is ended by its PID (:func:`end_process`) on exit.

    Parameters
    ----------
    env : dict of str to str
        Environment of every child (e.g. its own ``ROS_DOMAIN_ID``).
    logdir : Path or None
        Each child's output goes to ``<logdir>/<name>.log``, or nowhere without one.
    cwd : Path or None
        Working directory of the children (default: this process's).
    """

    def __init__(self, env: dict[str, str], logdir: Path | None, cwd: Path | None = None) -> None:
        self.env = env
        self.logdir = logdir
        self.cwd = cwd
        if logdir is not None:
            logdir.mkdir(parents=True, exist_ok=True)
        self.procs: dict[str, subprocess.Popen[bytes]] = {}

    def start(self, name: str, cmd: list[str]) -> subprocess.Popen[bytes]:
        """Start ``cmd`` as child ``name`` (in its own session, so a Ctrl-C of the terminal does not reach it)."""
        out = open(self.logdir / f"{name}.log", "wb") if self.logdir is not None else subprocess.DEVNULL
        p = subprocess.Popen(cmd, env=self.env, stdout=out, stderr=subprocess.STDOUT, cwd=self.cwd, start_new_session=True)
        self.procs[name] = p
        return p

    def log(self, name: str) -> str:
        """Everything child ``name`` has written so far ("" without a ``logdir``)."""
        return (self.logdir / f"{name}.log").read_text(errors="replace") if self.logdir is not None else ""

    def stop(self, name: str, timeout: float = 5.0) -> int | None:
        """End child ``name`` by its PID; returns its exit code."""
        return end_process(self.procs[name], timeout)

    def __enter__(self) -> Procs:
        return self

    def __exit__(self, *exc: object) -> None:
        for name in list(self.procs):
            self.stop(name)


def wait_for(predicate: Callable[[], bool], timeout: float, interval: float = 0.05) -> bool:
    """Poll ``predicate`` every ``interval`` s until it is true or ``timeout`` s [wall clock] pass; its last value."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if predicate():
            return True
        time.sleep(interval)
    return predicate()
