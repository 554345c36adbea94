"""Midpoint estimators: the rod's task point from the two measured arm-tip poses.

No ROS here. The rod's midpoint carries no marker; the paper reconstructs it from the two tip
poses. Two estimators:

- ``model``: the rod alone, as the system file describes it (same strain basis, quadrature and
  section), with a free 6-DOF base, clamped at both ends to the measured clamp poses: the rod
  base to arm 1's tip pose composed with joint 1's offset, the rod tip to arm 2's tip pose
  composed with joint 2's offset (both read from the system's joints). Its statics under gravity,
  F_g(q) - K q + A(q)^T lambda = 0 with the clamp errors e(q) = 0 (ccr_model.statics'
  equilibrium_residual, the same residual solve_equilibrium zeroes), is solved in the
  least-squares sense by damped Gauss-Newton over (q, lambda), warm-started from the previous
  frame. Least squares because the two clamps give 12 conditions on the rod's own coordinates
  (8 on the rig: 6 base + 2 constant curvatures), so measured, noisy clamp poses are not exactly
  compatible and the square Newton system of solve_equilibrium is singular. With the rig's
  basis the force rows are always met by the multipliers, so the answer is the configuration
  closest to both clamps (angular errors weighted by ``rotation_weight`` m/rad against the
  position errors) and does not depend on the rod's weight; a richer rod basis meets the clamps
  exactly and gravity then selects the shape. The task point (the system's task_point, the
  rod's X = 0.11 m) of that configuration is the estimate.
- ``chain``: the whole closed chain's configuration q fitted to both measured tip poses on the
  constraint manifold e(q) = 0 (ccr_model.configuration_estimate; the 4 free coordinates of the
  rig against the 12 numbers of the two poses), tip errors weighted by the information of each
  tip's marker fit when the marker templates are given (else rotation_weight m/rad), then
  filtered frame to frame by the manifold alpha-beta tracker (bandwidth filter_bandwidth), which
  gives the estimated chain state (q, qdot). The task point of that q is the estimate. A failed fit
  (no convergence, or tips more than 1 cm RMS from any configuration) falls back to the chord
  point, flagged, like ``model``.
- ``chord``: the point at the task point's arc fraction X / L on the straight line between the
  two clamp positions (for ablation, and the fallback when the model solve fails).
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ccr_model import dynamics, se3
from ccr_model.chain import BodyEnd, ClosedChain, FixedJoint, TaskPoint
from ccr_model.config import load_system
from ccr_model.configuration_estimate import DEFAULT_FILTER_BANDWIDTH, ChainStateEstimator
from ccr_model.constraints import constraints
from ccr_model.state import ChainState
from ccr_model.statics import equilibrium_residual
from ccr_model.task import task

ESTIMATORS: tuple[str, ...] = ("model", "chain", "chord")


class EstimatorConfigError(ValueError):
    """The system cannot give a rod clamped between two marked tips; the message says why."""


@dataclass(frozen=True)
class Clamp:
    """A rod end held by a marked body's tip: g_rod_end = g_tip(body) @ offset."""

    body: str
    offset: np.ndarray


@dataclass(frozen=True)
class ChainStateEstimate:
    """The chain state behind a ``chain`` estimate (q, qdot on the manifold) and its energies
    under the model (theta = inertia_scale x nominal)."""

    q: np.ndarray
    qdot: np.ndarray
    constraint_error: float  # |e(q)| (both joints stacked)
    kinetic_energy: float  # 1/2 qdot^T M(q) qdot, J
    potential_energy: float  # elastic + gravitational, J


@dataclass(frozen=True)
class Estimate:
    """One frame's estimate: task point (world, m), the method used and what it cost."""

    point: np.ndarray
    method: str
    seconds: float
    iterations: int = 0
    clamp_error: float = 0.0  # model: RMS clamp position error; chain: RMS tip error (m)
    converged: bool = True
    chain_state: ChainStateEstimate | None = None  # chain only


