"""run_node's executor choice (CCR_EXECUTOR)."""

from __future__ import annotations

import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor

from ccr_common.runner import EXECUTOR_ENV, executor_kind, make_executor, run_node


def test_the_executor_kind_comes_from_the_environment() -> None:
    assert executor_kind({}) == "single"
    assert executor_kind({EXECUTOR_ENV: ""}) == "single"
    assert executor_kind({EXECUTOR_ENV: "events"}) == "events"
    with pytest.raises(ValueError, match="CCR_EXECUTOR='multi'"):
        executor_kind({EXECUTOR_ENV: "multi"})


def test_both_executors_can_be_made() -> None:
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    try:
        single = make_executor("single", ctx)
        events = make_executor("events", ctx)
        assert isinstance(single, SingleThreadedExecutor)
        assert not isinstance(events, SingleThreadedExecutor)
        for ex in (single, events):
            ex.shutdown(timeout_sec=1.0)
    finally:
        rclpy.try_shutdown(context=ctx)


def test_a_bad_executor_name_is_a_configuration_error(monkeypatch, capsys) -> None:
    monkeypatch.setenv(EXECUTOR_ENV, "multi")
    built = []
    assert run_node("ccr_test_node", lambda: built.append(1), []) == 2
    assert not built
    assert "CCR_EXECUTOR='multi'" in capsys.readouterr().err
