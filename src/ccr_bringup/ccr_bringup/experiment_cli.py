"""`ccr-experiment`: the comparison study as ROS graph runs, recorded and analysed.

    ccr-experiment --scenario regulation --controller all --duration 20 --out runs/
    ccr-experiment --scenario tracking --trials 5 --duration 10 --out runs/
    ccr-experiment --graph sim --scenario tracking --controller adaptive --duration 2
    ccr-experiment --namespace /rig2 ...   # the graph in /rig2, beside others in the domain
    ccr-experiment --trajectory my_path.yaml --controller nominal --duration 10
    ccr-experiment --graph sim_rig ... -- plant_dt:=0.001 capture_latency:=0.03

For each controller (and each trial: marker-noise seeds seed, seed + 1, ...): start the graph
(a launch file of ccr_bringup, with the recorder), let it run until the controller's updates
span `duration` seconds of simulated time, stop it (recorder last), then read the bags and
print the Table III comparison beside the paper's values, the measured midpoint's errors
beside the simulated plant's true midpoint's, the estimates against the true parameters
(the sim's inertia scale x the system's nominal ones), and with several trials each metric's
mean ± std beside the paper's experimental rows; the tables, a JSON summary and figures go
to the output folder. The default graph `sim_rig` is the rig's (simulated markers through
the bridge, the controller's own model, displacement commands, real time); `sim` is the
paper's simulation over topics (lockstep, one control update per 0.35 ms plant step: exact
but far slower than real time: docs/speed.md).

`--trajectory FILE` runs the controller's `scenario: trajectory` on that reference (a
trajectory YAML, ccr_controller/reference.py; regulation's gains, as ccr-simulate's
--trajectory), the bags and reports named `trajectory`. Launch arguments after `--`
(NAME:=VALUE) go to the graph as `ccr-launch` takes them, each checked against the graph's
declared arguments; those ccr-experiment sets itself are refused with the option to use.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import multiprocessing
import os
import signal
import sys
import threading
import time
from collections.abc import Callable
from concurrent.futures import Future, ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path

from ccr_bringup.bag_format import BagError
from ccr_bringup.bag_timing import RunTiming, run_timing
from ccr_bringup.figures import plot_runs, plot_trials
from ccr_bringup.launch_cli import chosen_hosts, graph_name, resolve_launch_file
from ccr_bringup.launch_file import (
    LaunchDescription,
    LaunchFileError,
    discovery_environment,
    load_launch,
    namespace_remaps,
    parse_assignments,
)
from ccr_bringup.recording import NODE_NAME, TAKER_SUFFIX
from ccr_bringup.report import true_parameters, truth_table
from ccr_bringup.rosutil import take_serialized
from ccr_bringup.run_record import RunRecord, RunRecordError, load_run
from ccr_bringup.supervisor import Supervisor
from ccr_bringup.trials import aggregate, trial_seeds, trials_table
from ccr_common import topics
from ccr_common.progress import MODES as PROGRESS_MODES
from ccr_common.progress import RunProgress
from ccr_controller.law import MODES
from ccr_controller.metrics import PAPER_TABLE_III, finite_or_none, table_iii

#: launch arguments of a simulated graph that ccr-experiment sets: the plant's true inertia
#: scale (also the controller's true_inertia_scale: V and the oracle) and the marker-noise seed
SCALE_ARGUMENT = "inertia_scale"
SEED_ARGUMENT = "seed"


#: the graph's scenario argument and the controller's scenario that runs a trajectory file
TRAJECTORY_SCENARIO = "trajectory"
TRAJECTORY_ARGUMENT = "trajectory_file"
#: launch arguments ccr-experiment sets for every run, and the option that sets each
OWN_ARGUMENTS: dict[str, str] = {
    "mode": "--controller",
    "scenario": "--scenario or --trajectory",
    TRAJECTORY_ARGUMENT: "--trajectory",
    "record": "nothing: every run is recorded",
    "output": "--out",
    "start_paused": "nothing: every run starts paused until the graph is wired",
    SCALE_ARGUMENT: "--inertia-scale",
    SEED_ARGUMENT: "--seed (and --trials)",
    "namespace": "--namespace",
}


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="ccr-experiment", description=__doc__.split("\n\n")[0],
        usage="%(prog)s [options] [-- NAME:=VALUE ...]",
        epilog="-- NAME:=VALUE ...: launch arguments passed to the graph (e.g. plant_dt:=0.001 "
               "sim_params:=my.yaml), each one the graph declares")
    p.add_argument("--graph", default="sim_rig", help="launch file (default: sim_rig)")
    p.add_argument("--scenario", choices=sorted(PAPER_TABLE_III), default=None,
                   help="the paper's scenario (default: regulation)")
    p.add_argument("--trajectory", type=Path, default=None, metavar="FILE",
                   help="trajectory YAML as the reference instead of a scenario's (the "
                        "controller's scenario trajectory, regulation's gains)")
    p.add_argument("--controller", choices=[*MODES, "all"], default="all",
                   help="one controller, or all of them (the oracle where the graph is "
                        "simulated)")
    p.add_argument("--duration", type=float, default=20.0, help="simulated seconds per run")
    p.add_argument("--trials", type=int, default=1,
                   help="runs per controller, each with its own marker-noise seed (default: 1)")
    p.add_argument("--seed", type=int, default=None,
                   help="marker-noise seed of the first trial; trial i has seed + i (default: "
                        "the launch file's)")
    p.add_argument("--inertia-scale", type=float, default=None, metavar="S",
                   help="the simulated plant's true inertia over the nominal (default: the "
                        "launch file's); the estimates are judged against S x theta_nominal")
    p.add_argument("--out", type=Path, default=Path("runs"), help="folder for bags and results")
    p.add_argument("--timeout", type=float, default=None,
                   help="wall-clock limit per run, s (default: 20 x duration + 120)")
    p.add_argument("--quiet", action="store_true", help="do not echo the nodes' output")
    p.add_argument("--progress", choices=PROGRESS_MODES, default="auto",
                   help="per-run progress (sim time of control done, ETA) on stderr: 'auto' "
                        "(default) on a terminal outside CI, 'always', 'never'")
    p.add_argument("--namespace", default="",
                   help="ROS namespace of the graph (the launch argument namespace:=NS)")
    return p


#: topics whose recording a run cannot do without (the recorder must be on them first)
RECORDED = (topics.MARKERS, topics.MIDPOINT, topics.TENDON_COMMAND, topics.CONTROLLER_STATE,
            topics.PLANT_STATE, topics.CLOCK)
RECORDER_NODE = NODE_NAME
#: the nodes whose subscriptions are the recorder's (its take mode subscribes on a second one)
RECORDER_SUBSCRIBERS = (RECORDER_NODE, RECORDER_NODE + TAKER_SUFFIX)
#: a run's samples are the controller's state and command of one stamp (run_record.py)
SAMPLE_TOPICS = (topics.CONTROLLER_STATE, topics.TENDON_COMMAND)
#: relative: the sim of this graph's namespace
SIM_PAUSE_SERVICE = "ccr_sim/pause"
#: GraphWatch's node (and, with TAKER_SUFFIX, the node of its states' subscription)
WATCH_NODE = "ccr_experiment"
#: s between two takes of the controller's queued states (GraphWatch)
STATE_TAKE_PERIOD = 0.02
#: the controller's states GraphWatch's queue holds: every state of a take period, also at
#: the lockstep graph's rate in real time (2,857 per s), so none is dropped before it is seen
STATE_QUEUE = 1000


class GraphWatch:
    """A background rclpy node that sees the graph: the stamps of the controller's first and
    latest updates, whether the graph is wired (its subscriptions seen in the ROS graph and the
    recorder's matched to their publishers, from the recorder's /diagnostics), and the sim's
    pause service; in `namespace` (with the graph's clock remap, so it resolves every name as
    the graph's nodes do).

    The controller's states come with every update, about 2,900 per second of sim time in the
    lockstep `sim` graph; woken by the executor for each, this process took half of one of the
    graph's two cores and slowed the graph by about a third (docs/lockstep.md). They are taken
    instead, still serialized, every STATE_TAKE_PERIOD from a subscription on a second node
    the executor never waits on (as the recorder's take mode does), and only the first and the
    last of each take are deserialized: their stamps are all it needs.
    """

    def __init__(self, namespace: str = "/") -> None:
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
        from rclpy.serialization import deserialize_message
        from std_srvs.srv import SetBool

        from ccr_common import qos
        from ccr_msgs.msg import ControllerState

        self._rclpy = rclpy
        self._SetBool = SetBool
        self._deserialize = deserialize_message
        self._context = rclpy.Context()
        rclpy.init(context=self._context)
        remaps = [a for old, new in namespace_remaps(namespace) for a in ("-r", f"{old}:={new}")]
        cli_args = ["--ros-args", *remaps] if remaps else None
        self._node = rclpy.create_node(WATCH_NODE, context=self._context, namespace=namespace,
                                       cli_args=cli_args)
        self.namespace = self._node.get_namespace()
        self.first_update: float | None = None
        self.last_update = -1.0
        #: the recorder's newest status values, by its output (each run has its own bag)
        self.recorder_values: dict[str, dict[str, str]] = {}
        self._recorder_status = f"{self.namespace.rstrip('/')}/{RECORDER_NODE}: recording"
        # the states' subscription: on a node nobody spins, taken in _spin (class docstring)
        self._taker = rclpy.create_node(WATCH_NODE + TAKER_SUFFIX, context=self._context,
                                        namespace=namespace, start_parameter_services=False,
                                        cli_args=cli_args)
        self._ControllerState = ControllerState
        self._states = self._taker.create_subscription(
            ControllerState, topics.CONTROLLER_STATE, lambda _msg: None,
            QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=STATE_QUEUE,
                       reliability=ReliabilityPolicy.RELIABLE), raw=True)
        self._node.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, self._on_diagnostics,
                                       qos.reliable())
        self._pause = self._node.create_client(SetBool, SIM_PAUSE_SERVICE)
        self._executor = SingleThreadedExecutor(context=self._context)
        self._executor.add_node(self._node)
        self._stopping = threading.Event()
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _take_states(self) -> None:
        """Take every queued controller state; the first and latest stamps from them."""
        taken = take_serialized(self._states, self._ControllerState, STATE_QUEUE)
        if not taken:
            return
        if self.first_update is None:
            self.first_update = self._stamp(taken[0][0])
        self.last_update = max(self.last_update, self._stamp(taken[-1][0]))

    def _stamp(self, data: bytes) -> float:
        stamp = self._deserialize(data, self._ControllerState).header.stamp
        return stamp.sec + 1e-9 * stamp.nanosec

    def _on_diagnostics(self, msg) -> None:
        for st in msg.status:
            if st.name == self._recorder_status:
                self.recorder_values[st.hardware_id] = {kv.key: kv.value for kv in st.values}

    def elapsed(self) -> float:
        """Sim time the controller has run: the stamps of its first and latest updates (its
        reference starts at the first; counted by updates, so a stalled controller or a
        sim that ran ahead does not count)."""
        return -1.0 if self.first_update is None else self.last_update - self.first_update

    def missing(self, ready: tuple[tuple[str, str], ...], bag: Path | None = None) -> list[str]:
        """What is not wired yet: the launch file's (topic, node) subscriptions, the recorder
        on every published topic of RECORDED and always on the two that make a sample (the
        controller's states and commands: a publisher this node has not discovered yet must
        not let the run start unrecorded), and this node on the controller's states. A
        subscription in the ROS graph may not have matched its publishers yet (the first
        samples were lost so): with `bag` (the recorder's output), the recorder's status must
        also show each of those subscriptions matched to every publisher this node sees, and
        this node's own subscription must have matched the controller."""
        node = self._node
        name = node.resolve_topic_name  # relative names in this namespace, remaps applied
        recorded = [t for t in RECORDED
                    if t in SAMPLE_TOPICS or node.count_publishers(name(t)) > 0]
        want = [(t, (n,)) for t, n in ready] + [(t, RECORDER_SUBSCRIBERS) for t in recorded]
        out = [f"{ns[0]} on {name(t)}" for t, ns in want
               if not any(i.node_name in ns and i.node_namespace == self.namespace
                          for i in node.get_subscriptions_info_by_topic(name(t)))]
        out += [f"a publisher of {name(t)}" for t in SAMPLE_TOPICS
                if node.count_publishers(name(t)) == 0]
        if bag is not None:
            values = self.recorder_values.get(str(bag))
            if values is None:
                out.append(f"the status of {RECORDER_NODE} recording {bag}")
            else:
                for t in recorded:
                    have = int(values.get(f"publishers {name(t)}", "0"))
                    need = max(node.count_publishers(name(t)), 1)
                    if have < need:
                        out.append(f"{RECORDER_NODE} matched to {need} publisher(s) of "
                                   f"{name(t)} ({have} so far)")
            if self._states.get_publisher_count() == 0:
                out.append(f"this node matched to the publisher of {name(topics.CONTROLLER_STATE)}")
        if not self._pause.service_is_ready():
            out.append(f"the service {self._pause.srv_name}")
        return out

    def start_sim(self) -> None:
        """Ask the sim to run (it was started paused); the answer is not waited for."""
        self._pause.call_async(self._SetBool.Request(data=False))

    def _spin(self) -> None:
        while self._context.ok() and not self._stopping.is_set():
            try:
                self._executor.spin_once(timeout_sec=STATE_TAKE_PERIOD)
                self._take_states()
            except Exception:  # shutdown while spinning
                return

    def reset(self) -> None:
        self.first_update = None
        self.last_update = -1.0
        self.recorder_values.clear()

    def close(self) -> None:
        """Leave the graph: the nodes go before the context, or their endpoints stay in
        other processes' graphs (a later rig in the domain saw this one's subscription)."""
        self._stopping.set()
        self._thread.join(timeout=2.0)
        self._executor.shutdown(timeout_sec=0.0)
        self._taker.destroy_node()
        self._node.destroy_node()
        self._rclpy.shutdown(context=self._context)


class RunGate:
    """The supervisor's stop test of one run: wait for the wiring (then settle, then start the
    sim), then for `duration` s of control."""

    #: s after the wiring is seen: the publishers' side of the matches the recorder reports
    #: (DDS matches each pair from both ends; this node sees only the recorder's end)
    SETTLE = 0.25
    #: s of wall time the graph runs on once `duration` is reached, before it is stopped: the
    #: recorder gets the messages still on their way to it (the controller stops with it, and a
    #: bag that ended a few updates short of `duration` was seen)
    DRAIN = 0.5

    def __init__(self, watch: GraphWatch, ready: tuple[tuple[str, str], ...],
                 duration: float, progress: RunProgress | None = None,
                 active: Callable[[], bool] = lambda: True, bag: Path | None = None) -> None:
        self.watch, self.ready, self.duration = watch, ready, duration
        self.progress = progress
        self.active = active  # true once the graph's lifecycle nodes are active
        self.bag = bag  # the recorder's output: wait for its subscriptions to match
        self.wired_at: float | None = None
        self.reached_at: float | None = None
        self.started = False
        self.waiting_for: list[str] = []

    def __call__(self) -> bool:
        if not self.started:
            now = time.monotonic()
            if self.wired_at is None:
                self.waiting_for = self.watch.missing(self.ready, self.bag)
                if not self.active():
                    self.waiting_for.append("lifecycle nodes active")
                if not self.waiting_for:
                    self.wired_at = now
            elif now - self.wired_at >= self.SETTLE:
                self.watch.start_sim()
                self.started = True
            if self.progress is not None:
                self.progress.update(0.0, "starting" if self.wired_at is None else "wired")
            return False
        elapsed = self.watch.elapsed()
        if self.progress is not None:
            self.progress.update(min(elapsed, self.duration), "running")
        if elapsed < self.duration:
            return False
        if self.reached_at is None:
            self.reached_at = time.monotonic()
        return time.monotonic() - self.reached_at >= self.DRAIN


class _Discard:
    def write(self, _text: str) -> int:
        return 0

    def flush(self) -> None:
        pass


def run_one(graph: Path, arguments: dict[str, str], duration: float, timeout: float,
            watch: GraphWatch, quiet: bool, progress: str = "never",
            label: str | None = None) -> tuple[bool, str, float | None]:
    """One graph run; True when it ran `duration` s of sim time from the controller's first
    update (its reference time 0) and stopped cleanly; the note; the stamp of the first
    update this node saw (the bag must hold it). The sim starts paused and runs once the graph
    is wired, so the recorder has every topic from the first sample on."""
    mode = arguments["mode"]
    # a split graph (CCR_HOST): this host's part; the run waits for the peers on the others
    desc = load_launch(graph, arguments, hosts=chosen_hosts())
    sup = Supervisor(desc.nodes, out=_Discard() if quiet else sys.stdout, grace=10.0,
                     stop_waves=desc.stop, peer_subscriptions=desc.peer_subscriptions,
                     peer_lifecycle=desc.peer_lifecycle, namespace=desc.namespace)
    watch.reset()
    bar = RunProgress(duration, label or mode, mode=progress)
    records = any(n.executable == RECORDER_NODE for n in desc.nodes)
    gate = RunGate(watch, desc.ready, duration, bar, sup.lifecycle_ready.is_set,
                   bag=Path(arguments["output"]) if records else None)
    sup.install_signal_handlers()
    sup.start()
    started = time.monotonic()
    try:
        outcome = sup.wait(duration=timeout, until=gate)
    finally:
        bar.close(max(watch.elapsed(), 0.0), "stopped")
    wall = time.monotonic() - started
    reached = watch.elapsed() >= duration
    first = "none" if watch.first_update is None else f"{watch.first_update:.2f} s"
    note = (f"{max(watch.elapsed(), 0.0):.2f} s of control (first update at sim time "
            f"{first}) in {wall:.1f} s wall ({outcome.reason}); "
            f"exit codes {outcome.returncodes}")
    if not gate.started:
        note += f"; never wired, waiting for: {', '.join(gate.waiting_for)}"
    return reached and outcome.ok, note, watch.first_update


def missed_start(bag_t0: float, first_update: float | None) -> str:
    """Why the bag lacks the run's first controller update ("" when it has it; bag_t0: the
    stamp of its first): the recorder must have matched the controller before the sim
    started."""
    if first_update is None or bag_t0 <= first_update + 1e-6:
        return ""
    return (f"the bag starts at the update of sim time {bag_t0:.4f} s, the controller's first "
            f"was at {first_update:.4f} s: the recorder missed the first updates")


def launch_arguments(mode: str, scenario: str, bag: Path, inertia_scale: float | None = None,
                     seed: int | None = None, namespace: str = "",
                     trajectory: Path | None = None,
                     passed: dict[str, str] | None = None) -> dict[str, str]:
    """The launch arguments of one run (inertia scale, seed, trajectory: only where given;
    ``passed``: the user's, from after ``--``, checked by split_passed_arguments and
    check_passed_arguments)."""
    out = {**(passed or {}), "mode": mode, "scenario": scenario, "record": "true",
           "output": str(bag), "start_paused": "true", "namespace": namespace}
    if trajectory is not None:  # scenario: TRAJECTORY_SCENARIO (main sets it)
        out[TRAJECTORY_ARGUMENT] = str(trajectory.resolve())
    if inertia_scale is not None:
        out[SCALE_ARGUMENT] = repr(float(inertia_scale))
    if seed is not None:
        out[SEED_ARGUMENT] = str(int(seed))
    return out


def split_passed_arguments(argv: list[str]) -> tuple[list[str], dict[str, str]]:
    """ccr-experiment's own arguments, and the launch arguments after ``--`` (NAME:=VALUE);
    LaunchFileError for one that is not NAME:=VALUE or is given twice."""
    if "--" not in argv:
        return argv, {}
    cut = argv.index("--")
    passed: dict[str, str] = {}
    for item in argv[cut + 1:]:
        one = parse_assignments([item], "ccr-experiment: launch argument after --")
        name = next(iter(one))
        if name in passed:
            raise LaunchFileError(f"ccr-experiment: launch argument {name!r} given twice "
                                  "after --")
        passed.update(one)
    return argv[:cut], passed


def check_passed_arguments(desc: LaunchDescription, passed: dict[str, str]) -> None:
    """Each passed launch argument must be one the graph declares and none ccr-experiment sets
    itself; LaunchFileError naming the first that is not."""
    declared = sorted(set(desc.arguments) - {"scenario_dt"})
    for name in passed:
        if name in OWN_ARGUMENTS:
            raise LaunchFileError(f"launch argument {name!r} is set by ccr-experiment for each "
                                  f"run; use {OWN_ARGUMENTS[name]}")
        if name not in declared:
            raise LaunchFileError(f"{desc.source}: declares no argument {name!r} (passed after "
                                  f"--; declared: {', '.join(declared)})")


def graph_truth(desc: LaunchDescription, inertia_scale: float | None,
                seed: int | None) -> tuple[float | None, int | None]:
    """The inertia scale and first seed the runs use: the given ones, else the launch file's
    defaults; None where the graph declares no such argument (it is not simulated). Raises
    LaunchFileError when one is given for a graph that cannot take it."""
    out: list[float | int | None] = []
    for name, value, kind in ((SCALE_ARGUMENT, inertia_scale, float), (SEED_ARGUMENT, seed, int)):
        if name not in desc.arguments:
            if value is not None:
                raise LaunchFileError(f"{desc.source}: declares no argument {name!r}: not a "
                                      f"simulated graph, so --{name.replace('_', '-')} cannot "
                                      "be set")
            out.append(None)
            continue
        text = desc.arguments[name] if value is None else str(value)
        try:
            out.append(kind(text))
        except ValueError:
            raise LaunchFileError(f"{desc.source}: argument {name}: expected a "
                                  f"{kind.__name__}, got {text!r}") from None
    scale, first = out
    if scale is not None and not (scale > 0 and math.isfinite(scale)):
        raise LaunchFileError(f"{desc.source}: {SCALE_ARGUMENT}: expected a positive number, "
                              f"got {scale}")
    return scale, first  # type: ignore[return-value]


def study_modes(controller: str, inertia_scale: float | None) -> list[str]:
    """The controllers of --controller: one, or all (the oracle only where the true inertia
    scale is known: it runs on the true parameters)."""
    if controller != "all":
        return [controller]
    return [m for m in MODES if m != "oracle" or inertia_scale is not None]


def bag_path(out: Path, scenario: str, mode: str, trial: int, trials: int) -> Path:
    """<scenario>_<mode>.mcap for a single trial, <scenario>_<mode>_<trial>.mcap for several."""
    return out / (f"{scenario}_{mode}.mcap" if trials == 1 else
                  f"{scenario}_{mode}_{trial}.mcap")


#: the analysis worker's nice value: below the graph's processes (a run in real time is not
#: slowed much by the analysis of the one before), not at the bottom: at nice 19 beside two
#: busy processes it got about 1.5 % of a core, and the study waited 100 s for its last bags
WORKER_NICE = 5


def _low_priority() -> None:
    """The analysis worker's initializer: a lower CPU priority (WORKER_NICE), then the modules
    its jobs need (matplotlib's import is most of a figure's time). A Ctrl-C at the terminal
    stops the graph, not the analysis."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    os.nice(WORKER_NICE)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot  # noqa: F401

    import ccr_bringup.report  # noqa: F401
    import ccr_bringup.run_record  # noqa: F401


def _normal_priority() -> None:
    """Back to the default priority once the runs are over (where the system allows that)."""
    with contextlib.suppress(OSError):
        os.setpriority(os.PRIO_PROCESS, 0, 0)


def _read_run(bag: Path, label: str, duration: float
              ) -> tuple[RunRecord, float, RunTiming | str]:
    """The run in the bag, cut to its first `duration` s (the graph runs on while it is being
    stopped), the stamp of the bag's first controller update, and how the graph kept time in
    that window (bag_timing.py; a sentence saying why not where the bag cannot tell)."""
    run = load_run(bag, label=label)
    try:
        timing: RunTiming | str = run_timing(bag, run.t0, run.t0 + duration)
    except (BagError, ValueError) as exc:
        timing = f"timing unknown: {exc}"
    return run.window(run.t0, run.t0 + duration), run.t0, timing


def analysis_worker() -> ProcessPoolExecutor:
    """One worker process at a lower priority that reads each bag as soon as its run is over,
    while the next run goes on (spawned: forking a process whose DDS threads run is unsafe)."""
    return ProcessPoolExecutor(max_workers=1, mp_context=multiprocessing.get_context("spawn"),
                               initializer=_low_priority)


def submit(worker: ProcessPoolExecutor, fn: Callable[..., object], *args: object,
           **kwargs: object) -> Future:
    """worker.submit, or a job that failed as a dead worker's would (job_result redoes it)."""
    try:
        return worker.submit(fn, *args, **kwargs)
    except BrokenProcessPool as exc:
        job: Future = Future()
        job.set_exception(exc)
        return job


def job_result(job: Future, again: Callable[..., object], *args: object,
               **kwargs: object) -> object:
    """The job's result; `again(*args, **kwargs)` in this process when the worker died."""
    try:
        return job.result()
    except BrokenProcessPool:
        return again(*args, **kwargs)


def main(argv: list[str] | None = None) -> int:
    try:
        own, passed = split_passed_arguments(list(sys.argv[1:] if argv is None else argv))
    except LaunchFileError as exc:
        print(f"{exc}", file=sys.stderr)
        return 2
    parser = build_parser()
    args = parser.parse_args(own)
    if args.trajectory is not None:
        if args.scenario is not None:
            parser.error("--trajectory replaces the scenario's reference: give --scenario or "
                         "--trajectory, not both")
        if not args.trajectory.is_file():
            print(f"ccr-experiment: --trajectory: no such file {str(args.trajectory)!r}",
                  file=sys.stderr)
            return 2
        args.scenario = TRAJECTORY_SCENARIO
    elif args.scenario is None:
        args.scenario = "regulation"
    if not (args.duration > 0 and math.isfinite(args.duration)):
        print("ccr-experiment: --duration: expected a positive number of seconds",
              file=sys.stderr)
        return 2
    if args.trials < 1:
        print("ccr-experiment: --trials: expected at least 1", file=sys.stderr)
        return 2
    timeout = args.timeout if args.timeout is not None else 20.0 * args.duration + 120.0
    try:
        graph = resolve_launch_file(args.graph)
        declared = load_launch(graph)
        check_passed_arguments(declared, passed)
        if args.trajectory is not None and TRAJECTORY_ARGUMENT not in declared.arguments:
            raise LaunchFileError(f"{graph}: declares no argument {TRAJECTORY_ARGUMENT!r}: "
                                  "--trajectory cannot reach its controller")
        scale, first_seed = graph_truth(declared, args.inertia_scale, args.seed)
        if args.trials > 1 and first_seed is None:
            raise LaunchFileError(f"{graph}: declares no argument {SEED_ARGUMENT!r}: trials "
                                  "would differ in nothing")
        modes = study_modes(args.controller, scale)
        seeds: list[int | None] = (trial_seeds(first_seed, args.trials)
                                   if first_seed is not None else [None])
        for mode in modes:  # every launch argument checked before anything starts
            desc = load_launch(graph, launch_arguments(mode, args.scenario, Path("check.mcap"),
                                                       scale, seeds[0], args.namespace,
                                                       args.trajectory, passed),
                               hosts=chosen_hosts())
        os.environ.update(discovery_environment(desc, os.environ))  # this node's and the runs'
    except LaunchFileError as exc:
        print(f"ccr-experiment: {exc}", file=sys.stderr)
        return 2
    worker = analysis_worker()
    truth_job = submit(worker, true_parameters, scale)
    args.out.mkdir(parents=True, exist_ok=True)
    reference = "" if args.trajectory is None else f" ({args.trajectory})"
    given = "".join(f" {k}:={v}" for k, v in passed.items())
    print(f"ccr-experiment: graph {graph_name(graph)}{given}, namespace {desc.namespace}, "
          f"scenario {args.scenario}{reference}, {args.duration:g} s per run, "
          f"{args.trials} trial(s), inertia scale "
          f"{'unknown' if scale is None else f'{scale:g}'}, seeds "
          f"{'-' if seeds[0] is None else seeds}, "
          f"ROS_DOMAIN_ID={os.environ.get('ROS_DOMAIN_ID', '0')}, out {args.out}", flush=True)
    watch = GraphWatch(desc.namespace)
    notes: dict[str, str] = {}
    planned: list[tuple[str, int, int | None, Path, float | None, str, str,
                        Future[tuple[RunRecord, float, RunTiming | str]]]] = []
    failed: list[str] = []
    try:
        for mode in modes:
            for trial, seed in enumerate(seeds):
                bag = bag_path(args.out, args.scenario, mode, trial, len(seeds))
                bag.unlink(missing_ok=True)
                arguments = launch_arguments(mode, args.scenario, bag, scale, seed,
                                             args.namespace, args.trajectory, passed)
                tag = mode if len(seeds) == 1 else f"{mode} trial {trial} (seed {seed})"
                ok, note, first_update = run_one(graph, arguments, args.duration, timeout,
                                                 watch, args.quiet, args.progress,
                                                 f"{args.scenario} {tag}")
                print(f"ccr-experiment: {tag}: {note}", flush=True)
                label = mode if len(seeds) == 1 else f"{mode}_{trial}"
                planned.append((mode, trial, seed, bag, first_update, tag, label,
                                submit(worker, _read_run, bag, label, args.duration)))
                if not ok:
                    failed.append(tag)
                    notes.setdefault(mode, "")
                    notes[mode] += f"run incomplete ({tag}): {note} "
    finally:
        watch.close()
        submit(worker, _normal_priority)
    truth = job_result(truth_job, true_parameters, scale)
    runs: dict[str, list[RunRecord]] = {}
    metrics: dict[str, list[dict]] = {}
    entries: dict[str, list[dict]] = {}
    for mode, trial, seed, bag, first_update, tag, label, job in planned:
        try:
            run, bag_t0, timing = job_result(job, _read_run, bag, label, args.duration)
        except RunRecordError as exc:
            print(f"ccr-experiment: {mode}: {exc}", file=sys.stderr)
            failed.append(f"{mode} trial {trial}")
            continue
        print(f"ccr-experiment: {tag}: {timing if isinstance(timing, str) else timing.format()}")
        missed = missed_start(bag_t0, first_update)
        if missed:
            print(f"ccr-experiment: {mode}: {bag}: {missed}", file=sys.stderr)
            failed.append(f"{mode} trial {trial}")
            notes[mode] = notes.get(mode, "") + f"incomplete bag: {missed} "
        judged = truth is not None and run.theta_hat.shape[1:] == truth.shape
        if truth is not None and not judged:
            notes[mode] = (notes.get(mode, "") + f"estimates not judged: {run.theta_hat.shape[1]} "
                           f"of them, the default system has {truth.shape[0]} ")
        m = run.metrics(theta_true=truth if judged else None)
        runs.setdefault(mode, []).append(run)
        metrics.setdefault(mode, []).append(m)
        entries.setdefault(mode, []).append({
            "bag": str(bag), "seed": seed, **finite_or_none(m),
            "timing": timing if isinstance(timing, str) else finite_or_none(timing.summary())})
    def render(plot: Callable[..., Path], *args: object, **kwargs: object) -> Path:
        return job_result(submit(worker, plot, *args, **kwargs), plot, *args, **kwargs)

    try:
        if metrics:
            report = write_report(args, graph_name(graph), scale, runs, metrics, entries, notes,
                                  render)
            print()
            print(report)
    finally:
        # waited for: every job is done here, and a pool left to the interpreter's exit
        # hook writes to its closed wake-up pipe (OSError: Bad file descriptor)
        worker.shutdown(wait=True, cancel_futures=True)
    return 1 if failed else 0


def write_report(args: argparse.Namespace, graph: str, scale: float | None,
                 runs: dict[str, list[RunRecord]], metrics: dict[str, list[dict]],
                 entries: dict[str, list[dict]], notes: dict[str, str],
                 render: Callable[..., Path] = lambda plot, *a, **k: plot(*a, **k)) -> str:
    """The tables (also to <scenario>.txt), <scenario>.json and the figures (each drawn by
    render(plot, ...): the analysis worker's); the text."""
    scenario, out = args.scenario, args.out
    first = {mode: ms[0] for mode, ms in metrics.items()}
    several = args.trials > 1
    parts = [f"{scenario}, {graph} graph, {args.duration:g} s per run"
             + (f", first of {args.trials} trials per controller" if several else ""),
             table_iii(scenario, first, {m: n.strip() for m, n in notes.items()}), "",
             "measured vs true midpoint, estimates vs truth (inertia scale "
             f"{'unknown' if scale is None else f'{scale:g}'}):", truth_table(first)]
    summary: dict[str, object]
    if several:
        stats = {mode: aggregate(ms) for mode, ms in metrics.items()}
        parts += ["", f"{args.trials} trials per controller (mean ± std):",
                  trials_table(scenario, stats)]
        summary = {mode: {"trials": entries[mode],
                          "stats": {k: finite_or_none(v.as_dict())
                                    for k, v in stats[mode].items()}}
                   for mode in metrics}
    else:
        summary = {mode: entries[mode][0] for mode in metrics}
    summary["_study"] = {"graph": graph, "scenario": scenario, "duration_s": args.duration,
                         "trials": args.trials, "inertia_scale": scale}
    (out / f"{scenario}.json").write_text(json.dumps(summary, indent=2))
    figures = [render(plot_runs, [rs[0] for rs in runs.values()], out / f"{scenario}.png",
                      title=f"{scenario} ({graph} graph)")]
    if several:
        figures.append(render(plot_trials, runs, out / f"{scenario}_trials.png",
                              title=f"{scenario} ({graph} graph), {args.trials} trials: "
                                    "gray each, black the mean"))
    text = "\n".join(parts)
    (out / f"{scenario}.txt").write_text(text + "\n")
    written = ["bags", f"{scenario}.txt", f"{scenario}.json", *(f.name for f in figures)]
    return text + f"\n\n{', '.join(written[:-1])} and {written[-1]} in {out}"


if __name__ == "__main__":
    sys.exit(main())