def rod_clamps(chain: ClosedChain) -> tuple[int, Clamp, Clamp]:
    """(rod body index, base clamp, tip clamp) of the task-point body, from the joints."""
    rod = chain.task_point.body
    clamps: dict[str, Clamp] = {}
    for joint in chain.joints:
        sides = [(joint.a, joint.b, True), (joint.b, joint.a, False)]
        for mine, other, mine_is_a in sides:
            if mine is None or mine.body != rod:
                continue
            if other is None or other.end != "tip":
                raise EstimatorConfigError(
                    f"joint '{joint.name}': the rod's {mine.end} must be clamped to a body's tip "
                    "(a measured tip pose); a world or base joint is not supported")
            # g_b = g_a g_off: rod on side b -> g_rod = g_other g_off; on side a -> g_off^-1
            offset = se3.inv(joint.offset) if mine_is_a else joint.offset.copy()
            if mine.end in clamps:
                raise EstimatorConfigError(f"the rod's {mine.end} is clamped twice")
            clamps[mine.end] = Clamp(chain.bodies[other.body].name, offset)
    if set(clamps) != {"base", "tip"}:
        raise EstimatorConfigError(
            f"body '{chain.bodies[rod].name}' (the task point's) must be clamped at both ends "
            f"to body tips; found clamps at {sorted(clamps)}")
    return rod, clamps["base"], clamps["tip"]


