"""The rehearsal graph split across hosts (network namespaces), watched from the control host
and from the bus host.

How the rehearsal's pieces split (graphs/rehearsal.graph.yaml, `host:`):

- capture: the simulator. It is the capture system (its markers go to the bridge over the
  link) and the rig's mechanics: it reads the servos' shaft angles (`/ccr/servo_states`) from
  the bus host, as the real tendons are wound by the real servos. A cut of the capture link so
  also freezes the simulated mechanics at the last shaft angles it heard.
- control: bridge, controller, recorder (the bag is written here).
- bus: the emulated AX-12A bus and the driver: the emulator's pseudo-terminal is a local
  device, as a USB adapter is.

Each host runs `ccr-launch rehearsal --host NAME` in its own namespace; the launcher picks
SUBNET discovery for a part of a split graph, and non-blocking UDP sends. Observers
(observer.py, one process per host: Fast DDS takes a process's addresses from the namespace of
its first participant) watch on the control and the bus host, as a person at each PC would,
with the launcher's DDS settings: an observer on a host whose link is cut must go on hearing
that host's nodes.
"""

from __future__ import annotations

import json
import math
import sys
import threading
import time
from collections.abc import Callable, Iterable
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np
import yaml
from netns import Network

from ccr_bringup.bag_reader import BagReader
from ccr_bringup.launch_file import (
    DISCOVERY_RANGE_ENV,
    NON_BLOCKING_TRANSPORTS,
    SPLIT_GRAPH_DISCOVERY,
    TRANSPORTS_ENV,
)
from ccr_bringup.run_record import from_bag
from ccr_common import topics
from ccr_common.stamps import to_ns
from ccr_model.paths import package_share_file
from rehearsal_graph import CHECKED_TOPICS, finite, level, stamp_ns, values
from ros_helpers import NodeProcess, console_script

HOSTS = ("capture", "control", "bus")
START_TIMEOUT = 180.0
DRIVER = "ccr_dynamixel_driver"
EMULATOR = "ccr_dynamixel_emulator"
CONTROLLER = "ccr_controller"
#: how the controller's log says it latched a fault (ccr_controller/node.py)
CONTROLLER_FAULT = "controller fault, commanding zero tension"
IDS = (1, 2, 3)
#: the driver's timeouts in these tests: command_timeout as shipped, torque off after 1 s
#: (shipped: 2 s), shorter than the 2 s capture cut, so that one cut shows both
COMMAND_TIMEOUT = 0.25
TORQUE_OFF_TIMEOUT = 1.0


OBSERVER = Path(__file__).resolve().parent / "observer.py"
#: the observers' DDS settings: those the launcher gives a part of a split graph
OBSERVER_ENV = {DISCOVERY_RANGE_ENV: SPLIT_GRAPH_DISCOVERY, TRANSPORTS_ENV: NON_BLOCKING_TRANSPORTS}


class Observer:
    """observer.py on a host: what it received, by topic, as (monotonic time, message)."""

    def __init__(self, net: Network, host: str, specs: Iterable[str]) -> None:
        self.proc = net.start(host, [sys.executable, OBSERVER, "--name", f"{host}_observer",
                                     *specs], name=f"observer-{host}",
                              extra_env=OBSERVER_ENV)
        self._offset = 0
        self._rest = b""
        self._lock = threading.Lock()
        self.messages: dict[str, list[tuple[float, Any]]] = {}

    def _read(self) -> None:
        with self._lock, open(self.proc.log_path, "rb") as f:
            f.seek(self._offset)
            data = f.read()
            self._offset += len(data)
            lines = (self._rest + data).split(b"\n")
            self._rest = lines.pop()
            for line in lines:
                if not line.startswith(b"{"):
                    continue  # a log line of rclpy's
                entry = json.loads(line, object_hook=lambda d: SimpleNamespace(**d))
                self.messages.setdefault(entry.topic, []).append((entry.t, entry.msg))

    def got(self, topic: str) -> list[tuple[float, Any]]:
        self._read()
        return list(self.messages.get(topic, []))


