"""The closed chain's configuration and velocity estimated from measured body-tip poses.

On the rig only the two arm tips carry markers. Their poses (world frame) give 12 numbers; the
chain has n = 16 coordinates bound by n_c = 12 loop-closure constraints e(q) = 0, so it moves on
a 4-dimensional manifold and the tips over-determine it. The estimate is the point of the
manifold whose tips are closest to the measured ones:

    minimize  sum_k |p_k(q) - p_k^m|^2 + w^2 |log(R_k^m^T R_k(q))|^2   subject to  e(q) = 0,

positions in m, rotation errors in rad times the weight w (m/rad, ``rotation_weight``), so every
residual row is in metres. With the tip twist Jacobians J_k (body frame, [angular; linear]) the
residual's rows linearize as d r_k = [w J_k,w; R_k J_k,v] dq. Each Gauss-Newton iteration solves
the linearized problem with the linearized constraint,

    minimize |r + J_r dq|  subject to  e + A dq = 0,

by dq = -A^+ e + N dz, where N spans the null space of A (from its SVD) and dz is the least
squares solution of (J_r N) dz = -(r - J_r A^+ e). The first term is a Newton step back onto the
manifold (de/dq = A at e = 0, constraints.constraints), the second the Gauss-Newton step along
it: one kinematics pass per iteration. Frames are warm-started from the previous estimate; the
first from the zero-tension equilibrium (ccr_model.statics) or the caller's q.

The state (q, qdot) comes from ManifoldAlphaBetaFilter: an alpha-beta (position-velocity)
tracker on the successive estimates with a critically damped double pole, its velocity kept
tangent to the manifold with P = I - A^+ A (Lemma 1 of the paper) and its configuration put back
on the manifold. docs/state_estimation.md gives the figures.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from . import se3
from .chain import ClosedChain
from .constraints import constraints, null_space_projector
from .fast import constraints as fast_constraints
from .fast import kinematics as fast_kinematics
from .state import ChainState
from .statics import solve_equilibrium

#: m/rad: rotation errors against position errors. A rigid fit of 4 markers 0.5 mm noisy has
#: about 0.25 mm of position and 15 mrad of rotation noise per tip; their ratio is 0.017 m/rad.
DEFAULT_ROTATION_WEIGHT = 0.02
#: Hz: the state filter's bandwidth (its double pole at exp(-2 pi f dt))
DEFAULT_FILTER_BANDWIDTH = 2.0


class MeasurementError(ValueError):
    """Measured tip poses are malformed; the message names the body and what was expected."""


@dataclass(frozen=True)
class ConfigurationEstimate:
    """One frame's configuration: q on the manifold and how well it explains the measurement.

    residual: RMS over the measured tips of the weighted pose error (m); position_rms (m) and
    rotation_rms (rad) split it; constraint_error: |e(q)|_inf. failed: the solve did not converge
    or left the tips farther than max_residual from any configuration; q is then the last good
    estimate (never non-finite).
    """

    q: np.ndarray
    residual: float
    position_rms: float
    rotation_rms: float
    constraint_error: float
    iterations: int
    seconds: float
    failed: bool


@dataclass(frozen=True)
class StateEstimate:
    """The estimated state (q, qdot) at one stamp, with the configuration fit behind it."""

    stamp: float
    q: np.ndarray
    qdot: np.ndarray
    fit: ConfigurationEstimate


def _tip_array(tips: Mapping[str, np.ndarray] | Sequence[np.ndarray], names: tuple[str, ...]
               ) -> np.ndarray:
    """(k, 4, 4) poses in the order of names, checked: shape, finite, a rigid motion."""
    if isinstance(tips, Mapping):
        missing = [n for n in names if n not in tips]
        if missing:
            raise MeasurementError(f"tip poses: no pose for {missing} (expected bodies "
                                   f"{list(names)}, got {list(tips)})")
        items = [(n, tips[n]) for n in names]
    else:
        if len(tips) != len(names):
            raise MeasurementError(f"tip poses: expected {len(names)} poses (bodies "
                                   f"{list(names)}), got {len(tips)}")
        items = list(zip(names, tips, strict=True))
    out = np.empty((len(names), 4, 4))
    for i, (name, g) in enumerate(items):
        g = np.asarray(g, dtype=float)
        if g.shape != (4, 4):
            raise MeasurementError(f"tip pose of '{name}': expected a 4x4 homogeneous matrix, "
                                   f"got shape {g.shape}")
        if not np.all(np.isfinite(g)):
            raise MeasurementError(f"tip pose of '{name}': contains non-finite values")
        R = g[:3, :3]
        if (np.abs(R.T @ R - np.eye(3)).max() > 1e-6 or np.linalg.det(R) < 0.0
                or np.abs(g[3] - [0.0, 0.0, 0.0, 1.0]).max() > 1e-12):
            raise MeasurementError(f"tip pose of '{name}': not a rigid motion (rotation block "
                                   "not orthonormal with det +1, or last row not [0 0 0 1])")
        out[i] = g
    return out


def _so3_right_jacobian_inv(phi: np.ndarray) -> np.ndarray:
    """J_r^-1(phi): log(exp(phi^) exp(w^)) = phi + J_r^-1(phi) w + O(|w|^2)."""
    theta = float(np.sqrt(phi @ phi))
    W = se3.hat3(phi)
    if theta < 1e-3:
        c = 1.0 / 12.0 + theta * theta / 720.0
    else:
        c = 1.0 / theta**2 - 0.5 / (theta * math.tan(0.5 * theta))
    return np.eye(3) + 0.5 * W + c * (W @ W)


def marker_sqrt_information(points: np.ndarray) -> np.ndarray:
    """S (6x6) with S^T S = (1/m) sum_i B_i^T B_i, B_i = [-p_i^, I]: the weight that makes
    |S delta| the RMS displacement of the m markers p_i (tip frame, m) when the tip moves by the
    small twist delta = [rotation; translation] in its own frame. Rigid fits of markers with
    equal isotropic noise make their pose errors Gaussian with information proportional to
    S^T S, so this weighting is the maximum-likelihood one for them."""
    P = np.asarray(points, dtype=float)
    if P.ndim != 2 or P.shape[1] != 3 or len(P) < 3 or not np.all(np.isfinite(P)):
        raise ValueError(f"marker template: expected (m >= 3, 3) finite points, got {P.shape}")
    info = np.zeros((6, 6))
    for p in P:
        B = np.hstack([-se3.hat3(p), np.eye(3)])
        info += B.T @ B
    info /= len(P)
    try:
        return np.linalg.cholesky(info).T
    except np.linalg.LinAlgError as exc:
        raise ValueError("marker template: the markers are collinear, their rigid fit does not "
                         "fix the rotation") from exc


class ConfigurationEstimator:
    """q on the constraint manifold from measured tip poses, warm-started frame to frame.

    chain: the closed chain (its backend sets the cost; "fast" is the compiled one).
    measured: names of the bodies whose tip poses are measured; default: every body with a
    fixed base (the rig's two arms). rotation_weight: m/rad (see the module docstring).
    q0: start of the first frame and after a failure; default: the zero-tension equilibrium.
    """

    def __init__(self, chain: ClosedChain, measured: Sequence[str] | None = None,
                 rotation_weight: float = DEFAULT_ROTATION_WEIGHT,
                 q0: np.ndarray | None = None,
                 tip_markers: Mapping[str, np.ndarray] | None = None,
                 max_iterations: int = 30, step_tolerance: float = 1e-5,
                 constraint_tolerance: float = 1e-10, max_residual: float = 0.01) -> None:
        self.chain = chain
        names = tuple(b.name for b in chain.bodies if not b.free_base) if measured is None \
            else tuple(measured)
        if not names:
            raise ValueError("measured: no body tips to estimate from")
        self.measured = names
        self.body_ids = [chain.body_index(n) for n in names]
        if not (math.isfinite(rotation_weight) and rotation_weight > 0.0):
            raise ValueError(f"rotation_weight: expected a positive number (m/rad), "
                             f"got {rotation_weight!r}")
        self.rotation_weight = float(rotation_weight)
        if tip_markers is None:
            S = np.diag([self.rotation_weight] * 3 + [1.0] * 3)
            self.sqrt_information = np.array([S] * len(names))
        else:
            missing = [n for n in names if n not in tip_markers]
            if missing:
                raise ValueError(f"tip_markers: no marker template for {missing}")
            self.sqrt_information = np.array([marker_sqrt_information(tip_markers[n])
                                              for n in names])
        self.max_iterations = int(max_iterations)
        self.step_tolerance = float(step_tolerance)
        self.constraint_tolerance = float(constraint_tolerance)
        self.max_residual = float(max_residual)
        if q0 is None:
            q0 = solve_equilibrium(chain).q
        q0 = np.asarray(q0, dtype=float)
        if q0.shape != (chain.n,) or not np.all(np.isfinite(q0)):
            raise ValueError(f"q0: expected {chain.n} finite coordinates, got shape {q0.shape}")
        self.q_start = q0.copy()
        self.q = q0.copy()
        self.warm = False
        self._rows = 6 * len(names)
        # the compiled path packs the chain once: build the estimator again after changing
        # the chain's joints or bases
        self._packed = chain.pack() if chain.backend == "fast" else None
        self._zero = np.zeros(chain.n)
        if self._packed is not None:
            nsteps = self._packed.nsteps  # nodes per body: the tip is the last
            self._tip_nodes = [(b, int(nsteps[b]), chain.bodies[b].ndof) for b in self.body_ids]

    def reset(self, q0: np.ndarray | None = None) -> None:
        """Start the next frame from q0 (default: the start configuration)."""
        self.q = (self.q_start if q0 is None else np.asarray(q0, dtype=float)).copy()
        self.warm = False

    def project(self, q: np.ndarray, max_iterations: int = 5) -> tuple[np.ndarray, np.ndarray]:
        """q moved onto the constraint manifold by Newton steps q <- q - A^+ e(q) (for a q near
        it, such as the filter's; the last iterate if |e| is still above the tolerance), and
        the projector P = I - A^+ A there."""
        q = np.asarray(q, dtype=float).copy()
        for _ in range(max_iterations + 1):
            if self._packed is not None:
                G, Jn, Jd = fast_kinematics.chain_kinematics(self._packed, q, self._zero)
                A, _, e = fast_constraints.constraint_terms(self._packed, G, Jn, Jd, self._zero)
            else:
                con = constraints(self.chain, ChainState(self.chain, q))
                A, e = con.A, con.e
            if float(np.abs(e).max()) < self.constraint_tolerance:
                break
            q -= np.linalg.lstsq(A, e, rcond=None)[0]
        return q, null_space_projector(A)

    def tip_residual(self, q: np.ndarray, tips: np.ndarray
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Weighted residual r (6k,), its Jacobian J_r (6k x n), A, e and the unweighted tip
        errors delta (k, 6) at q."""
        ch = self.chain
        if self._packed is not None:
            G, Jn, Jd = fast_kinematics.chain_kinematics(self._packed, q, self._zero)
            A, _, e = fast_constraints.constraint_terms(self._packed, G, Jn, Jd, self._zero)
            ends = [(G[b, node], Jn[b, node, :, :nb]) for b, node, nb in self._tip_nodes]
        else:
            state = ChainState(ch, q)
            con = constraints(ch, state)
            A, e = con.A, con.e
            ends = [(state.bodies[b].tip.g, state.bodies[b].tip.J) for b in self.body_ids]
        r = np.empty(self._rows)
        Jr = np.zeros((self._rows, ch.n))
        deltas = np.empty((len(self.body_ids), 6))
        for k, (b, g_m, (g, Jt)) in enumerate(zip(self.body_ids, tips, ends, strict=True)):
            R_m = g_m[:3, :3]
            Rrel = R_m.T @ g[:3, :3]
            # the model tip relative to the measured one, in the measured tip's frame
            delta = deltas[k]
            delta[:3] = se3.log_so3(Rrel)
            delta[3:] = R_m.T @ (g[:3, 3] - g_m[:3, 3])
            D = np.empty((6, Jt.shape[1]))
            D[:3] = _so3_right_jacobian_inv(delta[:3]) @ Jt[:3]
            D[3:] = Rrel @ Jt[3:]
            S = self.sqrt_information[k]
            r[6 * k:6 * k + 6] = S @ delta
            Jr[6 * k:6 * k + 6, ch.slices[b]] = S @ D
        return r, Jr, A, e, deltas

    def _summary(self, r: np.ndarray, deltas: np.ndarray) -> tuple[float, float, float]:
        k = len(self.body_ids)
        rot = float(np.sqrt(np.sum(deltas[:, :3] ** 2) / k))
        pos = float(np.sqrt(np.sum(deltas[:, 3:] ** 2) / k))
        return float(np.sqrt(r @ r / k)), pos, rot

    def estimate(self, tips: Mapping[str, np.ndarray] | Sequence[np.ndarray],
                 q_guess: np.ndarray | None = None) -> ConfigurationEstimate:
        """The configuration closest to the measured tips (a mapping body name -> 4x4 world
        pose, or the poses in the order of ``measured``), started from q_guess (default: the
        last estimate). If that start fails, the start configuration is tried once more.
        Raises MeasurementError on bad input."""
        t0 = time.perf_counter()
        g_m = _tip_array(tips, self.measured)
        q = self.q.copy()
        if q_guess is not None and self.warm:
            q_guess = np.asarray(q_guess, dtype=float)
            if q_guess.shape == q.shape and np.all(np.isfinite(q_guess)):
                q = q_guess.copy()
        starts = [q] if np.array_equal(q, self.q_start) else [q, self.q_start.copy()]
        total = 0
        for start in starts:
            q, ok, it, summary = self._solve(start, g_m)
            total += it
            if ok:
                self.q = q.copy()
                self.warm = True
                return ConfigurationEstimate(q, *summary, total, time.perf_counter() - t0,
                                             False)
        # keep the last good estimate (the start configuration if there was none)
        q_out = self.q.copy()
        return ConfigurationEstimate(q_out, *summary, total, time.perf_counter() - t0, True)

    def _solve(self, q: np.ndarray, g_m: np.ndarray
               ) -> tuple[np.ndarray, bool, int, tuple[float, float, float, float]]:
        """Gauss-Newton from q: (q, ok, iterations, (residual, position_rms, rotation_rms,
        constraint error)); the summary is finite (1e300 when unknown)."""
        converged = False
        it = 0
        r = e = deltas = None
        while it < self.max_iterations:
            r, Jr, A, e, deltas = self.tip_residual(q, g_m)
            if not (np.all(np.isfinite(r)) and np.all(np.isfinite(e))):
                break
            U, sv, Vt = np.linalg.svd(A, full_matrices=True)
            rank = int(np.sum(sv > 1e-9 * sv[0]))
            V_r, N = Vt[:rank].T, Vt[rank:].T
            # A^+ e through the SVD: V_r diag(1/s) U_r^T e
            dq_c = -V_r @ ((U[:, :rank].T @ e) / sv[:rank])
            JN = Jr @ N
            dz = np.linalg.lstsq(JN, -(r + Jr @ dq_c), rcond=None)[0]
            dq = dq_c + N @ dz
            it += 1
            q = q + dq
            if (float(np.abs(dq).max()) < self.step_tolerance
                    and float(np.abs(e).max()) < self.constraint_tolerance):
                # r and e are those before this last, negligible step
                converged = True
                break
        finite = (r is not None and np.all(np.isfinite(q)) and np.all(np.isfinite(r))
                  and np.all(np.isfinite(e)))
        if not finite:
            return q, False, it, (1e300, 1e300, 1e300, 1e300)
        residual, pos, rot = self._summary(r, deltas)
        summary = (residual, pos, rot, float(np.abs(e).max()))
        return q, converged and residual < self.max_residual, it, summary


def restore_constraints(chain: ClosedChain, q: np.ndarray, tolerance: float = 1e-12,
                        max_iterations: int = 20) -> np.ndarray:
    """The point of the constraint manifold near q: Newton steps q <- q - A^+ e(q), each the
    smallest correction that zeroes the linearized error. Raises RuntimeError if e stays above
    the tolerance."""
    q = np.asarray(q, dtype=float).copy()
    for _ in range(max_iterations):
        con = constraints(chain, ChainState(chain, q))
        e = con.e
        if float(np.abs(e).max()) < tolerance:
            return q
        q -= np.linalg.lstsq(con.A, e, rcond=None)[0]
    raise RuntimeError(f"restore_constraints: |e| = {float(np.abs(e).max()):.3e} after "
                       f"{max_iterations} Newton steps (q too far from the manifold)")


def alpha_beta_gains(bandwidth: float, dt: float) -> tuple[float, float]:
    """(alpha, beta) of the alpha-beta tracker whose error dynamics have the double pole
    p = exp(-2 pi bandwidth dt): z^2 - (2 - alpha - beta) z + (1 - alpha) = (z - p)^2."""
    p = math.exp(-2.0 * math.pi * bandwidth * dt)
    return 1.0 - p * p, (1.0 - p) ** 2


class ManifoldAlphaBetaFilter:
    """(q, qdot) from successive configuration estimates: an alpha-beta tracker on the manifold.

    Per frame at stamp t (dt = t - t_prev), with q_m the frame's configuration estimate:
        q_p = q_f + dt v                       (prediction)
        d   = q_m - q_p                        (innovation)
        q_f = project(q_p + alpha d),   v = P(q_m) (v + beta d / dt)
    with (alpha, beta) from alpha_beta_gains(bandwidth, dt), so the tracking error decays with a
    critically damped double pole at the bandwidth and a constant rate is tracked without
    steady-state error. P = I - A^+ A keeps v tangent to the manifold (A v = 0). ``project``
    (q -> (q on the manifold, P there); default none: q_f is left as it is and P is the caller's)
    puts q_f back on the manifold and gives P at q_f. The first frame, and any frame after a gap
    longer than max_gap (s) or a non-increasing stamp, restarts the filter at q_f = q_m, v = 0.
    """

    def __init__(self, n: int, bandwidth: float = DEFAULT_FILTER_BANDWIDTH,
                 max_gap: float = 0.5,
                 project: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]] | None = None
                 ) -> None:
        if not (math.isfinite(bandwidth) and bandwidth > 0.0):
            raise ValueError(f"bandwidth: expected a positive number (Hz), got {bandwidth!r}")
        if not (math.isfinite(max_gap) and max_gap > 0.0):
            raise ValueError(f"max_gap: expected a positive number (s), got {max_gap!r}")
        self.n = int(n)
        self.bandwidth = float(bandwidth)
        self.max_gap = float(max_gap)
        self.project = project
        self.reset()

    def reset(self) -> None:
        self.q_f: np.ndarray | None = None
        self.v = np.zeros(self.n)
        self.stamp: float | None = None

    def update(self, q: np.ndarray, P: np.ndarray | None, stamp: float) -> np.ndarray:
        """The velocity estimate after the configuration estimate q at stamp (s); the filtered
        configuration is then ``q_f``. P: the projector (ignored with ``project``)."""
        q = np.asarray(q, dtype=float)
        if q.shape != (self.n,) or not np.all(np.isfinite(q)):
            raise MeasurementError(f"state filter: expected {self.n} finite coordinates, "
                                   f"got shape {q.shape}")
        if not math.isfinite(stamp):
            raise MeasurementError(f"state filter: stamp must be finite, got {stamp!r}")
        dt = None if self.stamp is None else stamp - self.stamp
        if dt is None or dt <= 0.0 or dt > self.max_gap:
            self.q_f, self.v, self.stamp = q.copy(), np.zeros(self.n), stamp
            return self.v.copy()
        alpha, beta = alpha_beta_gains(self.bandwidth, dt)
        q_p = self.q_f + dt * self.v
        d = q - q_p
        q_f = q_p + alpha * d
        if self.project is not None:
            q_f, P = self.project(q_f)
        self.q_f = q_f
        v = self.v + (beta / dt) * d
        self.v = v if P is None else P @ v
        self.stamp = stamp
        return self.v.copy()


