"""The `model` state source: the controller's own model of the chain on the rig (Section VI-A).

On the rig only the midpoint is measured. The controller carries its own model of the chain
(at its own parameters: nominal; the truth for the oracle) and, for each measurement, integrates
it forward in substeps with the control law closed on the model's (q, qdot); the tendon
displacements S(q) of the model's configuration at the end are what the servos are sent.

Which midpoint the law's error uses (rig_observer.py):

- the paper's scheme (observer off): the measured midpoint, held over the period;
- the two-degree-of-freedom scheme (observer on): the model's own midpoint at every substep
  plus the observer's slow offset c to the measurement, compared at the measurement's own time.

How far the model is integrated is the caller's (core.py: one period, or, with the delay
compensation, to the time the servos will reach what is sent). The model's step (model_dt) is
a means, not part of the scheme: the linearly implicit step (fused.py) holds the law's stiff
velocity feedback stable up to 8 ms (4 ms shipped) where the explicit steps need below 2 ms and
the paper's Euler takes 0.35 ms (tests/test_model_step.py checks the two against each other);
euler and semi_implicit remain.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ccr_model import dynamics
from ccr_model.chain import ClosedChain
from ccr_model.constraints import constraints, projector
from ccr_model.fast import integrators, linalg
from ccr_model.rig import BAUMGARTE_TIME
from ccr_model.state import ChainState
from ccr_model.task import task, task_node
from ccr_model.tendons import force_is_linear, tendon_force, tendons

from . import fused as compiled
from . import kernel
from .law import ControllerFaultError, ControlStep, ProjectedController
from .reference import Reference
from .rig_observer import MidpointObserver, RigObserver

#: the model's integrators (fused.INTEGRATOR_CODES' names a model may use)
MODEL_INTEGRATORS = ("linear_implicit", "semi_implicit", "euler")
#: s of the model's past midpoints kept for the observer (the model runs ahead of the
#: measurements by at most the compensation's horizon)
HISTORY_SPAN = 0.5


class ModelPropagator:
    """Integrates the controller's nominal model from measurement to measurement."""

    def __init__(self, chain: ClosedChain, controller: ProjectedController, q0: np.ndarray,
                 qd0: np.ndarray | None = None, dt: float = 4e-3,
                 theta: np.ndarray | None = None, baumgarte_time: float = BAUMGARTE_TIME,
                 integrator: str = "linear_implicit", max_substeps: int = 100000,
                 fused: bool = True, observer: RigObserver | None = None) -> None:
        if integrator not in MODEL_INTEGRATORS:
            raise ValueError(f"model integrator must be one of {MODEL_INTEGRATORS}, got "
                             f"'{integrator}'")
        if not dt > 0.0:
            raise ValueError(f"model step must be positive, got {dt}")
        self.chain = chain
        self.controller = controller
        self.dt = float(dt)
        # the controller's own parameters: nominal, or the truth for the oracle (a model at
        # nominal driven by a law at the truth would fight its own gravity compensation)
        self.theta = (controller.theta_init.copy() if theta is None
                      else np.asarray(theta, float))
        self.baumgarte_time = baumgarte_time
        self.integrator = integrator
        self.max_substeps = max_substeps
        self.observer = MidpointObserver(observer if observer is not None else RigObserver())
        self.linear_tendons = force_is_linear(chain)
        # the compiled period of fused.py when the chain allows it (else the reference loop)
        self._fused = fused and compiled.supports(chain)
        if self._fused:
            self._pk = chain.pack()
            self._task = (chain.task_point.body, task_node(chain))
        self.reset(q0, qd0)

    def reset(self, q0: np.ndarray, qd0: np.ndarray | None = None) -> None:
        self.q = np.array(q0, dtype=float)
        self.qd = np.zeros(self.chain.n) if qd0 is None else np.array(qd0, dtype=float)
        self._terms: ChainState | None = None
        self._S_abs: np.ndarray | None = None
        self._hist_t = np.zeros(0)
        self._hist_x = np.zeros((0, 3))
        self.observer.reset()

    @property
    def terms(self) -> ChainState:
        """The current model state (its terms cached until the state moves)."""
        if self._terms is None:
            self._terms = ChainState(self.chain, self.q, self.qd)
        return self._terms

    @property
    def displacement(self) -> np.ndarray:
        """S(q_model) relative to the controller's displacement reference [m]."""
        S_abs = self._S_abs if self._S_abs is not None else tendons(self.chain, self.terms).S
        return S_abs - self.controller.S_ref

    def midpoint_at(self, t: float) -> np.ndarray:
        """The model's midpoint at time t: interpolated in the substeps integrated so far, the
        current state's before the first period or past the newest substep."""
        ht = self._hist_t
        if ht.shape[0] == 0 or t > ht[-1] or t < ht[0]:
            if ht.shape[0] and t < ht[0]:
                return self._hist_x[0].copy()
            return task(self.chain, self.terms).x.copy()
        return np.array([np.interp(t, ht, self._hist_x[:, k]) for k in range(3)])

    def _remember(self, times: np.ndarray, x_model: np.ndarray) -> None:
        keep = self._hist_t >= times[-1] - HISTORY_SPAN
        self._hist_t = np.concatenate([self._hist_t[keep], times])
        self._hist_x = np.concatenate([self._hist_x[keep], x_model])

    def advance(self, t0: float, t1: float, x_measured: np.ndarray, reference: Reference,
                t_measured: float | None = None, t_model: float | None = None) -> ControlStep:
        """Integrate the model from t0 to t1 (substeps of at most dt) after the measurement
        x_measured taken at t_measured (default t0).

        The observer compares the measurement with the model's midpoint at t_model (default
        t_measured): the model time whose displacements the plant shows when it is measured.
        Returns the last control update, reported against the measurement: x the measured
        midpoint and x_d the reference at t_measured (what the law uses inside stays its own);
        the model state then sits at t1. On a non-finite model state the model is left where it
        was at t0 and ControllerFaultError is raised.
        """
        t_meas = float(t0 if t_measured is None else t_measured)
        t_seen = t_meas if t_model is None else float(t_model)
        span = float(t1) - float(t0)
        if span <= 0.0:
            raise ValueError(f"measurement period must be positive, got {span}")
        n_sub = max(1, int(np.ceil(span / self.dt - 1e-9)))
        if n_sub > self.max_substeps:
            raise ValueError(f"period {span} s needs {n_sub} substeps (> {self.max_substeps})")
        h = span / n_sub
        offset = None
        if self.observer.config.active:
            offset = self.observer.update(x_measured, self.midpoint_at(t_seen), t_meas)
        if self._fused:
            step = self._advance_fused(float(t0), h, n_sub, x_measured, reference, offset)
        else:
            step = self._advance_reference(float(t0), h, n_sub, x_measured, reference, offset)
        x = np.array(x_measured, dtype=float)
        x_d = np.asarray(reference(t_meas).x, dtype=float)
        step = replace(step, x=x, x_d=x_d, e=x_d - x)
        self.controller.last = step
        return step

    def _advance_reference(self, t0: float, h: float, n_sub: int, x_measured: np.ndarray,
                           reference: Reference, offset: np.ndarray | None) -> ControlStep:
        """advance() through ProjectedController.update, substep by substep."""
        ctrl = self.controller
        q_start, qd_start = self.q.copy(), self.qd.copy()
        times = t0 + h * np.arange(n_sub)
        x_model = np.zeros((n_sub, 3))
        step: ControlStep | None = None
        for k in range(n_sub):
            t = float(times[k])
            ch, terms = self.chain, self.terms
            x_model[k] = task(ch, terms).x
            x = x_measured if offset is None else x_model[k] + offset
            step = ctrl.update(t, terms, reference(t), x=x)
            force = tendon_force(ch, terms, step.u, self.linear_tendons)
            if self.integrator == "linear_implicit":
                Fv = kernel.control_velocity_jacobian(
                    ctrl.config, projector(ch, terms), np.ascontiguousarray(tendons(ch, terms).dS),
                    step.saturated) - ctrl.config.D
                M = dynamics.mass_matrix(ch, terms, self.theta)
                con = constraints(ch, terms)
                qdd = linalg.kkt_accelerations_general(
                    M - h * Fv, dynamics.free_force(ch, terms, self.theta) + force, con.A,
                    con.Adot_qd, con.e, terms.qd, self.baumgarte_time)
                qd_new = self.qd + h * qdd
                q_new = self.q + h * qd_new
                ctrl.record_applied(force + Fv @ (qd_new - self.qd))
            else:
                if not self.linear_tendons:
                    ctrl.record_applied(force)
                qdd = dynamics.accelerations(ch, terms, self.theta, force,
                                             self.baumgarte_time).qdd
                q_new, qd_new = integrators.step_state(compiled.INTEGRATOR_CODES[self.integrator],
                                                       self.q, self.qd, qdd, h)
            if not (np.all(np.isfinite(q_new)) and np.all(np.isfinite(qd_new))):
                self.q, self.qd, self._terms = q_start, qd_start, None
                raise ControllerFaultError(f"the controller's model diverged at t = {t:.6f} s")
            self.q, self.qd, self._terms = q_new, qd_new, None
        assert step is not None
        self._S_abs = None
        self._remember(times, x_model)
        return step

    def _advance_fused(self, t0: float, h: float, n_sub: int, x_measured: np.ndarray,
                       reference: Reference, offset: np.ndarray | None) -> ControlStep:
        """advance() through fused.run_model_period; the controller's memory is written back."""
        ctrl = self.controller
        times = t0 + h * np.arange(n_sub)
        x_d, xd_d = reference.positions_and_velocities(times)
        dt_first = ctrl.elapsed(t0)
        per = compiled.run_model_period(
            self._pk, ctrl.config, ctrl.memory, self.q, self.qd, self.theta, dt_first, h, x_d,
            xd_d, *((np.asarray(x_measured, dtype=float), compiled.X_MEASURED) if offset is None
                    else (offset, compiled.X_OBSERVED)), *self._task, self.baumgarte_time,
            compiled.INTEGRATOR_CODES[self.integrator], ctrl.allocator.previous.copy())
        last = per.last
        t_last = float(times[-1])
        if per.status == kernel.OK and not (np.isfinite(per.q).all()
                                            and np.isfinite(per.qd).all()):
            raise ControllerFaultError(f"the controller's model diverged in the period from "
                                       f"t = {t0:.6f} s")
        try:
            step = ctrl.finish_update(
                t_last, per.status, per.memory, x=last.x, x_d=x_d[-1].copy(), e=last.e,
                xd_r=last.xd_r, s=last.s, tau_p=last.tau_p, u_raw=last.u_raw, u=last.u,
                saturated=last.saturated, tau=last.tau, S=last.S_abs - ctrl.S_ref,
                counted=(per.events, per.previous),
                mass_true=lambda: dynamics.mass_matrix(
                    self.chain, ChainState(self.chain, per.q_last, per.qd_last), ctrl.theta_true))
        except ControllerFaultError as exc:
            raise ControllerFaultError(f"the controller's model diverged in the period from "
                                       f"t = {t0:.6f} s ({exc})") from None
        self.q, self.qd, self._terms = per.q, per.qd, None
        self._S_abs = per.S_end
        self._remember(times, per.x_model)
        return step


