"""Speed of the lockstep `sim` graph (docs/lockstep.md): where a control period's wall time goes.

    python -m studies.bench_lockstep [--executors single,events] [--layouts composed,separate]
                                     [--seconds S] [--record] [--repeat N]

Three measurements, one command, each executor in turn where ROS is involved:

1. compute (no ROS, one process): the work of one period without any messaging: the plant's
   steps, the boundary's outputs (snapshot and PlantState message), the controller's update on
   that state (ControllerCore.on_plant_state, plant mode) and its output messages. Medians,
   and beside them the two stages on their Python ChainState paths (what ran before).
2. echo (ROS, two processes, no computation): this process publishes a PlantState stamped t_k
   and waits for a TendonCommand stamped t_k from a child process that copies the stamp, over
   and over: the round trips per second of the messaging alone, per executor (both ends use
   the same kind); then the same with both ends as two nodes of this process on one executor
   (the layout of ccr_container).
3. graph: the `sim` graph's own nodes (ccr_sim_node in lockstep, ccr_controller_node on the
   plant state; with --record the recorder too) started from graphs/sim.graph.yaml with the
   graph's parameters, run for ``--seconds`` of wall time after the sim is unpaused; the
   real-time factor from the sim's /diagnostics (sim time against this process's wall clock,
   nothing else subscribed to the per-period topics), and with --record also from the bag as
   ccr-experiment measures it (/clock's sim time against its publish times). The executor of every
   node is the run's kind (CCR_EXECUTOR, ccr_common.runner; the recorder keeps its own). Each
   layout in turn: ``composed``, the graph file's (the sim and the controller in one
   ccr_container process), and ``separate``, each node in a process of its own.

The per-period split printed at the end: compute (1.) and messaging (the graph's wall time per
period minus the compute). Executors: ``single`` (rclpy SingleThreadedExecutor) and ``events``
(rclpy.experimental.EventsExecutor). ``--json`` prints one JSON object instead of text.
"""

from __future__ import annotations

import argparse
import json
import os
import random
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from ccr_common.runner import EXECUTOR_ENV, EXECUTORS, make_executor
from studies.process_cpu import cpu_seconds

# FastDDS ports of ids 102..214 fall into Linux's ephemeral range; 0 is everyone's default.
_DOMAIN_IDS = [*range(1, 102), *range(215, 233)]
SIM_NODE = "ccr_sim"
#: composed: the graph file's containers (the sim and the controller in one process);
#: separate: every node in a process of its own (the graph before ccr_container)
LAYOUTS = ("composed", "separate")


def _median_us(samples: list[float]) -> float:
    return 1e6 * statistics.median(samples)


# ---------------------------------------------------------------------------- 1. compute
def graph_description(record: bool, output: str = "", mode: str = "adaptive"):
    """The `sim` graph as ccr-experiment starts it (paused, recorded where asked)."""
    from ccr_bringup.launch_cli import resolve_launch_file
    from ccr_bringup.launch_file import load_launch

    return load_launch(resolve_launch_file("sim"), {
        "mode": mode, "record": "true" if record else "false", "output": output,
        "start_paused": "true"})


def _node_parameters(desc, name: str, node_name: str) -> dict[str, Any]:
    """The parameters the graph gives one node: its params files, then its -p overrides."""
    import yaml

    from ccr_common.params import load_param_file

    spec = desc.spec(name)
    values: dict[str, Any] = {}
    for path in spec.params_files:
        values.update(load_param_file(path, node_name=node_name))
    values.update({k: yaml.safe_load(v) if isinstance(v, str) else v
                   for k, v in spec.parameters.items()})
    return values


