"""Speed of the simulator.

    python -m studies.bench_sim [--duration S] [--dt DT] [--marker-rate F]

Two measurements, one command:

1. core (no ROS): the simulation loop free-running with the realtime schedule (plant state,
   markers, clock, as the node computes them, without publishing) for ``--core-seconds`` of sim
   time; prints the median plant step, the cost of each output, and the free-running
   real-time factor (how much faster than real time the loop could go).
2. node: ``ccr_sim_node`` in realtime mode as its own process (a private ROS domain, localhost
   discovery) for ``--duration`` wall seconds, observed over topics: the real-time factor from
   /clock against the wall clock, marker frames per sim second, and the node's own figures from
   /diagnostics (RTF, overruns, slips, max lag). Passes when RTF >= 0.99 (real time,
   within the measurement's resolution) and no slips.

``--core-only`` skips the node; ``--json`` prints one JSON object instead of text.
Exit code: 0 when the node kept real time (or with --core-only), 1 otherwise.
"""

from __future__ import annotations

import argparse
import json
import os
import random
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from ccr_common.stamps import to_seconds
from ccr_model.rig import REGULATION_DT
from ccr_sim.params import SimParams
from ccr_sim.simulation import Simulation

# FastDDS ports of ids 102..214 fall into Linux's ephemeral range; 0 is everyone's default.
_DOMAIN_IDS = [*range(1, 102), *range(215, 233)]


def bench_core(params: SimParams, sim_seconds: float) -> dict[str, Any]:
    sim = Simulation(params)
    sim.actuator.hold(np.array([2.0, 1.0, -1.0]))
    # warm-up: lazy compilation and caches stay out of the figures
    sim.run(20)
    sim.snapshot()
    sim.marker_frame()
    step_times = []
    q, qd, u = sim.q, sim.qd, sim.actuator.tensions(sim.q, sim.qd)
    for _ in range(200):
        t0 = time.perf_counter()
        sim.plant.step(q, qd, u, sim.dt)
        step_times.append(time.perf_counter() - t0)
    costs: dict[str, list[float]] = {"plant_state": [], "markers": [], "midpoint": []}
    n_steps = round(sim_seconds / sim.dt)
    end = sim.k + n_steps
    sim.pop_due()
    wall0 = time.perf_counter()
    while sim.k < end:
        sim.advance(end - sim.k)
        due = sim.pop_due()
        if "plant_state" in due:
            t0 = time.perf_counter()
            sim.snapshot()
            costs["plant_state"].append(time.perf_counter() - t0)
        if "markers" in due:
            t0 = time.perf_counter()
            sim.marker_frame()
            costs["markers"].append(time.perf_counter() - t0)
        if "midpoint" in due:
            t0 = time.perf_counter()
            sim.midpoint()
            costs["midpoint"].append(time.perf_counter() - t0)
    wall = time.perf_counter() - wall0
    if sim.diverged:
        raise RuntimeError(sim.diverged)
    return {
        "dt": sim.dt,
        "sim_seconds": n_steps * sim.dt,
        "wall_seconds": wall,
        "free_running_rtf": n_steps * sim.dt / wall,
        "plant_step_median_ms": 1e3 * statistics.median(step_times),
        "plant_step_mean_ms": 1e3 * statistics.fmean(step_times),
        "output_median_ms": {k: (1e3 * statistics.median(v) if v else None)
                             for k, v in costs.items()},
    }


def _node_command() -> list[str]:
    exe = Path(sys.executable).parent / "ccr_sim_node"
    return [str(exe)] if exe.exists() else [sys.executable, "-m", "ccr_sim.node"]


