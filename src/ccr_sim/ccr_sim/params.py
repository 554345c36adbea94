"""The parameters of ``ccr_sim_node``: the schema (the one home of every default and
description), and ``SimParams``, the validated set, with the checks that involve several
parameters; every error names its key.

``config/sim.yaml`` is written from the schema (`make params`); the marker layout is
ccr_model's marker-set file (``marker_set_file``). No ROS here.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ccr_common.params import Param, ParameterError, Schema
from ccr_model.config import default_system_path
from ccr_model.marker_set import MarkerSet, default_marker_set_path, load_marker_set
from ccr_model.paths import package_config_file
from ccr_model.plant import INTEGRATORS
from ccr_model.rig import BAUMGARTE_TIME, SERVO_SPEED, SERVO_TIME_CONSTANT

from .actuation import DEFAULT_BOUND, DEFAULT_DAMPING, DEFAULT_STIFFNESS, MODES
from .servo_coupling import ServoCoupling
from .stamp_clock import STAMP_CLOCKS

TIMING_MODES: tuple[str, ...] = ("realtime", "lockstep")
#: what sets the tendons: the controller's commands, or the servos' shafts (servo_coupling.py)
ACTUATION_SOURCES: tuple[str, ...] = ("command", "servo_states")
#: equilibrium: rest point of the true plant (inertia_scale x nominal); nominal_equilibrium:
#: ccr_model's zero-tension equilibrium (nominal gravity), the start of ccr-simulate
START_STATES: tuple[str, ...] = ("equilibrium", "nominal_equilibrium")
NODE_NAME = "ccr_sim"

SCHEMA = Schema(NODE_NAME, [
    # --- plant
    Param("system_file", "string", "", "system YAML; '' = ccr_model's config/ccr_two_arm.yaml"),
    Param("inertia_scale", "double", 0.7,
          "true screw inertia = scale x nominal (mass and gravity)", positive=True),
    Param("start_state", "string", "equilibrium",
          "equilibrium: the true plant's rest point | nominal_equilibrium: ccr_model's (as "
          "ccr-simulate starts)",
          choices=START_STATES),
    Param("dt", "double", 3.5e-4, "s, integration step (the paper's)", minimum=1e-6,
          maximum=0.05),
    Param("integrator", "string", "semi_implicit", "plant integrator (euler: the paper's)",
          choices=INTEGRATORS),
    Param("baumgarte_time", "double", BAUMGARTE_TIME, "s, loop-closure stabilisation time constant",
          positive=True),
    # --- actuation
    Param("actuation_mode", "string", "tension",
          "tension (force-driven) | displacement (position-controlled)", choices=MODES,
          dynamic=True),
    Param("tension_bound", "double", DEFAULT_BOUND,
          "N, |u| is clipped to this in both modes (Table I)", positive=True),
    Param("tendon_stiffness", "double", DEFAULT_STIFFNESS,
          "N/m, k of displacement mode's tendon: u = k (S_cmd - S) - c Sdot", positive=True),
    Param("tendon_damping", "double", DEFAULT_DAMPING, "N s/m, c of that tendon",
          minimum=0.0),
    Param("actuation_source", "string", "command",
          "command: /ccr/tendon_command | servo_states: the servos' shaft angles on "
          "/ccr/servo_states (servo_coupling.py; displacement mode)", choices=ACTUATION_SOURCES),
    Param("servo_joints", "string_array", ["id_1", "id_2", "id_3"],
          "servo_states: the servo joint winding each actuated pair, in the plant's order"),
    Param("servo_directions", "integer_array", [1, 1, 1],
          "servo_states: +1: a rising angle pulls the pair's '+' tendon in", minimum=-1,
          maximum=1),
    Param("servo_zero_angles", "double_array", [0.0, 0.0, 0.0],
          "servo_states: rad, shaft angle at zero tendon displacement"),
    Param("servo_shaft_diameter", "double", 0.01,
          "servo_states and servo_motion: m, of the tendon shafts", positive=True),
    Param("servo_motion", "bool", False,
          "displacement mode, command source: each tendon follows its command like an AX-12A "
          "(a lag of servo_time_constant, the speed limit servo_speed; servo_motion.py); "
          "false: at the command at once (ideal servos)"),
    Param("servo_time_constant", "double", SERVO_TIME_CONSTANT,
          "servo_motion: s, first-order lag of the servos' position loop (the bus emulator's)",
          minimum=0.0, maximum=1.0),
    Param("servo_speed", "double", SERVO_SPEED,
          "servo_motion: rad/s of the shaft, the speed limit (AX-12A at Moving Speed 300: "
          "300 x 0.111 rpm); tendon speed = this x servo_shaft_diameter / 2; 0 = no limit",
          minimum=0.0),
    # --- timing
    Param("timing_mode", "string", "realtime",
          "realtime (wall-clock paced) | lockstep (deterministic)", choices=TIMING_MODES),
    Param("start_paused", "bool", False,
          "true: wait for ~/pause false (e.g. until every node of the graph is up)"),
    Param("stamp_clock", "string", "sim",
          "clock of every published stamp (markers, plant state, shape, diagnostics, "
          "command_applied): sim = sim time | system = the system time of that plant instant "
          "(realtime; nodes without use_sim_time); /clock always carries sim time",
          choices=STAMP_CLOCKS),
    Param("real_time_factor", "double", 1.0, "realtime: sim seconds per wall second",
          positive=True),
    Param("control_period", "double", 0.0035, "s, lockstep period (a multiple of dt)",
          positive=True),
    Param("plant_state_rate", "double", 100.0, "Hz (lockstep: once per control period)",
          positive=True),
    Param("marker_rate", "double", 25.0, "Hz, as the rig's Vicon", positive=True),
    Param("publish_midpoint", "bool", False, "perfect sensing: true midpoint on /ccr/midpoint"),
    Param("midpoint_rate", "double", 100.0, "Hz (lockstep: once per control period)",
          positive=True),
    Param("clock_rate", "double", 1000.0, "Hz of sim time, /clock", positive=True),
    Param("shape_rate", "double", 10.0, "Hz of sim time, backbone curves on /ccr/shape; 0 = off",
          minimum=0.0),
    Param("shape_in_lockstep", "bool", False,
          "lockstep: publish /ccr/shape too (off: a lockstep run is a batch job)"),
    # --- simulated Vicon
    Param("marker_noise_mm", "double", 0.5, "mm, standard deviation per axis", minimum=0.0),
    Param("marker_occlusion_probability", "double", 0.01, "per marker and frame",
          minimum=0.0, maximum=1.0, dynamic=True),
    Param("occluded_markers", "string", "",
          "comma-separated marker names occluded in every frame ('' = none; fault rehearsals)",
          dynamic=True),
    Param("seed", "integer", 0, "of the marker noise and occlusion generator (and, its own "
          "stream, of the capture jitter)", minimum=0),
    Param("world_to_vicon", "double_array", [0.0] * 6,
          "pose of the world in the Vicon frame: x y z (m), roll pitch yaw (rad)", size=6),
    Param("marker_set_file", "string", "",
          "tip templates + base markers; '' = ccr_model's config/ccr_two_arm_markers.yaml"),
    Param("frame_number_start", "integer", 0, "first Vicon frame number", minimum=0),
    Param("capture_latency", "double", 0.0,
          "s, mean delay from a marker frame's capture (its stamp) to its publication, as "
          "Vicon's processing (capture_delay.py)", minimum=0.0, maximum=1.0),
    Param("capture_jitter", "double", 0.0,
          "s, standard deviation of that delay, frame to frame (seeded by seed; frames keep "
          "their order)", minimum=0.0, maximum=1.0),
    # --- wall-clock pacing and diagnostics
    Param("diagnostics_period", "double", 1.0, "s of wall time between /diagnostics",
          positive=True),
    Param("overrun_tolerance", "double", 0.005, "s behind schedule that counts as an overrun",
          positive=True),
    Param("max_lag", "double", 0.25,
          "s behind schedule before the schedule slips (that sim time is lost)",
          positive=True),
    Param("max_chunk", "double", 0.02, "s of sim time stepped per lock hold, at most",
          positive=True),
    Param("lockstep_resend_period", "double", 0.5,
          "s of wall time waiting before the boundary is re-sent", positive=True),
])
DEFAULTS = SCHEMA.defaults()


@dataclass(frozen=True)
class SimParams:
    system_file: str
    inertia_scale: float
    start_state: str
    dt: float
    integrator: str
    baumgarte_time: float
    actuation_mode: str
    tension_bound: float
    tendon_stiffness: float
    tendon_damping: float
    actuation_source: str
    servo_joints: tuple[str, ...]
    servo_directions: tuple[int, ...]
    servo_zero_angles: tuple[float, ...]
    servo_shaft_diameter: float
    servo_motion: bool
    servo_time_constant: float
    servo_speed: float
    timing_mode: str
    start_paused: bool
    stamp_clock: str
    real_time_factor: float
    control_period: float
    plant_state_rate: float
    marker_rate: float
    publish_midpoint: bool
    midpoint_rate: float
    clock_rate: float
    shape_rate: float
    shape_in_lockstep: bool
    marker_noise_mm: float
    marker_occlusion_probability: float
    occluded_markers: str
    seed: int
    world_to_vicon: tuple[float, ...]
    marker_set_file: str
    marker_set: MarkerSet
    frame_number_start: int
    capture_latency: float
    capture_jitter: float
    diagnostics_period: float
    overrun_tolerance: float
    max_lag: float
    max_chunk: float
    lockstep_resend_period: float

    @property
    def servo_coupling(self) -> ServoCoupling:
        return ServoCoupling(self.servo_joints, self.servo_directions, self.servo_zero_angles,
                             self.servo_shaft_diameter)

    @property
    def servo_motion_model(self) -> tuple[float, float] | None:
        """(time constant s, tendon speed limit m/s) of the servos, None: ideal servos."""
        if not self.servo_motion:
            return None
        return self.servo_time_constant, self.servo_speed * self.servo_shaft_diameter / 2.0

    @property
    def dt_ns(self) -> int:
        return round(self.dt * 1e9)

    @property
    def period_steps(self) -> int:
        """Steps per lockstep control period (validated to be an integer in lockstep)."""
        return max(1, round(self.control_period * 1e9 / self.dt_ns))

    @property
    def system_path(self) -> Path:
        return Path(self.system_file) if self.system_file else default_system_path()

    @property
    def publishes_shape(self) -> bool:
        """True when /ccr/shape is published: a rate, and realtime or shape_in_lockstep."""
        return self.shape_rate > 0.0 and (self.timing_mode != "lockstep"
                                          or self.shape_in_lockstep)

    @property
    def marker_set_path(self) -> Path:
        return Path(self.marker_set_file) if self.marker_set_file else default_marker_set_path()

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any]) -> SimParams:
        """Validate parameters given over the defaults; unknown keys are an error."""
        d = SCHEMA.validate(values)
        dt_ns = round(d["dt"] * 1e9)
        ratio = d["control_period"] * 1e9 / dt_ns
        if d["timing_mode"] == "lockstep" and (round(ratio) < 1
                                               or abs(ratio - round(ratio)) > 1e-6):
            raise ParameterError("control_period", f"expected an integer multiple of dt = "
                                 f"{d['dt']} (lockstep), got {d['control_period']!r}")
        if d["stamp_clock"] == "system" and d["timing_mode"] != "realtime":
            raise ParameterError("stamp_clock", "system stamps follow the wall-clock pacing: "
                                 f"needs timing_mode realtime, got {d['timing_mode']!r}")
        try:
            marker_set = load_marker_set(d["marker_set_file"] or None)
        except ValueError as exc:  # the marker set's own error names its file and key
            raise ParameterError("marker_set_file", str(exc)) from None
        d["world_to_vicon"] = tuple(d["world_to_vicon"])
        unknown = sorted(set(occluded_names(d["occluded_markers"])) - set(marker_set.names))
        if unknown:
            raise ParameterError("occluded_markers", f"unknown markers {unknown} (markers: "
                                 f"{list(marker_set.names)})")
        for key in ("servo_joints", "servo_directions", "servo_zero_angles"):
            d[key] = tuple(d[key])
        if d["actuation_source"] == "servo_states":
            if d["actuation_mode"] != "displacement":
                raise ParameterError("actuation_source", "servo_states winds the tendons by "
                                     "the servos' angles: needs actuation_mode displacement, "
                                     f"got {d['actuation_mode']!r}")
            if d["timing_mode"] != "realtime":
                raise ParameterError("actuation_source", "servo_states: the servos run on "
                                     "the wall clock, needs timing_mode realtime")
            if d["servo_motion"]:
                raise ParameterError("servo_motion", "servo_states: the shaft angles are the "
                                     "servos' own motion already; set servo_motion false")
        try:
            ServoCoupling(d["servo_joints"], d["servo_directions"], d["servo_zero_angles"],
                          d["servo_shaft_diameter"])
        except ValueError as exc:
            key = str(exc).partition(":")[0]
            raise ParameterError(key, str(exc).partition(": ")[2]) from None
        return cls(marker_set=marker_set, **d)


def occluded_names(text: str) -> tuple[str, ...]:
    """The marker names of an ``occluded_markers`` value."""
    return tuple(n.strip() for n in text.split(",") if n.strip())


def default_param_file() -> Path:
    """config/sim.yaml next to the package (source tree) or in its install share directory."""
    return package_config_file(__file__, "ccr_sim", "sim.yaml")