def driver_params(folder: Path) -> Path:
    """The shipped driver parameters with TORQUE_OFF_TIMEOUT."""
    import ccr_dynamixel_driver

    shipped = package_share_file(ccr_dynamixel_driver.__file__, "ccr_dynamixel_driver",
                                 "config/driver.yaml")
    data = yaml.safe_load(Path(shipped).read_text())
    params = data["/**"]["ros__parameters"]
    assert params["command_timeout"] == COMMAND_TIMEOUT
    params["torque_off_timeout"] = TORQUE_OFF_TIMEOUT
    path = folder / "driver.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


class SplitRehearsal:
    """`ccr-launch rehearsal` split over the hosts of `net`, with a peer on control and bus."""

    def __init__(self, net: Network, folder: Path, *arguments: str) -> None:
        from diagnostic_msgs.msg import DiagnosticArray
        from geometry_msgs.msg import PointStamped
        from sensor_msgs.msg import JointState

        from ccr_msgs.msg import CommandApplied, ControllerState, MarkerArray, TendonCommand

        folder.mkdir(parents=True, exist_ok=True)
        self.net, self.folder = net, folder
        self.port = folder / "ttyDXL"
        self.arguments = [f"port:={self.port}", "record:=true",
                          f"driver_params:={driver_params(folder)}", *arguments]
        self.launches: dict[str, NodeProcess] = {}
        self.bags: list[Path] = []
        for host in ("bus", "capture", "control"):
            self.start(host)
        best_effort = {topics.MIDPOINT, topics.MARKERS, topics.SERVO_GOALS}
        wanted = {"control": ((TendonCommand, topics.TENDON_COMMAND),
                              (ControllerState, topics.CONTROLLER_STATE),
                              (PointStamped, topics.MIDPOINT), (MarkerArray, topics.MARKERS),
                              (JointState, topics.MOTOR_STATES),
                              (DiagnosticArray, topics.DIAGNOSTICS)),
                  "bus": ((CommandApplied, topics.COMMAND_APPLIED),
                          (TendonCommand, topics.TENDON_COMMAND),
                          (JointState, topics.SERVO_GOALS),
                          (DiagnosticArray, topics.DIAGNOSTICS))}
        self.peers = {
            host: Observer(net, host, [f"{t}:{m.__module__.split('.')[0]}/msg/{m.__name__}:"
                                       f"{'best_effort' if t in best_effort else 'reliable'}"
                                       for m, t in subs])
            for host, subs in wanted.items()}
        self.recording_since = math.inf

    def start(self, host: str) -> NodeProcess:
        """(Re)start host's part of the graph; the control host writes a new bag each time."""
        extra = []
        if host == "control":
            bag = self.folder / f"control_{len(self.bags)}.mcap"
            self.bags.append(bag)
            extra = [f"output:={bag}"]
        proc = self.net.start(host, [console_script("ccr-launch"), "rehearsal", "--host", host,
                                     *self.arguments, *extra, "--grace", "5"],
                              name=f"ccr-launch-{host}", cwd=self.folder)
        self.launches[host] = proc
        return proc

    # ------------------------------------------------------------------ observation
    def got(self, host: str, topic: str, since: float = -math.inf) -> list[tuple[float, Any]]:
        return [(t, m) for t, m in self.peers[host].got(topic) if t >= since]

    def statuses(self, host: str, prefix: str,
                 since: float = -math.inf) -> list[tuple[float, Any]]:
        return [(t, st) for t, arr in self.got(host, topics.DIAGNOSTICS, since)
                for st in arr.status if st.name.startswith(prefix)]

    def driver_bus(self, since: float = -math.inf) -> dict[str, str] | None:
        """The driver's newest bus status seen on the bus host: values, _level, _message."""
        found = self.statuses("bus", f"/{DRIVER}: bus", since)
        if not found:
            return None
        st = found[-1][1]
        return {**values(st), "_level": str(level(st)), "_message": st.message}

    def torque(self, since: float) -> dict[int, str]:
        """The emulated servos' newest Torque Enable registers since `since`, by id."""
        out: dict[int, str] = {}
        for _, st in self.statuses("bus", f"/{EMULATOR}: id ", since):
            out[int(st.name.rsplit(" ", 1)[1])] = values(st)["torque_enable"]
        return out

    def error_mm(self, since: float) -> float:
        errs = sorted(m.error_norm for _, m in self.got("control", topics.CONTROLLER_STATE,
                                                         since))
        return 1e3 * errs[len(errs) // 2] if errs else math.inf

    def applied_stamps(self, since: float = -math.inf) -> list[tuple[float, int]]:
        """(receive time, stamp ns) of every command the driver applied, seen on the bus."""
        return [(t, stamp_ns(m)) for t, m in self.got("bus", topics.COMMAND_APPLIED, since)]

    def assert_applied_fresh(self, since: float = -math.inf) -> int:
        """Every command the driver applied (seen on the bus host) took effect within
        command_timeout (and the bus write's few ms) of the capture it answers: no stale
        command was applied, resent or re-sent. Returns how many were checked."""
        late = [(stamp_ns(m), 1e-9 * (to_ns(m.applied) - stamp_ns(m)))
                for _, m in self.got("bus", topics.COMMAND_APPLIED, since)]
        stale = [(s, age) for s, age in late if age > COMMAND_TIMEOUT + 0.05]
        assert not stale, f"{len(stale)} stale commands applied (stamp ns, age s): {stale[:3]}"
        return len(late)

    def wait(self, predicate: Callable[[], bool], timeout: float, what: str,
             hosts: Iterable[str] = HOSTS) -> float:
        deadline = time.monotonic() + timeout
        while not predicate():
            for h in hosts:
                if self.launches[h].returncode is not None:
                    raise AssertionError(f"the {h} host's launch ended "
                                         f"({self.launches[h].returncode}) while waiting for "
                                         f"{what}:\n{self.launches[h].output()[-5000:]}")
            fault = self.controller_fault()
            if fault:
                raise AssertionError(f"the controller latched a fault while waiting for "
                                     f"{what}: {fault}")
            if time.monotonic() > deadline:
                raise TimeoutError(f"timed out after {timeout:.0f} s waiting for {what}\n"
                                   + "\n".join(f"--- {h}:\n{self.launches[h].output()[-3000:]}"
                                               for h in HOSTS))
            time.sleep(0.05)
        return time.monotonic()

    def controller_fault(self) -> str:
        """The controller's latched fault as its log line says it ("": none). It holds the
        displacements and answers no midpoint until reset: every later wait of the loop would
        only time out."""
        launch = self.launches.get("control")
        out = launch.output() if launch is not None else ""
        at = out.find(CONTROLLER_FAULT)
        return out[at:].splitlines()[0] if at >= 0 else ""

    def running(self, since: float) -> bool:
        bus = self.driver_bus(since)
        return (bus is not None and bus.get("state") == "running"
                and bus.get("holding") == "False"
                and len(self.got("control", topics.CONTROLLER_STATE, since)) > 5)

    def wait_running(self, timeout: float = START_TIMEOUT) -> float:
        t = self.wait(lambda: self.running(time.monotonic() - 1.0), timeout,
                      "the driver running on fresh commands across the hosts")
        self.recording_since = self.wait_recording(self.launches["control"])
        return t

    def wait_recording(self, launch: NodeProcess) -> float:
        """Once the control host's recorder subscribes to every checked topic (its log says
        so) and 1.5 s more for the matches: the bag is judged from then on."""
        self.wait(lambda: all(f"recording {topics.resolve(tp)} " in launch.output()
                              for tp in CHECKED_TOPICS), 30.0,
                  "the recorder on every checked topic")
        time.sleep(1.5)
        return time.monotonic()

    # ------------------------------------------------------------------ checks
    def assert_no_nan(self) -> None:
        for _, m in self.got("control", topics.TENDON_COMMAND):
            assert finite(m.displacement) and finite(m.tension), m
        for _, m in self.got("control", topics.CONTROLLER_STATE):
            assert finite([m.x.x, m.x.y, m.x.z, m.error_norm, *m.theta_hat, *m.tau]), m
        for _, m in self.got("control", topics.MIDPOINT):
            assert finite([m.point.x, m.point.y, m.point.z]), m
        for _, m in self.got("control", topics.MOTOR_STATES):
            assert finite(m.position), m
        for _, m in self.got("bus", topics.COMMAND_APPLIED):
            assert finite(m.displacement), m
        for _, m in self.got("bus", topics.SERVO_GOALS):
            assert finite(m.position), m

    def assert_bag_holds(self, bag: Path, since: float, until: float,
                         timeout: float = 15.0) -> int:
        """Every message of CHECKED_TOPICS the control host's observer heard in [since,
        until] is in `bag` (what reached the control host, the recorder kept)."""
        want = {t: {stamp_ns(m) for tr, m in self.peers["control"].got(t)
                    if since <= tr <= until}
                for t in CHECKED_TOPICS}
        deadline = time.monotonic() + timeout
        while True:
            have: dict[str, set[int]] = {t: set() for t in CHECKED_TOPICS}
            recorded_as = {topics.resolve(t): t for t in CHECKED_TOPICS}
            for m in BagReader(bag).messages(list(CHECKED_TOPICS)):
                have[recorded_as[m.topic]].add(stamp_ns(m.message))
            missing = {t: want[t] - have[t] for t in CHECKED_TOPICS if want[t] - have[t]}
            if not missing or time.monotonic() > deadline:
                break
            time.sleep(1.0)  # the recorder flushes every second
        assert not missing, {t: len(v) for t, v in missing.items()}
        n = sum(len(v) for v in want.values())
        assert n > 0
        return n

    def close(self) -> None:
        for peer in self.peers.values():
            peer.proc.kill()
        for proc in self.launches.values():
            proc.kill(grace=15.0)


def non_finite(bag: Path) -> dict[str, int]:
    """Every numeric field of every message in the bag that is not finite, counted by
    topic.field (empty: none)."""
    out: dict[str, int] = {}

    def walk(value: Any, path: str) -> None:
        if isinstance(value, SimpleNamespace):
            for k, v in vars(value).items():
                walk(v, f"{path}.{k}")
        elif hasattr(value, "tolist"):
            walk(value.tolist(), path)
        elif isinstance(value, (list, tuple)):
            for v in value:
                walk(v, path)
        elif isinstance(value, float) and not math.isfinite(value):
            out[path] = out.get(path, 0) + 1

    for m in BagReader(bag).messages():
        walk(m.message, m.topic)
    return out


def true_error_mm(bag: Path) -> tuple[np.ndarray, np.ndarray]:
    """The simulated plant's true midpoint error |x_d - x_true| [mm] over the controller's run
    in the bag (run_record: x_d between the controller's updates), by plant stamp [s, system
    clock]."""
    run = from_bag(bag)
    assert run.plant_t is not None and run.plant_x is not None, "no plant states in the bag"
    keep = (run.plant_t >= run.t[0]) & (run.plant_t <= run.t[-1])
    tp, xp = run.plant_t[keep], run.plant_x[keep]
    desired = np.column_stack([np.interp(tp, run.t, run.x_d[:, k]) for k in range(3)])
    return tp, 1e3 * np.linalg.norm(desired - xp, axis=1)


def rms_over(t: np.ndarray, err: np.ndarray, start: float, width: float = 1.0) -> float:
    """The RMS of err over the samples with start <= t < start + width (NaN: none)."""
    k = (t >= start) & (t < start + width)
    return float(np.sqrt(np.mean(err[k] ** 2))) if k.any() else math.nan


def first_rms_below(t: np.ndarray, err: np.ndarray, start: float, level: float,
                    width: float = 1.0) -> float:
    """The first sample time s >= start at which the RMS of err over [s, s + width) is below
    level (inf: never, within the samples)."""
    for s in t[(t >= start) & (t <= t[-1] - width)]:
        if rms_over(t, err, s, width) < level:
            return float(s)
    return math.inf


def answered(bag: Path, since_ns: int, until_ns: int) -> tuple[int, int, list[float]]:
    """From the control host's bag: midpoints published in the window, those a command
    answered (same stamp), and the midpoint-to-command latencies [ms] by publish times."""
    mids: dict[int, int] = {}
    cmds: dict[int, int] = {}
    for m in BagReader(bag).messages([topics.resolve(topics.MIDPOINT),
                                      topics.resolve(topics.TENDON_COMMAND)]):
        target = mids if m.topic.endswith(topics.MIDPOINT) else cmds
        target.setdefault(stamp_ns(m.message), m.publish_time)
    window = {s: p for s, p in mids.items() if since_ns <= p <= until_ns}
    lat = sorted(1e-6 * (cmds[s] - p) for s, p in window.items() if s in cmds)
    return len(window), len(lat), lat
