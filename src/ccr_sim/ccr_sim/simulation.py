"""The simulated plant without ROS: parameters, stepping, output schedule, lockstep, pacing.

The node (node.py) is a shell around the classes here:

- ``SimParams``: every parameter of ``config/sim.yaml``, validated, errors naming the key.
- ``Simulation``: the closed chain integrated with its true parameters (inertia scaled by
  ``inertia_scale``, docs/rig_geometry.md) from the zero-tension equilibrium of that true plant
  (``start_state: nominal_equilibrium`` starts from ccr_model's nominal one instead, as
  ccr-simulate does; 0.1 mm apart on the rig), with the tendon command held between commands
  (actuation.py). Time is an integer step count
  k; the sim time of step k is exactly k * dt_ns nanoseconds, so stamps never drift.
- ``Schedule``: which outputs fall due at which step. An output of rate f is due at the first
  step at or after each sample instant j / f (j = 0, 1, ...), stamped with that step's exact
  time; when 1 / (f dt) is an integer the samples are exactly periodic.
- ``LockstepGate``: the matching rule of lockstep mode (below).
- ``Pacer`` and ``RtfMeter``: wall-clock pacing and the real-time factor of realtime mode.

Lockstep (deterministic) mode. The control period Tc is an integer multiple N of dt. At each
period boundary t_k = k Tc the simulator publishes the plant state and (with
``publish_midpoint``) the midpoint, both stamped t_k; markers and /clock fall due on their own
rates (``marker_rate``, ``clock_rate``) as in realtime mode. It then waits. The command for
period k is the first tendon command whose ``header.stamp`` equals t_k exactly (nanoseconds): a
controller answers the state stamped t_k with a command carrying the state's stamp. Commands
stamped before t_k are stale and ignored; later stamps cannot be right and are ignored too; a
second command for t_k is ignored (the first one wins). A matching command that fails validation
still ends the wait, and the period runs with the last valid command (so a bad command cannot
stall the run). Then N steps run under the zero-order hold, and the next boundary is published.
Nothing depends on wall time, so a run is the same message for message, run to run (a
re-publication while waiting, for late joiners, repeats the boundary's messages unchanged).
Pause holds the run at a boundary. Reset replaces the state and re-sends the boundary's
messages with the same stamp and the reset state; a command already matched for that stamp stays
matched.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ccr_common.params import Param, ParameterError, Schema
from ccr_model import se3
from ccr_model.chain import ClosedChain
from ccr_model.config import default_system_path, load_system
from ccr_model.marker_set import MarkerSet, default_marker_set_path, load_marker_set
from ccr_model.paths import package_config_file
from ccr_model.plant import INTEGRATORS, SINGLE_STAGE, Plant
from ccr_model.state import ChainState
from ccr_model.statics import Equilibrium, solve_equilibrium

from . import outputs, plant_run
from .actuation import (
    DEFAULT_BOUND,
    DEFAULT_DAMPING,
    DEFAULT_STIFFNESS,
    MODES,
    Actuator,
)
from .markers import MarkerConfig, MarkerFrame, MarkerModel
from .servo_coupling import ServoCoupling

TIMING_MODES: tuple[str, ...] = ("realtime", "lockstep")
#: what sets the tendons: the controller's commands, or the servos' shafts (servo_coupling.py)
ACTUATION_SOURCES: tuple[str, ...] = ("command", "servo_states")
#: equilibrium: rest point of the true plant (inertia_scale x nominal); nominal_equilibrium:
#: ccr_model's zero-tension equilibrium (nominal gravity), the start of ccr-simulate
START_STATES: tuple[str, ...] = ("equilibrium", "nominal_equilibrium")
NODE_NAME = "ccr_sim"

#: Parameters of ccr_sim_node (config/sim.yaml lists the same values; a test keeps them equal).
#: The marker layout is ccr_model's marker-set file (marker_set_file).
SCHEMA = Schema(NODE_NAME, [
    # --- plant
    Param("system_file", "string", "", "system YAML; '' = ccr_model's config/ccr_two_arm.yaml"),
    Param("inertia_scale", "double", 0.7, "true screw inertia = scale x nominal",
          positive=True),
    Param("start_state", "string", "equilibrium",
          "equilibrium: the true plant's rest point | nominal_equilibrium: ccr_model's",
          choices=START_STATES),
    Param("dt", "double", 3.5e-4, "s, integration step", minimum=1e-6, maximum=0.05),
    Param("integrator", "string", "semi_implicit", "plant integrator", choices=INTEGRATORS),
    Param("baumgarte_time", "double", 0.01, "s, loop-closure stabilisation time constant",
          positive=True),
    # --- actuation
    Param("actuation_mode", "string", "tension",
          "tension (force-driven) | displacement (position-controlled)", choices=MODES,
          dynamic=True),
    Param("tension_bound", "double", DEFAULT_BOUND, "N, |u| is clipped to this",
          positive=True),
    Param("tendon_stiffness", "double", DEFAULT_STIFFNESS, "N/m, displacement mode",
          positive=True),
    Param("tendon_damping", "double", DEFAULT_DAMPING, "N s/m, displacement mode",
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
    Param("servo_shaft_diameter", "double", 0.01, "servo_states: m, of the tendon shafts",
          positive=True),
    # --- timing
    Param("timing_mode", "string", "realtime",
          "realtime (wall-clock paced) | lockstep (deterministic)", choices=TIMING_MODES),
    Param("start_paused", "bool", False, "true: wait for ~/pause false"),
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
    Param("seed", "integer", 0, "of the marker noise and occlusion generator", minimum=0),
    Param("world_to_vicon", "double_array", [0.0] * 6,
          "pose of the world in the Vicon frame: x y z (m), roll pitch yaw (rad)", size=6),
    Param("marker_set_file", "string", "",
          "tip templates + base markers; '' = ccr_model's config/ccr_two_arm_markers.yaml"),
    Param("frame_number_start", "integer", 0, "first Vicon frame number", minimum=0),
    # --- wall-clock pacing and diagnostics
    Param("diagnostics_period", "double", 1.0, "s of wall time between /diagnostics",
          positive=True),
    Param("overrun_tolerance", "double", 0.005, "s behind schedule that counts as an overrun",
          positive=True),
    Param("max_lag", "double", 0.25, "s behind schedule before the schedule slips",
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
    timing_mode: str
    start_paused: bool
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


def true_equilibrium(chain: ClosedChain, inertia_scale: float,
                     tensions: np.ndarray | None = None, q0: np.ndarray | None = None
                     ) -> Equilibrium:
    """Static equilibrium of the plant whose screw inertia is inertia_scale x nominal.

    At rest only gravity feels the inertia (through rho A). (With the rig, 0.7 x nominal moves
    the zero-tension midpoint by about 0.1 mm.)
    """
    return solve_equilibrium(chain, tensions=tensions, q0=q0,
                             theta=inertia_scale * chain.theta_nominal)


class RateStream:
    """Due steps of one output of rate f: the first step at or after each instant j / f."""

    def __init__(self, name: str, steps_per_sample: float, k: int = 0) -> None:
        if steps_per_sample <= 0.0:
            raise ValueError("steps_per_sample must be positive")
        self.name = name
        self.sps = float(steps_per_sample)
        self.j = 0
        self.next_step = 0
        self.restart(k)

    def _step_of(self, j: int) -> int:
        # the tolerance keeps exactly periodic streams (integer sps) from slipping a step
        return math.ceil(j * self.sps - 1e-7)

    def restart(self, k: int) -> None:
        """Continue the sample grid from step k (sample instants stay on j / f)."""
        self.j = max(0, math.ceil(k / self.sps - 1e-9))
        while self._step_of(self.j) < k:
            self.j += 1
        self.next_step = self._step_of(self.j)

    def pop(self) -> None:
        self.j += 1
        self.next_step = self._step_of(self.j)


class Schedule:
    """The outputs of one timing mode and the steps at which they fall due."""

    def __init__(self, streams: list[RateStream]) -> None:
        self.streams = streams

    def steps_to_next(self, k: int) -> int:
        return max(0, min(s.next_step for s in self.streams) - k)

    def pop_due(self, k: int) -> frozenset[str]:
        due = []
        for s in self.streams:
            if s.next_step <= k:
                due.append(s.name)
                while s.next_step <= k:
                    s.pop()
        return frozenset(due)


@dataclass
class PlantSnapshot:
    """Ground truth at one step (what PlantState carries)."""

    stamp_ns: int
    q: np.ndarray
    qd: np.ndarray
    midpoint: np.ndarray
    constraint_error: float
    kinetic_energy: float
    potential_energy: float
    tension: np.ndarray


class Simulation:
    """The true plant, its actuation and its sensors, stepped in whole steps of dt."""

    def __init__(self, params: SimParams, chain: ClosedChain | None = None,
                 q_start: np.ndarray | None = None) -> None:
        self.params = params
        self.chain = load_system(params.system_path) if chain is None else chain
        ch = self.chain
        self.plant = Plant(ch, inertia_scale=params.inertia_scale,
                           baumgarte_time=params.baumgarte_time, integrator=params.integrator)
        if q_start is None:
            q_start = (solve_equilibrium(ch).q if params.start_state == "nominal_equilibrium"
                       else true_equilibrium(ch, params.inertia_scale).q)
        self.q_start = np.array(q_start, dtype=float)
        if self.q_start.shape != (ch.n,):
            raise ValueError(f"q_start must have shape ({ch.n},)")
        self.dt_ns = params.dt_ns
        self.dt = self.dt_ns * 1e-9
        # the servos' zero is the rest state the plant starts from
        self.actuator = Actuator(ch, params.actuation_mode, params.tension_bound,
                                 params.tendon_stiffness, params.tendon_damping,
                                 rest_displacement=ch.tendon_geometry(ch.kinematics(self.q_start))[0])
        index = {b.name: i for i, b in enumerate(ch.bodies)}
        wv = params.world_to_vicon
        self.markers = MarkerModel(MarkerConfig(
            marker_set=params.marker_set,
            world_to_vicon=se3.pose(np.array(wv[:3]), se3.rpy_to_rotation(np.array(wv[3:]))),
            noise_mm=params.marker_noise_mm,
            occlusion_probability=params.marker_occlusion_probability,
            seed=params.seed,
            frame_number_start=params.frame_number_start,
        ), index)
        self.markers.set_occlusion(params.marker_occlusion_probability,
                                   occluded_names(params.occluded_markers))
        self.k = 0
        self.q = self.q_start.copy()
        self.qd = np.zeros(ch.n)
        self.actuator.neutral(self.q, self.qd)
        # one plant step on copies: its compiled kernels load (or compile) now, before the node
        # says "ready", not on the first step while the graph waits for the clock
        self.plant.step(self.q.copy(), self.qd.copy(), np.zeros(len(ch.actuated)), self.dt)
        self._packed = ch.pack() if plant_run.supported(ch, params.integrator) else None
        if self._packed is not None:  # the compiled run too (one signature for both modes)
            self._run_compiled(self.q.copy(), self.qd.copy(), 1, self.actuator.per_step)
        self._outputs = None
        if outputs.supported(ch):
            self._outputs = (ch.pack(), ch.task_point.body, outputs.task_node(ch))
            self.snapshot()  # the same for the compiled outputs of every plant state
        self.diverged: str | None = None
        self._state: ChainState | None = None
        self._state_key: tuple[int, int] | None = None
        self._version = 0
        self.schedule = self._make_schedule()

    # ------------------------------------------------------------------ time and schedule
    @property
    def t_ns(self) -> int:
        return self.k * self.dt_ns

    @property
    def t(self) -> float:
        return self.t_ns * 1e-9

    def _sps(self, rate: float) -> float:
        return 1.0 / (rate * self.dt)

    def _make_schedule(self) -> Schedule:
        p = self.params
        streams = [RateStream("markers", self._sps(p.marker_rate))]
        if p.publishes_shape:
            streams.append(RateStream("shape", self._sps(p.shape_rate)))
        if p.timing_mode == "lockstep":
            streams.append(RateStream("boundary", float(p.period_steps)))
            # /clock is not part of the exchange (the stamps carry the time): only as often
            # as a clock's users (rclpy time sources, a recorder's log time) need it
            streams.append(RateStream("clock", self._sps(p.clock_rate)))
        else:
            streams.append(RateStream("plant_state", self._sps(p.plant_state_rate)))
            streams.append(RateStream("clock", self._sps(p.clock_rate)))
            if p.publish_midpoint:
                streams.append(RateStream("midpoint", self._sps(p.midpoint_rate)))
        return Schedule(streams)

    def pop_due(self) -> frozenset[str]:
        """Outputs due at the current step (each reported once)."""
        return self.schedule.pop_due(self.k)

    def advance(self, limit: int) -> int:
        """Run at most ``limit`` steps, stopping early where an output falls due."""
        n = min(limit, self.schedule.steps_to_next(self.k))
        return self.run(n)

    # ------------------------------------------------------------------ stepping
    def run(self, n: int) -> int:
        """n plant steps under the held command; on divergence keep the last finite state."""
        if n <= 0 or self.diverged:
            return 0
        q, qd = self.q, self.qd
        step = self.plant.step
        dt = self.dt
        act = self.actuator
        try:
            with np.errstate(all="ignore"):
                if self._packed is not None:
                    q, qd = self._run_compiled(q, qd, n, act.per_step)
                elif act.per_step:
                    for _ in range(n):
                        q, qd = step(q, qd, act.tensions(q, qd), dt)
                else:
                    u = act.tensions(q, qd)
                    for _ in range(n):
                        q, qd = step(q, qd, u, dt)
        except (np.linalg.LinAlgError, ValueError, FloatingPointError, ArithmeticError) as exc:
            self.diverged = f"plant step failed near t = {self.t:.4f} s: {exc}"
            return 0
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(qd))):
            self.diverged = f"plant state became non-finite near t = {self.t:.4f} s"
            return 0
        self.q, self.qd = q, qd
        self.k += n
        self._version += 1
        return n

    def _run_compiled(self, q: np.ndarray, qd: np.ndarray, n: int, servo: bool
                      ) -> tuple[np.ndarray, np.ndarray]:
        """run()'s loop in one compiled call (plant_run.py); the same steps as the Python one."""
        act, plant = self.actuator, self.plant
        m = act.m
        u_held = np.zeros(m) if servo else np.asarray(act.tensions(q, qd), dtype=float)
        q, qd = plant_run.run_steps(
            self._packed, q, qd, plant.theta, plant.baumgarte_time,
            SINGLE_STAGE[plant.integrator], self.dt, n, servo, u_held,
            np.asarray(act.displacement_cmd, dtype=float), act.S_rest, act.stiffness,
            act.damping, act.bound)
        return q, qd

    def reset(self) -> None:
        """Back to the zero-tension equilibrium at rest; time and frame numbers go on."""
        self.q = self.q_start.copy()
        self.qd = np.zeros(self.chain.n)
        self.actuator.neutral(self.q, self.qd)
        self.diverged = None
        self._version += 1

    def set_actuation_mode(self, mode: str) -> None:
        self.actuator.set_mode(mode, self.q, self.qd)

    # ------------------------------------------------------------------ outputs
    def kinematics(self) -> ChainState:
        """The plant's current state (q, qdot) with its terms, evaluated once per state."""
        key = (self.k, self._version)
        if self._state is None or self._state_key != key:
            self._state = self.chain.kinematics(self.q, self.qd)
            self._state_key = key
        return self._state

    def midpoint(self) -> np.ndarray:
        return self.kinematics().task[0].copy()

    def tip_poses(self) -> list[np.ndarray]:
        return [bk.tip.g for bk in self.kinematics().bodies]

    def marker_frame(self) -> MarkerFrame:
        return self.markers.frame(self.tip_poses())

    def snapshot(self, compiled: bool = True) -> PlantSnapshot:
        """What the plant state message reports, at the current step; ``compiled``: in one
        compiled call where the chain allows it (outputs.py), else through ChainState."""
        if compiled and self._outputs is not None:
            pk, body, node = self._outputs
            mid, err, kinetic, potential = outputs.plant_outputs(
                pk, self.q, self.qd, self.plant.theta, body, node)
            return PlantSnapshot(
                stamp_ns=self.t_ns, q=self.q.copy(), qd=self.qd.copy(), midpoint=mid,
                constraint_error=float(err), kinetic_energy=float(kinetic),
                potential_energy=float(potential),
                tension=np.array(self.actuator.tensions(self.q, self.qd), dtype=float))
        state = self.kinematics()
        theta = self.plant.theta
        e = state.constraints[2] if self.chain.n_c else np.zeros(0)
        return PlantSnapshot(
            stamp_ns=self.t_ns,
            q=self.q.copy(),
            qd=self.qd.copy(),
            midpoint=self.midpoint(),
            constraint_error=float(np.linalg.norm(e)),
            kinetic_energy=state.kinetic_energy(theta),
            potential_energy=state.potential_energy(theta),
            tension=np.array(self.actuator.tensions(self.q, self.qd), dtype=float),
        )


