"""`ccr-experiment`: the comparison study as ROS graph runs, recorded and analysed.

    ccr-experiment --scenario regulation --controller all --duration 20 --out runs/
    ccr-experiment --graph sim --scenario tracking --controller adaptive --duration 2

For each controller: start the graph (a launch file of ccr_bringup, with the recorder),
let it run until the controller's updates span `duration` seconds of simulated time, stop
it (recorder last), then read the bags and print the Table III comparison beside the
paper's values, with a figure and a JSON summary in the output folder. The default graph
`sim_rig` is the rig's (simulated markers through the bridge, the controller's own model,
displacement commands, real time); `sim` is the paper's simulation over topics (lockstep,
one control update per 0.35 ms plant step: exact but about 15 x slower than real time here).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import threading
import time
from pathlib import Path

from ccr_bringup.figures import plot_runs
from ccr_bringup.launch_cli import resolve_launch_file
from ccr_bringup.launch_file import LaunchFileError, load_launch
from ccr_bringup.run_record import RunRecordError, load_run
from ccr_bringup.supervisor import Supervisor
from ccr_common import topics
from ccr_controller.metrics import PAPER_TABLE_III, finite_or_none, table_iii

MODES = ("adaptive", "baseline", "nominal")


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="ccr-experiment", description=__doc__.split("\n\n")[0])
    p.add_argument("--graph", default="sim_rig", help="launch file (default: sim_rig)")
    p.add_argument("--scenario", choices=sorted(PAPER_TABLE_III), default="regulation")
    p.add_argument("--controller", choices=[*MODES, "all"], default="all")
    p.add_argument("--duration", type=float, default=20.0, help="simulated seconds per run")
    p.add_argument("--out", type=Path, default=Path("runs"), help="folder for bags and results")
    p.add_argument("--timeout", type=float, default=None,
                   help="wall-clock limit per run, s (default: 20 x duration + 120)")
    p.add_argument("--quiet", action="store_true", help="do not echo the nodes' output")
    return p


#: topics whose recording a run cannot do without (the recorder must be on them first)
RECORDED = (topics.MARKERS, topics.MIDPOINT, topics.TENDON_COMMAND, topics.CONTROLLER_STATE,
            topics.PLANT_STATE, topics.CLOCK)
RECORDER_NODE = "ccr_recorder"
SIM_PAUSE_SERVICE = "/ccr_sim/pause"


class GraphWatch:
    """A background rclpy node that sees the graph: the stamps of the controller's first and
    latest updates, whether the graph is wired, and the sim's pause service."""

    def __init__(self) -> None:
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from std_srvs.srv import SetBool

        from ccr_msgs.msg import ControllerState

        self._rclpy = rclpy
        self._SetBool = SetBool
        self._context = rclpy.Context()
        rclpy.init(context=self._context)
        self._node = rclpy.create_node("ccr_experiment", context=self._context)
        self.first_update: float | None = None
        self.last_update = -1.0
        self._node.create_subscription(ControllerState, topics.CONTROLLER_STATE, self._on_state,
                                       topics.COMMAND_DEPTH)
        self._pause = self._node.create_client(SetBool, SIM_PAUSE_SERVICE)
        self._executor = SingleThreadedExecutor(context=self._context)
        self._executor.add_node(self._node)
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _on_state(self, msg) -> None:
        t = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
        if self.first_update is None:
            self.first_update = t
        self.last_update = max(self.last_update, t)

    def elapsed(self) -> float:
        """Sim time the controller has run: the stamps of its first and latest updates (its
        reference starts at the first; counted by updates, so a stalled controller or a
        sim that ran ahead does not count)."""
        return -1.0 if self.first_update is None else self.last_update - self.first_update

    def missing(self, ready: tuple[tuple[str, str], ...]) -> list[str]:
        """What is not wired yet: the launch file's (topic, node) subscriptions, the recorder
        on every published topic of RECORDED, and this node on the controller's states."""
        node = self._node
        want = list(ready) + [(t, RECORDER_NODE) for t in RECORDED
                              if node.count_publishers(t) > 0]
        out = [f"{n} on {t}" for t, n in want
               if not any(i.node_name == n for i in node.get_subscriptions_info_by_topic(t))]
        if node.count_publishers(topics.CONTROLLER_STATE) == 0:
            out.append(f"a publisher of {topics.CONTROLLER_STATE}")
        if not self._pause.service_is_ready():
            out.append(f"the service {SIM_PAUSE_SERVICE}")
        return out

    def start_sim(self) -> None:
        """Ask the sim to run (it was started paused); the answer is not waited for."""
        self._pause.call_async(self._SetBool.Request(data=False))

    def _spin(self) -> None:
        while self._context.ok():
            try:
                self._executor.spin_once(timeout_sec=0.1)
            except Exception:  # shutdown while spinning
                return

    def reset(self) -> None:
        self.first_update = None
        self.last_update = -1.0

    def close(self) -> None:
        self._rclpy.shutdown(context=self._context)
        self._thread.join(timeout=2.0)


