"""ROS 2 glue shared by the four nodes: topics, QoS, parameters, diagnostics, timing.

Nothing here computes control: the nodes call :mod:`dobc_ros.core` for that.

Parameters follow three rules:

* declared from :data:`dobc_ros.core.config.SCHEMA` with descriptors
  (description, range, read_only for structural ones);
* validated in a callback registered *before* the declarations, so a value
  given at launch is checked like a value set during the run, with the paper's
  conditions (``K - I > 0``, ``gamma > 0.5``, Hurwitz ``k`` ...);
* an accepted change is only queued; the control step takes the queued
  snapshot at its start (:meth:`DobcNode.take_parameter_changes`, the
  is_old/try_get pattern of ros2_control) and applies it there.
"""

from __future__ import annotations

import sys
import threading
import time
from collections import deque
from collections.abc import Callable, Container, Sequence
from typing import Any

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, ParameterType, SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.duration import Duration
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.task import Future

from dobc_ros.core.build import period
from dobc_ros.core.config import SCHEMA, ParamSpec, check_scalar, coerce, cross_check, defaults, specs_for
from dobc_ros.core.errors import ConfigError

#: every loop topic: reliable + keep-last, deep enough that echo and bag recording see every message
LOOP_QOS = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST, depth=100,
                      durability=DurabilityPolicy.VOLATILE)
#: /clock: reliable publisher, compatible with rclpy's best-effort TimeSource subscription
CLOCK_QOS = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST, depth=10)
#: /diagnostics: the usual reliable keep-last-10
DIAGNOSTICS_QOS = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST, depth=10)

TOPIC_REFERENCE = "reference"
TOPIC_STATE = "state"
TOPIC_DISTURBANCE = "disturbance_estimate"
TOPIC_VIRTUAL = "virtual_control"
TOPIC_COMMAND = "command"
TOPIC_APPLIED = "applied_input"
TOPIC_ERROR = "tracking_error"
TOPIC_WEIGHTS = "fuzzy_weights"
LOOP_TOPICS = (TOPIC_REFERENCE, TOPIC_STATE, TOPIC_DISTURBANCE, TOPIC_VIRTUAL, TOPIC_COMMAND, TOPIC_APPLIED, TOPIC_ERROR,
               TOPIC_WEIGHTS)
TOPIC_CLOCK = "/clock"
TOPIC_DIAGNOSTICS = "/diagnostics"

DEFAULT_NAMESPACE = "/dobc"

_KIND_TO_TYPE = {
    "double": ParameterType.PARAMETER_DOUBLE,
    "integer": ParameterType.PARAMETER_INTEGER,
    "string": ParameterType.PARAMETER_STRING,
    "bool": ParameterType.PARAMETER_BOOL,
    "double_array": ParameterType.PARAMETER_DOUBLE_ARRAY,
}
_BIG = sys.float_info.max
#: a refusal's cause (the counter key and the log rate-limit key) is at most this long
CAUSE_CHARS = 48


def descriptor_for(spec: ParamSpec) -> ParameterDescriptor:
    """A ParameterDescriptor from a schema entry (description, type, range, read_only)."""
    unit = f" [{spec.unit}]" if spec.unit else ""
    d = ParameterDescriptor(name=spec.name, type=_KIND_TO_TYPE[spec.kind], description=spec.description + unit,
                            read_only=spec.read_only)
    if spec.choices:
        d.additional_constraints = "one of: " + ", ".join(spec.choices)
    lo = spec.low if np.isfinite(spec.low) else -_BIG
    hi = spec.high if np.isfinite(spec.high) else _BIG
    if spec.kind == "double" and spec.strict_low:
        # an open bound cannot be a FloatingPointRange (inclusive), and rclpy checks ranges before our
        # callback: leave it to the callback, whose reason names the condition (e.g. Theorem 2)
        d.additional_constraints = f"> {spec.low:g}" + (f" ({spec.why})" if spec.why else "") + (f", <= {spec.high:g}" if np.isfinite(spec.high) else "")
    elif spec.kind == "double" and (np.isfinite(spec.low) or np.isfinite(spec.high)):
        d.floating_point_range = [FloatingPointRange(from_value=float(lo), to_value=float(hi), step=0.0)]
    elif spec.kind == "integer":
        d.integer_range = [IntegerRange(from_value=int(max(lo, -2**62)), to_value=int(min(hi, 2**62)), step=1)]
    elif spec.kind == "double_array" and (np.isfinite(spec.low) or np.isfinite(spec.high)):
        d.additional_constraints = f"every element {'>' if spec.strict_low else '>='} {spec.low:g}"
    return d


