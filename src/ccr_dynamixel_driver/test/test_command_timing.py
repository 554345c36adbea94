"""The command-timing policy on its own: freshness of stamps, hold and torque-off timing, the
resume ramp and the count of skipped commands (no bus)."""

from __future__ import annotations

import pytest

from ccr_dynamixel_driver.command_timing import (
    CommandTiming,
    ResumeRamp,
    SkippedInputs,
    Verdict,
)

S = 1_000_000_000  # ns
T0 = 1_800_000_000 * S  # an epoch-like stamp: integers all the way, no float rounding


def test_only_newer_stamps_within_the_timeout_are_fresh() -> None:
    t = CommandTiming(command_timeout=0.25, torque_off_timeout=2.0)
    assert t.judge(T0, T0 + S // 100) is Verdict.FRESH  # 10 ms old
    t.take(0.0, T0)
    # a held command re-sent (same stamp) and a resent history (older stamps) are not fresh
    assert t.judge(T0, T0 + S // 50) is Verdict.REPEATED
    assert t.judge(T0 - 1, T0 + S // 50) is Verdict.REPEATED
    assert t.judge(T0 + 1, T0 + S // 50) is Verdict.FRESH  # one nanosecond newer is
    # a command that waited longer than command_timeout, or stamped ahead of the clock by as
    # much (the clocks disagree), is refused; the bound itself is fresh
    assert t.judge(T0 + S, T0 + S + S // 4 + 1) is Verdict.STALE
    assert t.judge(T0 + S, T0 + S + S // 4) is Verdict.FRESH
    assert t.judge(T0 + S + S // 4 + 1, T0 + S) is Verdict.AHEAD
    assert t.refused == {Verdict.REPEATED: 2, Verdict.STALE: 1, Verdict.AHEAD: 1}
    assert t.last_stamp_ns == T0  # judging takes nothing


def test_without_the_age_check_only_the_order_counts() -> None:
    t = CommandTiming(command_timeout=0.25, torque_off_timeout=2.0, check_age=False)
    assert t.judge(5 * S, T0) is Verdict.FRESH  # stamped on another clock (sim time)
    t.take(0.0, 5 * S)
    assert t.judge(5 * S, T0) is Verdict.REPEATED
    assert t.judge(5 * S + 40_000_000, T0) is Verdict.FRESH


def test_hold_and_torque_off_count_from_the_receipt() -> None:
    t = CommandTiming(command_timeout=0.25, torque_off_timeout=2.0)
    assert not t.fresh(0.0) and t.age(0.0) is None and not t.torque_off_due(100.0)
    t.take(10.0, T0)
    assert t.fresh(10.25) and not t.fresh(10.26)
    assert not t.torque_off_due(12.0) and t.torque_off_due(12.01)
    t.expire()  # e.g. a reconnect: the command is not replayed, but still times the release
    assert not t.fresh(10.1) and t.torque_off_due(12.01)
    t.take(11.0, T0 + S)
    assert t.fresh(11.1)
    t.forget()  # released: nothing to hold or time, but old stamps stay old
    assert t.age(11.1) is None and not t.torque_off_due(20.0)
    assert t.judge(T0 + S, T0 + S) is Verdict.REPEATED


def test_resume_ramp_from_the_held_goals() -> None:
    ramp = ResumeRamp(1.0)
    assert ramp.goals([600, None], [500, 500], 0.0) == [600, None]  # not armed: no ramp
    ramp.arm()
    assert ramp.goals([600, 400], [500, 500], 3.0) == [500, 500]  # starts where they held
    assert ramp.goals([600, 400], [550, 450], 3.5) == [550, 450]  # half way from the start
    assert ramp.goals([700, 400], [0, 0], 3.75) == [650, 425]
    assert ramp.goals([600, 400], [0, 0], 4.0) == [600, 400]
    instant = ResumeRamp(0.0)
    instant.arm()
    assert instant.goals([600], [500], 1.0) == [600]


@pytest.mark.parametrize(("sequence", "skipped"), [
    ([1, 2, 3], [0, 0, 0]),
    ([1, 4, 5, 9], [0, 2, 0, 3]),
    ([7, 8, 2, 3], [0, 0, 0, 0]),  # lower: another writer (a restarted controller)
    ([None, 3, 0, 5], [0, 0, 0, 1]),  # unknown numbers count nothing
])
def test_skipped_commands_from_sequence_gaps(sequence: list[int | None],
                                             skipped: list[int]) -> None:
    gaps = SkippedInputs()
    assert [gaps.note(n) for n in sequence] == skipped


def test_skipped_count_restarts_after_a_reset() -> None:
    gaps = SkippedInputs()
    assert gaps.note(1) == 0
    gaps.reset()
    assert gaps.note(10) == 0 and gaps.note(12) == 1
