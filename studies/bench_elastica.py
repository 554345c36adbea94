"""Side-by-side benchmark against PyElastica: one arm as a horizontal cantilever under gravity.

The case: an arm of the rig (Table I: L = 0.4 m, r = 0.9 mm, rho_eff = 39317 kg/m^3,
E = 120 GPa, nu = 0.3) clamped at the origin with its backbone along +x, gravity -z, no damping,
released from straight at rest and followed for 1 s. Both codes produce the tip trajectory sampled
every 1 ms; a run counts when its tip stays within 1 % of the converged reference's largest tip
deflection all along:

    error = max_k |p_k - p_ref,k| / max_k |p_ref,k - p_ref,0|,   p = (x, z) of the tip,

k running over the 1001 samples t_k = k * 1 ms (p_ref,0 = (L, 0) is the straight tip). The figure
is the wall time of each code's cheapest run that meets that bar (time stepping and tip sampling;
model construction and numba's compilation are warmed up and left out for both codes).

The reference is our model at high order (Legendre degree 8 in the bending mode, 12 quadrature
points, RK4 at 0.1 ms), far finer than any candidate run; its independence is checked by its own
convergence (degree, points, step) and against PyElastica at 4x the cheap resolution, whose
O(h^2) extrapolation lands on it to a few hundredths of a percent.

PyElastica's clamp (OneEndFixedBC on node 0 and element 0) fixes the whole first element. In the
staggered discretisation an element's director stands for the rotation at the element's middle
and the first bending couple acts at node 1, so a rod starting at the wall behaves like a
cantilever clamped half an element out, L - h/2 long: at 17 elements its tip trajectory misses
by about half the deflection after 1 s (the first frequency is 1/17 too high). We therefore
start the rod half an element behind the wall, h = L / (N - 1/2), so that the clamped element
straddles the wall and the free length beyond its middle is exactly L.

PyElastica's rod is extensible and shearable (EA, 4/3 GA from E and G = E / (2 (1 + nu))), ours is
inextensible and unshearable in the bending-only basis; under the arm's own weight the axial and
shear strains stay near 1e-6, which moves the tip by well under 1e-4 of its deflection (the
benchmark prints the bound it measures). Its explicit position Verlet is limited by the shear-
rotation mode of single elements, omega ~ sqrt(G A / (rho I)) = 2 sqrt(G / rho) / r = 2.4e6 rad/s
whatever N, so its step cannot exceed about 2 / omega = 0.84 us (here 0.833 us is stable for 1 s,
0.851 us diverges within 10 ms); our reduced model has no such mode and steps at milliseconds.

Run: ``python -m studies.bench_elastica`` (needs ``pyelastica``: ``make bench`` installs
requirements-bench.txt); a few minutes. ``--no-elastica`` runs only our side,
``--neighbours`` adds PyElastica's next-cheaper settings and the clamp at the wall (misses).
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ccr_model.config import system_from_dict
from ccr_model.plant import Plant
from ccr_model.state import ChainState
from ccr_model.task import task

#: the arm of Table I (effective density of backbone + tendons + disks)
ARM = {"length": 0.4, "radius": 0.0009, "density": 39317.0, "youngs_modulus": 120e9,
       "poisson_ratio": 0.3}
GRAVITY = 9.81
DURATION = 1.0  # s of motion
SAMPLE_PERIOD = 1e-3  # s between tip samples
TOLERANCE = 0.01  # of the reference's largest tip deflection

#: the reference: our model far beyond the cheap settings
REFERENCE = {"order": 8, "quadrature_points": 12, "integrator": "rk4", "dt": 1e-4}
#: its self-convergence check (each setting coarsened)
REFERENCE_CHECK = {"order": 6, "quadrature_points": 10, "integrator": "rk4", "dt": 2e-4}
#: our candidate runs (order, quadrature points, integrator, dt); the cheapest passing one counts.
#: RK4's step limit is 2.78 / omega_max of the basis's stiffest mode (92 Hz at K = 2 with 5
#: points: 4.8 ms; 220 Hz at K = 3 with 7: 2.0 ms).
OUR_CANDIDATES: tuple[tuple[int, int, str, float], ...] = (
    (1, 7, "rk4", 4e-3),  # too few modes
    (2, 4, "rk4", 4e-3),  # too few points
    (2, 5, "rk4", 4e-3),
    (2, 5, "rk4", 4.5e-3),
    (2, 5, "rk4", 4.75e-3),
    (2, 5, "rk4", 5e-3),  # past RK4's limit
    (2, 7, "rk4", 4.75e-3),
    (3, 7, "rk4", 2e-3),
    (2, 5, "semi_implicit", 2.5e-4),
)
#: PyElastica's cheapest (elements, substeps per 1 ms sample)
ELASTICA_CHEAPEST = (17, 1200)
#: cheaper neighbours that miss: one element fewer; a longer step (unstable)
ELASTICA_NEIGHBOURS = ((16, 1200), (17, 1150))
#: the high-resolution cross-check of the reference (elements, substeps per sample); finer
#: elements need a shorter step (68 elements diverge at 0.833 us)
ELASTICA_FINE = ((34, 1250), (68, 1250))
#: the ratio of PyElastica's wall time over ours this benchmark expects at least
RATIO_GOAL = 100.0


@dataclass
class Run:
    """One simulated tip trajectory and what it cost."""

    code: str
    resolution: str
    integrator: str
    dt: float
    steps: int
    wall: float  # s
    tips: np.ndarray  # (n_samples, 2): tip (x, z) every SAMPLE_PERIOD from t = 0
    error: float = math.nan  # fraction of the reference's largest tip deflection
    note: str = ""
    cpu: float = math.nan  # s of process CPU time: less sensitive to other users of the machine


# ---------------------------------------------------------------------------- metric
def sample_count(duration: float = DURATION, period: float = SAMPLE_PERIOD) -> int:
    return int(round(duration / period)) + 1


def max_deflection(reference: np.ndarray, length: float = ARM["length"]) -> float:
    """Largest distance of the reference tip from the straight tip (L, 0)."""
    return float(np.max(np.hypot(reference[:, 0] - length, reference[:, 1])))


def trajectory_error(tips: np.ndarray, reference: np.ndarray,
                     length: float = ARM["length"]) -> float:
    """max_k |p_k - p_ref,k| over max_k |p_ref,k - (L, 0)|; inf for a shorter or non-finite run."""
    tips = np.asarray(tips, dtype=float)
    reference = np.asarray(reference, dtype=float)
    if tips.shape != reference.shape or not np.all(np.isfinite(tips)):
        return math.inf
    scale = max_deflection(reference, length)
    if scale <= 0.0:
        raise ValueError("the reference tip never moves: no deflection to compare against")
    return float(np.max(np.hypot(*(tips - reference).T)) / scale)


def hermite_resample(step_times: np.ndarray, x: np.ndarray, v: np.ndarray,
                     sample_times: np.ndarray) -> np.ndarray:
    """Cubic Hermite interpolation of positions x with rates v (rows at step_times) at
    sample_times inside [step_times[0], step_times[-1]]: exact for cubics, O(dt^4) error."""
    step_times = np.asarray(step_times, dtype=float)
    j = np.clip(np.searchsorted(step_times, sample_times, side="right") - 1, 0,
                len(step_times) - 2)
    h = step_times[j + 1] - step_times[j]
    s = ((sample_times - step_times[j]) / h)[:, None]
    h = h[:, None]
    s2, s3 = s * s, s * s * s
    return ((2 * s3 - 3 * s2 + 1) * x[j] + (s3 - 2 * s2 + s) * h * v[j]
            + (3 * s2 - 2 * s3) * x[j + 1] + (s3 - s2) * h * v[j + 1])


# ---------------------------------------------------------------------------- our model
def cantilever_system(order: int, quadrature_points: int = 7, gravity: float = GRAVITY) -> dict:
    """System mapping of the arm clamped at the origin, local x = +x, bending in the x-z plane
    (mode ky only: gravity along -z bends about y; the other modes stay unexcited)."""
    return {
        "gravity": [0.0, 0.0, -gravity],
        "bodies": [{
            "name": "arm", **ARM, "damping": 0.0,
            "strain": {"modes": ["ky"], "order": order},
            "quadrature_points": quadrature_points,
            "base": {"position": [0.0, 0.0, 0.0], "rotation_rpy": [0.0, 0.0, 0.0]},
        }],
        "task_point": {"body": "arm", "X": ARM["length"]},
    }


def steps_per_sample(dt: float) -> int:
    """Whole steps per sample period, or 0 when dt does not divide it (then tips are
    interpolated between steps)."""
    n = round(SAMPLE_PERIOD / dt)
    return n if n >= 1 and abs(n * dt - SAMPLE_PERIOD) <= 1e-9 * SAMPLE_PERIOD else 0


def run_ours(order: int, dt: float, integrator: str = "rk4", quadrature_points: int = 7,
             duration: float = DURATION, gravity: float = GRAVITY, repeats: int = 1) -> Run:
    """Our plant from straight at rest; wall time is the median over `repeats` runs.

    With dt dividing the sample period the tip is read at the sampled steps; otherwise it is read
    with its velocity (task Jacobian times qdot) at every step and resampled by cubic Hermite
    interpolation (O(dt^4), like RK4), which is part of the timed work.
    """
    chain = system_from_dict(cantilever_system(order, quadrature_points, gravity), "<bench>")
    plant = Plant(chain, integrator=integrator)
    u = np.zeros(0)
    per_sample = steps_per_sample(dt)
    n_steps = int(math.ceil(duration / dt - 1e-9))
    plant.step(np.zeros(chain.n), np.zeros(chain.n), u, dt)  # numba warm-up, untimed

    def simulate() -> np.ndarray:
        q, qd = np.zeros(chain.n), np.zeros(chain.n)
        if per_sample:
            tips = [task(chain, ChainState(chain, q, qd)).x]
            for i in range(1, n_steps + 1):
                q, qd = plant.step(q, qd, u, dt)
                if i % per_sample == 0:
                    tips.append(task(chain, ChainState(chain, q, qd)).x)
            return np.array(tips)[:, [0, 2]]
        x = np.empty((n_steps + 1, 3))
        v = np.empty((n_steps + 1, 3))
        for i in range(n_steps + 1):
            if i:
                q, qd = plant.step(q, qd, u, dt)
            p, Jp, _ = task(chain, ChainState(chain, q, qd))
            x[i], v[i] = p, Jp @ qd
        t_steps = dt * np.arange(n_steps + 1)
        t_samples = SAMPLE_PERIOD * np.arange(sample_count(duration))
        return hermite_resample(t_steps, x, v, t_samples)[:, [0, 2]]

    label = f"K={order}, {quadrature_points} pts"
    walls, cpus = [], []
    for _ in range(max(1, repeats)):
        c0 = time.process_time()
        t0 = time.perf_counter()
        try:
            with np.errstate(all="ignore"):
                tips = simulate()
            if not np.all(np.isfinite(tips)):
                raise FloatingPointError("non-finite tip")
        except (np.linalg.LinAlgError, ValueError, FloatingPointError) as exc:
            # a step too long for the stiffest retained mode blows up (M loses definiteness)
            return Run("ccr_model", label, integrator, dt, n_steps, time.perf_counter() - t0,
                       np.full((sample_count(duration), 2), np.nan), math.inf,
                       f"unstable ({type(exc).__name__})")
        walls.append(time.perf_counter() - t0)
        cpus.append(time.process_time() - c0)
    return Run("ccr_model", label, integrator, dt, n_steps, statistics.median(walls), tips,
               note=f"median of {len(walls)}" if len(walls) > 1 else "",
               cpu=statistics.median(cpus))


# ---------------------------------------------------------------------------- PyElastica
def elastica_rod_layout(n_elements: int, length: float = ARM["length"]
                        ) -> tuple[float, float, float]:
    """(start x, element length h, rod length) that put the clamped first element across the
    wall x = 0, its middle on the wall, and the tip node at x = length."""
    if n_elements < 2:
        raise ValueError("need at least two elements (one is clamped)")
    h = length / (n_elements - 0.5)
    return -0.5 * h, h, n_elements * h


def run_elastica(n_elements: int, substeps: int, duration: float = DURATION,
                 across_wall: bool = True, strains: bool = False) -> Run:
    """PyElastica's rod, clamped by OneEndFixedBC, under GravityForces, position Verlet at
    dt = SAMPLE_PERIOD / substeps, stepped with stepper.step (do_step is broken in 1.0.0).

    The run stops early (error inf) once the tip leaves a 1 m box: the step is unstable.
    With strains=True the note carries the bound of the tip offset that stretch and shear
    cause, max_t sum_e |sigma_e| h_e (sampled every 1 ms).
    """
    import elastica as ea

    class Cantilever(ea.BaseSystemCollection, ea.Constraints, ea.Forcing):
        pass

    E, nu = ARM["youngs_modulus"], ARM["poisson_ratio"]
    if across_wall:
        x0, _, rod_length = elastica_rod_layout(n_elements)
    else:
        x0, rod_length = 0.0, ARM["length"]
    sim = Cantilever()
    rod = ea.CosseratRod.straight_rod(
        n_elements, np.array([x0, 0.0, 0.0]), np.array([1.0, 0.0, 0.0]),
        np.array([0.0, 0.0, 1.0]), rod_length, ARM["radius"], ARM["density"],
        youngs_modulus=E, shear_modulus=E / (2.0 * (1.0 + nu)))
    sim.append(rod)
    sim.constrain(rod).using(ea.OneEndFixedBC, constrained_position_idx=(0,),
                             constrained_director_idx=(0,))
    sim.add_forcing_to(rod).using(ea.GravityForces, acc_gravity=np.array([0.0, 0.0, -GRAVITY]))
    sim.finalize()
    stepper = ea.PositionVerlet()
    dt = SAMPLE_PERIOD / substeps
    n_samples = sample_count(duration)
    tips = np.full((n_samples, 2), np.nan)
    tip = rod.position_collection[:, -1]  # a view: it follows the rod
    tips[0] = tip[[0, 2]]
    strain_bound = 0.0
    t = 0.0
    note = "clamp across wall" if across_wall else "clamp at wall"
    c0 = time.process_time()
    t0 = time.perf_counter()
    for k in range(1, n_samples):
        for _ in range(substeps):
            t = stepper.step(sim, t, dt)
        tips[k] = tip[[0, 2]]
        if not abs(tips[k, 0]) + abs(tips[k, 1]) < 1.0:  # also catches nan
            note += f"; unstable, stopped at t = {k * SAMPLE_PERIOD:.3f} s"
            tips[k:] = np.nan
            break
        if strains:
            strain_bound = max(strain_bound, float(np.sum(
                np.linalg.norm(rod.sigma, axis=0) * rod.rest_lengths)))
    wall = time.perf_counter() - t0
    cpu = time.process_time() - c0
    if strains:
        note += f"; stretch+shear tip bound {strain_bound:.2e} m"
    steps = (k if np.isnan(tips[-1, 0]) else n_samples - 1) * substeps
    return Run("pyelastica", f"N={n_elements}", "position Verlet", dt, steps, wall, tips,
               note=note, cpu=cpu)


def warm_up_elastica() -> None:
    """Compile PyElastica's numba kernels (cached on disk after the first time) untimed."""
    run_elastica(6, 10, duration=2 * SAMPLE_PERIOD)