class RunGate:
    """The supervisor's stop test of one run: wait for the wiring (then settle, then start the
    sim), then for `duration` s of control."""

    SETTLE = 0.5  # s after the wiring is seen, for the last subscriptions to match

    def __init__(self, watch: GraphWatch, ready: tuple[tuple[str, str], ...],
                 duration: float) -> None:
        self.watch, self.ready, self.duration = watch, ready, duration
        self.wired_at: float | None = None
        self.started = False
        self.waiting_for: list[str] = []

    def __call__(self) -> bool:
        if not self.started:
            now = time.monotonic()
            if self.wired_at is None:
                self.waiting_for = self.watch.missing(self.ready)
                if not self.waiting_for:
                    self.wired_at = now
            elif now - self.wired_at >= self.SETTLE:
                self.watch.start_sim()
                self.started = True
            return False
        return self.watch.elapsed() >= self.duration


class _Discard:
    def write(self, _text: str) -> int:
        return 0

    def flush(self) -> None:
        pass


def run_one(graph: Path, mode: str, scenario: str, duration: float, bag: Path,
            timeout: float, watch: GraphWatch, quiet: bool) -> tuple[bool, str]:
    """One graph run; True when it ran `duration` s of sim time from the controller's first
    update (its reference time 0) and stopped cleanly. The sim starts paused and runs once
    the graph is wired, so the recorder has every topic from the first sample on."""
    desc = load_launch(graph, launch_arguments(mode, scenario, bag))
    sup = Supervisor(desc.nodes, out=_Discard() if quiet else sys.stdout, grace=10.0)
    watch.reset()
    gate = RunGate(watch, desc.ready, duration)
    sup.install_signal_handlers()
    sup.start()
    started = time.monotonic()
    outcome = sup.wait(duration=timeout, until=gate)
    wall = time.monotonic() - started
    reached = watch.elapsed() >= duration
    first = "none" if watch.first_update is None else f"{watch.first_update:.2f} s"
    note = (f"{mode}: {max(watch.elapsed(), 0.0):.2f} s of control (first update at sim time "
            f"{first}) in {wall:.1f} s wall ({outcome.reason}); "
            f"exit codes {outcome.returncodes}")
    if not gate.started:
        note += f"; never wired, waiting for: {', '.join(gate.waiting_for)}"
    return reached and outcome.ok, note


def launch_arguments(mode: str, scenario: str, bag: Path) -> dict[str, str]:
    return {"mode": mode, "scenario": scenario, "record": "true", "output": str(bag),
            "start_paused": "true"}


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if not (args.duration > 0 and math.isfinite(args.duration)):
        print("ccr-experiment: --duration: expected a positive number of seconds",
              file=sys.stderr)
        return 2
    timeout = args.timeout if args.timeout is not None else 20.0 * args.duration + 120.0
    modes = list(MODES) if args.controller == "all" else [args.controller]
    try:
        graph = resolve_launch_file(args.graph)
        for mode in modes:  # every launch argument checked before anything starts
            load_launch(graph, launch_arguments(mode, args.scenario, Path("check.mcap")))
    except LaunchFileError as exc:
        print(f"ccr-experiment: {exc}", file=sys.stderr)
        return 2
    args.out.mkdir(parents=True, exist_ok=True)
    print(f"ccr-experiment: graph {graph.stem}, scenario {args.scenario}, {args.duration:g} s "
          f"per run, ROS_DOMAIN_ID={os.environ.get('ROS_DOMAIN_ID', '0')}, out {args.out}",
          flush=True)
    watch = GraphWatch()
    notes: dict[str, str] = {}
    bags: dict[str, Path] = {}
    failed: list[str] = []
    try:
        for mode in modes:
            bag = args.out / f"{args.scenario}_{mode}.mcap"
            bag.unlink(missing_ok=True)
            ok, note = run_one(graph, mode, args.scenario, args.duration, bag, timeout, watch,
                               args.quiet)
            print(f"ccr-experiment: {note}", flush=True)
            bags[mode] = bag
            if not ok:
                failed.append(mode)
                notes[mode] = "run incomplete: " + note
    finally:
        watch.close()
    rows, runs = {}, []
    for mode, bag in bags.items():
        try:
            run = load_run(bag, label=mode)
        except RunRecordError as exc:
            print(f"ccr-experiment: {mode}: {exc}", file=sys.stderr)
            failed.append(mode)
            continue
        # the graph runs on while it is being stopped: the study is the first `duration` s
        run = run.window(run.t[0], run.t[0] + args.duration)
        rows[mode] = run.metrics()
        runs.append(run)
    if rows:
        print()
        print(table_iii(args.scenario, rows, notes))
        summary = {m: {"bag": str(bags[m]), **finite_or_none(rows[m])} for m in rows}
        (args.out / f"{args.scenario}.json").write_text(json.dumps(summary, indent=2))
        figure = plot_runs(runs, args.out / f"{args.scenario}.png",
                           title=f"{args.scenario} ({graph.stem} graph)")
        print(f"\nbags, {args.scenario}.json and {figure.name} in {args.out}")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
