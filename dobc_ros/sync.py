"""When a node computes, and with which samples: the loop's synchronisation, without ROS.

A node hands every sample it receives (a :class:`Sample`: stamp, values, receive time)
to its *strategy*, given at start, and computes when the strategy returns a
:class:`Joined` set of samples:

* :class:`LockstepJoin` (``time_mode: lockstep``): exact-stamp join. The trigger
  (the state x_k) and every other input stamped for sample k (``lag`` periods
  earlier: the observer's drive of k-1) must be in; a re-sent trigger that was
  answered returns :attr:`Outcome.ANSWER_AGAIN` (answer again, do not recompute),
  one still waiting for an input :attr:`Outcome.RESEND_PREVIOUS` (re-send the
  answer to k-1: a peer that joins it ``lag`` periods later may have lost it);
  stamps are classified by :func:`classify` (:class:`Stamp`), older samples are
  counted, samples that skip ahead refused.
* :class:`RealtimeJoin` (``time_mode: realtime``): the newest sample per input, each
  checked by :func:`realtime_refusal`. With ``realtime_trigger: sample`` it joins as
  soon as the inputs stamped like the newest trigger are in, unless an input it
  waits for is stale (older than ``stale_after_periods`` periods: it goes ahead at
  once), skips a trigger more than ``backlog_periods`` old (a backlog), and its
  watchdog :meth:`RealtimeJoin.tick` forces a join half a period after the trigger
  arrived. With ``timer`` every tick joins the newest samples.

:class:`PlantLockstep` and :class:`PlantRealtime` are the plant's side (it owns the
clock: it steps on the command of its current sample, or on its own timer).
Nothing here reads a clock: the time comes in as :class:`Now`, so a test drives the
rules with a fake clock and synthetic stamps. Nothing here knows where a sample came
from (a dobc topic, a robot's ``/joint_states``, a wait set): the node converts.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from enum import Enum
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

#: a sample whose trigger is more than this many periods old when handled is skipped (real time, sample trigger)
BACKLOG_PERIODS = 2
#: a real-time stamp may lie at most this many periods ahead of the receiver's clock
FUTURE_PERIODS = 5
#: s of wall time without the current command before the plant re-sends its state (lockstep)
RESEND_AFTER = 0.25
#: s to wait after the plant's peers are matched, before x_0: graph discovery precedes endpoint matching
START_SETTLE = 1.0
#: periods one late real-time tick of the plant may advance at most
MAX_CATCH_UP = 1000


class Stamp(Enum):
    """A lockstep stamp against the last one: the next sample, a re-send, an older one, or one that skips ahead."""

    NEW = "new"
    REPEAT = "repeat"
    OLD = "old"
    AHEAD = "ahead"


class Outcome(Enum):
    """What a strategy asks of the node besides a join."""

    #: a re-sent trigger already answered: publish the same answer again, do not recompute
    ANSWER_AGAIN = "answer again"
    #: lockstep: a re-sent trigger not answered yet (an input of its sample is missing): publish the answer to the
    #: previous sample again, since a peer that joins it with a lag (the observer: the drive of k-1) may have lost
    #: it and waits as this node does; the plant's re-send of x_k repairs a lost state, command or answer to x_k,
    #: this repairs a lost drive
    RESEND_PREVIOUS = "re-send previous"
    #: real time: the trigger (the state) is older than ``stale_after_periods`` periods
    TRIGGER_STALE = "trigger stale"


@dataclass(frozen=True, slots=True)
class Now:
    """The clocks' readings at one moment: steady [s], ROS time [ns] (sim or system), wall (epoch) [s]."""

    mono: float
    ros_ns: int = 0
    wall: float = 0.0


@dataclass(frozen=True, slots=True)
class Sample:
    """One received sample: its stamp [ns], its values (shape (k,) or (n+1, m)), when it arrived (steady [s])."""

    stamp_ns: int
    values: NDArray[np.float64]
    received: float = 0.0


