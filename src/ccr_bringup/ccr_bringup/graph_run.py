"""One graph run of ccr-experiment: the graph started paused, the sim let run once the graph is
wired, and the graph stopped once the controller has run the run's duration of sim time."""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from pathlib import Path

from ccr_bringup.graph_watch import RECORDER_NODE, GraphWatch
from ccr_bringup.launch_cli import chosen_hosts
from ccr_bringup.launch_file import load_launch
from ccr_bringup.supervisor import Supervisor
from ccr_common.progress import RunProgress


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