def bench_compute(periods: int) -> dict[str, Any]:
    from ccr_controller.core import ControllerCore
    from ccr_controller.node import ControllerNode
    from ccr_controller.params import validate
    from ccr_sim.messages import plant_state_msg
    from ccr_sim.params import SCHEMA as SIM_SCHEMA
    from ccr_sim.params import SimParams
    from ccr_sim.simulation import Simulation

    desc = graph_description(record=False)
    sim_values = {k: v for k, v in _node_parameters(desc, "sim", SIM_NODE).items()
                  if k in SIM_SCHEMA}
    ctrl_values = {k: v for k, v in _node_parameters(desc, "controller", "ccr_controller").items()
                   if k != "use_sim_time"}
    sim = Simulation(SimParams.from_mapping(sim_values))
    core = ControllerCore(validate(ctrl_values))
    core.warm_up()
    # the reference paths, beside each stage they were replaced in (same states, same run)
    python_core = ControllerCore(core.params, chain=core.chain, q_rest=core.q_rest)
    python_core.compiled = None
    python_core.warm_up()
    steps = sim.params.period_steps
    stage: dict[str, list[float]] = {k: [] for k in (
        "plant_steps", "state_message", "controller_update", "controller_messages")}
    reference: dict[str, list[float]] = {"state_message": [], "controller_update": []}
    # the node's message builders, on a stand-in that has what they read
    builder = ControllerNode.__new__(ControllerNode)
    builder.core = core
    builder.params = core.params
    builder.frame_id = core.params.frame_id
    builder._make_messages()  # noqa: SLF001
    clock = time.perf_counter
    for _ in range(periods):
        t0 = clock()
        msg = plant_state_msg(sim.snapshot())
        t1 = clock()
        t = sim.t
        x = np.array([msg.midpoint.x, msg.midpoint.y, msg.midpoint.z])
        out = core.on_plant_state(t, np.array(msg.q), np.array(msg.qdot), midpoint=x)
        t2 = clock()
        python_core.on_plant_state(t, np.array(msg.q), np.array(msg.qdot), midpoint=x)
        r1 = clock()
        plant_state_msg(sim.snapshot(compiled=False))
        r2 = clock()
        reference["controller_update"].append(r1 - t2)
        reference["state_message"].append(r2 - r1)
        stage["controller_update"].append(t2 - t1)
        t2 = clock()
        assert out is not None
        builder._command_msg(out.t)  # noqa: SLF001 - the node's own builder, timed
        t3 = clock()
        sim.actuator.hold(out.command.tension)
        sim.run(steps)
        t4 = clock()
        stage["state_message"].append(t1 - t0)
        stage["controller_messages"].append(t3 - t2)
        stage["plant_steps"].append(t4 - t3)
    med = {k: _median_us(v) for k, v in stage.items()}
    return {"periods": periods, "period_steps": steps, "median_us": med,
            "total_us": sum(med.values()),
            "python_path_median_us": {k: _median_us(v) for k, v in reference.items()}}


# ---------------------------------------------------------------------------- 2. echo
def _echo_messages() -> tuple[Any, Any]:
    """The echo's two messages, sized as the graph's: a PlantState and a TendonCommand."""
    from ccr_msgs.msg import PlantState, TendonCommand

    return (PlantState(q=[0.1] * 16, qdot=[0.0] * 16, tension=[0.0] * 3),
            TendonCommand(names=["u1", "u2", "u3"], tension=[0.0] * 3, displacement=[0.0] * 3,
                          saturated=[False] * 3))


def _echo_answer(pub: Any, cmd: Any) -> Callable[[Any], None]:
    """The echoing end's callback: each PlantState answered with cmd stamped as it."""
    def on_state(msg: Any) -> None:
        cmd.header.stamp = msg.header.stamp
        pub.publish(cmd)

    return on_state


def echo_child(kind: str) -> int:
    """The child of the echo: answers each PlantState with a TendonCommand of its stamp."""
    import rclpy

    from ccr_common import qos, topics
    from ccr_msgs.msg import PlantState, TendonCommand

    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node("ccr_echo", context=ctx)
    pub = node.create_publisher(TendonCommand, topics.TENDON_COMMAND, qos.reliable())
    node.create_subscription(PlantState, topics.PLANT_STATE,
                             _echo_answer(pub, _echo_messages()[1]), qos.reliable())
    ex = make_executor(kind, ctx)
    ex.add_node(node)
    try:
        while rclpy.ok(context=ctx):
            ex.spin_once(timeout_sec=0.1)
    except KeyboardInterrupt:
        pass
    finally:
        rclpy.try_shutdown(context=ctx)
    return 0


