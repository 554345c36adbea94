"""Offline closed loop: the plant (true theta = 0.7 nominal) and a controller in one process.

The paper's single loop (Section V): at every step the controller reads the plant's (q, qdot) and
midpoint, the tensions act on the plant over the step, and the plant is integrated with explicit
Euler. One kinematics evaluation per step serves both: the plant's terms at the true theta and
the controller's at theta_hat come from the same ChainState.

State sources: ``plant`` (the controller reads the plant state; the tensions drive the plant) and
``model`` (the rig's loop: the controller of the node, ControllerCore with its model source,
takes the plant's true midpoint once per measurement period, perfect sensing, and the plant is
driven by the displacements it sends through the servos' motion (ccr_model.servo_motion, the
AX-12A's lag and speed) and position-controlled tendons (ccr_model.tendon_servo.TendonServo),
a command taking effect ``command_delay`` s after its measurement, which is reported back as
ccr/command_applied would be).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ccr_model import dynamics, plant_run, statics
from ccr_model.chain import ClosedChain
from ccr_model.constraints import ConstraintRankError, projector
from ccr_model.fast.kinematics import chain_kinematics
from ccr_model.fast.tendons import tendon_terms
from ccr_model.plant import INTEGRATORS, SINGLE_STAGE, integrate
from ccr_model.rig import (
    BAUMGARTE_TIME,
    SAMPLE_PERIOD,
    SERVO_SPEED,
    SERVO_TIME_CONSTANT,
    SHAFT_DIAMETER,
    TENSION_BOUND,
    TRUE_INERTIA_SCALE,
)
from ccr_model.state import ChainState
from ccr_model.task import task, task_node
from ccr_model.tendon_servo import TendonServo
from ccr_model.tendons import force_is_linear, tendon_force, tendons

from . import fused, kernel
from .adaptation import COMPOSITE, Adaptation
from .gains import SCENARIO_DEFAULTS, Gains, default_gains
from .law import ControllerFaultError, ProjectedController
from .metrics import run_metrics
from .reference import Reference, scenario_reference

STATE_SOURCES = ("plant", "model")


@dataclass
class SimulationConfig:
    scenario: str = "regulation"
    mode: str = "adaptive"
    duration: float = 20.0
    dt: float | None = None  # plant step; None: the scenario's
    control_period: float | None = None  # None: every plant step
    gains: Gains | None = None  # None: the scenario's defaults
    adaptation: Adaptation = COMPOSITE  # theta_hat_dot of the adaptive mode (adaptation.py)
    inertia_scale: float = TRUE_INERTIA_SCALE
    integrator: str = "euler"
    tension_bound: float = TENSION_BOUND
    baumgarte_time: float = BAUMGARTE_TIME
    state_source: str = "plant"
    reference_frame: str = "equilibrium"  # or "paper" (reference.scenario_reference)
    measurement_period: float = SAMPLE_PERIOD  # model source: the rig's 25 Hz
    servo: TendonServo = field(default_factory=TendonServo)
    #: model source: the controller's own parameters beside those above (ccr_controller_node's
    #: names: scheme, model_dt, model_integrator, observer.time_constant, delay.*, ...)
    controller: Mapping[str, Any] = field(default_factory=dict)
    #: model source: s from a measurement to its command taking effect at the servos
    command_delay: float = 0.0
    #: model source: the servos move as AX-12As do (lag and speed); False: at once
    servo_motion: bool = True
    #: apply tau_p itself as the generalized force (no allocation, no clipping): the
    #: fully actuated "exact model" case of the stability proof, for tests
    ideal_actuation: bool = False
    record_every: int = 1
    #: run the compiled loop (fused.py) when the configuration allows it
    fused: bool = True


@dataclass
class SimulationResult:
    config: SimulationConfig
    t: np.ndarray
    x: np.ndarray
    x_d: np.ndarray
    e: np.ndarray
    u: np.ndarray
    saturated: np.ndarray
    S: np.ndarray
    theta_hat: np.ndarray
    V: np.ndarray
    metrics: dict[str, float]
    steps: int
    wall_s: float
    failure: str | None = None  # why the run stopped early (non-finite state, rank loss)

    @property
    def real_time_factor(self) -> float:
        simulated = self.steps * self.dt
        return simulated / self.wall_s if self.wall_s > 0 else float("inf")

    @property
    def dt(self) -> float:
        return float(self.config.dt)  # resolved by simulate()

    def summary(self) -> dict[str, float | int | str | None]:
        out: dict[str, float | int | str | None] = dict(self.metrics)
        out.update(steps=self.steps, wall_s=self.wall_s, real_time_factor=self.real_time_factor)
        out["failure"] = self.failure
        return out

    def save(self, path: str) -> None:
        np.savez(path, t=self.t, x=self.x, x_d=self.x_d, e=self.e, u=self.u, S=self.S,
                 saturated=self.saturated, theta_hat=self.theta_hat, V=self.V,
                 mode=np.array(self.config.mode), scenario=np.array(self.config.scenario))


def _resolve(chain: ClosedChain, cfg: SimulationConfig) -> SimulationConfig:
    if cfg.state_source not in STATE_SOURCES:
        raise ValueError(f"unknown state source '{cfg.state_source}', expected {STATE_SOURCES}")
    if cfg.integrator not in INTEGRATORS:
        raise ValueError(f"unknown integrator '{cfg.integrator}', expected {INTEGRATORS}")
    if cfg.scenario not in SCENARIO_DEFAULTS:
        raise ValueError(f"unknown scenario '{cfg.scenario}', expected {tuple(SCENARIO_DEFAULTS)}")
    defaults = default_gains(cfg.scenario, cfg.state_source,
                             str(cfg.controller.get("scheme", "two_dof")))
    dt = defaults.dt if cfg.dt is None else float(cfg.dt)
    if not dt > 0.0:
        raise ValueError(f"dt must be positive, got {dt}")
    if not (np.isfinite(cfg.command_delay) and cfg.command_delay >= 0.0):
        raise ValueError(f"command_delay must be >= 0 s, got {cfg.command_delay}")
    gains = cfg.gains
    if gains is None and cfg.state_source == "plant":
        gains = defaults.gains(chain.n, chain.n_theta, cfg.adaptation.law)
    return SimulationConfig(**{**cfg.__dict__, "dt": dt, "gains": gains})


def simulate(chain: ClosedChain, cfg: SimulationConfig, q0: np.ndarray,
             reference: Reference | None = None, theta_true: np.ndarray | None = None,
             progress: Callable[[float], None] | None = None) -> SimulationResult:
    """Run one closed loop from (q0, 0) for cfg.duration seconds.

    q0 is the start state (the zero-tension equilibrium; computed once by the caller, it takes
    seconds). theta_true defaults to cfg.inertia_scale x nominal. ``progress(t)`` is called
    with the sim time done: every step of the Python loop (it must return quickly, e.g.
    ccr_common.progress.RunProgress.update), once at the end of the compiled one.
    """
    cfg = _resolve(chain, cfg)
    dt = float(cfg.dt)
    theta_p = (cfg.inertia_scale * chain.theta_nominal if theta_true is None
               else np.asarray(theta_true, dtype=float))
    if cfg.state_source == "model":
        return _simulate_rig(chain, cfg, q0, reference, theta_p, progress)
    terms0 = ChainState(chain, q0)
    ref = reference if reference is not None else scenario_reference(
        cfg.scenario, cfg.reference_frame, task(chain, terms0).x)
    S_ref = tendons(chain, terms0).S.copy()
    assert cfg.gains is not None
    ctrl = ProjectedController(chain, cfg.gains, cfg.mode, cfg.tension_bound, theta_true=theta_p,
                               displacement_reference=S_ref, adaptation=cfg.adaptation)
    linear = force_is_linear(chain)
    n_steps = int(round(cfg.duration / dt))
    every = 1 if cfg.control_period is None else max(1, int(round(cfg.control_period / dt)))
    rec = max(1, int(cfg.record_every))
    out, sat = _recording(chain, n_steps // rec + 1)
    q, qd = np.array(q0, dtype=float), np.zeros(chain.n)
    if _fused_eligible(chain, cfg):
        res = _simulate_fused(chain, cfg, ctrl, ref, q0, theta_p, S_ref, n_steps, rec, out, sat)
        if progress is not None:
            progress(res.steps * dt)
        return res
    _warm_up(chain, terms0, theta_p)
    terms = terms0
    u = np.zeros(len(chain.actuated))
    force = np.zeros(chain.n)
    step_info = None

    def update(k: int, t: float, q: np.ndarray, qd: np.ndarray, slot: int | None) -> None:
        nonlocal terms, u, force, step_info
        if k > 0:
            terms = ChainState(chain, q, qd)
        x = task(chain, terms).x
        if k % every == 0:
            step_info = ctrl.update(t, terms, ref(t), x=x)
            u = step_info.u
            force = (step_info.tau_p if cfg.ideal_actuation
                     else tendon_force(chain, terms, u, linear))
            if cfg.ideal_actuation or not linear:
                ctrl.record_applied(force)
        if slot is not None:
            _record(out, sat, slot, t, x, ref(t).x, u, step_info.saturated,
                    tendons(chain, terms).S - S_ref, step_info.theta_hat, step_info.V)

    def advance(t: float, q: np.ndarray, qd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return integrate(cfg.integrator, _accelerations(chain, terms, theta_p, force,
                                                        cfg.baumgarte_time), q, qd, dt)

    return _run_loop(cfg, q, qd, n_steps, rec, update, advance, progress, out, sat,
                     lambda: ctrl.saturation_events, theta_p)


def _run_loop(cfg: SimulationConfig, q: np.ndarray, qd: np.ndarray, n_steps: int, rec: int,
              update: Callable[[int, float, np.ndarray, np.ndarray, int | None], None],
              advance: Callable[[float, np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]],
              progress: Callable[[float], None] | None, out: dict[str, np.ndarray],
              sat: np.ndarray, events: Callable[[], int], theta_p: np.ndarray
              ) -> SimulationResult:
    """The Python loops' common frame: for k = 0..n_steps at t = k dt, update(k, t, q, qd,
    slot) (the controller, and the recording into row ``slot`` on every rec-th step while rows
    remain, else slot None), progress(t), then the plant over dt (advance: the next q, qd).
    Stops at a non-finite plant state or a controller fault, reported as the result's failure."""
    dt = float(cfg.dt)
    failure: str | None = None
    k_done = r = 0
    wall0 = time.perf_counter()
    try:
        for k in range(n_steps + 1):
            t = k * dt
            slot = r if k % rec == 0 and r < len(out["t"]) else None
            update(k, t, q, qd, slot)
            if slot is not None:
                r += 1
            k_done = k
            if progress is not None:
                progress(t)
            if k == n_steps:
                break
            q, qd = advance(t, q, qd)
            if not (np.all(np.isfinite(q)) and np.all(np.isfinite(qd))):
                failure = f"plant state became non-finite at t = {t + dt:.6f} s"
                break
    except (ControllerFaultError, ConstraintRankError, np.linalg.LinAlgError) as exc:
        failure = f"{type(exc).__name__}: {exc}"
    wall = time.perf_counter() - wall0
    return _result(cfg, out, sat, r, events(), theta_p, k_done, wall, failure)


