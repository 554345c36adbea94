"""The adaptation law: the paper's (eq. 46) and the scaled, projected composite law.

``paper``: theta_hat_dot = -Gamma Y^T P s with Gamma as given (Table II: 1e-4 I12).

``composite``: three changes, each for a reason that the paper's law shows on this chain:

- per-parameter scaling: Gamma = diag(theta_nom) Gamma_rel diag(theta_nom), i.e. the law runs on
  the relative parameters theta / theta_nom. rho*J is ~1e-8 and rho*A ~0.1, so one scalar Gamma
  either leaves rho*A where it is or throws rho*J over many orders of magnitude (negative
  inertias within 0.1 s with Gamma = 1e-4 I);
- projection onto a box theta_nom * [band_lo, band_hi] (band_lo > 0, so every inertia stays
  positive): a component at a bound whose rate points outward is stopped. For a diagonal Gamma
  this is the standard projection operator, so theta_tilde^T Gamma^-1 (Proj(r) - r) <= 0 and
  the Lyapunov argument of Theorem 1 keeps holding; the estimates are bounded whatever s does;
- a prediction-error term on the projected dynamics (eq. 34 with qdot_r = qdot):
  Phi theta = b with Phi = P Y(q, qdot, qdot, qddot) and b = P (tau - K q - D qdot + F_ext),
  which holds without the constraint forces (P A^T = 0) and uses the generalized force tau = B u
  actually applied after clipping, so saturation and underactuation do not corrupt it. qddot is
  the backward difference (qdot_k - qdot_k-1) / dt of consecutive updates, evaluated with the
  previous update's kinematics and applied force: for the single-stage integrators (explicit or
  semi-implicit Euler) that is exactly the acceleration the plant used over the step. Phi and b
  are low-passed alike (time constant filter_time; the relation stays exact under any linear
  filter) so measurement noise in the difference is averaged out. The rate becomes
  -Gamma (Y^T P s + kappa Phi_f^T (Phi_f theta_hat - b_f)), which adds
  -kappa |Phi theta_tilde|^2 <= 0 to Vdot.

Cost per update: one more regressor evaluation (from kinematics the previous update already
computed) and a few n x p products.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .gains import GainError
from .kernel import ADAPTATION_LAWS


class AdaptationConfigError(ValueError):
    """An adaptation setting is malformed; the message names it."""


@dataclass(frozen=True)
class Adaptation:
    """Settings of theta_hat_dot. The gain matrix Gamma of Gains is Gamma itself for ``paper``
    and Gamma_rel (on the relative parameters theta / theta_nom) for ``composite``."""

    law: str = "composite"
    band: tuple[float, float] = (0.2, 5.0)
    kappa: float = 30.0
    filter_time: float = 0.0

    def check(self) -> None:
        if self.law not in ADAPTATION_LAWS:
            raise AdaptationConfigError(f"adaptation law '{self.law}': expected one of "
                                        f"{ADAPTATION_LAWS}")
        lo, hi = (float(b) for b in self.band)
        if not (0.0 < lo < 1.0 < hi < np.inf):
            raise AdaptationConfigError(f"adaptation band {self.band}: expected "
                                        "0 < low < 1 < high < inf (relative to nominal)")
        for name, v in (("kappa", self.kappa), ("filter_time", self.filter_time)):
            if not (np.isfinite(v) and v >= 0.0):
                raise AdaptationConfigError(f"adaptation {name}: expected a finite number >= 0, "
                                            f"got {v}")

    def gamma_matrix(self, Gamma: np.ndarray, theta_nominal: np.ndarray) -> np.ndarray:
        """Gamma in theta units (p x p) from the given gain."""
        G = np.asarray(Gamma, dtype=float)
        if self.law == "paper":
            return G
        if not np.allclose(G, np.diag(np.diag(G)), rtol=0.0, atol=0.0):
            raise GainError("gamma", "the composite law's projection needs a diagonal Gamma")
        d = self.scale(theta_nominal)
        return d[:, None] * G * d[None, :]

    def scale(self, theta_nominal: np.ndarray) -> np.ndarray:
        """The parameter scale of the composite law (|theta_nom|; ones for the paper's)."""
        if self.law == "paper":
            return np.ones(theta_nominal.shape[0])
        return np.abs(np.asarray(theta_nominal, dtype=float))

    def bounds(self, theta_nominal: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """theta_lo, theta_hi (no bounds for the paper's law)."""
        p = theta_nominal.shape[0]
        if self.law == "paper":
            return np.full(p, -np.inf), np.full(p, np.inf)
        d = np.abs(theta_nominal)
        return float(self.band[0]) * d, float(self.band[1]) * d

    @property
    def kappa_used(self) -> float:
        return 0.0 if self.law == "paper" else float(self.kappa)

    @property
    def filter_used(self) -> float:
        return 0.0 if self.law == "paper" else float(self.filter_time)


#: the paper's law (eq. 46)
PAPER = Adaptation(law="paper")
#: the composite law with its defaults: Gamma_rel = gains.COMPOSITE_GAMMA, prediction-error
#: weight 30 (rate kappa Gamma_rel = 30 1/s), no filter (the plant state source differences
#: exact velocities), estimates kept within 0.2 ... 5 x nominal
COMPOSITE = Adaptation(law="composite", band=(0.2, 5.0), kappa=30.0, filter_time=0.0)
