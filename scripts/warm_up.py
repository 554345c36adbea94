"""Compile the numba kernels once, at set-up, into their on-disk cache.

Every compiled path a node or a command takes is run once on the shipped rig: the model's
terms, the plant, the controller (plant and model state sources, both adaptation laws), the
compiled offline loop, the simulator and the bridge with the chain estimator. Afterwards a
first start loads kernels from the cache (about a second) instead of compiling them (about a
minute on a 2-core machine), so no node pays for it after saying "ready". Run by
scripts/setup.sh; safe to run again (a warm cache makes it quick).

Compiling is single-threaded, so the parts below compile in one process each, as many at a
time as there are cores; then one process runs every part again. That pass finds every
kernel in the cache (it only loads them), unless two parts raced to save the same kernel's
index entry and one was lost: then it compiles that one, so the cache is complete either way.
``--part NAME`` runs one part alone.
"""

from __future__ import annotations

import argparse
import functools
import os
import subprocess
import sys
import time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor

import numpy as np


@functools.cache  # the in-process pass runs every part: one load and one statics solve
def _rig():
    from ccr_model.config import default_system_path, load_system
    from ccr_model.statics import solve_equilibrium

    chain = load_system(default_system_path())
    return chain, solve_equilibrium(chain).q


def controllers() -> None:
    """The controller node's paths, as the shipped graphs run it: with the true inertia known
    (V, the oracle) and without, on both state sources."""
    from ccr_controller.core import ControllerCore
    from ccr_controller.params import validate

    chain, q0 = _rig()
    for source in ("model", "plant"):
        for scale in (0.0, 0.7):
            for mode in ("adaptive", "oracle") if scale else ("adaptive",):
                params = validate({"state_source": source, "mode": mode,
                                   "true_inertia_scale": scale})
                ControllerCore(params, chain=chain, q_rest=q0).warm_up()


def offline_loop() -> None:
    """ccr-simulate's loops: compiled and reference, both adaptation laws."""
    from ccr_controller.adaptation import COMPOSITE, PAPER
    from ccr_controller.simulation import SimulationConfig, simulate

    chain, q0 = _rig()
    for adaptation in (COMPOSITE, PAPER):
        for fused in (True, False):
            simulate(chain, SimulationConfig(duration=0.002, adaptation=adaptation, fused=fused),
                     q0)


def plants_and_bridge() -> None:
    """The shipped graphs' plants: tension-driven (sim), tendon-displacement driven at the
    rehearsal's 1 ms step (the emulated servos wind the tendons) and with the servos' motion
    (sim_rig); and the bridge's chain estimator on the sim's markers."""
    from ccr_sim.params import SimParams
    from ccr_sim.simulation import Simulation
    from ccr_vicon_bridge.core import BridgeCore
    from ccr_vicon_bridge.params import BridgeParams

    chain, _ = _rig()
    for plant in ({}, {"actuation_mode": "displacement", "dt": 0.001},
                  {"actuation_mode": "displacement", "servo_motion": True}):
        Simulation(SimParams.from_mapping(plant), chain=chain).run(2)
    sim = Simulation(SimParams.from_mapping({}), chain=chain)
    sim.run(2)
    frame = sim.marker_frame()
    bridge = BridgeCore(BridgeParams.from_mapping({}))
    for k in range(2):
        bridge.process(frame.names, frame.positions, np.asarray(frame.occluded, dtype=bool),
                       0.04 * k, frame.frame_number + k)


#: the parts, longest first (so the pool starts them first)
PARTS: dict[str, Callable[[], None]] = {
    "controllers": controllers,
    "offline_loop": offline_loop,
    "plants_and_bridge": plants_and_bridge,
}


def _compile_in_parallel(workers: int) -> int:
    """Each part in its own process, at most ``workers`` at a time; 0 when all succeeded."""
    def run(name: str) -> int:
        return subprocess.run([sys.executable, __file__, "--part", name]).returncode

    with ThreadPoolExecutor(workers) as pool:
        codes = dict(zip(PARTS, pool.map(run, PARTS), strict=True))
    failed = [name for name, code in codes.items() if code != 0]
    if failed:
        print(f"[setup] error: scripts/warm_up.py --part {' / '.join(failed)} failed",
              file=sys.stderr)
        return 1
    return 0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--part", choices=tuple(PARTS), help="run this part only, in this process")
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1,
                    help="parts compiled at once (default: one per core)")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    if args.part is not None:
        PARTS[args.part]()
        return 0
    if args.workers > 1 and _compile_in_parallel(args.workers) != 0:
        return 1
    t1 = time.perf_counter()
    for part in PARTS.values():
        part()
    print(f"[setup]   numba kernels compiled or loaded ({t1 - t0:.0f} s, then every part "
          f"from the cache in {time.perf_counter() - t1:.0f} s)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
