"""Tendon actuation of the simulated plant: tension or displacement commands, zero-order hold.

No ROS here. Both modes end in the signed pair tensions u (N) that ccr_model's plant takes
(tau = B(q) u, the input tau of the paper's Eq. (14); a negative u pulls the pair's antagonist).

``tension`` mode (force-driven, the paper's simulation): u = clip(u_cmd, -bound, bound), held
constant between commands (zero-order hold). It costs nothing per step.

``displacement`` mode (position-controlled tendons, as the servos on the rig): the command is
the length of each pair's "+" tendon pulled in from the zero-tension rest state (the servos'
zero), and ccr_model.tendon_servo.TendonServo turns it into tensions at every plant step from
the current state, so the tendon acts as a spring in the loop, not as a sampled one. Under the
zero-order hold the command is piecewise constant. With servo motion (``servo_motion``) the
tendon is not pulled to the command at once: a servo position follows the command as its goal
like an AX-12A (servo_motion.py, a lag and a speed limit), advanced after every plant step, and
the tendon spring pulls against that position instead of the command.

Commands (``parse_command``): the array the current mode reads (``tension`` or
``displacement``) must hold exactly one finite value per actuated tendon pair; ``names``, when
not empty, must be a permutation of the pair names and gives the order; any other non-empty
array must have the same length. Anything else raises CommandError and changes nothing.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ccr_model.servo_motion import follow
from ccr_model.state import ChainState
from ccr_model.tendon_servo import DEFAULT_BOUND, DEFAULT_DAMPING, DEFAULT_STIFFNESS, TendonServo
from ccr_model.tendons import tendons

MODES: tuple[str, ...] = ("tension", "displacement")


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
                 stiffness: float = DEFAULT_STIFFNESS, damping: float = DEFAULT_DAMPING,
                 rest_displacement: np.ndarray | None = None,
                 servo_motion: tuple[float, float] | None = None) -> None:
        """``servo_motion``: (time constant s, tendon speed limit m/s; 0: none) of the servos
        that wind the tendons in displacement mode; None: ideal servos (at the command at
        once)."""
        self.servo = TendonServo(float(stiffness), float(damping), float(bound))
        self.chain = chain
        self.names: tuple[str, ...] = tuple(chain.tendons[i].name for i in chain.actuated)
        self.m = len(self.names)
        self.bound = self.servo.bound
        self.stiffness = self.servo.stiffness
        self.damping = self.servo.damping
        #: S(q) of the zero-tension rest state: displacement commands are measured from it
        self.S_rest = (np.zeros(self.m) if rest_displacement is None
                       else np.asarray(rest_displacement, dtype=float).copy())
        self.mode = check_mode(mode)
        self.tension_cmd = np.zeros(self.m)
        self.displacement_cmd = np.zeros(self.m)
        self._u = np.zeros(self.m)  # tension-mode output, clipped once per command
        if servo_motion is not None:
            tau, speed = (float(v) for v in servo_motion)
            if not (tau >= 0.0 and speed >= 0.0 and np.isfinite(tau) and np.isfinite(speed)):
                raise ValueError(f"servo motion: expected a time constant and a speed >= 0, "
                                 f"got {servo_motion}")
            servo_motion = (tau, speed)
        self.motion = servo_motion
        #: displacement mode: where each servo has wound its tendon to (the command itself
        #: without servo motion)
        self.servo_position = np.zeros(self.m)

    @property
    def per_step(self) -> bool:
        """True when u depends on the state (displacement mode): evaluate it every step."""
        return self.mode == "displacement"

    def tendon_state(self, q: np.ndarray, qd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """S(q) - S_rest and Sdot = dS/dq qdot of the actuated pairs."""
        t = tendons(self.chain, ChainState(self.chain, q, qd))
        return t.S - self.S_rest, t.dS @ qd

    def hold(self, values: np.ndarray) -> None:
        """Apply a parsed command (values for the current mode) until the next one."""
        values = np.asarray(values, dtype=float)
        if self.mode == "tension":
            self.tension_cmd = values.copy()
            self._u = np.clip(values, -self.bound, self.bound)
        else:
            self.displacement_cmd = values.copy()
            if self.motion is None:
                self.servo_position = self.displacement_cmd

    @property
    def moves_servos(self) -> bool:
        """True when the servos follow the commands over time (displacement mode, motion on)."""
        return self.motion is not None and self.mode == "displacement"

    def advance_servos(self, dt: float) -> None:
        """The servos' positions dt later, toward the held command."""
        if self.moves_servos:
            tau, speed = self.motion  # type: ignore[misc]
            self.servo_position = follow(self.servo_position, self.displacement_cmd, dt, tau,
                                         speed)

    def neutral(self, q: np.ndarray, qd: np.ndarray) -> None:
        """Zero tension: u = 0 in tension mode, S_cmd = S(q) in displacement mode."""
        self.tension_cmd = np.zeros(self.m)
        self._u = np.zeros(self.m)
        self.displacement_cmd = self.tendon_state(q, qd)[0]
        self.servo_position = self.displacement_cmd.copy()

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
            self.servo_position = self.displacement_cmd.copy()

    def tensions(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """The pair tensions u (N) applied at (q, qdot)."""
        if self.mode == "tension":
            return self._u
        S, Sdot = self.tendon_state(q, qd)
        return self.servo.tension(self.servo_position, S, Sdot)

    def saturated(self, u: np.ndarray) -> np.ndarray:
        return np.abs(u) >= self.bound
