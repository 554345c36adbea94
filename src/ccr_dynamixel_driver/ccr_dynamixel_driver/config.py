"""The driver's parameters: their schema (the one home of each default) and DriverConfig, the
checked values with the displacement <-> ticks mapping of the rig as built.

Tendon displacement S (m, positive = tendon shortened/pulled by this servo's pair) becomes a
motor angle theta = S / (shaft_diameter / 2) (docs/hardware.md: motor angle = S / shaft
radius), then goal ticks = zero_ticks + direction * theta / RAD_PER_TICK (0..1023 over 300
degrees), rounded and clamped to [min_ticks, max_ticks] (a clamp is flagged).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

from ccr_common.params import Param, ParameterError, Schema, load_param_file
from ccr_dynamixel_driver import protocol as p

#: Baud rates both the AX-12A and the SDK's PortHandler accept.
SUPPORTED_BAUD_RATES = (9600, 19200, 57600, 115200, 500000, 1000000)

NODE_NAME = "ccr_dynamixel_driver"

#: The driver's parameters (config/driver.yaml is written from it by `make params`). Every
#: list is parallel to ``ids``; the rig-specific ones are required in a mapping
#: given to DriverConfig.from_mapping (the node always has the defaults).
SCHEMA = Schema(NODE_NAME, [
    Param("port", "string", "/dev/ttyUSB0", "serial adapter (or the emulator's printed path)",
          required=True),
    Param("baud_rate", "integer", 1000000,
          f"bit/s, one of {list(SUPPORTED_BAUD_RATES)} (AX-12A factory default 1000000)"),
    Param("ids", "integer_array", [1, 2, 3], "servo ids, one per actuated tendon pair",
          minimum=0, maximum=p.MAX_SERVO_ID, required=True),
    Param("tendons", "string_array", ["u1", "u2", "u3"],
          "TendonCommand names, same order as ids", required=True),
    Param("directions", "integer_array", [1, 1, 1],
          "+1: pulling the '+' tendon in raises the ticks; -1: lowers them",
          minimum=-1, maximum=1, required=True),
    Param("zero_ticks", "integer_array", [512, 512, 512],
          "servo position at zero tendon displacement", minimum=0, maximum=p.TICKS_MAX,
          required=True),
    Param("min_ticks", "integer_array", [212, 212, 212], "also written as CW Angle Limit",
          minimum=0, maximum=p.TICKS_MAX, required=True),
    Param("max_ticks", "integer_array", [812, 812, 812], "also written as CCW Angle Limit",
          minimum=0, maximum=p.TICKS_MAX, required=True),
    Param("shaft_diameter", "double", 0.01, "m, of the tendon shaft (placeholder until "
          "measured on the rig)", required=True),
    Param("rate", "double", 25.0, "Hz, command/feedback cycles (the paper's actuation rate)",
          positive=True, maximum=1000.0),
    Param("command_timeout", "double", 0.25, "s; an older command holds position",
          positive=True),
    Param("torque_off_timeout", "double", 2.0,
          "s without a fresh command (after a first one) before torque goes off on every "
          "servo; above command_timeout", positive=True),
    Param("resume_ramp_time", "double", 1.0,
          "s over which the goals move from where the servos held to the commands, after a "
          "reconnect or a torque release (the controller ran on meanwhile: no jump)",
          minimum=0.0),
    Param("moving_speed", "integer", 300,
          "0.111 rpm units (300: about 3.5 rad/s); 0 = no speed limit", minimum=0,
          maximum=1023),
    Param("torque_limit", "integer", 512, "0.1 % units of max torque", minimum=1,
          maximum=1023),
    Param("return_delay", "integer", 0, "2 us units", minimum=0, maximum=254),
    Param("check_stamp_age", "bool", True,
          "refuse a command stamped more than command_timeout before or after the driver's "
          "clock (the stamps must be on that clock: system time on the rig and in the "
          "rehearsal graph); the stamps' order is checked either way"),
])
DEFAULT_PARAMETERS: dict[str, Any] = SCHEMA.defaults()

#: a driver parameter is missing or invalid; ``key`` names it
ConfigError = ParameterError


@dataclass(frozen=True)
class DriverConfig:
    """Parameters of the driver node; names are exactly the ROS parameter names."""

    port: str
    ids: tuple[int, ...]
    tendons: tuple[str, ...]
    directions: tuple[int, ...]
    zero_ticks: tuple[int, ...]
    min_ticks: tuple[int, ...]
    max_ticks: tuple[int, ...]
    shaft_diameter: float
    baud_rate: int
    rate: float
    command_timeout: float
    torque_off_timeout: float
    resume_ramp_time: float
    moving_speed: int
    torque_limit: int
    return_delay: int
    check_stamp_age: bool

    @classmethod
    def names(cls) -> tuple[str, ...]:
        return tuple(f.name for f in fields(cls))

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any]) -> DriverConfig:
        """Validate raw parameter values; ConfigError names the first bad key."""
        v = SCHEMA.validate(values)
        if not v["port"]:
            raise ConfigError("port", f"must be a non-empty string, got {v['port']!r}")
        if v["baud_rate"] not in SUPPORTED_BAUD_RATES:
            raise ConfigError("baud_rate", f"{v['baud_rate']} not one of {SUPPORTED_BAUD_RATES}")
        ids = tuple(v["ids"])
        if not ids:
            raise ConfigError("ids", "needs at least one servo id")
        if len(set(ids)) != len(ids):
            raise ConfigError("ids", f"duplicate ids in {list(ids)}")
        n = len(ids)
        tendons = tuple(v["tendons"])
        if not all(tendons):
            raise ConfigError("tendons", f"must be a list of non-empty names, got {v['tendons']!r}")
        _same_length("tendons", tendons, n)
        if len(set(tendons)) != n:
            raise ConfigError("tendons", f"duplicate names in {list(tendons)}")
        directions = tuple(v["directions"])
        _same_length("directions", directions, n)
        if any(d not in (-1, 1) for d in directions):
            raise ConfigError("directions", f"each must be +1 or -1, got {list(directions)}")
        lists = {}
        for key in ("zero_ticks", "min_ticks", "max_ticks"):
            lists[key] = tuple(v[key])
            _same_length(key, lists[key], n)
        for k in range(n):
            lo, zero, hi = (lists[key][k] for key in ("min_ticks", "zero_ticks", "max_ticks"))
            if not lo < hi:
                raise ConfigError("min_ticks", f"servo {ids[k]}: min_ticks {lo} must be below "
                                  f"max_ticks {hi}")
            if not lo <= zero <= hi:
                raise ConfigError("zero_ticks", f"servo {ids[k]}: zero_ticks {zero} outside "
                                  f"[{lo}, {hi}]")
        if not v["torque_off_timeout"] > v["command_timeout"]:
            raise ConfigError("torque_off_timeout", f"{v['torque_off_timeout']} s must be above "
                              f"command_timeout {v['command_timeout']} s (hold first)")
        if not 0.0 < v["shaft_diameter"] < 1.0:
            raise ConfigError("shaft_diameter",
                              f"{v['shaft_diameter']} m is not a plausible diameter")
        return cls(**{**v, "ids": ids, "tendons": tendons, "directions": directions, **lists})

    @property
    def shaft_radius(self) -> float:
        return self.shaft_diameter / 2.0

    def goal_ticks(self, index: int, displacement: float) -> tuple[int, bool]:
        """(clamped goal ticks, clamped?) for a tendon displacement S in metres."""
        angle = displacement / self.shaft_radius
        raw = self.zero_ticks[index] + self.directions[index] * p.rad_to_ticks(angle)
        lo, hi = self.min_ticks[index], self.max_ticks[index]
        ticks = round(raw)
        if ticks < lo:
            return lo, True
        if ticks > hi:
            return hi, True
        return ticks, False

    def clamp(self, index: int, ticks: int) -> int:
        """ticks within [min_ticks, max_ticks] of servo ``index``."""
        return min(max(ticks, self.min_ticks[index]), self.max_ticks[index])

    def angle_of(self, index: int, ticks: float) -> float:
        """Motor angle (rad) from zero in the tendon's sign convention: S = angle * radius."""
        return self.directions[index] * p.ticks_to_rad(ticks - self.zero_ticks[index])

    def displacement_of(self, index: int, ticks: float) -> float:
        """Tendon displacement S (m) that goal ticks stand for: the inverse of goal_ticks
        (up to its rounding and clamp)."""
        return self.angle_of(index, ticks) * self.shaft_radius


def _same_length(key: str, value: Sequence[Any], n: int) -> None:
    if len(value) != n:
        raise ConfigError(key, f"has {len(value)} entries, expected {n} (one per id)")


def load_parameters(path: str | Path) -> dict[str, Any]:
    """What a ROS parameter file gives the driver node."""
    return load_param_file(path, NODE_NAME)


def load_config(path: str | Path, **overrides: Any) -> DriverConfig:
    values = load_parameters(path)
    values.update(overrides)
    return DriverConfig.from_mapping(values)
