"""The figures of docs/state_estimation.md: the bridge's estimators on the simulated rig, offline.

ccr_sim's Simulation (0.7 x nominal inertia, dt = 1 ms, 0.5 mm marker noise, 1 % occlusion, a
rotated and shifted Vicon frame) under the tensions of a scenario gives 25 Hz marker frames:
``step``: u = (8, 6, -6) N from t = 0 (the bridge's end-to-end test; the rig rings at its first
mode, ~3.5 Hz, with sub-millimetre amplitude); ``sine``: u = (8, 6, -6) N x (1 - cos(2 pi f t)) / 2,
f = 0.5 Hz (a slow, smooth motion of about 10 mm). Each
frame goes through BridgeCore with the 'model' and the 'chain' estimators (the latter at several
velocity bandwidths). Printed: midpoint RMS error against the plant's midpoint, the chain's
midpoint-velocity error J qdot against the plant's, and the per-frame cost.

Run: .venv/bin/python scripts/chain_estimate_study.py [--scenario step|sine] [--seconds 8]
[--seeds 3] [--bandwidths 2 3 5 8]
"""

from __future__ import annotations

import argparse

import numpy as np

from ccr_model.state import ChainState
from ccr_model.task import task
from ccr_sim.params import SimParams
from ccr_sim.simulation import Simulation
from ccr_vicon_bridge.core import BridgeCore
from ccr_vicon_bridge.params import BridgeParams

U_MAX = np.array([8.0, 6.0, -6.0])
SINE_HZ = 0.5


def tensions(scenario: str, t: float) -> np.ndarray:
    if scenario == "step":
        return U_MAX
    return U_MAX * 0.5 * (1.0 - np.cos(2.0 * np.pi * SINE_HZ * t))


def run(scenario: str, seconds: float, seed: int, bandwidths: list[float], settle: float
        ) -> dict[str, dict]:
    sim = Simulation(SimParams.from_mapping({
        "dt": 1e-3, "marker_rate": 25.0, "marker_noise_mm": 0.5, "seed": seed,
        "marker_occlusion_probability": 0.01,
        "world_to_vicon": [0.4, -0.2, 1.1, 0.05, -0.1, 0.8]}))
    ch = sim.chain
    cores = {"model": BridgeCore(BridgeParams.from_mapping({"estimator": "model"}))}
    for f in bandwidths:
        cores[f"chain {f:g} Hz"] = BridgeCore(BridgeParams.from_mapping(
            {"estimator": "chain", "filter_bandwidth": f}))
    out = {k: {"mid": [], "vel": [], "speed": [], "cost": []} for k in cores}
    steps = int(round(1.0 / (25.0 * sim.dt)))
    for _ in range(int(seconds * 25.0)):
        frame = sim.marker_frame()
        t = sim.t
        kin_true = ChainState(ch, sim.q, sim.qd)
        x_true, J_true, _ = task(ch, kin_true)
        v_true = J_true @ sim.qd
        for name, core in cores.items():
            o = core.process(frame.names, frame.positions, frame.occluded, t, frame.frame_number)
            if o.midpoint is None or t < settle:
                continue
            r = out[name]
            r["mid"].append(np.linalg.norm(o.midpoint - x_true))
            r["cost"].append(o.estimate.seconds)
            if o.chain_state is not None:
                J = task(ch, ChainState(ch, o.chain_state.q)).J
                r["vel"].append(np.linalg.norm(J @ o.chain_state.qdot - v_true))
                r["speed"].append(np.linalg.norm(v_true))
        for _ in range(steps):  # the tension held over each 1 ms step
            sim.actuator.hold(tensions(scenario, sim.t))
            sim.run(1)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", choices=("step", "sine"), default="step")
    ap.add_argument("--seconds", type=float, default=8.0)
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--settle", type=float, default=1.5, help="s left out at the start")
    ap.add_argument("--bandwidths", type=float, nargs="+", default=[2.0, 3.0, 5.0, 8.0])
    a = ap.parse_args()
    total: dict[str, dict] = {}
    for seed in range(1, a.seeds + 1):
        for name, r in run(a.scenario, a.seconds, seed, a.bandwidths, a.settle).items():
            acc = total.setdefault(name, {k: [] for k in r})
            for k, v in r.items():
                acc[k].extend(v)
    rms = lambda v: 1e3 * float(np.sqrt(np.mean(np.square(v))))  # noqa: E731
    for name, r in total.items():
        line = f"{name:>14}: {len(r['mid'])} frames, midpoint RMS {rms(r['mid']):.3f} mm"
        if r["vel"]:
            line += (f", midpoint velocity error RMS {rms(r['vel']):.2f} mm/s (true speed RMS "
                     f"{rms(r['speed']):.2f} mm/s)")
        c = 1e3 * np.array(r["cost"])
        line += f", cost median {np.median(c):.2f} ms, p99 {np.percentile(c, 99):.2f} ms"
        print(line)


if __name__ == "__main__":
    main()
