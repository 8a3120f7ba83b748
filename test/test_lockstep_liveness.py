"""Lockstep liveness: any one lost message of a sample is repaired by the plant's re-send (no ROS).

The four nodes' lockstep strategies (:mod:`dobc_ros.sync`) run on an in-process bus that can lose one delivery,
with a fake clock. Each stand-in reacts to what its strategy returns the way its node's ``act`` does:

* plant (:class:`PlantLockstep`): steps on the command of its sample, publishes x_{k+1} then u_k
  (``applied_input``); with no command ``RESEND_AFTER`` s after a send, it sends x_k and u_{k-1} again;
* reference generator, observer: answer a new state; on ``ANSWER_AGAIN`` publish the answer again;
* controller: the same, and on ``RESEND_PREVIOUS`` (a re-sent state it still waits on) it publishes its
  virtual_control of the previous sample again (not the command): the observer joins it with a lag.

The dynamics are stand-ins (any arithmetic that makes every message's value matter): what is checked is that the
loop goes on and that every node computed with the same samples as in the run without a loss.
"""

from __future__ import annotations

from collections import defaultdict, deque
from collections.abc import Callable

import numpy as np
import pytest
from test_sync import Counts  # what a strategy counts (the node's /diagnostics counters)

from dobc_ros.sync import RESEND_AFTER, Input, Joined, LockstepJoin, Now, Outcome, PlantLockstep, Sample

T_NS = 5_000_000
STATE, REF, DHAT, VIRTUAL, COMMAND, APPLIED = ("state", "reference", "disturbance_estimate", "virtual_control",
                                               "command", "applied_input")
SAMPLES = 6
LAGGED = (VIRTUAL, APPLIED)  # the controller node's LAGGED_OUTPUTS in this bus's names
WATCH = 0.02  # s: the plant's lockstep watch timer


