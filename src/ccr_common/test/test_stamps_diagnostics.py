"""ccr_common.stamps and ccr_common.diagnostics: exact round trips and the window's figures."""

from __future__ import annotations

import numpy as np
import pytest

from ccr_common import diagnostics, stamps


class _Stamp:
    sec = 0
    nanosec = 0


@pytest.mark.parametrize("ns", [0, 1, 999_999_999, 1_000_000_000, 1_795_000_000_123_456_789,
                                -1, -1_500_000_000])
def test_nanoseconds_round_trip_exactly(ns):
    s = stamps.set_ns(_Stamp(), ns)
    assert 0 <= s.nanosec < stamps.NS_PER_S
    assert stamps.to_ns(s) == ns


def test_seconds_never_carry_a_full_second_into_nanosec():
    # 2.9999999999 s rounds to 3 000 000 000 ns: the second must carry, not wrap to 2 s
    s = stamps.set_seconds(_Stamp(), 2.9999999999)
    assert (s.sec, s.nanosec) == (3, 0)
    assert stamps.to_seconds(stamps.set_seconds(_Stamp(), 12.25)) == 12.25


def test_a_non_finite_time_is_refused():
    with pytest.raises(ValueError, match="finite"):
        stamps.seconds_to_ns(float("nan"))


def test_builtin_time_from_seconds():
    t = stamps.from_seconds(1.5)
    assert (t.sec, t.nanosec) == (1, 500_000_000)


def test_update_stats_window_misses_and_skips():
    st = diagnostics.UpdateStats(window=100, deadline=0.010)
    assert st.window() is None
    for d in np.linspace(0.001, 0.1, 100):
        st.record(float(d))
    st.record(0.002)  # pushes the first out of the window
    median, p99, top = st.window()
    assert top == pytest.approx(0.1)
    assert median == pytest.approx(np.median(np.r_[np.linspace(0.001, 0.1, 100)[1:], 0.002]))
    assert p99 < top
    assert st.updates == 101
    # durations above 10 ms: 0.011 ... 0.1 of the linspace
    assert st.deadline_misses == int(np.sum(np.linspace(0.001, 0.1, 100) > 0.010))
    st.skipped(3)
    st.skipped(0)
    values = {k.key: k.value for k in st.key_values()}
    assert values["skipped_inputs"] == "3"
    assert values["update_max_ms"] == "100.000"
    assert values["deadline_misses"] == str(st.deadline_misses)


def test_update_stats_refuses_bad_settings():
    with pytest.raises(ValueError, match="window"):
        diagnostics.UpdateStats(window=0)
    with pytest.raises(ValueError, match="deadline"):
        diagnostics.UpdateStats(deadline=0.0)