@dataclass(frozen=True)
class Input:
    """A node's input besides its trigger.

    ``lag``: lockstep joins the trigger of sample k with this input's sample k - lag (not needed at the
    first sample). Real time: ``wait`` for the sample stamped like the trigger (unless stale), ``hold`` a
    stale sample (use the newest anyway) rather than drop it, ``required`` to exist before any join;
    ``age_name`` is the watchdog's name for it (``age_<name>_ms`` on /diagnostics), None: not watched.
    """

    topic: str
    lag: int = 0
    wait: bool = True
    hold: bool = False
    required: bool = True
    age_name: str | None = None


@dataclass(frozen=True, slots=True)
class Joined:
    """The samples to compute sample ``stamp_ns`` from: ``inputs[topic]`` is None when missing or dropped as stale;
    ``stale`` names the inputs that are stale or missing (real time); ``first``: no sample was answered before."""

    stamp_ns: int
    trigger: Sample
    inputs: Mapping[str, Sample | None]
    stale: tuple[str, ...] = ()
    first: bool = False


class Counters(Protocol):
    """Where refused and accepted samples are counted (the node's diagnostics)."""

    def accept(self, topic: str) -> None: ...

    def reject(self, topic: str, why: str) -> None: ...

    def count_old(self, topic: str) -> None: ...


def classify(stamp: int, last: int | None, period_ns: int) -> Stamp:
    """Lockstep: ``stamp`` against ``last``: NEW (first, or exactly one period later), REPEAT, OLD or AHEAD."""
    if last is None or stamp == last + period_ns:
        return Stamp.NEW
    if stamp == last:
        return Stamp.REPEAT
    return Stamp.OLD if stamp < last else Stamp.AHEAD


def realtime_refusal(stamp: int, newest: int | None, now_ns: int, period_ns: int,
                     known: Iterable[int] | None = None) -> str | None:
    """Real time: why ``stamp`` is refused (``<cause>: <detail>``), or None.

    It must advance past ``newest``, lie at most :data:`FUTURE_PERIODS` periods ahead of ``now_ns`` and,
    with ``known``, be one of those stamps (the plant: a command answers a recent state sample).
    """
    if newest is not None and stamp <= newest:
        return f"stamp {'repeats' if stamp == newest else 'goes backwards'}: {stamp} ns, newest {newest} ns"
    if stamp > now_ns + FUTURE_PERIODS * period_ns:
        return f"stamp from the future: {stamp} ns is {(stamp - now_ns) * 1e-6:.3f} ms ahead of now"
    if known is not None and stamp not in known:
        return f"stamp matches no recent state sample: {stamp} ns"
    return None


