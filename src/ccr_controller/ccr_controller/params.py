"""Parameters of ccr_controller_node: names, defaults and validation (no ROS import).

The node reads every parameter given in its params file (config/controller.yaml), rejects
unknown names (a typo must not silently fall back to a default) and validates the rest here;
each error names the parameter. Gains given as ROS parameters are flat double arrays:
``gains.lambda`` 1 (times I), 3 (diagonal) or 9 (row-major) entries, ``gains.ks`` 1, n or n^2,
``gains.gamma`` 1, p or p^2; a gain that is not given takes the scenario's default
(gains.default_gains: per scenario and state source).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .gains import SCENARIO_DEFAULTS, GainError, Gains, default_gains, gain_matrix
from .law import MODES
from .reference import REFERENCE_FRAMES

STATE_SOURCES = ("plant", "model")
SCENARIOS = ("regulation", "tracking", "trajectory")

#: name -> default; None means "not set" (gains: the scenario's default).
DEFAULTS: dict[str, Any] = {
    "mode": "adaptive",
    "state_source": "model",
    "scenario": "regulation",
    "trajectory_file": "",
    "reference_frame": "equilibrium",
    "system_file": "",
    "gains.lambda": None,
    "gains.ks": None,
    "gains.gamma": None,
    "tension_bound": 20.0,
    "model_dt": None,  # None: the scenario's dt
    "measurement_period": 0.04,
    "max_period": 0.2,
    "midpoint_timeout": 0.25,
    "watchdog_rate": 10.0,
    "sync_midpoint": True,
    "sync_timeout": 0.05,
    "true_inertia_scale": 0.0,
    "frame_id": "world",
}

#: parameters every ROS node has; accepted and left to rclpy
ROS_BUILTIN = frozenset({"use_sim_time", "start_type_description_service"})


class ParameterError(ValueError):
    """A node parameter is invalid; the message names it."""


@dataclass(frozen=True)
class ControllerParameters:
    mode: str
    state_source: str
    scenario: str
    trajectory_file: str
    reference_frame: str
    system_file: str
    gain_values: dict[str, Any]  # raw gains given (lambda / ks / gamma), checked in gains()
    tension_bound: float
    model_dt: float
    measurement_period: float
    max_period: float
    midpoint_timeout: float
    watchdog_rate: float
    sync_midpoint: bool
    sync_timeout: float
    true_inertia_scale: float
    frame_id: str

    @property
    def gain_scenario(self) -> str:
        return "tracking" if self.scenario == "tracking" else "regulation"

    def gains(self, n: int, n_theta: int) -> Gains:
        """The gains at the model's sizes; ParameterError names the gain parameter."""
        d = default_gains(self.gain_scenario, self.state_source)
        values = {"lambda": d.Lambda, "ks": d.Ks, "gamma": d.Gamma, **self.gain_values}
        try:
            return Gains(gain_matrix(values["lambda"], 3, "lambda"),
                         gain_matrix(values["ks"], n, "ks"),
                         gain_matrix(values["gamma"], n_theta, "gamma"))
        except GainError as exc:
            raise ParameterError(f"parameter 'gains.{exc.gain}': {exc.detail}") from None


def _choice(values: dict[str, Any], name: str, options: tuple[str, ...]) -> str:
    v = values[name]
    if not isinstance(v, str) or v not in options:
        raise ParameterError(f"parameter '{name}': expected one of {list(options)}, got {v!r}")
    return v


def _number(values: dict[str, Any], name: str, positive: bool = True,
            allow_zero: bool = False) -> float:
    v = values[name]
    if isinstance(v, bool) or not isinstance(v, int | float):
        raise ParameterError(f"parameter '{name}': expected a number, got {v!r}")
    x = float(v)
    if not math.isfinite(x):
        raise ParameterError(f"parameter '{name}': expected a finite number, got {v!r}")
    if positive and not (x > 0.0 or (allow_zero and x == 0.0)):
        what = "a non-negative" if allow_zero else "a positive"
        raise ParameterError(f"parameter '{name}': expected {what} number, got {v!r}")
    return x


