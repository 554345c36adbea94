"""The controller's 25 Hz update with the `model` state source, as the rig's graphs run it.

    python -m studies.bench_model_source [--samples 50]

Times (CPU time of the process, so that a loaded machine does not count other processes' work)
ControllerCore.on_midpoint (one 40 ms period: the observer, 114 compiled substeps of the
model, the reference over the period) per scenario, and beside it the same update with the
reference sampled substep by substep in Python (how it was done before
Reference.positions_and_velocities), so the two compare in one run. Prints the machine's load.
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

from ccr_controller.core import ControllerCore
from ccr_controller.params import validate
from ccr_controller.reference import Reference
from ccr_model.config import default_system_path, load_system
from ccr_model.rig import TRUE_INERTIA_SCALE
from ccr_model.statics import solve_equilibrium


def _one_by_one(self: Reference, ts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    return Reference.positions_and_velocities(self, ts)


def _time_updates(core: ControllerCore, samples: int) -> np.ndarray:
    core.reset()
    x = core.rest_midpoint.copy()
    rng = np.random.default_rng(0)
    times = []
    for k in range(samples + 3):
        t = 0.04 * k
        meas = x + 4e-4 * rng.standard_normal(3)
        start = time.process_time()
        core.on_midpoint(t, meas)
        if k >= 3:  # the first periods are the start (first sample, observer's first offset)
            times.append(time.process_time() - start)
    return np.array(times)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--samples", type=int, default=50, help="timed updates per case")
    args = ap.parse_args(argv)
    chain = load_system(default_system_path())
    q0 = solve_equilibrium(chain).q
    print(f"machine: {os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.2f}")
    print(f"{'scenario':<11} {'mode':<9} {'update CPU ms':>14} "
          f"{'one-by-one ref':>15} {'ratio':>6}")
    for scenario in ("regulation", "tracking"):
        for mode in ("adaptive", "nominal"):
            core = ControllerCore(validate({"state_source": "model", "mode": mode,
                                            "scenario": scenario,
                                            "true_inertia_scale": TRUE_INERTIA_SCALE}),
                                  chain=chain, q_rest=q0)
            core.warm_up()
            fast = np.median(_time_updates(core, args.samples)) * 1e3
            ref = core.reference
            kind = type(ref)
            original = kind.positions_and_velocities
            kind.positions_and_velocities = _one_by_one  # type: ignore[method-assign]
            try:
                slow = np.median(_time_updates(core, args.samples)) * 1e3
            finally:
                kind.positions_and_velocities = original  # type: ignore[method-assign]
            print(f"{scenario:<11} {mode:<9} {fast:>14.2f} {slow:>15.2f} {slow / fast:>6.2f}")
    print("budget at 25 Hz: 40 ms per update")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
