"""``msg-tools``: ``ros2 topic``/``bag``/``param``-like commands for machines without a ROS 2 distro.

Layers, as in the ``rosbags`` CLI: :func:`main` parses the arguments
(argparse; a usage error exits 2) and calls one command function per
sub-command (``topic_echo`` ...), which runs the core (:mod:`msg_tools.topic`,
:mod:`msg_tools.bag`, :mod:`msg_tools.param`, :mod:`msg_tools.lifecycle`) and turns its
:class:`~msg_tools.errors.ToolError` into one line on stderr and an exit code:
0 success, 1 error (node/topic not found, timeout, refused), 2 bad arguments.

Every wait for discovery is bounded by ``--timeout`` (default 5 s).
"""

from __future__ import annotations

import argparse
import functools
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from dobc_ros.exit_codes import ExitCode

from .errors import ToolError, UsageError
from .graph import DEFAULT_TIMEOUT, RosSession

PROG = "msg-tools"


def _reports_errors(fn: Callable[..., int]) -> Callable[..., int]:
    """Turn the cores' errors into ``msg-tools: error: <reason>`` on stderr and the exit code."""

    @functools.wraps(fn)
    def wrapper(*args: Any, **kwargs: Any) -> int:
        try:
            return fn(*args, **kwargs)
        except ToolError as exc:
            print(f"{PROG}: error: {exc}", file=sys.stderr)
            return exc.exit_code
        except OSError as exc:
            print(f"{PROG}: error: {exc.filename or ''}{': ' if exc.filename else ''}{exc.strerror or exc}", file=sys.stderr)
            return ExitCode.ERROR
        except KeyboardInterrupt:
            return ExitCode.OK

    return wrapper


# ------------------------------------------------------------------ topic

@_reports_errors
def topic_list(show_types: bool = False, spin_time: float = 1.0, include_hidden: bool = False) -> int:
    """``topic list [-t]``."""
    from .topic import list_topics

    with RosSession() as s:
        for line in list_topics(s, show_types, spin_time, include_hidden):
            print(line)
    return ExitCode.OK


@_reports_errors
def topic_echo(topic: str, once: bool = False, csv: bool = False, field: str | None = None,
               timeout: float = DEFAULT_TIMEOUT, truncate_length: int | None = 128) -> int:
    """``topic echo TOPIC``."""
    from .topic import echo

    with RosSession() as s:
        echo(s, topic, once=once, csv=csv, field=field, timeout=timeout, truncate_length=truncate_length)
    return ExitCode.OK


@_reports_errors
def topic_hz(topic: str, window: int = 10000, duration: float | None = None, timeout: float = DEFAULT_TIMEOUT) -> int:
    """``topic hz TOPIC``."""
    from .topic import HzStats, hz

    HzStats(window)  # a bad window is an error before any waiting
    with RosSession() as s:
        hz(s, topic, window=window, duration=duration, timeout=timeout)
    return ExitCode.OK


# ------------------------------------------------------------------ bag

@_reports_errors
def bag_record(output: str | None, topics: Sequence[str] = (), all_topics: bool = False, duration: float | None = None,
               timeout: float = DEFAULT_TIMEOUT) -> int:
    """``bag record -o BAG (TOPIC... | -a)``."""
    import time

    from .bag import record

    if bool(topics) == bool(all_topics):
        raise UsageError("give the topics to record or -a, not both" if topics else "give the topics to record or -a")
    output = output or time.strftime("rosbag2_%Y_%m_%d-%H_%M_%S")
    if Path(output).exists():
        raise ToolError(f"{output} exists already; not overwriting")
    with RosSession() as s:
        record(s, output, None if all_topics else list(topics), duration=duration, timeout=timeout)
    return ExitCode.OK


@_reports_errors
def bag_info(bag: str) -> int:
    """``bag info BAG``."""
    from .bag import info

    print(info(bag))
    return ExitCode.OK


@_reports_errors
def bag_export(bag: str, output: str, namespace: str | None = None) -> int:
    """``bag export BAG -o CSV``."""
    from .bag import export

    rows = export(bag, output, namespace)
    print(f"exported {rows} samples -> {output}")
    return ExitCode.OK


@_reports_errors
def bag_plot(bag: str, outdir: str, config: str | None = None, namespace: str | None = None) -> int:
    """``bag plot BAG -o DIR``."""
    from .bag import plot

    for path in plot(bag, outdir, config, namespace):
        print(f"wrote {path}")
    return ExitCode.OK


# ------------------------------------------------------------------ param

@_reports_errors
def param_list(node: str, timeout: float = DEFAULT_TIMEOUT) -> int:
    """``param list NODE``."""
    from .param import ParamClient

    with RosSession() as s:
        for name in ParamClient(s, node, timeout).names():
            print(f"  {name}")
    return ExitCode.OK


@_reports_errors
def param_get(node: str, name: str, timeout: float = DEFAULT_TIMEOUT) -> int:
    """``param get NODE NAME``."""
    from .param import ParamClient, format_get, get

    with RosSession() as s:
        print(format_get(get(ParamClient(s, node, timeout), name)))
    return ExitCode.OK


