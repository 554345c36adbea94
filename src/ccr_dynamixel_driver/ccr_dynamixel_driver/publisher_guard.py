"""Who may command the servos: one publisher on the command topic, no more.

Once discovery spans a lab network, any node in the same ROS domain can publish the tendon
command (a second controller left running on a laptop is the classic accident). The driver
treats more than one publisher matched on its command subscription as a fault: while it lasts
no command is applied, and the fault names every publisher's node (fully qualified). The
count of matched publishers is a local lookup (under a microsecond), so it is checked on
every command and every cycle; the names are read from the graph when the fault starts and on
each refresh while it lasts.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any


def qualified(namespace: str, name: str) -> str:
    """A node's fully qualified name from its namespace and name."""
    return f"{namespace.rstrip('/')}/{name}"


class PublisherGuard:
    """Watches the publishers matched on ``subscription`` (of ``node``).

    ``on_fault``: called once when a second publisher appears; ``log(text, error)``: one line
    when the fault starts, when its publishers change and when it ends.
    """

    def __init__(self, node: Any, subscription: Any, on_fault: Callable[[], None],
                 log: Callable[[str, bool], None]) -> None:
        self._node = node
        self._sub = subscription
        self._on_fault = on_fault
        self._log = log
        self.topic: str = subscription.topic_name
        self.fault = False
        self.names: tuple[str, ...] = ()  # the publishers' nodes, while the fault lasts
        self.refused = 0  # commands not applied because of the fault

    def check(self, refresh: bool = False) -> bool:
        """Whether more than one publisher is matched now (the names read again when the
        fault starts or ``refresh``)."""
        if self._sub.get_publisher_count() <= 1:
            if self.fault:
                self.fault, self.names = False, ()
                self._log(f"one publisher left on {self.topic}: commands apply again", False)
            return False
        if not self.fault or refresh:
            names = tuple(sorted(qualified(i.node_namespace, i.node_name) for i in
                                 self._node.get_publishers_info_by_topic(self.topic)))
            starting = not self.fault
            changed = names != self.names
            self.fault, self.names = True, names
            if starting:
                self._on_fault()
            if starting or changed:
                self._log(self.message(), True)
        return True

    def message(self) -> str:
        """The fault's text (the /diagnostics bus status message starts with it)."""
        return (f"more than one publisher on {self.topic}: {', '.join(self.names)}; "
                "applying no command until one is left")