def _value_of(p: Parameter) -> Any:
    v = p.value
    if isinstance(v, (list, tuple)) or (hasattr(v, "tolist") and not isinstance(v, (str, bytes))):
        return list(v)
    return v


class RateLimitedLogger:
    """At most one log line per second per cause."""

    def __init__(self, logger: Any, interval: float = 1.0) -> None:
        self._logger = logger
        self._interval = interval
        self._last: dict[str, float] = {}
        self.suppressed: dict[str, int] = {}

    def warn(self, cause: str, text: str, level: str = "warning") -> None:
        """Log ``text`` unless ``cause`` was logged less than a second ago (then count it)."""
        now = time.monotonic()
        if now - self._last.get(cause, -1e9) >= self._interval:
            extra = self.suppressed.pop(cause, 0)
            text += f" ({extra} more suppressed)" if extra else ""
            if level == "error":
                self._logger.error(text)
            elif level == "info":
                self._logger.info(text)
            else:
                self._logger.warning(text)
            self._last[cause] = now
        else:
            self.suppressed[cause] = self.suppressed.get(cause, 0) + 1


class ChangeLog:
    """The log of applied parameter changes: at most one line per parameter per second.

    rclpy's logger costs ~0.9 ms a line here (it inspects the caller's frame), so a
    storm of sets, one line each, would take the loop's time. The first change of a
    parameter is logged at once; later ones within the second are held and
    summarised by :meth:`flush` (called with /diagnostics, 1 Hz, and at shutdown)
    with the newest value, so the log always ends with the value in use.
    """

    def __init__(self, logger: Any, interval: float = 1.0) -> None:
        self._logger = logger
        self._interval = interval
        self._last: dict[str, float] = {}
        self._held: dict[str, list[Any]] = {}  # name -> [old value before the held changes, newest value, count]
        self.applied = 0

    def note(self, name: str, old: Any, new: Any) -> None:
        """Log (or hold) one applied change."""
        self.applied += 1
        held = self._held.get(name)
        if held is not None:
            held[1], held[2] = new, held[2] + 1
        elif time.monotonic() - self._last.get(name, -1e9) >= self._interval:
            self._logger.info(f"parameter {name}: {old} -> {new} (applied at this step)")
            self._last[name] = time.monotonic()
        else:
            self._held[name] = [old, new, 1]

    def flush(self, force: bool = False) -> None:
        """Log the held changes whose parameter was last logged a second ago or more (all with ``force``)."""
        now = time.monotonic()
        for name, (old, new, count) in list(self._held.items()):
            if force or now - self._last.get(name, -1e9) >= self._interval:
                self._logger.info(f"parameter {name}: {old} -> {new} ({count} changes applied since the previous line; "
                                  f"the newest shown)")
                self._last[name] = now
                del self._held[name]


class _Ages(dict):
    """Input ages by name (set by the nodes each tick), keeping the largest one seen of each in :attr:`largest`
    and, in :attr:`stale_since`, the wall time [s] of the tick that first saw an input older than :attr:`limit`
    (the watchdog's threshold) until it is fresh again. With it, :attr:`stale_seen` keeps the age [s] at that
    tick and the time [s] since the previous tick that checked the input: the watchdog acted at its first
    chance when ``age - limit <= gap``."""

    def __init__(self) -> None:
        super().__init__()
        self.largest: dict[str, float] = {}
        self.stale_since: dict[str, float] = {}
        self.stale_seen: dict[str, tuple[float, float]] = {}
        self.limit: Callable[[], float] = lambda: float("inf")
        self._checked: dict[str, float] = {}

    def __setitem__(self, name: str, age: float) -> None:
        super().__setitem__(name, age)
        now = time.monotonic()
        if age > self.largest.get(name, -1.0):
            self.largest[name] = age
        if age > self.limit():
            if name not in self.stale_since:
                self.stale_since[name] = time.time()
                self.stale_seen[name] = (age, now - self._checked.get(name, -float("inf")))
        else:
            self.stale_since.pop(name, None)
            self.stale_seen.pop(name, None)
        self._checked[name] = now


