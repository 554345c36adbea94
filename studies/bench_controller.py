"""Speed of the closed loop: per-stage medians, the whole step, and ccr-simulate's real-time factor.

    python -m studies.bench_controller [--calls N] [--duration T]

Stages are the compiled kernels the fused loop runs (ccr_model.fast, fused.py), each timed two
ways: called from Python (what a node pays per call, the boxing of its arguments and results
included) and repeated inside one compiled loop ("inside": what the step costs in ccr-simulate's
run, where nothing crosses into Python), and where a stage has a plain numpy counterpart
(ccr_model's reference backend) that too, as a ratio to "inside". The same step is also timed
through the plain harness (ChainState + ProjectedController.update + the KKT solve), once on the
compiled backend and once on the plain numpy reference backend (ccr_model's backend_reference,
what runs without numba); the ratios are printed from the same run. Figures are medians over N
calls after a warm-up, in microseconds; the machine's other load shows up in the p90.
"""

from __future__ import annotations

import argparse
import os
import time
from collections.abc import Callable

import numpy as np
from numba import njit

from ccr_controller import fused, kernel
from ccr_controller.adaptation import COMPOSITE, PAPER
from ccr_controller.gains import default_gains
from ccr_controller.kernel import ADAPTATION_LAWS
from ccr_controller.law import ProjectedController
from ccr_controller.reference import scenario_reference
from ccr_controller.simulation import SimulationConfig, simulate
from ccr_model import dynamics
from ccr_model.config import default_system_path, load_system
from ccr_model.constraints import PROJECTOR_RCOND, constraints
from ccr_model.fast import constraints as fast_constraints
from ccr_model.fast import dynamics as fast_dynamics
from ccr_model.fast import kinematics as fast_kinematics
from ccr_model.fast import linalg, tendons
from ccr_model.state import ChainState
from ccr_model.statics import solve_equilibrium
from ccr_model.task import task, task_node
from ccr_model.tendons import tendon_map


def _time(fn: Callable[[], object], calls: int) -> tuple[float, float]:
    fn()
    samples = np.empty(calls)
    for i in range(calls):
        t0 = time.perf_counter()
        fn()
        samples[i] = time.perf_counter() - t0
    return float(np.median(samples) * 1e6), float(np.percentile(samples, 90) * 1e6)


#: the stages _inside repeats, by their code (the index here)
INSIDE = ("kinematics", "inertial", "constraints", "regressor", "tendon", "kkt", "projector",
          "allocation", "step", "task", "law_begin", "law_end")


@njit
def _inside(code, reps, pk, cfg, mem, kin, q, qd, theta_p, M, f, A, Adot_qd, e, PB, ref_x,
            ref_xd, task_body, task_node, P, Jt, Y, dS):
    """Stage INSIDE[code] repeated reps times in one compiled loop; a checksum of its results
    keeps the work from being optimized away."""
    G, J, Jd = kin
    acc = 0.0
    ones = np.ones(PB.shape[1])
    for _ in range(reps):
        if code == 0:
            acc += fast_kinematics.chain_kinematics(pk, q, qd)[2][0, 1, 0, 0]
        elif code == 1:
            acc += fast_dynamics.inertial_terms(pk, G, J, Jd, q, qd, theta_p)[1][0]
        elif code == 2:
            acc += fast_constraints.constraint_terms(pk, G, J, Jd, qd)[1][0]
        elif code == 3:
            acc += fast_dynamics.chain_regressor(pk, G, J, Jd, qd, qd, qd)[0, 0]
        elif code == 4:
            acc += tendons.tendon_terms(pk, q, ones)[0][0]
        elif code == 5:
            acc += linalg.kkt_accelerations(M, f, A, Adot_qd, e, qd, 0.01)[0][0]
        elif code == 6:
            acc += linalg.projector(A, PROJECTOR_RCOND)[0][0, 0]
        elif code == 7:
            acc += kernel.allocate(PB, f, 20.0, 1e-10)[0][0]
        elif code == 9:
            acc += fast_kinematics.task_point(pk, G, J, task_body, task_node)[0][0]
        elif code == 10:
            acc += kernel.law_begin(cfg, mem, 3.5e-4, q, qd, ref_x, ref_x, ref_xd, Jt, P)[3][0]
        elif code == 11:
            acc += kernel.law_end(cfg, mem, 3.5e-4, mem.theta_hat, q, qd, qd, qd, qd, P, Y, Y,
                                  True, dS)[1][0]
        else:
            acc += fused.closed_loop_step(pk, cfg, mem, kin, q, qd, theta_p, 3.5e-4, 3.5e-4,
                                          ref_x, ref_xd, ref_x, fused.X_MODEL, task_body,
                                          task_node, 0.01, 0)[0][0]
    return acc


