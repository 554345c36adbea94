"""Desired midpoint trajectories x_d(t) with their first two time derivatives.

The scenarios of the paper's Section V (regulation target of V-A, sums of sines of V-B) plus user
trajectories read from YAML: a constant point, per-axis sums of sines, or waypoints joined by
minimum-jerk or cubic (C2 spline) segments. Everything is in SI units (m, s, rad/s).

YAML form (one top-level key ``trajectory``)::

    trajectory:
      type: constant
      position: [0.3156, 0.0182, 0.3316]

    trajectory:
      type: sum_of_sines           # axis(t) = sum_k a_k sin(omega_k t + phi_k) + offset
      x: {offset: 0.3146, terms: [{amplitude: 1.07e-4, omega: 1.0, phase: 1.517}]}
      y: {offset: -0.005173, terms: [{amplitude: -0.01554, omega: 1.0, phase: 1.534}]}
      z: {offset: 0.3323}          # an axis without terms is constant

    trajectory:
      type: waypoints
      interpolation: minimum_jerk  # or cubic
      points:
        - {t: 0.0, position: [0.3145, 0.0, 0.3509]}
        - {t: 2.0, position: [0.3156, 0.0182, 0.3316]}

Every error names the file, the key and what was expected.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from ccr_model.yaml_keys import KeyReader

#: Regulation target of Section V-A [m].
REGULATION_TARGET = np.array([0.3156, 0.0182, 0.3316])

#: Constants of the Section V-B tracking trajectory [m, rad]; the k-th harmonic has omega = k rad/s.
TRACKING_CONSTANTS: dict[str, float] = {
    "a_x1": 0.000107, "a_x2": 0.00008, "c_x": 0.3146,
    "a_y": -0.01554, "c_y": -0.005173,
    "a_z1": -0.000344, "a_z2": -0.000257, "c_z": 0.3323,
    "phi_x1": 1.517, "phi_x2": 1.458, "phi_y": 1.534, "phi_z1": 1.533, "phi_z2": 1.492,
}

#: Where the paper's model rests (zero tension), as its references imply: the tracking centre
#: (c_x, c_z) with y = 0 by the rig's symmetry [m]. Used to re-express the scenarios relative to
#: another model's rest midpoint (reference frame "equilibrium").
PAPER_REST_MIDPOINT = np.array([0.3146, 0.0, 0.3323])

REFERENCE_FRAMES = ("paper", "equilibrium")

AXES = ("x", "y", "z")
TYPES = ("constant", "sum_of_sines", "waypoints")
INTERPOLATIONS = ("minimum_jerk", "cubic")


class ReferenceConfigError(ValueError):
    """A trajectory description is malformed; the message names the source and the key."""


@dataclass(frozen=True)
class ReferenceSample:
    """x_d, xdot_d and xddot_d at one time [m, m/s, m/s^2]."""

    x: np.ndarray
    xd: np.ndarray
    xdd: np.ndarray


class Reference:
    """A desired trajectory; subclasses implement sample(t)."""

    kind = "reference"

    def sample(self, t: float) -> ReferenceSample:
        raise NotImplementedError

    def __call__(self, t: float) -> ReferenceSample:
        return self.sample(float(t))

    def positions_and_velocities(self, ts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """x_d and xdot_d at every time of ts, (len(ts), 3) each: the model source samples
        every substep of a period at once (one call instead of one per substep)."""
        samples = [self.sample(float(t)) for t in ts]
        return (np.array([smp.x for smp in samples]).reshape(-1, 3),
                np.array([smp.xd for smp in samples]).reshape(-1, 3))


class ConstantReference(Reference):
    """x_d = const, zero derivatives (regulation)."""

    kind = "constant"

    def __init__(self, position: np.ndarray) -> None:
        self.position = np.array(position, dtype=float).reshape(3)

    def sample(self, t: float) -> ReferenceSample:
        return ReferenceSample(self.position.copy(), np.zeros(3), np.zeros(3))

    def positions_and_velocities(self, ts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        k = len(ts)
        return np.tile(self.position, (k, 1)), np.zeros((k, 3))


@dataclass(frozen=True)
class SineTerm:
    amplitude: float
    omega: float  # rad/s
    phase: float  # rad


class SumOfSinesReference(Reference):
    """Per axis x_i(t) = sum_k a_k sin(omega_k t + phi_k) + c_i, derivatives analytic."""

    kind = "sum_of_sines"

    def __init__(self, offsets: np.ndarray, terms: list[list[SineTerm]]) -> None:
        self.offsets = np.array(offsets, dtype=float).reshape(3)
        if len(terms) != 3:
            raise ValueError("one list of sine terms per axis is needed")
        self.terms = [list(t) for t in terms]

    def sample(self, t: float) -> ReferenceSample:
        x = self.offsets.copy()
        xd = np.zeros(3)
        xdd = np.zeros(3)
        for i, axis_terms in enumerate(self.terms):
            for term in axis_terms:
                arg = term.omega * t + term.phase
                x[i] += term.amplitude * np.sin(arg)
                xd[i] += term.amplitude * term.omega * np.cos(arg)
                xdd[i] -= term.amplitude * term.omega**2 * np.sin(arg)
        return ReferenceSample(x, xd, xdd)

    def positions_and_velocities(self, ts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        t = np.asarray(ts, dtype=float)
        x = np.tile(self.offsets, (t.shape[0], 1))
        xd = np.zeros_like(x)
        for i, axis_terms in enumerate(self.terms):
            for term in axis_terms:
                arg = term.omega * t + term.phase
                x[:, i] += term.amplitude * np.sin(arg)
                xd[:, i] += term.amplitude * term.omega * np.cos(arg)
        return x, xd


class WaypointReference(Reference):
    """Waypoints (t_i, p_i) joined smoothly; the first point is held before t_0, the last after.

    minimum_jerk: each segment is the quintic with zero velocity and acceleration at both ends,
    p = p_i + (p_{i+1} - p_i)(10 s^3 - 15 s^4 + 6 s^5), s = (t - t_i)/(t_{i+1} - t_i): the motion
    stops at every waypoint. cubic: a C2 cubic spline through all points with zero end velocities
    (clamped), so intermediate waypoints are passed without stopping.
    """

    kind = "waypoints"

    def __init__(self, times: np.ndarray, points: np.ndarray,
                 interpolation: str = "minimum_jerk") -> None:
        self.times = np.array(times, dtype=float).reshape(-1)
        self.points = np.array(points, dtype=float).reshape(-1, 3)
        if len(self.times) != len(self.points) or len(self.times) < 1:
            raise ValueError("waypoints need as many times as points, at least one")
        if np.any(np.diff(self.times) <= 0.0):
            raise ValueError("waypoint times must be strictly increasing")
        if interpolation not in INTERPOLATIONS:
            raise ValueError(f"interpolation must be one of {INTERPOLATIONS}")
        self.interpolation = interpolation
        self._spline = None
        if interpolation == "cubic" and len(self.times) >= 2:
            from scipy.interpolate import CubicSpline

            self._spline = CubicSpline(self.times, self.points, axis=0, bc_type="clamped")

    def sample(self, t: float) -> ReferenceSample:
        zero = np.zeros(3)
        if len(self.times) == 1 or t <= self.times[0]:
            return ReferenceSample(self.points[0].copy(), zero, zero.copy())
        if t >= self.times[-1]:
            return ReferenceSample(self.points[-1].copy(), zero, zero.copy())
        if self._spline is not None:
            return ReferenceSample(self._spline(t), self._spline(t, 1), self._spline(t, 2))
        i = int(np.searchsorted(self.times, t, side="right")) - 1
        t0, t1 = self.times[i], self.times[i + 1]
        h = t1 - t0
        s = (t - t0) / h
        dp = self.points[i + 1] - self.points[i]
        shape = 10 * s**3 - 15 * s**4 + 6 * s**5
        dshape = (30 * s**2 - 60 * s**3 + 30 * s**4) / h
        ddshape = (60 * s - 180 * s**2 + 120 * s**3) / h**2
        return ReferenceSample(self.points[i] + dp * shape, dp * dshape, dp * ddshape)


class ShiftedReference(Reference):
    """Another reference moved by a constant offset [m]."""

    def __init__(self, base: Reference, offset: np.ndarray) -> None:
        self.base = base
        self.offset = np.array(offset, dtype=float).reshape(3)
        self.kind = base.kind

    def sample(self, t: float) -> ReferenceSample:
        b = self.base.sample(t)
        return ReferenceSample(b.x + self.offset, b.xd, b.xdd)

    def positions_and_velocities(self, ts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        x, xd = self.base.positions_and_velocities(ts)
        return x + self.offset, xd


# ---------------------------------------------------------------------------- the paper's scenarios
def regulation_reference() -> ConstantReference:
    """Section V-A: x_d = (315.6, 18.2, 331.6) mm."""
    return ConstantReference(REGULATION_TARGET)


def tracking_reference() -> SumOfSinesReference:
    """Section V-B: x_d, z_d = sum_{k=1,2} a_k sin(k t + phi_k) + c; y_d = a_y sin(t + phi_y) + c_y.
    """
    c = TRACKING_CONSTANTS
    terms = [
        [SineTerm(c["a_x1"], 1.0, c["phi_x1"]), SineTerm(c["a_x2"], 2.0, c["phi_x2"])],
        [SineTerm(c["a_y"], 1.0, c["phi_y"])],
        [SineTerm(c["a_z1"], 1.0, c["phi_z1"]), SineTerm(c["a_z2"], 2.0, c["phi_z2"])],
    ]
    return SumOfSinesReference(np.array([c["c_x"], c["c_y"], c["c_z"]]), terms)


def scenario_reference(name: str, frame: str = "paper",
                       rest_midpoint: np.ndarray | None = None) -> Reference:
    """The scenario's reference in the paper's absolute coordinates (frame "paper"), or moved by
    rest_midpoint - PAPER_REST_MIDPOINT (frame "equilibrium"), so that it asks the model for the
    same motion relative to its own zero-tension rest state as the paper asks of its model."""
    if name == "regulation":
        ref: Reference = regulation_reference()
    elif name == "tracking":
        ref = tracking_reference()
    else:
        raise ValueError(f"unknown scenario '{name}', expected 'regulation' or 'tracking'")
    if frame == "paper":
        return ref
    if frame == "equilibrium":
        if rest_midpoint is None:
            raise ValueError("reference frame 'equilibrium' needs the model's rest midpoint")
        return ShiftedReference(ref, np.asarray(rest_midpoint, float) - PAPER_REST_MIDPOINT)
    raise ValueError(f"unknown reference frame '{frame}', expected one of {REFERENCE_FRAMES}")


# ---------------------------------------------------------------------------- YAML
class _Reader(KeyReader):
    def __init__(self, source: str) -> None:
        super().__init__(source, ReferenceConfigError)

    def point(self, value: Any, key: str) -> np.ndarray:
        if not isinstance(value, list | tuple) or len(value) != 3:
            raise self.fail(key, "a list of 3 numbers [x, y, z] in m", value)
        return self.vector(value, key, 3)


def reference_from_dict(data: Any, source: str = "<trajectory>") -> Reference:
    """Build a Reference from the parsed YAML mapping ``{trajectory: {...}}``."""
    r = _Reader(source)
    top = r.mapping(data, "<top>", {"trajectory"}, {"trajectory"})
    tr = top["trajectory"]
    if not isinstance(tr, dict):
        raise r.fail("trajectory", "a mapping", tr)
    kind = tr.get("type")
    if kind not in TYPES:
        raise r.fail("trajectory.type", f"one of {list(TYPES)}", kind)
    if kind == "constant":
        m = r.mapping(tr, "trajectory", {"type", "position"}, {"position"})
        return ConstantReference(r.point(m["position"], "trajectory.position"))
    if kind == "sum_of_sines":
        m = r.mapping(tr, "trajectory", {"type", *AXES}, set(AXES))
        offsets = np.zeros(3)
        terms: list[list[SineTerm]] = []
        for i, axis in enumerate(AXES):
            key = f"trajectory.{axis}"
            ax = r.mapping(m[axis], key, {"offset", "terms"}, {"offset"})
            offsets[i] = r.number(ax["offset"], f"{key}.offset")
            raw_terms = ax.get("terms", []) or []
            if not isinstance(raw_terms, list):
                raise r.fail(f"{key}.terms", "a list of {amplitude, omega, phase}", raw_terms)
            axis_terms = []
            for k, raw in enumerate(raw_terms):
                tk = f"{key}.terms[{k}]"
                tm = r.mapping(raw, tk, {"amplitude", "omega", "phase"}, {"amplitude", "omega"})
                omega = r.number(tm["omega"], f"{tk}.omega")
                axis_terms.append(SineTerm(r.number(tm["amplitude"], f"{tk}.amplitude"), omega,
                                           r.number(tm.get("phase", 0.0), f"{tk}.phase")))
            terms.append(axis_terms)
        return SumOfSinesReference(offsets, terms)
    m = r.mapping(tr, "trajectory", {"type", "interpolation", "points"}, {"points"})
    interpolation = m.get("interpolation", "minimum_jerk")
    if interpolation not in INTERPOLATIONS:
        raise r.fail("trajectory.interpolation", f"one of {list(INTERPOLATIONS)}", interpolation)
    raw_points = m["points"]
    if not isinstance(raw_points, list) or not raw_points:
        raise r.fail("trajectory.points", "a non-empty list of {t, position}", raw_points)
    times, points = [], []
    for k, raw in enumerate(raw_points):
        pk = f"trajectory.points[{k}]"
        pm = r.mapping(raw, pk, {"t", "position"}, {"t", "position"})
        t = r.number(pm["t"], f"{pk}.t")
        if times and t <= times[-1]:
            raise r.fail(f"{pk}.t", f"a time after the previous waypoint's {times[-1]}", pm["t"])
        times.append(t)
        points.append(r.point(pm["position"], f"{pk}.position"))
    return WaypointReference(np.array(times), np.array(points), interpolation)


def load_reference(path: str | Path) -> Reference:
    """Read and validate a trajectory YAML file."""
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise ReferenceConfigError(f"{path}: cannot read the trajectory file ({exc.strerror})"
                                   ) from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise ReferenceConfigError(f"{path}: not valid YAML ({exc})") from None
    return reference_from_dict(data, str(path))
