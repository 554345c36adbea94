"""``ccr_dynamixel_emulator``: run the AX-12A bus emulator standalone.

Prints the serial port path (a stable symlink to the pty slave) as the first stdout line,
then serves until SIGINT/SIGTERM. Point the driver's ``port`` parameter at that path.
"""

from __future__ import annotations

import argparse
import signal
import sys
import threading
import time
from collections.abc import Sequence

from ccr_dynamixel_driver import protocol as p
from ccr_dynamixel_driver.emulator import DEFAULT_TIME_CONSTANT, AxBusEmulator


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="ccr_dynamixel_emulator", description=__doc__)
    ap.add_argument("--ids", type=int, nargs="+", default=[1, 2, 3], help="servo ids")
    ap.add_argument("--model-number", type=int, default=p.AX12A_MODEL_NUMBER,
                    help="model number every servo reports (12 = AX-12A; e.g. 18 to test "
                         "the driver's refusal)")
    ap.add_argument("--link", default=None,
                    help="path of the port symlink to create (default: in a temp dir)")
    ap.add_argument("--position", type=int, default=512, help="initial position, ticks")
    ap.add_argument("--time-constant", type=float, default=DEFAULT_TIME_CONSTANT,
                    help="first-order position lag, s")
    ap.add_argument("--drop-rate", type=float, default=0.0,
                    help="probability that a status packet is not sent")
    ap.add_argument("--corrupt-rate", type=float, default=0.0,
                    help="probability that a status packet has a wrong checksum")
    ap.add_argument("--seed", type=int, default=None, help="seed of the fault draws")
    ap.add_argument("--overload-id", type=int, default=None,
                    help="servo that raises the overload alarm after --overload-after s")
    ap.add_argument("--overload-after", type=float, default=0.0)
    ap.add_argument("--disconnect-after", type=float, default=None,
                    help="tear the port down after this many seconds")
    ap.add_argument("--disconnect-for", type=float, default=1.0,
                    help="seconds until the port comes back after --disconnect-after")
    ap.add_argument("--duration", type=float, default=None,
                    help="exit after this many seconds (default: run until signalled)")
    return ap


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    for name in ("drop_rate", "corrupt_rate"):
        if not 0.0 <= getattr(args, name) <= 1.0:
            print(f"--{name.replace('_', '-')} must be in [0, 1]", file=sys.stderr)
            return 2
    if args.overload_id is not None and args.overload_id not in args.ids:
        print(f"--overload-id {args.overload_id} is not one of --ids", file=sys.stderr)
        return 2
    stop = threading.Event()

    def on_signal(signum: int, _frame: object) -> None:
        stop.set()

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    try:
        emu = AxBusEmulator(ids=args.ids, model_number=args.model_number, link_path=args.link,
                            positions={i: args.position for i in args.ids},
                            time_constant=args.time_constant, seed=args.seed)
    except ValueError as exc:
        print(f"ccr_dynamixel_emulator: {exc}", file=sys.stderr)
        return 2
    emu.drop_rate = args.drop_rate
    emu.corrupt_rate = args.corrupt_rate
    with emu:
        print(emu.port, flush=True)
        print(f"ccr_dynamixel_emulator: ids {args.ids}, model {args.model_number}, "
              f"pty {emu.slave_path}", file=sys.stderr, flush=True)
        t0 = time.monotonic()
        overload_done = args.overload_id is None
        disconnect_done = args.disconnect_after is None
        while not stop.wait(0.01):
            elapsed = time.monotonic() - t0
            if not overload_done and elapsed >= args.overload_after:
                emu.inject_overload(args.overload_id)
                overload_done = True
                print(f"ccr_dynamixel_emulator: overload on id {args.overload_id}",
                      file=sys.stderr, flush=True)
            if not disconnect_done and elapsed >= args.disconnect_after:
                emu.disconnect(duration=args.disconnect_for)
                disconnect_done = True
                print(f"ccr_dynamixel_emulator: disconnected for {args.disconnect_for} s",
                      file=sys.stderr, flush=True)
            if args.duration is not None and elapsed >= args.duration:
                break
        print(f"ccr_dynamixel_emulator: stats {dict(emu.stats)}", file=sys.stderr, flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