class ChainStateEstimator:
    """(q, qdot) of the chain per frame of measured tip poses: the fit, then the filter.

    qdot is the filter's v. q is the frame's fit, or with filtered_q the filter's q_f (on the
    manifold): less noise on a steady or slow motion, but a transient of millimetres when the
    filter starts on a moving chain or the motion accelerates hard (docs/state_estimation.md).
    """

    def __init__(self, chain: ClosedChain, measured: Sequence[str] | None = None,
                 rotation_weight: float = DEFAULT_ROTATION_WEIGHT,
                 filter_bandwidth: float = DEFAULT_FILTER_BANDWIDTH,
                 q0: np.ndarray | None = None, max_gap: float = 0.5,
                 tip_markers: Mapping[str, np.ndarray] | None = None,
                 filtered_q: bool = False) -> None:
        self.chain = chain
        self.filtered_q = bool(filtered_q)
        self.configuration = ConfigurationEstimator(chain, measured, rotation_weight, q0,
                                                    tip_markers)
        self.filter = ManifoldAlphaBetaFilter(chain.n, filter_bandwidth, max_gap,
                                              self.configuration.project)
        self._last_q: np.ndarray | None = None

    def update(self, tips: Mapping[str, np.ndarray] | Sequence[np.ndarray], stamp: float
               ) -> StateEstimate:
        """Fit the frame's tips and advance the filter. On a failed fit the state is the last
        good one with qdot = 0, and the filter restarts at the next good frame."""
        fit = self.configuration.estimate(tips)
        if fit.failed:
            self.filter.reset()
            q = fit.q if self._last_q is None else self._last_q
            return StateEstimate(stamp, q.copy(), np.zeros(self.chain.n), fit)
        qdot = self.filter.update(fit.q, None, stamp)
        if not self.filtered_q:
            # tangent at the fit, the q given out (the filter made it tangent at q_f)
            qdot = self.configuration.project(fit.q)[1] @ qdot
            self.filter.v = qdot.copy()
        self._last_q = (self.filter.q_f if self.filtered_q else fit.q).copy()
        return StateEstimate(stamp, self._last_q.copy(), qdot, fit)
