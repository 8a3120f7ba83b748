"""ROS 2 parameters files read with rcl's rules (``rcl_yaml_param_parser`` and rclpy's node-name matching).

One reader for every tool of the package (``dobc-sim``, ``dobc-launch``,
``dobc-compare``, ``dobc-montecarlo``, ``msg-tools param load``), so they all
see what a node started with ``--ros-args --params-file FILE`` sees:

Typing (rcl's ``get_value``, not PyYAML's YAML 1.1 resolver)
    A quoted scalar is a string. An unquoted one is a bool if it is one of
    ``true/True/TRUE/yes/Yes/YES/y/Y/on/On/ON`` (``false`` ... ``off`` alike),
    else an integer if C ``strtol(s, 0)`` reads all of it within int64
    (``5``, ``-3``, ``0x1A`` hex, ``017`` octal), else a double if ``strtod``
    reads all of it without overflow or underflow (``5e-4``, ``1e3``, ``.5``,
    ``1.``, ``-1e-3``, ``08``, ``inf``, ``.nan``, ``-.inf``, ``0x1.8p1``), else a
    string (``null``, ``~``, ``1_000``, ``1e999`` stay strings). A list takes
    its elements' type, which must be the same for all (``[1, 2.0]`` is
    refused, as rcl refuses it); ``[]`` has no type (None). An empty value
    and an alias are refused, as rcl refuses them.
Structure
    Keys above ``ros__parameters`` form the node name (``/dobc/ctrl:`` or
    ``dobc: ctrl:``); nested mappings below it form dotted parameter names.
    Sections with the same node name are one section (rcl merges them; a
    later value replaces an earlier one).
Matching a node (rclpy's ``_populate_node_parameters_from_rcl_params``)
    A name without a leading ``/`` gets one (so ``ctrl`` is the root
    namespace's ``/ctrl``, not ``/dobc/ctrl``); ``/*`` matches one name token,
    ``/**`` any number (``/**``, ``/**/ctrl``, ``/*/ctrl``, ``/dobc/*``).
    Every matching section applies **in file order, a later one replacing the
    values of an earlier one**: rcl has no "more specific wins" rule, so an
    exact ``/dobc/ctrl`` section before ``/**`` loses to it.

The differences that remain are rcl oddities a parameters file of this
package has no use for, refused here: a list of lists (rcl reads ``[[1.0]]`` as
``[1.0]`` and refuses ``[[1.0], [2.0]]``), a
mapping inside a list (rcl makes it a parameter namespace) and ``nan(...)``
payloads. test/test_params_file.py compares this reader with rcl on every
shipped config and on a file of exponent literals and wildcards.
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from .errors import ConfigError

#: the key under a node name that holds its parameters (rcl compares this prefix)
PARAMS_KEY = "ros__parameters"

_TRUE = frozenset("Y y yes Yes YES true True TRUE on On ON".split())
_FALSE = frozenset("N n no No NO false False FALSE off Off OFF".split())
#: what C strtol(s, NULL, 0) reads completely: decimal, 0x hex, 0 octal
_STRTOL = re.compile(r"[+-]?(?:0[xX][0-9a-fA-F]+|0[0-7]*|[1-9][0-9]*)")
#: what C strtod reads completely (decimal, hex float, inf/infinity/nan)
_STRTOD_DEC = re.compile(r"[+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?")
_STRTOD_HEX = re.compile(r"[+-]?0[xX](?:[0-9a-fA-F]+\.?[0-9a-fA-F]*|\.[0-9a-fA-F]+)(?:[pP][+-]?[0-9]+)?")
_STRTOD_WORD = re.compile(r"[+-]?(?:inf|infinity|nan)", re.IGNORECASE)
#: YAML's spellings that rcl special-cases
_YAML_SPECIAL = frozenset(".nan .NaN .NAN .inf .Inf .INF +.inf +.Inf +.INF -.inf -.Inf -.INF".split())
_INT64 = (-(2**63), 2**63 - 1)
_TINY = 2.2250738585072014e-308  # smallest normal double; glibc's strtod sets ERANGE below it


class ParamsFileError(ConfigError):
    """A parameters file that rcl would refuse (or that cannot be read)."""


def _strtod(text: str) -> float | None:
    """C ``strtod`` over the whole of ``text``: the double, or None (not a number, overflow or underflow)."""
    if text in _YAML_SPECIAL:
        return float(text.replace(".", ""))
    if _STRTOD_WORD.fullmatch(text):
        return float(text)
    if _STRTOD_HEX.fullmatch(text):
        value = float.fromhex(text)
        mantissa = re.split("[pP]", text.lower().lstrip("+-")[2:])[0]
    elif _STRTOD_DEC.fullmatch(text):
        value = float(text)
        mantissa = re.split("[eE]", text.lstrip("+-"))[0]
    else:
        return None
    if math.isinf(value) or (abs(value) < _TINY and mantissa.strip("0.") != ""):
        return None  # ERANGE: rcl keeps the text as a string
    return value


def scalar_value(text: str, quoted: bool = False) -> Any:
    """The value rcl gives one YAML scalar: bool, int, float or str.

    Parameters
    ----------
    text : str
        The scalar as written (no quotes).
    quoted : bool
        Single- or double-quoted in the file: always a string.
    """
    if quoted:
        return text
    if text in _TRUE:
        return True
    if text in _FALSE:
        return False
    if _STRTOL.fullmatch(text):
        ival = int(text, 16) if text.lstrip("+-")[:2].lower() == "0x" else int(text, 8 if text.lstrip("+-").startswith("0") else 10)
        if _INT64[0] <= ival <= _INT64[1]:
            return ival
    dval = _strtod(text)
    return text if dval is None else dval


def _where(node: yaml.Node) -> str:
    return f"line {node.start_mark.line + 1}"


def _value(node: yaml.Node, name: str) -> Any:
    """A parameter value (scalar or list of scalars of one type) from its YAML node."""
    if isinstance(node, yaml.ScalarNode):
        if node.value == "" and node.style is None:
            raise ParamsFileError(f"parameter {name!r} has no value ({_where(node)})")
        return scalar_value(node.value, node.style in ("'", '"'))
    if isinstance(node, yaml.SequenceNode):
        if not node.value:
            return None  # rcl: a parameter of type NOT_SET
        items = []
        for item in node.value:
            if not isinstance(item, yaml.ScalarNode):
                raise ParamsFileError(f"parameter {name!r}: a list may only hold scalars ({_where(item)})")
            items.append(_value(item, name))
        kinds = {type(v) for v in items}
        if len(kinds) > 1:
            raise ParamsFileError(f"parameter {name!r}: the elements of a list must have one type, got "
                                  f"{', '.join(sorted(k.__name__ for k in kinds))} ({_where(node)}; write 2.0, not 2, in a list of doubles)")
        return items
    raise ParamsFileError(f"parameter {name!r}: unexpected {type(node).__name__} ({_where(node)})")


def _parameters(node: yaml.Node, prefix: str, out: dict[str, Any]) -> None:
    if not isinstance(node, yaml.MappingNode):
        raise ParamsFileError(f"'{PARAMS_KEY}' must be a mapping of names to values ({_where(node)})")
    for key, value in node.value:
        if not isinstance(key, yaml.ScalarNode) or not key.value:
            raise ParamsFileError(f"a parameter name must be a non-empty scalar ({_where(key)})")
        name = f"{prefix}{key.value}"
        if isinstance(value, yaml.MappingNode):
            _parameters(value, name + ".", out)
        else:
            out[name] = _value(value, name)


@dataclass
class Section:
    """The parameters of one node name of a file, as rcl stores them.

    Attributes
    ----------
    key : str
        The node name as written, with wildcards (``/**``, ``/**/plant_simulator``, ``ctrl``).
    params : dict
        Dotted parameter name -> value (typed as :func:`scalar_value`).
    """

    key: str
    params: dict[str, Any] = field(default_factory=dict)


def _sections(node: yaml.Node, names: list[str], out: dict[str, Section]) -> None:
    if not isinstance(node, yaml.MappingNode):
        if not names:
            raise ParamsFileError(f"not a ROS 2 parameters file (expected '<node name>: {PARAMS_KEY}: ...', {_where(node)})")
        raise ParamsFileError(f"section {'/'.join(names)!r} has no '{PARAMS_KEY}' mapping (a value before '{PARAMS_KEY}', "
                              f"{_where(node)})")
    for key, value in node.value:
        if not isinstance(key, yaml.ScalarNode) or not key.value:
            raise ParamsFileError(f"a node name must be a non-empty scalar ({_where(key)})")
        if key.value.startswith(PARAMS_KEY):
            if not names:
                raise ParamsFileError(f"no node name before '{PARAMS_KEY}' ({_where(key)})")
            full = "/".join(names)
            _parameters(value, "", out.setdefault(full, Section(full)).params)
        else:
            _sections(value, names + [key.value], out)


def _alias_free(node: yaml.Node, seen: set[int]) -> None:
    if id(node) in seen:
        raise ParamsFileError(f"aliases (*name) are not supported by rcl ({_where(node)})")
    seen.add(id(node))
    children: Iterable[yaml.Node] = ()
    if isinstance(node, yaml.SequenceNode):
        children = node.value
    elif isinstance(node, yaml.MappingNode):
        children = [n for pair in node.value for n in pair]
    for child in children:
        _alias_free(child, seen)


def parse_text(text: str, into: dict[str, Section] | None = None) -> dict[str, Section]:
    """Parse the text of a parameters file; sections by node name, in order of first appearance.

    Parameters
    ----------
    text : str
        The YAML text.
    into : dict, optional
        Sections of earlier files (``--params-file A --params-file B``): a node
        name seen before keeps its place and takes the new values.

    Raises
    ------
    ParamsFileError
        Not valid YAML, or a file rcl refuses (see the module docstring).
    """
    out = {} if into is None else into
    try:
        docs = list(yaml.compose_all(text, Loader=yaml.SafeLoader))
    except yaml.YAMLError as exc:
        raise ParamsFileError(f"not valid YAML: {' '.join(str(exc).split())}") from None
    for doc in docs:
        if doc is None:
            continue
        _alias_free(doc, set())
        _sections(doc, [], out)
    return out


def read(paths: str | Path | Sequence[str | Path]) -> dict[str, Section]:
    """Parse one or several parameters files (in order, as rcl merges repeated ``--params-file``).

    Raises
    ------
    ParamsFileError
        A file cannot be read or is refused; the message names the file.
    """
    files = [paths] if isinstance(paths, (str, Path)) else list(paths)
    out: dict[str, Section] = {}
    for p in map(Path, files):
        try:
            text = p.read_text()
        except OSError as exc:
            raise ParamsFileError(f"cannot read config {p}: {exc.strerror}") from None
        try:
            parse_text(text, out)
        except ParamsFileError as exc:
            raise ParamsFileError(f"config {p}: {exc}") from None
    if not out:
        raise ParamsFileError(f"config {files[0] if len(files) == 1 else files} is not a ROS 2 parameters file "
                              f"(expected '<node>: {PARAMS_KEY}:')")
    return out


def key_pattern(key: str) -> re.Pattern[str]:
    """rclpy's regular expression for a section key: ``/`` prefixed, ``/*`` -> ``(/\\w+)`` (so ``/**`` -> ``(/\\w+)*``)."""
    name = key if key.startswith("/") else "/" + key
    return re.compile(name.replace("/*", r"(/\w+)"))


def matches(key: str, node: str) -> bool:
    """Whether section ``key`` applies to the fully qualified node name ``node``."""
    return key_pattern(key).fullmatch(node) is not None


def resolve(sections: dict[str, Section], node: str) -> dict[str, Any]:
    """The parameters a node named ``node`` (fully qualified, ``/dobc/ctrl``) receives.

    Every matching section in order, a later one replacing an earlier one's values (rcl's rule).
    """
    out: dict[str, Any] = {}
    for section in sections.values():
        if matches(section.key, node):
            out.update(section.params)
    return out


def parse_value_text(text: str) -> Any:
    """A value given on a command line (``KEY=VALUE``, ``-p name:=value``), typed as rcl types ``-p`` values.

    Raises
    ------
    ParamsFileError
        Not valid YAML, or not a scalar or list of scalars of one type.
    """
    try:
        node = yaml.compose(text, Loader=yaml.SafeLoader)
    except yaml.YAMLError as exc:
        raise ParamsFileError(f"value {text!r} is not valid YAML: {' '.join(str(exc).split())}") from None
    if node is None:
        return ""
    return _value(node, text)
