"""A process that makes the receding controller's plans, so that a real-time loop never waits for one.

A plan of :class:`dobc_ros.analysis.receding.RecedingController` takes milliseconds of Python and CasADi; in a
thread of the loop's process it would take the interpreter lock from the loop in turns (measured: a plan in a
thread took 17.5 ms p50 against 9.1 ms in the loop's own callback, and the loop answered no better;
docs/BEYOND_THE_PAPER.md section 6.8). :class:`PlanProcess` runs a second controller built from the same
parameters in a child process (``spawn``: no copy of the parent's ROS threads), which only makes plans: the
parent hands it a :class:`~dobc_ros.analysis.receding.PlanRequest` (:meth:`PlanProcess.submit`), goes on
answering samples, and takes the plan when it is done (:meth:`PlanProcess.result`, non-blocking). Changes of
the band, the reference or the iteration go to the child in order with the requests, so they apply from the next
plan in both. No ROS here: the node (:mod:`dobc_ros.nodes.receding_controller`) is the plumbing around it.
"""

from __future__ import annotations

import multiprocessing as mp
import time
import traceback
from collections.abc import Mapping
from typing import Any

import numpy as np

from .core.errors import DobcError

#: seconds the child may take to build its controller (import casadi, build the planner's functions)
START_TIMEOUT = 120.0


class PlanWorkerError(DobcError):
    """The plan process failed to start, died, or a plan raised in it."""


def _serve(conn: Any, values: dict[str, Any], lower: np.ndarray, upper: np.ndarray, settings: Any,
           rehearsal: Any = None) -> None:
    """The child: build the controller, make the ``rehearsal`` plan (if given; discarded), answer ``ready`` with
    the rehearsal's seconds, then serve requests until ``stop`` or EOF."""
    try:
        from .analysis.receding import RecedingController
        from .core.build import build_reference

        ctrl = RecedingController(values, lower, upper, settings)
        started = time.perf_counter()
        if rehearsal is not None:
            ctrl.make_plan(rehearsal)
        conn.send(("ready", time.perf_counter() - started))
    except Exception:  # noqa: BLE001 - reported to the parent, which raises
        conn.send(("error", traceback.format_exc()))
        return
    while True:
        try:
            kind, payload = conn.recv()
        except EOFError:
            return
        try:
            if kind == "stop":
                return
            if kind == "plan":
                planned = ctrl.make_plan(payload)
                conn.send(("plan", (planned, time.perf_counter())))
            elif kind == "band":
                ctrl.set_band(*payload)
            elif kind == "reference":
                ctrl.set_reference(build_reference(payload))
            elif kind == "iteration":
                ctrl.set_iteration(*payload)
        except Exception:  # noqa: BLE001 - reported to the parent with the next answer
            conn.send(("error", traceback.format_exc()))


class PlanProcess:
    """The plan-making child process of one controller (module docstring).

    Parameters
    ----------
    values : mapping
        The controller's validated parameters (picklable).
    lower, upper : ndarray, shape (m,)
        The band.
    settings : RecedingSettings
        As the parent's controller.
    rehearsal : PlanRequest, optional
        A plan to make once before answering ``ready`` (:meth:`~dobc_ros.analysis.receding.RecedingController.
        rehearsal`): the first plans of a fresh process pay first-call costs (measured: a 500 Hz run's first plans
        took up to 29 ms, docs/BEYOND_THE_PAPER.md section 6.8); :attr:`rehearsal_seconds` is what it took.
    """

    def __init__(self, values: Mapping[str, Any], lower: np.ndarray, upper: np.ndarray, settings: Any,
                 rehearsal: Any = None) -> None:
        ctx = mp.get_context("spawn")
        self._conn, child = ctx.Pipe()
        self.process = ctx.Process(target=_serve, args=(child, dict(values), np.asarray(lower), np.asarray(upper), settings,
                                                        rehearsal),
                                   name="receding_plan", daemon=True)
        self.process.start()
        child.close()
        if not self._conn.poll(START_TIMEOUT):
            self.close()
            raise PlanWorkerError(f"the plan process did not start within {START_TIMEOUT:g} s")
        kind, payload = self._conn.recv()
        if kind != "ready":
            self.close()
            raise PlanWorkerError(f"the plan process failed to start:\n{payload}")
        self.rehearsal_seconds = float(payload)
        self.busy = False

    def submit(self, req: Any) -> None:
        """Make the plan of ``req`` (one at a time); :class:`PlanWorkerError` if a plan is being made or the
        process is gone."""
        if self.busy:
            raise PlanWorkerError("a plan is being made already")
        try:
            self._conn.send(("plan", req))
        except (OSError, ValueError) as exc:
            raise PlanWorkerError(f"the plan process is gone (exit {self.process.exitcode}): {exc!r}") from None
        self.busy = True

    def result(self) -> tuple[Any, float] | None:
        """The plan submitted and the child's ``perf_counter`` when it was done (same clock as the parent's on
        Linux: CLOCK_MONOTONIC), if it is done; None if not yet.

        Raises
        ------
        PlanWorkerError
            The plan raised in the child, or the child died.
        """
        if not self.busy:
            return None
        try:
            if not self._conn.poll():
                if not self.process.is_alive():
                    raise PlanWorkerError(f"the plan process died (exit {self.process.exitcode})")
                return None
            kind, payload = self._conn.recv()
        except (EOFError, OSError) as exc:
            raise PlanWorkerError(f"the plan process is gone: {exc!r}") from None
        self.busy = False
        if kind == "error":
            raise PlanWorkerError(f"a plan raised in the plan process:\n{payload}")
        planned, done_at = payload
        return planned, float(done_at)

    def set_band(self, lower: np.ndarray, upper: np.ndarray) -> None:
        """The band of the next plans (sent in order with the requests)."""
        self._conn.send(("band", (np.asarray(lower), np.asarray(upper))))

    def set_reference(self, values: Mapping[str, Any]) -> None:
        """The reference of the next plans, built in the child from ``values``' reference parameters."""
        self._conn.send(("reference", dict(values)))

    def set_iteration(self, iterations: int, damping: float) -> None:
        """The real-time iteration's steps per plan and damping of the next plans."""
        self._conn.send(("iteration", (int(iterations), float(damping))))

    def close(self, timeout: float = 2.0) -> None:
        """Stop the child: ``stop``, then terminate if it has not ended within ``timeout`` s."""
        try:
            self._conn.send(("stop", None))
        except (OSError, ValueError):
            pass
        self.process.join(timeout)
        if self.process.is_alive():
            self.process.terminate()
            self.process.join(timeout)
        self._conn.close()
