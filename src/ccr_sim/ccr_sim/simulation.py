"""The simulated plant without ROS: the true closed chain, its actuation and its sensors,
stepped in whole steps of dt.

``Simulation`` integrates the closed chain with its true parameters (inertia scaled by
``inertia_scale``, docs/rig_geometry.md) from the zero-tension equilibrium of that true plant
(``start_state: nominal_equilibrium`` starts from ccr_model's nominal one instead, as
ccr-simulate does; 0.1 mm apart on the rig), with the tendon command held between commands
(actuation.py), and says which outputs fall due at each step (schedule.py). Time is an integer
step count k; the sim time of step k is exactly k * dt_ns nanoseconds, so stamps never drift.
What the outputs are stamped with is ``stamp_clock``'s (stamp_clock.py): that sim time, or the
system time of that plant instant.
The node's two timing modes drive it: lockstep.py and realtime.py.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ccr_model import dynamics, plant_run, se3
from ccr_model.chain import ClosedChain
from ccr_model.config import load_system
from ccr_model.constraints import constraints
from ccr_model.plant import SINGLE_STAGE, Plant
from ccr_model.state import ChainState
from ccr_model.statics import Equilibrium, solve_equilibrium
from ccr_model.task import task, task_node
from ccr_model.tendons import tendons

from . import outputs
from .actuation import Actuator
from .capture_delay import CaptureDelay, CapturedFrame
from .markers import MarkerConfig, MarkerFrame, MarkerModel
from .params import SimParams, occluded_names
from .schedule import RateStream, Schedule
from .stamp_clock import StampClock


def true_equilibrium(chain: ClosedChain, inertia_scale: float,
                     tensions: np.ndarray | None = None, q0: np.ndarray | None = None
                     ) -> Equilibrium:
    """Static equilibrium of the plant whose screw inertia is inertia_scale x nominal.

    At rest only gravity feels the inertia (through rho A). (With the rig, 0.7 x nominal moves
    the zero-tension midpoint by about 0.1 mm.)
    """
    return solve_equilibrium(chain, tensions=tensions, q0=q0,
                             theta=inertia_scale * chain.theta_nominal)


@dataclass
class PlantSnapshot:
    """Ground truth at one step (what PlantState carries)."""

    stamp_ns: int  # on the stamp clock (stamp_clock.py)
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
        self.stamps = StampClock(params.stamp_clock, self.dt_ns, params.real_time_factor)
        # the servos' zero is the rest state the plant starts from
        self.actuator = Actuator(ch, params.actuation_mode, params.tension_bound,
                                 params.tendon_stiffness, params.tendon_damping,
                                 rest_displacement=tendons(ch, ChainState(ch, self.q_start)).S,
                                 servo_motion=params.servo_motion_model)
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
        self.capture = CaptureDelay(params.capture_latency, params.capture_jitter, params.seed,
                                    self.dt_ns)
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
            self._outputs = (ch.pack(), ch.task_point.body, task_node(ch))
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
    def stamp_ns(self) -> int:
        """The current step's stamp on the stamp clock (sim time with stamp_clock sim)."""
        return self.stamps.stamp_ns(self.k)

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
        """Outputs due at the current step (each reported once); "capture": marker frames in
        flight are due for publication (capture_delay.py)."""
        due = self.schedule.pop_due(self.k)
        return due | {"capture"} if self.capture.due(self.k) else due

    def advance(self, limit: int) -> int:
        """Run at most ``limit`` steps, stopping early where an output falls due."""
        n = min(limit, self.schedule.steps_to_next(self.k))
        pending = self.capture.next_step
        if pending is not None:
            n = min(n, max(0, pending - self.k))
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
                    q, qd, servo_position = self._run_compiled(q, qd, n, act.per_step)
                    if act.moves_servos:
                        act.servo_position = servo_position
                elif act.per_step:
                    for _ in range(n):
                        q, qd = step(q, qd, act.tensions(q, qd), dt)
                        act.advance_servos(dt)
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
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """run()'s loop in one compiled call (ccr_model.plant_run); the same steps as the Python
        one. Returns q, qd and the servo positions after it (the actuator's are left as they
        are)."""
        act, plant = self.actuator, self.plant
        m = act.m
        u_held = np.zeros(m) if servo else np.asarray(act.tensions(q, qd), dtype=float)
        moving = act.moves_servos
        tau, speed = act.motion if act.motion is not None else (0.0, 0.0)
        q, qd, position = plant_run.run_steps(
            self._packed, q, qd, plant.theta, plant.baumgarte_time,
            SINGLE_STAGE[plant.integrator], self.dt, n, servo, u_held,
            np.asarray(act.servo_position, dtype=float), act.S_rest, act.stiffness,
            act.damping, act.bound, moving, np.asarray(act.displacement_cmd, dtype=float),
            tau, speed)
        return q, qd, position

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
            self._state = ChainState(self.chain, self.q, self.qd)
            self._state_key = key
        return self._state

    def midpoint(self) -> np.ndarray:
        return task(self.chain, self.kinematics()).x.copy()

    def tip_poses(self) -> list[np.ndarray]:
        return [bk.tip.g for bk in self.kinematics().bodies]

    def marker_frame(self) -> MarkerFrame:
        return self.markers.frame(self.tip_poses())

    def capture_markers(self) -> None:
        """Capture a marker frame now, stamped now; it is published after its capture delay
        (``capture.pop``)."""
        self.capture.push(CapturedFrame(self.marker_frame(), self.stamp_ns, self.k))

    def snapshot(self, compiled: bool = True) -> PlantSnapshot:
        """What the plant state message reports, at the current step; ``compiled``: in one
        compiled call where the chain allows it (outputs.py), else through ChainState."""
        if compiled and self._outputs is not None:
            pk, body, node = self._outputs
            mid, err, kinetic, potential = outputs.plant_outputs(
                pk, self.q, self.qd, self.plant.theta, body, node)
            return PlantSnapshot(
                stamp_ns=self.stamp_ns, q=self.q.copy(), qd=self.qd.copy(), midpoint=mid,
                constraint_error=float(err), kinetic_energy=float(kinetic),
                potential_energy=float(potential),
                tension=np.array(self.actuator.tensions(self.q, self.qd), dtype=float))
        state = self.kinematics()
        theta = self.plant.theta
        e = constraints(self.chain, state).e
        return PlantSnapshot(
            stamp_ns=self.stamp_ns,
            q=self.q.copy(),
            qd=self.qd.copy(),
            midpoint=self.midpoint(),
            constraint_error=float(np.linalg.norm(e)),
            kinetic_energy=dynamics.kinetic_energy(self.chain, state, theta),
            potential_energy=dynamics.potential_energy(self.chain, state, theta),
            tension=np.array(self.actuator.tensions(self.q, self.qd), dtype=float),
        )
