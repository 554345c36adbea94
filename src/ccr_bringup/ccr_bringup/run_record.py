"""One controlled run as arrays, from an offline `ccr-simulate --output run.npz` or from the
messages of a recorded graph run, so that both are analysed by the same code (no ROS here).

From messages, a sample is one controller update: the ControllerState and the TendonCommand
that carry the same stamp. Commands the controller re-sends while holding repeat the stamp of
the command they hold (ccr_controller/node.py), so they are one sample, not many.

Times are stamps (sim time for graph runs); the metrics count time from ``t0``, the start of
the controller's reference (its first update; 0 for an offline run), so the tail (t >= 2 s)
means the same in both. A simulated graph run also carries the sim's ground truth
(/ccr/plant_state): the error of the true midpoint, beside the measured one's.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ccr_common import topics
from ccr_common.stamps import to_ns
from ccr_controller.metrics import TAIL_START, rmse, run_metrics

_NPZ_KEYS = ("t", "x", "x_d", "e", "u", "S", "saturated", "theta_hat", "V")


class RunRecordError(ValueError):
    """A run file or message stream cannot be read as a run; the message says why."""


@dataclass
class RunRecord:
    """Histories of one run, one row per controller update (SI units)."""

    label: str
    t: np.ndarray          # (N,) s
    x: np.ndarray          # (N, 3) m, measured task point
    x_d: np.ndarray        # (N, 3) m
    e: np.ndarray          # (N, 3) m, x_d - x
    u: np.ndarray          # (N, m) N, tendon tensions
    S: np.ndarray          # (N, m) m, tendon displacements
    saturated: np.ndarray  # (N, m) bool
    theta_hat: np.ndarray  # (N, p)
    V: np.ndarray          # (N,) Lyapunov function (NaN where the true theta is unknown)
    mode: str = ""
    #: s, the time origin of the metrics: the controller's reference start
    t0: float = 0.0
    #: (K,) s and (K, 3) m: the true midpoint of the simulated plant (None: not recorded)
    plant_t: np.ndarray | None = None
    plant_x: np.ndarray | None = None

    def metrics(self, theta_true: np.ndarray | None = None) -> dict[str, float]:
        """Table III metrics and the fair report's (ccr_controller.metrics: the same code as
        ccr-simulate's), time counted from t0; the estimates are judged where the true
        parameters are given; with the plant's truth, its midpoint's errors too
        (true_midpoint_metrics)."""
        out = run_metrics(self.e, self.S, self.saturated, t=self.t - self.t0,
                          theta_hat=self.theta_hat, theta_true=theta_true)
        if self.plant_t is not None and self.plant_x is not None:
            out.update(true_midpoint_metrics(self.t, self.x_d, self.plant_t, self.plant_x,
                                             self.t0))
        return out

    def window(self, t0: float = -np.inf, t1: float = np.inf) -> RunRecord:
        """The samples with t0 <= t <= t1 (to skip a transient, or cut a run at its end); the
        time origin stays the run's."""
        keep = (self.t >= t0) & (self.t <= t1)
        fields = {k: getattr(self, k)[keep] for k in _NPZ_KEYS}
        plant: dict[str, np.ndarray | None] = {"plant_t": None, "plant_x": None}
        if self.plant_t is not None and self.plant_x is not None:
            pk = (self.plant_t >= t0) & (self.plant_t <= t1)
            plant = {"plant_t": self.plant_t[pk], "plant_x": self.plant_x[pk]}
        return RunRecord(self.label, mode=self.mode, t0=self.t0, **plant, **fields)


def true_midpoint_metrics(t: np.ndarray, x_d: np.ndarray, plant_t: np.ndarray,
                          plant_x: np.ndarray, t0: float = 0.0) -> dict[str, float | None]:
    """RMSE (full and tail, mm) of the true midpoint's error x_d - x_true over the controller's
    run: the plant samples within [t[0], t[-1]], x_d linearly interpolated between the
    controller's updates (its reference is smooth: at 25 Hz the interpolation error is far
    below a micrometre), the tail from t0 + TAIL_START. None where no sample is left."""
    t = np.asarray(t, dtype=float)
    plant_t = np.asarray(plant_t, dtype=float)
    plant_x = np.asarray(plant_x, dtype=float)
    out: dict[str, float | None] = {"true_rmse_mm": None, "true_tail_rmse_mm": None,
                                    "true_final_error_mm": None}
    if len(t) == 0 or len(plant_t) == 0:
        return out
    keep = (plant_t >= t[0]) & (plant_t <= t[-1])
    if not keep.any():
        return out
    tp, xp = plant_t[keep], plant_x[keep]
    desired = np.column_stack([np.interp(tp, t, np.asarray(x_d, dtype=float)[:, k])
                               for k in range(3)])
    e_mm = 1e3 * (desired - xp)
    out["true_rmse_mm"] = rmse(e_mm)
    tail = tp - t0 >= TAIL_START
    if tail.any():
        out["true_tail_rmse_mm"] = rmse(e_mm[tail])
    out["true_final_error_mm"] = float(np.linalg.norm(e_mm[-1]))
    return out


