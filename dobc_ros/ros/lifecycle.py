"""Managed (lifecycle) nodes as an option: ``managed: true`` makes the controller or the observer an rclpy.lifecycle node.

With ``managed: false`` (the default) the node is exactly today's plain node: it builds itself at start and has
no lifecycle services or topics. With ``managed: true`` it starts *unconfigured*, with rclpy's lifecycle
interface (``~/change_state``, ``~/get_state``, ``~/get_available_states``, ``~/get_available_transitions``,
``~/get_transition_graph`` and ``~/transition_event``), and the transitions do:

* ``configure``: declare and validate the parameters and build the node (core, publishers, subscriptions,
  timers, /diagnostics) -- :meth:`DobcNode.configure_node`, the same code an unmanaged node runs at start. A
  refusal (a parameter out of range, a condition of the paper, a plant that cannot be built) is logged with its
  reason and the transition returns FAILURE: the node stays unconfigured.
* ``activate``: inputs are taken and the loop timers run: the node computes and publishes.
* ``deactivate``: inputs are ignored again (counted on /diagnostics, ``ignored_while_inactive[<topic>]``) and the
  loop timers stop; the node's :meth:`halt` runs once (the controller publishes one zero command).
* ``cleanup``: everything ``configure`` made is released: timers, subscriptions, publishers, the parameter
  callbacks and every public attribute it set (the core). The parameters themselves stay declared (rclpy refuses
  to undeclare a read-only one) and are validated again at the next ``configure``.
* ``shutdown`` (from any primary state): the same release, then the process ends with exit code 0 half a
  second later (time for the service's answer to go out).

Two decisions, and why:

* **The lifecycle machinery is set up only when managed.** rclpy's ``LifecycleNodeMixin`` creates the
  ``~/transition_event`` publisher even with ``enable_communication_interface=False`` (checked on rclpy 9.1: the
  node then lists ``/<node>/transition_event`` among its publishers), so a node that were always a lifecycle
  node would change ``ros2 node info`` of every unmanaged run. The node classes list :class:`ManagedNode`
  *after* their rclpy base (``class X(DobcNode, ManagedNode)``); rclpy's ``Node.__init__`` does not chain to
  the next ``__init__``, so the mixin's ``__init__`` runs only from :meth:`ManagedNode.start_lifecycle`.
* **How ``managed`` is known before anything is built.** It is read right after rclpy's ``Node.__init__``
  from the node's parameter overrides, which rcl has resolved for this very node (its name and namespace after
  remapping, every ``--params-file`` with its wildcard sections in order, ``-p managed:=true``): no second parser
  of the command line, no temporary node on the graph. rclpy keeps them in ``Node._parameter_overrides`` (rclpy
  7.1 and 9.1 alike; :class:`dobc_ros.ros.parameters.NodeParameters` reads the same). The parameter itself is
  declared, read-only, with the others at ``configure`` (unmanaged: at start).

Only APIs that rclpy 7.1 (Jazzy) and 9.1 (Kilted) both have are used. One difference is guarded here: for a
``change_state`` request whose transition *id* (without a label) is not valid from the current state, rclpy 7.1
raises ``RCLError`` inside the service callback, which ended the node's process (exit 70, checked on 7.1.6);
rclpy 9.1 answers ``success: false``. :meth:`ManagedNode.start_lifecycle` wraps the ``change_state`` callback so
that both answer ``success: false`` and the node goes on. (``msg-tools lifecycle set`` and ``ros2 lifecycle set``
send the label of an available transition anyway.)
"""

from __future__ import annotations

import traceback
from dataclasses import dataclass, field
from typing import Any

from diagnostic_msgs.msg import DiagnosticStatus
from rclpy.clock import Clock, ClockType
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.lifecycle import LifecycleNodeMixin, LifecycleState, TransitionCallbackReturn

from dobc_ros.core.config import SCHEMA
from dobc_ros.core.errors import DobcError
from dobc_ros.exit_codes import ExitCode