class DelayEstimate:
    """The loop's delay from capture to actuation: the median of the last ``window`` delays
    reported (ccr/command_applied: applied - stamp), the places of samples not reported yet
    held by ``initial``: the first few, which a graph's start makes late (a node's first
    messages), move it only once they are the window's majority."""

    def __init__(self, initial: float = 0.0, window: int = 25) -> None:
        if not (np.isfinite(initial) and initial >= 0.0):
            raise ValueError(f"initial delay must be >= 0 s, got {initial}")
        if window < 1:
            raise ValueError(f"delay window must hold at least one sample, got {window}")
        self.initial = float(initial)
        self.window = int(window)
        self.reset()

    def reset(self) -> None:
        self._samples: list[float] = []
        self.value = self.initial

    def add(self, delay: float) -> None:
        """One reported delay [s]; a non-finite or negative one (clocks out of step) is left
        out."""
        if not (np.isfinite(delay) and delay >= 0.0):
            return
        self._samples.append(float(delay))
        if len(self._samples) > self.window:
            del self._samples[0]
        prior = [self.initial] * (self.window - len(self._samples))
        self.value = float(np.median(self._samples + prior))

    @property
    def samples(self) -> int:
        return len(self._samples)


@dataclass(frozen=True)
class Shaper:
    """An input shaper: impulses of ``weights`` (summing to 1) at ``delays`` [s]; a command
    shaped by it is the weighted sum of the command at those delays. ``zvd`` is the zero
    vibration and derivative shaper of one mode: three impulses half a damped period apart,
    which leave no residual vibration of that mode and little of one 20 % away
    (cos^2(pi r / 2) of it undamped, r the frequency ratio: under 10 % for r = 0.8 to 1.2)."""

    delays: tuple[float, ...] = (0.0,)
    weights: tuple[float, ...] = (1.0,)

    @classmethod
    def zvd(cls, frequency: float, damping_ratio: float = 0.0) -> Shaper:
        """ZVD of a mode of ``frequency`` [Hz] and ``damping_ratio`` (0 <= zeta < 1)."""
        period, K = cls._mode(frequency, damping_ratio)
        w = np.array([1.0, 2.0 * K, K * K]) / (1.0 + K) ** 2
        return cls((0.0, 0.5 * period, period), tuple(float(v) for v in w))

    @classmethod
    def zv(cls, frequency: float, damping_ratio: float = 0.0) -> Shaper:
        """ZV of that mode: two impulses half a damped period apart, half as long as ZVD and
        less robust (|cos(pi r / 2)| of the vibration left undamped: 30 % at r = 0.8)."""
        period, K = cls._mode(frequency, damping_ratio)
        return cls((0.0, 0.5 * period), (1.0 / (1.0 + K), K / (1.0 + K)))

    @staticmethod
    def _mode(frequency: float, damping_ratio: float) -> tuple[float, float]:
        """(damped period [s], the ratio K of two half-periods' amplitudes)."""
        if not (np.isfinite(frequency) and frequency > 0.0):
            raise ValueError(f"shaper frequency must be positive, got {frequency}")
        if not 0.0 <= damping_ratio < 1.0:
            raise ValueError(f"shaper damping ratio must be in [0, 1), got {damping_ratio}")
        root = np.sqrt(1.0 - damping_ratio ** 2)
        return 1.0 / (frequency * root), float(np.exp(-damping_ratio * np.pi / root))

    def share(self, t: float, t_step: float) -> float:
        """The share of a step at ``t_step`` that the shaped command holds at ``t``."""
        return float(sum(w for w, d in zip(self.weights, self.delays, strict=True)
                         if t - d >= t_step))

    @property
    def mean_delay(self) -> float:
        """s, the weighted mean of the delays: the lag the shaping adds to a ramp."""
        return float(np.dot(self.weights, self.delays))