def bench_echo(kind: str, round_trips: int, timeout: float = 60.0) -> dict[str, Any]:
    import rclpy

    from ccr_common import qos, topics
    from ccr_msgs.msg import PlantState, TendonCommand

    child = subprocess.Popen([sys.executable, "-m", "studies.bench_lockstep", "--echo-child",
                              kind], start_new_session=True, env=dict(os.environ))
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node("ccr_echo_bench", context=ctx)
    pub = node.create_publisher(PlantState, topics.PLANT_STATE, qos.reliable())
    state = _echo_messages()[0]
    got: list[int] = []
    node.create_subscription(TendonCommand, topics.TENDON_COMMAND,
                             lambda m: got.append(m.header.stamp.nanosec), qos.reliable())
    ex = make_executor(kind, ctx)
    ex.add_node(node)
    try:
        deadline = time.monotonic() + timeout
        while not (node.count_subscribers(topics.PLANT_STATE)
                   and node.count_publishers(topics.TENDON_COMMAND)):
            if time.monotonic() > deadline or child.poll() is not None:
                raise RuntimeError("the echo child did not come up")
            ex.spin_once(timeout_sec=0.05)
        time.sleep(0.5)  # both directions matched

        def one(k: int) -> float:
            t0 = time.perf_counter()
            state.header.stamp.nanosec = k
            pub.publish(state)
            while not got or got[-1] != k:
                ex.spin_once(timeout_sec=1.0)
                if time.perf_counter() - t0 > 5.0:
                    state.header.stamp.nanosec = k  # a lost sample: send it again
                    pub.publish(state)
                    t0 = time.perf_counter()
            return time.perf_counter() - t0

        for k in range(1, 51):  # warm-up
            one(k)
        wall0 = time.perf_counter()
        rtts = [one(k) for k in range(51, 51 + round_trips)]
        wall = time.perf_counter() - wall0
    finally:
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)
        _stop(child)
    return {"round_trips": round_trips, "per_second": round_trips / wall,
            "median_us": _median_us(rtts), "p90_us": 1e6 * float(np.percentile(rtts, 90))}


def bench_echo_in_process(kind: str, round_trips: int) -> dict[str, Any]:
    """The echo with both ends as two nodes of this process on one executor (ccr_container's
    layout): each message reaches the other node without leaving the process."""
    import rclpy

    from ccr_common import qos, topics
    from ccr_msgs.msg import PlantState, TendonCommand

    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    sim = rclpy.create_node("ccr_echo_sim", context=ctx)
    ctrl = rclpy.create_node("ccr_echo_controller", context=ctx)
    state_pub = sim.create_publisher(PlantState, topics.PLANT_STATE, qos.reliable())
    cmd_pub = ctrl.create_publisher(TendonCommand, topics.TENDON_COMMAND, qos.reliable())
    state, cmd = _echo_messages()
    done = 0  # stamp of the last command back
    last = 0  # stamp of the last state to send

    def on_command(msg: TendonCommand) -> None:
        nonlocal done
        done = msg.header.stamp.nanosec
        if done < last:
            state.header.stamp.nanosec = done + 1
            state_pub.publish(state)

    def run(first: int, final: int) -> tuple[float, float]:
        """Round trips stamped first..final, one after the other: (wall s, CPU s)."""
        nonlocal last
        last = final
        wall0, cpu0 = time.perf_counter(), time.process_time()
        state.header.stamp.nanosec = first
        state_pub.publish(state)
        deadline = time.monotonic() + 60.0
        while done < final and time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.5)
        if done < final:
            raise RuntimeError(f"in-process echo stalled at {done} of {final}")
        return time.perf_counter() - wall0, time.process_time() - cpu0

    ctrl.create_subscription(PlantState, topics.PLANT_STATE, _echo_answer(cmd_pub, cmd),
                             qos.reliable())
    sim.create_subscription(TendonCommand, topics.TENDON_COMMAND, on_command, qos.reliable())
    ex = make_executor(kind, ctx)
    ex.add_node(sim)
    ex.add_node(ctrl)
    try:
        run(1, 50)  # warm-up
        wall, cpu = run(51, 50 + round_trips)
    finally:
        ex.shutdown(timeout_sec=1.0)
        rclpy.try_shutdown(context=ctx)
    return {"round_trips": round_trips, "per_second": round_trips / wall,
            "us_per_round_trip": 1e6 * wall / round_trips,
            "cpu_us_per_round_trip": 1e6 * cpu / round_trips}