MANAGED = "managed"
#: /diagnostics message of a configured node that is not active
INACTIVE = "inactive (managed node): inputs ignored, not publishing"
#: s between the shutdown transition and the end of the process
EXIT_DELAY = 0.5
#: what a refused configure can raise (anything else is a bug: logged with its traceback, transition ERROR)
REFUSALS = (DobcError, InvalidParameterValueException, InvalidParameterTypeException, ValueError)
_KINDS = ("timers", "subscriptions", "publishers", "clients", "services")


def managed_requested(node: Any, role: str) -> bool:
    """``managed`` from ``node``'s parameter overrides (False for a role without the parameter, or when not given).

    Raises
    ------
    DobcError
        The override is not a bool (``managed:=1``): refused at start, as any badly typed parameter.
    """
    if role not in SCHEMA[MANAGED].nodes:
        return False
    override = getattr(node, "_parameter_overrides", {}).get(MANAGED)
    if override is None:
        return False
    if not isinstance(override.value, bool):
        raise DobcError(f"{MANAGED} must be true or false, got {override.value!r}")
    return override.value


@dataclass
class Made:
    """What one ``configure`` made: node entities (by kind), parameter callbacks, public attributes."""

    entities: dict[str, list[Any]] = field(default_factory=dict)
    callbacks: dict[str, list[Any]] = field(default_factory=dict)
    attributes: list[str] = field(default_factory=list)


def _callback_lists(node: Any) -> dict[str, list[Any]]:
    return {"pre": node._pre_set_parameters_callbacks, "on": node._on_set_parameters_callbacks}


def snapshot(node: Any) -> Made:
    """Everything the node has now (compare with :func:`made_since`)."""
    return Made({k: list(getattr(node, k)) for k in _KINDS}, {k: list(v) for k, v in _callback_lists(node).items()},
                list(vars(node)))


def made_since(node: Any, before: Made) -> Made:
    """What the node has that it did not have at ``before``. The ``/clock`` subscription stays out: rclpy's
    TimeSource owns it (``use_sim_time``) and would not create it again."""
    now = snapshot(node)
    entities = {k: [e for e in now.entities[k] if not any(e is b for b in before.entities[k])] for k in _KINDS}
    entities["subscriptions"] = [s for s in entities["subscriptions"] if s.topic_name != "/clock"]
    callbacks = {k: [c for c in now.callbacks[k] if c not in before.callbacks[k]] for k in now.callbacks}
    attributes = [a for a in now.attributes if a not in before.attributes and not a.startswith("_")]
    return Made(entities, callbacks, attributes)


