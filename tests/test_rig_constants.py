"""Each rig constant (ccr_model.rig) is the default of every node parameter that stands for it,
so a node's default and the offline harness's can never disagree."""

from __future__ import annotations

import pytest

from ccr_model import rig
from ccr_nodes import entry

#: (node, parameter, the rig constant it stands for)
PARAMETERS = [
    ("ccr_controller_node", "tension_bound", rig.TENSION_BOUND),
    ("ccr_sim_node", "tension_bound", rig.TENSION_BOUND),
    ("ccr_sim_node", "baumgarte_time", rig.BAUMGARTE_TIME),
    ("ccr_sim_node", "inertia_scale", rig.TRUE_INERTIA_SCALE),
    ("ccr_sim_node", "dt", rig.REGULATION_DT),
    ("ccr_sim_node", "marker_rate", rig.SAMPLE_RATE),
    ("ccr_sim_node", "servo_shaft_diameter", rig.SHAFT_DIAMETER),
    ("ccr_controller_node", "measurement_period", rig.SAMPLE_PERIOD),
    ("ccr_dynamixel_driver_node", "rate", rig.SAMPLE_RATE),
    ("ccr_dynamixel_driver_node", "shaft_diameter", rig.SHAFT_DIAMETER),
]


@pytest.mark.parametrize(("node", "name", "value"), PARAMETERS,
                         ids=[f"{n}.{p}" for n, p, _ in PARAMETERS])
def test_the_parameter_defaults_to_the_rig_constant(node: str, name: str, value: float) -> None:
    assert entry(node).schema[name].default == value


def test_the_offline_harness_and_the_plant_default_to_the_rig_constants() -> None:
    import inspect

    from ccr_controller.allocation import TensionAllocator
    from ccr_controller.simulation import SimulationConfig
    from ccr_model.plant import Plant
    from ccr_model.tendon_servo import TendonServo

    cfg = SimulationConfig()
    assert cfg.tension_bound == rig.TENSION_BOUND
    assert cfg.baumgarte_time == rig.BAUMGARTE_TIME
    assert cfg.inertia_scale == rig.TRUE_INERTIA_SCALE
    assert cfg.measurement_period == rig.SAMPLE_PERIOD
    assert inspect.signature(Plant).parameters["baumgarte_time"].default == rig.BAUMGARTE_TIME
    assert TendonServo().bound == rig.TENSION_BOUND
    assert inspect.signature(TensionAllocator).parameters["bound"].default == rig.TENSION_BOUND
