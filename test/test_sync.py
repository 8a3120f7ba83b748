"""The README's "Time" rules, driven in-process with a fake clock and synthetic stamps (no ROS).

Each test plays the part of the messages a node receives and of its timers, calling the strategy the way
ros2_controllers' tests call ``update(time, period)``, and checks what the node is told to do.
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from dobc_ros.core.build import build_controller
from dobc_ros.core.config import defaults
from dobc_ros.messages import MessageError, from_msg
from dobc_ros.sync import (
    MAX_CATCH_UP,
    BoundedStore,
    Input,
    Joined,
    LockstepJoin,
    LoopTiming,
    Now,
    Outcome,
    PlantLockstep,
    PlantRealtime,
    RealtimeJoin,
    RingBuffer,
    Sample,
    Stamp,
    StartGate,
    classify,
)

T_NS = 10_000_000  # 100 Hz
T = T_NS * 1e-9
STATE, REF, DHAT, DRIVE = "state", "reference", "disturbance_estimate", "virtual_control"
CONTROLLER_INPUTS = (Input(REF, hold=True, age_name="reference"), Input(DHAT, required=False, age_name="dhat"))


class Counts:
    """Records what a strategy counts (the node's /diagnostics counters)."""

    def __init__(self) -> None:
        self.accepted: list[str] = []
        self.rejected: list[tuple[str, str]] = []
        self.old: list[str] = []

    def accept(self, topic: str) -> None:
        self.accepted.append(topic)

    def reject(self, topic: str, why: str) -> None:
        self.rejected.append((topic, why))

    def count_old(self, topic: str) -> None:
        self.old.append(topic)


def sample(k: int, value: float = 0.0, received: float = 0.0, t0: int = 0) -> Sample:
    return Sample(t0 + k * T_NS, np.array([value]), received)


def lockstep_controller(counts: Counts) -> LockstepJoin:
    return LockstepJoin(T_NS, STATE, CONTROLLER_INPUTS, counts)


def realtime_controller(counts: Counts, on_sample: bool = True, stale_periods: int = 5) -> RealtimeJoin:
    return RealtimeJoin(T_NS, STATE, CONTROLLER_INPUTS, counts, stale_limit=lambda: stale_periods * T,
                        on_sample=on_sample, backlog_periods=2, timing=LoopTiming(T, lambda: stale_periods * T))


NOW = Now(0.0)


# ----------------------------------------------------------------------------- lockstep

@pytest.mark.parametrize(("stamp", "last", "kind"), [
    (0, None, Stamp.NEW), (5 * T_NS, 4 * T_NS, Stamp.NEW), (4 * T_NS, 4 * T_NS, Stamp.REPEAT),
    (3 * T_NS, 4 * T_NS, Stamp.OLD), (6 * T_NS, 4 * T_NS, Stamp.AHEAD), (4 * T_NS + 1, 4 * T_NS, Stamp.AHEAD),
])
def test_lockstep_stamp_classification(stamp, last, kind):
    assert classify(stamp, last, T_NS) is kind


@pytest.mark.parametrize("order", [(STATE, REF, DHAT), (DHAT, REF, STATE), (REF, STATE, DHAT)])
def test_lockstep_joins_only_when_every_input_of_the_sample_is_in(order):
    join = lockstep_controller(Counts())
    values = {STATE: 1.0, REF: 2.0, DHAT: 3.0}
    outs = [join.offer(topic, sample(0, values[topic]), NOW) for topic in order]
    assert outs[:2] == [None, None]
    out = outs[2]
    assert isinstance(out, Joined) and out.stamp_ns == 0 and out.first
    assert out.trigger.values[0] == 1.0 and out.inputs[REF].values[0] == 2.0 and out.inputs[DHAT].values[0] == 3.0


def test_lockstep_never_joins_inputs_of_different_samples():
    join = lockstep_controller(Counts())
    for topic in (STATE, REF, DHAT):
        join.offer(topic, sample(0), NOW)
    join.answered(0)
    assert join.offer(STATE, sample(1), NOW) is None
    assert join.offer(REF, sample(1), NOW) is None
    assert join.offer(DHAT, sample(0), NOW) is None  # D̂ of the previous sample: not this one's
    out = join.offer(DHAT, sample(1, 7.0), NOW)
    assert isinstance(out, Joined) and out.stamp_ns == T_NS and out.inputs[DHAT].values[0] == 7.0 and not out.first


def test_resent_state_is_answered_again_without_recomputing():
    counts = Counts()
    join = lockstep_controller(counts)
    for topic in (STATE, REF, DHAT):
        out = join.offer(topic, sample(0), NOW)
    assert isinstance(out, Joined)
    join.answered(0)
    # the plant re-sends x_0 (its command was lost); the reference and observer answer again too
    assert join.offer(STATE, sample(0), NOW) is Outcome.ANSWER_AGAIN
    assert join.offer(REF, sample(0), NOW) is None
    assert join.offer(DHAT, sample(0), NOW) is None
    assert counts.rejected == [] and counts.old == []


def test_resent_state_while_waiting_asks_for_the_previous_answer_again():
    counts = Counts()
    join = lockstep_controller(counts)
    assert join.offer(STATE, sample(0), NOW) is None
    assert join.offer(STATE, sample(0), NOW) is None  # x_0 re-sent while waiting: no previous answer to re-send
    for topic in (REF, DHAT):
        join.offer(topic, sample(0), NOW)
    join.answered(0)
    join.offer(STATE, sample(1), NOW)  # waits for y_d(t_1) and D̂_1
    # no answer to x_1 yet: re-send the answer to x_0 (its drive may be what the observer lost)
    assert join.offer(STATE, sample(1), NOW) is Outcome.RESEND_PREVIOUS
    assert counts.rejected == [] and counts.old == []


def test_unanswered_join_is_computed_again_on_the_resend():
    """A step whose output was not published (e.g. non-finite) is not marked answered: the re-sent sample
    and its re-sent inputs join again."""
    join = lockstep_controller(Counts())
    for topic in (STATE, REF, DHAT):
        out = join.offer(topic, sample(0), NOW)
    assert isinstance(out, Joined)
    for topic in (STATE, REF):
        assert join.offer(topic, sample(0), NOW) is None
    assert isinstance(join.offer(DHAT, sample(0), NOW), Joined)


def test_observer_drive_arriving_before_its_state_is_kept():
    counts = Counts()
    join = LockstepJoin(T_NS, STATE, [Input(DRIVE, lag=1)], counts)
    first = join.offer(STATE, sample(0, 0.5), NOW)
    assert isinstance(first, Joined) and first.first and first.inputs[DRIVE] is None  # x_0: no drive needed
    join.answered(0)
    assert join.offer(DRIVE, sample(0, 10.0), NOW) is None  # u_r,0
    assert join.offer(DRIVE, sample(1, 11.0), NOW) is None  # u_r,1 comes before x_1 (a faster controller)
    out = join.offer(STATE, sample(1), NOW)
    assert isinstance(out, Joined) and out.inputs[DRIVE].values[0] == 10.0  # x_1 moves with u_r,0
    join.answered(T_NS)
    out = join.offer(STATE, sample(2), NOW)  # u_r,1 is in already: x_2 goes at once
    assert isinstance(out, Joined) and out.stamp_ns == 2 * T_NS and out.inputs[DRIVE].values[0] == 11.0
    assert counts.rejected == []


def test_observer_waits_for_the_previous_drive():
    join = LockstepJoin(T_NS, STATE, [Input(DRIVE, lag=1)], Counts())
    join.offer(STATE, sample(0), NOW)
    join.answered(0)
    assert join.offer(STATE, sample(1), NOW) is None
    out = join.offer(DRIVE, sample(0, 4.0), NOW)
    assert isinstance(out, Joined) and out.stamp_ns == T_NS and out.inputs[DRIVE].values[0] == 4.0


def test_lockstep_skipping_stamp_is_refused_and_counted_and_the_loop_goes_on():
    counts = Counts()
    join = lockstep_controller(counts)
    for topic in (STATE, REF, DHAT):
        join.offer(topic, sample(0), NOW)
    join.answered(0)
    assert join.offer(STATE, sample(3), NOW) is None  # skips samples 1 and 2
    assert join.offer(REF, sample(5), NOW) is None
    assert [(t, why.split(":")[0]) for t, why in counts.rejected] == [(STATE, "stamp skips ahead"), (REF, "stamp skips ahead")]
    for topic in (STATE, REF):
        assert join.offer(topic, sample(1), NOW) is None
    assert isinstance(join.offer(DHAT, sample(1), NOW), Joined)  # the loop continues with sample 1


def test_lockstep_malformed_message_is_refused_with_its_cause_and_the_loop_goes_on():
    counts = Counts()
    join = lockstep_controller(counts)
    bad = SimpleNamespace(header=SimpleNamespace(stamp=SimpleNamespace(sec=0, nanosec=1_500_000_000)),
                          name=["x1_1"], position=[0.0])
    with pytest.raises(MessageError, match="^malformed stamp"):
        from_msg(bad, ["x1_1"])
    nan = SimpleNamespace(header=SimpleNamespace(stamp=SimpleNamespace(sec=0, nanosec=0)), name=["x1_1"], position=[float("nan")])
    with pytest.raises(MessageError, match="^non-finite value"):
        from_msg(nan, ["x1_1"])
    good = SimpleNamespace(header=SimpleNamespace(stamp=SimpleNamespace(sec=0, nanosec=0)), name=["x1_1"], position=[0.25])
    stamp, values = from_msg(good, ["x1_1"])
    for topic in (STATE, REF, DHAT):
        out = join.offer(topic, Sample(stamp, values), NOW)
    assert isinstance(out, Joined) and out.trigger.values[0] == 0.25


def test_lockstep_older_sample_is_counted_quietly():
    counts = Counts()
    join = lockstep_controller(counts)
    for k in (0, 1):
        for topic in (STATE, REF, DHAT):
            join.offer(topic, sample(k), NOW)
        join.answered(k * T_NS)
    assert join.offer(STATE, sample(0), NOW) is None and join.offer(REF, sample(0), NOW) is None
    assert counts.old == [STATE, REF] and counts.rejected == []


def test_lockstep_store_is_bounded():
    store = BoundedStore(capacity=8)
    for k in range(100):
        store.put(sample(k))
    assert len(store) <= 8 and max(store) == 99 * T_NS
    store.drop_through(97 * T_NS)
    assert sorted(store) == [98 * T_NS, 99 * T_NS]


def test_computed_torque_controller_does_not_wait_for_dhat():
    values = defaults() | {"scheme": "computed_torque"}
    ctrl = build_controller(values)
    assert not ctrl.observer_active and build_controller(defaults()).observer_active
    join = lockstep_controller(Counts())
    join.use(DHAT, ctrl.observer_active)
    join.offer(STATE, sample(0), NOW)
    out = join.offer(REF, sample(0), NOW)
    assert isinstance(out, Joined) and DHAT not in out.inputs
    rt = realtime_controller(Counts())
    rt.use(DHAT, ctrl.observer_active)
    rt.offer(DHAT, Sample(0, np.zeros(1), 0.0), Now(0.0, 0))  # a fresh D̂ of an older sample
    rt.offer(REF, Sample(T_NS, np.zeros(1), 0.001), Now(0.001, T_NS))
    out = rt.offer(STATE, Sample(T_NS, np.zeros(1), 0.002), Now(0.002, T_NS))
    assert isinstance(out, Joined) and DHAT not in out.inputs and out.stale == ()


# ----------------------------------------------------------------------------- real time

def test_realtime_stamps_must_advance_and_not_lie_in_the_future():
    counts = Counts()
    join = realtime_controller(counts)
    now = Now(1.0, 100 * T_NS)
    join.offer(REF, Sample(90 * T_NS, np.zeros(1), 1.0), now)
    join.offer(REF, Sample(90 * T_NS, np.zeros(1), 1.0), now)
    join.offer(REF, Sample(80 * T_NS, np.zeros(1), 1.0), now)
    join.offer(REF, Sample(106 * T_NS, np.zeros(1), 1.0), now)  # 6 periods ahead of the clock
    join.offer(REF, Sample(105 * T_NS, np.zeros(1), 1.0), now)  # 5: accepted
    assert [why.split(":")[0] for _, why in counts.rejected] == ["stamp repeats", "stamp goes backwards", "stamp from the future"]
    assert counts.accepted == [REF, REF]


def test_realtime_sample_trigger_computes_once_the_inputs_of_the_sample_are_in():
    join = realtime_controller(Counts())
    s = 100 * T_NS
    assert join.offer(DHAT, Sample(s - T_NS, np.ones(1), 0.99), Now(0.99, s - T_NS)) is None  # D̂_{k-1}
    assert join.offer(STATE, Sample(s, np.ones(1), 1.0), Now(1.0, s)) is None  # no reference yet
    assert join.offer(REF, Sample(s, np.ones(1), 1.0001), Now(1.0001, s)) is None  # D̂ is fresh: wait for D̂_k
    out = join.offer(DHAT, Sample(s, 2 * np.ones(1), 1.0003), Now(1.0003, s))
    assert isinstance(out, Joined) and out.inputs[DHAT].values[0] == 2.0 and out.stale == ()


def test_watchdog_forces_the_sample_half_a_period_after_the_state():
    join = realtime_controller(Counts())
    s = 100 * T_NS
    join.offer(DHAT, Sample(s - T_NS, np.full(1, 3.0), 0.995), Now(0.995, s - T_NS))
    join.offer(REF, Sample(s, np.ones(1), 1.0), Now(1.0, s))
    assert join.offer(STATE, Sample(s, np.ones(1), 1.0), Now(1.0, s)) is None  # waits for D̂_k
    assert join.tick(Now(1.0 + 0.4 * T, s)) is None
    out = join.tick(Now(1.0 + 0.6 * T, s))
    assert isinstance(out, Joined) and out.stamp_ns == s and out.inputs[DHAT].values[0] == 3.0
    join.answered(s)
    assert join.tick(Now(1.0 + 0.9 * T, s)) is None  # computed once


def test_dead_observer_costs_no_latency():
    join = realtime_controller(Counts(), stale_periods=5)
    join.offer(DHAT, Sample(0, np.ones(1), 0.0), Now(0.0, 0))  # the observer's last estimate
    s = 100 * T_NS
    join.offer(REF, Sample(s, np.ones(1), 1.0), Now(1.0, s))  # 1 s later: D̂ is 100 periods old
    out = join.offer(STATE, Sample(s, np.ones(1), 1.0), Now(1.0, s))
    assert isinstance(out, Joined) and out.inputs[DHAT] is None and out.stale == (DHAT,)


def test_stale_reference_is_held_and_reported():
    join = realtime_controller(Counts(), stale_periods=5)
    join.offer(REF, Sample(0, np.full(1, 9.0), 0.0), Now(0.0, 0))
    join.offer(DHAT, Sample(100 * T_NS, np.ones(1), 1.0), Now(1.0, 100 * T_NS))
    out = join.offer(STATE, Sample(100 * T_NS, np.ones(1), 1.0), Now(1.0, 100 * T_NS))
    assert isinstance(out, Joined) and out.inputs[REF].values[0] == 9.0 and out.stale == (REF,)


def test_stale_state_stops_the_controller_and_the_observer():
    ctrl = realtime_controller(Counts(), stale_periods=5)
    obs = RealtimeJoin(T_NS, STATE, [Input(DRIVE, lag=1, wait=False, required=False)], Counts(),
                       stale_limit=lambda: 5 * T, timing=LoopTiming(T))
    for join in (ctrl, obs):
        join.offer(STATE, Sample(0, np.ones(1), 0.0), Now(0.0, 0))
        assert join.tick(Now(4.9 * T, 0)) is not Outcome.TRIGGER_STALE
        assert join.tick(Now(5.1 * T, 0)) is Outcome.TRIGGER_STALE


def test_observer_without_a_fresh_drive_goes_ahead_and_holds():
    obs = RealtimeJoin(T_NS, STATE, [Input(DRIVE, lag=1, wait=False, required=False)], Counts(),
                       stale_limit=lambda: 5 * T, timing=LoopTiming(T))
    out = obs.offer(STATE, Sample(0, np.ones(1), 0.0), Now(0.0, 0))
    assert isinstance(out, Joined) and out.first
    obs.answered(0)
    obs.offer(DRIVE, Sample(0, np.ones(1), 0.0), Now(0.0, 0))
    out = obs.offer(STATE, Sample(T_NS, np.ones(1), 0.01), Now(0.01, T_NS))
    assert isinstance(out, Joined) and out.inputs[DRIVE] is not None  # fresh: used
    obs.answered(T_NS)
    out = obs.offer(STATE, Sample(10 * T_NS, np.ones(1), 0.1), Now(0.1, 10 * T_NS))  # drive 10 periods old
    assert isinstance(out, Joined) and out.inputs[DRIVE] is None and out.stale == (DRIVE,)


def test_backlog_sample_more_than_two_periods_old_is_skipped():
    join = realtime_controller(Counts())
    join.offer(REF, Sample(0, np.ones(1), 0.0), Now(0.0, 0))
    join.offer(DHAT, Sample(0, np.ones(1), 0.0), Now(0.0, 0))
    out = join.offer(STATE, Sample(0, np.ones(1), 0.0), Now(0.0, 3 * T_NS))  # handled 3 periods after its stamp
    assert out is None and join.skipped == 1 and join.diagnostics() == {"late_samples_skipped": "1"}
    join2 = realtime_controller(Counts())
    join2.offer(REF, Sample(0, np.ones(1), 0.0), Now(0.0, 0))
    join2.offer(DHAT, Sample(0, np.ones(1), 0.0), Now(0.0, 0))
    assert isinstance(join2.offer(STATE, Sample(0, np.ones(1), 0.0), Now(0.0, 2 * T_NS)), Joined)


def test_timer_trigger_computes_on_each_tick_with_the_newest_inputs():
    join = realtime_controller(Counts(), on_sample=False)
    s = 100 * T_NS
    join.offer(REF, Sample(s - T_NS, np.ones(1), 1.0), Now(1.0, s))
    join.offer(DHAT, Sample(s - 2 * T_NS, np.ones(1), 1.0), Now(1.0, s))
    assert join.offer(STATE, Sample(s, np.ones(1), 1.0), Now(1.0, s)) is None  # never on arrival
    out = join.tick(Now(1.001, s))
    assert isinstance(out, Joined) and out.inputs[REF].stamp_ns == s - T_NS and out.inputs[DHAT].stamp_ns == s - 2 * T_NS
    join.answered(s)
    assert join.tick(Now(1.011, s)) is None and join.timing is not None and join.timing.ticks == 2


def test_watchdog_ages_mark_when_an_input_went_stale():
    timing = LoopTiming(T, lambda: 5 * T)
    join = RealtimeJoin(T_NS, STATE, CONTROLLER_INPUTS, Counts(), stale_limit=lambda: 5 * T, timing=timing)
    join.offer(DHAT, Sample(0, np.ones(1), 0.0), Now(0.0, 0))
    join.offer(STATE, Sample(0, np.ones(1), 0.0), Now(0.0, 0))
    join.tick(Now(0.04, 0, wall=1000.04))
    assert "dhat" not in timing.ages.stale_since
    join.tick(Now(0.06, 0, wall=1000.06))  # 6 periods: stale since this check
    assert timing.ages.stale_since["dhat"] == 1000.06
    age, gap = timing.ages.stale_seen["dhat"]
    assert age == pytest.approx(0.06) and gap == pytest.approx(0.02)
    summary = timing.summary()
    assert summary["stale_since_dhat"] == "1000.060000" and summary["stale_age_dhat_ms"] == "60.000"
    assert summary["stale_check_gap_dhat_ms"] == "20.000" and summary["age_max_dhat_ms"] == "60.000"
    join.offer(DHAT, Sample(T_NS, np.ones(1), 0.07), Now(0.07, T_NS))
    join.tick(Now(0.071, T_NS, wall=1000.071))
    assert "dhat" not in timing.ages.stale_since and timing.summary()["stale_since_dhat"] == "-"


def test_loop_timing_counts_missed_periods():
    timing = LoopTiming(T)
    for now in (0.0, T, 2 * T, 5 * T):  # the last tick comes 3 periods late: 2 missed
        timing.tick(now)
    assert timing.ticks == 4 and timing.misses == 2


def test_the_ring_buffer_keeps_the_newest_values_and_indexes_them_oldest_first():
    # capacity 4 after 7 appends: exactly 3..6 stored (the values as a set, any order), [0] the oldest, [-1]
    # the newest; out of range raises; capacity 0 is refused
    buf = RingBuffer(4)
    assert len(buf) == 0 and buf.values().size == 0
    for v in range(7):
        buf.append(float(v))
    assert len(buf) == 4 and sorted(buf.values().tolist()) == [3.0, 4.0, 5.0, 6.0]
    assert [buf[i] for i in range(4)] == [3.0, 4.0, 5.0, 6.0] and buf[-1] == 6.0 and buf[-4] == 3.0
    with pytest.raises(IndexError):
        buf[4]
    with pytest.raises(IndexError):
        buf[-5]
    with pytest.raises(ValueError, match="capacity"):
        RingBuffer(0)


def test_loop_timing_reports_the_jitter_of_its_window_only():
    # 300 ticks with a jitter that grows with k and a window of 100: the percentiles must be those of the last
    # 100 periods' |jitter| (numpy's own percentile of them, to 0.05 us: the value is printed with 0.1 us), not
    # of all 299 (their p50 is far below: the tolerance could not hide it)
    timing = LoopTiming(T, window=100)
    now, jitter = 0.0, []
    for k in range(300):
        if k:
            jitter.append(1e-6 * k)
            now += T + jitter[-1]
        timing.tick(now)
    last = np.abs(jitter[-100:])
    out = timing.summary()
    assert abs(float(out["jitter_p50_us"]) - 1e6 * np.percentile(last, 50)) < 0.05
    assert abs(float(out["jitter_p99_us"]) - 1e6 * np.percentile(last, 99)) < 0.05
    assert abs(float(out["jitter_max_us"]) - 299.0) < 0.05
    assert abs(1e6 * np.percentile(np.abs(jitter), 50) - float(out["jitter_p50_us"])) > 50


# ----------------------------------------------------------------------------- the plant

def test_plant_lockstep_steps_on_the_command_of_its_current_sample_only():
    counts = Counts()
    plant = PlantLockstep(counts)
    assert not plant.offer(sample(0), 0, started=False)  # before the start: a stale command
    assert plant.offer(sample(3), 3 * T_NS, started=True)
    assert not plant.offer(sample(2), 3 * T_NS, started=True)
    assert not plant.offer(sample(4), 3 * T_NS, started=True)
    assert counts.old == ["command", "command"] and [why.split(":")[0] for _, why in counts.rejected] == ["stamp from the future"]


def test_plant_resends_after_a_quarter_second_without_its_command():
    plant = PlantLockstep(Counts())
    plant.sent(10.0)
    assert not plant.resend_due(10.24) and plant.resend_due(10.26)


def test_plant_starts_after_its_peers_have_settled():
    gate = StartGate(settle=1.0)
    assert not gate.ready(False, 0.0) and not gate.ready(True, 5.0) and not gate.ready(True, 5.9)
    assert gate.ready(True, 6.0) and gate.started and not gate.ready(True, 7.0)


def test_plant_realtime_takes_commands_that_answer_a_sent_state_and_zeroes_a_stale_one():
    counts = Counts()
    timing = LoopTiming(T, lambda: 5 * T)
    plant = PlantRealtime(counts, T_NS, timing, lambda: 5 * T)
    plant.sending(T_NS, 1.0)
    assert not plant.offer(Sample(T_NS + 1, np.ones(1), 1.002), Now(1.002, T_NS))
    assert plant.offer(Sample(T_NS, np.ones(1), 1.002), Now(1.002, T_NS))
    assert plant.latency[-1] == pytest.approx(0.002) and plant.diagnostics()["latency_p50_ms"] == "2.000"
    assert [why.split(":")[0] for _, why in counts.rejected] == ["stamp matches no recent state sample"]
    cmd = plant.input_for(Now(1.002 + 4.9 * T))
    assert cmd is not None and cmd.stamp_ns == T_NS
    assert plant.input_for(Now(1.002 + 5.1 * T)) is None  # stale: zero input
    assert timing.ages["command"] == pytest.approx(5.1 * T)


def test_plant_realtime_never_stamps_ahead_of_the_wall_clock():
    plant = PlantRealtime(Counts(), T_NS, LoopTiming(T))
    assert plant.diagnostics() == {}  # no early tick yet: no key (as before)
    assert plant.periods_due(3.5 * T, 3) == 0 and plant.early_ticks == 1  # sample 4 is not due yet
    assert plant.diagnostics() == {"early_ticks": "1"}
    assert plant.periods_due(4.0 * T + 1e-9, 3) == 1
    assert plant.periods_due(7.2 * T, 3) == 4  # a late tick advances every period that has passed
    assert plant.periods_due(1e6 * T, 0) == MAX_CATCH_UP
