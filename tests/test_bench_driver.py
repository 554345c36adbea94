"""studies/bench_driver: the cycle-time benchmark runs and prints its table (the figures are
not judged here)."""

from __future__ import annotations

import re

import pytest

from studies import bench_driver as bench


def test_wire_time_of_one_cycle() -> None:
    # SYNC_WRITE 8 + 3n bytes, and per servo a READ (8) and its 14-byte status packet
    assert bench.wire_time(3, 1_000_000) == pytest.approx((17 + 3 * 22) * 10e-6)
    assert bench.wire_time(4, 1_000_000) == pytest.approx((20 + 4 * 22) * 10e-6)


def test_bench_prints_median_and_p90(capsys: pytest.CaptureFixture[str]) -> None:
    assert bench.main(["--servos", "3", "--cycles", "20", "--rate", "0"]) == 0
    out = capsys.readouterr().out
    assert "a pty has no baud limit" in out
    row = re.search(r"^\s+3\s+([\d.]+)\s+([\d.]+)\s+([\d.]+)\s+0\.830\s+([\d.]+)"
                    r"\s+([\d.]+)\s+([\d.]+)\s+([\d.]+)$", out, re.MULTILINE)
    assert row is not None, out
    median, p90, worst, with_wire, write_median, write_max, cpu = (float(x)
                                                                  for x in row.groups())
    assert 0.0 < median <= p90 <= worst
    assert with_wire == pytest.approx(median + 0.830, abs=0.002)
    assert 0.0 < write_median <= write_max and cpu > 0.0
