"""The servo shafts that wind the simulated tendons (the ``servo_states`` actuation source).

No ROS here. In the rehearsal graph the plant is not commanded by /ccr/tendon_command: the
emulated servos' measured shaft angles (ccr_dynamixel_emulator_node's /ccr/servo_states, rad
from the servo's centre tick) set the tendon displacements, as the servo horns do on the rig:

    S_k = direction_k * (angle_k - zero_angle_k) * shaft_diameter / 2

for the servo joint named ``joints[k]`` winding the k-th actuated pair, in displacement mode
(ccr_sim/actuation.py). These are the rig's mechanics as built; the driver's config/driver.yaml
holds its own copy of them (zero_ticks, directions, shaft_diameter), and a mismatch between
the two is what a rehearsal shows before the rig does.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .actuation import CommandError


@dataclass(frozen=True)
class ServoCoupling:
    """Which servo joint winds each actuated pair, and how."""

    joints: tuple[str, ...]
    directions: tuple[int, ...]
    zero_angles: tuple[float, ...]
    shaft_diameter: float

    def __post_init__(self) -> None:
        n = len(self.joints)
        if n == 0 or len(set(self.joints)) != n:
            raise ValueError(f"servo_joints: expected distinct joint names, got "
                             f"{list(self.joints)}")
        for name, values in (("servo_directions", self.directions),
                             ("servo_zero_angles", self.zero_angles)):
            if len(values) != n:
                raise ValueError(f"{name}: {len(values)} entries, expected {n} (one per "
                                 "servo joint)")
        if any(d not in (-1, 1) for d in self.directions):
            raise ValueError(f"servo_directions: each must be +1 or -1, got "
                             f"{list(self.directions)}")
        if not 0.0 < self.shaft_diameter < 1.0:
            raise ValueError(f"servo_shaft_diameter: {self.shaft_diameter} m is not a "
                             "plausible diameter")

    def displacements(self, names: Sequence[str], positions: Sequence[float]) -> np.ndarray:
        """Tendon displacements (m) of the actuated pairs from one servo-state message;
        CommandError (nothing applied) for a missing or unknown joint, a length mismatch or a
        non-finite angle."""
        if len(names) != len(positions):
            raise CommandError(f"servo states: {len(names)} names but {len(positions)} "
                               "positions")
        by_name = dict(zip(names, positions, strict=True))
        unknown = sorted(set(by_name) - set(self.joints))
        if unknown:
            raise CommandError(f"servo states: unknown joints {unknown} (expected "
                               f"{list(self.joints)})")
        missing = [j for j in self.joints if j not in by_name]
        if missing:
            raise CommandError(f"servo states lack joints {missing}")
        angles = [float(by_name[j]) for j in self.joints]
        if not all(math.isfinite(a) for a in angles):
            raise CommandError(f"servo states: non-finite angle in {angles}")
        radius = self.shaft_diameter / 2.0
        return np.array([d * (a - z) * radius for d, a, z in
                         zip(self.directions, angles, self.zero_angles, strict=True)])