class BoundedStore(dict[int, Sample]):
    """Samples by stamp, at most ``capacity``: beyond it the older half is dropped (a lost peer cannot grow it)."""

    def __init__(self, capacity: int = 64) -> None:
        super().__init__()
        self.capacity = capacity

    def put(self, sample: Sample) -> None:
        self[sample.stamp_ns] = sample
        if len(self) > self.capacity:
            self.drop_through(sorted(self)[self.capacity // 2 - 1])

    def drop_through(self, stamp: int) -> None:
        """Forget every sample stamped ``stamp`` or earlier."""
        for key in [k for k in self if k <= stamp]:
            del self[key]


# ---------------------------------------------------------------------------- watchdog and timing

class Ages(dict[str, float]):
    """Input ages [s] by name, with the largest seen, and :attr:`stale_since`: the wall time [s] of the check
    that first found an input older than ``limit()`` (until it is fresh again); :attr:`stale_seen` keeps that
    age and the time since the previous check of it: the watchdog acted at its first chance when
    ``age - limit <= gap``."""

    def __init__(self, limit: Callable[[], float] = lambda: float("inf")) -> None:
        super().__init__()
        self.limit = limit
        self.largest: dict[str, float] = {}
        self.stale_since: dict[str, float] = {}
        self.stale_seen: dict[str, tuple[float, float]] = {}
        self._checked: dict[str, float] = {}

    def observe(self, name: str, age: float, now: Now) -> None:
        """Record the age of ``name`` as checked at ``now``."""
        self[name] = age
        self.largest[name] = max(age, self.largest.get(name, -1.0))
        if age > self.limit():
            if name not in self.stale_since:
                self.stale_since[name] = now.wall
                self.stale_seen[name] = (age, now.mono - self._checked.get(name, -float("inf")))
        else:
            self.stale_since.pop(name, None)
            self.stale_seen.pop(name, None)
        self._checked[name] = now.mono


class RingBuffer:
    """The newest ``capacity`` floats in one preallocated array (a window of a loop's timings).

    ``append`` writes in place (no allocation per tick); :meth:`values` is a view of the stored values, in no
    particular order, for order-free statistics (percentiles, max). A ``deque`` must first be copied into an
    array for them: the plant's latency statistics over 20 000 entries took 0.62 ms that way against 0.22 ms
    with this, in the 1 Hz /diagnostics callback that in the composed layout holds the one executor thread
    (docs/PERFORMANCE.md, "A quiet hour on the second host")."""

    def __init__(self, capacity: int) -> None:
        if capacity < 1:
            raise ValueError(f"capacity must be >= 1, got {capacity}")
        self._data = np.empty(int(capacity))
        self._count = 0
        self._next = 0

    def append(self, value: float) -> None:
        """Store ``value``, replacing the oldest once full."""
        self._data[self._next] = value
        self._next = (self._next + 1) % self._data.size
        if self._count < self._data.size:
            self._count += 1

    def __len__(self) -> int:
        return self._count

    def __getitem__(self, index: int) -> float:
        """The ``index``-th oldest stored value (``-1``: the newest)."""
        if index < 0:
            index += self._count
        if not 0 <= index < self._count:
            raise IndexError("RingBuffer index out of range")
        return float(self._data[(self._next - self._count + index) % self._data.size])

    def values(self) -> NDArray[np.float64]:
        """The stored values, a view (not in time order), shape (len(self),)."""
        return self._data[: self._count]


class LoopTiming:
    """Period jitter, deadline misses and input ages of a loop; :meth:`tick` once per period (a timer loop)
    or per computed sample (a sample-driven one: then jitter and misses are those of the samples' arrival)."""

    def __init__(self, period: float, limit: Callable[[], float] = lambda: float("inf"), window: int = 5000) -> None:
        self.period = period
        self.ticks = 0
        self.misses = 0
        self._last: float | None = None
        self.jitter = RingBuffer(window)
        self.ages = Ages(limit)

    def tick(self, now: float) -> None:
        """One period (or sample) handled at steady time ``now`` [s]."""
        if self._last is not None:
            dt = now - self._last
            self.jitter.append(dt - self.period)
            if dt > 1.5 * self.period:
                self.misses += int(round(dt / self.period)) - 1
        self._last = now
        self.ticks += 1

    def summary(self) -> dict[str, str]:
        """The /diagnostics values: ticks, misses, jitter p50/p99/max [us], ages and stale marks [ms]."""
        out = {"ticks": str(self.ticks), "deadline_misses": str(self.misses)}
        if len(self.jitter):
            a = np.abs(self.jitter.values())
            p50, p99 = np.percentile(a, (50, 99))
            out.update(jitter_p50_us=f"{1e6 * p50:.1f}", jitter_p99_us=f"{1e6 * p99:.1f}", jitter_max_us=f"{1e6 * a.max():.1f}")
        ages = self.ages
        out.update({f"age_{name}_ms": f"{1e3 * age:.3f}" for name, age in ages.items()})
        out.update({f"age_max_{name}_ms": f"{1e3 * age:.3f}" for name, age in ages.largest.items()})
        for name in ages:
            since = ages.stale_since.get(name)
            out[f"stale_since_{name}"] = f"{since:.6f}" if since is not None else "-"
            seen = ages.stale_seen.get(name)
            if seen is not None:
                out[f"stale_age_{name}_ms"] = f"{1e3 * seen[0]:.3f}"
                out[f"stale_check_gap_{name}_ms"] = f"{1e3 * seen[1]:.3f}"
        return out


# ---------------------------------------------------------------------------- the joins

@dataclass
class _JoinBase:
    """What both joins share: the period, the trigger and the inputs, the counters, inputs switched off."""

    period_ns: int
    trigger: str
    inputs: Sequence[Input]
    counters: Counters
    unused: set[str] = field(default_factory=set)
    last: int | None = None  # the last answered stamp

    def use(self, topic: str, used: bool) -> None:
        """Switch an input on or off (off: never waited for, never given; e.g. D̂ when the law ignores it)."""
        (self.unused.discard if used else self.unused.add)(topic)

    def answered(self, stamp_ns: int) -> None:
        """The node computed and published the answer to ``stamp_ns``."""
        self.last = stamp_ns

    def _used(self) -> list[Input]:
        return [i for i in self.inputs if i.topic not in self.unused]


@dataclass
class LockstepJoin(_JoinBase):
    """Exact-stamp join of lockstep (see the module docstring); stores bounded by ``capacity`` samples per input."""

    capacity: int = 64
    uses_timer = False
    pending: Sample | None = None
    stores: dict[str, BoundedStore] = field(default_factory=dict)

    def offer(self, topic: str, sample: Sample, now: Now) -> Joined | Outcome | None:
        """Take one sample; returns the join it completes, :attr:`Outcome.ANSWER_AGAIN`, or None."""
        s = sample.stamp_ns
        newest = self.pending.stamp_ns if self.pending is not None else self.last
        if topic == self.trigger:
            kind = classify(s, newest, self.period_ns)
            if kind is Stamp.NEW:
                self.pending = sample
            elif kind is Stamp.REPEAT:
                self.counters.accept(topic)
                if self.pending is None:
                    return Outcome.ANSWER_AGAIN
                return Outcome.RESEND_PREVIOUS if self.last is not None else None
        # another input: the samples of sample k (or of k - lag) arrive from the last answered stamp to one period after it
        elif self.last is None or self.last <= s <= self.last + self.period_ns:
            kind = Stamp.NEW
            self.stores.setdefault(topic, BoundedStore(self.capacity)).put(sample)
        else:
            kind = Stamp.OLD if s < self.last else Stamp.AHEAD
        if kind is Stamp.OLD:
            self.counters.count_old(topic)
            return None
        if kind is Stamp.AHEAD:
            expected = self.period_ns + ((newest if topic == self.trigger else self.last) or 0)
            self.counters.reject(topic, f"stamp skips ahead: {s} ns, expected {expected} ns")
            return None
        self.counters.accept(topic)
        return self._join()

    def tick(self, now: Now) -> Joined | Outcome | None:
        """Lockstep has no timer: nothing to do."""
        return None

    def _join(self) -> Joined | None:
        if self.pending is None:
            return None
        s, first = self.pending.stamp_ns, self.last is None
        got: dict[str, Sample | None] = {}
        for inp in self._used():
            if inp.lag and first:
                got[inp.topic] = None  # the first sample has no previous one
                continue
            store = self.stores.get(inp.topic)
            got[inp.topic] = store.get(s - inp.lag * self.period_ns) if store is not None else None
            if got[inp.topic] is None:
                return None  # wait for it
        for inp in self.inputs:
            if inp.topic in self.stores:
                self.stores[inp.topic].drop_through(s - inp.lag * self.period_ns)
        trigger, self.pending = self.pending, None
        return Joined(s, trigger, got, first=first)


@dataclass
class RealtimeJoin(_JoinBase):
    """Newest-sample join of real time (see the module docstring).

    ``stale_limit()`` is read at every check (``stale_after_periods`` may change during a run);
    ``on_sample``: ``realtime_trigger: sample`` (else ``timer``); ``backlog_periods``: skip older
    triggers (None: never); ``timing``: the loop record ticked per period or per joined sample.
    """

    stale_limit: Callable[[], float] = lambda: float("inf")
    on_sample: bool = True
    backlog_periods: int | None = None
    timing: LoopTiming | None = None
    uses_timer = True
    latest: dict[str, Sample] = field(default_factory=dict)
    skipped: int = 0

    def offer(self, topic: str, sample: Sample, now: Now) -> Joined | Outcome | None:
        """Take one sample (refused unless its stamp advances, see :func:`realtime_refusal`); with the sample
        trigger, returns the join it completes."""
        prev = self.latest.get(topic)
        why = realtime_refusal(sample.stamp_ns, prev.stamp_ns if prev else None, now.ros_ns, self.period_ns)
        if why is not None:
            self.counters.reject(topic, why)
            return None
        self.counters.accept(topic)
        self.latest[topic] = sample
        return self._join(now, force=False) if self.on_sample else None

    def tick(self, now: Now) -> Joined | Outcome | None:
        """The steady-clock timer: the loop itself (``timer``) or the watchdog (``sample``): record the ages,
        report a stale trigger, or join (forced with ``timer`` or half a period after the trigger arrived)."""
        if not self.on_sample and self.timing is not None:
            self.timing.tick(now.mono)
        for inp in [Input(self.trigger, age_name="state"), *self.inputs]:
            got = self.latest.get(inp.topic)
            if got is not None and inp.age_name is not None and self.timing is not None:
                self.timing.ages.observe(inp.age_name, now.mono - got.received, now)
        st = self.latest.get(self.trigger)
        if st is None:
            return None
        age = now.mono - st.received
        if age > self.stale_limit():
            return Outcome.TRIGGER_STALE
        return self._join(now, force=not self.on_sample or age > 0.5 * self.period_ns * 1e-9)

    def diagnostics(self) -> dict[str, str]:
        """``late_samples_skipped`` when backlog skipping is on."""
        return {"late_samples_skipped": str(self.skipped)} if self.backlog_periods is not None and self.on_sample else {}

    def _join(self, now: Now, force: bool) -> Joined | None:
        st = self.latest.get(self.trigger)
        used = self._used()
        if st is None or (self.last is not None and st.stamp_ns <= self.last):
            return None  # nothing new
        if any(i.required and i.topic not in self.latest for i in used):
            return None
        if (not force and self.backlog_periods is not None
                and now.ros_ns - st.stamp_ns > self.backlog_periods * self.period_ns):
            self.skipped += 1
            return None
        limit = self.stale_limit()
        got: dict[str, Sample | None] = {}
        stale: list[str] = []
        for inp in used:
            s = self.latest.get(inp.topic)
            fresh = s is not None and now.mono - s.received <= limit
            if fresh and not force and inp.wait and s is not None and s.stamp_ns < st.stamp_ns:
                return None  # wait for this sample's input
            got[inp.topic] = s if fresh or inp.hold else None
            if not fresh:
                stale.append(inp.topic)
        if self.on_sample and self.timing is not None:
            self.timing.tick(now.mono)
        return Joined(st.stamp_ns, st, got, tuple(stale), first=self.last is None)


# ---------------------------------------------------------------------------- the plant's side

@dataclass
class StartGate:
    """The plant starts once its peers have been matched for ``settle`` seconds (from the first match)."""

    settle: float = START_SETTLE
    since: float | None = None
    started: bool = False

    def ready(self, matched: bool, now: float) -> bool:
        """True once (the call that starts); False before and after."""
        if self.started or not matched:
            return False
        self.since = now if self.since is None else self.since
        self.started = now - self.since >= self.settle
        return self.started


@dataclass
class PlantLockstep:
    """Lockstep plant: step on the command stamped with the current sample; re-send after ``resend_after`` s."""

    counters: Counters
    resend_after: float = RESEND_AFTER
    last_sent: float = 0.0

    def offer(self, sample: Sample, current_ns: int, started: bool) -> bool:
        """Whether the node steps with ``sample`` now (older commands are counted, newer ones refused)."""
        if not started or sample.stamp_ns < current_ns:
            self.counters.count_old("command")
            return False
        if sample.stamp_ns > current_ns:
            self.counters.reject("command", f"stamp from the future: {sample.stamp_ns} ns > current sample {current_ns} ns")
            return False
        self.counters.accept("command")
        return True

    def sending(self, stamp_ns: int, now: float) -> None:
        """The state stamped ``stamp_ns`` is about to go out (lockstep needs only :meth:`sent`)."""

    def sent(self, now: float) -> None:
        """The current state went out at steady time ``now`` [s]: the re-send delay starts."""
        self.last_sent = now

    def resend_due(self, now: float) -> bool:
        """No command for the current sample within ``resend_after`` seconds of sending it."""
        return now - self.last_sent > self.resend_after


@dataclass
class PlantRealtime:
    """Real-time plant: the newest command answering a recent state sample; zero input when it is stale.

    ``sent`` keeps the send time of the last (at most 1000) state samples: a command must answer one of
    them, and the sense-to-actuate latency is measured from it.
    """

    counters: Counters
    period_ns: int
    timing: LoopTiming
    stale_limit: Callable[[], float] = lambda: float("inf")
    sent_at: dict[int, float] = field(default_factory=dict)
    command: Sample | None = None
    latency: RingBuffer = field(default_factory=lambda: RingBuffer(20000))
    early_ticks: int = 0

    def sent(self, now: float) -> None:
        """Real time never re-sends: nothing to do."""

    def sending(self, stamp_ns: int, now: float) -> None:
        """The state stamped ``stamp_ns`` goes out at steady time ``now`` [s] (the latency is measured from it)."""
        self.sent_at[stamp_ns] = now
        if len(self.sent_at) > 1000:
            for key in sorted(self.sent_at)[:500]:
                del self.sent_at[key]

    def offer(self, sample: Sample, now: Now) -> bool:
        """Keep ``sample`` as the command in use if it answers a recent state newer than the current command's."""
        why = realtime_refusal(sample.stamp_ns, self.command.stamp_ns if self.command else None, now.ros_ns,
                               self.period_ns, known=self.sent_at)
        if why is not None:
            self.counters.reject("command", why)
            return False
        self.counters.accept("command")
        self.latency.append(sample.received - self.sent_at[sample.stamp_ns])
        self.command = sample
        return True

    def periods_due(self, elapsed: float, k: int) -> int:
        """Periods to advance at a tick ``elapsed`` s after t0 with the plant at sample ``k``: 0 for an early
        tick (counted: advancing on it would stamp samples ahead of the wall clock), at most :data:`MAX_CATCH_UP`."""
        due = int(elapsed / (self.period_ns * 1e-9))
        if due <= k:
            self.early_ticks += 1
            return 0
        return min(due - k, MAX_CATCH_UP)

    def diagnostics(self) -> dict[str, str]:
        """The early ticks held and the sense-to-actuate latency (state sent -> command received) p50/p99/max [ms]."""
        out = {"early_ticks": str(self.early_ticks)} if self.early_ticks else {}
        if len(self.latency):
            lat = self.latency.values()
            p50, p99 = np.percentile(lat, (50, 99))
            out.update(latency_p50_ms=f"{1e3 * p50:.3f}", latency_p99_ms=f"{1e3 * p99:.3f}",
                       latency_max_ms=f"{1e3 * lat.max():.3f}")
        return out

    def input_for(self, now: Now) -> Sample | None:
        """The command to apply at this tick (ticks the timing, records its age), None when missing or stale."""
        self.timing.tick(now.mono)
        cmd = self.command
        age = now.mono - cmd.received if cmd is not None else float("inf")
        self.timing.ages.observe("command", age if cmd is not None else -1.0, now)
        return cmd if cmd is not None and age <= self.stale_limit() else None
