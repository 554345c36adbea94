"""The rehearsal graph under test: `ccr-launch rehearsal` with the recorder on, watched by a
RosPeer, with the fault injections and the checks the fault tests share.

Everything here goes through behaviour a lab can see: topics, /diagnostics, the emulator's
services and state, parameters, the launcher's output and exit codes, and the bag.
"""

from __future__ import annotations

import math
import os
import re
import signal
import time
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path
from typing import Any

from ccr_bringup.bag_reader import BagReader
from ccr_common import topics
from ccr_common.stamps import to_ns
from ros_helpers import NodeProcess, RosPeer, console_script, start_process

#: wall-clock bound of the graph's start (node imports, the sim's equilibrium, numba loads)
START_TIMEOUT = 150.0
DRIVER = "ccr_dynamixel_driver"
EMULATOR = "ccr_dynamixel_emulator"
SIM = "ccr_sim"
CONTROLLER = "ccr_controller"
BRIDGE = "ccr_vicon_bridge"
#: the stamped topics whose every message the bag must hold (the peer hears them too)
CHECKED_TOPICS = (topics.TENDON_COMMAND, topics.CONTROLLER_STATE, topics.MIDPOINT,
                  topics.MOTOR_STATES)


def stamp_ns(msg: Any) -> int:
    return to_ns(msg.header.stamp)


def values(status: Any) -> dict[str, str]:
    return {kv.key: kv.value for kv in status.values}


def level(status: Any) -> int:
    """A DiagnosticStatus's level as a number (rclpy gives it as one byte)."""
    return status.level[0] if isinstance(status.level, bytes) else int(status.level)


#: s of normal running on the record before a module's first fault
SETTLE_BEFORE_FAULTS = 3.0


def running(graph: Any) -> Iterator[Any]:
    """A module fixture's body: the graph (a Rehearsal, a SplitRehearsal) once running and
    SETTLE_BEFORE_FAULTS on the record, closed after the module's tests, also when the start
    fails."""
    try:
        graph.wait_running()
        time.sleep(SETTLE_BEFORE_FAULTS)
        yield graph
    finally:
        graph.close()


def report_times(tag: str, what: str, **times: float) -> None:
    """One line of a fault test's figures (pytest -s shows them)."""
    print(f"\n[{tag}] {what}: " + ", ".join(f"{k} {v:.2f} s" for k, v in times.items()))


def finite(xs: Iterable[float]) -> bool:
    return all(math.isfinite(float(x)) for x in xs)


def bag_misses(heard: dict[str, set[int]], recorded: dict[str, set[int]],
               killed: Iterable[str] = (), unpromised: int | None = None
               ) -> dict[str, set[int]]:
    """The stamps heard on each topic that the bag lacks and should hold (empty topics left
    out). On a ``killed`` topic the newest ``unpromised`` samples published (default
    COMMAND_DEPTH, a reliable keep-last writer's history) may be missing: those the writer
    had not had acknowledged when it died (Rehearsal.assert_bag_holds_until)."""
    depth = topics.COMMAND_DEPTH if unpromised is None else unpromised
    out: dict[str, set[int]] = {}
    for t, want in heard.items():
        missing = want - recorded[t]
        if t in set(killed) and missing:
            first = min(want)
            published = sorted(want | {s for s in recorded[t] if s >= first})
            missing -= set(published[-depth:]) if depth else set()
        if missing:
            out[t] = missing
    return out


