"""Moves a lifecycle node through the standard services (``<node>/get_state``,
``<node>/change_state``), as ``ros2 lifecycle set <node> configure`` would.

A relative node name resolves in the calling node's namespace, so a graph in a namespace
reaches its own nodes. The calling node must be spun by another thread (its executor delivers
the answers). One client per service is kept: its first answer can be lost while the server
still matches the client's reply reader (the DDS discovery race of services), so a get_state
without an answer is asked again (it changes nothing), and a change_state without an answer
is judged by the state the node reaches.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

from lifecycle_msgs.msg import Transition
from lifecycle_msgs.srv import ChangeState, GetState
from rclpy.node import Node

PRIMARY_STATES = ("unconfigured", "inactive", "active", "finalized")
#: transition -> (the state it starts from, the state it reaches on success)
TRANSITIONS: dict[str, tuple[tuple[str, ...], str]] = {
    "configure": (("unconfigured",), "inactive"),
    "cleanup": (("inactive",), "unconfigured"),
    "activate": (("inactive",), "active"),
    "deactivate": (("active",), "inactive"),
    "shutdown": (("unconfigured", "inactive", "active"), "finalized"),
}
#: the transitions that bring a node up, in order
BRING_UP = ("configure", "activate")

ANSWER_WAIT = 2.0  # s before an unanswered request counts as possibly lost
SERVICE_POLL = 0.2  # s per wait for a service that is not there yet


class LifecycleError(RuntimeError):
    """A node did not reach the state a transition was asked for; the message says why."""


class LifecycleClient:
    """Lifecycle service calls on behalf of ``node`` (spun elsewhere)."""

    def __init__(self, node: Node, cancelled: Callable[[], bool] = lambda: False) -> None:
        self.node = node
        self.cancelled = cancelled
        self._clients: dict[str, Any] = {}

    def _client(self, srv_type: Any, service: str) -> Any:
        if service not in self._clients:
            self._clients[service] = self.node.create_client(srv_type, service)
        return self._clients[service]

    def _ready(self, client: Any, service: str, deadline: float) -> None:
        while not client.wait_for_service(timeout_sec=SERVICE_POLL):
            self._check(service, deadline, "not available (is the node running, and a "
                                           "lifecycle node?)")

    def _check(self, service: str, deadline: float, what: str) -> None:
        if self.cancelled():
            raise LifecycleError(f"{service}: cancelled")
        if time.monotonic() > deadline:
            raise LifecycleError(f"service {service} {what}")

    def _wait(self, future: Any, seconds: float) -> bool:
        end = time.monotonic() + seconds
        while not future.done() and time.monotonic() < end and not self.cancelled():
            time.sleep(0.01)
        return future.done()

    def state(self, node: str, timeout: float = 20.0) -> str:
        """The label of the node's current state (unconfigured, inactive, active, ...)."""
        service = f"{node}/get_state"
        client = self._client(GetState, service)
        deadline = time.monotonic() + timeout
        self._ready(client, service, deadline)
        while True:
            future = client.call_async(GetState.Request())
            if self._wait(future, ANSWER_WAIT):
                return str(future.result().current_state.label)
            self._check(service, deadline, "did not answer in time")

    def change(self, node: str, transition: str, timeout: float = 30.0) -> bool:
        """Ask for a transition by label; True when the node reached its goal state."""
        if transition not in TRANSITIONS:
            raise ValueError(f"transition {transition!r}: expected one of {sorted(TRANSITIONS)}")
        goal = TRANSITIONS[transition][1]
        service = f"{node}/change_state"
        client = self._client(ChangeState, service)
        deadline = time.monotonic() + timeout
        self._ready(client, service, deadline)
        future = client.call_async(ChangeState.Request(transition=Transition(label=transition)))
        if self._wait(future, ANSWER_WAIT):
            return bool(future.result().success)
        while True:  # the answer may be lost: the state the node settles in tells
            label = self.state(node, max(deadline - time.monotonic(), ANSWER_WAIT))
            if future.done():
                return bool(future.result().success)
            if label in PRIMARY_STATES:
                # not there: failed, unless the request is still queued behind get_state
                return label == goal or (self._wait(future, ANSWER_WAIT)
                                         and bool(future.result().success))
            self._check(service, deadline, "did not finish the transition in time")

    def bring_up(self, node: str, timeout: float = 30.0) -> None:
        """configure (if unconfigured), then activate (if inactive); LifecycleError otherwise.

        ``timeout`` bounds each step (the node's start-up included in the first one).
        """
        state = self.state(node, timeout)
        for transition in BRING_UP:
            sources, goal = TRANSITIONS[transition]
            if state == "active":
                return
            if state not in sources:
                raise LifecycleError(f"{node} is {state!r}: cannot {transition} it")
            ok = self.change(node, transition, timeout)
            state = self.state(node, timeout)
            if not ok or state != goal:
                raise LifecycleError(f"{node}: {transition} failed (now {state!r}; the node's "
                                     "log says why)")

    def close(self) -> None:
        for client in self._clients.values():
            self.node.destroy_client(client)
        self._clients.clear()
