"""``msg-tools bag``: record, info, export and plot rosbag2 bags (MCAP storage, written by ``rosbags``).

Recording subscribes with ``raw=True`` and writes the serialized CDR bytes as
they arrive, never deserialising, stamped with the middleware's receive time
(ns since the epoch), like ``rosbag2`` (made strictly increasing per topic, so
a sample the reliable protocol repaired, which arrives after later samples but
is delivered before them, keeps its place). The subscription QoS is reliable (best
effort if a publisher is), transient-local only if every publisher is, and
keep-last :data:`RECORD_DEPTH`, so a Python recorder that falls behind a fast
lockstep loop buffers instead of dropping. On the first SIGINT/SIGTERM (or at
``--duration``) the recorder stops: it takes every message the middleware had
received by then straight from the subscriptions' queues, without the executor,
for at most :data:`STOP_LIMIT` seconds (1 s) and writes them (a message received
after the signal is not written), destroys its subscriptions, then closes the
bag, so the bag has its ``metadata.yaml`` and its MCAP summary. A second signal
ends the taking at once; the bag is closed all the same.

Every :data:`FLUSH_PERIOD` seconds (1 s) the recorder closes the current MCAP
chunk and flushes and fsyncs the file (rosbags alone closes a chunk only at
1 MiB), so a recorder that is killed (SIGKILL, power loss) loses at most the
last second of messages. Such a bag has no ``metadata.yaml`` and no MCAP
summary; :func:`open_reader` then reads its MCAP stream sequentially up to the
last complete chunk (:class:`StreamBag`), so ``info``, ``export`` and ``plot``
still work on it.

Export turns a bag of a dobc_ros run back into the CSV of ``dobc-sim``
(:func:`pair_rows`); plot draws the paper's figures from it.
"""

from __future__ import annotations

import datetime
import os
import re
import signal
import struct
import sys
import threading
import time
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path
from types import FrameType
from typing import Any, TextIO

import numpy as np
import yaml
from numpy.typing import NDArray

from dobc_ros.core.labels import reference_labels, state_labels, tracking_error_labels, vector_labels
from dobc_ros.messages import stamp_to_ns

from .errors import BagError, NotFoundError, ToolError, check_positive
from .graph import DEFAULT_TIMEOUT, RosSession, absolute_name, import_message_class, subscription_qos

Array = NDArray[np.float64]

#: keep-last depth of the recorder's subscriptions
RECORD_DEPTH = 1000
#: after the stop signal, the recorder takes what had been received for at most this long (s)
STOP_LIMIT = 1.0
#: how often ``-a`` looks for new topics (s)
DISCOVERY_PERIOD = 0.5
#: how often the recorder closes the current MCAP chunk and flushes the file to disk (s)
FLUSH_PERIOD = 1.0

#: the loop topics an export needs, by their name under the namespace
REQUIRED_TOPICS = ("state", "tracking_error", "command", "applied_input", "virtual_control", "disturbance_estimate",
                   "fuzzy_weights")
REFERENCE_TOPIC = "reference"
JOINT_STATE = "sensor_msgs/msg/JointState"


def require_rosbags() -> None:
    """Raise :class:`~msg_tools.errors.ToolError` unless ``rosbags`` (and what it needs) imports."""
    try:
        import rosbags.rosbag2  # noqa: F401
    except ImportError as exc:
        raise ToolError(f"the bag commands need rosbags (pip install 'rosbags>=0.10'): {exc}") from None


def typestore() -> Any:
    """The rosbags typestore for message definitions and (de)serialisation (Kilted, else the newest)."""
    require_rosbags()
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(getattr(Stores, "ROS2_KILTED", Stores.LATEST))


def _rosbags_qos(profile: Any) -> Any:
    """An rclpy QoSProfile (as offered by a publisher) as a ``rosbags.interfaces.Qos``."""
    from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime

    def span(d: Any) -> Any:
        return QosTime(*divmod(int(d.nanoseconds), 1_000_000_000))

    return Qos(history=QosHistory(int(profile.history)), depth=int(profile.depth),
               reliability=QosReliability(int(profile.reliability)), durability=QosDurability(int(profile.durability)),
               deadline=span(profile.deadline), lifespan=span(profile.lifespan),
               liveliness=QosLiveliness(int(profile.liveliness)),
               liveliness_lease_duration=span(profile.liveliness_lease_duration),
               avoid_ros_namespace_conventions=bool(profile.avoid_ros_namespace_conventions))


