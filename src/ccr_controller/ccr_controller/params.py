"""Parameters of ccr_controller_node: the schema (names, defaults, ranges) and the checks that
involve several parameters (no ROS import).

SCHEMA is the only place a default lives (config/controller.yaml lists the same values; a test
keeps them equal); unknown names are refused (a typo must not silently fall back to a default)
and each error names the parameter. Gains given as ROS parameters are flat double arrays:
``gains.lambda`` 1 (times I), 3 (diagonal) or 9 (row-major) entries, ``gains.ks`` 1, n or n^2,
``gains.gamma`` 1, p or p^2; a gain that is not given takes the scenario's default
(gains.default_gains: per scenario and state source). A new parameter is one ``Param`` line in
SCHEMA: its checked value is in ``ControllerParameters.values`` (and in the field of the same
name, if one is added for typed access).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np

from ccr_common.params import Param, ParameterError, Schema
from ccr_model.rig import SERVO_TIME_CONSTANT, TENSION_BOUND
from ccr_model.tendon_servo import DEFAULT_STIFFNESS

from .adaptation import COMPOSITE, Adaptation, AdaptationConfigError
from .gains import SCENARIO_DEFAULTS, GainError, Gains, default_gains, gain_matrix
from .kernel import ADAPTATION_LAWS, TASK_INVERSES
from .law import MODES
from .model_source import MODEL_INTEGRATORS
from .reference import REFERENCE_FRAMES
from .rig_observer import RigObserver

NODE_NAME = "ccr_controller"
STATE_SOURCES = ("plant", "model")
SCENARIOS = ("regulation", "tracking", "trajectory")
#: the model source's schemes (docs/rig_loop.md): the law closed on the model's own
#: midpoint with the measurement as the observer's slow offset and the delay compensated, or the
#: paper's (the measured midpoint held over each period)
SCHEMES = ("two_dof", "paper")
#: s, the model step of the linearly implicit integrator: half the step at which the loop of
#: either scheme's gains turns unstable (the Baumgarte closure's, 8-10 ms: studies/
#: gain_stability.py), ten substeps per 25 Hz period; the explicit integrators take the
#: scenario's step
LINEAR_IMPLICIT_DT = 4e-3
#: the schemes' defaults of the parameters a scheme sets: observer time constant [s] and
#: whether the delay is compensated
SCHEME_DEFAULTS = {
    "two_dof": {"observer.time_constant": 0.5, "delay.compensate": True,
                "task_inverse": "constrained", "tendon_stiffness": DEFAULT_STIFFNESS,
                "shaper.enabled": True, "delay.servo_inverse": False},
    "paper": {"observer.time_constant": 0.0, "delay.compensate": False,
              "task_inverse": "projected", "tendon_stiffness": 0.0, "shaper.enabled": False,
              "delay.servo_inverse": False},
}

#: The node's parameters. A default of None means "not set": a gain then takes the default of
#: the scenario, state source and scheme, model_dt its integrator's, a scheme's setting the
#: scheme's.
SCHEMA = Schema(NODE_NAME, [
    Param("mode", "string", "adaptive", "control law (identical gains)", choices=MODES),
    Param("state_source", "string", "model",
          "model: the rig's scheme (own model, displacements) | plant: sim ground truth",
          choices=STATE_SOURCES),
    Param("scenario", "string", "regulation",
          "regulation | tracking (Section V) | trajectory (trajectory_file)", choices=SCENARIOS),
    Param("trajectory_file", "string", "", "trajectory YAML for scenario trajectory"),
    Param("reference_frame", "string", "equilibrium",
          "equilibrium: the scenario's motion from this model's rest midpoint | paper: absolute",
          choices=REFERENCE_FRAMES),
    Param("system_file", "string", "", "system YAML; '' = ccr_model's config/ccr_two_arm.yaml"),
    Param("gains.lambda", "double_array", None,
          "Lambda, 1/s: 1 (x I3), 3 (diagonal) or 9 (row-major) entries; unset: scenario's"),
    Param("gains.ks", "double_array", None, "K_s: 1 (x I_n), n or n*n entries; unset: scenario's"),
    Param("gains.gamma", "double_array", None,
          "Gamma: 1 (x I_p), p or p*p entries; unset: scenario's"),
    Param("adaptation.law", "string", COMPOSITE.law,
          "adaptive mode's theta_hat_dot: composite (scaled, projected, prediction error) | "
          "paper (eq. 46)", choices=ADAPTATION_LAWS),
    Param("adaptation.kappa", "double", COMPOSITE.kappa,
          "composite law: weight of the normalized prediction-error term", minimum=0.0),
    Param("adaptation.band", "double_array", list(COMPOSITE.band),
          "composite law: theta_hat kept within [low, high] x nominal", size=2),
    Param("adaptation.filter_time", "double", COMPOSITE.filter_time,
          "s, composite law: low-pass of the prediction-error regression", minimum=0.0),
    Param("scheme", "string", "two_dof",
          "model source: two_dof (the law on the model's own midpoint, the measurement through "
          "the observer's offset, the delay compensated; Lambda 10 1/s with the constrained task "
          "inverse) | paper (the measured midpoint held over each period; gains 0.03 x Table II)",
          choices=SCHEMES),
    Param("observer.time_constant", "double", None,
          "s, model source: e uses the model's midpoint plus the measured offset low-passed "
          "with this time constant; 0 = the measured midpoint held (the paper's scheme); "
          "unset: the scheme's (two_dof 0.5, paper 0)", minimum=0.0),
    Param("delay.compensate", "bool", None,
          "model source: send the displacements the model has when the servos will have "
          "reached them (measured delay + servo_lag past the period); unset: the scheme's "
          "(two_dof true, paper false)"),
    Param("delay.servo_lag", "double", SERVO_TIME_CONSTANT,
          "s, model source: how long the servos take to follow a goal, added to the measured "
          "delay (the AX-12A's position loop: about 30 ms)", minimum=0.0),
    Param("delay.servo_inverse", "bool", None,
          "model source, with the compensation: the servos' lag taken by sending the goal that "
          "brings a first-order servo of that lag to the displacement by the period's end, "
          "instead of aiming servo_lag further ahead; unset: the scheme's (false in both)"),
    Param("delay.initial", "double", 0.02,
          "s, model source: the delay from capture to actuation assumed until ccr/"
          "command_applied reports one", minimum=0.0),
    Param("delay.window", "integer", 25,
          "model source: reported delays in the median of the delay estimate", minimum=1),
    Param("task_inverse", "string", None,
          "how qdot_r is made from xdot_r: projected (the paper's P J^+, eq. 37) | constrained "
          "((J P)^+: J qdot_r = xdot_r exactly, Lambda in 1/s); unset: the scheme's with the "
          "model source (two_dof constrained, paper projected), projected with the plant source",
          choices=tuple(TASK_INVERSES)),
    Param("tendon_stiffness", "double", None,
          "N/m, model source: each tendon pair's stiffness between servo and backbone; the "
          "displacements sent add the stretch u / k under the model's tensions (0: "
          f"inextensible); unset: the scheme's (two_dof {DEFAULT_STIFFNESS:g}, the simulated "
          "rig's, paper 0)", minimum=0.0),
    Param("shaper.enabled", "bool", None,
          "model source: shape the displacements sent (a ZVD shaper) not to ring the plant's "
          "own mode with the displacements held; unset: the scheme's (two_dof true, paper "
          "false)"),
    Param("shaper.kind", "string", "zvd",
          "model source: zvd (three impulses over a period of the mode: robust to 20 % off its "
          "frequency) | zv (two, over half a period: a faster start, less robust)",
          choices=("zvd", "zv")),
    Param("shaper.start", "string", "zv",
          "model source: the shaper of the first step from rest (the displacement the first "
          "measurement asks for), the motion after it shaped by shaper.kind: zv (half a "
          "period: the start a ZVD would spend a whole period on, its ringing of a mode off "
          "the model's decayed by the tail) | same (shaper.kind's)", choices=("zv", "same")),
    Param("shaper.frequency", "double", 0.0,
          "Hz, model source: the mode the shaper is for; 0 = the controller's model's own with "
          "the displacements held, at its rest state (ccr_model/held_modes.py)", minimum=0.0),
    Param("shaper.damping_ratio", "double", None,
          "model source: that mode's damping ratio; unset: the model's (with shaper.frequency "
          "0) or 0", minimum=0.0, maximum=0.99),
    Param("tension_bound", "double", TENSION_BOUND, "N, per tendon pair", positive=True),
    Param("model_integrator", "string", "linear_implicit",
          "model source: linear_implicit (the law's velocity feedback at the new velocity, "
          "stable to 8 ms) | semi_implicit | euler (the paper's)", choices=MODEL_INTEGRATORS),
    Param("model_dt", "double", None,
          f"s, model substep (state_source model); unset: {LINEAR_IMPLICIT_DT:g} s for "
          "linear_implicit, the scenario's dt for the explicit integrators", positive=True),
    Param("measurement_period", "double", 0.04,
          "s, midpoint period the model integrates per sample", positive=True),
    Param("max_period", "double", 0.2,
          "s, a longer gap restarts the model clock instead of integrating it", positive=True),
    Param("midpoint_timeout", "double", 0.25,
          "s (wall clock) without a midpoint: hold the last command, WARN", positive=True),
    Param("watchdog_rate", "double", 10.0, "Hz: diagnostics, held commands while stale",
          positive=True),
    Param("sync_midpoint", "bool", True,
          "plant source: pair each plant state with the midpoint of its stamp"),
    Param("sync_timeout", "double", 0.05, "s (wall clock) to wait for that midpoint",
          minimum=0.0),
    Param("midpoint_from_state", "bool", False,
          "plant source: the plant state's own midpoint (perfect sensing) instead of the "
          "midpoint topic"),
    Param("true_inertia_scale", "double", 0.0,
          "> 0 (simulation): V computed with theta = scale x nominal", minimum=0.0),
    Param("frame_id", "string", "world", "frame of the published messages"),
])
DEFAULTS = SCHEMA.defaults()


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
    #: every schema parameter by name, checked (model_dt filled in); a parameter without a
    #: field of its own is read from here
    values: Mapping[str, Any] = field(default_factory=dict)

    @property
    def gain_scenario(self) -> str:
        return "tracking" if self.scenario == "tracking" else "regulation"

    @property
    def adaptation(self) -> Adaptation:
        """The adaptation law's settings (checked in validate)."""
        v = self.values
        return Adaptation(law=v["adaptation.law"], band=tuple(v["adaptation.band"]),
                          kappa=v["adaptation.kappa"], filter_time=v["adaptation.filter_time"])

    @property
    def scheme(self) -> str:
        return str(self.values["scheme"])

    @property
    def observer(self) -> RigObserver:
        """The model source's observer settings (rig_observer.py)."""
        v = self.values
        return RigObserver(time_constant=v["observer.time_constant"])

    @property
    def compensate_delay(self) -> bool:
        return bool(self.values["delay.compensate"])

    def gains(self, n: int, n_theta: int) -> Gains:
        """The gains at the model's sizes; ParameterError names the gain parameter."""
        d = default_gains(self.gain_scenario, self.state_source, self.scheme)
        values = {"lambda": d.Lambda, "ks": d.Ks, "gamma": d.gamma(self.adaptation.law),
                  **self.gain_values}
        try:
            return Gains(gain_matrix(values["lambda"], 3, "lambda"),
                         gain_matrix(values["ks"], n, "ks"),
                         gain_matrix(values["gamma"], n_theta, "gamma"))
        except GainError as exc:
            raise ParameterError(f"gains.{exc.gain}", exc.detail) from None


