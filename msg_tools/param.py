"""``msg-tools param``: list, get, set, dump and load parameters of a running node, as ``ros2 param`` does.

Values given on the command line are parsed as YAML (``60`` an integer,
``60.0`` a double, ``[1, 2]`` an integer array, anything unparsable a
string), then adapted to the parameter's declared type (from
``describe_parameters``): an integer for a double parameter, or integers for
a double array, are sent as doubles. ``dump`` writes the ROS 2 parameters file
``<fully qualified node>: ros__parameters: ...`` that ``load`` and
``--params-file`` read; ``load`` reads a file with the reader the nodes' rcl
rules are implemented in (:mod:`dobc_ros.core.params_file`: rcl's typing, and
the sections that match the node, ``/**``, ``/**/name``, ``/ns/*`` ..., applied
in file order, a later one winning, as rclpy applies them) and skips read-only
parameters whose value would not change, so a dump loads back onto the node it
came from.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import yaml
from rcl_interfaces.msg import Parameter as ParameterMsg
from rcl_interfaces.msg import ParameterType, ParameterValue

from dobc_ros.core import params_file
from dobc_ros.core.errors import ConfigError

from .errors import NotFoundError, ToolError, UsageError
from .graph import DEFAULT_TIMEOUT, RosSession, absolute_name

#: ParameterType -> (label ``ros2 param get`` prints, ParameterValue field)
FIELDS: dict[int, tuple[str, str]] = {
    ParameterType.PARAMETER_BOOL: ("Boolean value is:", "bool_value"),
    ParameterType.PARAMETER_INTEGER: ("Integer value is:", "integer_value"),
    ParameterType.PARAMETER_DOUBLE: ("Double value is:", "double_value"),
    ParameterType.PARAMETER_STRING: ("String value is:", "string_value"),
    ParameterType.PARAMETER_BYTE_ARRAY: ("Byte values are:", "byte_array_value"),
    ParameterType.PARAMETER_BOOL_ARRAY: ("Boolean values are:", "bool_array_value"),
    ParameterType.PARAMETER_INTEGER_ARRAY: ("Integer values are:", "integer_array_value"),
    ParameterType.PARAMETER_DOUBLE_ARRAY: ("Double values are:", "double_array_value"),
    ParameterType.PARAMETER_STRING_ARRAY: ("String values are:", "string_array_value"),
}
_ARRAY_OF = {bool: ParameterType.PARAMETER_BOOL_ARRAY, int: ParameterType.PARAMETER_INTEGER_ARRAY,
             float: ParameterType.PARAMETER_DOUBLE_ARRAY, str: ParameterType.PARAMETER_STRING_ARRAY}
_SCALAR_OF = {bool: ParameterType.PARAMETER_BOOL, int: ParameterType.PARAMETER_INTEGER,
              float: ParameterType.PARAMETER_DOUBLE, str: ParameterType.PARAMETER_STRING}


# ------------------------------------------------------------------ values (pure)

def parse_text(text: str) -> Any:
    """A command-line value as YAML (``"60"`` -> 60, ``"[1.0, 2]"`` -> [1.0, 2]); unparsable text stays a string."""
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError:
        return text


def _is_number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def to_parameter_value(value: Any, declared: int = ParameterType.PARAMETER_NOT_SET, text: str | None = None) -> ParameterValue:
    """A ParameterValue for ``value``, adapted to the ``declared`` type.

    An int for a declared double, and a list of numbers (or an empty list) for
    a declared double array, become doubles; an empty list takes the declared
    array type. Other values keep their own type, as ``ros2 param set`` guesses it.

    Raises
    ------
    UsageError
        ``value`` is no parameter value (null, a mapping, a mixed list) and there is no ``text`` to send as a string.
    """
    if declared == ParameterType.PARAMETER_DOUBLE and _is_number(value):
        value = float(value)
    elif declared == ParameterType.PARAMETER_DOUBLE_ARRAY and isinstance(value, list) and all(map(_is_number, value)):
        value = [float(v) for v in value]
    pv = ParameterValue()
    if isinstance(value, list) and not value and declared in _ARRAY_OF.values():
        pv.type = declared
        return pv
    kind = type(value)
    if kind in _SCALAR_OF:
        pv.type = _SCALAR_OF[kind]
    elif isinstance(value, list) and value and len({type(v) for v in value}) == 1 and type(value[0]) in _ARRAY_OF:
        pv.type = _ARRAY_OF[type(value[0])]
    elif isinstance(value, list) and not value:
        pv.type = ParameterType.PARAMETER_BOOL_ARRAY  # what ros2 param set sends for []
    elif text is not None:
        pv.type, value = ParameterType.PARAMETER_STRING, text
    else:
        raise UsageError(f"{value!r} is not a parameter value (bool, int, float, string or a list of one of them)")
    setattr(pv, FIELDS[pv.type][1], value)
    return pv


def python_value(pv: ParameterValue) -> Any:
    """The Python value of a ParameterValue (lists for arrays, None if not set)."""
    if pv.type not in FIELDS:
        return None
    value = getattr(pv, FIELDS[pv.type][1])
    return value if isinstance(value, (bool, int, float, str)) else list(value)


def format_get(pv: ParameterValue) -> str:
    """What ``ros2 param get`` prints: ``Double value is: 50.0``, ``Double values are: array('d', [200.0])`` ..."""
    if pv.type not in FIELDS:
        return "Parameter not set."
    label, field = FIELDS[pv.type]
    return f"{label} {getattr(pv, field)}"


def nest(values: Mapping[str, Any]) -> dict[str, Any]:
    """Dotted names as nested mappings (``a.b: 1`` -> ``a: {b: 1}``), as ``ros2 param dump`` writes them."""
    out: dict[str, Any] = {}
    for name in sorted(values):
        *parents, leaf = name.split(".")
        d = out
        for p in parents:
            d = d.setdefault(p, {})
        d[leaf] = values[name]
    return out


def flatten(d: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """Nested mappings as dotted names (the inverse of :func:`nest`)."""
    out: dict[str, Any] = {}
    for key, value in d.items():
        if isinstance(value, Mapping):
            out.update(flatten(value, f"{prefix}{key}."))
        else:
            out[f"{prefix}{key}"] = value
    return out


def dump_text(node: str, values: Mapping[str, Any]) -> str:
    """The parameters file of one node: ``<node>:\\n  ros__parameters:\\n    ...`` (block style, sorted)."""
    return yaml.safe_dump({node: {"ros__parameters": nest(values)}}, default_flow_style=False)


def matching_sections(sections: Mapping[str, params_file.Section], node: str) -> dict[str, Any]:
    """The parameters of a parsed parameters file (:func:`dobc_ros.core.params_file.read`) that apply to ``node``.

    ``node`` is fully qualified; the matching sections apply in file order, a later one winning (rcl's rule).

    Raises
    ------
    ToolError
        No section matches ``node``.
    """
    if not any(params_file.matches(key, node) for key in sections):
        raise ToolError(f"no section for {node} (sections: {', '.join(sections)})")
    return params_file.resolve(dict(sections), node)


# ------------------------------------------------------------------ the live node

class ParamClient:
    """Parameter services of one node, each call bounded by ``timeout``.

    Raises
    ------
    NotFoundError
        (on creation) the node or its parameter services are not found within ``timeout``.
    """

    def __init__(self, session: RosSession, node: str, timeout: float = DEFAULT_TIMEOUT) -> None:
        from rclpy.parameter_client import AsyncParameterClient

        self.session = session
        self.name = absolute_name(node, "node")
        self.timeout = timeout
        session.wait_for_node(self.name, timeout)
        self.client = AsyncParameterClient(session.node, self.name)
        if not self.client.wait_for_services(timeout_sec=timeout):
            raise NotFoundError(f"parameter services of {self.name} not available (waited {timeout:g} s)")

    def _call(self, future: Any, what: str) -> Any:
        return self.session.call(future, self.timeout, f"{self.name}: {what}")

    def names(self) -> list[str]:
        """Sorted names of the node's parameters."""
        return sorted(self._call(self.client.list_parameters(), "list_parameters").result.names)

    def values(self, names: Sequence[str]) -> list[ParameterValue]:
        """Current values of ``names`` (type NOT_SET for an undeclared one)."""
        got = list(self._call(self.client.get_parameters(list(names)), "get_parameters").values)
        return got if len(got) == len(names) else [ParameterValue() for _ in names]

    def descriptors(self, names: Sequence[str]) -> dict[str, Any]:
        """Descriptors of ``names`` (only of the declared ones)."""
        try:
            got = self._call(self.client.describe_parameters(list(names)), "describe_parameters").descriptors
        except ToolError:
            return {}
        return {d.name: d for d in got if d.name}

    def set(self, values: Mapping[str, ParameterValue]) -> list[tuple[str, bool, str]]:
        """Set each parameter (one by one, as ``ros2 param set``); return ``(name, successful, reason)``."""
        msgs = [ParameterMsg(name=name, value=pv) for name, pv in values.items()]
        results = self._call(self.client.set_parameters(msgs), "set_parameters").results
        return [(m.name, bool(r.successful), r.reason) for m, r in zip(msgs, results)]


def get(client: ParamClient, name: str) -> ParameterValue:
    """The value of parameter ``name``.

    Raises
    ------
    NotFoundError
        The node has no such parameter.
    """
    pv = client.values([name])[0]
    if pv.type not in FIELDS:
        raise NotFoundError(f"parameter {name} not set on {client.name}")
    return pv


def set_from_text(client: ParamClient, name: str, text: str) -> tuple[bool, str]:
    """Set ``name`` from its command-line text; return ``(successful, reason)``."""
    d = client.descriptors([name]).get(name)
    declared = d.type if d is not None else ParameterType.PARAMETER_NOT_SET
    _, ok, reason = client.set({name: to_parameter_value(parse_text(text), declared, text)})[0]
    return ok, reason


def dump(client: ParamClient) -> str:
    """The node's parameters as a parameters file keyed by its fully qualified name."""
    names = client.names()
    return dump_text(client.name, {n: python_value(v) for n, v in zip(names, client.values(names))})


def load(client: ParamClient, path: str | Path) -> list[tuple[str, bool, str]]:
    """Apply the sections of a parameters file that match the node; return ``(name, successful, reason)`` each.

    A read-only parameter whose value would not change is reported as
    successful with the reason ``unchanged (read-only)`` instead of being set.

    Raises
    ------
    ToolError
        File unreadable or not a parameters file for this node.
    """
    try:
        sections = params_file.read(path)
    except ConfigError as exc:
        raise ToolError(str(exc)) from None
    wanted = matching_sections(sections, client.name)
    declared = set(client.names())
    known = [n for n in wanted if n in declared]  # one undeclared name would empty the whole answer
    descriptors = client.descriptors(known)
    current = dict(zip(known, client.values(known)))
    results: list[tuple[str, bool, str]] = []
    to_set: dict[str, ParameterValue] = {}
    for name, value in wanted.items():
        d = descriptors.get(name)
        value = [] if value is None else value  # `[]`: rcl gives it no type; the declared one applies
        pv = to_parameter_value(value, d.type if d is not None else ParameterType.PARAMETER_NOT_SET)
        if d is not None and d.read_only and python_value(pv) == python_value(current[name]):
            results.append((name, True, "unchanged (read-only)"))
        else:
            to_set[name] = pv
    if to_set:
        results += client.set(to_set)
    order = list(wanted)
    return sorted(results, key=lambda r: order.index(r[0]))