# ------------------------------------------------------------------ record

class BagRecorder:
    """Writes raw messages of subscribed topics into a new bag.

    Parameters
    ----------
    session : RosSession
    output : path
        The bag folder to create (must not exist).
    log : text stream
        Where warnings go.
    """

    def __init__(self, session: RosSession, output: str | Path, log: TextIO | None = None) -> None:
        from rosbags.rosbag2 import StoragePlugin, Writer
        from rosbags.rosbag2.errors import WriterError

        self.session = session
        self.output = Path(output)
        self.log = log or sys.stderr
        self.store = typestore()
        self.counts: dict[str, int] = {}
        self.skipped: set[str] = set()
        self.total = 0
        self._connections: dict[str, Any] = {}
        self._subscriptions: dict[str, Any] = {}
        self._last_stamp: dict[str, int] = {}
        #: the stop time (epoch ns): a message received later is not written but counted in :attr:`late`
        self.cutoff: int | None = None
        self.late = 0
        self.flushes = 0
        self._next_flush = time.monotonic() + FLUSH_PERIOD
        try:
            self.writer = Writer(self.output, version=9, storage_plugin=StoragePlugin.MCAP)
            self.writer.open()
        except WriterError as exc:
            raise BagError(str(exc)) from None
        except OSError as exc:
            raise BagError(f"cannot create {self.output}: {exc.strerror}") from None
        storage = getattr(self.writer, "storage", None)
        if not (hasattr(storage, "close_chunk") and hasattr(storage, "chunk") and hasattr(storage, "bio")):
            self.writer.abort()
            raise BagError("this rosbags version's MCAP writer has no close_chunk(): periodic flushing is not possible")

    @property
    def topics(self) -> list[str]:
        """The topics being recorded."""
        return sorted(self._connections)

    def subscribe(self, topic: str, type_name: str) -> bool:
        """Record ``topic`` from now on; False (with a warning) if its type has no definition in the typestore."""
        if topic in self._connections or topic in self.skipped:
            return False
        if type_name not in self.store.fielddefs:
            print(f"msg-tools: warning: not recording {topic}: type {type_name} is unknown to the rosbags typestore",
                  file=self.log)
            self.skipped.add(topic)
            return False
        node = self.session.node
        offered = [_rosbags_qos(i.qos_profile) for i in node.get_publishers_info_by_topic(topic)]
        conn = self.writer.add_connection(topic, type_name, typestore=self.store, serialization_format="cdr",
                                          offered_qos_profiles=offered)
        self._connections[topic] = conn
        self.counts[topic] = 0
        self._subscriptions[topic] = node.create_subscription(
            import_message_class(type_name), topic, lambda data, info, c=conn: self._write(c, data, info),
            subscription_qos(node, topic, RECORD_DEPTH), raw=True)
        return True

    def _write(self, conn: Any, data: bytes, info: Mapping[str, Any]) -> None:
        received = int(info.get("received_timestamp") or 0)
        if self.cutoff is not None and received > self.cutoff:
            self.late += 1
            return
        # a sample repaired by the reliable protocol arrives after later ones but is delivered first: keep the
        # per-topic order of the bag the delivery (= publication) order
        stamp = max(received or time.time_ns(), self._last_stamp.get(conn.topic, -1) + 1)
        self._last_stamp[conn.topic] = stamp
        self.writer.write(conn, stamp, data)
        self.counts[conn.topic] += 1
        self.total += 1

    def subscribe_present(self, wanted: Iterable[str] | None = None) -> list[str]:
        """Subscribe every not yet recorded topic of the graph (or of ``wanted``); return the new ones."""
        wanted_set = None if wanted is None else set(wanted)
        new = []
        for topic, types in sorted(self.session.topics(include_hidden=wanted_set is not None).items()):
            if wanted_set is not None and topic not in wanted_set:
                continue
            if len(types) > 1 and topic not in self._connections and topic not in self.skipped:
                print(f"msg-tools: warning: {topic} carries several types ({', '.join(types)}); recording {types[0]}",
                      file=self.log)
            if self.subscribe(topic, types[0]):
                new.append(topic)
        return new

    def drain(self, limit: float = STOP_LIMIT, abandon: Callable[[], bool] = lambda: False) -> bool:
        """Write the messages received up to :attr:`cutoff` (now, if not set) that are still queued; then unsubscribe.

        Takes from each subscription's queue directly (not through the
        executor, which would keep delivering new messages) until every queue
        is empty or has handed out a message received after the cutoff (that
        one and later ones are counted in :attr:`late`, not written); at most
        ``limit`` s, or until ``abandon()`` holds. Returns whether every queue
        was emptied up to the cutoff.
        """
        from rclpy.exceptions import InvalidHandle

        end = time.monotonic() + limit
        if self.cutoff is None:
            self.cutoff = time.time_ns()
        cutoff = self.cutoff
        pending = dict(self._subscriptions)
        while pending and time.monotonic() < end and not abandon():
            for topic, sub in list(pending.items()):
                try:
                    with sub.handle:
                        taken = sub.handle.take_message(sub.msg_type, True)
                except InvalidHandle:
                    taken = None
                if taken is None:
                    del pending[topic]
                elif int(taken[1].get("received_timestamp") or 0) > cutoff:
                    self.late += 1
                    del pending[topic]
                else:
                    self._write(self._connections[topic], *taken)
        self.unsubscribe()
        return not pending

    def unsubscribe(self) -> None:
        """Destroy every subscription: nothing more is received."""
        for sub in self._subscriptions.values():
            self.session.node.destroy_subscription(sub)
        self._subscriptions.clear()

    def flush(self) -> None:
        """Close the current MCAP chunk (if it holds messages) and flush and fsync the file."""
        storage: Any = self.writer.storage  # rosbags' McapWriter (checked in __init__)
        if storage.chunk.msgs:
            storage.close_chunk()
        storage.bio.flush()
        os.fsync(storage.bio.fileno())
        self.flushes += 1

    def maybe_flush(self) -> None:
        """:meth:`flush` if :data:`FLUSH_PERIOD` has passed since the last one."""
        now = time.monotonic()
        if now >= self._next_flush:
            self._next_flush = now + FLUSH_PERIOD
            self.flush()

    def close(self) -> dict[str, int]:
        """Write the summary and ``metadata.yaml``; return the messages written per topic."""
        self.writer.close()
        return dict(self.counts)

    def abort(self) -> None:
        """Close without finishing the bag (after an error)."""
        self.writer.abort()


