"""`ccr-analyze`: Table III metrics and figures of recorded or offline runs.

    ccr-analyze bags/regulation_adaptive.mcap bags/regulation_nominal.mcap --scenario regulation
    ccr-analyze run_adaptive.npz --skip 2 --figure run.png --json
    ccr-analyze bags/tracking.mcap --shape-figure shapes.png --snapshots 4

Each RUN is a bag of ccr_recorder or `ros2 bag record` (a .mcap file or a rosbag2 bag folder:
/ccr/controller_state and /ccr/tendon_command) or a `ccr-simulate --output` file (.npz); all
go through the same metrics code as ccr-simulate. Rows are named by the run's controller mode
(or the file name when two runs share a mode). A bag of a simulated graph also has the
plant's truth (/ccr/plant_state): the true midpoint's errors are printed beside the measured
one's, and the rig loop's latency hop by hop from the publish times (loop_latency.py: midpoints
answered, late updates, midpoint -> command and command -> applied). With --true-inertia-scale
S (the
sim's inertia_scale) the estimates are judged against S x the system's nominal parameters.
With --shape-figure, the first run's bag also gives a figure of the rig's shapes: a few
snapshots of the backbone curves recorded on /ccr/shape (or --shape-topic, e.g.
/ccr/shape_estimate of the bridge), with the midpoint and the reference at each.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

from ccr_bringup.bag_format import BagError
from ccr_bringup.figures import plot_runs, plot_shapes
from ccr_bringup.loop_latency import LoopLatency, loop_latency
from ccr_bringup.report import true_parameters, truth_table
from ccr_bringup.run_record import RunRecord, RunRecordError, load_run
from ccr_bringup.shape_record import snapshots
from ccr_common import topics
from ccr_controller.metrics import PAPER_TABLE_III, finite_or_none, table_iii


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="ccr-analyze", description=__doc__.split("\n\n")[0])
    p.add_argument("runs", nargs="+", type=Path, metavar="RUN",
                   help=".mcap, bag folder or .npz runs")
    p.add_argument("--scenario", choices=sorted(PAPER_TABLE_III),
                   help="print the paper's Table III values of this scenario beside")
    p.add_argument("--skip", type=float, default=0.0, metavar="T",
                   help="leave out the first T seconds of each run (from its first sample)")
    p.add_argument("--figure", type=Path, help="write a comparison figure (.png/.pdf/.svg)")
    p.add_argument("--json", action="store_true", help="print the metrics as one JSON object")
    p.add_argument("--true-inertia-scale", type=float, default=None, metavar="S",
                   help="the plant's true inertia over the nominal (the sim's inertia_scale): "
                        "judge the estimates against S x theta_nominal (default: unknown, not "
                        "judged)")
    p.add_argument("--shape-figure", type=Path, metavar="FIG",
                   help="write the rig's shapes recorded in the first RUN (a bag) as a figure")
    p.add_argument("--shape-topic", default=topics.SHAPE, metavar="TOPIC",
                   help=f"the bag's shape topic (default {topics.SHAPE}: the sim's true shape; "
                        f"{topics.SHAPE_ESTIMATE}: the bridge's estimate)")
    p.add_argument("--snapshots", type=int, default=4, metavar="N",
                   help="instants drawn in the shape figure, spread over the run (default 4)")
    return p


def row_names(runs: list[RunRecord]) -> list[str]:
    """The controller mode where it names one run, else the run's label."""
    modes = [r.mode for r in runs]
    return [r.mode if r.mode and modes.count(r.mode) == 1 else r.label for r in runs]


def _latency(path: Path) -> LoopLatency | None:
    """The loop's latency of a bag run (None for an offline .npz run or a loop without
    midpoints)."""
    if path.suffix.lower() == ".npz":
        return None
    return loop_latency(path)


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if not (args.skip >= 0.0 and math.isfinite(args.skip)):
        print("ccr-analyze: --skip: expected a non-negative number of seconds", file=sys.stderr)
        return 2
    scale = args.true_inertia_scale
    if scale is not None and not (scale > 0.0 and math.isfinite(scale)):
        print("ccr-analyze: --true-inertia-scale: expected a positive number", file=sys.stderr)
        return 2
    if args.snapshots < 1:
        print("ccr-analyze: --snapshots: expected at least 1", file=sys.stderr)
        return 2
    if args.shape_figure is not None and args.runs[0].suffix.lower() != ".mcap":
        print(f"ccr-analyze: --shape-figure: {args.runs[0]} is not a bag (.mcap); shapes are "
              "recorded only by a graph run", file=sys.stderr)
        return 2
    try:
        runs = [load_run(p) for p in args.runs]
        shapes = (snapshots(args.runs[0], args.snapshots, args.shape_topic)
                  if args.shape_figure is not None else None)
    except RunRecordError as exc:
        print(f"ccr-analyze: {exc}", file=sys.stderr)
        return 2
    try:
        widths = {r.theta_hat.shape[1] for r in runs if r.theta_hat.ndim == 2}
        if len(widths) > 1 and scale is not None:
            raise ValueError(f"the runs estimate different numbers of parameters "
                             f"({sorted(widths)})")
        truth = true_parameters(scale, widths.pop() if widths else 0)
    except ValueError as exc:
        print(f"ccr-analyze: --true-inertia-scale: {exc}", file=sys.stderr)
        return 2
    if args.skip > 0.0:
        runs = [r.window(r.t[0] + args.skip) for r in runs]
    empty = [r.label for r in runs if len(r.t) == 0]
    if empty:
        print(f"ccr-analyze: no samples left after --skip in {', '.join(empty)}", file=sys.stderr)
        return 2
    names = row_names(runs)
    rows = {n: r.metrics(theta_true=truth) for n, r in zip(names, runs, strict=True)}
    try:
        latencies = {n: lat for n, p in zip(names, args.runs, strict=True)
                     if (lat := _latency(p)) is not None}
    except BagError as exc:
        print(f"ccr-analyze: {exc}", file=sys.stderr)
        return 2
    if args.json:
        payload = {n: {"file": str(p), "samples": len(r.t), "duration_s": float(r.t[-1] - r.t[0]),
                       **finite_or_none(rows[n]),
                       "loop_latency": (finite_or_none(latencies[n].summary())
                                        if n in latencies else None)}
                   for n, r, p in zip(names, runs, args.runs, strict=True)}
        print(json.dumps(payload, indent=2))
    else:
        for n, r, p in zip(names, runs, args.runs, strict=True):
            print(f"{n}: {p} ({len(r.t)} samples over {r.t[-1] - r.t[0]:.3f} s)")
        print()
        print(table_iii(args.scenario, rows))
        print()
        print("measured vs true midpoint, estimates vs truth (inertia scale "
              f"{'unknown' if scale is None else f'{scale:g}'}):")
        print(truth_table(rows))
        for n, lat in latencies.items():
            print()
            print(f"{n}: {lat.format()}")
    if args.figure is not None:
        for run, name in zip(runs, names, strict=True):
            run.label = name
        written = plot_runs(runs, args.figure, title=args.scenario or "")
        print(f"figure: {written}", file=sys.stderr)
    if shapes is not None:
        written = plot_shapes(shapes, args.shape_figure, title=f"{names[0]}: shapes on "
                              f"{args.shape_topic}")
        print(f"shape figure: {written} ({len(shapes.snapshots)} snapshots)", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
