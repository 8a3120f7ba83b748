"""A node's schema parameters: declared with descriptors, validated, queued, taken at the step's start.

* declared from :data:`dobc_ros.core.config.SCHEMA` with descriptors (description, range, read_only for
  structural ones);
* validated in a callback registered *before* the declarations, so a value given at launch is checked like a
  value set during the run, with the paper's conditions (``K - I > 0``, ``gamma > 0.5``, Hurwitz ``k`` ...);
* an accepted change is only queued; the control step takes the queued snapshot at its start
  (:meth:`NodeParameters.take_changes`, the is_old/try_get pattern of ros2_control) and applies it there.
"""

from __future__ import annotations

import sys
import threading
import time
from typing import Any

import numpy as np
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, ParameterType, SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter

from dobc_ros.core.build import period
from dobc_ros.core.config import PLANT, SCHEMA, ParamSpec, check_scalar, coerce, cross_check, defaults, specs_for
from dobc_ros.core.errors import ConfigError

_KIND_TO_TYPE = {"double": ParameterType.PARAMETER_DOUBLE, "integer": ParameterType.PARAMETER_INTEGER,
                 "string": ParameterType.PARAMETER_STRING, "bool": ParameterType.PARAMETER_BOOL,
                 "double_array": ParameterType.PARAMETER_DOUBLE_ARRAY, "string_array": ParameterType.PARAMETER_STRING_ARRAY}
_BIG = sys.float_info.max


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


def show(value: Any) -> str:
    """A parameter value for a log line: floats with 6 significant digits (``0.1``, not ``0.10000000000000142``)."""
    if isinstance(value, float):
        return f"{value:.6g}"
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(show(v) for v in value) + "]"
    return str(value)


