"""The sim_rig graph's servo motion is the AX-12A's as the rest of the stack knows it.

ccr_sim/servo_motion.py holds the servo's law (a first-order lag with its speed capped); the
sim_rig graph gives it the servo's figures. Both must agree with the rig's own description, the
driver's config (moving_speed, shaft_diameter) and the bus emulator's (time_constant), and with
the emulator's position response itself, which the rehearsal graph runs.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

from ccr_dynamixel_driver import protocol as p
from ccr_dynamixel_driver.emulator import EmulatedServo
from ccr_sim.servo_motion import follow

REPO = Path(__file__).resolve().parents[1]
GRAPH = REPO / "src" / "ccr_bringup" / "graphs" / "sim_rig.graph.yaml"
DRIVER = REPO / "src" / "ccr_dynamixel_driver" / "config" / "driver.yaml"
EMULATOR = REPO / "src" / "ccr_dynamixel_driver" / "config" / "emulator.yaml"


def _params(path: Path) -> dict:
    return yaml.safe_load(path.read_text())["/**"]["ros__parameters"]


def _sim_node() -> dict:
    """The sim's parameters as the graph starts it (its arguments' defaults)."""
    from ccr_bringup.launch_file import load_launch

    return dict(load_launch(GRAPH).spec("sim").parameters)


def test_the_graph_s_servo_figures_are_the_driver_s_and_the_emulator_s() -> None:
    sim, driver, emulator = _sim_node(), _params(DRIVER), _params(EMULATOR)
    assert sim["servo_motion"] is True
    assert sim["servo_speed"] == pytest.approx(driver["moving_speed"] * p.RAD_S_PER_SPEED_UNIT,
                                               rel=1e-4)
    assert sim["servo_shaft_diameter"] == driver["shaft_diameter"]
    assert sim["servo_time_constant"] == emulator["time_constant"]


@pytest.mark.parametrize("step_ticks", [10, 150])
def test_the_law_follows_the_emulated_servo(step_ticks: int) -> None:
    """A goal step on an emulated AX-12A (torque on, Moving Speed 300) against follow() in
    ticks: within the emulator's own integration error (explicit 2 ms substeps: 0.1-0.3
    ticks here, where a time constant a third off gives 1-3 ticks)."""
    servo = EmulatedServo(1, position=512, time_constant=0.03)
    servo.write(p.ADDR_MOVING_SPEED, (300).to_bytes(2, "little"), 0.0)
    servo.write(p.ADDR_TORQUE_ENABLE, b"\x01", 0.0)
    servo.write(p.ADDR_GOAL_POSITION, (512 + step_ticks).to_bytes(2, "little"), 0.0)
    speed = p.speed_units_to_ticks_per_s(300)
    worst = 0.0
    for t in np.arange(0.01, 0.6, 0.01):
        servo.advance(float(t))
        law = follow(np.array([512.0]), np.array([512.0 + step_ticks]), float(t), 0.03,
                     speed)[0]
        worst = max(worst, abs(servo.position - law))
    assert worst < 0.01 * step_ticks + 0.3, f"{worst:.2f} ticks apart"
