"""The `model` state source's midpoint observer (the rig's case: docs/rig_loop.md).

On the rig only the midpoint is measured, at 25 Hz and with marker noise, and the servos hold
the tendon displacements the controller's model commands. Held over a period, as in the paper's
scheme, each noisy sample drives the law at its full gains, and the noise reaches the servos.
With the observer the law's error uses

    x_hat = x_model + c,   c_k = c_k-1 + (1 - exp(-dt_k / tau_c)) (x_meas,k - x_model(t_k) - c_k-1):

the model's own midpoint, noise-free and at every substep, plus an offset c that follows the
measured discrepancy through a first-order low-pass of time constant tau_c, dt_k being the time
between two measurements and x_model(t_k) the model's midpoint at the measurement's own time
(the model may run ahead of it: model_source.py's delay compensation). Below 1 / (2 pi tau_c)
x_hat is the measurement, so a model that differs from the plant leaves no steady error (the
integral action of the paper's scheme is kept); above it, x_hat is the model. White noise of
standard deviation sigma at period T reaches c with sigma sqrt(T / (2 tau_c)): 0.2 sigma for
T = 0.04 s and tau_c = 0.5 s. tau_c = 0 is the paper's scheme.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


class ObserverConfigError(ValueError):
    pass


@dataclass(frozen=True)
class RigObserver:
    """tau_c [s]; 0: off (the measured midpoint held over the period, the paper's scheme)."""

    time_constant: float = 0.0

    def __post_init__(self) -> None:
        if not (np.isfinite(self.time_constant) and self.time_constant >= 0.0):
            raise ObserverConfigError(f"observer.time_constant: expected >= 0 s, got "
                                      f"{self.time_constant}")

    @property
    def active(self) -> bool:
        return self.time_constant > 0.0


class MidpointObserver:
    """The offset c between the measured midpoint and the model's."""

    def __init__(self, config: RigObserver) -> None:
        self.config = config
        self.reset()

    def reset(self) -> None:
        self.offset: np.ndarray | None = None
        self.t_prev: float | None = None

    def update(self, x_measured: np.ndarray, x_model: np.ndarray, t: float) -> np.ndarray:
        """c after the sample x_measured taken at t, against the model's midpoint at t; the
        first sample sets c to the whole discrepancy (x_hat starts at the measurement, as the
        paper's scheme does)."""
        d = np.asarray(x_measured, dtype=float) - np.asarray(x_model, dtype=float)
        if self.offset is None or self.t_prev is None:
            self.offset = d.copy()
        else:
            gap = max(0.0, float(t) - self.t_prev)
            gain = 1.0 - np.exp(-gap / self.config.time_constant)
            self.offset = self.offset + gain * (d - self.offset)
        self.t_prev = float(t)
        return self.offset.copy()
