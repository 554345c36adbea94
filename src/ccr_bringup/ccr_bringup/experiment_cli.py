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

The parts: experiment_plan.py (what runs, with which launch arguments), graph_run.py and
graph_watch.py (one run of the graph, and the node that watches it), analysis_pool.py (the
worker that reads the bags meanwhile), experiment_report.py (the tables, summary and figures).
"""

from __future__ import annotations

import argparse
import math
import os
import sys
from collections.abc import Callable
from concurrent.futures import Future, ProcessPoolExecutor
from pathlib import Path

from ccr_bringup.analysis_pool import analysis_worker, job_result, normal_priority, submit
from ccr_bringup.experiment_plan import (
    TRAJECTORY_SCENARIO,
    PlannedRun,
    StudyPlan,
    launch_arguments,
    plan_study,
    split_passed_arguments,
)
from ccr_bringup.experiment_report import StudyResults, read_run, write_report
from ccr_bringup.graph_run import missed_start, run_one
from ccr_bringup.graph_watch import GraphWatch
from ccr_bringup.launch_cli import graph_name
from ccr_bringup.launch_file import LaunchFileError, discovery_environment
from ccr_bringup.report import true_parameters
from ccr_bringup.run_record import RunRecordError
from ccr_common.progress import MODES as PROGRESS_MODES
from ccr_controller.law import MODES
from ccr_controller.metrics import PAPER_TABLE_III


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



def check_options(parser: argparse.ArgumentParser, args: argparse.Namespace) -> str | None:
    """What is wrong with the parsed options (None: nothing); sets args.scenario (the
    trajectory's, or regulation by default). Exits through parser.error for --scenario beside
    --trajectory."""
    if args.trajectory is not None:
        if args.scenario is not None:
            parser.error("--trajectory replaces the scenario's reference: give --scenario or "
                         "--trajectory, not both")
        if not args.trajectory.is_file():
            return f"--trajectory: no such file {str(args.trajectory)!r}"
        args.scenario = TRAJECTORY_SCENARIO
    elif args.scenario is None:
        args.scenario = "regulation"
    if not (args.duration > 0 and math.isfinite(args.duration)):
        return "--duration: expected a positive number of seconds"
    if args.trials < 1:
        return "--trials: expected at least 1"
    return None


def main(argv: list[str] | None = None) -> int:
    try:
        own, passed = split_passed_arguments(list(sys.argv[1:] if argv is None else argv))
    except LaunchFileError as exc:
        print(f"{exc}", file=sys.stderr)
        return 2
    parser = build_parser()
    args = parser.parse_args(own)
    problem = check_options(parser, args)
    if problem is not None:
        print(f"ccr-experiment: {problem}", file=sys.stderr)
        return 2
    try:
        plan = plan_study(args, passed)
    except LaunchFileError as exc:
        print(f"ccr-experiment: {exc}", file=sys.stderr)
        return 2
    os.environ.update(discovery_environment(plan.desc, os.environ))  # this node's and the runs'
    worker = analysis_worker()
    truth_job = submit(worker, true_parameters, plan.scale)
    args.out.mkdir(parents=True, exist_ok=True)
    reference = "" if args.trajectory is None else f" ({args.trajectory})"
    given = "".join(f" {k}:={v}" for k, v in passed.items())
    scale, seeds = plan.scale, plan.seeds
    print(f"ccr-experiment: graph {graph_name(plan.graph)}{given}, namespace "
          f"{plan.desc.namespace}, scenario {args.scenario}{reference}, {args.duration:g} s "
          f"per run, {args.trials} trial(s), inertia scale "
          f"{'unknown' if scale is None else f'{scale:g}'}, seeds "
          f"{'-' if seeds[0] is None else seeds}, "
          f"ROS_DOMAIN_ID={os.environ.get('ROS_DOMAIN_ID', '0')}, out {args.out}", flush=True)
    results = StudyResults()
    failed: list[str] = []
    jobs = run_study(args, plan, worker, results, failed)
    truth = job_result(truth_job, true_parameters, scale)
    for planned, first_update, job in jobs:
        try:
            run, bag_t0, timing, latency = job_result(job, read_run, planned.bag, planned.label,
                                                      args.duration)
        except RunRecordError as exc:
            print(f"ccr-experiment: {planned.mode}: {exc}", file=sys.stderr)
            failed.append(f"{planned.mode} trial {planned.trial}")
            continue
        print(f"ccr-experiment: {planned.tag}: "
              f"{timing if isinstance(timing, str) else timing.format()}")
        if latency is not None:
            print(f"ccr-experiment: {planned.tag}: {latency.format()}")
        missed = missed_start(bag_t0, first_update)
        if missed:
            print(f"ccr-experiment: {planned.mode}: {planned.bag}: {missed}", file=sys.stderr)
            failed.append(f"{planned.mode} trial {planned.trial}")
            results.note(planned.mode, f"incomplete bag: {missed}")
        results.add(planned, run, timing, latency, truth)

    def render(plot: Callable[..., Path], *args: object, **kwargs: object) -> Path:
        return job_result(submit(worker, plot, *args, **kwargs), plot, *args, **kwargs)

    try:
        if results.metrics:
            report = write_report(args, graph_name(plan.graph), scale, results, render)
            print()
            print(report)
    finally:
        # waited for: every job is done here, and a pool left to the interpreter's exit
        # hook writes to its closed wake-up pipe (OSError: Bad file descriptor)
        worker.shutdown(wait=True, cancel_futures=True)
    return 1 if failed else 0


def run_study(args: argparse.Namespace, plan: StudyPlan, worker: ProcessPoolExecutor,
              results: StudyResults, failed: list[str]
              ) -> list[tuple[PlannedRun, float | None, Future]]:
    """Every run of the plan in turn, each bag handed to the worker as soon as its run is over;
    per run: the run, the stamp of the first controller update this process saw, and the job
    reading its bag. A run that did not complete is noted in results and named in failed."""
    watch = GraphWatch(plan.desc.namespace)
    jobs: list[tuple[PlannedRun, float | None, Future]] = []
    try:
        for planned in plan.runs(args.out, args.scenario):
            planned.bag.unlink(missing_ok=True)
            arguments = launch_arguments(planned.mode, args.scenario, planned.bag, plan.scale,
                                         planned.seed, args.namespace, args.trajectory,
                                         plan.passed)
            ok, note, first_update = run_one(plan.graph, arguments, args.duration,
                                             _timeout(args), watch, args.quiet,
                                             args.progress, f"{args.scenario} {planned.tag}")
            print(f"ccr-experiment: {planned.tag}: {note}", flush=True)
            jobs.append((planned, first_update,
                         submit(worker, read_run, planned.bag, planned.label, args.duration)))
            if not ok:
                failed.append(planned.tag)
                results.note(planned.mode, f"run incomplete ({planned.tag}): {note}")
    finally:
        watch.close()
        submit(worker, normal_priority)
    return jobs


def _timeout(args: argparse.Namespace) -> float:
    """The wall-clock limit of one run, s."""
    return args.timeout if args.timeout is not None else 20.0 * args.duration + 120.0


if __name__ == "__main__":
    sys.exit(main())
