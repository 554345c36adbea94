"""What ccr_controller_node does, without ROS: inputs in, tendon commands out.

- ``model`` state source (the rig): every midpoint sample advances the controller's own model
  over one measurement period (ModelPropagator) and yields a command whose displacements are the
  model's S(q) and whose tensions are the law's last output.
- ``plant`` state source (simulation): every plant state (q, qdot) is one control update, with
  the latest midpoint in e. With sync_midpoint, a plant state waits for the midpoint of the same
  time stamp (the simulator publishes both per step), at most sync_timeout seconds of wall time;
  with midpoint_from_state the plant state brings its own (true) midpoint and nothing waits.
  The update is one compiled call (plant_update.py) where the chain allows it.

Non-finite inputs are refused (the caller logs them; the stale-midpoint watchdog covers a lasting
loss). A non-finite result latches a fault: the command becomes zero tension with the last finite
displacements until reset(). Times are seconds on the stamps' clock (sim time under the
simulator); the reference starts at the first control update.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ccr_model import config as model_config
from ccr_model import statics
from ccr_model.chain import ClosedChain
from ccr_model.constraints import ConstraintRankError
from ccr_model.held_modes import held_modes
from ccr_model.state import ChainState
from ccr_model.task import task
from ccr_model.tendons import tendons

from .law import ControllerFaultError, ControlStep, ProjectedController
from .model_source import DelayEstimate, ModelPropagator, ModelSource, Shaper
from .params import ControllerParameters
from .plant_update import CompiledPlantUpdate, supported
from .reference import Reference, load_reference, scenario_reference


@dataclass(frozen=True)
class Command:
    tension: np.ndarray  # N, clipped
    displacement: np.ndarray  # m, relative to the zero-tension equilibrium
    saturated: np.ndarray  # bool


@dataclass(frozen=True)
class Output:
    t: float
    command: Command
    step: ControlStep


#: what an update may raise that latches a fault
_FAULTS = (ControllerFaultError, ConstraintRankError, np.linalg.LinAlgError, ValueError)


class InputError(ValueError):
    """An input sample was refused (wrong size or non-finite)."""


def load_chain(params: ControllerParameters) -> ClosedChain:
    path = params.system_file or model_config.default_system_path()
    return model_config.load_system(path)


class ControllerCore:
    def __init__(self, params: ControllerParameters, chain: ClosedChain | None = None,
                 q_rest: np.ndarray | None = None) -> None:
        self.params = params
        self.chain = chain if chain is not None else load_chain(params)
        ch = self.chain
        self.q_rest = (statics.solve_equilibrium(ch).q if q_rest is None
                       else np.asarray(q_rest, dtype=float))
        rest = ChainState(ch, self.q_rest)
        self.rest_midpoint = task(ch, rest).x.copy()
        self.S_rest = tendons(ch, rest).S.copy()
        self.names = [ch.tendons[i].name for i in ch.actuated]
        self.reference = self._reference()
        theta_true = (params.true_inertia_scale * ch.theta_nominal
                      if params.true_inertia_scale > 0.0 else None)
        self.controller = ProjectedController(ch, params.gains(ch.n, ch.n_theta), params.mode,
                                              params.tension_bound, theta_true=theta_true,
                                              displacement_reference=self.S_rest,
                                              adaptation=params.adaptation,
                                              task_inverse=params.values["task_inverse"])
        self.model: ModelSource | None = None
        self.compiled: CompiledPlantUpdate | None = None
        if params.state_source == "model":
            v = params.values
            propagator = ModelPropagator(ch, self.controller, self.q_rest, dt=params.model_dt,
                                         integrator=v["model_integrator"],
                                         observer=params.observer)
            self.model = ModelSource(
                propagator, params.measurement_period, params.max_period,
                compensate=params.compensate_delay, servo_lag=v["delay.servo_lag"],
                delay=DelayEstimate(v["delay.initial"], v["delay.window"]),
                tendon_stiffness=v["tendon_stiffness"],
                servo_inverse=v["delay.servo_inverse"],
                **self._shapers(propagator.theta))
        elif supported(ch):
            self.compiled = CompiledPlantUpdate(ch, self.controller)
        m = len(ch.actuated)
        self.safe = Command(np.zeros(m), np.zeros(m), np.zeros(m, dtype=bool))
        self.last_command = self.safe
        self.fault: str | None = None
        self.restarts = 0
        self.reset()

    def _shapers(self, theta: np.ndarray) -> dict[str, Shaper | None]:
        """ModelSource's ``shaper`` (shaper.kind) and ``start_shaper`` (shaper.start) of
        shaper.frequency, or of the model's own held mode at rest; none when shaper.enabled
        is off or the model keeps no such mode."""
        v = self.params.values
        none: dict[str, Shaper | None] = {"shaper": None, "start_shaper": None}
        if not v["shaper.enabled"]:
            return none
        frequency, zeta = v["shaper.frequency"], v["shaper.damping_ratio"]
        if frequency == 0.0:
            modes = held_modes(self.chain, self.q_rest, theta)
            if not modes:
                return none
            frequency = modes[0].frequency
            zeta = modes[0].damping_ratio if zeta is None else zeta
        zeta = 0.0 if zeta is None else zeta
        make = {"zvd": Shaper.zvd, "zv": Shaper.zv}
        shaper = make[v["shaper.kind"]](frequency, zeta)
        start = None if v["shaper.start"] == "same" else make[v["shaper.start"]](frequency, zeta)
        return {"shaper": shaper, "start_shaper": start}

    def _reference(self) -> Reference:
        p = self.params
        if p.scenario == "trajectory":
            return load_reference(p.trajectory_file)
        return scenario_reference(p.scenario, p.reference_frame, self.rest_midpoint)

    # ------------------------------------------------------------------ state
    def reset(self) -> None:
        """Back to the start: theta_hat nominal, model at rest, no fault, reference restarts."""
        self.controller.reset()
        if self.model is not None:
            self.model.reset(self.q_rest)
        if self.compiled is not None:
            self.compiled.reset()
        self.t0: float | None = None
        self.midpoint: np.ndarray | None = None
        #: midpoints never taken: gaps of more than a period in the stamps, and repeats of a
        #: stamp already taken
        self.skipped = 0
        self.midpoint_t: float | None = None
        self.pending: tuple[float, np.ndarray, np.ndarray, float] | None = None
        self.fault = None
        self.last_command = self.safe
        self.last_t: float | None = None

    def warm_up(self) -> None:
        """One update on the rest state, then reset(): the compiled kernels load from their
        cache (or compile, on a fresh install: about a minute) at start-up, not on the first
        live sample, which would otherwise wait for them while the plant moves on."""
        self.on_midpoint(0.0, self.rest_midpoint)
        if self.model is None:
            # two updates: the second one's arguments (the memory and kinematics of a
            # previous update) are what every later call passes to the compiled update
            for t in (0.0, 1e-3):
                self.on_plant_state(t, self.q_rest, np.zeros(self.chain.n),
                                    midpoint=self.rest_midpoint)
        self.reset()

    def reference_time(self, t: float) -> float:
        if self.t0 is None:
            self.t0 = t
        return t - self.t0

    def _restart_if_rewound(self, t: float) -> None:
        """Stamps that jump back (a simulator reset) restart the controller from rest."""
        if self.last_t is not None and t < self.last_t - 1e-9:
            self.restarts += 1
            self.reset()
        self.last_t = t

    # ------------------------------------------------------------------ inputs
    def _check(self, name: str, value: np.ndarray, size: int) -> np.ndarray:
        arr = np.asarray(value, dtype=float)
        if arr.shape != (size,):
            got = arr.shape[0] if arr.ndim else 0
            raise InputError(f"{name}: expected {size} values, got {got}")
        if not np.all(np.isfinite(arr)):
            raise InputError(f"{name}: non-finite values {arr.tolist()}")
        return arr

    def on_midpoint(self, t: float, x: np.ndarray) -> Output | None:
        """A midpoint sample [m] stamped t [s]; returns the command it produced, if any."""
        x = self._check("midpoint", x, 3)
        t = float(t)
        previous = self.midpoint_t
        self._restart_if_rewound(t)
        if self.model is not None and previous is not None and self.t0 is not None:
            if t <= previous:  # the same sample again (a source holding its last frame)
                self.skipped += 1
                return None
            self.skipped += max(0, round((t - previous) / self.params.measurement_period) - 1)
        self.midpoint, self.midpoint_t = x, t
        if self.fault is not None:
            return None
        if self.model is not None:
            return self._advance_model(t, x)
        if self.pending is not None and float(t) >= self.pending[0]:
            return self._plant_update()
        return None

    def on_plant_state(self, t: float, q: np.ndarray, qd: np.ndarray, wall: float = 0.0,
                       midpoint: np.ndarray | None = None) -> Output | None:
        """A plant state (plant source only); computes now or waits for its midpoint.

        ``midpoint``: the state's own midpoint [m] (midpoint_from_state), used as the
        midpoint sample of the same stamp."""
        n = self.chain.n
        q = self._check("q", q, n)
        qd = self._check("qdot", qd, n)
        if midpoint is not None:
            midpoint = self._check("midpoint", midpoint, 3)
        self._restart_if_rewound(float(t))
        if midpoint is not None:
            self.midpoint, self.midpoint_t = midpoint, float(t)
        self.pending = (float(t), q, qd, float(wall))
        if self.fault is not None or self.model is not None:
            return None
        ready = self.midpoint is not None and (
            not self.params.sync_midpoint or (self.midpoint_t is not None
                                              and self.midpoint_t >= float(t)))
        return self._plant_update() if ready else None

    def poll(self, wall: float) -> Output | None:
        """Give up waiting for a synchronized midpoint after sync_timeout of wall time."""
        if (self.pending is None or self.midpoint is None or self.fault is not None
                or self.model is not None):
            return None
        if wall - self.pending[3] >= self.params.sync_timeout:
            return self._plant_update()
        return None

    # ------------------------------------------------------------------ updates
    def _plant_update(self) -> Output | None:
        assert self.pending is not None and self.midpoint is not None
        t, q, qd, _ = self.pending
        self.pending = None
        tr = self.reference_time(t)
        try:
            if self.compiled is not None:
                step = self.compiled.update(tr, q, qd, self.reference(tr), self.midpoint)
            else:
                state = ChainState(self.chain, q, qd)
                step = self.controller.update(tr, state, self.reference(tr), x=self.midpoint)
        except _FAULTS as exc:
            return self._latch(f"{type(exc).__name__}: {exc}")
        return self._emit(t, step, step.S)

    def _advance_model(self, t: float, x: np.ndarray) -> Output | None:
        assert self.model is not None
        try:
            step = self.model.update(self.reference_time(t), x, self.reference)
            S = self.model.displacement
        except _FAULTS as exc:
            return self._latch(f"{type(exc).__name__}: {exc}")
        return self._emit(t, step, S)

    def on_command_applied(self, delay: float) -> None:
        """A command took effect ``delay`` s after the stamp it answers (ccr/command_applied:
        applied - stamp, on the stamps' clock): one sample of the model source's delay
        estimate."""
        if self.model is not None:
            self.model.delay.add(float(delay))

    @property
    def horizon(self) -> float:
        """s past a measurement at which the displacements sent are the model's (0 without
        the model source)."""
        return self.model.horizon if self.model is not None else 0.0

    def _emit(self, t: float, step: ControlStep, S: np.ndarray) -> Output | None:
        if not (np.all(np.isfinite(S)) and np.all(np.isfinite(step.u))):
            return self._latch("non-finite command")
        self.last_command = Command(step.u.copy(), np.asarray(S, float).copy(),
                                    step.saturated.copy())
        return Output(t, self.last_command, step)

    def _latch(self, reason: str) -> None:
        self.fault = reason
        self.last_command = Command(np.zeros_like(self.safe.tension),
                                    self.last_command.displacement.copy(),
                                    np.zeros_like(self.safe.saturated))
        return None