def bench_node(overrides: dict[str, Any], duration: float, ready_timeout: float = 180.0
               ) -> dict[str, Any]:
    domain = int(os.environ.get("CCR_BENCH_ROS_DOMAIN_ID") or random.choice(_DOMAIN_IDS))
    os.environ["ROS_DOMAIN_ID"] = str(domain)
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    import rclpy
    import yaml
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from rosgraph_msgs.msg import Clock

    from ccr_common import topics
    from ccr_msgs.msg import MarkerArray

    with tempfile.TemporaryDirectory(prefix="ccr-sim-bench-") as tmp:
        cfg = Path(tmp) / "bench.yaml"
        cfg.write_text(yaml.safe_dump({"/**": {"ros__parameters": overrides}}))
        log = open(Path(tmp) / "node.log", "w+")  # noqa: SIM115 - closed below
        proc = subprocess.Popen([*_node_command(), "--ros-args", "--params-file", str(cfg)],
                                stdout=log, stderr=subprocess.STDOUT, start_new_session=True,
                                env=dict(os.environ, PYTHONUNBUFFERED="1"))
        ctx = rclpy.Context()
        rclpy.init(context=ctx, domain_id=domain)
        node = Node("ccr_sim_bench", context=ctx)
        ex = SingleThreadedExecutor(context=ctx)
        ex.add_node(node)
        reliable = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
        clock: list[tuple[float, float]] = []  # (wall, sim)
        frames: list[tuple[float, int]] = []  # (sim stamp, frame number)
        diags: list[dict[str, str]] = []
        node.create_subscription(Clock, topics.CLOCK, lambda m: clock.append(
            (time.monotonic(), to_seconds(m.clock))), reliable)
        node.create_subscription(MarkerArray, topics.MARKERS, lambda m: frames.append(
            (to_seconds(m.header.stamp), m.frame_number)), reliable)
        node.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, lambda m: diags.append(
            {kv.key: kv.value for kv in m.status[0].values}), 10)
        try:
            deadline = time.monotonic() + ready_timeout
            while not clock:
                if proc.poll() is not None or time.monotonic() > deadline:
                    log.seek(0)
                    raise RuntimeError(f"ccr_sim_node did not start:\n{log.read()[-3000:]}")
                ex.spin_once(timeout_sec=0.1)
            warm = time.monotonic() + 2.0  # discovery, first chunks
            while time.monotonic() < warm:
                ex.spin_once(timeout_sec=0.05)
            i0 = len(clock)
            f0 = len(frames)
            end = time.monotonic() + duration
            while time.monotonic() < end:
                ex.spin_once(timeout_sec=0.05)
            wall_a, sim_a = clock[i0]
            wall_b, sim_b = clock[-1]
            window = frames[f0:]
            last = diags[-1] if diags else {}
        finally:
            node.destroy_node()
            rclpy.try_shutdown(context=ctx)
            try:
                os.killpg(proc.pid, 2)
                proc.wait(timeout=5)
            except (ProcessLookupError, subprocess.TimeoutExpired):
                os.killpg(proc.pid, 9)
                proc.wait(timeout=5)
            log.close()
    span = window[-1][0] - window[0][0] if len(window) > 1 else 0.0
    return {
        "ros_domain_id": domain,
        "wall_seconds": wall_b - wall_a,
        "sim_seconds": sim_b - sim_a,
        "rtf": (sim_b - sim_a) / (wall_b - wall_a),
        "marker_frames_per_sim_second": (len(window) - 1) / span if span > 0 else None,
        # frames the node numbered but this subscriber never saw (keep-last queues overflow
        # when the observer itself is starved of CPU)
        "marker_frames_missed_by_observer": sum(
            b[1] - a[1] - 1 for a, b in zip(window, window[1:], strict=False)),
        "node_diagnostics": {k: last.get(k) for k in (
            "real_time_factor", "real_time_factor_total", "overruns", "slips", "max_lag_ms",
            "steps")},
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m studies.bench_sim", description=__doc__.split(
        "\n\n")[0])
    ap.add_argument("--dt", type=float, default=REGULATION_DT)
    ap.add_argument("--marker-rate", type=float, default=250.0)
    ap.add_argument("--plant-state-rate", type=float, default=100.0)
    ap.add_argument("--duration", type=float, default=20.0, help="node run, wall seconds")
    ap.add_argument("--core-seconds", type=float, default=2.0, help="core run, sim seconds")
    ap.add_argument("--core-only", action="store_true")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    overrides = {"timing_mode": "realtime", "dt": args.dt, "marker_rate": args.marker_rate,
                 "plant_state_rate": args.plant_state_rate, "diagnostics_period": 1.0}
    result: dict[str, Any] = {"settings": overrides,
                              "load_average_1min_before": os.getloadavg()[0],
                              "cpus": os.cpu_count()}
    result["core"] = bench_core(SimParams.from_mapping(overrides), args.core_seconds)
    ok = True
    if not args.core_only:
        result["node"] = bench_node(overrides, args.duration)
        diag = result["node"]["node_diagnostics"]
        ok = result["node"]["rtf"] >= 0.99 and diag.get("slips") in ("0", None)
        result["kept_real_time"] = ok
    if args.json:
        print(json.dumps(result, indent=2))
        return 0 if ok else 1
    c = result["core"]
    print(f"settings: {overrides}")
    print(f"machine: {result['cpus']} CPUs, load average {result['load_average_1min_before']:.2f}"
          " before the run (other processes slow the figures down)")
    print(f"core: plant step median {c['plant_step_median_ms']:.4f} ms, mean "
          f"{c['plant_step_mean_ms']:.4f} ms; outputs (median ms): "
          + ", ".join(f"{k} {v:.4f}" for k, v in c["output_median_ms"].items() if v is not None))
    print(f"core: free-running RTF {c['free_running_rtf']:.3f} "
          f"({c['sim_seconds']:.2f} sim s in {c['wall_seconds']:.2f} wall s)")
    if "node" in result:
        n = result["node"]
        print(f"node: RTF {n['rtf']:.4f} over {n['wall_seconds']:.1f} wall s "
              f"({n['sim_seconds']:.2f} sim s); markers "
              f"{n['marker_frames_per_sim_second']:.2f} frames per sim s, "
              f"{n['marker_frames_missed_by_observer']} missed by this observer")
        print(f"node diagnostics: {n['node_diagnostics']}")
        print("kept real time (RTF >= 0.99, no slips):", "yes" if ok else "NO")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