class ChangeLog:
    """The log of applied parameter changes: at most one line per parameter per second.

    rclpy's logger costs ~0.9 ms a line here (it inspects the caller's frame), so a storm of sets, one line
    each, would take the loop's time. The first change of a parameter is logged at once; later ones within
    the second are held and summarised by :meth:`flush` (called with /diagnostics, 1 Hz, and at shutdown)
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
            self._logger.info(f"parameter {name}: {show(old)} -> {show(new)} (applied at this step)")
            self._last[name] = time.monotonic()
        else:
            self._held[name] = [old, new, 1]

    def flush(self, force: bool = False) -> None:
        """Log the held changes whose parameter was last logged a second ago or more (all with ``force``)."""
        now = time.monotonic()
        for name, (old, new, count) in list(self._held.items()):
            if force or now - self._last.get(name, -1e9) >= self._interval:
                self._logger.info(f"parameter {name}: {show(old)} -> {show(new)} ({count} changes applied since the "
                                  f"previous line; the newest shown)")
                self._last[name] = now
                del self._held[name]


class NodeParameters:
    """The schema parameters of ``node`` in its ``role``; :attr:`values` holds the values in use."""

    def __init__(self, node: Node, role: str) -> None:
        self.node, self.role = node, role
        self.specs = {s.name: s for s in specs_for(role)}
        self._lock = threading.Lock()
        self._pending: dict[str, Any] = {}
        self.change_log = ChangeLog(node.get_logger())
        self._declaring = True
        self.values: dict[str, Any] = defaults()
        node.add_pre_set_parameters_callback(self._coerce_numbers)
        node.add_on_set_parameters_callback(self._on_set)  # registered before the declarations
        self._declare_all()
        self._declaring = False
        try:
            for w in cross_check(self.values, self.specs):
                node.get_logger().warning(w)
        except ConfigError as exc:
            raise ConfigError(f"{node.get_fully_qualified_name()}: {exc}") from None
        self.T = period(self.values)
        self.T_ns = int(round(1e9 * self.T))
        self.lockstep = self.values["time_mode"] == "lockstep"
        #: real time with ``realtime_trigger: sample``: compute on the arrival of a state sample's inputs
        self.on_sample = not self.lockstep and self.values.get("realtime_trigger") == "sample" and "realtime_trigger" in self.specs
        self._follow_clock()

    def stale_limit(self) -> float:
        """Age [s] beyond which a real-time input is stale: ``stale_after_periods`` periods (read live)."""
        return int(self.values["stale_after_periods"]) * self.T

    def _follow_clock(self) -> None:
        """Lockstep: every node but the plant (which publishes it) follows /clock, unless use_sim_time is given."""
        overrides = getattr(self.node, "_parameter_overrides", {})
        if self.lockstep and self.role != PLANT and "use_sim_time" not in overrides:
            self.node.set_parameters([Parameter("use_sim_time", Parameter.Type.BOOL, True)])

    def _declare_all(self) -> None:
        overrides = getattr(self.node, "_parameter_overrides", {})  # rclpy keeps --params-file values here
        for name, spec in self.specs.items():
            if self.node.has_parameter(name):  # a managed node configured again after a cleanup: kept, checked again
                p = self.node.get_parameter_or(name)  # NOT_SET for a declared empty string array
                value = coerce(spec, _value_of(p) if p.type_ != Parameter.Type.NOT_SET else spec.default)
                check_scalar(spec, value)
                self.values[name] = value
                continue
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
            if spec.kind == "string_array" and not default and override is not None:
                # rclpy types [] as a byte array: declare the type and take the given value. Without a given
                # value it stays [] (a byte array to rclpy): a parameter declared by type alone is uninitialised,
                # and one uninitialised name makes the get_parameters service answer nothing for a whole request
                # (`param dump`), and a read-only one cannot be set afterwards
                default = Parameter.Type.STRING_ARRAY
            p = self.node.declare_parameter(name, default, descriptor_for(spec), ignore_override=ignore)
            self.values[name] = coerce(spec, _value_of(p) if p.type_ != Parameter.Type.NOT_SET else spec.default)

    def _coerce_numbers(self, params: list[Parameter]) -> list[Parameter]:
        """pre-set: an integer literal for a double parameter (``param set gamma 60``) becomes a double."""
        out = []
        for p in params:
            spec = self.specs.get(p.name)
            if spec is not None and spec.kind in ("double", "double_array") and p.type_ in (
                    Parameter.Type.INTEGER, Parameter.Type.INTEGER_ARRAY):
                try:
                    p = Parameter(p.name, Parameter.Type.DOUBLE if spec.kind == "double" else Parameter.Type.DOUBLE_ARRAY,
                                  coerce(spec, _value_of(p)))
                except ConfigError:
                    pass
            out.append(p)
        return out

    def _checked(self, params: list[Parameter]) -> dict[str, Any]:
        changes: dict[str, Any] = {}
        for p in params:
            spec = self.specs.get(p.name)
            if spec is None:
                if SCHEMA.get(p.name) is not None:
                    raise ConfigError(f"{p.name} belongs to {', '.join(SCHEMA[p.name].nodes)}, not {self.role}")
                continue  # not ours (e.g. use_sim_time): leave it to rclpy
            if spec.read_only and not self._declaring:
                raise ConfigError(f"{p.name} is read-only (structural); restart the node to change it")
            value = coerce(spec, _value_of(p) if p.type_ != Parameter.Type.NOT_SET else spec.default)
            check_scalar(spec, value)
            changes[p.name] = value
        return changes

    def _on_set(self, params: list[Parameter]) -> SetParametersResult:
        try:
            changes = self._checked(params)
            if self._declaring:
                self.values.update(changes)
            elif changes:
                with self._lock:
                    proposed = dict(self.values) | self._pending | changes
                    warnings = cross_check(proposed, self.specs, changes)  # only the conditions the change touches
                    self._pending.update(changes)
                for w in warnings:
                    self.node.get_logger().warning(w)
            return SetParametersResult(successful=True)
        except ConfigError as exc:
            self.node.get_logger().warning(f"parameter change refused: {exc}")
            return SetParametersResult(successful=False, reason=str(exc))

    def take_changes(self) -> dict[str, Any]:
        """Accepted changes since the last call (empty if none); :attr:`values` is updated."""
        with self._lock:
            if not self._pending:
                return {}
            changes, self._pending = self._pending, {}
            old = {k: self.values[k] for k in changes}
            self.values.update(changes)
        for k, v in changes.items():
            self.change_log.note(k, old[k], v)
        return changes
