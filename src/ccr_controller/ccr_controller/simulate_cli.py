"""ccr-simulate: the paper's simulation study offline (plant and controller in one process).

    ccr-simulate --scenario regulation --controller all --duration 20

Prints per run the full-run and tail (t >= 2 s) RMSE, the final error, TV_e, TV_S, the
saturation events (all, before and after 1 s), the samples at the tension bound, the final
estimates against the truth, steps, wall_s and real_time_factor; ``--controller all`` runs the
adaptive, nominal and baseline controllers and the oracle (the nominal law with the plant's
true parameters) with identical Lambda, K_s and dt, and prints a Table III-style comparison
beside the paper's values. Units: RMSE, TV_e and the final error in mm of ||e||, TV_S in mm of
||S||. ``--adaptation`` picks the adaptive mode's law: ``composite`` (default) or ``paper``
(eq. 46, the default with ``--gains paper`` for the reproduction of Table III).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np
import yaml

from ccr_common.progress import MODES as PROGRESS_MODES
from ccr_common.progress import RunProgress
from ccr_model import config as model_config
from ccr_model import statics
from ccr_model.plant import INTEGRATORS
from ccr_model.rig import SAMPLE_PERIOD, TENSION_BOUND

from .adaptation import COMPOSITE, PAPER
from .gains import GAIN_SETS
from .kernel import ADAPTATION_LAWS
from .law import MODES
from .metrics import METRIC_KEYS, finite_or_none, table_iii
from .params import SCHEMES, validate
from .reference import REFERENCE_FRAMES, ReferenceConfigError, load_reference
from .simulation import (
    STATE_SOURCES,
    SimulationConfig,
    SimulationResult,
    rig_parameters,
    simulate,
)

PRINTED = (*METRIC_KEYS, "rhoA_ratio", "rhoJx_ratio", "theta_ratio_min", "theta_ratio_max",
           "steps", "wall_s", "real_time_factor")


def _positive(text: str) -> float:
    value = float(text)
    if not (math.isfinite(value) and value > 0.0):
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text}")
    return value


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="ccr-simulate", description=__doc__.split("\n\n")[0])
    p.add_argument("--system", type=Path, default=None,
                   help="system YAML (default: ccr_model's config/ccr_two_arm.yaml)")
    p.add_argument("--scenario", choices=("regulation", "tracking"), default="regulation")
    p.add_argument("--controller", choices=(*MODES, "all"), default="adaptive")
    p.add_argument("--duration", type=_positive, default=20.0, help="simulated time, s")
    p.add_argument("--dt", type=_positive, default=None,
                   help="plant step, s (default: the scenario's, 3.5e-4 / 4e-4)")
    p.add_argument("--control-period", type=_positive, default=None,
                   help="controller period, s (default: every plant step)")
    p.add_argument("--gains", choices=tuple(GAIN_SETS), default=None,
                   help="gain set: 'tuned' (default with --state-source plant), 'two_dof' or "
                        "'model' (the model source's schemes: the default is the --scheme's) or "
                        "'paper' (Table II read in SI)")
    p.add_argument("--reference-frame", choices=REFERENCE_FRAMES, default="equilibrium",
                   help="'equilibrium' (default): the scenario's motion relative to this model's "
                        "rest midpoint; 'paper': the paper's absolute coordinates")
    p.add_argument("--trajectory", type=Path, default=None,
                   help="trajectory YAML replacing the scenario's reference (gains and dt stay "
                        "the scenario's)")
    p.add_argument("--state-source", choices=STATE_SOURCES, default="plant")
    p.add_argument("--measurement-period", type=_positive, default=SAMPLE_PERIOD,
                   help="model state source: midpoint sampling period, s (25 Hz rig)")
    p.add_argument("--scheme", choices=SCHEMES, default=None,
                   help="model state source: two_dof (default) or paper (the measured midpoint "
                        "held over each period)")
    p.add_argument("--command-delay", type=_non_negative, default=0.0,
                   help="model state source: s from a measurement to its command taking effect "
                        "at the servos (default 0: perfect sensing, no pipeline)")
    p.add_argument("--no-servo-motion", action="store_true",
                   help="model state source: the servos reach their goals at once (default: the "
                        "AX-12A's lag and speed)")
    p.add_argument("-p", "--controller-param", action="append", default=[], metavar="NAME=VALUE",
                   help="model state source: a controller node parameter (YAML value), e.g. "
                        "-p model_dt=3.5e-4 -p model_integrator=euler; repeatable")
    p.add_argument("--adaptation", choices=ADAPTATION_LAWS, default=None,
                   help="the adaptive mode's law: 'composite' (scaled, projected, with the "
                        "prediction-error term; default) or 'paper' (eq. 46; default with "
                        "--gains paper)")
    p.add_argument("--integrator", choices=INTEGRATORS, default="euler")
    p.add_argument("--inertia-scale", type=_positive, default=0.7,
                   help="true screw inertia / nominal (0.7 in the paper)")
    p.add_argument("--tension-bound", type=_positive, default=TENSION_BOUND, help="N")
    p.add_argument("--output", type=Path, default=None,
                   help="write the time series (t, x, x_d, e, u, S, theta_hat, V) to this .npz; "
                        "with --controller all, one file per controller (name_<controller>.npz)")
    p.add_argument("--json", action="store_true", help="print JSON instead of text")
    p.add_argument("--progress", choices=PROGRESS_MODES, default="auto",
                   help="per-run progress on stderr: 'auto' (default) on a terminal outside "
                        "CI, 'always', 'never'")
    p.add_argument("--quiet", action="store_true", help="no progress (--progress never)")
    return p


def _non_negative(text: str) -> float:
    value = float(text)
    if not (math.isfinite(value) and value >= 0.0):
        raise argparse.ArgumentTypeError(f"expected a number >= 0, got {text}")
    return value


def _controller_params(items: list[str]) -> dict[str, object]:
    """-p NAME=VALUE pairs (VALUE read as YAML); ValueError naming a malformed one."""
    out: dict[str, object] = {}
    for item in items:
        name, sep, text = item.partition("=")
        if not sep or not name:
            raise ValueError(f"-p {item!r}: expected NAME=VALUE")
        out[name.strip()] = yaml.safe_load(text)
    return out


def _output_path(base: Path, mode: str, several: bool) -> Path:
    if not several:
        return base
    stem = base.name[:-4] if base.name.endswith(".npz") else base.name
    return base.with_name(f"{stem}_{mode}.npz")


def _fmt(value: object) -> str:
    if isinstance(value, list):
        return "[" + ", ".join(_fmt(v) for v in value) + "]"
    if isinstance(value, float):
        return f"{value:.4g}" if abs(value) < 1e4 else f"{value:.1f}"
    return str(value)


def comparison_table(scenario: str, results: dict[str, SimulationResult]) -> str:
    """Table III-style text: measured metrics beside the paper's simulation values."""
    return table_iii(scenario, {mode: r.metrics for mode, r in results.items()},
                     {mode: f"stopped early: {r.failure}" for mode, r in results.items()
                      if r.failure})


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        path = args.system if args.system is not None else model_config.default_system_path()
        chain = model_config.load_system(path)
        reference = load_reference(args.trajectory) if args.trajectory is not None else None
    except (ValueError, OSError, ReferenceConfigError) as exc:
        print(f"ccr-simulate: {exc}", file=sys.stderr)
        return 2
    try:
        q0 = statics.solve_equilibrium(chain).q
    except statics.EquilibriumError as exc:
        print(f"ccr-simulate: no zero-tension equilibrium: {exc}", file=sys.stderr)
        return 1
    try:
        controller = _controller_params(args.controller_param)
    except ValueError as exc:
        print(f"ccr-simulate: {exc}", file=sys.stderr)
        return 2
    if args.scheme is not None:
        controller["scheme"] = args.scheme
    if args.adaptation is None:
        args.adaptation = "paper" if args.gains == "paper" else "composite"
    adaptation = PAPER if args.adaptation == "paper" else COMPOSITE
    if args.gains is None and args.state_source == "plant":
        args.gains = "tuned"
    gains = None  # the model source's scheme's own, unless a set is named
    defaults = GAIN_SETS["tuned"][args.scenario]
    if args.gains is not None:
        defaults = GAIN_SETS[args.gains][args.scenario]
        gains = defaults.gains(chain.n, chain.n_theta, adaptation.law)
    modes = list(MODES) if args.controller == "all" else [args.controller]
    results: dict[str, SimulationResult] = {}
    for mode in modes:
        cfg = SimulationConfig(
            scenario=args.scenario, mode=mode, duration=args.duration,
            dt=args.dt if args.dt is not None else defaults.dt,
            control_period=args.control_period, gains=gains, inertia_scale=args.inertia_scale,
            integrator=args.integrator, tension_bound=args.tension_bound,
            state_source=args.state_source, measurement_period=args.measurement_period,
            reference_frame=args.reference_frame, adaptation=adaptation,
            controller=controller, command_delay=args.command_delay,
            servo_motion=not args.no_servo_motion)
        with RunProgress(args.duration, mode,
                         mode="never" if args.quiet else args.progress) as bar:
            res = simulate(chain, cfg, q0, reference=reference, progress=bar.update)
            # a finished run is the whole duration (steps x dt rounds it)
            bar.close(args.duration if res.failure is None else res.steps * res.dt,
                      res.failure and "stopped early")
        results[mode] = res
        if args.output is not None:
            res.save(str(_output_path(args.output, mode, len(modes) > 1)))
    summaries = {mode: {k: r.summary().get(k) for k in (*PRINTED, "failure")}
                 for mode, r in results.items()}
    if args.json:
        payload = summaries if len(modes) > 1 else summaries[modes[0]]
        print(json.dumps(finite_or_none(payload), indent=2, default=_json_default))
    else:
        res0 = results[modes[0]]
        if args.state_source == "model":
            rig = validate(rig_parameters(res0.config))
            gains = rig.gains(chain.n, chain.n_theta)
            label = args.gains or f"{rig.scheme} scheme's"
            source = (f"model (scheme {rig.scheme}, model step {rig.model_dt:g} s "
                      f"{rig.values['model_integrator']}, command delay {args.command_delay:g} "
                      f"s, servo motion {'off' if args.no_servo_motion else 'AX-12A'})")
        else:
            label, source = args.gains, "plant"
        assert gains is not None
        print(f"scenario {args.scenario} ({args.reference_frame} frame), {args.duration:g} s, "
              f"dt {res0.dt:g} s, gains '{label}': Lambda diag "
              f"{np.diag(gains.Lambda).tolist()}, K_s {gains.Ks[0, 0]:g} I, Gamma "
              f"{gains.Gamma[0, 0]:g} I ({args.adaptation} law); state source "
              f"{source}; true inertia {args.inertia_scale:g} x nominal")
        for mode, summ in summaries.items():
            print(f"[{mode}]")
            for key in PRINTED:
                print(f"  {key:<18} {_fmt(summ[key])}")
            if summ["failure"]:
                print(f"  stopped early: {summ['failure']}")
        if len(modes) > 1:
            print()
            print(comparison_table(args.scenario, results))
    return 1 if any(r.failure for r in results.values()) else 0


def _json_default(obj: object) -> object:
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, np.floating):
        return float(obj)
    raise TypeError(f"not JSON serializable: {type(obj).__name__}")


if __name__ == "__main__":
    sys.exit(main())
