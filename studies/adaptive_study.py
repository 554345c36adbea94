"""The adaptive law against nominal and the oracle, offline: every figure of the acceptance table.

    python -m studies.adaptive_study [--duration 20] [--long 60] [--random 4] [--seed 1]

For both scenarios and true inertia 0.5 / 0.7 / 1.0 / 1.5 x nominal, the adaptive (composite law),
nominal and oracle controllers with identical Lambda, K_s and dt: full-run and tail (t >= 2 s)
RMSE, final error, the arms' final rho A estimates over the truth and the range of
theta_hat / theta_true. Then reachable smooth references (the true chain's midpoint under
smooth random tensions) at 0.5 and 1.5 x, and one long run per scenario whose tail is compared
between its two halves (an error that creeps up shows as a growing second half). Each criterion
prints PASS or FAIL.
"""

from __future__ import annotations

import argparse
import os
import platform

import numpy as np

from ccr_controller.reference import WaypointReference
from ccr_controller.simulation import SimulationConfig, SimulationResult, simulate
from ccr_model.config import default_system_path, load_system
from ccr_model.plant import Plant
from ccr_model.state import ChainState
from ccr_model.statics import solve_equilibrium
from ccr_model.task import task

CONTROLLERS = ("adaptive", "nominal", "oracle")


def _tail(res: SimulationResult, t0: float = 2.0, t1: float = np.inf) -> float:
    keep = (res.t >= t0) & (res.t <= t1)
    return float(1e3 * np.sqrt(np.mean(np.sum(res.e[keep] ** 2, axis=1))))


