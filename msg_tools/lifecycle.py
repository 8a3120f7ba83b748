"""``msg-tools lifecycle``: get, set and list the lifecycle state of a managed node, as ``ros2 lifecycle`` does.

A managed node (``managed: true``, :mod:`dobc_ros.ros.lifecycle`) offers the standard lifecycle_msgs services
``<node>/get_state``, ``<node>/change_state`` and ``<node>/get_available_transitions``. ``set`` asks for the
transitions available from the current state first and sends the requested one by its label and id, as
``ros2 lifecycle set`` does (a label is also what rclpy 7.1 answers safely when it is not valid); a transition that
is not available is refused before anything is sent. The node's answer has no reason field: a refused
``configure`` says why in the node's log.

Output as ``ros2 lifecycle``: ``get`` prints ``inactive [2]``; ``set`` prints ``Transitioning successful``
(a failure is an error: ``Transitioning failed``); ``list`` prints each available transition as
``- configure [1]`` with its start and goal states.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from .errors import NotFoundError, ToolError, UsageError
from .graph import DEFAULT_TIMEOUT, RosSession, absolute_name

#: the transitions ``set`` accepts (the labels rcl gives them; ``shutdown`` is the one of the current state)
TRANSITIONS = ("configure", "cleanup", "activate", "deactivate", "shutdown")
SERVICES = ("get_state", "change_state", "get_available_transitions")


@dataclass(frozen=True)
class Transition:
    """One available transition: its id and label, its start and goal states."""

    id: int
    label: str
    start: str
    goal: str


def parse_transition(text: str) -> str:
    """The transition label of ``text`` (case and surrounding blanks ignored).

    Raises
    ------
    UsageError
        Not one of :data:`TRANSITIONS`.
    """
    label = text.strip().lower()
    if label not in TRANSITIONS:
        raise UsageError(f"unknown transition {text!r}: give one of {', '.join(TRANSITIONS)}")
    return label


def choose(available: Sequence[Transition], label: str, state: str) -> Transition:
    """The available transition called ``label`` (a number matches an id, as in ``ros2 lifecycle set``).

    Raises
    ------
    ToolError
        Not available from ``state``; the message lists the ones that are.
    """
    for t in available:
        if t.label == label or str(t.id) == label:
            return t
    offered = ", ".join(f"{t.label} [{t.id}]" for t in available) or "none"
    raise ToolError(f"transition {label} is not available from state {state} (available: {offered})")


def format_state(label: str, state_id: int) -> str:
    """``inactive [2]``, as ``ros2 lifecycle get`` prints it."""
    return f"{label} [{state_id}]"


def format_transitions(available: Sequence[Transition]) -> list[str]:
    """One block per transition, as ``ros2 lifecycle list NODE`` prints them."""
    return [f"- {t.label} [{t.id}]\n\tStart: {t.start}\n\tGoal: {t.goal}" for t in available]


class LifecycleClient:
    """The lifecycle services of one node, each call bounded by ``timeout``.

    Raises
    ------
    NotFoundError
        (on creation) the node is not found, or has no lifecycle services (it is not managed), within ``timeout``.
    """

    def __init__(self, session: RosSession, node: str, timeout: float = DEFAULT_TIMEOUT) -> None:
        from lifecycle_msgs.srv import ChangeState, GetAvailableTransitions, GetState

        self.session = session
        self.name = absolute_name(node, "node")
        self.timeout = timeout
        session.wait_for_node(self.name, timeout)
        types = {"get_state": GetState, "change_state": ChangeState, "get_available_transitions": GetAvailableTransitions}
        self.clients = {s: session.node.create_client(types[s], f"{self.name}/{s}") for s in SERVICES}
        ready = session.spin_until(lambda: all(c.service_is_ready() for c in self.clients.values()), timeout)
        if not ready:
            missing = [s for s, c in self.clients.items() if not c.service_is_ready()]
            raise NotFoundError(f"{self.name} has no lifecycle services ({', '.join(missing)} not found within "
                                f"{timeout:g} s): is it started with managed:=true?")

    def _call(self, service: str, request: Any) -> Any:
        future = self.clients[service].call_async(request)
        return self.session.call(future, self.timeout, f"{self.name}/{service}")

    def state(self) -> tuple[str, int]:
        """The current state: label and id."""
        from lifecycle_msgs.srv import GetState

        st = self._call("get_state", GetState.Request()).current_state
        return st.label, int(st.id)

    def available(self) -> list[Transition]:
        """The transitions available from the current state."""
        from lifecycle_msgs.srv import GetAvailableTransitions

        got = self._call("get_available_transitions", GetAvailableTransitions.Request()).available_transitions
        return [Transition(int(t.transition.id), t.transition.label, t.start_state.label, t.goal_state.label) for t in got]

    def change(self, transition: Transition) -> bool:
        """Request ``transition``; True if the node completed it."""
        from lifecycle_msgs.msg import Transition as TransitionMsg
        from lifecycle_msgs.srv import ChangeState

        request = ChangeState.Request(transition=TransitionMsg(id=transition.id, label=transition.label))
        return bool(self._call("change_state", request).success)


def set_state(client: LifecycleClient, label: str) -> tuple[bool, str]:
    """Trigger the transition ``label`` (see :func:`choose`); return ``(completed, the state after it)``.

    Raises
    ------
    ToolError
        The transition is not available from the current state, or a service does not answer in time.
    """
    state, _ = client.state()
    ok = client.change(choose(client.available(), label, state))
    after, state_id = client.state()
    return ok, format_state(after, state_id)
