"""Tendon actuation of the simulated plant: tension or displacement commands, zero-order hold.

No ROS here. Both modes end in the signed pair tensions u (N) that ccr_model's plant takes
(tau = B(q) u, eq. compact_dynamics; a negative u pulls the antagonist of the pair).

``tension`` mode (force-driven, the paper's simulation): u = clip(u_cmd, -bound, bound), held
constant between commands (zero-order hold). It costs nothing per step.

``displacement`` mode (position-controlled tendons, as the servos on the rig): each pair is a
stiff, damped tendon between the commanded length pulled in, S_cmd, and the length the arm's
shape pulls in, S(q) (ccr_model's tendon displacement, S ~ r_t int kappa dX):

    u = clip(k (S_cmd - S(q)) + c (Sdot_cmd - Sdot(q, qdot)), -bound, bound),
    Sdot = dS/dq qdot.

Under the zero-order hold S_cmd is piecewise constant, so Sdot_cmd = 0 and the damping acts on
the tendon's own rate. The signed pair is antagonistic: S_cmd > S(q) stretches the "+" tendon
(u > 0), S_cmd < S(q) the "-" one (u < 0), which matches S being the "+" tendon's displacement
and, for bending-only bases, the antagonist's displacement being -S.

Defaults (the paper gives no tendon data): k = 3e6 N/m, about ten times the arms' own stiffness
in tendon space in the closed chain (dS/du at the zero-tension equilibrium: 2.7e-6 m/N for u1
and u3, 7.5e-6 m/N for u2, i.e. 1.3e5 to 3.7e5 N/m), so that a commanded displacement goes
about 90 % into bending the arm and at most 20 N / k ~ 7 um into stretch: position control.
c = 4000 N s/m damps the tendon modes this adds (75 and 85 Hz) to a damping ratio of ~0.35.
With these the plant stays stable with the semi-implicit integrator up to dt = 2 ms.
bound = 20 N (Table I). u is re-evaluated at every plant step from the current state, so the
tendon acts as a spring in the loop, not as a sampled one.

Commands (``parse_command``): the array the current mode reads (``tension`` or
``displacement``) must hold exactly one finite value per actuated tendon pair; ``names``, when
not empty, must be a permutation of the pair names and gives the order; any other non-empty
array must have the same length. Anything else raises CommandError and changes nothing.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

MODES: tuple[str, ...] = ("tension", "displacement")

DEFAULT_STIFFNESS = 3.0e6  # N/m
DEFAULT_DAMPING = 4000.0  # N s/m
DEFAULT_BOUND = 20.0  # N


class CommandError(ValueError):
    """A tendon command that cannot be applied; the message says why."""


def check_mode(mode: str) -> str:
    if mode not in MODES:
        raise ValueError(f"unknown actuation mode {mode!r}, expected one of {MODES}")
    return mode


def parse_command(mode: str, tendon_names: Sequence[str], names: Sequence[str],
                  tension: Sequence[float], displacement: Sequence[float]) -> np.ndarray:
    """The values the mode reads, in the plant's tendon order; CommandError if malformed."""
    check_mode(mode)
    m = len(tendon_names)
    arrays = {"tension": tension, "displacement": displacement}
    used = arrays[mode]
    if len(used) != m:
        raise CommandError(f"{mode}[] has {len(used)} entries, expected {m} "
                              f"({', '.join(tendon_names)}) in {mode} mode")
    for key, arr in arrays.items():
        if key != mode and len(arr) not in (0, m):
            raise CommandError(f"{key}[] has {len(arr)} entries, expected 0 or {m}")
    values = np.asarray(used, dtype=float)
    if not np.all(np.isfinite(values)):
        raise CommandError(f"{mode}[] contains NaN or inf: {values.tolist()}")
    if len(names):
        if len(names) != m or sorted(names) != sorted(tendon_names):
            raise CommandError(f"names {list(names)} are not a permutation of the actuated "
                                  f"pairs {list(tendon_names)}")
        order = [list(names).index(t) for t in tendon_names]
        values = values[order]
    return values


class Actuator:
    """Holds the last valid command (zero-order hold) and turns it into pair tensions u."""

    def __init__(self, chain, mode: str = "tension", bound: float = DEFAULT_BOUND,
                 stiffness: float = DEFAULT_STIFFNESS, damping: float = DEFAULT_DAMPING) -> None:
        if not bound > 0.0 or not np.isfinite(bound):
            raise ValueError(f"tension_bound: expected a positive number, got {bound}")
        if not stiffness > 0.0 or not np.isfinite(stiffness):
            raise ValueError(f"tendon_stiffness: expected a positive number, got {stiffness}")
        if not damping >= 0.0 or not np.isfinite(damping):
            raise ValueError(f"tendon_damping: expected a non-negative number, got {damping}")
        self.chain = chain
        self.names: tuple[str, ...] = tuple(chain.tendons[i].name for i in chain.actuated)
        self.m = len(self.names)
        self.bound = float(bound)
        self.stiffness = float(stiffness)
        self.damping = float(damping)
        self.mode = check_mode(mode)
        self.tension_cmd = np.zeros(self.m)
        self.displacement_cmd = np.zeros(self.m)
        self._u = np.zeros(self.m)  # tension-mode output, clipped once per command

    @property
    def per_step(self) -> bool:
        """True when u depends on the state (displacement mode): evaluate it every step."""
        return self.mode == "displacement"

    def tendon_state(self, q: np.ndarray, qd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """S(q) and Sdot = dS/dq qdot of the actuated pairs."""
        S, dS = self.chain.tendon_geometry(self.chain.kinematics(q, qd))
        return S, dS @ qd

    def hold(self, values: np.ndarray) -> None:
        """Apply a parsed command (values for the current mode) until the next one."""
        values = np.asarray(values, dtype=float)
        if self.mode == "tension":
            self.tension_cmd = values.copy()
            self._u = np.clip(values, -self.bound, self.bound)
        else:
            self.displacement_cmd = values.copy()

    def neutral(self, q: np.ndarray, qd: np.ndarray) -> None:
        """Zero tension: u = 0 in tension mode, S_cmd = S(q) in displacement mode."""
        self.tension_cmd = np.zeros(self.m)
        self._u = np.zeros(self.m)
        self.displacement_cmd = self.tendon_state(q, qd)[0]

    def set_mode(self, mode: str, q: np.ndarray, qd: np.ndarray) -> None:
        """Switch mode without a jump: the new mode's command reproduces the current tensions."""
        check_mode(mode)
        if mode == self.mode:
            return
        u_now = self.tensions(q, qd)
        self.mode = mode
        if mode == "tension":
            self.hold(u_now)
        else:
            S, Sdot = self.tendon_state(q, qd)
            self.displacement_cmd = S + u_now / self.stiffness

    def tensions(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """The pair tensions u (N) applied at (q, qdot)."""
        if self.mode == "tension":
            return self._u
        S, Sdot = self.tendon_state(q, qd)
        u = self.stiffness * (self.displacement_cmd - S) - self.damping * Sdot
        return np.clip(u, -self.bound, self.bound)

    def saturated(self, u: np.ndarray) -> np.ndarray:
        return np.abs(u) >= self.bound