def validate(given: Mapping[str, Any]) -> ControllerParameters:
    """Check the parameters given (name -> value) and fill in the defaults."""
    v = SCHEMA.validate(given)
    if v["scenario"] == "trajectory":
        if not v["trajectory_file"]:
            raise ParameterError("trajectory_file", "required with scenario 'trajectory'")
        if not Path(v["trajectory_file"]).is_file():
            raise ParameterError("trajectory_file", f"no such file {v['trajectory_file']!r}")
    if v["system_file"] and not Path(v["system_file"]).is_file():
        raise ParameterError("system_file", f"no such file {v['system_file']!r}")
    gain_values = {}
    for key in ("lambda", "ks", "gamma"):
        given_gain = v.pop(f"gains.{key}")
        if given_gain is not None:
            gain_values[key] = np.array(given_gain)
    if v["model_dt"] is None:
        scen = "tracking" if v["scenario"] == "tracking" else "regulation"
        v["model_dt"] = (LINEAR_IMPLICIT_DT if v["model_integrator"] == "linear_implicit"
                         else SCENARIO_DEFAULTS[scen].dt)
    if v["state_source"] == "plant" and v["task_inverse"] is None:
        v["task_inverse"] = "projected"  # the scheme is the model source's
    for key, value in SCHEME_DEFAULTS[v["scheme"]].items():
        if v[key] is None:
            v[key] = value
    own = {f.name for f in fields(ControllerParameters)}
    params = ControllerParameters(gain_values=gain_values, values=dict(v),
                                  **{k: x for k, x in v.items() if k in own})
    try:
        params.adaptation.check()
    except AdaptationConfigError as exc:
        raise ParameterError("adaptation.band", str(exc)) from None
    if params.max_period < params.measurement_period:
        raise ParameterError("max_period", f"must be at least measurement_period "
                             f"({params.measurement_period}), got {params.max_period}")
    if params.model_dt > params.measurement_period:
        raise ParameterError("model_dt", f"must not exceed measurement_period "
                             f"({params.measurement_period}), got {params.model_dt}")
    return params
