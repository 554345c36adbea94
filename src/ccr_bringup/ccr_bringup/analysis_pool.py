"""ccr-experiment's analysis worker: one process at a lower CPU priority that reads each bag
(and draws the figures) while the next run goes on, and its jobs redone in this process when
it died."""

from __future__ import annotations

import contextlib
import multiprocessing
import os
import signal
from collections.abc import Callable
from concurrent.futures import Future, ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool

#: the analysis worker's nice value: below the graph's processes (a run in real time is not
#: slowed much by the analysis of the one before), not at the bottom: at nice 19 beside two
#: busy processes it got about 1.5 % of a core, and the study waited 100 s for its last bags
WORKER_NICE = 5


def _low_priority() -> None:
    """The analysis worker's initializer: a lower CPU priority (WORKER_NICE), then the modules
    its jobs need (matplotlib's import is most of a figure's time). A Ctrl-C at the terminal
    stops the graph, not the analysis."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    os.nice(WORKER_NICE)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot  # noqa: F401

    import ccr_bringup.experiment_report  # noqa: F401


def normal_priority() -> None:
    """Back to the default priority once the runs are over (where the system allows that)."""
    with contextlib.suppress(OSError):
        os.setpriority(os.PRIO_PROCESS, 0, 0)


def analysis_worker() -> ProcessPoolExecutor:
    """One worker process at a lower priority that reads each bag as soon as its run is over,
    while the next run goes on (spawned: forking a process whose DDS threads run is unsafe)."""
    return ProcessPoolExecutor(max_workers=1, mp_context=multiprocessing.get_context("spawn"),
                               initializer=_low_priority)


def submit(worker: ProcessPoolExecutor, fn: Callable[..., object], *args: object,
           **kwargs: object) -> Future:
    """worker.submit, or a job that failed as a dead worker's would (job_result redoes it)."""
    try:
        return worker.submit(fn, *args, **kwargs)
    except BrokenProcessPool as exc:
        job: Future = Future()
        job.set_exception(exc)
        return job


def job_result(job: Future, again: Callable[..., object], *args: object,
               **kwargs: object) -> object:
    """The job's result; `again(*args, **kwargs)` in this process when the worker died."""
    try:
        return job.result()
    except BrokenProcessPool:
        return again(*args, **kwargs)

