"""Run a command with busy loops beside it: the headroom of a figure on a slower machine.

    python -m studies.with_busy_loops [--loops N] -- COMMAND [ARG ...]

Starts N processes (default: one per core) that each spin a plain Python loop at the
command's own priority, runs COMMAND, stops the loops and prints the command's wall time,
the load average before and after and the loops' CPU share. On a 2-core machine with two
loops the command gets about half of each core while it competes with them: a machine about
2x slower. Exit code: the command's.
"""

from __future__ import annotations

import argparse
import multiprocessing
import os
import subprocess
import sys
import time
from multiprocessing.synchronize import Event

from studies.process_cpu import cpu_seconds


def _spin(stop: Event) -> None:
    n = 0
    while not stop.is_set():
        for _ in range(100_000):
            n += 1


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--loops", type=int, default=os.cpu_count() or 1,
                   help="busy loops beside the command (default: one per core)")
    p.add_argument("command", nargs=argparse.REMAINDER, help="-- COMMAND [ARG ...]")
    args = p.parse_args(argv)
    command = args.command[1:] if args.command[:1] == ["--"] else args.command
    if not command:
        p.error("no command given (after --)")
    if args.loops < 0:
        p.error("--loops: expected 0 or more")
    ctx = multiprocessing.get_context("spawn")
    stop = ctx.Event()
    loops = [ctx.Process(target=_spin, args=(stop,), daemon=True) for _ in range(args.loops)]
    load0 = os.getloadavg()[0]
    for proc in loops:
        proc.start()
    time.sleep(1.0)  # the loops are spinning before the command starts
    cpu0 = sum(cpu_seconds(proc.pid) for proc in loops)
    t0 = time.perf_counter()
    try:
        rc = subprocess.call(command)
    finally:
        wall = time.perf_counter() - t0
        cpu = sum(cpu_seconds(proc.pid) for proc in loops) - cpu0
        stop.set()
        for proc in loops:
            proc.join(timeout=5.0)
            if proc.is_alive():
                proc.kill()
    print(f"with_busy_loops: {args.loops} busy loop(s) on {os.cpu_count()} cores; command "
          f"{' '.join(command)!r}: {wall:.1f} s wall, exit code {rc}; the loops took "
          f"{cpu / max(wall, 1e-9):.2f} cores on average; load average {load0:.2f} before, "
          f"{os.getloadavg()[0]:.2f} after", file=sys.stderr, flush=True)
    return rc


if __name__ == "__main__":
    raise SystemExit(main())
