"""Compile the numba kernels once, at set-up, into their on-disk cache.

Every compiled path a node or a command takes is run once on the shipped rig: the model's
terms, the plant, the controller (plant and model state sources, both adaptation laws), the
compiled offline loop, the simulator and the bridge with the chain estimator. Afterwards a
first start loads kernels from the cache (about a second) instead of compiling them (about a
minute on a 2-core machine), so no node pays for it after saying "ready". Run by
scripts/setup.sh; safe to run again (a warm cache makes it quick).
"""

from __future__ import annotations

import time

import numpy as np


def main() -> int:
    t0 = time.perf_counter()
    from ccr_controller.adaptation import COMPOSITE, PAPER
    from ccr_controller.core import ControllerCore
    from ccr_controller.params import validate
    from ccr_controller.simulation import SimulationConfig, simulate
    from ccr_model.config import default_system_path, load_system
    from ccr_model.statics import solve_equilibrium
    from ccr_sim.simulation import SimParams, Simulation
    from ccr_vicon_bridge.core import BridgeCore
    from ccr_vicon_bridge.params import BridgeParams

    chain = load_system(default_system_path())
    q0 = solve_equilibrium(chain).q
    # as the shipped graphs run it: with the true inertia known (V, the oracle) and without
    for source in ("model", "plant"):
        for scale in (0.0, 0.7):
            for mode in ("adaptive", "oracle") if scale else ("adaptive",):
                params = validate({"state_source": source, "mode": mode,
                                   "true_inertia_scale": scale})
                ControllerCore(params, chain=chain, q_rest=q0).warm_up()
    for adaptation in (COMPOSITE, PAPER):
        for fused in (True, False):
            simulate(chain, SimulationConfig(duration=0.002, adaptation=adaptation, fused=fused),
                     q0)
    # the shipped graphs' plants: tension-driven (sim, sim_rig) and tendon-displacement driven
    # at the rehearsal's 1 ms step (the emulated servos wind the tendons)
    for plant in ({}, {"actuation_mode": "displacement", "dt": 0.001}):
        Simulation(SimParams.from_mapping(plant), chain=chain).run(2)
    sim = Simulation(SimParams.from_mapping({}), chain=chain)
    sim.run(2)
    frame = sim.marker_frame()
    bridge = BridgeCore(BridgeParams.from_mapping({}))
    for k in range(2):
        bridge.process(frame.names, frame.positions, np.asarray(frame.occluded, dtype=bool),
                       0.04 * k, frame.frame_number + k)
    print(f"[setup]   numba kernels compiled or loaded ({time.perf_counter() - t0:.0f} s)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
