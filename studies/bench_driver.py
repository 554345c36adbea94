"""Timing benchmark of the driver on the bus emulator.

``python -m studies.bench_driver`` runs the driver's real work of one period against the
emulator at the control rate with 3 and 4 servos, through dynamixel-sdk: a fresh command
offered and written at once (one SYNC_WRITE), then the cycle (one READ per servo). It prints
the cycle's median, 90th percentile and maximum, the command-to-write latency (median and
maximum) and the driver thread's CPU time per period (median: the SDK sleeps on the port while
a status packet is on its way, so the CPU time is below the wall time of the reads;
``--sdk-port`` runs the SDK's own, spinning, PortHandler instead, for comparison). The bar is a
cycle median of at most 5 ms at 1 Mbps.

A pseudo-terminal has no baud rate: bytes arrive as fast as the kernel moves them, so these
figures leave out the wire time of a real bus. The estimate printed beside them adds the
bytes of one cycle at the configured baud rate (10 bits per byte); a real USB adapter adds
its latency on top (an FTDI adapter must have its latency timer at 1 ms, see bus.py).
"""

from __future__ import annotations

import argparse
import contextlib
import math
import os
import statistics
import subprocess
import sys
import time
from collections.abc import Iterator, Sequence

import dynamixel_sdk as sdk

from ccr_dynamixel_driver import protocol as p
from ccr_dynamixel_driver.bus import DxlBus
from ccr_dynamixel_driver.bus_machine import TendonDriver
from ccr_dynamixel_driver.config import DriverConfig
from ccr_dynamixel_driver.emulator import AxBusEmulator
from ccr_model.rig import SAMPLE_RATE, SHAFT_DIAMETER


def wire_time(n_servos: int, baud_rate: int) -> float:
    """Seconds of serial traffic per cycle at baud_rate (8N1: 10 bits per byte)."""
    sync_write = 8 + 3 * n_servos  # header, id, len, inst, addr, size, (id + 2 bytes)*n, sum
    read = 8 + 6 + p.FEEDBACK_LEN  # READ instruction + status packet with the block
    return (sync_write + n_servos * read) * 10.0 / baud_rate


@contextlib.contextmanager
def emulator_port(ids: Sequence[int], in_process: bool) -> Iterator[str]:
    if in_process:
        with AxBusEmulator(ids=ids) as emu:
            yield emu.port
        return
    cmd = [sys.executable, "-m", "ccr_dynamixel_driver.emulator_cli", "--ids",
           *[str(i) for i in ids]]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, text=True, start_new_session=True)
    try:
        assert proc.stdout is not None
        port = proc.stdout.readline().strip()
        if not port:
            raise RuntimeError("emulator process printed no port")
        yield port
    finally:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, 15)
        try:
            proc.wait(timeout=5.0)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, 9)
            proc.wait(timeout=5.0)


def run(n_servos: int, cycles: int, rate: float, baud_rate: int, in_process: bool,
        sdk_port: bool = False) -> tuple[list[float], list[float], list[float]]:
    """(cycle durations, command-to-write latencies, CPU time per period) in seconds."""
    ids = list(range(1, n_servos + 1))
    with emulator_port(ids, in_process) as port:
        config = DriverConfig.from_mapping({
            "port": port, "baud_rate": baud_rate, "ids": ids,
            "tendons": [f"u{i}" for i in ids], "directions": [1] * n_servos,
            "zero_ticks": [512] * n_servos, "min_ticks": [212] * n_servos,
            "max_ticks": [812] * n_servos, "shaft_diameter": SHAFT_DIAMETER,
            "rate": rate if rate > 0 else SAMPLE_RATE,
            "command_timeout": 1.0,
        })
        if sdk_port:
            driver = TendonDriver(config, bus_factory=lambda port, baud: DxlBus(
                port, baud, port_factory=sdk.PortHandler))
        else:
            driver = TendonDriver(config)
        driver.start()
        try:
            durations, latencies, cpu = [], [], []
            period = 1.0 / rate if rate > 0 else 0.0
            next_t = time.monotonic()
            for k in range(cycles):
                s = 0.002 * math.sin(2.0 * math.pi * 0.5 * k * period)
                cpu0 = time.thread_time()
                now_ns = time.time_ns()
                offer = driver.offer_command([s * (1 + i % 2) for i in range(n_servos)], now_ns,
                                             now_ns)
                if offer.applied is not None:
                    latencies.append(offer.applied.latency)
                report = driver.cycle()
                cpu.append(time.thread_time() - cpu0)
                durations.append(report.duration)
                if period:
                    next_t += period
                    delay = next_t - time.monotonic()
                    if delay > 0:
                        time.sleep(delay)
            faults = [(sv.servo_id, sv.rx_timeouts, sv.rx_corrupt) for sv in driver.servos
                      if sv.rx_timeouts or sv.rx_corrupt]
            if faults:
                print(f"  note: failed reads (id, timeouts, corrupt): {faults}")
        finally:
            driver.shutdown()
    return durations, latencies, cpu


def percentile(values: Sequence[float], q: float) -> float:
    ordered = sorted(values)
    k = min(len(ordered) - 1, max(0, math.ceil(q * len(ordered)) - 1))
    return ordered[k]


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m studies.bench_driver",
                                 description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--servos", type=int, nargs="+", default=[3, 4])
    ap.add_argument("--cycles", type=int, default=250)
    ap.add_argument("--rate", type=float, default=SAMPLE_RATE, help="Hz; 0 = back to back")
    ap.add_argument("--baud-rate", type=int, default=1_000_000)
    ap.add_argument("--in-process", action="store_true",
                    help="emulator as a thread of this process (shares the GIL) instead of "
                         "its own process")
    ap.add_argument("--sdk-port", action="store_true",
                    help="the SDK's own PortHandler (busy-waits for replies) instead of the "
                         "driver's, which sleeps on the port")
    ap.add_argument("--max-median-ms", type=float, default=None,
                    help="exit 1 if a median exceeds this")
    args = ap.parse_args(argv)
    where = "thread in this process" if args.in_process else "own process"
    handler = "the SDK's PortHandler" if args.sdk_port else "BlockingPortHandler"
    print(f"driver cycle on the AX-12A emulator ({where}), {args.cycles} cycles at "
          f"{args.rate:g} Hz, baud {args.baud_rate}, through {handler}")
    print("a pty has no baud limit: 'with wire' adds the cycle's bytes at that baud rate")
    print(f"{'servos':>6} {'median_ms':>10} {'p90_ms':>8} {'max_ms':>8} {'wire_ms':>8} "
          f"{'median_with_wire_ms':>20} {'write_median_ms':>16} {'write_max_ms':>13} "
          f"{'cpu_median_ms':>14}")
    worst = 0.0
    for n in args.servos:
        d, w, c = run(n, args.cycles, args.rate, args.baud_rate, args.in_process,
                      args.sdk_port)
        med, p90, mx = statistics.median(d), percentile(d, 0.9), max(d)
        wire = wire_time(n, args.baud_rate)
        worst = max(worst, med)
        print(f"{n:>6} {med * 1e3:>10.3f} {p90 * 1e3:>8.3f} {mx * 1e3:>8.3f} "
              f"{wire * 1e3:>8.3f} {(med + wire) * 1e3:>20.3f} "
              f"{statistics.median(w) * 1e3:>16.3f} {max(w) * 1e3:>13.3f} "
              f"{statistics.median(c) * 1e3:>14.3f}", flush=True)
    if args.max_median_ms is not None and worst * 1e3 > args.max_median_ms:
        print(f"median {worst * 1e3:.3f} ms above {args.max_median_ms} ms")
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
