"""Linear stability of the sampled closed loop: the evidence behind the default gains and the
model source's step (ccr_controller/stability.py computes it).

    python -m studies.gain_stability

prints the spectral radius for Table II read in SI, for the shipped defaults of both scenarios
and state sources at their steps, and for the model source's gains over a range of steps with
the explicit integrators and the linearly implicit one.
"""

from __future__ import annotations

from ccr_controller.gains import (
    MODEL_SOURCE_DEFAULTS,
    PAPER_GAINS,
    SCENARIO_DEFAULTS,
    TWO_DOF_DEFAULTS,
)
from ccr_controller.params import LINEAR_IMPLICIT_DT
from ccr_controller.stability import spectral_radius
from ccr_model import config, statics
from ccr_model.rig import REGULATION_DT

#: s, the model steps swept for the model source's gains
STEPS = (REGULATION_DT, 1e-3, 2e-3, 4e-3, 8e-3)


def main() -> int:
    chain = config.load_system(config.default_system_path())
    q_rest = statics.solve_equilibrium(chain).q
    print("spectral radius of the sampled loop about the rest state (stable below 1)")
    tables = (("Table II in SI", PAPER_GAINS, "projected"),
              ("defaults, plant source", SCENARIO_DEFAULTS, "projected"))
    for label, table, inverse in tables:
        for scenario in ("regulation", "tracking"):
            d = table[scenario]
            rho, _ = spectral_radius(chain, q_rest, d.gains(chain.n, chain.n_theta), d.dt,
                                     task_inverse=inverse)
            print(f"  {label:<30s} {scenario:<10s} euler dt {d.dt:.2e} s   rho {rho:.6f}")
    print(f"model source (its own model, every substep; shipped step: linear_implicit "
          f"{LINEAR_IMPLICIT_DT:g} s)")
    for label, table, inverse in (("paper scheme (0.03 x Table II)", MODEL_SOURCE_DEFAULTS,
                                   "projected"),
                                  ("two_dof scheme", TWO_DOF_DEFAULTS, "constrained")):
        for scenario in ("regulation", "tracking"):
            gains = table[scenario].gains(chain.n, chain.n_theta)
            for integrator in ("semi_implicit", "linear_implicit"):
                row = "  ".join(
                    f"{dt * 1e3:g} ms {spectral_radius(chain, q_rest, gains, dt, integrator=integrator, task_inverse=inverse)[0]:.4f}"  # noqa: E501
                    for dt in STEPS)
                print(f"  {label:<30s} {scenario:<10s} {integrator:<15s} {row}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