class StopSignals:
    """SIGINT/SIGTERM during a recording (a context manager; main thread only, elsewhere it does nothing).

    The first signal stops the recording: it sets ``session.stopped`` and the
    recorder's :attr:`~BagRecorder.cutoff` to the signal's time. A second one
    (:attr:`abandoned`) ends the taking of what had been received at once.
    """

    def __init__(self, session: RosSession) -> None:
        self.session = session
        self.recorder: BagRecorder | None = None
        self.count = 0
        self.time_ns: int | None = None
        self._previous: dict[int, Any] = {}

    def __enter__(self) -> StopSignals:
        if threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGINT, signal.SIGTERM):
                self._previous[sig] = signal.signal(sig, self._on_signal)
        return self

    def __exit__(self, *exc: object) -> None:
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)
        self._previous.clear()

    def _on_signal(self, signum: int, frame: FrameType | None) -> None:
        self.count += 1
        if self.count == 1:
            self.time_ns = time.time_ns()
            if self.recorder is not None:
                self.recorder.cutoff = self.time_ns
        self.session.stopped = True

    @property
    def abandoned(self) -> bool:
        """A second signal came."""
        return self.count >= 2


def record(session: RosSession, output: str | Path, topics: list[str] | None = None, *, duration: float | None = None,
           timeout: float = DEFAULT_TIMEOUT, out: TextIO | None = None) -> dict[str, int]:
    """Record ``topics`` (every topic, also ones appearing later, if None) until interrupted or ``duration`` s.

    Prints ``recording: N topics`` once subscribed (and again when ``-a``
    finds more), then the per-topic counts written. How it stops (first
    signal, second signal): :class:`StopSignals`, :meth:`BagRecorder.drain`.

    Raises
    ------
    NotFoundError
        A requested topic is not discovered within ``timeout`` (nothing is written).
    BagError
        ``output`` exists or cannot be written.
    """
    check_positive(duration, "duration")
    require_rosbags()
    with StopSignals(session) as signals:
        return _record(session, output, topics, duration, timeout, out or sys.stdout, signals)


