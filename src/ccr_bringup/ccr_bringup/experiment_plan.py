"""What ccr-experiment runs: the controllers of --controller, the truth and the seeds of the
graph, the bag of each run, and each run's launch arguments (its own and the user's, from
after ``--``, checked against the graph's). No ROS here."""

from __future__ import annotations

import argparse
import math
from dataclasses import dataclass
from pathlib import Path

from ccr_bringup.launch_cli import chosen_hosts, resolve_launch_file
from ccr_bringup.launch_file import (
    LaunchDescription,
    LaunchFileError,
    load_launch,
    parse_assignments,
)
from ccr_bringup.trials import trial_seeds
from ccr_controller.law import MODES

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



@dataclass(frozen=True)
class PlannedRun:
    """One run of the study: a controller's trial and its bag."""

    mode: str
    trial: int
    seed: int | None
    bag: Path
    #: the run as the output names it ("nominal", or "nominal trial 1 (seed 6)")
    tag: str
    #: the run's label in the bags' records and the figures ("nominal", or "nominal_1")
    label: str


@dataclass(frozen=True)
class StudyPlan:
    """The study ccr-experiment's options describe, checked against the graph."""

    graph: Path
    #: the last run's graph as loaded with its arguments (its namespace, its discovery)
    desc: LaunchDescription
    #: the plant's true inertia scale (None: not a simulated graph)
    scale: float | None
    modes: list[str]
    #: the trials' marker-noise seeds ([None]: one trial, the graph takes no seed)
    seeds: list[int | None]
    passed: dict[str, str]

    def runs(self, out: Path, scenario: str) -> list[PlannedRun]:
        """Every run: each controller's trials in turn."""
        n = len(self.seeds)
        return [PlannedRun(mode, trial, seed, bag_path(out, scenario, mode, trial, n),
                           mode if n == 1 else f"{mode} trial {trial} (seed {seed})",
                           mode if n == 1 else f"{mode}_{trial}")
                for mode in self.modes for trial, seed in enumerate(self.seeds)]


def plan_study(args: argparse.Namespace, passed: dict[str, str]) -> StudyPlan:
    """The study of ccr-experiment's parsed options (args.scenario already set) and the launch
    arguments passed after ``--``; LaunchFileError for anything the graph cannot run, every
    run's launch arguments checked before anything starts."""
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
    seeds: list[int | None] = (list(trial_seeds(first_seed, args.trials))
                               if first_seed is not None else [None])
    desc = declared
    for mode in modes:
        desc = load_launch(graph, launch_arguments(mode, args.scenario, Path("check.mcap"),
                                                   scale, seeds[0], args.namespace,
                                                   args.trajectory, passed),
                           hosts=chosen_hosts())
    return StudyPlan(graph, desc, scale, modes, seeds, passed)