class LoopTiming:
    """Period jitter, deadline misses and input age (current and largest) of a loop (steady clock).

    :meth:`tick` is called once per period: by a timer-driven loop at each tick, by a sample-driven one
    (``realtime_trigger: sample``) at each sample it computes, so there jitter and misses are those of
    the samples' arrival.
    """

    def __init__(self, period: float, window: int = 5000) -> None:
        self.period = period
        self.ticks = 0
        self.misses = 0
        self._last: float | None = None
        self.jitter: deque[float] = deque(maxlen=window)
        self.ages: dict[str, float] = _Ages()

    def tick(self) -> None:
        now = time.monotonic()
        if self._last is not None:
            dt = now - self._last
            self.jitter.append(dt - self.period)
            if dt > 1.5 * self.period:
                self.misses += int(round(dt / self.period)) - 1
        self._last = now
        self.ticks += 1

    def summary(self) -> dict[str, str]:
        out = {"ticks": str(self.ticks), "deadline_misses": str(self.misses)}
        if self.jitter:
            a = np.abs(np.asarray(self.jitter))
            out.update(jitter_p50_us=f"{1e6 * np.percentile(a, 50):.1f}", jitter_p99_us=f"{1e6 * np.percentile(a, 99):.1f}",
                       jitter_max_us=f"{1e6 * a.max():.1f}")
        for name, age in self.ages.items():
            out[f"age_{name}_ms"] = f"{1e3 * age:.3f}"
        for name, age in getattr(self.ages, "largest", {}).items():
            out[f"age_max_{name}_ms"] = f"{1e3 * age:.3f}"
        for name in self.ages:
            since = getattr(self.ages, "stale_since", {}).get(name)
            out[f"stale_since_{name}"] = f"{since:.6f}" if since is not None else "-"
            seen = getattr(self.ages, "stale_seen", {}).get(name)
            if seen is not None:
                out[f"stale_age_{name}_ms"] = f"{1e3 * seen[0]:.3f}"
                out[f"stale_check_gap_{name}_ms"] = f"{1e3 * seen[1]:.3f}"
        return out