class LockstepGate:
    """Lockstep matching: the command for the period that starts at t_k carries stamp t_k."""

    def __init__(self) -> None:
        self.stamp_ns: int | None = None
        self.matched = False
        self.stale = 0
        self.future = 0
        self.duplicates = 0

    def open(self, stamp_ns: int) -> None:
        self.stamp_ns = stamp_ns
        self.matched = False

    def offer(self, stamp_ns: int) -> str:
        """'match' (caller applies it, then calls accept), 'stale', 'future', 'duplicate'."""
        if self.stamp_ns is None or stamp_ns < self.stamp_ns:
            self.stale += 1
            return "stale"
        if stamp_ns > self.stamp_ns:
            self.future += 1
            return "future"
        if self.matched:
            self.duplicates += 1
            return "duplicate"
        return "match"

    def accept(self) -> None:
        self.matched = True


class Pacer:
    """Realtime pacing: step k is due at wall0 + (k - k0) dt / rtf on a monotonic clock.

    An overrun is an episode in which the simulation falls more than ``overrun_tolerance``
    behind that schedule; more than ``max_lag`` behind, the schedule is re-anchored (a slip:
    that sim time is lost for good, so the real-time factor drops below the target).
    """

    def __init__(self, dt: float, rtf: float = 1.0, overrun_tolerance: float = 0.005,
                 max_lag: float = 0.25) -> None:
        self.dt = dt
        self.rtf = rtf
        self.tolerance = overrun_tolerance
        self.max_lag = max_lag
        self.overruns = 0
        self.slips = 0
        self.max_lag_seen = 0.0
        self.lag = 0.0
        self._late = False
        self.wall0 = 0.0
        self.k0 = 0

    def anchor(self, wall: float, k: int) -> None:
        self.wall0, self.k0 = wall, k
        self._late = False
        self.lag = 0.0

    def wall_of(self, k: int) -> float:
        return self.wall0 + (k - self.k0) * self.dt / self.rtf

    def target(self, wall: float) -> int:
        """The last step due by wall time ``wall``."""
        return self.k0 + math.floor((wall - self.wall0) * self.rtf / self.dt + 1e-9)

    def account(self, wall: float, k: int) -> None:
        """Book the lag after reaching step k at wall time ``wall``."""
        lag = max(0.0, wall - self.wall_of(k))
        self.lag = lag
        self.max_lag_seen = max(self.max_lag_seen, lag)
        if lag > self.tolerance:
            if not self._late:
                self.overruns += 1
                self._late = True
        else:
            self._late = False
        if lag > self.max_lag:
            self.slips += 1
            self.anchor(wall, k)