class Bus:
    """Delivers in publication order; loses the first delivery of each ``(topic, k, receiver)`` in ``lose``."""

    def __init__(self, lose: set[tuple[str, int, str]]) -> None:
        self.subs: dict[str, list[Node]] = defaultdict(list)
        self.queue: deque[tuple[Node, str, Sample]] = deque()
        self.lose, self.lost = set(lose), []  # type: ignore[var-annotated]

    def publish(self, topic: str, s: Sample) -> None:
        for node in self.subs[topic]:
            key = (topic, s.stamp_ns // T_NS, node.name)
            if key in self.lose:
                self.lose.discard(key)
                self.lost.append(key)
            else:
                self.queue.append((node, topic, s))

    def run(self) -> None:
        while self.queue:
            node, topic, s = self.queue.popleft()
            node.receive(topic, s)


class Node:
    """A stand-in answering the state with ``compute(joined) -> {topic: value}``."""

    def __init__(self, name: str, bus: Bus, inputs: list[Input], compute: Callable[[Joined], dict[str, float]],
                 resend_previous: bool = False) -> None:
        self.name, self.bus, self.compute, self.resend_previous = name, bus, compute, resend_previous
        self.counts = Counts()
        self.join = LockstepJoin(T_NS, STATE, inputs, self.counts)
        self.answers: list[Sample] = []
        self.log: list[tuple[int, dict[str, float]]] = []  # what was computed, per sample
        for topic in (STATE, *(i.topic for i in inputs)):
            bus.subs[topic].append(self)

    def receive(self, topic: str, s: Sample) -> None:
        out = self.join.offer(topic, s, Now(0.0))
        if out is Outcome.ANSWER_AGAIN:
            for name, msg in self.answers:
                self.bus.publish(name, msg)
        elif out is Outcome.RESEND_PREVIOUS and self.resend_previous:
            for name, msg in self.answers:
                if name in LAGGED:  # as the controller node: what the observer joins with a lag, not the command
                    self.bus.publish(name, msg)
        elif isinstance(out, Joined):
            values = self.compute(out)
            self.log.append((out.stamp_ns, values))
            self.answers = [(name, Sample(out.stamp_ns, np.array([v]))) for name, v in values.items()]
            for name, msg in self.answers:
                self.bus.publish(name, msg)
            self.join.answered(out.stamp_ns)


def value(out: Joined, topic: str) -> float:
    got = out.inputs.get(topic)
    return 0.0 if got is None else float(got.values[0])


class Plant:
    name = "plant"

    def __init__(self, bus: Bus) -> None:
        self.bus, self.k, self.x, self.counts = bus, 0, 1.0, Counts()
        self.sync = PlantLockstep(self.counts)
        self.applied: Sample | None = None
        self.resends = 0
        bus.subs[COMMAND].append(self)  # type: ignore[arg-type]

    def send(self, now: float, resend: bool = False) -> None:
        self.bus.publish(STATE, Sample(self.k * T_NS, np.array([self.x])))
        if resend and self.applied is not None:
            self.bus.publish(APPLIED, self.applied)
        self.sync.sent(now)

    def receive(self, topic: str, s: Sample) -> None:
        if self.sync.offer(s, self.k * T_NS, started=True) and self.k < SAMPLES:  # stop_time
            u = float(np.clip(s.values[0], -2.0, 2.0))
            self.x, self.k = 0.5 * self.x + u, self.k + 1
            self.send(self.now)
            self.applied = Sample((self.k - 1) * T_NS, np.array([u]))
            self.bus.publish(APPLIED, self.applied)

    now = 0.0


def run_loop(lose: set[tuple[str, int, str]], drive: str = VIRTUAL, resend_previous: bool = True,
             limit: float = 3.0) -> tuple[Plant, dict[str, Node], Bus]:
    """The loop until SAMPLES samples are stepped or ``limit`` s of fake time pass."""
    bus = Bus(lose)
    plant = Plant(bus)
    nodes = {
        "reference": Node("reference", bus, [], lambda j: {REF: 0.1 * (j.stamp_ns // T_NS)}),
        "observer": Node("observer", bus, [Input(drive, lag=1, wait=False, required=False)],
                         lambda j: {DHAT: 0.3 * value(j, drive) - 0.2 * float(j.trigger.values[0])}),
        "controller": Node("controller", bus, [Input(REF, hold=True), Input(DHAT, required=False)],
                           lambda j: {COMMAND: value(j, REF) - value(j, DHAT) - 0.7 * float(j.trigger.values[0]),
                                      VIRTUAL: 3.0 * value(j, REF) + float(j.trigger.values[0])},
                           resend_previous=resend_previous),
    }
    plant.send(0.0)
    bus.run()
    while plant.k < SAMPLES and plant.now < limit:
        plant.now += WATCH
        if plant.sync.resend_due(plant.now):
            plant.resends += 1
            plant.send(plant.now, resend=True)
        bus.run()
    return plant, nodes, bus


LOSSES = [(topic, k, node) for k in (0, 1, 3) for topic, node in
          [(STATE, "reference"), (STATE, "observer"), (STATE, "controller"), (REF, "controller"),
           (DHAT, "controller"), (VIRTUAL, "observer"), (COMMAND, "plant")]]


@pytest.mark.parametrize("loss", LOSSES, ids=[f"{t}-{k}-to-{n}" for t, k, n in LOSSES])
def test_one_lost_message_is_repaired_by_one_resend(loss):
    reference, _, _ = run_loop(set())
    clean_nodes = run_loop(set())[1]
    assert reference.k == SAMPLES and reference.resends == 0
    plant, nodes, bus = run_loop({loss})
    assert bus.lost == [loss]  # the loss happened
    assert plant.k == SAMPLES, f"stalled at sample {plant.k} after losing {loss}"
    assert plant.resends == 1  # one re-send repaired it
    assert plant.x == reference.x
    for name, node in nodes.items():  # every node computed every sample once, from the same samples
        assert node.log == clean_nodes[name].log, name
        assert node.counts.rejected == []


@pytest.mark.parametrize("k", [0, 2])
def test_lost_applied_input_is_repaired_for_an_observer_driven_by_it(k):
    clean = run_loop(set(), drive=APPLIED)
    plant, nodes, bus = run_loop({(APPLIED, k, "observer")}, drive=APPLIED)
    assert bus.lost == [(APPLIED, k, "observer")]
    assert plant.k == SAMPLES and plant.resends == 1 and plant.x == clean[0].x
    assert nodes["observer"].log == clean[1]["observer"].log


def test_without_the_previous_answer_resent_a_lost_drive_stalls_the_loop():
    """What RESEND_PREVIOUS repairs: the stall seen in CI (bench/results/lockstep_stall_sample1/): the observer
    waits for u_r,0, the controller for D̂_1, and re-sending x_1 alone answers neither."""
    plant, _, bus = run_loop({(VIRTUAL, 0, "observer")}, resend_previous=False)
    assert bus.lost == [(VIRTUAL, 0, "observer")]
    assert plant.k == 1  # still at x_1 after every re-send of the 3 s
    assert plant.resends >= int(2.5 / RESEND_AFTER)


# ----------------------------------------------------------------------------- the nodes' side of the same rules

class Recorder:
    def __init__(self, topic: str, sent: list[tuple[str, object]]) -> None:
        self.topic, self.sent = topic, sent

    def publish(self, msg: object) -> None:
        self.sent.append((self.topic, msg))


def test_controller_node_resends_its_lagged_outputs_of_the_previous_sample_not_the_monitors():
    pytest.importorskip("rclpy")
    from types import SimpleNamespace

    from dobc_ros.nodes.adaptive_fuzzy_controller import LOOP_OUTPUTS, MONITORS, AdaptiveFuzzyControllerNode
    from dobc_ros.ros.topics import TOPIC_APPLIED, TOPIC_FUZZY_TERM, TOPIC_STATE, TOPIC_VIRTUAL
    sent: list[tuple[str, object]] = []
    topics = (*LOOP_OUTPUTS, *MONITORS, TOPIC_APPLIED, TOPIC_STATE)  # a robot's controller mirrors u and x
    node = SimpleNamespace(pubs={t: Recorder(t, sent) for t in topics}, last_msgs=[(t, f"{t}@k-1") for t in topics])
    AdaptiveFuzzyControllerNode.act(node, Outcome.RESEND_PREVIOUS)  # type: ignore[arg-type]
    assert sent == [(t, f"{t}@k-1") for t in (TOPIC_VIRTUAL, TOPIC_FUZZY_TERM, TOPIC_APPLIED)]  # not the command
    sent.clear()
    AdaptiveFuzzyControllerNode.act(node, Outcome.ANSWER_AGAIN)  # type: ignore[arg-type]
    assert sent == [(t, f"{t}@k-1") for t in topics]  # an answered sample: the whole answer again


def test_plant_node_resends_the_previous_applied_input_with_the_state():
    pytest.importorskip("rclpy")
    from types import SimpleNamespace

    from dobc_ros.nodes.plant_simulator import PlantSimulator
    sent: list[tuple[str, object]] = []
    node = SimpleNamespace(gate=SimpleNamespace(ready=lambda *a: False, started=True),
                           sync=SimpleNamespace(resend_due=lambda now: True), k=3, T=0.005,
                           diag=SimpleNamespace(values={}), last_applied=b"u_2",
                           publish_state=lambda: sent.append(("state", "x_3")),
                           publish_applied=lambda msg: sent.append(("applied_input", msg)))
    PlantSimulator.lockstep_watch(node)
    assert sent == [("state", "x_3"), ("applied_input", b"u_2")]