class ModelSource:
    """The `model` state source's update per measurement: the model clock, the horizon and the
    delay estimate around a ModelPropagator (shared by the node's core and the offline loop).

    Each measurement (t, x) integrates the model from where it stands to past t + aim, aim = T
    (the measurement period: the model's displacements at the end of the period are sent, as in
    the paper's scheme) plus, with ``compensate``, the measured delay from capture to actuation
    and the servos' lag: the displacement sent is the one the model has when the servos will
    have reached it, and the reference is previewed that far. With a ``shaper`` the
    displacement sent is the shaped one, centred on t + aim (the model integrated further by the
    shaper's mean delay), so that the plant's own mode with the displacements held
    (ccr_model.held_modes) is not rung by fast commands, the first step from rest included.
    A gap of more than ``max_period`` between measurements (or the first sample) restarts the
    model clock at the sample, or where the model already is if that is later.
    """

    def __init__(self, propagator: ModelPropagator, measurement_period: float = 0.04,
                 max_period: float = 0.2, compensate: bool = False, servo_lag: float = 0.0,
                 delay: DelayEstimate | None = None, tendon_stiffness: float = 0.0,
                 shaper: Shaper | None = None, servo_inverse: bool = False,
                 start_shaper: Shaper | None = None) -> None:
        if not measurement_period > 0.0:
            raise ValueError(f"measurement_period must be positive, got {measurement_period}")
        if not max_period >= measurement_period:
            raise ValueError(f"max_period ({max_period}) must be at least measurement_period "
                             f"({measurement_period})")
        if not (np.isfinite(servo_lag) and servo_lag >= 0.0):
            raise ValueError(f"servo lag must be >= 0 s, got {servo_lag}")
        self.propagator = propagator
        self.period = float(measurement_period)
        self.max_period = float(max_period)
        self.compensate = bool(compensate)
        self.servo_lag = float(servo_lag)
        self.delay = delay if delay is not None else DelayEstimate()
        if not (np.isfinite(tendon_stiffness) and tendon_stiffness >= 0.0):
            raise ValueError(f"tendon stiffness must be >= 0 N/m, got {tendon_stiffness}")
        self.tendon_stiffness = float(tendon_stiffness)
        self.shaper = shaper if shaper is not None else Shaper()
        self.start_shaper = start_shaper
        self.servo_inverse = bool(servo_inverse) and self.servo_lag > 0.0
        self.reset()

    def reset(self, q0: np.ndarray | None = None) -> None:
        if q0 is not None:
            self.propagator.reset(q0)
        self.t_model: float | None = None
        # the model's displacements at each measurement's aim plus the shaper's mean delay
        # (what is sent unshaped), by measurement time, as far back as the shaper reaches
        self._previews: list[tuple[float, np.ndarray]] = []
        self._first: tuple[float, np.ndarray] | None = None  # the first of them
        self.t_aim: float | None = None  # the model time the last preview was taken at, less
        # the shaper's mean delay
        self.delay.reset()

    @property
    def horizon(self) -> float:
        """s past a measurement's stamp at which the displacements sent are the model's (the
        shaped displacements' centre)."""
        if not self.compensate:
            return self.period
        return self.period + self.delay.value + self._lag_shift

    @property
    def _lag_shift(self) -> float:
        """s the servos' lag shifts the aim by: none where their inverse takes the lag."""
        return 0.0 if (self.servo_inverse and self.compensate) else self.servo_lag

    @property
    def plant_lead(self) -> float:
        """s by which the plant, when measured, is ahead of the model: a command computed for
        t + horizon acts from t + delay, reached after the servos' lag (or at the end of its
        period with their inverse), and is held for a period (half of it on average), so the
        plant at t shows the model at t + horizon - delay - servo lag - T/2 (t + T/2 with
        the compensation, t - delay - lag + T/2 without; the lag and the delay are the
        assumed ones either way)."""
        return self.horizon - self.delay.value - self._lag_shift - 0.5 * self.period

    def _preview_at(self, t: float) -> np.ndarray:
        """The unshaped displacement sent at measurement time t, linearly between
        measurements; the rest (zero) before the first."""
        times = [tk for tk, _ in self._previews]
        if t < times[0]:
            return np.zeros_like(self._previews[0][1])
        k = int(np.searchsorted(times, t, side="right")) - 1
        if k >= len(times) - 1:
            return self._previews[-1][1]
        (ta, Sa), (tb, Sb) = self._previews[k], self._previews[k + 1]
        return Sa + (t - ta) / (tb - ta) * (Sb - Sa)

    def _shaped(self, t: float) -> np.ndarray:
        """The shaped displacement at measurement time t: the previews at the shaper's
        delays, weighted."""
        S = sum(w * self._preview_at(t - d)
                for w, d in zip(self.shaper.weights, self.shaper.delays, strict=True))
        if self.start_shaper is None or self._first is None:
            return S
        # the first preview is a step from rest (the shaper's length is all it can gain on
        # it): the shaper's share of it replaced by the start shaper's, the motion after it
        # shaped as before (shaping is linear)
        t0, S0 = self._first
        return S + (self.start_shaper.share(t, t0) - self.shaper.share(t, t0)) * S0

    @property
    def displacement(self) -> np.ndarray:
        """The displacements to send: the model's S(q) at the aim, shaped (the previews of the
        last measurements, each the model's S at its aim plus the shaper's mean delay, summed
        at the shaper's delays), plus, with a tendon stiffness k, the stretch u / k of the
        tendons under the model's tensions u (the servo must pull that much more for the
        backbone to take S(q); 0: inextensible)."""
        prop = self.propagator
        if not self._previews:
            S = prop.displacement
        else:
            t = self._previews[-1][0]
            S = self._shaped(t)
            if self.servo_inverse and self.compensate:
                # the servo follows a held goal g as x' = a x + (1 - a) g over a period
                # (a = exp(-T / lag)): the goal that brings it from the last displacement
                # to this one by the period's end
                a = float(np.exp(-self.period / self.servo_lag))
                S = S + a / (1.0 - a) * (S - self._shaped(t - self.period))
        last = prop.controller.last
        if self.tendon_stiffness > 0.0 and last is not None:
            S = S + last.u / self.tendon_stiffness
        return S

    def update(self, t: float, x: np.ndarray, reference: Reference) -> ControlStep:
        """The model integrated after the measurement x taken at t (reference time, s)."""
        dt = self.propagator.dt
        # the aim moves on with the measurements, never back: a horizon that shrinks (a
        # smaller delay estimate) slows it down instead of sending an earlier state again
        aim = t + self.horizon
        if self._previews and self.t_aim is not None:
            aim = max(aim, self.t_aim)
        target = aim + self.shaper.mean_delay
        last_t = self._previews[-1][0] if self._previews else None
        if self.t_model is None or last_t is None:
            self.t_model = t  # the first sample: the model clock starts at it
        elif t - last_t > self.max_period:
            # a long gap in the measurements: the model clock restarts at the sample, never
            # behind where the model already is (the law's time only moves on). A horizon that
            # grew (a larger delay estimate) is no gap: the model is integrated the longer span
            self.t_model = max(t, self.t_model)
        if target - self.t_model < 0.5 * dt:
            target = self.t_model + dt
        step = self.propagator.advance(self.t_model, target, x, reference, t_measured=t,
                                       t_model=min(t + self.plant_lead, self.t_model))
        self.t_model = target
        self.t_aim = aim
        reach = self.shaper.delays[-1] + 2.0 * self.period
        self._previews = [(tk, S) for tk, S in self._previews if tk >= t - reach]
        self._previews.append((t, self.propagator.displacement))
        if self._first is None:
            self._first = self._previews[-1]
        return step