# ---------------------------------------------------------------------------- 3. graph
def _stop(proc: subprocess.Popen, timeout: float = 10.0) -> int | None:
    if proc.poll() is None:
        try:
            os.killpg(proc.pid, signal.SIGINT)
            proc.wait(timeout=timeout)
        except (ProcessLookupError, subprocess.TimeoutExpired):
            try:
                os.killpg(proc.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            proc.wait(timeout=5)
    return proc.returncode


def bag_rtf(path: Path) -> dict[str, Any]:
    """The bag's real-time factor (ccr_bringup.bag_timing: sim time on /clock against its
    publish times), from the first /clock past 0 (a paused sim publishes 0) to the last."""
    from ccr_bringup.bag_timing import run_timing

    t = run_timing(path, 1e-9)
    return {"clock": {"messages": t.clock_messages, "sim_seconds": t.sim_seconds,
                      "wall_seconds": t.wall_seconds, "rtf": t.real_time_factor}}


def bench_graph(kind: str, seconds: float, record: bool, tmp: Path, layout: str = "composed",
                ready_timeout: float = 240.0) -> dict[str, Any]:
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from std_srvs.srv import SetBool

    from ccr_common import topics

    bag = tmp / f"lockstep_{kind}_{layout}.mcap"
    desc = graph_description(record, str(bag))
    specs = list(desc.nodes)
    if layout == "separate":  # each node of a container in a process of its own
        specs = [m for n in specs for m in (n.members or (n,))]
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    logs = {}
    procs: dict[str, subprocess.Popen] = {}
    for spec in specs:  # in the graph's order: the recorder first
        logs[spec.name] = open(tmp / f"{spec.name}_{kind}_{layout}.log", "w+")  # noqa: SIM115
        procs[spec.name] = subprocess.Popen(list(spec.argv), stdout=logs[spec.name],
                                            stderr=subprocess.STDOUT, start_new_session=True,
                                            env={**env, **spec.env, EXECUTOR_ENV: kind})
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node("ccr_lockstep_bench", context=ctx)
    diags: list[tuple[float, dict[str, str]]] = []

    def on_diag(msg: DiagnosticArray) -> None:
        for st in msg.status:
            if st.name.endswith(f"{SIM_NODE}: simulation"):
                diags.append((time.monotonic(), {kv.key: kv.value for kv in st.values}))

    node.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, on_diag, 50)
    pause = node.create_client(SetBool, f"{SIM_NODE}/pause")
    ex = make_executor("single", ctx)
    ex.add_node(node)
    result: dict[str, Any] = {"executor": kind, "record": record, "layout": layout}
    try:
        deadline = time.monotonic() + ready_timeout
        want_state_subs = 2 if record else 1

        def wired() -> bool:
            return (node.count_subscribers(topics.PLANT_STATE) >= want_state_subs
                    and node.count_subscribers(topics.TENDON_COMMAND) >= 1 + record
                    and node.count_publishers(topics.TENDON_COMMAND) >= 1
                    and pause.service_is_ready())

        while not wired():
            dead = [n for n, p in procs.items() if p.poll() is not None]
            if dead or time.monotonic() > deadline:
                raise RuntimeError(f"the graph did not come up ({dead or 'timeout'}): "
                                   + _tail(logs))
            ex.spin_once(timeout_sec=0.1)
        time.sleep(1.0)  # the last matches (discovery is per pair)
        future = pause.call_async(SetBool.Request(data=False))
        ex.spin_until_future_complete(future, timeout_sec=10.0)
        started = time.monotonic()
        cpu0: dict[str, float] = {}
        while time.monotonic() < started + seconds + 1.0:
            ex.spin_once(timeout_sec=0.1)
            if not cpu0 and diags and diags[-1][0] >= started + 1.0:
                cpu0 = {n: cpu_seconds(p.pid) for n, p in procs.items()}
                k_cpu0 = int(diags[-1][1]["lockstep_periods"])
        cpu1 = {n: cpu_seconds(p.pid) for n, p in procs.items()}
        k_cpu1 = int(diags[-1][1]["lockstep_periods"])
        window = [(w, float(d["sim_time"]), int(d["lockstep_periods"])) for w, d in diags
                  if w >= started + 1.0]  # past the first second: no start-up in the window
        if len(window) < 2:
            raise RuntimeError("too few diagnostics from the sim: " + _tail(logs))
        (w0, s0, k0), (w1, s1, k1) = window[0], window[-1]
        result.update({"wall_seconds": w1 - w0, "sim_seconds": s1 - s0,
                       "rtf": (s1 - s0) / (w1 - w0), "periods_per_second": (k1 - k0) / (w1 - w0),
                       "wall_us_per_period": 1e6 * (w1 - w0) / max(1, k1 - k0)})
        if cpu0 and k_cpu1 > k_cpu0:
            result["cpu_us_per_period"] = {n: 1e6 * (cpu1[n] - cpu0[n]) / (k_cpu1 - k_cpu0)
                                           for n in procs}
        last = diags[-1][1]
        result["sim_diagnostics"] = {k: last.get(k) for k in (
            "commands_ignored", "commands_rejected", "lockstep_resends")}
    finally:
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)
        codes = {}
        for name in [n.name for n in specs][::-1]:  # the recorder last
            codes[name] = _stop(procs[name])
        for f in logs.values():
            f.close()
        result["exit_codes"] = codes
    if record and bag.exists():
        result["bag"] = bag_rtf(bag)
    return result