@_reports_errors
def param_set(node: str, name: str, value: str, timeout: float = DEFAULT_TIMEOUT) -> int:
    """``param set NODE NAME VALUE``: exit 1 with the node's reason if it refuses."""
    from .param import ParamClient, set_from_text

    with RosSession() as s:
        ok, reason = set_from_text(ParamClient(s, node, timeout), name, value)
    if ok:
        print("Set parameter successful" + (f": {reason}" if reason else ""))
        return ExitCode.OK
    print("Setting parameter failed" + (f": {reason}" if reason else ""), file=sys.stderr)
    return ExitCode.ERROR


@_reports_errors
def param_dump(node: str, output: str | None = None, timeout: float = DEFAULT_TIMEOUT) -> int:
    """``param dump NODE [-o FILE]``: the parameters file on stdout or into FILE."""
    from .param import ParamClient, dump

    with RosSession() as s:
        text = dump(ParamClient(s, node, timeout))
    if output is None:
        print(text)
    else:
        Path(output).write_text(text)
    return ExitCode.OK


@_reports_errors
def param_load(node: str, file: str, timeout: float = DEFAULT_TIMEOUT) -> int:
    """``param load NODE FILE``: exit 1 if any parameter was refused."""
    from .param import ParamClient, load

    if not Path(file).is_file():
        raise ToolError(f"{file}: no such file")
    with RosSession() as s:
        results = load(ParamClient(s, node, timeout), file)
    for name, ok, reason in results:
        line = f"Set parameter {name} {'successful' if ok else 'failed'}" + (f": {reason}" if reason else "")
        print(line, file=sys.stdout if ok else sys.stderr)
    return ExitCode.OK if all(ok for _, ok, _ in results) else ExitCode.ERROR


# ------------------------------------------------------------------ lifecycle

@_reports_errors
def lifecycle_get(node: str, timeout: float = DEFAULT_TIMEOUT) -> int:
    """``lifecycle get NODE``: the state, ``inactive [2]``."""
    from .lifecycle import LifecycleClient, format_state

    with RosSession() as s:
        print(format_state(*LifecycleClient(s, node, timeout).state()))
    return ExitCode.OK


@_reports_errors
def lifecycle_set(node: str, transition: str, timeout: float = DEFAULT_TIMEOUT) -> int:
    """``lifecycle set NODE TRANSITION``: exit 1 if the node refuses it (its log says why)."""
    from .lifecycle import LifecycleClient, parse_transition, set_state

    label = parse_transition(transition)
    with RosSession() as s:
        ok, after = set_state(LifecycleClient(s, node, timeout), label)
    if ok:
        print("Transitioning successful")
        return ExitCode.OK
    print(f"Transitioning failed (now {after}; the node's log says why)", file=sys.stderr)
    return ExitCode.ERROR


@_reports_errors
def lifecycle_list(node: str, timeout: float = DEFAULT_TIMEOUT) -> int:
    """``lifecycle list NODE``: the transitions available from the current state."""
    from .lifecycle import LifecycleClient, format_transitions

    with RosSession() as s:
        for block in format_transitions(LifecycleClient(s, node, timeout).available()):
            print(block)
    return ExitCode.OK


# ------------------------------------------------------------------ arguments

def _positive(kind: type) -> Callable[[str], Any]:
    def parse(text: str) -> Any:
        try:
            value = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
        if not value > 0:
            raise argparse.ArgumentTypeError(f"must be > 0: {text!r}")
        return value

    parse.__name__ = f"positive {kind.__name__}"
    return parse


