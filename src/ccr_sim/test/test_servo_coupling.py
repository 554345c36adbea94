"""The servo_states actuation source: servo shaft angles -> tendon displacements."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ccr_sim.actuation import CommandError
from ccr_sim.params import SimParams
from ccr_sim.servo_coupling import ServoCoupling

COUPLING = ServoCoupling(("id_1", "id_2", "id_3"), (1, -1, 1), (0.0, 0.1, 0.0), 0.01)


def test_angles_become_displacements_by_name() -> None:
    # out of order in the message; direction -1 and a zero angle on the second
    S = COUPLING.displacements(["id_3", "id_1", "id_2"], [0.2, 0.1, 0.3])
    assert S == pytest.approx([0.1 * 0.005, -(0.3 - 0.1) * 0.005, 0.2 * 0.005])


@pytest.mark.parametrize(("names", "positions", "words"), [
    (["id_1", "id_2", "id_3"], [0.0, math.nan, 0.0], "non-finite"),
    (["id_1", "id_2", "id_3"], [0.0, 0.0], "3 names but 2"),
    (["id_1", "id_2", "id_9"], [0.0, 0.0, 0.0], "unknown joints ['id_9']"),
    (["id_1", "id_2"], [0.0, 0.0], "lack joints ['id_3']"),
])
def test_malformed_servo_states_are_refused(names, positions, words) -> None:
    with pytest.raises(CommandError, match=words.replace("[", r"\[").replace("]", r"\]")):
        COUPLING.displacements(names, positions)


def test_servo_states_needs_displacement_mode_and_a_consistent_coupling() -> None:
    base = {"actuation_source": "servo_states", "actuation_mode": "displacement"}
    assert SimParams.from_mapping(base).servo_coupling.joints == ("id_1", "id_2", "id_3")
    with pytest.raises(ValueError, match="actuation_source.*displacement"):
        SimParams.from_mapping({**base, "actuation_mode": "tension"})
    with pytest.raises(ValueError, match="servo_directions.*2 entries"):
        SimParams.from_mapping({**base, "servo_directions": [1, 1]})
    with pytest.raises(ValueError, match="occluded_markers.*nope"):
        SimParams.from_mapping({**base, "occluded_markers": "arm1_tip_0, nope"})


def test_occlusion_changes_while_running_keep_the_seeded_stream() -> None:
    from ccr_sim.markers import MarkerConfig, MarkerModel

    def model() -> MarkerModel:
        return MarkerModel(MarkerConfig(occlusion_probability=0.0, seed=3), {"arm1": 0, "arm2": 1})

    poses = [np.eye(4), np.eye(4)]
    a, b = model(), model()
    b.set_occlusion(0.0, ["arm1_tip_0", "arm1_tip_1"])
    fa, fb = a.frame(poses), b.frame(poses)
    assert list(fb.occluded[:2]) == [True, True] and not fb.occluded[2:].any()
    assert np.array_equal(fa.positions[2:], fb.positions[2:])  # same draws elsewhere
    b.set_occlusion(1.0)
    assert b.frame(poses).occluded.all()
    with pytest.raises(ValueError, match="unknown markers"):
        b.set_occlusion(0.0, ["nope"])
