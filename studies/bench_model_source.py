"""The controller's 25 Hz update with the `model` state source, as the rig's graphs run it.

    python -m studies.bench_model_source [--samples 200]

Times ControllerCore.on_midpoint (one measurement: the observer, the model's substeps to the
horizon, the reference over them) in CPU time of the process, so that a loaded machine does not
count other processes' work, for each scenario and mode with the shipped settings (the two_dof
scheme on the linearly implicit 4 ms step) beside the paper's scheme on the same step and on
the paper's explicit Euler at 3.5e-4 s (114 substeps): median, p99 and max, and the ratio of
the explicit reference's median to the shipped one's, measured in the same run. Prints the
machine's load.
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

from ccr_controller.core import ControllerCore
from ccr_controller.params import validate
from ccr_model.config import default_system_path, load_system
from ccr_model.rig import REGULATION_DT, TRUE_INERTIA_SCALE
from ccr_model.statics import solve_equilibrium

#: the settings compared: label -> controller parameters beside the scenario and mode
CASES = {
    "shipped (two_dof, 4 ms)": {},
    "paper scheme, 4 ms": {"scheme": "paper"},
    "paper scheme, euler 0.35 ms": {"scheme": "paper", "model_integrator": "euler",
                                    "model_dt": REGULATION_DT},
}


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
    ap.add_argument("--samples", type=int, default=200, help="timed updates per case")
    args = ap.parse_args(argv)
    chain = load_system(default_system_path())
    q0 = solve_equilibrium(chain).q
    print(f"machine: {os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.2f}")
    print(f"{'scenario':<11} {'mode':<9} {'settings':<29} {'median ms':>10} {'p99 ms':>8} "
          f"{'max ms':>8} {'ref/this':>9}")
    for scenario in ("regulation", "tracking"):
        for mode in ("adaptive", "nominal"):
            medians = {}
            rows = []
            for label, extra in CASES.items():
                core = ControllerCore(validate({"state_source": "model", "mode": mode,
                                                "scenario": scenario,
                                                "true_inertia_scale": TRUE_INERTIA_SCALE,
                                                **extra}), chain=chain, q_rest=q0)
                core.warm_up()
                ms = 1e3 * _time_updates(core, args.samples)
                medians[label] = float(np.median(ms))
                rows.append((label, ms))
            reference = medians["paper scheme, euler 0.35 ms"]
            for label, ms in rows:
                print(f"{scenario:<11} {mode:<9} {label:<29} {np.median(ms):>10.2f} "
                      f"{np.percentile(ms, 99):>8.2f} {ms.max():>8.2f} "
                      f"{reference / np.median(ms):>9.2f}")
    print("budget at 25 Hz: 40 ms per update")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
