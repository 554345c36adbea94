"""Progress of long runs on a terminal (tqdm): sim time done of the total, rate and ETA.

``RunProgress(total_s, label)`` draws one line per run on stderr while stderr is a terminal,
and nothing at all in a CI log, a pipe or a file (``mode="auto"``); ``"always"`` draws anyway
(for a test, or a terminal that hides itself), ``"never"`` never. ``update(done_s)`` is meant
for hot loops: it only reads the monotonic clock and returns until ``MIN_INTERVAL`` has passed
since the last redraw, so a run is redrawn at most a few times per second.
"""

from __future__ import annotations

import os
import sys
import time
from typing import IO

from tqdm import tqdm

MODES = ("auto", "always", "never")
#: s between two redraws at the least
MIN_INTERVAL = 0.25
#: environment variables that mark a CI log (set by the common CI services)
CI_VARIABLES = ("CI", "GITHUB_ACTIONS", "GITLAB_CI", "BUILDKITE", "JENKINS_URL", "TF_BUILD")
_FORMAT = ("{desc}: {percentage:3.0f}%|{bar}| {n:.1f}/{total:.1f} s sim "
           "[{elapsed}<{remaining}]{postfix}")


def shown(mode: str, stream: IO[str]) -> bool:
    """Whether progress is drawn on ``stream``: by ``mode``; ``auto``: a terminal outside CI."""
    if mode not in MODES:
        raise ValueError(f"progress mode: expected one of {MODES}, got {mode!r}")
    if mode != "auto":
        return mode == "always"
    if any(os.environ.get(v) for v in CI_VARIABLES) or os.environ.get("TERM") == "dumb":
        return False
    isatty = getattr(stream, "isatty", None)
    try:
        return bool(isatty and isatty())
    except ValueError:  # a closed stream
        return False


class RunProgress:
    """One run's progress bar in simulated seconds (a context manager; a no-op when hidden)."""

    def __init__(self, total_s: float, label: str, *, mode: str = "auto",
                 stream: IO[str] | None = None) -> None:
        stream = sys.stderr if stream is None else stream
        self.total_s = float(total_s)
        self._next = 0.0
        self._bar: tqdm | None = None
        if shown(mode, stream):
            self._bar = tqdm(total=self.total_s, desc=label, file=stream, bar_format=_FORMAT,
                             mininterval=MIN_INTERVAL, dynamic_ncols=True, leave=True)

    @property
    def shown(self) -> bool:
        return self._bar is not None

    def update(self, done_s: float, status: str | None = None) -> None:
        """Sim time done so far (s, clipped to the total); cheap between redraws."""
        bar = self._bar
        if bar is None:
            return
        now = time.monotonic()
        if now < self._next:
            return
        self._next = now + MIN_INTERVAL
        self._draw(done_s, status)

    def _draw(self, done_s: float, status: str | None) -> None:
        bar = self._bar
        assert bar is not None
        done = min(max(float(done_s), 0.0), self.total_s)
        if status is not None:
            bar.set_postfix_str(status, refresh=False)
        if done > bar.n:
            bar.update(done - bar.n)  # through update(): tqdm's rate and ETA follow it
        else:
            bar.refresh()

    def close(self, done_s: float | None = None, status: str | None = None) -> None:
        """Draw the final state (``done_s`` when given) and end the line; idempotent."""
        if self._bar is None:
            return
        if done_s is not None or status is not None:
            self._draw(self._bar.n if done_s is None else done_s, status)
        self._bar.close()
        self._bar = None

    def __enter__(self) -> RunProgress:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