class ChordEstimator:
    """Task point on the straight line between the rod's clamp positions, at X / L."""

    name = "chord"

    def __init__(self, chain: ClosedChain) -> None:
        rod, self.base, self.tip = rod_clamps(chain)
        self.fraction = chain.task_point.X / chain.bodies[rod].length

    def clamp_poses(self, tips: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
        return tips[self.base.body] @ self.base.offset, tips[self.tip.body] @ self.tip.offset

    def warm_up(self) -> None:
        """Nothing to load before the first frame (the chain estimator has)."""

    def estimate(self, tips: dict[str, np.ndarray], stamp: float | None = None,
                 restart: bool = False) -> Estimate:
        """The frame's estimate (stamp and restart concern the chain estimator only)."""
        t0 = time.perf_counter()
        g0, g1 = self.clamp_poses(tips)
        p = g0[:3, 3] + self.fraction * (g1[:3, 3] - g0[:3, 3])
        return Estimate(p, self.name, time.perf_counter() - t0)


class RodModelEstimator(ChordEstimator):
    """The rod alone between the measured clamps, its statics solved in least squares."""

    name = "model"

    def __init__(self, chain: ClosedChain, inertia_scale: float = 1.0,
                 rotation_weight: float = 0.02, max_iterations: int = 20,
                 tolerance: float = 1e-9) -> None:
        super().__init__(chain)
        rod_index = chain.task_point.body
        rod = dataclasses.replace(chain.bodies[rod_index], free_base=True, seated=True,
                                  base_pose=np.eye(4))
        joints = [FixedJoint(a=BodyEnd(0, "base"), b=None, name="base clamp"),
                  FixedJoint(a=BodyEnd(0, "tip"), b=None, name="tip clamp")]
        self.chain = ClosedChain([rod], joints, [], TaskPoint(0, chain.task_point.X),
                                 chain.gravity, backend=chain.backend)
        self.body = rod
        self.theta = inertia_scale * self.chain.theta_nominal
        self.rotation_weight = float(rotation_weight)
        self.max_iterations = int(max_iterations)
        self.tolerance = float(tolerance)
        n, nc = self.chain.n, self.chain.n_c
        # residual rows: forces (1 m/N: met exactly by the multipliers on the rig's basis),
        # clamp errors [angular (rad) x rotation_weight; linear (m)] per clamp
        self._w = np.ones(n + nc)
        for j in range(2):
            self._w[n + 6 * j:n + 6 * j + 3] = self.rotation_weight
        self._strain = np.zeros(rod.n_strain)
        self._lam = np.zeros(nc)
        self._warm = False
        self._Jq: np.ndarray | None = None
        self.max_clamp_error = 0.01  # m, RMS over both clamps
        self._no_tension = np.zeros(0)
        # constant-curvature start: strain coefficients whose angular strain is closest to k
        self._phi_w = rod.phi_quad[:, :3, :].reshape(-1, rod.n_strain)

    def reset(self) -> None:
        self._warm = False

    def _residual(self, q: np.ndarray, lam: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        r, A = equilibrium_residual(self.chain, q, lam, self._no_tension, 1.0, self.theta)
        return self._w * r, A

    def _start(self, g0: np.ndarray, g1: np.ndarray) -> np.ndarray:
        if self._warm:
            return self._strain.copy()
        k = se3.log_so3(g0[:3, :3].T @ g1[:3, :3]) / self.body.length
        return np.linalg.lstsq(self._phi_w, np.tile(k, self.body.quadrature_points),
                               rcond=None)[0]

    def estimate(self, tips: dict[str, np.ndarray], stamp: float | None = None,
                 restart: bool = False) -> Estimate:
        t0 = time.perf_counter()
        g0, g1 = self.clamp_poses(tips)
        # this frame's rod: the free base starts on the measured arm-1 clamp, the clamps are
        # the measured poses (a new chain: ClosedChain is immutable)
        self.body = dataclasses.replace(self.body, base_pose=g0)
        clamps = [dataclasses.replace(j, world_pose=g)
                  for j, g in zip(self.chain.joints, (g0, g1), strict=True)]
        ch = self.chain = self.chain.replace(bodies=[self.body], joints=clamps)
        n, nc = ch.n, ch.n_c
        q = np.concatenate([np.zeros(6), self._start(g0, g1)])
        lam = self._lam.copy() if self._warm else np.zeros(nc)
        r, A = self._residual(q, lam)
        cost = float(r @ r)
        mu = 1e-6
        it = 0
        converged = False
        # The q-columns of the Jacobian (forward differences) are reused from the last
        # iteration, also across frames, and recomputed only when a step with them fails:
        # between frames the configuration moves little, so this saves most residual calls.
        Jq = self._Jq if self._warm else None
        fresh = False
        while it < self.max_iterations:
            it += 1
            if Jq is None:
                Jq, fresh = self._jacobian_q(q, lam, r), True
            J = np.zeros((n + nc, n + nc))
            J[:, :n] = Jq
            J[:n, n:] = self._w[:n, None] * A.T
            g = J.T @ r
            JtJ = J.T @ J
            improved = False
            while mu < 1e8:
                step = np.linalg.solve(JtJ + mu * np.diag(np.diag(JtJ) + 1e-12), -g)
                q_new, lam_new = q + step[:n], lam + step[n:]
                r_new, A_new = self._residual(q_new, lam_new)
                cost_new = float(r_new @ r_new)
                if np.isfinite(cost_new) and cost_new <= cost:
                    improved = True
                    mu = max(mu / 10.0, 1e-12)
                    break
                if not fresh:
                    break  # retry with a fresh Jacobian before damping more
                mu *= 10.0
            if not improved:
                if not fresh:
                    Jq = None
                    continue
                converged = True  # no descent left even with a fresh Jacobian: a minimum
                break
            fresh = False
            # a coordinate step of 1e-9 (rad, m, 1/m) moves the task point by ~1e-10 m
            small = (float(np.abs(step[:n]).max()) < 1e-9
                     or cost - cost_new < self.tolerance * max(cost, 1e-30))
            q, lam, r, A, cost = q_new, lam_new, r_new, A_new, cost_new
            if small or cost < 1e-24:
                converged = True
                break
        lin = np.concatenate([r[n + 3:n + 6], r[n + 9:n + 12]])
        clamp_error = float(np.sqrt(lin @ lin / 2.0))  # RMS clamp position error (m)
        # clamps centimetres away from any rod shape: the model does not describe the scene
        converged = converged and clamp_error < self.max_clamp_error
        ok = converged and np.all(np.isfinite(q))
        if not ok:
            self._warm = False
            fallback = super().estimate(tips)
            return Estimate(fallback.point, "chord", time.perf_counter() - t0, it,
                            float("nan"), False)
        self._strain = q[6:].copy()
        self._lam = lam.copy()
        self._Jq = Jq
        self._warm = True
        point = task(ch, ChainState(ch, q)).x
        return Estimate(point, self.name, time.perf_counter() - t0, it, clamp_error, True)

    def _jacobian_q(self, q: np.ndarray, lam: np.ndarray, r: np.ndarray) -> np.ndarray:
        n = self.chain.n
        h = 1e-7
        Jq = np.empty((len(r), n))
        for i in range(n):
            dq = np.zeros(n)
            dq[i] = h
            Jq[:, i] = (self._residual(q + dq, lam)[0] - r) / h
        return Jq


class ChainEstimator(ChordEstimator):
    """The whole chain's configuration fitted to both tips; its task point and its state.

    The tips are those of the bodies the rod is clamped to. tip_markers (body -> template points
    in the tip frame, m) weights each tip's error by its marker fit's information; without it
    rotation_weight (m/rad) does. The first frame starts from the chain's zero-tension
    equilibrium, every later one from the last estimate. inertia_scale only scales the
    energies reported with the state (the fit is kinematic).
    """

    name = "chain"

    def __init__(self, chain: ClosedChain, inertia_scale: float = 1.0,
                 rotation_weight: float = 0.02,
                 tip_markers: dict[str, np.ndarray] | None = None,
                 filter_bandwidth: float = DEFAULT_FILTER_BANDWIDTH) -> None:
        super().__init__(chain)
        self.chain = chain
        self.theta = inertia_scale * chain.theta_nominal
        measured = (self.base.body, self.tip.body)
        markers = None if tip_markers is None else {b: tip_markers[b] for b in measured}
        self.state = ChainStateEstimator(chain, measured, rotation_weight, filter_bandwidth,
                                         tip_markers=markers)
        self._last_stamp = 0.0

    def reset(self) -> None:
        self.state.configuration.reset()
        self.state.filter.reset()

    def warm_up(self) -> None:
        """One fit of the tips as they are at the start configuration, then reset(): the first
        frame of a run is then as fast as the others (its kernels loaded, its paths taken once)
        instead of several times slower, at the moment the controller's first answer waits
        for it."""
        start = ChainState(self.chain, self.state.configuration.q_start)
        names = [b.name for b in self.chain.bodies]
        tips = {name: bk.tip.g for name, bk in zip(names, start.bodies, strict=True)
                if name in (self.base.body, self.tip.body)}
        self.estimate(tips, stamp=0.0)
        self.reset()
        self._last_stamp = 0.0

    def estimate(self, tips: dict[str, np.ndarray], stamp: float | None = None,
                 restart: bool = False) -> Estimate:
        """stamp (s): the frame's time for the state filter (None: 0.04 s after the last);
        restart: the frame does not follow the last one (the filter starts again from it)."""
        t0 = time.perf_counter()
        stamp = self._last_stamp + 0.04 if stamp is None else float(stamp)
        self._last_stamp = stamp
        if restart:
            self.state.filter.reset()
        st = self.state.update(tips, stamp)
        fit = st.fit
        if fit.failed:
            fallback = super().estimate(tips)
            return Estimate(fallback.point, "chord", time.perf_counter() - t0, fit.iterations,
                            float("nan"), False)
        ch = self.chain
        kin = ChainState(ch, st.q, st.qdot)
        point = task(ch, kin).x
        e = constraints(ch, kin).e
        state = ChainStateEstimate(st.q.copy(), st.qdot.copy(), float(np.linalg.norm(e)),
                                   dynamics.kinetic_energy(ch, kin, self.theta),
                                   dynamics.potential_energy(ch, kin, self.theta))
        return Estimate(point, self.name, time.perf_counter() - t0, fit.iterations,
                        fit.position_rms, True, state)


def make_estimator(kind: str, system: str | Path | ClosedChain, inertia_scale: float = 1.0,
                   rotation_weight: float = 0.02,
                   tip_markers: dict[str, np.ndarray] | None = None,
                   filter_bandwidth: float = DEFAULT_FILTER_BANDWIDTH) -> ChordEstimator:
    """The estimator ``kind`` ('model', 'chain' or 'chord') for the system (a path or a loaded
    chain); tip_markers and filter_bandwidth concern 'chain' only."""
    chain = system if isinstance(system, ClosedChain) else load_system(system)
    if kind == "model":
        return RodModelEstimator(chain, inertia_scale, rotation_weight)
    if kind == "chain":
        return ChainEstimator(chain, inertia_scale, rotation_weight, tip_markers,
                              filter_bandwidth)
    if kind == "chord":
        return ChordEstimator(chain)
    raise ValueError(f"unknown estimator '{kind}' (choose from {list(ESTIMATORS)})")
