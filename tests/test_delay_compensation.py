"""The model source's delay compensation in the rig's loop (the offline rig loop, 60 ms from
measurement to actuation, the servos' AX-12A motion): on, the tracking tail is a fraction of
what it is off; with the delay estimate broken (reported delays ignored, so it keeps its
initial 20 ms), the compensation aims at the wrong time and the tail grows."""

from __future__ import annotations

import pytest

from ccr_controller import model_source
from ccr_controller.simulation import SimulationConfig, simulate
from ccr_model.config import default_system_path, load_system
from ccr_model.statics import solve_equilibrium

DELAY = 0.06  # s: well above delay.initial (0.02), as a loaded rig's pipeline


@pytest.fixture(scope="module")
def rig():
    chain = load_system(default_system_path())
    return chain, solve_equilibrium(chain).q


def _tail(rig, **controller) -> float:
    chain, q0 = rig
    res = simulate(chain, SimulationConfig(scenario="tracking", mode="nominal",
                                           state_source="model", duration=8.0,
                                           command_delay=DELAY, record_every=25,
                                           controller=controller), q0)
    assert res.failure is None, res.failure
    return res.metrics["tail_rmse_mm"]


@pytest.fixture(scope="module")
def compensated(rig) -> float:
    return _tail(rig)


def test_the_compensated_loop_tracks_within_a_fifth_of_a_millimetre(compensated) -> None:
    assert compensated <= 0.2


def test_without_the_compensation_the_tail_is_several_times_larger(rig, compensated) -> None:
    assert _tail(rig, **{"delay.compensate": False}) >= 3.0 * compensated


def test_a_delay_estimate_that_ignores_the_reports_aims_wrong(rig, compensated,
                                                              monkeypatch) -> None:
    monkeypatch.setattr(model_source.DelayEstimate, "add", lambda self, delay: None)
    assert _tail(rig) >= 1.5 * compensated


def test_the_servos_inverse_takes_their_lag_better_than_a_later_aim(rig) -> None:
    """delay.servo_inverse: the goal that brings a first-order servo to the displacement by
    the period's end, instead of aiming servo_lag further ahead (the AX-12A's 30 ms). Both with
    the start shaped like the motion after it: the ZV start's ringing of the 0.7 x plant's mode,
    the same in both and still there at 2 s, would hide a difference made while tracking."""
    same = {"shaper.start": "same"}
    assert _tail(rig, **same, **{"delay.servo_inverse": True}) <= 0.8 * _tail(rig, **same)