def reachable_reference(chain, q0: np.ndarray, theta: np.ndarray, rng: np.random.Generator,
                        duration: float, bound: float = 3.0) -> WaypointReference:
    """A smooth reference inside the workspace: the true chain's midpoint under smooth random
    tensions (per tendon a_1 (1 - cos w_1 t) + a_2 sin w_2 t, |a| <= bound / 2, w in
    0.3..1.5 rad/s), sampled every 50 ms and joined by a C2 spline. Reachable by construction."""
    plant = Plant(chain, theta=theta, integrator="semi_implicit")
    m = len(chain.actuated)
    a = rng.uniform(-0.5, 0.5, (2, m)) * bound
    w = rng.uniform(0.3, 1.5, (2, m))
    h, every = 1e-3, 50
    q, qd = q0.copy(), np.zeros(chain.n)
    times, points = [], []
    for k in range(int(round(duration / h)) + every):
        t = k * h
        if k % every == 0:
            times.append(t)
            points.append(task(chain, ChainState(chain, q)).x)
        u = a[0] * (1.0 - np.cos(w[0] * t)) + a[1] * np.sin(w[1] * t)
        q, qd = plant.step(q, qd, u, h)
    return WaypointReference(np.array(times), np.array(points), interpolation="cubic")


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m studies.adaptive_study",
                                description=__doc__.split("\n\n")[0])
    p.add_argument("--duration", type=float, default=20.0)
    p.add_argument("--long", type=float, default=60.0)
    p.add_argument("--random", type=int, default=4)
    p.add_argument("--seed", type=int, default=1)
    args = p.parse_args(argv)
    chain = load_system(default_system_path())
    q0 = solve_equilibrium(chain).q
    nom = chain.theta_nominal
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} CPUs, "
          f"load {os.getloadavg()[0]:.2f}")
    ok = True

    def check(name: str, cond: bool) -> None:
        nonlocal ok
        ok &= bool(cond)
        print(f"  {'PASS' if cond else 'FAIL'}  {name}")

    def run(scenario: str, mode: str, scale: float, duration: float, reference=None):
        cfg = SimulationConfig(scenario=scenario, mode=mode, duration=duration,
                               inertia_scale=scale, record_every=10)
        return simulate(chain, cfg, q0, reference=reference)

    head = (f"{'scenario':<10} {'scale':>5} {'controller':<9} {'RMSE':>7} {'tail':>7} "
            f"{'final':>7} {'arms rhoA/true':>16} {'rod rhoA/true':>13} {'theta/true range':>17}")
    print(head)
    print("-" * len(head))
    table: dict[tuple[str, float, str], SimulationResult] = {}
    for scenario in ("regulation", "tracking"):
        for scale in (0.5, 0.7, 1.0, 1.5):
            for mode in CONTROLLERS:
                r = run(scenario, mode, scale, args.duration)
                table[scenario, scale, mode] = r
                ratio = r.theta_hat / (scale * nom)
                print(f"{scenario:<10} {scale:5.1f} {mode:<9} {r.metrics['rmse_mm']:7.3f} "
                      f"{_tail(r):7.4f} {r.metrics['final_error_mm']:7.4f} "
                      f"{ratio[-1, 3]:8.4f}{ratio[-1, 7]:8.4f} {ratio[-1, 11]:13.4f} "
                      f"{ratio.min():8.3f}..{ratio.max():<7.3f}"
                      + (f"  FAILED: {r.failure}" if r.failure else ""))
    print("criteria (offline, identical gains):")
    for scenario in ("regulation", "tracking"):
        for scale in (0.5, 0.7, 1.0, 1.5):
            a, n = table[scenario, scale, "adaptive"], table[scenario, scale, "nominal"]
            ratio = a.theta_hat / (scale * nom)
            if scale == 1.0:
                check(f"{scenario} 1.0x: adaptive tail {_tail(a):.4f} within 5 % + 1 um of "
                      f"nominal's {_tail(n):.4f}", _tail(a) <= 1.05 * _tail(n) + 1e-3)
                continue
            check(f"{scenario} {scale}x: tail {_tail(a):.4f} <= 0.5 x nominal {_tail(n):.4f}",
                  _tail(a) <= 0.5 * _tail(n))
            ra, rn = a.metrics["rmse_mm"], n.metrics["rmse_mm"]
            check(f"{scenario} {scale}x: RMSE {ra:.4f} <= 1.02 x nominal {rn:.4f}",
                  ra <= 1.02 * rn)
            check(f"{scenario} {scale}x: arms' rho A within 5 % ({ratio[-1, 3]:.4f}, "
                  f"{ratio[-1, 7]:.4f})", bool(np.all(np.abs(ratio[-1, [3, 7]] - 1) <= 0.05)))
            check(f"{scenario} {scale}x: every estimate positive and bounded "
                  f"({(a.theta_hat / nom).min():.3f}..{(a.theta_hat / nom).max():.3f} x nominal)",
                  bool(np.all(a.theta_hat > 0) and np.all(a.theta_hat <= 5.0 * nom + 1e-300)))
    rng = np.random.default_rng(args.seed)
    print(f"reachable smooth references (seed {args.seed}), {args.duration:g} s:")
    for i in range(args.random):
        for scale in (0.5, 1.5):
            ref = reachable_reference(chain, q0, scale * nom, rng, args.duration)
            a = run("tracking", "adaptive", scale, args.duration, ref)
            n = run("tracking", "nominal", scale, args.duration, ref)
            o = run("tracking", "oracle", scale, args.duration, ref)
            ta, tn, to = _tail(a), _tail(n), _tail(o)
            ratio = a.theta_hat / (scale * nom)
            print(f"  reference {i} at {scale}x: tail adaptive {ta:.4f} / nominal {tn:.4f} / "
                  f"oracle {to:.4f} mm, RMSE {a.metrics['rmse_mm']:.3f} / "
                  f"{n.metrics['rmse_mm']:.3f} / {o.metrics['rmse_mm']:.3f}, arms rho A "
                  f"{ratio[-1, 3]:.4f} {ratio[-1, 7]:.4f}")
            check(f"reference {i} {scale}x: tail <= 0.5 x nominal, RMSE <= 1.02 x nominal, "
                  "arms' rho A within 5 %",
                  ta <= 0.5 * tn and a.metrics["rmse_mm"] <= 1.02 * n.metrics["rmse_mm"]
                  and bool(np.all(np.abs(ratio[-1, [3, 7]] - 1) <= 0.05)))
            check(f"reference {i} {scale}x: 90 % of the oracle's tail gain "
                  f"({tn - ta:.4f} of {tn - to:.4f} mm)", tn - ta >= 0.9 * (tn - to))
    print(f"long runs, {args.long:g} s at 0.7x (adaptive):")
    for scenario in ("regulation", "tracking"):
        a = run(scenario, "adaptive", 0.7, args.long)
        half = 0.5 * args.long
        first, second = _tail(a, 2.0, half), _tail(a, half)
        ratio = a.theta_hat / nom
        print(f"  {scenario}: tail 2 s..{half:g} s {first:.4f} mm, {half:g} s..end "
              f"{second:.4f} mm; theta_hat {ratio.min():.3f}..{ratio.max():.3f} x nominal")
        check(f"{scenario} {args.long:g} s: no creep (second half <= first half + 1 um), "
              "estimates positive and bounded",
              second <= first + 1e-3 and bool(np.all(a.theta_hat > 0))
              and bool(np.all(a.theta_hat <= 5.0 * nom)) and a.failure is None)
    print("all criteria PASS" if ok else "some criteria FAIL")
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