class DobcNode(Node):
    """Base class: schema parameters with validation and snapshots, diagnostics, rejection counters."""

    def __init__(self, role: str, **kwargs: Any) -> None:
        super().__init__(role, **kwargs)
        self.role = role
        self._specs = {s.name: s for s in specs_for(role)}
        self._lock = threading.Lock()
        self._pending: dict[str, Any] = {}
        self.rejected: dict[str, int] = {}
        self.accepted: dict[str, int] = {}
        self.diag_values: dict[str, str] = {}
        self.diag_level = DiagnosticStatus.OK
        self.diag_message = "ok"
        self.ratelog = RateLimitedLogger(self.get_logger())
        self.change_log = ChangeLog(self.get_logger())
        self._declaring = True
        self.values: dict[str, Any] = defaults()
        self.add_pre_set_parameters_callback(self._coerce_numbers)
        self.add_on_set_parameters_callback(self._on_set_parameters)  # registered before the declarations
        self._declare_all()
        self._declaring = False
        # structural (read-only) values every node needs: orders, control period, time mode
        self.n, self.m = int(self.values["n"]), int(self.values["m"])
        self.T = period(self.values)
        self.T_ns = int(round(1e9 * self.T))
        self.lockstep = self.values["time_mode"] == "lockstep"
        #: real time with ``realtime_trigger: sample``: compute on the arrival of a state sample's inputs
        self.event_driven = not self.lockstep and "realtime_trigger" in self._specs and self.values["realtime_trigger"] == "sample"
        try:
            for w in cross_check(self.values, self._specs):
                self.get_logger().warning(w)
        except ConfigError as exc:
            raise ConfigError(f"{self.get_fully_qualified_name()}: {exc}") from None
        self._diag_pub = self.create_publisher(DiagnosticArray, TOPIC_DIAGNOSTICS, DIAGNOSTICS_QOS)
        self._diag_timer = self.create_timer(1.0, self.publish_diagnostics, clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.finished: Future = Future()

    @property
    def stale_limit(self) -> float:
        """Age [s] beyond which a real-time input is stale: ``stale_after_periods`` control periods (read live)."""
        return int(self.values["stale_after_periods"]) * self.T

    @property
    def timing(self) -> LoopTiming:
        """The loop's timing record; assigning one ties its staleness threshold to ``stale_after_periods``."""
        return self._timing

    @timing.setter
    def timing(self, timing: LoopTiming) -> None:
        if isinstance(timing.ages, _Ages):
            timing.ages.limit = lambda: self.stale_limit
        self._timing = timing

    def finish(self, code: int) -> None:
        """Stop spinning once what was published is acknowledged (up to 1 s); the process exits with ``code``."""
        for pub in self.publishers:
            try:
                pub.wait_for_all_acked(Duration(seconds=1.0))
            except Exception:  # noqa: BLE001 - best effort at shutdown
                pass
        if not self.finished.done():
            self.finished.set_result(code)

    # ---------------------------------------------------------------- parameters
    def _declare_all(self) -> None:
        overrides = getattr(self, "_parameter_overrides", {})  # rclpy keeps --params-file values here
        for name, spec in self._specs.items():
            default = self.values[name]
            override = overrides.get(name)
            ignore = False
            if override is not None and spec.kind in ("double", "double_array"):
                # a params file that writes `gamma: 60` or `k: [200]` means a double: accept it, as dobc-sim does
                try:
                    default = coerce(spec, _value_of(override))
                    ignore = True
                except ConfigError:
                    pass
            p = self.declare_parameter(name, default, descriptor_for(spec), ignore_override=ignore)
            self.values[name] = coerce(spec, _value_of(p))

    def _coerce_numbers(self, params: list[Parameter]) -> list[Parameter]:
        """pre-set: an integer literal for a double parameter (``param set gamma 60``) becomes a double."""
        out = []
        for p in params:
            spec = self._specs.get(p.name)
            if spec is not None and spec.kind in ("double", "double_array") and p.type_ in (
                    Parameter.Type.INTEGER, Parameter.Type.INTEGER_ARRAY):
                try:
                    p = Parameter(p.name, Parameter.Type.DOUBLE if spec.kind == "double" else Parameter.Type.DOUBLE_ARRAY,
                                  coerce(spec, _value_of(p)))
                except ConfigError:
                    pass
            out.append(p)
        return out

    def _on_set_parameters(self, params: list[Parameter]) -> SetParametersResult:
        try:
            changes: dict[str, Any] = {}
            for p in params:
                spec = self._specs.get(p.name)
                if spec is None:
                    if SCHEMA.get(p.name) is not None:
                        raise ConfigError(f"{p.name} belongs to {', '.join(SCHEMA[p.name].nodes)}, not {self.role}")
                    continue  # not ours (e.g. use_sim_time): leave it to rclpy
                if spec.read_only and not self._declaring:
                    raise ConfigError(f"{p.name} is read-only (structural); restart the node to change it")
                value = coerce(spec, _value_of(p))
                check_scalar(spec, value)
                changes[p.name] = value
            if not changes:
                return SetParametersResult(successful=True)
            if self._declaring:
                self.values.update(changes)
                return SetParametersResult(successful=True)
            with self._lock:
                proposed = dict(self.values) | self._pending | changes
                warnings = cross_check(proposed, self._specs, changes)  # only the conditions the change touches
                self._pending.update(changes)
            for w in warnings:
                self.get_logger().warning(w)
            return SetParametersResult(successful=True)
        except ConfigError as exc:
            self.get_logger().warning(f"parameter change refused: {exc}")
            return SetParametersResult(successful=False, reason=str(exc))

    def take_parameter_changes(self) -> dict[str, Any]:
        """Accepted changes since the last call (empty if none); ``self.values`` is updated."""
        with self._lock:
            if not self._pending:
                return {}
            changes, self._pending = self._pending, {}
            old = {k: self.values[k] for k in changes}
            self.values.update(changes)
        for k, v in changes.items():
            self.change_log.note(k, old[k], v)
        return changes

    # ---------------------------------------------------------------- input checks & diagnostics
    def reject(self, topic: str, why: str) -> None:
        """Count and (rate-limited) log a refused message.

        ``why`` is ``<cause>: <detail>``; the cause (before the first colon, at most
        :data:`CAUSE_CHARS` characters) keys the counter and the log rate limit, so the
        detail (stamps, values) never makes a new counter or a new log line.
        """
        key = f"{topic}: {why.split(':')[0][:CAUSE_CHARS]}"
        self.rejected[key] = self.rejected.get(key, 0) + 1
        self.ratelog.warn(key, f"rejected message on {topic}: {why}")

    def count_old(self, topic: str) -> None:
        """Count (without a log line) a lockstep sample older than the one being processed."""
        self.rejected[f"{topic}: old sample"] = self.rejected.get(f"{topic}: old sample", 0) + 1

    def accept(self, topic: str) -> None:
        """Count a message that passed every check (``accepted[<topic>]`` on /diagnostics)."""
        self.accepted[topic] = self.accepted.get(topic, 0) + 1

    def lockstep_stamp(self, topic: str, stamp: int, last: int | None, period_ns: int) -> str | None:
        """Classify a lockstep stamp against the last processed one.

        Returns ``"new"`` (the first sample seen, or exactly one period after ``last``),
        ``"repeat"`` (== ``last``: a re-send, answer it again) or ``None`` for anything
        else, which is counted: older samples quietly, jumps ahead as rejections.
        """
        if last is None or stamp == last + period_ns:
            self.accept(topic)
            return "new"
        if stamp == last:
            self.accept(topic)
            return "repeat"
        if stamp < last:
            self.count_old(topic)
            return None
        self.reject(topic, f"stamp skips ahead: {stamp} ns, expected {last + period_ns} ns")
        return None

    def realtime_stamp_ok(self, topic: str, stamp: int, newest: int | None, period_ns: int,
                          known: Container[int] | None = None) -> bool:
        """Real time: a stamp must advance past the newest one, not lie more than 5 periods in the future
        and, with ``known``, be one of those stamps (the plant: a command must answer a recent state sample).
        A message that passes is counted as accepted."""
        if newest is not None and stamp <= newest:
            self.reject(topic, f"stamp {'repeats' if stamp == newest else 'goes backwards'}: {stamp} ns, newest {newest} ns")
            return False
        now = self.get_clock().now().nanoseconds
        if stamp > now + 5 * period_ns:
            self.reject(topic, f"stamp from the future: {stamp} ns is {(stamp - now) * 1e-6:.3f} ms ahead of now")
            return False
        if known is not None and stamp not in known:
            self.reject(topic, f"stamp matches no recent state sample: {stamp} ns")
            return False
        self.accept(topic)
        return True

    def set_status(self, level: bytes, message: str) -> None:
        """Set the diagnostic level and message.

        A change is logged (rate-limited per message, so a flapping watchdog cannot flood the log) and
        stamped exactly on /diagnostics: ``status_since`` (wall time [s] of the change, which the log may
        have suppressed) and ``status_changes`` (how many so far).
        """
        if message != self.diag_message:
            name = {DiagnosticStatus.OK: "info", DiagnosticStatus.WARN: "warning"}.get(level, "error")
            self.ratelog.warn(f"status {message}", f"status: {message}", name)
            self.diag_values["status_since"] = f"{time.time():.6f}"
            self.diag_values["status_changes"] = str(int(self.diag_values.get("status_changes", "0")) + 1)
        self.diag_level, self.diag_message = level, message

    def publish_diagnostics(self, final: bool = False) -> None:
        """Publish /diagnostics (1 Hz, and once at shutdown with ``final``) and log held parameter changes."""
        self.change_log.flush(force=final)
        timing = getattr(self, "_timing", None)
        if timing is not None and not self.lockstep:
            self.diag_values.update(timing.summary())  # ticks, misses, jitter, input ages as of now
        if self.change_log.applied:
            self.diag_values["parameter_changes_applied"] = str(self.change_log.applied)
        arr = DiagnosticArray()
        arr.header.stamp = self.get_clock().now().to_msg()
        st = DiagnosticStatus(level=self.diag_level, name=self.get_fully_qualified_name(), message=self.diag_message,
                              hardware_id="dobc_ros")
        values = dict(self.diag_values)
        values.update({f"rejected[{k}]": str(v) for k, v in self.rejected.items()})
        values.update({f"accepted[{k}]": str(v) for k, v in self.accepted.items()})
        st.values = [KeyValue(key=k, value=v) for k, v in values.items()]
        arr.status = [st]
        self._diag_pub.publish(arr)


EXIT_SOFTWARE = 70  # an unexpected exception in a node (BSD sysexits EX_SOFTWARE)


#: longest single wait of :func:`spin_until` [s]
SPIN_SLICE = 0.5


def make_executor() -> Any:
    """The executor: rclpy's EventsExecutor (default), or the SingleThreadedExecutor with ``DOBC_EXECUTOR=single``.

    The EventsExecutor was chosen from the measurements in docs/PERFORMANCE.md ("Executors"): about 2x the
    lockstep throughput, and in real time the only one that holds 1 kHz here. Any other value is an error.
    """
    import os

    choice = os.environ.get("DOBC_EXECUTOR", "events")
    if choice == "events":
        from rclpy.experimental import EventsExecutor

        return EventsExecutor()
    if choice == "single":
        return rclpy.executors.SingleThreadedExecutor()
    raise ConfigError(f"DOBC_EXECUTOR must be 'events' or 'single', got {choice!r}")


def spin_until(executor: Any, future: Future) -> None:
    """Spin ``executor`` until ``future`` is done or the context shuts down.

    The wait is cut into slices of :data:`SPIN_SLICE` seconds because rclpy's
    EventsExecutor (rclpy 9.1, Kilted) never dispatches a timer or a
    subscription when it is spun without a timeout (``spin()`` or
    ``spin_until_future_complete(f)``): it busy-waits and ignores SIGINT. With
    a finite timeout it works; slicing costs nothing measurable with either
    executor (docs/PERFORMANCE.md).
    """
    while rclpy.ok() and not future.done():
        executor.spin_until_future_complete(future, timeout_sec=SPIN_SLICE)


def run_node(factory: Callable[[], DobcNode], args: list[str] | None = None) -> int:
    """Create the node and spin it until it finishes or is shut down.

    Returns the exit code: 0 finished or interrupted, 1 bad parameters, 3 diverged, 70 internal error.
    """
    return run_nodes([factory], args)


def run_nodes(factories: Sequence[Callable[[], DobcNode]], args: list[str] | None = None) -> int:
    """Create the nodes in one process and spin them on one executor until one of them finishes.

    One factory is one node's process (``ros2 run dobc_ros <node>``); several are
    the composed process (:mod:`dobc_ros.nodes.composed`). The exit codes are
    those of :func:`run_node`; with several nodes, the code of the first to finish.
    """
    rclpy.init(args=args)
    nodes: list[DobcNode] = []
    code = 0
    try:
        for factory in factories:
            nodes.append(factory())
        executor = make_executor()
        first: Future = Future()
        for node in nodes:
            executor.add_node(node)
            node.finished.add_done_callback(lambda f: first.done() or first.set_result(f.result()))
        spin_until(executor, first)
        code = first.result() or 0 if first.done() else 0
    except (ConfigError, InvalidParameterValueException, InvalidParameterTypeException) as exc:
        print(f"error: {exc}", file=sys.stderr)
        code = 1
    except (KeyboardInterrupt, rclpy.executors.ExternalShutdownException):
        code = 0
    except Exception:  # noqa: BLE001 - a bug: say so with the traceback and a distinct exit code
        import traceback

        traceback.print_exc()
        code = EXIT_SOFTWARE
    finally:
        for node in nodes:
            try:
                node.publish_diagnostics(final=True)
            except Exception:  # noqa: BLE001 - the context may already be invalid at shutdown
                pass
            node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    return code
