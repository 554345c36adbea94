"""ccr-experiment's results: a run read from its bag (the analysis worker's job), and the
study's report: the tables, the JSON summary and the figures."""

from __future__ import annotations

import argparse
import json
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ccr_bringup.bag_format import BagError
from ccr_bringup.bag_timing import RunTiming, run_timing
from ccr_bringup.figures import plot_runs, plot_trials
from ccr_bringup.loop_latency import LoopLatency, latency_table, loop_latency
from ccr_bringup.report import truth_table
from ccr_bringup.run_record import RunRecord, load_run
from ccr_bringup.trials import aggregate, trials_table
from ccr_controller.metrics import finite_or_none, table_iii

if TYPE_CHECKING:
    from ccr_bringup.experiment_plan import PlannedRun


def read_run(bag: Path, label: str, duration: float
              ) -> tuple[RunRecord, float, RunTiming | str, LoopLatency | None]:
    """The run in the bag, cut to its first `duration` s (the graph runs on while it is being
    stopped), the stamp of the bag's first controller update, how the graph kept time in
    that window (bag_timing.py; a sentence saying why not where the bag cannot tell), and the
    loop's latency hop by hop (loop_latency.py; None for a loop without midpoints)."""
    run = load_run(bag, label=label)
    try:
        timing: RunTiming | str = run_timing(bag, run.t0, run.t0 + duration)
    except (BagError, ValueError) as exc:
        timing = f"timing unknown: {exc}"
    return run.window(run.t0, run.t0 + duration), run.t0, timing, loop_latency(bag)


@dataclass
class StudyResults:
    """What the study's bags hold, by controller: each trial's run, metrics and summary entry,
    the first trial's loop latency, and the notes for the controller's Table III row."""

    runs: dict[str, list[RunRecord]] = field(default_factory=dict)
    metrics: dict[str, list[dict]] = field(default_factory=dict)
    entries: dict[str, list[dict]] = field(default_factory=dict)
    latencies: dict[str, LoopLatency] = field(default_factory=dict)
    notes: dict[str, str] = field(default_factory=dict)

    def note(self, mode: str, text: str) -> None:
        self.notes[mode] = self.notes.get(mode, "") + text + " "

    def add(self, planned: PlannedRun, run: RunRecord, timing: RunTiming | str,
            latency: LoopLatency | None, truth: np.ndarray | None) -> None:
        """One run read from its bag; its estimates are judged against ``truth`` where they
        are as many."""
        mode = planned.mode
        if latency is not None:
            self.latencies.setdefault(mode, latency)
        judged = truth is not None and run.theta_hat.shape[1:] == truth.shape
        if truth is not None and not judged:
            self.note(mode, f"estimates not judged: {run.theta_hat.shape[1]} of them, the "
                            f"default system has {truth.shape[0]}")
        m = run.metrics(theta_true=truth if judged else None)
        self.runs.setdefault(mode, []).append(run)
        self.metrics.setdefault(mode, []).append(m)
        self.entries.setdefault(mode, []).append({
            "bag": str(planned.bag), "seed": planned.seed, **finite_or_none(m),
            "timing": timing if isinstance(timing, str) else finite_or_none(timing.summary()),
            "loop_latency": None if latency is None else finite_or_none(latency.summary())})


def write_report(args: argparse.Namespace, graph: str, scale: float | None,
                 results: StudyResults,
                 render: Callable[..., Path] = lambda plot, *a, **k: plot(*a, **k)) -> str:
    """The tables (also to <scenario>.txt), <scenario>.json and the figures (each drawn by
    render(plot, ...): the analysis worker's); the text."""
    scenario, out = args.scenario, args.out
    metrics, entries, runs = results.metrics, results.entries, results.runs
    first = {mode: ms[0] for mode, ms in metrics.items()}
    several = args.trials > 1
    parts = [f"{scenario}, {graph} graph, {args.duration:g} s per run"
             + (f", first of {args.trials} trials per controller" if several else ""),
             table_iii(scenario, first, {m: n.strip() for m, n in results.notes.items()}), "",
             "measured vs true midpoint, estimates vs truth (inertia scale "
             f"{'unknown' if scale is None else f'{scale:g}'}):", truth_table(first)]
    if results.latencies:
        parts += ["", "the loop's timing" + (" (first trials)" if several else "") + ":",
                  latency_table(results.latencies)]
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
