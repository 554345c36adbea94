"""Linear stability of the sampled closed loop: the evidence behind the default gains.

The loop of the offline harness (control held over each plant step, explicit Euler plant) is a
map z_k+1 = F(z_k) on z = (q, qdot, qdot_r of the previous update). About a rest state where the
law's output balances the plant (the zero-tension equilibrium with x_d at its midpoint, exact
model, nominal mode, no tension bound) its Jacobian, by central differences, has a spectral
radius below 1 exactly when small errors die out. Adaptation is left out (theta_hat frozen): it
adds neutral directions, not the sampled-data instability this measures.

    python -m studies.gain_stability

prints that radius for Table II read in SI and for the shipped defaults of both scenarios.
"""

from __future__ import annotations

import numpy as np

from ccr_controller.gains import MODEL_SOURCE_DEFAULTS, PAPER_GAINS, SCENARIO_DEFAULTS, Gains
from ccr_controller.law import ProjectedController
from ccr_controller.reference import ConstantReference
from ccr_controller.terms import StepTerms, constrained_accelerations
from ccr_model import config, statics
from ccr_model.chain import ClosedChain
from ccr_model.rig import BAUMGARTE_TIME


def step_map(chain: ClosedChain, gains: Gains, dt: float, x_target: np.ndarray,
             theta: np.ndarray | None = None, mode: str = "nominal",
             baumgarte_time: float = BAUMGARTE_TIME):
    """F(z) for z = (q, qdot, qdot_r_prev): one control update and one Euler step of the plant."""
    n = chain.n
    th = chain.theta_nominal if theta is None else np.asarray(theta, float)
    ctrl = ProjectedController(chain, gains, mode, tension_bound=1e12)
    ref = ConstantReference(x_target)

    def F(z: np.ndarray) -> np.ndarray:
        q, qd, qdr = z[:n], z[n:2 * n], z[2 * n:]
        ctrl.reset()
        ctrl.set_history(0.0, qdr)  # the previous update, one step ago
        terms = StepTerms.at(chain, q, qd)
        st = ctrl.update(dt, terms, ref(dt))
        force = terms.B @ st.allocation.u_raw
        qdd = constrained_accelerations(terms, th, force, baumgarte_time)
        return np.concatenate([q + dt * qd, qd + dt * qdd, st.qd_r])

    return F


def spectral_radius(chain: ClosedChain, q_rest: np.ndarray, gains: Gains, dt: float,
                    mode: str = "nominal") -> tuple[float, np.ndarray]:
    """Largest |eigenvalue| of the loop's Jacobian about the rest state q_rest, and all of them."""
    n = chain.n
    x_rest = chain.task(chain.kinematics(q_rest))[0]
    F = step_map(chain, gains, dt, x_rest, mode=mode)
    z0 = np.concatenate([q_rest, np.zeros(2 * n)])
    Jm = np.zeros((3 * n, 3 * n))
    for i in range(3 * n):
        h = 1e-7 if i < n else 1e-6
        dz = np.zeros(3 * n)
        dz[i] = h
        Jm[:, i] = (F(z0 + dz) - F(z0 - dz)) / (2 * h)
    ev = np.linalg.eigvals(Jm)
    return float(np.abs(ev).max()), ev


def main() -> int:
    chain = config.load_system(config.default_system_path())
    q_rest = statics.solve_equilibrium(chain).q
    print("spectral radius of the sampled loop about the rest state (stable below 1)")
    tables = (("Table II in SI", PAPER_GAINS), ("defaults, plant source", SCENARIO_DEFAULTS),
              ("defaults, model source", MODEL_SOURCE_DEFAULTS))
    for label, table in tables:
        for scenario in ("regulation", "tracking"):
            d = table[scenario]
            rho, _ = spectral_radius(chain, q_rest, d.gains(chain.n, chain.n_theta), d.dt)
            print(f"  {label:<24s} {scenario:<10s} dt {d.dt:.2e} s   rho {rho:.6f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