def _record(session: RosSession, output: str | Path, topics: list[str] | None, duration: float | None, timeout: float,
            out: TextIO, signals: StopSignals) -> dict[str, int]:
    wanted = None if topics is None else sorted({absolute_name(t) for t in topics})
    if wanted is not None:
        found: set[str] = set()

        def all_found() -> bool:
            found.update(t for t in session.topics(include_hidden=True) if t in wanted)
            return len(found) == len(wanted)

        if not session.spin_until(all_found, timeout):
            if session.stopped:
                raise ToolError("interrupted before recording started")
            raise NotFoundError(f"topic(s) not found (waited {timeout:g} s): {', '.join(t for t in wanted if t not in found)}")
    recorder = signals.recorder = BagRecorder(session, output)
    try:
        recorder.subscribe_present(wanted)
        print(f"recording: {len(recorder.topics)} topics", file=out, flush=True)
        start = next_discovery = time.monotonic()
        while not session.stopped and (duration is None or time.monotonic() - start < duration):
            session.spin_once()
            recorder.maybe_flush()
            if wanted is None and time.monotonic() >= next_discovery:
                next_discovery = time.monotonic() + DISCOVERY_PERIOD
                new = recorder.subscribe_present()
                if new:
                    print(f"recording: {len(recorder.topics)} topics (new: {', '.join(new)})", file=out, flush=True)
        taken_all = recorder.drain(abandon=lambda: signals.abandoned)
        counts = recorder.close()
    except BaseException:
        recorder.abort()
        raise
    if not taken_all:
        why = "at the second signal" if signals.abandoned else f"after {STOP_LIMIT:g} s"
        print(f"msg-tools: warning: stopped taking messages {why}: some received before the stop were not written",
              file=sys.stderr)
    print(f"wrote {output}: {sum(counts.values())} messages on {len(counts)} topics", file=out)
    for topic in sorted(counts):
        print(f"  {topic}: {counts[topic]}", file=out)
    if recorder.late:
        print(f"not written: {recorder.late} message(s) received after the stop", file=out)
    out.flush()
    return counts


# ------------------------------------------------------------------ read

class StreamConnection:
    """A channel of a :class:`StreamBag`, with the attributes of a rosbags ``Connection`` that are used here."""

    def __init__(self, cid: int, topic: str, msgtype: str, serialization_format: str) -> None:
        self.id = cid
        self.topic = topic
        self.msgtype = msgtype
        self.msgcount = 0
        self.ext = type("Ext", (), {"serialization_format": serialization_format})()


class StreamBag:
    """A bag read sequentially from its MCAP file, for a bag that was never closed (no ``metadata.yaml``,
    no MCAP summary: the recorder was killed). Everything up to the last complete record is read; a
    truncated tail is ignored. Offers what :func:`info` and :func:`read_series` use of a rosbags Reader.

    Raises
    ------
    BagError
        No ``.mcap`` file, or not MCAP.
    """

    ros_distro = None
    recovered = True

    def __init__(self, path: str | Path) -> None:
        p = Path(path)
        files = sorted(p.glob("*.mcap")) if p.is_dir() else [p]
        if not files or not all(f.is_file() for f in files):
            raise BagError(f"cannot read bag {path}: no metadata.yaml and no .mcap file")
        self.files = files
        self.connections: list[StreamConnection] = []
        self.message_count = 0
        self.start_time = 2**63 - 1
        self.end_time = 0
        for _conn, t, _ in self._read(None, count=True):
            self.message_count += 1
            self.start_time = min(self.start_time, t)
            self.end_time = max(self.end_time, t + 1)  # one past the last, as rosbags counts
        if not self.message_count:
            self.start_time = self.end_time = 0

    def _read(self, wanted: set[int] | None, count: bool = False) -> Any:
        from mcap.exceptions import McapError
        from mcap.records import Channel, Message, Schema
        from mcap.stream_reader import StreamReader

        by_id: dict[tuple[int, int], StreamConnection] = {}
        for fi, f in enumerate(self.files):
            schemas: dict[int, str] = {}
            with open(f, "rb") as fh:
                try:
                    for rec in StreamReader(fh, record_size_limit=2**31).records:
                        if isinstance(rec, Schema):
                            schemas[rec.id] = rec.name
                        elif isinstance(rec, Channel) and (fi, rec.id) not in by_id:
                            msgtype = schemas.get(rec.schema_id, "")
                            known = [c for c in self.connections if (c.topic, c.msgtype) == (rec.topic, msgtype)]
                            if not known:  # only on the first (counting) pass: the files do not change
                                known = [StreamConnection(len(self.connections) + 1, rec.topic, msgtype, rec.message_encoding)]
                                self.connections.append(known[0])
                            by_id[(fi, rec.id)] = known[0]
                        elif isinstance(rec, Message):
                            conn = by_id.get((fi, rec.channel_id))
                            if conn is None or (wanted is not None and conn.id not in wanted):
                                continue
                            if count:
                                conn.msgcount += 1
                            yield conn, rec.log_time, rec.data
                except (McapError, EOFError, ValueError, OSError, struct.error):
                    continue  # a truncated tail: everything before it has been read

    def messages(self, connections: Iterable[Any] | None = None) -> Any:
        """``(connection, log_time_ns, raw_cdr)`` of every message (of ``connections``) in file order."""
        wanted = None if connections is None else {c.id for c in connections}
        yield from self._read(wanted)

    def close(self) -> None:
        pass