# ---------------------------------------------------------------------------- report
def _row(run: Run) -> str:
    err = "inf" if math.isinf(run.error) else f"{100 * run.error:.3f}"
    ok = "yes" if run.error <= TOLERANCE else "no"
    return (f"{run.code:<11} {run.resolution:<15} {run.integrator:<15} {run.dt:>9.3g} "
            f"{run.steps:>9d} {run.wall:>9.3f} {run.cpu:>8.3f} {err:>8} {ok:>4}  {run.note}")


def _header() -> str:
    return (f"{'code':<11} {'elements/order':<15} {'integrator':<15} {'dt [s]':>9} "
            f"{'steps':>9} {'wall [s]':>9} {'cpu [s]':>8} {'err [%]':>8} {'<1%':>4}  note")


def cheapest(runs: Sequence[Run]) -> Run | None:
    passing = [r for r in runs if r.error <= TOLERANCE]
    return min(passing, key=lambda r: r.wall) if passing else None


def _elastica_row(n: int, substeps: int, reference: np.ndarray, **kwargs: object) -> Run:
    run = run_elastica(n, substeps, **kwargs)  # type: ignore[arg-type]
    run.error = trajectory_error(run.tips, reference)
    print(_row(run), flush=True)
    return run


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m studies.bench_elastica",
                                     description=__doc__.split("\n\n")[0])
    parser.add_argument("--no-elastica", action="store_true",
                        help="only our model (no PyElastica needed)")
    parser.add_argument("--no-cross-check", action="store_true",
                        help="skip PyElastica's two high-resolution runs against the reference")
    parser.add_argument("--neighbours", action="store_true",
                        help="also run PyElastica's next-cheaper settings and the clamp at the "
                             "wall (three more runs of up to a minute)")
    parser.add_argument("--repeats", type=int, default=7,
                        help="timed repeats of each of our runs (median; default 7)")
    args = parser.parse_args(argv)
    with_elastica = not args.no_elastica
    if with_elastica:
        try:
            import elastica  # noqa: F401
        except ImportError:
            print("pyelastica is not installed (make bench installs requirements-bench.txt); "
                  "use --no-elastica for our side only", file=sys.stderr)
            return 2

    load0 = os.getloadavg()[0]
    print(f"Cantilever: L = {ARM['length']} m, r = {ARM['radius']} m, rho = {ARM['density']:g} "
          f"kg/m^3, E = {ARM['youngs_modulus']:.3g} Pa, nu = {ARM['poisson_ratio']}, "
          f"g = {GRAVITY} m/s^2, {DURATION:g} s from straight at rest, no damping")
    print("error = max over the 1 ms samples of |tip - reference tip| (x, z) / largest "
          "reference tip deflection; wall = time stepping + tip sampling, warmed up")
    ref = run_ours(**REFERENCE)
    ref.error, ref.note = 0.0, "reference"
    scale = max_deflection(ref.tips)
    print(f"reference: largest tip deflection {1e3 * scale:.2f} mm (1 % = {10 * scale:.3f} mm)"
          "\n", flush=True)
    print(_header())
    print(_row(ref))
    check = run_ours(**REFERENCE_CHECK)
    check.error, check.note = trajectory_error(check.tips, ref.tips), "reference self-check"
    print(_row(check), flush=True)
    ours = []
    for order, points, integrator, dt in OUR_CANDIDATES:
        run = run_ours(order, dt, integrator, points, repeats=args.repeats)
        run.error = trajectory_error(run.tips, ref.tips)
        print(_row(run), flush=True)
        ours.append(run)

    theirs: list[Run] = []
    extrapolated_error = math.nan
    if with_elastica:
        warm_up_elastica()
        theirs.append(_elastica_row(*ELASTICA_CHEAPEST, ref.tips))
        if args.neighbours:
            for n, substeps in ELASTICA_NEIGHBOURS:
                theirs.append(_elastica_row(n, substeps, ref.tips))
            theirs.append(_elastica_row(*ELASTICA_CHEAPEST, ref.tips, across_wall=False))
        if not args.no_cross_check:
            (n1, s1), (n2, s2) = ELASTICA_FINE
            coarse = _elastica_row(n1, s1, ref.tips)
            fine = _elastica_row(n2, s2, ref.tips, strains=True)
            # Richardson extrapolation with the staggered scheme's O(h^2) in space
            w = (n2 / n1) ** 2
            extrapolated_error = trajectory_error((w * fine.tips - coarse.tips) / (w - 1.0),
                                                  ref.tips)

    print()
    best_ours = cheapest(ours)
    if with_elastica and not args.no_cross_check:
        print(f"cross-check: PyElastica N={n1}, N={n2} extrapolated (h^2) is "
              f"{100 * extrapolated_error:.3f} % off our reference; N={n2} alone "
              f"{100 * fine.error:.3f} %")
    if best_ours is None:
        print("none of our candidate runs met the 1 % bar")
        return 1
    print(f"ours:       {best_ours.resolution}, {best_ours.integrator}, dt = {best_ours.dt:g} s, "
          f"{best_ours.steps} steps: {best_ours.wall:.3f} s ({100 * best_ours.error:.3f} %)")
    status = 0
    if with_elastica:
        best_theirs = cheapest(theirs)
        if best_theirs is None:
            print("no PyElastica run met the 1 % bar")
            return 1
        ratio = best_theirs.wall / best_ours.wall
        print(f"PyElastica: {best_theirs.resolution}, dt = {best_theirs.dt:.3g} s, "
              f"{best_theirs.steps} steps: {best_theirs.wall:.1f} s "
              f"({100 * best_theirs.error:.3f} %)")
        print(f"ratio PyElastica / ours: {ratio:.0f} in wall time (goal >= {RATIO_GOAL:g}), "
              f"{best_theirs.cpu / best_ours.cpu:.0f} in CPU time")
        status = 0 if ratio >= RATIO_GOAL else 1
    print(f"load average (1 min) at start / end: {load0:.2f} / {os.getloadavg()[0]:.2f} "
          f"on {os.cpu_count()} cores")
    return status


if __name__ == "__main__":
    sys.exit(main())
