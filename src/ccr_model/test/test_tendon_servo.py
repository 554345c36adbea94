"""The position-controlled tendon model shared by the simulated plant and the harness."""

import numpy as np
import pytest

from ccr_model.tendon_servo import TendonServo


def test_servo_is_a_clipped_spring_damper() -> None:
    servo = TendonServo(stiffness=1e6, damping=100.0, bound=20.0)
    u = servo.tension(np.array([1e-5, -1e-5, 0.0]), np.zeros(3), np.array([0.0, 0.0, 0.01]))
    np.testing.assert_allclose(u, [10.0, -10.0, -1.0])
    u = servo.tension(np.array([1.0, -1.0]), np.zeros(2), np.zeros(2))
    np.testing.assert_allclose(u, [20.0, -20.0])


@pytest.mark.parametrize("kwargs, key", [({"stiffness": 0.0}, "tendon_stiffness"),
                                         ({"damping": -1.0}, "tendon_damping"),
                                         ({"bound": float("nan")}, "tension_bound")])
def test_bad_servo_parameters_name_the_parameter(kwargs, key) -> None:
    with pytest.raises(ValueError, match=key):
        TendonServo(**kwargs)