class ManagedNode(LifecycleNodeMixin):
    """The lifecycle transitions of a :class:`dobc_ros.nodes.common.DobcNode` (see the module docstring).

    List it after the node's base: ``class X(DobcNode, ManagedNode)``. The node provides ``role``,
    ``configure_node()`` (parameters, diagnostics, its own build), ``diag``, ``diag_timer`` (kept running while
    inactive), ``status()`` and ``finished``; it may override :meth:`halt`.
    """

    #: True once :meth:`start_lifecycle` set the lifecycle up
    managed: bool = False
    #: inputs are taken (always, unless managed and not active)
    active: bool = True

    def start_lifecycle(self) -> bool:
        """With ``managed: true``: set up rclpy's lifecycle state machine and services (unconfigured) and return
        True; otherwise False (the node then builds itself as an unmanaged node)."""
        node: Any = self
        if not managed_requested(node, node.role):
            return False
        LifecycleNodeMixin.__init__(self)
        service = node._service_change_state
        service.callback = self._refusing_invalid(service.callback)
        self.managed, self.active = True, False
        self.ignored: dict[str, int] = {}
        self.made: Made | None = None
        return True

    def _refusing_invalid(self, change_state: Any) -> Any:
        """``change_state`` answering ``success: false`` (logged) where rclpy 7.1 raises (see the module docstring)."""
        node: Any = self

        def guarded(request: Any, response: Any) -> Any:
            try:
                return change_state(request, response)
            except _rclpy.RCLError as exc:
                node.get_logger().error(f"change_state refused: transition id {request.transition.id}: {exc}")
                response.success = False
                return response

        return guarded

    def ignores(self, topic: str) -> bool:
        """True (and counted) for an input that arrives while the node is not active."""
        if self.active:
            return False
        self.ignored[topic] = self.ignored.get(topic, 0) + 1
        return True

    def halt(self) -> None:
        """At ``deactivate``, after the inputs stop: the node's one last action (the controller: a zero command)."""

    # ------------------------------------------------------------ transitions
    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        node: Any = self
        before = snapshot(self)
        try:
            node.configure_node()
        except REFUSALS as exc:
            node.get_logger().error(f"configure refused: {exc}")
            self._release(made_since(self, before))
            return TransitionCallbackReturn.FAILURE
        except Exception:  # noqa: BLE001 - a bug: rclpy would swallow it without a word
            node.get_logger().error(f"configure failed:\n{traceback.format_exc()}")
            self._release(made_since(self, before))
            return TransitionCallbackReturn.ERROR
        self.made = made_since(self, before)
        self._run_loop_timers(False)
        node.diag.sources.append(self._diagnostics)
        node.status(DiagnosticStatus.OK, INACTIVE)
        node.get_logger().info("configured (inactive)")
        return TransitionCallbackReturn.SUCCESS

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        node: Any = self
        self.active = True
        self._run_loop_timers(True)
        node.status(DiagnosticStatus.OK, "ok")
        node.get_logger().info("activated")
        return super().on_activate(state)

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        node: Any = self
        self.active = False
        self._run_loop_timers(False)
        self.halt()
        node.status(DiagnosticStatus.OK, INACTIVE)
        node.get_logger().info("deactivated (inactive)")
        return super().on_deactivate(state)

    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._release(self.made)
        self.made = None
        return super().on_cleanup(state)

    def on_shutdown(self, state: LifecycleState) -> TransitionCallbackReturn:
        node: Any = self
        self.active = False
        self._release(self.made)
        self.made = None
        node.get_logger().info(f"shut down: the process ends in {EXIT_DELAY:g} s")
        self._end_timer = node.create_timer(EXIT_DELAY, self._end, clock=Clock(clock_type=ClockType.STEADY_TIME))
        return super().on_shutdown(state)

    def on_error(self, state: LifecycleState) -> TransitionCallbackReturn:
        """After a transition raised or returned ERROR: release what was built; back to unconfigured."""
        self.active = False
        self._release(self.made)
        self.made = None
        return TransitionCallbackReturn.SUCCESS

    # ------------------------------------------------------------ helpers
    def _diagnostics(self) -> dict[str, str]:
        out = {"lifecycle": "active" if self.active else "inactive"}
        out.update({f"ignored_while_inactive[{t}]": str(n) for t, n in self.ignored.items()})
        return out

    def _run_loop_timers(self, run: bool) -> None:
        """Start or stop the timers ``configure`` made, except the /diagnostics one (it reports while inactive)."""
        node: Any = self
        for timer in (self.made.entities["timers"] if self.made else []):
            if timer is not getattr(node, "diag_timer", None):
                timer.reset() if run else timer.cancel()

    def _release(self, made: Made | None) -> None:
        """Destroy what ``configure`` made (timers, subscriptions, publishers, parameter callbacks, attributes)."""
        if made is None:
            return
        node: Any = self
        for kind, destroy in (("timers", node.destroy_timer), ("subscriptions", node.destroy_subscription),
                              ("publishers", node.destroy_publisher), ("clients", node.destroy_client),
                              ("services", node.destroy_service)):
            for entity in made.entities.get(kind, []):
                destroy(entity)
        for callback in made.callbacks.get("pre", []):
            node.remove_pre_set_parameters_callback(callback)
        for callback in made.callbacks.get("on", []):
            node.remove_on_set_parameters_callback(callback)
        for name in made.attributes:
            if name in vars(node):
                delattr(node, name)

    def _end(self) -> None:
        node: Any = self
        self._end_timer.cancel()
        if not node.finished.done():
            node.finished.set_result(ExitCode.OK)