class RtfMeter:
    """Sim time over wall time, per window and over the whole run, paused time left out."""

    def __init__(self) -> None:
        self._active = False
        self._w_wall = self._w_sim = 0.0  # completed parts of the window
        self._t_wall = self._t_sim = 0.0  # completed parts of the run
        self._wall0 = self._sim0 = 0.0

    def start(self, wall: float, sim: float) -> None:
        if not self._active:
            self._active = True
            self._wall0, self._sim0 = wall, sim

    def stop(self, wall: float, sim: float) -> None:
        if self._active:
            self._fold(wall, sim)
            self._active = False

    def _fold(self, wall: float, sim: float) -> None:
        dw, ds = wall - self._wall0, sim - self._sim0
        self._w_wall += dw
        self._w_sim += ds
        self._t_wall += dw
        self._t_sim += ds
        self._wall0, self._sim0 = wall, sim

    def window(self, wall: float, sim: float) -> float | None:
        """RTF since the previous call (None if no active time passed); starts a new window."""
        if self._active:
            self._fold(wall, sim)
        dw, ds = self._w_wall, self._w_sim
        self._w_wall = self._w_sim = 0.0
        return ds / dw if dw > 0.0 else None

    def total(self, wall: float, sim: float) -> float | None:
        tw, ts = self._t_wall, self._t_sim
        if self._active:
            tw += wall - self._wall0
            ts += sim - self._sim0
        return ts / tw if tw > 0.0 else None