def _string(values: dict[str, Any], name: str) -> str:
    v = values[name]
    if not isinstance(v, str):
        raise ParameterError(f"parameter '{name}': expected a string, got {v!r}")
    return v


def _gain_value(values: dict[str, Any], name: str) -> Any:
    v = values[name]
    if isinstance(v, bool) or isinstance(v, str):
        raise ParameterError(f"parameter '{name}': expected a number or a list of numbers, "
                             f"got {v!r}")
    if isinstance(v, int | float):
        return float(v)
    try:
        arr = np.array(list(v), dtype=float)
    except (TypeError, ValueError):
        raise ParameterError(f"parameter '{name}': expected a number or a list of numbers, "
                             f"got {v!r}") from None
    if arr.size == 0:
        raise ParameterError(f"parameter '{name}': expected at least one number")
    return arr


def validate(given: dict[str, Any]) -> ControllerParameters:
    """Check the parameters given (name -> value) and fill in the defaults."""
    unknown = sorted(set(given) - set(DEFAULTS) - ROS_BUILTIN)
    if unknown:
        raise ParameterError(f"parameter '{unknown[0]}': unknown parameter (known: "
                             f"{sorted(DEFAULTS)})")
    values = {**DEFAULTS, **{k: v for k, v in given.items() if k in DEFAULTS}}
    mode = _choice(values, "mode", MODES)
    source = _choice(values, "state_source", STATE_SOURCES)
    scenario = _choice(values, "scenario", SCENARIOS)
    frame = _choice(values, "reference_frame", REFERENCE_FRAMES)
    trajectory = _string(values, "trajectory_file")
    if scenario == "trajectory":
        if not trajectory:
            raise ParameterError("parameter 'trajectory_file': required with scenario "
                                 "'trajectory'")
        if not Path(trajectory).is_file():
            raise ParameterError(f"parameter 'trajectory_file': no such file {trajectory!r}")
    system = _string(values, "system_file")
    if system and not Path(system).is_file():
        raise ParameterError(f"parameter 'system_file': no such file {system!r}")
    gain_values = {}
    for key in ("lambda", "ks", "gamma"):
        if values[f"gains.{key}"] is not None:
            gain_values[key] = _gain_value(values, f"gains.{key}")
    scen = "tracking" if scenario == "tracking" else "regulation"
    if values["model_dt"] is None:
        values["model_dt"] = SCENARIO_DEFAULTS[scen].dt
    sync = values["sync_midpoint"]
    if not isinstance(sync, bool):
        raise ParameterError(f"parameter 'sync_midpoint': expected true or false, got {sync!r}")
    params = ControllerParameters(
        mode=mode, state_source=source, scenario=scenario, trajectory_file=trajectory,
        reference_frame=frame, system_file=system, gain_values=gain_values,
        tension_bound=_number(values, "tension_bound"),
        model_dt=_number(values, "model_dt"),
        measurement_period=_number(values, "measurement_period"),
        max_period=_number(values, "max_period"),
        midpoint_timeout=_number(values, "midpoint_timeout"),
        watchdog_rate=_number(values, "watchdog_rate"),
        sync_midpoint=sync,
        sync_timeout=_number(values, "sync_timeout", allow_zero=True),
        true_inertia_scale=_number(values, "true_inertia_scale", allow_zero=True),
        frame_id=_string(values, "frame_id"),
    )
    if params.max_period < params.measurement_period:
        raise ParameterError(f"parameter 'max_period': must be at least measurement_period "
                             f"({params.measurement_period}), got {params.max_period}")
    if params.model_dt > params.measurement_period:
        raise ParameterError(f"parameter 'model_dt': must not exceed measurement_period "
                             f"({params.measurement_period}), got {params.model_dt}")
    return params