def _recording(chain: ClosedChain, n_rec: int) -> tuple[dict[str, np.ndarray], np.ndarray]:
    m, p = len(chain.actuated), chain.n_theta
    out = {k: np.full((n_rec, d), np.nan) for k, d in
           (("x", 3), ("x_d", 3), ("e", 3), ("u", m), ("S", m), ("theta_hat", p), ("V", 1))}
    out["t"] = np.full(n_rec, np.nan)
    return out, np.zeros((n_rec, m), dtype=bool)


def _record(out: dict[str, np.ndarray], sat: np.ndarray, r: int, t: float, x: np.ndarray,
            xd: np.ndarray, u: np.ndarray, saturated: np.ndarray, S: np.ndarray,
            theta_hat: np.ndarray, V: float) -> None:
    out["t"][r] = t
    out["x"][r] = x
    out["x_d"][r] = xd
    out["e"][r] = xd - x
    out["u"][r] = u
    sat[r] = saturated
    out["S"][r] = S
    out["theta_hat"][r] = theta_hat
    out["V"][r] = V


def rig_parameters(cfg: SimulationConfig) -> dict[str, Any]:
    """The node parameters of the controller in cfg's rig loop (ccr_controller.params)."""
    given: dict[str, Any] = {
        "state_source": "model", "mode": cfg.mode, "scenario": cfg.scenario,
        "reference_frame": cfg.reference_frame, "tension_bound": cfg.tension_bound,
        "measurement_period": cfg.measurement_period, "true_inertia_scale": cfg.inertia_scale,
        "adaptation.law": cfg.adaptation.law, "adaptation.kappa": cfg.adaptation.kappa,
        "adaptation.band": list(cfg.adaptation.band),
        "adaptation.filter_time": cfg.adaptation.filter_time}
    if cfg.gains is not None:
        given.update({"gains.lambda": cfg.gains.Lambda.ravel().tolist(),
                      "gains.ks": cfg.gains.Ks.ravel().tolist(),
                      "gains.gamma": cfg.gains.Gamma.ravel().tolist()})
    return {**given, **cfg.controller}


