"""The model source across gaps and jumps: a gap in the midpoints longer than ``max_period``
(a capture link cut, a lost tip) restarts the model clock at the sample; a delay estimate that
jumps by more than ``max_period`` (reports after a stall) moves the aim on without sending the
law back in time. The controller answers every midpoint and latches no fault."""

from __future__ import annotations

import pytest

from ccr_controller.core import ControllerCore
from ccr_controller.params import validate
from ccr_model.config import default_system_path, load_system

PERIOD = 0.04


@pytest.fixture(scope="module")
def chain():
    return load_system(default_system_path())


def _run(chain, times: list[float], delays: dict[int, float]) -> None:
    """Midpoints at times (at the reference); before the i-th, 30 delay reports of
    delays[i] s (the estimate's whole window)."""
    core = ControllerCore(validate({"state_source": "model", "mode": "nominal",
                                    "scenario": "tracking"}), chain=chain)
    for i, t in enumerate(times):
        for _ in range(30 if i in delays else 0):
            core.on_command_applied(delays[i])
        out = core.on_midpoint(t, core.reference(t).x)
        assert core.fault is None, f"t = {t:.3f} s: {core.fault}"
        assert out is not None, f"no command for the midpoint at t = {t:.3f} s"


@pytest.mark.parametrize("gap", [0.19, 0.21, 0.5, 2.0])
def test_a_gap_in_the_midpoints_is_crossed_without_a_fault(chain, gap: float) -> None:
    before = [k * PERIOD for k in range(10)]
    _run(chain, before + [before[-1] + gap + k * PERIOD for k in range(10)], {})


@pytest.mark.parametrize(("at", "delay"), [(15, 0.2), (15, 0.5), (5, 0.3)])
def test_a_jump_of_the_delay_estimate_moves_the_aim_without_a_fault(chain, at: int,
                                                                    delay: float) -> None:
    _run(chain, [k * PERIOD for k in range(30)], {at: delay, at + 8: 0.02})
