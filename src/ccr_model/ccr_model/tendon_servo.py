"""Position-controlled tendon pairs: the servo model of the simulated plant and the harness.

On the rig a servo winds the "+" tendon of a pair in by S_cmd (TendonCommand.displacement)
measured from the zero-tension rest state, where the servos' zero ticks are set. In simulation
the pair is a stiff, damped tendon between that command and the length the arm's shape pulls
in, S(q) - S_rest (ccr_model's tendon displacement, S ~ r_t int kappa dX):

    u = clip(k (S_cmd - (S(q) - S_rest)) - c Sdot(q, qdot), -bound, bound).

The pair is antagonistic: S_cmd above the shape's displacement stretches the "+" tendon
(u > 0), below it the "-" one (u < 0); for bending-only bases the antagonist's displacement is
exactly -S. The paper gives no tendon data. k = 3e6 N/m is about ten times the arms' own
stiffness in tendon space in the closed chain (1.3e5 to 3.7e5 N/m at the rig's rest point), so
a commanded displacement goes ~90 % into bending and at most 20 N / k ~ 7 um into stretch:
position control. c = 4000 N s/m damps the tendon modes this adds (75-85 Hz) to a damping ratio
of ~0.35, which keeps explicit Euler at the paper's dt and the semi-implicit step up to 2 ms
stable. The bound is the rig's (ccr_model.rig.TENSION_BOUND, Section V).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .rig import TENSION_BOUND

DEFAULT_STIFFNESS = 3.0e6  # N/m
DEFAULT_DAMPING = 4000.0  # N s/m
DEFAULT_BOUND = TENSION_BOUND  # N


@dataclass(frozen=True)
class TendonServo:
    """Stiff, damped tendon between a commanded and the shape's tendon displacement."""

    stiffness: float = DEFAULT_STIFFNESS
    damping: float = DEFAULT_DAMPING
    bound: float = DEFAULT_BOUND

    def __post_init__(self) -> None:
        if not (self.bound > 0.0 and np.isfinite(self.bound)):
            raise ValueError(f"tension_bound: expected a positive number, got {self.bound}")
        if not (self.stiffness > 0.0 and np.isfinite(self.stiffness)):
            raise ValueError(f"tendon_stiffness: expected a positive number, got {self.stiffness}")
        if not (self.damping >= 0.0 and np.isfinite(self.damping)):
            raise ValueError(f"tendon_damping: expected a non-negative number, got {self.damping}")

    def tension(self, S_cmd: np.ndarray, S_shape: np.ndarray, S_rate: np.ndarray) -> np.ndarray:
        """Pair tensions u (N) for commanded S_cmd and the shape's S - S_rest and its rate."""
        u = self.stiffness * (np.asarray(S_cmd) - S_shape) - self.damping * S_rate
        return np.clip(u, -self.bound, self.bound)
