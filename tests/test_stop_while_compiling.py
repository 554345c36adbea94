"""A node stopped while it compiles its numba kernels exits at once, and the next start works.

With an empty numba cache of its own (NUMBA_CACHE_DIR in a temporary folder: the tree's cache
is not touched), ccr_sim_node and then ccr_controller_node are started and sent SIGINT once the
first compiled kernels are on disk (a compile in progress, the cache half filled) and before
they say "ready". Each must exit with status 0 within EXIT_BOUND s of the signal: run_node's
grace plus the slack of a loaded 2-core machine, far below the minutes the compile would still
take. ccr_sim_node is then
started again on the same, half-written cache and must say "ready" and publish /clock. To keep
that start short, the kernels the killed runs never reached are copied in from the tree's own
cache (made by `make setup`) first, every file the killed runs left untouched; without the
tree's cache the start compiles them (minutes on 2 cores), which is slower but as valid.
"""

from __future__ import annotations

import shutil
import signal
import time
from pathlib import Path

import pytest
from rosgraph_msgs.msg import Clock

from ccr_common import topics
from ccr_common.runner import STOP_GRACE
from ros_helpers import RosPeer, console_script, wait_until

REPO = Path(__file__).resolve().parents[1]
CONTROLLER_CONFIG = REPO / "src" / "ccr_controller" / "config" / "controller.yaml"

#: s from SIGINT to the exit, asserted (idle: about 0.05 s after the grace)
EXIT_BOUND = STOP_GRACE + 2.5
#: s for imports and the first compiled kernel to reach the cache / for a full compile
FIRST_KERNEL_TIMEOUT = 120.0
COMPILE_TIMEOUT = 400.0

pytestmark = pytest.mark.slow


def _fill_from_the_tree(cache: Path) -> int:
    """Copy the tree's cached kernels into ``cache`` where no file of that name exists yet; the
    number copied. A killed run's index keeps naming only its own data files, so what it left
    is what the next start reads for the kernels it touched."""
    from numba.core.caching import _CacheLocator

    copied = 0
    for folder in sorted((REPO / "src").glob("*/*/__pycache__")):
        sources = [folder.parent / f"{f.name.split('.')[0]}.py" for f in folder.glob("*.nbi")]
        if not sources:
            continue
        target = cache / _CacheLocator.get_suitable_cache_subpath(str(sources[0]))
        target.mkdir(parents=True, exist_ok=True)
        for f in [*folder.glob("*.nbi"), *folder.glob("*.nbc")]:
            if not (target / f.name).exists():
                shutil.copy2(f, target / f.name)
                copied += 1
    return copied


def _kernels_on_disk(cache: Path) -> int:
    return sum(1 for _ in cache.rglob("*.nbc"))


def _interrupt_mid_compile(proc, cache: Path) -> float:
    """SIGINT once the process added a kernel to the cache and before 'ready'; the s it took
    to exit."""
    before = _kernels_on_disk(cache)
    wait_until(lambda: _kernels_on_disk(cache) > before or proc.returncode is not None,
               FIRST_KERNEL_TIMEOUT, what=f"{proc.name}: a first compiled kernel")
    assert proc.returncode is None, proc.output()
    assert "ready" not in proc.output(), "the node finished compiling before the signal"
    t0 = time.monotonic()
    proc.popen.send_signal(signal.SIGINT)
    rc = proc.wait(timeout=10.0)
    took = time.monotonic() - t0
    assert rc == 0, proc.output()
    print(f"{proc.name}: exit {took:.3f} s after SIGINT, {_kernels_on_disk(cache)} kernels cached")
    return took


def test_a_stop_mid_compile_is_prompt_and_the_next_start_works(spawn, tmp_path) -> None:
    cache = tmp_path / "numba_cache"
    env = {"NUMBA_CACHE_DIR": str(cache)}
    sim_cmd = [console_script("ccr_sim_node"), "--ros-args", "-p", "clock_rate:=100.0"]
    sim = spawn(sim_cmd, extra_env=env, name="ccr_sim_node-cold")
    took = _interrupt_mid_compile(sim, cache)
    assert took < EXIT_BOUND, f"ccr_sim_node exited {took:.2f} s after SIGINT"

    ctrl = spawn([console_script("ccr_controller_node"), "--ros-args", "--params-file",
                  str(CONTROLLER_CONFIG)], extra_env=env, name="ccr_controller_node-cold")
    took = _interrupt_mid_compile(ctrl, cache)
    assert took < EXIT_BOUND, f"ccr_controller_node exited {took:.2f} s after SIGINT"

    print(f"{_fill_from_the_tree(cache)} cache files copied from the tree")
    sim = spawn(sim_cmd, extra_env=env, name="ccr_sim_node-again")
    t0 = time.monotonic()
    sim.wait_for_output(r"ready", timeout=COMPILE_TIMEOUT)
    print(f"restart on the half-filled cache: ready after {time.monotonic() - t0:.0f} s")
    peer = RosPeer("ccr_test_clock_listener")
    try:
        peer.record(Clock, topics.CLOCK, key="clock")
        peer.wait_for(lambda: len(peer.got("clock")) >= 5, 20.0, "/clock after the restart")
    finally:
        peer.close()
    sim.popen.send_signal(signal.SIGINT)
    assert sim.wait(timeout=10.0) == 0, sim.output()
