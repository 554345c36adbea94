"""Controller gains (Lambda, K_s, Gamma): Table II of the paper and the defaults we use.

A gain can be given as a scalar (times the identity), a vector (the diagonal) or a full square
matrix, flat (row-major, as ROS parameters are) or nested. Each must be symmetric positive
definite (eqs. 36, 43, 46); a violation raises GainError naming the gain.

Why the defaults differ from Table II read in SI (evidence: studies/gain_stability.py and
test_stability.py):

- K_s = 0.07 I16 at dt = 3.5e-4 / 4e-4 s: the sampled loop's linearization has a real eigenvalue
  near -35 / -40. Velocity feedback held over a step is stable only for K_s dt / m < 2, and the
  lightest inertia of the constrained chain is m ~ 7e-7 (rod rotation / bending), so
  K_s < ~3.5e-3; in closed loop the tensions chatter between +-20 N and the error never settles.
  K_s = 1e-3 I16 gives a spectral radius below 1 for every Lambda scale tried (0.01 ... 1 x).
- Lambda: Table II's values are plausible in SI because qdot_r = P J^+ xdot_r shrinks the
  task velocity (J P J^+ has eigenvalues ~6e-5, 2e-3, 2.6e-5 at rest), so the effective rates
  are ~(190, 290, 20) 1/s (regulation) and ~(6, 200, 2.6) 1/s (tracking). With K_s = 1e-3 the
  regulation value overshoots by several mm (1 s runs: RMSE 5.3 mm against 3.3 mm at 0.3 x);
  0.3 x Table II is kept for regulation, Table II itself for tracking.
- Gamma: 1e-4 I12 (Table II) for the paper's law (eq. 46), where larger scalar gains let the
  estimate run off during the saturated transient (1e-2: 8 mm error after 1 s; 1: the rod's
  rho A goes negative) and 1e-4 hardly moves the estimates in 20 s. The composite law
  (adaptation.py) takes Gamma_rel = COMPOSITE_GAMMA on theta / theta_nom, bounded by its
  projection (docs/adaptive_control.md).
- The `model` state source closes the outer loop once per 25 Hz sample, like an integrator
  sampled at T = 0.04 s: it needs (J P J^+ Lambda) T well below 2, hence 0.03 x Table II.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np


class GainError(ValueError):
    """A gain is malformed or not symmetric positive definite; the message names it."""

    def __init__(self, gain: str, detail: str) -> None:
        super().__init__(f"gain '{gain}': {detail}")
        self.gain = gain
        self.detail = detail


def gain_matrix(value: Any, size: int, name: str) -> np.ndarray:
    """size x size matrix from a scalar, a diagonal (size), or a full matrix (size^2 or nested)."""
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise GainError(name, f"expected numbers, got {value!r}") from None
    if arr.ndim == 0 or arr.size == 1:
        mat = float(arr.reshape(-1)[0]) * np.eye(size)
    elif arr.ndim == 1 and arr.size == size:
        mat = np.diag(arr)
    elif arr.size == size * size and arr.ndim in (1, 2):
        mat = arr.reshape(size, size)
    else:
        raise GainError(name, f"expected a scalar, {size} diagonal entries or a "
                        f"{size}x{size} matrix ({size * size} entries), got shape {arr.shape}")
    if not np.all(np.isfinite(mat)):
        raise GainError(name, f"entries must be finite, got {value!r}")
    scale = max(float(np.abs(mat).max()), 1e-300)
    if not np.allclose(mat, mat.T, rtol=0.0, atol=1e-12 * scale):
        raise GainError(name, "must be symmetric")
    eig = np.linalg.eigvalsh(0.5 * (mat + mat.T))
    if eig[0] <= 0.0:
        raise GainError(name, f"must be positive definite (smallest eigenvalue {eig[0]:.6g})")
    return 0.5 * (mat + mat.T)


@dataclass(frozen=True)
class Gains:
    """Lambda (3x3, eq. 36), K_s (n x n, eq. 43), Gamma (p x p, eq. 46)."""

    Lambda: np.ndarray
    Ks: np.ndarray
    Gamma: np.ndarray

    @classmethod
    def make(cls, Lambda: Any, Ks: Any, Gamma: Any, n: int, n_theta: int) -> Gains:
        return cls(gain_matrix(Lambda, 3, "lambda"), gain_matrix(Ks, n, "ks"),
                   gain_matrix(Gamma, n_theta, "gamma"))

    def check(self, n: int, n_theta: int) -> None:
        for name, mat, size in (("lambda", self.Lambda, 3), ("ks", self.Ks, n),
                                ("gamma", self.Gamma, n_theta)):
            if mat.shape != (size, size):
                raise GainError(name, f"expected {size}x{size}, got {mat.shape}")


#: Gamma_rel of the composite adaptation law (adaptation.py), on the relative parameters
#: theta / theta_nom; with kappa = 30 the prediction-error term converges at up to 30 1/s.
COMPOSITE_GAMMA = 1.0


@dataclass(frozen=True)
class ScenarioDefaults:
    """Gains (scalar or diagonal, SI) and step of one scenario. Gamma is the paper law's; the
    composite law takes COMPOSITE_GAMMA (its Gamma acts on the relative parameters)."""

    Lambda: tuple[float, ...]
    Ks: float
    Gamma: float
    dt: float

    def gamma(self, law: str) -> float:
        return self.Gamma if law == "paper" else COMPOSITE_GAMMA

    def gains(self, n: int, n_theta: int, law: str = "composite") -> Gains:
        return Gains.make(self.Lambda, self.Ks, self.gamma(law), n, n_theta)


#: Table II of the paper, read in SI units.
PAPER_GAINS: dict[str, ScenarioDefaults] = {
    "regulation": ScenarioDefaults((1.5e5 * 20, 1.5e5 * 1, 1.5e5 * 5), 0.07, 1e-4, 3.5e-4),
    "tracking": ScenarioDefaults((1e5, 1e5, 1e5), 0.07, 1e-4, 4e-4),
}

#: The defaults of ccr-simulate (plant state source) and the node, identical for the three
#: controllers (see the module docstring for why).
SCENARIO_DEFAULTS: dict[str, ScenarioDefaults] = {
    "regulation": ScenarioDefaults((4.5e4 * 20, 4.5e4 * 1, 4.5e4 * 5), 1e-3, 1e-4, 3.5e-4),
    "tracking": ScenarioDefaults((1e5, 1e5, 1e5), 1e-3, 1e-4, 4e-4),
}

#: Defaults for the `model` state source (the rig's scheme): the measured midpoint enters once
#: per 25 Hz sample, so the outer loop behaves like an integrator sampled at T = 0.04 s and needs
#: (J P J^+ Lambda) T well below 2; 0.03 x Table II's Lambda regulates smoothly.
MODEL_SOURCE_DEFAULTS: dict[str, ScenarioDefaults] = {
    "regulation": ScenarioDefaults((4.5e3 * 20, 4.5e3 * 1, 4.5e3 * 5), 1e-3, 1e-4, 3.5e-4),
    "tracking": ScenarioDefaults((3e3, 3e3, 3e3), 1e-3, 1e-4, 4e-4),
}

#: Defaults for the `model` state source's two-degree-of-freedom scheme (model_source.py): the
#: law closed on the model's own midpoint at every 4 ms substep, with qdot_r = (J P)^+ xdot_r
#: (kernel.CONSTRAINED_INVERSE), so Lambda is the task error's rate in 1/s. 10 1/s keeps the
#: model's motion well below the plant's own mode with the displacements held (3.8 Hz, 24 rad/s,
#: at 1.5 x the nominal inertia; higher for a lighter plant), which a faster model excites: at
#: 100 1/s the 1.5 x plant rings for seconds after the start (docs/rig_loop.md).
TWO_DOF_DEFAULTS: dict[str, ScenarioDefaults] = {
    "regulation": ScenarioDefaults((10.0, 10.0, 10.0), 1e-3, 1e-4, 3.5e-4),
    "tracking": ScenarioDefaults((10.0, 10.0, 10.0), 1e-3, 1e-4, 4e-4),
}

GAIN_SETS: dict[str, dict[str, ScenarioDefaults]] = {"tuned": SCENARIO_DEFAULTS,
                                                     "paper": PAPER_GAINS,
                                                     "model": MODEL_SOURCE_DEFAULTS,
                                                     "two_dof": TWO_DOF_DEFAULTS}


def default_gains(scenario: str, state_source: str = "plant",
                  scheme: str = "paper") -> ScenarioDefaults:
    """The tuned defaults of a scenario for a state source ('plant' or 'model') and, for the
    model source, its scheme: 'paper' (the measured midpoint held: MODEL_SOURCE_DEFAULTS) or
    'two_dof' (TWO_DOF_DEFAULTS)."""
    if state_source != "model":
        table = SCENARIO_DEFAULTS
    else:
        table = TWO_DOF_DEFAULTS if scheme == "two_dof" else MODEL_SOURCE_DEFAULTS
    return table["tracking" if scenario == "tracking" else "regulation"]