def from_npz(path: str | Path, label: str | None = None) -> RunRecord:
    """A run saved by `ccr-simulate --output` (ccr_controller.simulation.SimulationResult)."""
    path = Path(path)
    try:
        data = np.load(path)
    except (OSError, ValueError) as exc:
        raise RunRecordError(f"{path}: not a readable .npz run ({exc})") from None
    missing = [k for k in _NPZ_KEYS if k not in data.files]
    if missing:
        raise RunRecordError(f"{path}: not a ccr-simulate run (missing arrays {missing})")
    fields = {k: np.asarray(data[k]) for k in _NPZ_KEYS}
    fields["saturated"] = fields["saturated"].astype(bool)
    mode = str(data["mode"]) if "mode" in data.files else ""
    return RunRecord(label or path.stem, mode=mode, **fields)


def _xyz(p: Any) -> list[float]:
    return [float(p.x), float(p.y), float(p.z)]


def from_messages(states: Iterable[Any], commands: Iterable[Any], label: str,
                  plant_states: Iterable[Any] = ()) -> RunRecord:
    """Pair ccr_msgs/ControllerState and ccr_msgs/TendonCommand messages by stamp; the
    ccr_msgs/PlantState messages, if any, give the true midpoint."""
    by_stamp: dict[int, Any] = {}
    for c in commands:
        by_stamp.setdefault(to_ns(c.header.stamp), c)  # first of a held command's repeats
    rows: list[tuple[int, Any, Any]] = []
    seen: set[int] = set()
    for s in states:
        k = to_ns(s.header.stamp)
        if k in by_stamp and k not in seen:
            seen.add(k)
            rows.append((k, s, by_stamp[k]))
    if not rows:
        raise RunRecordError(f"{label}: no controller update with both a ControllerState and a "
                             "TendonCommand of the same stamp")
    rows.sort(key=lambda r: r[0])
    m = len(rows[0][2].tension)
    bad = [i for i, (_, _, c) in enumerate(rows)
           if len(c.tension) != m or len(c.displacement) != m or len(c.saturated) != m]
    if bad:
        raise RunRecordError(f"{label}: tendon command {bad[0]} has arrays of other lengths")
    states_ = [s for _, s, _ in rows]
    cmds = [c for _, _, c in rows]
    t = np.array([k for k, _, _ in rows], dtype=float) * 1e-9
    truth = sorted((to_ns(p.header.stamp), _xyz(p.midpoint)) for p in plant_states)
    plant_t = np.array([k for k, _ in truth], dtype=float) * 1e-9 if truth else None
    plant_x = np.array([x for _, x in truth]) if truth else None
    return RunRecord(
        label,
        t0=float(t[0]),
        plant_t=plant_t,
        plant_x=plant_x,
        t=t,
        x=np.array([_xyz(s.x) for s in states_]),
        x_d=np.array([_xyz(s.x_desired) for s in states_]),
        e=np.array([_xyz(s.error) for s in states_]),
        u=np.array([list(c.tension) for c in cmds], dtype=float),
        S=np.array([list(c.displacement) for c in cmds], dtype=float),
        saturated=np.array([list(c.saturated) for c in cmds], dtype=bool),
        theta_hat=np.array([list(s.theta_hat) for s in states_], dtype=float),
        V=np.array([float(s.lyapunov) for s in states_]),
        mode=str(states_[0].mode),
    )


def from_bag(path: str | Path, label: str | None = None) -> RunRecord:
    """A recorded graph run (an MCAP file or bag folder of ccr_recorder or ros2 bag record): its
    controller states and commands, and the plant's true states where the bag has them
    (simulation)."""
    from ccr_bringup.bag_format import BagError
    from ccr_bringup.bag_reader import BagReader

    path = Path(path)
    streams: dict[str, list[Any]] = {topics.CONTROLLER_STATE: [], topics.TENDON_COMMAND: [],
                                     topics.PLANT_STATE: []}
    try:
        reader = BagReader(path)
        recorded = reader.summary().topics
        # by relative name: a bag recorded in a namespace (/rig2/ccr/...) reads as one without
        found = {t: name for name in streams if (t := topics.find_recorded(recorded, name))}
        for m in reader.messages(list(found)) if found else ():
            streams[found[m.topic]].append(m.message)
    except BagError as exc:
        raise RunRecordError(str(exc)) from None
    except ValueError as exc:
        raise RunRecordError(f"{path}: {exc}") from None
    return from_messages(streams[topics.CONTROLLER_STATE], streams[topics.TENDON_COMMAND],
                         label or path.stem, streams[topics.PLANT_STATE])


def load_run(path: str | Path, label: str | None = None) -> RunRecord:
    """A run from a .npz (ccr-simulate), or a .mcap file or bag folder (a recorded graph run)."""
    suffix = Path(path).suffix.lower()
    if suffix == ".npz":
        return from_npz(path, label)
    if suffix == ".mcap" or Path(path).is_dir():
        return from_bag(path, label)
    raise RunRecordError(f"{path}: expected a .npz (ccr-simulate --output), a .mcap or a "
                         "rosbag2 bag folder (ccr_recorder, ros2 bag record) run")