class Rehearsal:
    """One rehearsal graph run (its own port, bag and ROS domain) and a peer on its topics."""

    def __init__(self, folder: Path, *arguments: str, grace: float = 5.0) -> None:
        from diagnostic_msgs.msg import DiagnosticArray
        from geometry_msgs.msg import PointStamped
        from sensor_msgs.msg import JointState

        from ccr_msgs.msg import ControllerState, PlantState, TendonCommand

        folder.mkdir(parents=True, exist_ok=True)
        self.folder = folder
        self.port = folder / "ttyDXL"
        self.bag = folder / "rehearsal.mcap"
        self.launch: NodeProcess = start_process(
            [console_script("ccr-launch"), "rehearsal", f"port:={self.port}",
             f"output:={self.bag}", "record:=true", *arguments, "--grace", str(grace)],
            cwd=folder, name="ccr-launch")
        self.peer = RosPeer("rehearsal_peer", record_depth=1000, receive_times=True)
        self.recording_since = math.inf
        best_effort = {topics.MIDPOINT, topics.SERVO_STATES, topics.SERVO_GOALS}
        for msg_type, topic in ((TendonCommand, topics.TENDON_COMMAND),
                                (ControllerState, topics.CONTROLLER_STATE),
                                (PointStamped, topics.MIDPOINT),
                                (JointState, topics.MOTOR_STATES),
                                (JointState, topics.SERVO_STATES),
                                (JointState, topics.SERVO_GOALS),
                                (PlantState, topics.PLANT_STATE),
                                (DiagnosticArray, topics.DIAGNOSTICS)):
            self.peer.record(msg_type, topic, reliable=topic not in best_effort)

    # ------------------------------------------------------------------ observation
    def got(self, topic: str, since: float = -math.inf) -> list[tuple[float, Any]]:
        return [(t, m) for t, m in self.peer.got(topic) if t >= since]

    def statuses(self, prefix: str, since: float = -math.inf) -> list[tuple[float, Any]]:
        """(receive time, DiagnosticStatus) of every status whose name starts with prefix."""
        return [(t, st) for t, arr in self.got(topics.DIAGNOSTICS, since) for st in arr.status
                if st.name.startswith(prefix)]

    def latest(self, name: str, since: float = -math.inf) -> Any | None:
        found = self.statuses(name, since)
        return found[-1][1] if found else None

    def emulator_servos(self, since: float = -math.inf) -> dict[int, dict[str, str]]:
        """The emulator's latest per-servo registers, by id."""
        out: dict[int, dict[str, str]] = {}
        for _, st in self.statuses(f"/{EMULATOR}: id ", since):
            out[int(st.name.rsplit(" ", 1)[1])] = values(st)
        return out

    def wait(self, predicate: Callable[[], bool], timeout: float, what: str) -> float:
        """Wait for predicate (failing if the launch ended); returns the time it held."""
        deadline = time.monotonic() + timeout
        while not predicate():
            if self.launch.returncode is not None:
                raise AssertionError(f"the launch ended ({self.launch.returncode}) while "
                                     f"waiting for {what}:\n{self.launch.output()[-5000:]}")
            if time.monotonic() > deadline:
                raise TimeoutError(f"timed out after {timeout:.0f} s waiting for {what}\n"
                                   f"{self.launch.output()[-5000:]}")
            time.sleep(0.05)
        return time.monotonic()

    def sim_time(self) -> float:
        """The simulated rig's time (s): the newest plant state's stamp."""
        states = self.peer.got(topics.PLANT_STATE)
        return stamp_ns(states[-1][1]) * 1e-9 if states else 0.0

    def wait_sim(self, seconds: float, timeout: float) -> float:
        """Let `seconds` of the simulated rig's time pass (the plant may run behind the wall
        clock on a loaded machine; a fault of the rig lasts rig time); returns wall time."""
        end = self.sim_time() + seconds
        return self.wait(lambda: self.sim_time() >= end, timeout, f"{seconds} s of sim time")

    def wait_running(self) -> None:
        """The loop is closed: the driver runs on fresh commands and the controller updates."""
        def running() -> bool:
            bus = self.latest(f"/{DRIVER}: bus", time.monotonic() - 1.0)
            return (bus is not None and values(bus).get("state") == "running"
                    and values(bus).get("holding") == "False"
                    and len(self.got(topics.CONTROLLER_STATE, time.monotonic() - 1.0)) > 5)
        self.wait(running, START_TIMEOUT, "the driver running on fresh commands")
        node = self.peer.node

        def recorded() -> bool:
            return all(any(i.node_name == "ccr_recorder"
                           for i in node.get_subscriptions_info_by_topic(t))
                       for t in CHECKED_TOPICS)
        # the bag is judged from here on: what was published before the recorder found a topic
        # cannot be in it (ccr-experiment waits for the same before a run)
        self.recording_since = self.wait(recorded, 30.0, "the recorder on every checked topic")
        time.sleep(1.0)  # the publishers' side of those matches

    def pid(self, node: str) -> int:
        m = re.search(rf"started {node} \(pid (\d+)\)", self.launch.output())
        assert m, f"no pid of {node} in the launch output"
        return int(m.group(1))

    # ------------------------------------------------------------------ fault injection
    def set_parameters(self, node: str, **params: Any) -> None:
        from rcl_interfaces.srv import SetParameters
        from rclpy.parameter import Parameter

        req = SetParameters.Request()
        req.parameters = [Parameter(k, value=v).to_parameter_msg() for k, v in params.items()]
        res = self.peer.call(SetParameters, f"/{node}/set_parameters", req)
        assert all(r.successful for r in res.results), [r.reason for r in res.results]

    def call_trigger(self, name: str) -> str:
        from std_srvs.srv import Trigger

        res = self.peer.call(Trigger, name, Trigger.Request())
        assert res.success, res.message
        return res.message

    def call_set_bool(self, name: str, data: bool) -> str:
        from std_srvs.srv import SetBool

        res = self.peer.call(SetBool, name, SetBool.Request(data=data))
        assert res.success, res.message
        return res.message

    # ------------------------------------------------------------------ the bag
    def bag_stamps(self, topic_list: Iterable[str]) -> dict[str, set[int]]:
        out: dict[str, set[int]] = {t: set() for t in topic_list}
        recorded_as = {topics.resolve(t): t for t in out}  # the graph runs in the root namespace
        for m in BagReader(self.bag).messages(list(out)):
            out[recorded_as[m.topic]].add(stamp_ns(m.message))
        return out

    def bag_marker_frames(self, chosen: Callable[[list[bool]], bool], until: float,
                          timeout: float = 15.0) -> list[int]:
        """Stamps (ns) of the recorded marker frames whose occlusion flags `chosen` picks,
        once the bag holds the frames published up to `until` (monotonic; flushed each s)."""
        deadline = time.monotonic() + max(timeout, until - time.monotonic() + 2.5)
        while True:
            frames = [(stamp_ns(m.message), list(m.message.occluded), m.log_time)
                      for m in BagReader(self.bag).messages([topics.MARKERS])]
            if (frames and frames[-1][2] * 1e-9 >= time.time() - (time.monotonic() - until)
                    or time.monotonic() > deadline):
                return sorted(s for s, occ, _ in frames if chosen(occ))
            time.sleep(1.0)

    def assert_bag_holds_until(self, until: float, timeout: float = 15.0,
                               killed: Iterable[str] = ()) -> int:
        """Every message of CHECKED_TOPICS the peer heard up to `until` (monotonic), from the
        time the recorder was on them, is in the bag, which reads (a torn bag: its flushed
        prefix); returns how many were checked.

        ``killed``: topics whose publisher was killed at `until`. DDS delivers a writer's
        sample to each reader on its own, and repairs a loss from the writer's history, so a
        writer killed mid-stream can leave its newest samples with one reader and not another;
        what it can still promise is every sample older than its history (a reliable keep-last
        writer holds at most COMMAND_DEPTH samples not yet acknowledged). On those topics the
        bag is judged against everything published before the kill (what the peer heard or the
        bag holds: either reader's sample was published), less the newest COMMAND_DEPTH.
        """
        killed = set(killed)
        assert killed <= set(CHECKED_TOPICS), killed
        since = self.recording_since + 1.0
        want = {t: {stamp_ns(m) for tr, m in self.peer.got(t) if since <= tr <= until}
                for t in CHECKED_TOPICS}
        missing: dict[str, set[int]] = {}
        deadline = time.monotonic() + timeout
        while True:
            missing = bag_misses(want, self.bag_stamps(CHECKED_TOPICS), killed)
            if not missing or time.monotonic() > deadline:
                break
            time.sleep(1.0)  # the recorder flushes every flush_period (1 s)
        assert not missing, {t: len(v) for t, v in missing.items()}
        n = sum(len(v) for v in want.values())
        assert n > 0
        return n

    def assert_no_nan(self) -> None:
        """No NaN or inf in any number the peer heard on the graph's streams."""
        for _, m in self.got(topics.TENDON_COMMAND):
            assert finite(m.displacement) and finite(m.tension), m
        for _, m in self.got(topics.CONTROLLER_STATE):
            assert finite([m.x.x, m.x.y, m.x.z, m.error_norm, *m.theta_hat, *m.tau]), m
        for _, m in self.got(topics.MIDPOINT):
            assert finite([m.point.x, m.point.y, m.point.z]), m
        for topic in (topics.MOTOR_STATES, topics.SERVO_STATES, topics.SERVO_GOALS):
            for _, m in self.got(topic):
                assert finite(m.position), (topic, m)
        for _, m in self.got(topics.PLANT_STATE):
            assert finite(m.q) and finite(m.qdot), m

    # ------------------------------------------------------------------ the end
    def interrupt(self, timeout: float = 30.0) -> tuple[int, float]:
        """SIGINT to ccr-launch (as Ctrl-C); (its exit code, seconds until it exited)."""
        t0 = time.monotonic()
        os.kill(self.launch.pid, signal.SIGINT)
        rc = self.launch.wait(timeout)
        return rc, time.monotonic() - t0

    def close(self) -> None:
        self.peer.close()
        self.launch.kill(grace=15.0)