def _time_inside(code: int, reps: int, args: tuple) -> float:
    """Median over 5 repetitions of one compiled loop of reps calls, per call in us."""
    _inside(code, 2, *args)
    samples = []
    for _ in range(5):
        t0 = time.perf_counter()
        _inside(code, reps, *args)
        samples.append((time.perf_counter() - t0) / reps)
    return float(np.median(samples) * 1e6)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m studies.bench_controller", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--calls", type=int, default=3000, help="calls per figure (default 3000)")
    ap.add_argument("--duration", type=float, default=5.0,
                    help="simulated seconds of each ccr-simulate run (default 5)")
    ap.add_argument("--adaptation", choices=ADAPTATION_LAWS, default="composite",
                    help="the adaptive mode's law (paper: the same work as eq. 46 alone; "
                         "composite adds one regressor per step)")
    args = ap.parse_args(argv)
    adaptation = PAPER if args.adaptation == "paper" else COMPOSITE
    chain = load_system(default_system_path())
    q = solve_equilibrium(chain).q
    rng = np.random.default_rng(0)
    qd = 0.01 * rng.normal(size=chain.n)
    n, m = chain.n, len(chain.actuated)
    pk = chain.pack()
    theta_p = 0.7 * chain.theta_nominal
    G, J, Jd = fast_kinematics.chain_kinematics(pk, q, qd)
    A, Adot_qd, e = fast_constraints.constraint_terms(pk, G, J, Jd, qd)
    M, f = fast_dynamics.inertial_terms(pk, G, J, Jd, q, qd, theta_p)
    gains = default_gains("regulation", "plant").gains(n, chain.n_theta, adaptation.law)
    sample = scenario_reference("regulation", "equilibrium", task(chain, ChainState(chain, q)).x)
    ref = sample(0.0)
    tn = task_node(chain)
    ctrl = ProjectedController(chain, gains, "adaptive", theta_true=theta_p,
                               adaptation=adaptation)
    mem = ctrl.memory._replace(has_prev=True)
    step_args = (pk, ctrl.config, mem, (G, J, Jd), q, qd, theta_p, 3.5e-4, 3.5e-4, ref.x, ref.xd,
                 ref.x, fused.X_MODEL, chain.task_point.body, tn, 0.01, 0)
    P, _ = linalg.projector(A, PROJECTOR_RCOND)
    _, dS = tendons.tendon_terms(pk, q, np.ones(m))
    PB = P @ np.ascontiguousarray(dS.T)
    _, Jt = fast_kinematics.task_point(pk, G, J, chain.task_point.body, tn)
    Y = fast_dynamics.chain_regressor(pk, G, J, Jd, qd, qd, qd)

    def harness_step(chain_b, ctrl_b) -> Callable[[], None]:
        def step() -> None:
            state = ChainState(chain_b, q, qd)
            info = ctrl_b.update(0.0, state, ref)
            dynamics.accelerations(chain_b, state, theta_p,
                                   tendon_map(chain_b, state) @ info.u, 0.01)
        return step

    plain = chain.with_backend("reference")
    ctrl_plain = ProjectedController(plain, gains, "adaptive", theta_true=theta_p,
                                     adaptation=adaptation)

    # the same stages on the reference backend (ccr_model's plain numpy per-body terms); the
    # KKT solve, the projector and the allocation are the same compiled kernels on both paths
    kin_p = ChainState(plain, q, qd)

    def fresh() -> ChainState:
        """The reference kinematics in a new state: its terms not computed yet."""
        return ChainState(plain, q, qd, bodies=kin_p.bodies)

    def plain_inertial() -> None:
        state = fresh()
        dynamics.mass_matrix(plain, state, theta_p)
        dynamics.free_force(plain, state, theta_p)

    reference_stages = {
        "kinematics": lambda: ChainState(plain, q, qd),
        "inertial": plain_inertial,
        "constraints": lambda: constraints(plain, fresh()),
        "regressor": lambda: dynamics.regressor(plain, fresh(), qd, qd),
        "tendon": lambda: tendon_map(plain, fresh()),
    }

    # (label, key of the stage in INSIDE or None, the call from Python)
    stages = [
        ("kinematics (3 bodies, 7 points each)", "kinematics",
         lambda: fast_kinematics.chain_kinematics(pk, q, qd)),
        ("M, C qd, F_g, K q, D qd", "inertial",
         lambda: fast_dynamics.inertial_terms(pk, G, J, Jd, q, qd, theta_p)),
        ("A, Adot qd, e", "constraints",
         lambda: fast_constraints.constraint_terms(pk, G, J, Jd, qd)),
        ("regressor Y", "regressor",
         lambda: fast_dynamics.chain_regressor(pk, G, J, Jd, qd, qd, qd)),
        ("tendon map B, S", "tendon", lambda: tendons.tendon_terms(pk, q, np.ones(m))),
        ("KKT solve", "kkt", lambda: linalg.kkt_accelerations(M, f, A, Adot_qd, e, qd, 0.01)),
        ("projector P", "projector", lambda: linalg.projector(A, PROJECTOR_RCOND)),
        ("allocation", "allocation", lambda: kernel.allocate(PB, f, 20.0, 1e-10)),
        ("task point x and its Jacobian", "task",
         lambda: fast_kinematics.task_point(pk, G, J, chain.task_point.body, tn)),
        ("law before the regressors (e, qdot_r, s)", "law_begin",
         lambda: kernel.law_begin(ctrl.config, mem, 3.5e-4, q, qd, ref.x, ref.x, ref.xd, Jt, P)),
        ("law after them (tau_p, rate, allocation)", "law_end",
         lambda: kernel.law_end(ctrl.config, mem, 3.5e-4, mem.theta_hat, q, qd, qd, qd, qd, P,
                                Y, Y, True, dS)),
        ("closed-loop step, compiled (plant + controller)", "step",
         lambda: fused.closed_loop_step(*step_args)),
        ("closed-loop step, harness on compiled kernels", None, harness_step(chain, ctrl)),
        ("closed-loop step, reference path (plain numpy)", None,
         harness_step(plain, ctrl_plain)),
    ]
    inside_args = (pk, ctrl.config, mem, (G, J, Jd), q, qd, theta_p, M, f, A, Adot_qd, e, PB,
                   ref.x, ref.xd, chain.task_point.body, tn, P, Jt, Y, dS)
    plain_calls = max(args.calls // 10, 50)
    load = os.getloadavg()[0]
    print(f"machine: {os.cpu_count()} CPUs, load average {load:.2f}; medians over "
          f"{args.calls} calls (us); 'inside': per call of a compiled loop of them; "
          "'reference': the stage on the plain numpy backend, and how many times 'inside'")
    medians = {}
    inside = {}
    for name, key, fn in stages:
        med, p90 = _time(fn, args.calls if "plain" not in name else plain_calls)
        medians[name] = med
        line = f"  {name:<50s} median {med:8.1f}   p90 {p90:8.1f}"
        if key is not None:
            inside[key] = _time_inside(INSIDE.index(key), args.calls, inside_args)
            line += f"   inside {inside[key]:8.1f}"
        if key in reference_stages:
            ref_med, _ = _time(reference_stages[key], plain_calls)
            line += f"   reference {ref_med:8.1f} ({ref_med / inside[key]:5.1f}x)"
        print(line)
    step, harness, plain_step = (medians[n] for n, _, _ in stages[-3:])
    print(f"  compiled step: {plain_step / step:.1f}x faster than the reference path (plain "
          f"numpy), {harness / step:.1f}x faster than the harness on compiled kernels; "
          f"inside a compiled loop {inside['step']:.1f} us, "
          f"{plain_step / inside['step']:.1f}x faster than the reference path")
    # the step's stages inside (the allocation is part of law_end); with a prediction-error
    # term the law evaluates the regressor twice, at this state and at the previous one
    # (law_begin's has_pred: the timed memory has a previous update and dt > 0)
    n_regressors = 2 if ctrl.config.adapt and ctrl.config.kappa > 0.0 else 1
    named = sum(inside[k] for k in ("kinematics", "inertial", "constraints", "tendon", "kkt",
                                    "projector", "task", "law_begin", "law_end"))
    named += n_regressors * inside["regressor"]
    print(f"  inside the step, its stages add up to {named:.1f} of {inside['step']:.1f} us "
          f"(regressor counted {n_regressors}x); the other {inside['step'] - named:.1f} us are "
          "the stages costing more run together than each alone in its loop (docs/speed.md)")
    for scenario in ("regulation", "tracking"):
        res = simulate(chain, SimulationConfig(scenario=scenario, mode="adaptive",
                                               adaptation=adaptation,
                                               duration=args.duration), q)
        print(f"  ccr-simulate {scenario:<10s} adaptive, {args.duration:g} s at dt "
              f"{res.dt:g} s: wall {res.wall_s:.3f} s, real-time factor "
              f"{res.real_time_factor:.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