def _tail(logs: dict[str, Any]) -> str:
    parts = []
    for name, f in logs.items():
        f.flush()
        f.seek(0)
        parts.append(f"--- {name}:\n{f.read()[-1500:]}")
    return "\n".join(parts)


# ---------------------------------------------------------------------------- main
def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m studies.bench_lockstep",
                                 description=__doc__.split("\n\n")[0])
    ap.add_argument("--executors", default=",".join(EXECUTORS),
                    help="comma-separated, of: " + ", ".join(EXECUTORS))
    ap.add_argument("--seconds", type=float, default=8.0, help="graph run per executor, wall s")
    ap.add_argument("--periods", type=int, default=2000, help="compute: periods timed")
    ap.add_argument("--round-trips", type=int, default=3000, help="echo: round trips timed")
    ap.add_argument("--record", action="store_true", help="graph: with the recorder (a bag)")
    ap.add_argument("--skip", default="", help="comma-separated stages to skip: compute, echo, "
                    "graph")
    ap.add_argument("--layouts", default=",".join(LAYOUTS),
                    help="graph: comma-separated, of: composed (the graph file's containers), "
                         "separate (every node in a process of its own)")
    ap.add_argument("--repeat", type=int, default=1,
                    help="graph and echo runs per executor, alternated")
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--echo-child", metavar="EXECUTOR", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.echo_child:
        return echo_child(args.echo_child)
    kinds = [k.strip() for k in args.executors.split(",") if k.strip()]
    bad = sorted(set(kinds) - set(EXECUTORS))
    if bad:
        ap.error(f"--executors: unknown {bad}, expected of {list(EXECUTORS)}")
    layouts = [k.strip() for k in args.layouts.split(",") if k.strip()]
    if sorted(set(layouts) - set(LAYOUTS)):
        ap.error(f"--layouts: unknown {sorted(set(layouts) - set(LAYOUTS))}, "
                 f"expected of {list(LAYOUTS)}")
    skip = {s.strip() for s in args.skip.split(",") if s.strip()}
    os.environ.setdefault("ROS_DOMAIN_ID", str(random.choice(_DOMAIN_IDS)))
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    result: dict[str, Any] = {"cpus": os.cpu_count(), "load_average_before": os.getloadavg(),
                              "ros_domain_id": os.environ["ROS_DOMAIN_ID"]}
    if "compute" not in skip:
        result["compute"] = bench_compute(args.periods)
    if "echo" not in skip:
        result["echo"] = {k: [] for k in kinds}
        result["echo_in_process"] = {k: [] for k in kinds}
        for _ in range(args.repeat):
            for k in kinds:
                result["echo"][k].append(bench_echo(k, args.round_trips))
                result["echo_in_process"][k].append(bench_echo_in_process(k, args.round_trips))
    if "graph" not in skip:
        result["graph"] = {f"{k}, {lay}": [] for k in kinds for lay in layouts}
        with tempfile.TemporaryDirectory(prefix="ccr-lockstep-bench-") as tmp:
            for _ in range(args.repeat):
                for k in kinds:
                    for lay in layouts:
                        result["graph"][f"{k}, {lay}"].append(bench_graph(
                            k, args.seconds, args.record, Path(tmp), lay))
    result["load_average_after"] = os.getloadavg()
    if args.json:
        print(json.dumps(result, indent=2))
        return 0
    _print(result)
    return 0