def _non_negative_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an integer: {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be >= 0: {text!r}")
    return value


def _timeout_arg(p: argparse.ArgumentParser) -> None:
    p.add_argument("--timeout", type=_positive(float), default=DEFAULT_TIMEOUT,
                   help=f"seconds to wait for discovery (default {DEFAULT_TIMEOUT:g})")


def parser() -> argparse.ArgumentParser:
    """The argument parser; each sub-command sets ``run(args) -> int``."""
    p = argparse.ArgumentParser(prog=PROG, description="ros2 topic/bag/param for dobc_ros, from rclpy wheels (no ROS distro needed).")
    groups = p.add_subparsers(dest="group", metavar="{topic,bag,param,lifecycle}")
    groups.required = True

    topic = groups.add_parser("topic", help="list, echo, hz").add_subparsers(dest="verb", metavar="{list,echo,hz}")
    topic.required = True
    t = topic.add_parser("list", help="list the topics")
    t.add_argument("-t", "--show-types", action="store_true", help="print the types too")
    t.add_argument("--include-hidden-topics", action="store_true", help="list hidden topics too")
    t.add_argument("--spin-time", type=_positive(float), default=1.0, help="seconds of discovery before listing (default 1)")
    t.set_defaults(run=lambda a: topic_list(a.show_types, a.spin_time, a.include_hidden_topics))
    t = topic.add_parser("echo", help="print messages (YAML, as ros2 topic echo)")
    t.add_argument("topic")
    t.add_argument("--once", action="store_true", help="print the first message and exit (error if none within --timeout)")
    t.add_argument("--csv", action="store_true", help="one comma-separated line per message")
    t.add_argument("--field", help="print this sub-field (dotted: header.stamp; a number indexes: position.0)")
    t.add_argument("-l", "--truncate-length", type=_non_negative_int, default=128, help="truncate sequences and strings (default 128)")
    t.add_argument("-f", "--full-length", action="store_true", help="do not truncate")
    _timeout_arg(t)
    t.set_defaults(run=lambda a: topic_echo(a.topic, a.once, a.csv, a.field, a.timeout,
                                            None if a.full_length else a.truncate_length))
    t = topic.add_parser("hz", help="print the receive rate")
    t.add_argument("topic")
    t.add_argument("-w", "--window", type=_positive(int), default=10000, help="intervals averaged (default 10000)")
    t.add_argument("--duration", type=_positive(float), help="stop after this many seconds (error if < 2 messages)")
    _timeout_arg(t)
    t.set_defaults(run=lambda a: topic_hz(a.topic, a.window, a.duration, a.timeout))

    bag = groups.add_parser("bag", help="record, info, export, plot").add_subparsers(dest="verb", metavar="{record,info,export,plot}")
    bag.required = True
    b = bag.add_parser("record", help="record topics into a rosbag2 (MCAP) bag until SIGINT/SIGTERM")
    b.add_argument("topics", nargs="*", help="topics to record")
    b.add_argument("-a", "--all", action="store_true", help="record every topic, also ones that appear later")
    b.add_argument("-o", "--output", help="bag folder to create (default rosbag2_<date>-<time>)")
    b.add_argument("--duration", type=_positive(float), help="stop after this many seconds")
    _timeout_arg(b)
    b.set_defaults(run=lambda a: bag_record(a.output, a.topics, a.all, a.duration, a.timeout))
    b = bag.add_parser("info", help="topics, types, counts, duration")
    b.add_argument("bag")
    b.set_defaults(run=lambda a: bag_info(a.bag))
    for verb, help_, out_help in (("export", "the dobc-sim CSV of a recorded run", "CSV file to write"),
                                  ("plot", "Figures 1-6 and metrics.md of a recorded run", "folder for the figures")):
        b = bag.add_parser(verb, help=help_)
        b.add_argument("bag")
        b.add_argument("-o", "--output", required=True, help=out_help)
        b.add_argument("--namespace", help="namespace of the loop topics (default: the one in the bag)")
        if verb == "plot":
            b.add_argument("--config", help="parameters file for the saturation limits (default: the paper's)")
    bag.choices["export"].set_defaults(run=lambda a: bag_export(a.bag, a.output, a.namespace))
    bag.choices["plot"].set_defaults(run=lambda a: bag_plot(a.bag, a.output, a.config, a.namespace))

    param = groups.add_parser("param", help="list, get, set, dump, load").add_subparsers(dest="verb", metavar="{list,get,set,dump,load}")
    param.required = True
    for verb, extra, run in (
        ("list", (), lambda a: param_list(a.node, a.timeout)),
        ("get", ("name",), lambda a: param_get(a.node, a.name, a.timeout)),
        ("set", ("name", "value"), lambda a: param_set(a.node, a.name, a.value, a.timeout)),
        ("dump", (), lambda a: param_dump(a.node, a.output, a.timeout)),
        ("load", ("file",), lambda a: param_load(a.node, a.file, a.timeout)),
    ):
        q = param.add_parser(verb, help=f"{verb} parameters of a node")
        q.add_argument("node", help="fully qualified node name, e.g. /dobc/adaptive_fuzzy_controller")
        for name in extra:
            q.add_argument(name)
        if verb == "dump":
            q.add_argument("-o", "--output", help="write the file here instead of stdout")
        _timeout_arg(q)
        q.set_defaults(run=run)

    life = groups.add_parser("lifecycle", help="get, set, list (managed nodes)").add_subparsers(
        dest="verb", metavar="{get,set,list}")
    life.required = True
    from .lifecycle import TRANSITIONS

    for verb, help_, run in (
        ("get", "print the node's lifecycle state", lambda a: lifecycle_get(a.node, a.timeout)),
        ("set", "trigger a transition", lambda a: lifecycle_set(a.node, a.transition, a.timeout)),
        ("list", "print the transitions available from the current state", lambda a: lifecycle_list(a.node, a.timeout)),
    ):
        q = life.add_parser(verb, help=help_)
        q.add_argument("node", help="fully qualified node name, e.g. /dobc/adaptive_fuzzy_controller")
        if verb == "set":
            q.add_argument("transition", help=f"one of {', '.join(TRANSITIONS)}")
        _timeout_arg(q)
        q.set_defaults(run=run)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Console entry point: parse ``argv`` and run the sub-command; returns the exit code."""
    try:
        args = parser().parse_args(argv)
    except SystemExit as exc:  # argparse: --help (0) or a usage error (2)
        return exc.code if isinstance(exc.code, int) else ExitCode.USAGE
    return int(args.run(args))


if __name__ == "__main__":
    sys.exit(main())