def _simulate_rig(chain: ClosedChain, cfg: SimulationConfig, q0: np.ndarray,
                  reference: Reference | None, theta_p: np.ndarray,
                  progress: Callable[[float], None] | None) -> SimulationResult:
    """The model source's loop: ControllerCore on the plant's true midpoint every period, the
    plant driven by the displacements through the servos (the compiled plant_run)."""
    from .core import ControllerCore
    from .params import validate

    if cfg.integrator not in SINGLE_STAGE or not plant_run.supported(chain, cfg.integrator):
        raise ValueError(f"the rig loop steps the plant with ccr_model.plant_run: integrator "
                         f"'{cfg.integrator}' must be one of {tuple(SINGLE_STAGE)} and the chain "
                         "one it models")
    core = ControllerCore(validate(rig_parameters(cfg)), chain=chain, q_rest=q0)
    if reference is not None:
        core.reference = reference
    ctrl = core.controller
    dt = float(cfg.dt)
    pk = chain.pack()
    code = fused.INTEGRATOR_CODES[cfg.integrator]
    tb, tn = chain.task_point.body, task_node(chain)
    servo = cfg.servo
    tau, speed = ((SERVO_TIME_CONSTANT, SERVO_SPEED * SHAFT_DIAMETER / 2.0) if cfg.servo_motion
                  else (0.0, 0.0))
    n_steps = int(round(cfg.duration / dt))
    per = max(1, int(round(cfg.measurement_period / dt)))
    late = int(round(cfg.command_delay / dt))
    rec = max(1, int(cfg.record_every))
    out, sat = _recording(chain, n_steps // rec + 1)
    m = len(chain.actuated)
    # the rig at rest before the run: the plant's own equilibrium (its inertia's weight), as the
    # simulated rig's node starts; the controller's model starts at q0, its nominal one
    q = statics.solve_equilibrium(chain, q0=q0, theta=theta_p).q
    qd = np.zeros(chain.n)
    # the servos' zero is that rest (their zero ticks are set on the rig at rest), not the
    # controller model's: a plant heavier than the model needs other displacements
    S_zero, _ = tendon_terms(pk, q, np.ones(m))
    goal = np.zeros(m)  # what the servos are told, relative to the rest (S_rest)
    position = np.zeros(m)  # where they are
    pending: list[tuple[int, float, np.ndarray]] = []  # (step it takes effect, stamp, goal)
    no_u = np.zeros(m)
    step_info = None

    def update(k: int, t: float, q: np.ndarray, qd: np.ndarray, slot: int | None) -> None:
        nonlocal step_info, goal
        G, _, _ = chain_kinematics(pk, q, qd)
        x = G[tb, tn, :3, 3].copy()  # the midpoint: a kinematic node (fused.supports)
        if k % per == 0:
            answer = core.on_midpoint(t, x)
            if answer is None:
                raise ControllerFaultError(core.fault or f"no command at t = {t:.6f} s")
            step_info = answer.step
            pending.append((k + late, t, answer.command.displacement.copy()))
        while pending and pending[0][0] <= k:
            _, stamp, goal = pending.pop(0)
            core.on_command_applied(t - stamp)
        if slot is not None:
            S_now, _ = tendon_terms(pk, q, np.ones(m))
            _record(out, sat, slot, t, x, core.reference(t).x, step_info.u,
                    step_info.saturated, S_now - S_zero, step_info.theta_hat, step_info.V)

    def advance(t: float, q: np.ndarray, qd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        nonlocal position
        q, qd, position = plant_run.run_steps(
            pk, q, qd, theta_p, cfg.baumgarte_time, code, dt, 1, True, no_u, position,
            S_zero, servo.stiffness, servo.damping, servo.bound, True, goal, tau, speed)
        return q, qd

    return _run_loop(cfg, q, qd, n_steps, rec, update, advance, progress, out, sat,
                     lambda: ctrl.saturation_events, theta_p)


def _result(cfg: SimulationConfig, out: dict[str, np.ndarray], sat: np.ndarray, r: int,
            events: int, theta_true: np.ndarray, steps: int, wall: float,
            failure: str | None) -> SimulationResult:
    """The first r recorded samples as a result, with their metrics (events: the controller's
    saturation count over every update, recorded or not)."""
    data = {k: v[:r] for k, v in out.items()}
    sat = sat[:r]
    metrics = run_metrics(data["e"], data["S"], sat, t=data["t"], theta_hat=data["theta_hat"],
                          theta_true=theta_true)
    metrics["saturation_events"] = events
    return SimulationResult(config=cfg, t=data["t"], x=data["x"], x_d=data["x_d"], e=data["e"],
                            u=data["u"], saturated=sat, S=data["S"], theta_hat=data["theta_hat"],
                            V=data["V"][:, 0], metrics=metrics, steps=steps, wall_s=wall,
                            failure=failure)


def _fused_eligible(chain: ClosedChain, cfg: SimulationConfig) -> bool:
    """Whether the compiled loop of fused.py runs this configuration (else the reference)."""
    return (cfg.fused and fused.supports(chain) and cfg.state_source == "plant"
            and cfg.control_period is None and not cfg.ideal_actuation
            and cfg.integrator in fused.INTEGRATOR_CODES)


def _simulate_fused(chain: ClosedChain, cfg: SimulationConfig, ctrl: ProjectedController,
                    ref: Reference, q0: np.ndarray, theta_p: np.ndarray, S_ref: np.ndarray,
                    n_steps: int, rec: int, out: dict[str, np.ndarray], sat: np.ndarray
                    ) -> SimulationResult:
    """simulate() with the compiled loop: the same recording, metrics and failure reporting."""
    pk = chain.pack()
    dt = float(cfg.dt)
    tb, tn = chain.task_point.body, task_node(chain)
    integ = fused.INTEGRATOR_CODES[cfg.integrator]
    q = np.array(q0, dtype=float)
    args = (pk, ctrl.config, ctrl.memory, q, theta_p, ctrl._Gamma_inv)
    fixed = (dt, S_ref, tb, tn, cfg.baumgarte_time, integ, rec)
    outputs = (out["t"], out["x"], out["x_d"], out["e"], out["u"], sat, out["S"],
               out["theta_hat"], out["V"][:, 0])
    # compile (cached on disk) and warm up outside the timed region
    fused.run_closed_loop(*args, np.zeros((2, 3)), np.zeros((2, 3)), *fixed,
                          *(np.empty_like(o) for o in outputs))
    wall0 = time.perf_counter()
    x_d, xd_d = ref.positions_and_velocities(dt * np.arange(n_steps + 1))
    failure: str | None = None
    try:
        k_done, r, events, status = fused.run_closed_loop(*args, x_d, xd_d, *fixed, *outputs)
    except np.linalg.LinAlgError as exc:
        k_done, r, events, status = 0, 0, 0, 0
        failure = f"{type(exc).__name__}: {exc}"
    if status == kernel.RANK_LOST:
        failure = (f"ConstraintRankError: constraint Jacobian A lost row rank at "
                   f"t = {(k_done + 1) * dt:.6f} s")
    elif status == kernel.NON_FINITE:
        failure = f"ControllerFaultError: non-finite output at t = {(k_done + 1) * dt:.6f} s"
    elif status == fused.PLANT_NON_FINITE:
        failure = f"plant state became non-finite at t = {(k_done + 1) * dt:.6f} s"
    wall = time.perf_counter() - wall0
    return _result(cfg, out, sat, r, events, theta_p, k_done, wall, failure)


def _warm_up(chain: ClosedChain, terms: ChainState, theta: np.ndarray) -> None:
    """Evaluate every term once so that lazy compilation stays out of the timed loop."""
    n = chain.n
    t = ChainState(chain, terms.q, terms.qd, terms.bodies)  # fresh terms, same kinematics
    projector(chain, t)
    task(chain, t)
    tendons(chain, t)
    dynamics.regressor(chain, t, np.zeros(n), np.zeros(n))
    dynamics.accelerations(chain, t, theta, np.zeros(n), 0.01)
    tendon_force(chain, t, np.zeros(len(chain.actuated)))


def _accelerations(chain: ClosedChain, terms: ChainState, theta: np.ndarray, force: np.ndarray,
                   T: float) -> Callable[[np.ndarray, np.ndarray], np.ndarray]:
    """qdd(q, qd) for ccr_model.plant.integrate, the force held over the step; the first stage
    is at the state whose terms the controller already evaluated, so those are reused."""

    def acc(qq: np.ndarray, vv: np.ndarray) -> np.ndarray:
        st = terms if (qq is terms.q and vv is terms.qd) else ChainState(chain, qq, vv)
        return dynamics.accelerations(chain, st, theta, force, T).qdd

    return acc
