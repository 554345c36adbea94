"""RunProgress: silent off a terminal and in CI, drawn when forced or on a terminal, throttled."""

from __future__ import annotations

import fcntl
import io
import os
import select
import struct
import termios
import time

import pytest

from ccr_common import progress
from ccr_common.progress import RunProgress, shown


@pytest.fixture
def no_ci(monkeypatch: pytest.MonkeyPatch) -> None:
    for name in progress.CI_VARIABLES:
        monkeypatch.delenv(name, raising=False)
    monkeypatch.setenv("TERM", "xterm")


def _read_all(fd: int) -> str:
    """Everything written to the terminal so far (a pty hands it over in pieces)."""
    chunks = []
    while select.select([fd], [], [], 0.2)[0]:
        chunks.append(os.read(fd, 65536))
    return b"".join(chunks).decode()


def _run(bar: RunProgress, total: float) -> None:
    for k in range(101):
        bar.update(total * k / 100)
    bar.close(total)


def test_silent_when_not_a_tty(no_ci: None) -> None:
    out = io.StringIO()
    bar = RunProgress(2.0, "adaptive", stream=out)
    assert not bar.shown
    _run(bar, 2.0)
    assert out.getvalue() == ""


def test_reports_when_forced() -> None:
    out = io.StringIO()
    _run(RunProgress(2.0, "adaptive", mode="always", stream=out), 2.0)
    text = out.getvalue()
    assert "adaptive" in text and "100%" in text and "2.0/2.0 s sim" in text


def test_never_is_silent_on_a_terminal(no_ci: None) -> None:
    primary, secondary = os.openpty()
    with os.fdopen(secondary, "w") as tty:
        assert shown("auto", tty)
        assert not shown("never", tty)
    os.close(primary)


def test_auto_draws_on_a_terminal_but_not_in_ci(no_ci: None,
                                                 monkeypatch: pytest.MonkeyPatch) -> None:
    primary, secondary = os.openpty()
    # a terminal of 100 columns (a fresh pty has none: the bar would have no room)
    fcntl.ioctl(secondary, termios.TIOCSWINSZ, struct.pack("HHHH", 30, 100, 0, 0))
    try:
        with os.fdopen(secondary, "w") as tty:
            bar = RunProgress(1.0, "nominal", stream=tty)
            assert bar.shown
            _run(bar, 1.0)
            tty.flush()
            drawn = _read_all(primary)
            assert "nominal" in drawn and "1.0/1.0 s sim" in drawn
            monkeypatch.setenv("CI", "true")
            assert not RunProgress(1.0, "nominal", stream=tty).shown
    finally:
        os.close(primary)


def test_updates_are_throttled() -> None:
    out = io.StringIO()
    bar = RunProgress(10.0, "tracking", mode="always", stream=out)
    start = time.monotonic()
    n = 0
    while time.monotonic() - start < 0.3:  # a hot loop: far more updates than redraws
        bar.update(n * 1e-6)
        n += 1
    redraws = out.getvalue().count("\r")
    bar.close()
    assert n > 1000
    # one redraw per MIN_INTERVAL at most (plus the first and tqdm's initial one)
    assert redraws <= 0.3 / progress.MIN_INTERVAL + 3


def test_bad_mode_is_refused() -> None:
    with pytest.raises(ValueError, match="progress mode"):
        RunProgress(1.0, "x", mode="sometimes", stream=io.StringIO())
