"""`ccr-model`: the GVS model of a system YAML from the command line.

  ccr-model equilibrium SYSTEM.yaml [--tension NAME=NEWTONS ...] [--json]
  ccr-model modes SYSTEM.yaml [--count K] [--json]
  ccr-model bench SYSTEM.yaml [--calls N] [--integrator NAME] [--dt DT] [--json]
  ccr-model simulate SYSTEM.yaml --duration T [--dt DT] [--integrator NAME]
                     [--tension NAME=NEWTONS ...] [--start straight|equilibrium] [--sample S]
                     --csv OUT

SI units, world frame. Bad input (the file, a key, an option) ends with a one-line message and
exit status 2; a model that cannot answer (no equilibrium, unstable, diverging) with status 1.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import sys
import time
from collections.abc import Callable, Sequence
from contextlib import nullcontext
from pathlib import Path
from typing import TextIO

import numpy as np

from . import dynamics
from .chain import BACKENDS, ClosedChain
from .config import SystemConfigError, load_system
from .constraints import ConstraintRankError, constraints, projector
from .modes import natural_frequencies
from .plant import INTEGRATORS, Plant
from .state import ChainState
from .statics import Equilibrium, EquilibriumError, solve_equilibrium
from .task import task

PROG = "ccr-model"
#: exit status for bad input (argparse uses the same) and for a model that cannot answer
EXIT_USAGE = 2
EXIT_MODEL = 1


class UsageError(Exception):
    """Bad input: reported in one line, exit status 2."""


class ModelError(Exception):
    """The model could not answer (no equilibrium, unstable, diverged): exit status 1."""


# ---------------------------------------------------------------------------------- helpers
def _load(path: str) -> ClosedChain:
    try:
        return load_system(path)
    except SystemConfigError as exc:
        raise UsageError(str(exc)) from None
    except ValueError as exc:  # e.g. a free base that cannot be seated: still the file's fault
        raise UsageError(f"{path}: {exc}") from None


def _tensions(chain: ClosedChain, items: Sequence[str] | None, source: str) -> np.ndarray:
    """Signed pair tensions (N) of the actuated tendons from NAME=NEWTONS items; others 0."""
    names = [chain.tendons[i].name for i in chain.actuated]
    u = np.zeros(len(names))
    seen: set[str] = set()
    for item in items or []:
        name, sep, value = item.partition("=")
        name = name.strip()
        if not sep or not name:
            raise UsageError(f"--tension '{item}': expected NAME=NEWTONS, e.g. "
                             f"{names[0] if names else 'u1'}=1.5")
        if name not in names:
            unactuated = [t.name for t in chain.tendons if not t.actuated]
            why = ("is not actuated" if name in unactuated
                   else "is not a tendon of this system")
            raise UsageError(f"--tension {name}: tendon '{name}' {why} in {source} "
                             f"(actuated tendons: {', '.join(names) or 'none'})")
        if name in seen:
            raise UsageError(f"--tension {name}: given more than once")
        seen.add(name)
        try:
            newtons = float(value)
        except ValueError:
            raise UsageError(f"--tension {item}: '{value}' is not a number of newtons") from None
        if not math.isfinite(newtons):
            raise UsageError(f"--tension {item}: the tension must be finite")
        u[names.index(name)] = newtons
    return u


def _equilibrium(chain: ClosedChain, u: np.ndarray) -> Equilibrium:
    try:
        return solve_equilibrium(chain, u)
    except EquilibriumError as exc:
        raise ModelError(f"no equilibrium: {exc}") from None


def _positive(text: str) -> float:
    try:
        x = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"'{text}' is not a number") from None
    if not (math.isfinite(x) and x > 0.0):
        raise argparse.ArgumentTypeError(f"'{text}' must be a positive number")
    return x


def _count(text: str) -> int:
    try:
        k = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"'{text}' is not an integer") from None
    if k < 1:
        raise argparse.ArgumentTypeError(f"'{text}' must be at least 1")
    return k


def _fmt(v: np.ndarray | Sequence[float], digits: int = 6) -> str:
    """Round-off residue (|x| below 1e-12 of the largest entry) prints as 0."""
    a = np.asarray(v, dtype=float)
    floor = 1e-12 * max(float(np.abs(a).max()) if a.size else 0.0, 1e-300)
    return "[" + ", ".join(f"{(0.0 if abs(x) < floor else x):.{digits}g}" for x in a) + "]"


def _end_name(chain: ClosedChain, end) -> str:
    return "world" if end is None else f"{chain.bodies[end.body].name}:{end.end}"


# ---------------------------------------------------------------------------------- commands
def cmd_equilibrium(args: argparse.Namespace, out: TextIO) -> int:
    chain = _load(args.system)
    u = _tensions(chain, args.tension, args.system)
    eq = _equilibrium(chain, u)
    state = ChainState(chain, eq.q)
    tips = {b.name: state.bodies[i].tip.g[:3, 3].tolist() for i, b in enumerate(chain.bodies)}
    x = task(chain, state).x
    if args.json:
        json.dump({"q": eq.q.tolist(), "tips": tips, "task_point": x.tolist(),
                   "multipliers": eq.multipliers.tolist(), "residual": float(eq.residual)}, out)
        out.write("\n")
        return 0
    names = [chain.tendons[i].name for i in chain.actuated]
    tp = chain.task_point
    out.write(f"{args.system}: n = {chain.n}, constraints = {chain.n_c}\n")
    out.write("tensions: " + (", ".join(f"{n} = {x:g} N" for n, x in zip(names, u, strict=True))
                              or "none") + "\n")
    out.write(f"residual: {eq.residual:.3e} after {eq.iterations} Newton iterations\n")
    out.write(f"task point ({chain.bodies[tp.body].name}, X = {tp.X:g} m): {_fmt(x)} m\n")
    for name, p in tips.items():
        out.write(f"tip of {name}: {_fmt(p)} m\n")
    for j, joint in enumerate(chain.joints):
        # the multipliers are the wrench on side a's end in side b's frame; show world axes
        R = (state.end_state(joint.a).g @ joint.offset)[:3, :3]
        lam = eq.multipliers[6 * j:6 * j + 6]
        out.write(f"joint {j} ({_end_name(chain, joint.a)} - {_end_name(chain, joint.b)}): on "
                  f"{_end_name(chain, joint.a)} force {_fmt(R @ lam[3:], 4)} N, moment "
                  f"{_fmt(R @ lam[:3], 4)} N m (world axes)\n")
    out.write(f"q: {_fmt(eq.q)}\n")
    return 0


def cmd_modes(args: argparse.Namespace, out: TextIO) -> int:
    chain = _load(args.system)
    eq = _equilibrium(chain, np.zeros(len(chain.actuated)))
    try:
        f = natural_frequencies(chain, eq.q, eq.multipliers)
    except ValueError as exc:
        raise ModelError(str(exc)) from None
    f = f[:args.count]
    if args.json:
        json.dump({"frequencies_hz": [float(x) for x in f]}, out)
        out.write("\n")
        return 0
    out.write(f"{args.system}: {len(f)} lowest natural frequencies about the zero-tension "
              "equilibrium (on the constraint manifold)\n")
    for k, x in enumerate(f, start=1):
        out.write(f"  mode {k}: {x:.4f} Hz\n")
    return 0


def _time_calls(fn: Callable[[], object], calls: int, warmup: int = 5) -> np.ndarray:
    for _ in range(warmup):  # compiled kernels, caches and allocators settle first
        fn()
    out = np.empty(calls)
    for k in range(calls):
        t0 = time.perf_counter_ns()
        fn()
        out[k] = (time.perf_counter_ns() - t0) * 1e-3
    return out


def cmd_bench(args: argparse.Namespace, out: TextIO) -> int:
    chain = _load(args.system)
    if args.backend is not None:
        chain = chain.with_backend(args.backend)
    eq = _equilibrium(chain, np.zeros(len(chain.actuated)))
    rng = np.random.default_rng(0)
    q = eq.q
    qd = projector(chain, ChainState(chain, q)) @ rng.standard_normal(chain.n) * 0.1
    qd_r, qdd_r = rng.standard_normal(chain.n) * 0.1, rng.standard_normal(chain.n)

    def evaluate() -> None:
        state = ChainState(chain, q, qd)  # a new state: every term computed again
        dynamics.mass_matrix(chain, state)
        dynamics.coriolis_matrix(chain, state)
        chain.K @ q
        chain.D @ qd
        dynamics.gravity_force(chain, state)
        projector(chain, state)  # and the constraint terms it needs
        dynamics.regressor(chain, state, qd_r, qdd_r)

    plant = Plant(chain, integrator=args.integrator)
    u = np.zeros(len(chain.actuated))

    def step() -> None:
        plant.step(q, qd, u, args.dt)

    try:
        t_dyn = _time_calls(evaluate, args.calls)
        t_step = _time_calls(step, args.calls)
    except ConstraintRankError as exc:
        raise ModelError(str(exc)) from None
    stats = {name: {"median": float(np.median(t)), "p90": float(np.percentile(t, 90)),
                    "calls": int(args.calls)}
             for name, t in (("dynamics_us", t_dyn), ("plant_step_us", t_step))}
    backend = chain.backend
    if args.json:
        json.dump({**stats, "backend": backend, "integrator": args.integrator, "dt": args.dt,
                   "n": chain.n, "n_c": chain.n_c}, out)
        out.write("\n")
        return 0
    quad = sorted({b.quadrature_points for b in chain.bodies})
    out.write(f"{args.system}: n = {chain.n}, constraints = {chain.n_c}, quadrature points "
              f"{'/'.join(map(str, quad))} per body, backend {backend}\n")
    d, s = stats["dynamics_us"], stats["plant_step_us"]
    out.write(f"dynamics evaluation (kinematics, M, C, K, D, F_g, A, Adot qd, e, P, Y): "
              f"median {d['median']:.1f} us, p90 {d['p90']:.1f} us over {args.calls} calls\n")
    out.write(f"plant step ({args.integrator}, dt = {args.dt:g} s): median {s['median']:.1f} us, "
              f"p90 {s['p90']:.1f} us over {args.calls} calls\n")
    return 0


def cmd_simulate(args: argparse.Namespace, out: TextIO) -> int:
    ratio = args.sample / args.dt
    every = int(round(ratio))
    if every < 1 or abs(ratio - every) > 1e-6 * ratio:
        raise UsageError(f"--sample {args.sample:g} must be a whole multiple of --dt {args.dt:g}")
    if args.csv != "-" and not Path(args.csv).resolve().parent.is_dir():
        raise UsageError(f"--csv {args.csv}: cannot write (no directory "
                         f"{Path(args.csv).resolve().parent})")
    chain = _load(args.system)
    u = _tensions(chain, args.tension, args.system)
    if args.start == "equilibrium":
        q = _equilibrium(chain, np.zeros(len(chain.actuated))).q
    else:
        q = np.zeros(chain.n)
        if chain.n_c:
            e = constraints(chain, ChainState(chain, q)).e.reshape(-1, 6)
            j = int(np.argmax(np.abs(e).max(axis=1)))
            if np.abs(e[j]).max() > 1e-6:
                # Baumgarte would have to snap the loop shut from a finite gap: not a meaningful
                # free-dynamics run, and for the rig (a half-turn apart) not even a finite one
                joint = chain.joints[j]
                raise UsageError(
                    f"--start straight: in {args.system} the straight configuration leaves joint "
                    f"{j} ({_end_name(chain, joint.a)} - {_end_name(chain, joint.b)}) open by "
                    f"{np.linalg.norm(e[j, 3:]):.3g} m / {np.linalg.norm(e[j, :3]):.3g} rad; "
                    "use --start equilibrium")
    qd = np.zeros(chain.n)
    plant = Plant(chain, integrator=args.integrator)
    steps = int(math.floor(args.duration / args.dt + 1e-9))
    if args.csv == "-":
        ctx = nullcontext(out)
    else:
        try:
            ctx = open(args.csv, "w", newline="")
        except OSError as exc:
            raise UsageError(f"--csv {args.csv}: cannot write ({exc.strerror})") from None
    with ctx as fh:
        writer = csv.writer(fh, lineterminator="\n")
        writer.writerow(["t", "x", "y", "z"])

        def sample(k: int) -> None:
            p = task(chain, ChainState(chain, q)).x
            writer.writerow([f"{k * args.dt:.9g}"] + [f"{x:.9g}" for x in p])

        sample(0)
        for k in range(1, steps + 1):
            try:
                q, qd = plant.step(q, qd, u, args.dt)
            except (np.linalg.LinAlgError, ConstraintRankError) as exc:
                raise ModelError(f"simulation failed at t = {k * args.dt:.6g} s: {exc}") from None
            if not (np.all(np.isfinite(q)) and np.all(np.isfinite(qd))):
                raise ModelError(f"simulation diverged at t = {k * args.dt:.6g} s; try a smaller "
                                 "--dt or the rk4 integrator")
            if k % every == 0:
                sample(k)
    if args.csv != "-":
        print(f"{PROG}: wrote {steps // every + 1} samples of t,x,y,z to {args.csv}",
              file=sys.stderr)
    return 0


# ---------------------------------------------------------------------------------- parser
def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog=PROG, description="The closed-chain GVS model of a system YAML (SI units, world "
        "frame). Tension names are the system's actuated tendon names (the rig: u1, u2, u3).")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    def system(p: argparse.ArgumentParser) -> None:
        p.add_argument("system", metavar="SYSTEM.yaml", help="system description (YAML)")

    def tension(p: argparse.ArgumentParser) -> None:
        p.add_argument("--tension", action="append", metavar="NAME=NEWTONS",
                       help="signed pair tension of an actuated tendon (repeatable; others 0)")

    p = sub.add_parser("equilibrium", help="static equilibrium under gravity and tensions")
    system(p)
    tension(p)
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(run=cmd_equilibrium)

    p = sub.add_parser("modes", help="lowest natural frequencies about the equilibrium")
    system(p)
    p.add_argument("--count", type=_count, default=6, metavar="K",
                   help="how many frequencies (default 6, or all there are)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(run=cmd_modes)

    p = sub.add_parser("bench", help="wall time of a dynamics evaluation and of a plant step")
    system(p)
    p.add_argument("--calls", type=_count, default=1000, metavar="N",
                   help="timed calls of each (default 1000)")
    p.add_argument("--integrator", choices=INTEGRATORS, default="semi_implicit",
                   help="plant integrator (default semi_implicit)")
    p.add_argument("--dt", type=_positive, default=1e-3, help="plant step, s (default 0.001)")
    p.add_argument("--backend", choices=BACKENDS, default=None,
                   help="model backend (default fast)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(run=cmd_bench)

    p = sub.add_parser("simulate", help="free dynamics under constant tensions to a CSV")
    system(p)
    p.add_argument("--duration", type=_positive, required=True, metavar="T", help="s")
    p.add_argument("--dt", type=_positive, default=1e-3, help="step, s (default 0.001)")
    p.add_argument("--integrator", choices=INTEGRATORS, default="rk4",
                   help="default rk4")
    tension(p)
    p.add_argument("--start", choices=("straight", "equilibrium"), default="equilibrium",
                   help="zero-tension equilibrium (default) or straight, q = 0 (only where the "
                   "joints are closed there, e.g. an open chain), at rest")
    p.add_argument("--sample", type=_positive, default=1e-3, metavar="S",
                   help="output period, s, a multiple of --dt (default 0.001)")
    p.add_argument("--csv", required=True, metavar="OUT", help="output file ('-': stdout)")
    p.set_defaults(run=cmd_simulate)
    return parser


def main(argv: Sequence[str] | None = None, out: TextIO | None = None) -> int:
    """Run one command; returns the exit status (0 ok, 1 model failure, 2 bad input)."""
    args = build_parser().parse_args(argv)
    stream = sys.stdout if out is None else out
    try:
        return args.run(args, stream)
    except UsageError as exc:
        print(f"{PROG}: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except ModelError as exc:
        print(f"{PROG}: error: {exc}", file=sys.stderr)
        return EXIT_MODEL
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())