def open_reader(path: str | Path) -> Any:
    """An open ``rosbags.rosbag2.Reader``, or a :class:`StreamBag` for a bag that was not closed.

    Raises
    ------
    BagError
        Not a readable bag.
    """
    require_rosbags()
    from rosbags.rosbag2 import Reader
    from rosbags.rosbag2.errors import ReaderError

    p = Path(path)
    try:
        reader = Reader(p)
        reader.open()
    except (ReaderError, FileNotFoundError) as exc:
        if (p.is_dir() and any(p.glob("*.mcap"))) or (p.is_file() and p.suffix == ".mcap"):
            return StreamBag(p)  # killed recorder: no metadata.yaml / summary; read the stream
        raise BagError(f"cannot read bag {path}: {exc}") from None
    return reader


def _human_size(nbytes: int) -> str:
    size = float(nbytes)
    for unit in ("B", "KiB", "MiB", "GiB"):
        if size < 1024 or unit == "GiB":
            return f"{size:.1f} {unit}"
        size /= 1024
    return f"{size:.1f} GiB"


def _time_line(ns: int) -> str:
    t = datetime.datetime.fromtimestamp(ns // 1_000_000_000)
    return f"{t.strftime('%b %e %Y %H:%M:%S')}.{ns % 1_000_000_000:09d} ({ns // 1_000_000_000}.{ns % 1_000_000_000:09d})"


def info(path: str | Path) -> str:
    """The ``ros2 bag info`` summary of a bag."""
    p = Path(path)
    reader = open_reader(p)
    try:
        meta: dict[str, Any] = {}
        if (p / "metadata.yaml").is_file():
            meta = (yaml.safe_load((p / "metadata.yaml").read_text()) or {}).get("rosbag2_bagfile_information", {})
        if getattr(reader, "recovered", False):
            meta = {"relative_file_paths": [f.name for f in reader.files], "storage_identifier": "mcap"}
        files = meta.get("relative_file_paths") or [p.name]
        size = sum(f.stat().st_size for f in p.rglob("*") if f.is_file()) if p.is_dir() else p.stat().st_size
        count = reader.message_count
        last = reader.end_time - 1  # rosbags' end_time and duration count one past the last message
        lines = [
            f"Files:             {files[0]}", *[f"                   {f}" for f in files[1:]],
            f"Bag size:          {_human_size(size)}",
            f"Storage id:        {meta.get('storage_identifier', p.suffix.lstrip('.'))}",
            f"ROS Distro:        {reader.ros_distro or 'unknown'}",
            f"Duration:          {(last - reader.start_time) / 1e9 if count else 0.0:.9f}s",
        ]
        if count:
            lines += [f"Start:             {_time_line(reader.start_time)}", f"End:               {_time_line(last)}"]
        lines.append(f"Messages:          {count}")
        if getattr(reader, "recovered", False):
            lines.append("Recovered:         yes: no metadata.yaml or MCAP summary (the recorder did not close the bag);"
                         " read sequentially up to the last complete chunk")
        conns = sorted(reader.connections, key=lambda c: c.topic)
        for i, c in enumerate(conns):
            fmt = getattr(c.ext, "serialization_format", "cdr")
            head = "Topic information: " if i == 0 else "                   "
            lines.append(f"{head}Topic: {c.topic} | Type: {c.msgtype} | Count: {c.msgcount} | Serialization Format: {fmt}")
        if not conns:
            lines.append("Topic information: ")
        return "\n".join(lines)
    finally:
        reader.close()


# ------------------------------------------------------------------ export

Series = dict[str, dict[int, Array]]


def find_namespace(topics: Mapping[str, str], namespace: str | None = None) -> str:
    """The namespace of the loop: the one (or ``namespace``) holding a JointState ``state`` topic.

    Raises
    ------
    BagError
        None, or several and no ``namespace`` given.
    """
    if namespace is not None:
        ns = "/" + namespace.strip("/") if namespace.strip("/") else ""
        if topics.get(f"{ns}/state") != JOINT_STATE:
            raise BagError(f"no {JOINT_STATE} topic {ns}/state in the bag")
        return ns
    found = sorted(name[: -len("/state")] for name, t in topics.items() if name.endswith("/state") and t == JOINT_STATE)
    if not found:
        raise BagError(f"no <namespace>/state topic of type {JOINT_STATE} in the bag: not a dobc_ros run")
    if len(found) > 1:
        raise BagError(f"several runs in the bag (namespaces {', '.join(n or '/' for n in found)}): give --namespace")
    return found[0]


def read_series(path: str | Path, namespace: str | None = None) -> tuple[Series, dict[str, list[str]]]:
    """The loop topics of a bag: ``{name: {stamp_ns: values}}`` (the last message per stamp) and their labels.

    Raises
    ------
    BagError
        Unreadable bag, no loop in it, or a topic whose labels change.
    """
    reader = open_reader(path)
    try:
        ns = find_namespace({c.topic: c.msgtype for c in reader.connections}, namespace)
        names = {f"{ns}/{t}": t for t in (*REQUIRED_TOPICS, REFERENCE_TOPIC)}
        conns = [c for c in reader.connections if c.topic in names and c.msgtype == JOINT_STATE]
        store = typestore()
        series: Series = {names[c.topic]: {} for c in conns}
        labels: dict[str, list[str]] = {}
        for conn, _, raw in reader.messages(connections=conns):
            topic = names[conn.topic]
            msg: Any = store.deserialize_cdr(raw, conn.msgtype)
            got = list(msg.name)
            if labels.setdefault(topic, got) != got:
                raise BagError(f"{conn.topic}: labels change from {labels[topic][:3]}... to {got[:3]}...")
            series[topic][stamp_to_ns(msg.header.stamp)] = np.asarray(msg.position, dtype=float)
    finally:
        reader.close()
    return series, labels


def loop_layout(state_names: list[str]) -> tuple[int, int]:
    """``(n, m)`` from the state labels ``x<i>_<j>``.

    Raises
    ------
    BagError
        Labels not of that form or not complete.
    """
    idx = [re.fullmatch(r"x(\d+)_(\d+)", s) for s in state_names]
    if not idx or not all(idx):
        raise BagError(f"state labels {state_names[:4]} are not x<i>_<j>")
    n = max(int(g.group(1)) for g in idx if g)
    m = max(int(g.group(2)) for g in idx if g)
    if state_names != state_labels(n, m):
        raise BagError(f"state labels {state_names[:4]}... are not those of n={n}, m={m}")
    return n, m


def pair_rows(series: Series, labels: Mapping[str, list[str]]) -> tuple[list[str], Array]:
    """The ``dobc-sim`` CSV rows of a run: one per state stamp that every required topic has.

    ``yd`` comes from ``reference`` (``yd0_j``) when it has the stamp, else is ``e + x1``.

    Raises
    ------
    BagError
        A required topic missing, labels not matching the state's ``n``, ``m``, or no complete sample.
    """
    from dobc_ros.core.simulate import csv_columns

    missing = [t for t in REQUIRED_TOPICS if not series.get(t)]
    if missing:
        raise BagError(f"the bag has no messages on: {', '.join(missing)}")
    n, m = loop_layout(labels["state"])
    expected = {"command": vector_labels("v", m), "applied_input": vector_labels("u", m),
                "virtual_control": vector_labels("ur", m), "disturbance_estimate": vector_labels("dhat", m),
                "tracking_error": tracking_error_labels(m), REFERENCE_TOPIC: reference_labels(n, m)}
    for topic, want in expected.items():
        if topic in labels and labels[topic] != want:
            raise BagError(f"{topic} labels {labels[topic][:4]}... do not match n={n}, m={m} ({want[:4]}...)")
    if labels["fuzzy_weights"][:1] != ["w_norm"]:
        raise BagError(f"fuzzy_weights labels start with {labels['fuzzy_weights'][:1]}, not w_norm")
    stamps = sorted(set.intersection(*(set(series[t]) for t in REQUIRED_TOPICS)))
    if not stamps:
        raise BagError("no state sample has a message on every loop topic")
    reference = series.get(REFERENCE_TOPIC, {})
    rows = []
    for s in stamps:
        x = series["state"][s]
        e = series["tracking_error"][s][:m]
        yd = reference[s][:m] if s in reference else e + x[:m]
        rows.append(np.concatenate(([s * 1e-9], x, yd, e, series["command"][s], series["applied_input"][s],
                                    series["virtual_control"][s], series["disturbance_estimate"][s],
                                    series["fuzzy_weights"][s][:1])))
    return csv_columns(n, m), np.array(rows)


def export_rows(path: str | Path, namespace: str | None = None) -> tuple[list[str], Array]:
    """:func:`pair_rows` of the bag at ``path``."""
    return pair_rows(*read_series(path, namespace))


def export(path: str | Path, output: str | Path, namespace: str | None = None) -> int:
    """Write the ``dobc-sim`` CSV of a bag; return the number of rows."""
    from dobc_ros.core.records import write_csv

    columns, data = export_rows(path, namespace)
    try:
        write_csv(output, columns, data)
    except OSError as exc:
        raise BagError(f"cannot write {output}: {exc.strerror}") from None
    return len(data)


# ------------------------------------------------------------------ plot

def saturation_limits(config: str | Path | None) -> tuple[Array, Array, str]:
    """``(lower, upper, source)``: the band from ``config``, else the schema's (the paper's) defaults."""
    from dobc_ros.core.config import SCHEMA, load_params_file
    from dobc_ros.core.errors import ConfigError

    if config is None:
        lower, upper, source = SCHEMA["saturation_lower"].default, SCHEMA["saturation_upper"].default, "the paper's defaults"
    else:
        try:
            params = load_params_file(config)
        except ConfigError as exc:
            raise ToolError(str(exc)) from None
        lower = params.get("saturation_lower", SCHEMA["saturation_lower"].default)
        upper = params.get("saturation_upper", SCHEMA["saturation_upper"].default)
        source = f"{config}"
    return np.asarray(lower, dtype=float), np.asarray(upper, dtype=float), source


def plot(path: str | Path, outdir: str | Path, config: str | Path | None = None, namespace: str | None = None,
         out: TextIO | None = None) -> list[Path]:
    """Figures 1-6 and ``metrics.md`` of a bag into ``outdir``; return the files written."""
    from dobc_ros.plots import metrics_markdown, run_metrics, write_figures

    columns, data = export_rows(path, namespace)
    lower, upper, source = saturation_limits(config)
    m = len([c for c in columns if c.startswith("u_")])
    if lower.size != m or upper.size != m:
        raise ToolError(f"saturation limits from {source} have {lower.size}/{upper.size} entries, the run has m={m}")
    print(f"saturation limits: lower {lower.tolist()}, upper {upper.tolist()} (from {source})", file=out or sys.stdout)
    try:
        paths = write_figures(columns, data, lower, upper, outdir, title=Path(path).name)
        if len(data) > 1:
            md = Path(outdir) / "metrics.md"
            md.write_text(metrics_markdown(run_metrics(columns, data, lower, upper)))
            paths.append(md)
    except OSError as exc:
        raise BagError(f"cannot write into {outdir}: {exc.strerror}") from None
    return paths
