"""The rehearsal graph on one host against the same graph split over three, measured by the
project's own analysis: `ccr-experiment` runs each trial and analyses its bag (Table III, the
true midpoint's error, the loop's latency from the publish times: ccr_bringup.loop_latency).

    sudo .venv/bin/python tests/distributed/measure_split.py --runs 3 --duration 30 \
        --scenario regulation --seed 0 --out runs/split

Each run is a fresh graph in fresh network namespaces (netns.py). One host: `ccr-experiment
--graph rehearsal` on one namespace (the whole graph, LOCALHOST). Split: capture, control and
bus namespaces on one switch; `ccr-launch rehearsal --host capture start_paused:=true` and
`--host bus`, and on the control host `ccr-experiment` with CCR_HOST=control, which starts
the control part, waits for the peers, unpauses the simulator and records. The same seed and
inertia scale on every run of a scenario, the layouts alternating (one, split, one, ...) so
that the machine's load falls on both alike. Prints one line per run and the means; writes
summary.json (each run's figures and the load average before and after it).

Needs CAP_NET_ADMIN (root). Not a test: the figures it prints depend on the machine.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import statistics
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(HERE.parent))

from netns import Network, unavailable  # noqa: E402

from ccr_bringup.loop_latency import loop_latency  # noqa: E402
from ccr_bringup.run_record import from_bag  # noqa: E402
from ros_helpers import console_script, pick_domain_id  # noqa: E402

HOSTS = ("capture", "control", "bus")
START_TIMEOUT = 180.0


#: how the controller's log says it latched a fault (ccr_controller/node.py)
CONTROLLER_FAULT = "controller fault, commanding zero tension"


def experiment(out: Path, args: argparse.Namespace, port: Path) -> list[str]:
    return [os.fspath(console_script("ccr-experiment")), "--graph", "rehearsal",
            "--scenario", args.scenario, "--controller", "adaptive",
            "--duration", str(args.duration), "--seed", str(args.seed),
            "--inertia-scale", str(args.inertia_scale), "--out", os.fspath(out),
            "--timeout", str(run_timeout(args)), "--progress", "never",
            "--", f"port:={port}"]


def run_timeout(args: argparse.Namespace) -> float:
    """s of wall time a run may take: a run that stalls (the controller latched a fault and
    answers nothing) ends there."""
    return 4 * args.duration + START_TIMEOUT


def run_once(layout: str, index: int, args: argparse.Namespace) -> dict:
    folder = args.out / f"{index:02d}_{layout}"
    folder.mkdir(parents=True, exist_ok=True)
    port = folder / "ttyDXL"
    timeout = run_timeout(args) + 60
    hosts = ["rig"] if layout == "one" else list(HOSTS)
    load_before = os.getloadavg()
    with Network("ccrm", hosts, subnet=2) as net:
        parts = []
        if layout == "one":
            exp = net.start("rig", experiment(folder, args, port), name="experiment",
                            cwd=folder)
        else:
            for host, extra in (("bus", []), ("capture", [
                    "start_paused:=true", f"seed:={args.seed}",
                    f"inertia_scale:={args.inertia_scale}"])):
                parts.append(net.start(host, [console_script("ccr-launch"), "rehearsal",
                                              "--host", host, f"port:={port}", "record:=false",
                                              *extra], name=f"launch-{host}", cwd=folder))
            exp = net.start("control", experiment(folder, args, port), name="experiment",
                            cwd=folder, extra_env={"CCR_HOST": "control"})
        try:
            deadline = time.monotonic() + timeout
            while exp.returncode is None:
                if CONTROLLER_FAULT in exp.output():  # it answers nothing more: stop now
                    exp.send_signal_group(signal.SIGINT)
                    exp.wait(60)
                if time.monotonic() > deadline:
                    raise TimeoutError(f"run {index} ({layout}) still running after "
                                       f"{timeout:.0f} s:\n{exp.output()[-4000:]}")
                time.sleep(0.5)
            rc = exp.returncode
        finally:
            for p in parts:  # the bus part first: the driver turns torque off
                p.send_signal_group(signal.SIGINT)
                p.wait(60)
            out = exp.output()
    (folder / "experiment.log").write_text(out)
    bags = sorted(folder.glob("**/*.mcap"))
    base = {"layout": layout, "load_before": load_before, "load_after": os.getloadavg()}
    at = out.find(CONTROLLER_FAULT)
    if at >= 0:
        return {**base, "ok": False, "why": out[at:].splitlines()[0]}
    if rc != 0 or not bags:
        raise RuntimeError(f"run {index} ({layout}) failed (exit {rc}):\n{out[-4000:]}")
    bag = bags[0]
    lat = loop_latency(bag)
    assert lat is not None, bag
    run = from_bag(bag)
    metrics = run.window(run.t0, run.t0 + args.duration).metrics()
    mc = lat.hop("midpoint -> command")
    res = {**base, "ok": True, "bag": os.fspath(bag), "answered": lat.answered,
           "midpoints": lat.midpoints, "answered_fraction": lat.answered_fraction,
           "late_updates": lat.late_updates, "midpoint_to_command_p50_ms": mc.p50,
           "midpoint_to_command_p99_ms": mc.p99,
           "capture_to_applied_p50_ms": lat.applied_delay.p50 if lat.applied_delay else None,
           **{k: metrics.get(k) for k in ("rmse_mm", "tail_rmse_mm", "true_rmse_mm",
                                           "true_tail_rmse_mm", "final_error_mm",
                                           "true_final_error_mm")},
           "latency_table": lat.format()}
    return res


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--runs", type=int, default=3, help="runs per layout")
    p.add_argument("--duration", type=float, default=30.0)
    p.add_argument("--scenario", default="regulation", choices=("regulation", "tracking"))
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--inertia-scale", type=float, default=0.7)
    p.add_argument("--layouts", default="one,split")
    p.add_argument("--out", type=Path, required=True)
    args = p.parse_args(argv)
    why = unavailable()
    if why:
        print(why, file=sys.stderr)
        return 2
    os.environ.setdefault("ROS_DOMAIN_ID", str(pick_domain_id()))
    args.out.mkdir(parents=True, exist_ok=True)
    layouts = args.layouts.split(",")
    results = []
    for _ in range(args.runs):
        for layout in layouts:
            r = run_once(layout, len(results), args)
            results.append(r)
            (args.out / "summary.json").write_text(json.dumps(results, indent=1))
            if not r["ok"]:
                print(f"{layout:5s} no figures: {r['why']}; load {r['load_before'][0]:.1f} -> "
                      f"{r['load_after'][0]:.1f}", flush=True)
                continue
            print(f"{layout:5s} {r['answered']}/{r['midpoints']} answered "
                  f"({100 * r['answered_fraction']:.1f} %), midpoint->command p50 "
                  f"{r['midpoint_to_command_p50_ms']:.1f} p99 {r['midpoint_to_command_p99_ms']:.1f}"
                  f" ms, capture->applied p50 {r['capture_to_applied_p50_ms']:.1f} ms; "
                  f"RMSE {r['rmse_mm']:.2f} mm (tail {r['tail_rmse_mm']:.2f}), true "
                  f"{r['true_rmse_mm']:.2f} (tail {r['true_tail_rmse_mm']:.2f}); load "
                  f"{r['load_before'][0]:.1f} -> {r['load_after'][0]:.1f}", flush=True)
    for layout in layouts:
        rs = [r for r in results if r["layout"] == layout and r["ok"]]
        faulted = sum(1 for r in results if r["layout"] == layout and not r["ok"])
        if not rs:
            print(f"{layout}: no run completed ({faulted} with a controller fault)")
            continue
        means = {k: statistics.mean(r[k] for r in rs) for k in
                 ("answered_fraction", "rmse_mm", "tail_rmse_mm", "true_rmse_mm",
                  "true_tail_rmse_mm", "midpoint_to_command_p50_ms")}
        print(f"{layout}: mean of {len(rs)} runs ({faulted} more with a controller fault): "
              + ", ".join(f"{k} {v:.4g}" for k, v in means.items()))
    print(f"CPU: {os.cpu_count()} cores; load average now {os.getloadavg()}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