def _print(r: dict[str, Any]) -> None:
    la = r["load_average_before"]
    print(f"machine: {r['cpus']} CPUs, load average {la[0]:.2f} {la[1]:.2f} {la[2]:.2f} before, "
          f"{r['load_average_after'][0]:.2f} after")
    compute_us = None
    if "compute" in r:
        c = r["compute"]
        compute_us = c["total_us"]
        print(f"compute per period (no ROS, {c['period_steps']} plant step(s), median of "
              f"{c['periods']}): " + ", ".join(f"{k} {v:.0f} us" for k, v in
                                               c["median_us"].items())
              + f"; total {compute_us:.0f} us")
        print("  the same stages on the Python ChainState path (before): " + ", ".join(
            f"{k} {v:.0f} us ({v / c['median_us'][k]:.1f}x)"
            for k, v in c["python_path_median_us"].items()))
    for kind, runs in r.get("echo", {}).items():
        for e in runs:
            print(f"echo [{kind}]: {e['per_second']:.0f} round trips/s, median "
                  f"{e['median_us']:.0f} us, p90 {e['p90_us']:.0f} us")
    for kind, runs in r.get("echo_in_process", {}).items():
        for e in runs:
            print(f"echo in one process [{kind}]: {e['per_second']:.0f} round trips/s, "
                  f"{e['us_per_round_trip']:.0f} us each ({e['cpu_us_per_round_trip']:.0f} us "
                  "of CPU)")
    for kind, runs in r.get("graph", {}).items():
        for g in runs:
            line = (f"graph [{kind}{', recorded' if g['record'] else ''}]: RTF {g['rtf']:.3f} "
                    f"({g['periods_per_second']:.0f} periods/s, {g['wall_us_per_period']:.0f} "
                    f"us per period")
            if compute_us is not None:
                line += f" = {compute_us:.0f} compute + "
                line += f"{g['wall_us_per_period'] - compute_us:.0f} messaging"
            line += ")"
            if "cpu_us_per_period" in g:
                line += "; CPU per period: " + ", ".join(
                    f"{n} {v:.0f} us" for n, v in g["cpu_us_per_period"].items())
            line += f"; sim {g['sim_diagnostics']}"
            if "bag" in g:
                line += "; bag RTF " + ", ".join(f"{k} {v['rtf']:.3f}" for k, v in
                                                 g["bag"].items())
            line += f"; exit codes {g['exit_codes']}"
            print(line)


if __name__ == "__main__":
    sys.exit(main())
