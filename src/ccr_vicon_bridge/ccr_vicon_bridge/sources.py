"""Capture sources without ROS: markers from the Vicon DataStream SDK (optional) or a CSV replay,
and rigid-body poses from any system the ``motioncapture`` wheel speaks to.

A source hands out raw capture frames: labels, positions in millimetres (the Vicon unit,
docs/hardware.md), occlusion flags and the capture's frame number. ``to_metres`` is the one
place the unit changes; occluded markers leave it as (0, 0, 0) with the flag set (the MarkerArray
convention).

Backends:

- ``DataStreamSource``: the Vicon DataStream SDK through the optional PyPI wrapper
  ``pyvicon-datastream`` (imported lazily; its build fetches Boost at install time, which fails
  on this machine, so it is not a dependency). The client API used: ``PyViconDatastream()``,
  ``connect(host) -> Result``, ``is_connected()``, ``enable_marker_data()``,
  ``get_frame() -> Result``, ``get_frame_number()``, ``get_subject_count()``,
  ``get_subject_name(i)``, ``get_marker_count(subject)``, ``get_marker_name(subject, i)``,
  ``get_marker_global_translation(subject, marker) -> (x, y, z) mm or None``. The wrapper
  drops the SDK's occluded flag; the SDK reports an occluded marker at (0, 0, 0), so a marker
  reading None or exactly zero is taken as occluded. A lost connection is retried with
  exponential backoff.
- ``MotionCaptureSource``: rigid-body poses (one per subject) through ``motioncapture``, the
  Python binding of libmotioncapture (Vicon, OptiTrack, Qualisys, VRPN, NOKOV, ... and a
  ``mock`` system): ``connect(type, {"hostname": host, ...})``, ``waitForNextFrame()``,
  ``rigidBodies`` (name -> ``position`` in m, ``rotation`` quaternion w, x, y, z).
- ``CsvSource``: a recorded capture, one row per frame: ``frame_number`` then
  ``<name>_x, <name>_y, <name>_z`` per marker (mm); an empty or all-zero triple is occluded.
"""

from __future__ import annotations

import csv
import math
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from ccr_model import se3

MM = 1e-3


class SourceError(RuntimeError):
    """The source cannot run (missing backend, unreadable file); the message says what to do."""


@dataclass(frozen=True)
class RawFrame:
    """One capture frame as the capture system gives it (positions in mm)."""

    names: tuple[str, ...]
    positions_mm: np.ndarray  # (n, 3)
    occluded: np.ndarray  # (n,) bool
    frame_number: int


class MarkerSource(Protocol):
    """What the source node needs from a backend."""

    def connect(self) -> None: ...

    def next_frame(self) -> RawFrame | None:
        """The next frame, or None when there is none now (not connected, no new frame)."""
        ...

    def close(self) -> None: ...


def to_metres(frame: RawFrame) -> tuple[list[str], np.ndarray, np.ndarray, int]:
    """(names, positions in m with occluded rows at 0, occluded flags, frame number)."""
    occ = np.asarray(frame.occluded, dtype=bool).copy()
    pos = MM * np.asarray(frame.positions_mm, dtype=float).reshape(-1, 3)
    occ |= ~np.all(np.isfinite(pos), axis=1)
    pos[occ] = 0.0
    return list(frame.names), pos, occ, int(frame.frame_number)


def _result_name(result: Any) -> str:
    """The name of a wrapper Result (an Enum), tolerant of plain strings."""
    return str(getattr(result, "name", result))


def datastream_client_factory() -> Callable[[], Any]:
    """``pyvicon_datastream.PyViconDatastream``, or SourceError saying how to get it."""
    try:
        import pyvicon_datastream as pv  # optional backend, imported lazily
    except ImportError as exc:
        raise SourceError(
            "backend 'datastream' needs the optional Python package 'pyvicon-datastream' "
            f"(Vicon DataStream SDK wrapper), which is not installed ({exc}). Install it with "
            "'pip install pyvicon-datastream' on a machine where its build can fetch Boost, or "
            "use backend 'csv' to replay a recorded capture.") from None
    return pv.PyViconDatastream


class DataStreamSource:
    """Labelled markers from a Vicon DataStream server, with reconnect and backoff."""

    def __init__(self, host: str, subjects: Sequence[str] = (),
                 client_factory: Callable[[], Any] | None = None,
                 backoff_initial: float = 0.5, backoff_max: float = 5.0,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.host = host
        self.subjects = tuple(subjects)
        self._factory = client_factory
        self.backoff_initial = backoff_initial
        self.backoff_max = backoff_max
        self._clock = clock
        self.client: Any = None
        self.connected = False
        self._backoff = backoff_initial
        self._next_attempt = -math.inf
        self.connects = 0
        self.failures = 0
        self.last_error = ""

    def connect(self) -> None:
        """Try once to connect now (next_frame keeps retrying on the backoff schedule)."""
        if self._factory is None:
            self._factory = datastream_client_factory()
        self._attempt()

    def _attempt(self) -> bool:
        try:
            if self.client is None:
                self.client = self._factory()
            result = _result_name(self.client.connect(self.host))
            if result not in ("Success", "ClientAlreadyConnected"):
                raise ConnectionError(f"connect({self.host!r}) returned {result}")
            self.client.enable_marker_data()
        except Exception as exc:  # noqa: BLE001 - any client failure means: retry later
            self.failures += 1
            self.last_error = str(exc)
            self.connected = False
            self._backoff = min(2.0 * self._backoff, self.backoff_max)
            self._next_attempt = self._clock() + self._backoff
            return False
        self.connected = True
        self.connects += 1
        self._backoff = self.backoff_initial
        return True

    def _lost(self, why: str) -> None:
        self.connected = False
        self.last_error = why
        self._next_attempt = self._clock() + self._backoff

    def next_frame(self) -> RawFrame | None:
        if not self.connected:
            if self._clock() < self._next_attempt or not self._attempt():
                return None
        try:
            result = _result_name(self.client.get_frame())
            if result != "Success":
                if result == "NotConnected" or not self.client.is_connected():
                    self._lost(f"get_frame returned {result}")
                return None
            number = int(self.client.get_frame_number())
            subjects = self.subjects or tuple(
                self.client.get_subject_name(i) for i in range(self.client.get_subject_count()))
            names: list[str] = []
            pos: list[tuple[float, float, float]] = []
            occ: list[bool] = []
            for subject in subjects:
                for i in range(int(self.client.get_marker_count(subject) or 0)):
                    marker = self.client.get_marker_name(subject, i)
                    if marker is None:
                        continue
                    xyz = self.client.get_marker_global_translation(subject, marker)
                    hidden = xyz is None or all(float(v) == 0.0 for v in xyz)
                    names.append(str(marker))
                    pos.append((0.0, 0.0, 0.0) if hidden else tuple(float(v) for v in xyz))
                    occ.append(hidden)
        except Exception as exc:  # noqa: BLE001 - a dropped link surfaces as any error
            self._lost(f"client error: {exc}")
            return None
        return RawFrame(tuple(names), np.array(pos, dtype=float).reshape(-1, 3),
                        np.array(occ, dtype=bool), number)

    def close(self) -> None:
        if self.client is not None and self.connected:
            try:
                self.client.disconnect()
            except Exception:  # noqa: BLE001 - closing a dead link is not an error
                pass
        self.connected = False


class CsvSource:
    """Replays a CSV capture (frame_number, then name_x, name_y, name_z per marker, mm)."""

    def __init__(self, path: str | Path, loop: bool = False) -> None:
        self.path = Path(path)
        self.loop = loop
        self.frames: list[RawFrame] = []
        self._i = 0
        self.finished = False

    def connect(self) -> None:
        try:
            with self.path.open(newline="") as f:
                rows = list(csv.reader(f))
        except OSError as exc:
            raise SourceError(f"{self.path}: cannot read the capture ({exc.strerror})") from None
        if not rows:
            raise SourceError(f"{self.path}: empty capture file")
        header = [h.strip() for h in rows[0]]
        if not header or header[0] != "frame_number" or (len(header) - 1) % 3:
            raise SourceError(f"{self.path}: header must be frame_number, then name_x, name_y, "
                              "name_z per marker")
        names = []
        for j in range(1, len(header), 3):
            trio = header[j:j + 3]
            base = trio[0][:-2]
            if not base or trio != [f"{base}_x", f"{base}_y", f"{base}_z"]:
                raise SourceError(f"{self.path}: columns {trio} are not <name>_x, <name>_y, "
                                  "<name>_z")
            names.append(base)
        n = len(names)
        for line, row in enumerate(rows[1:], start=2):
            if not row:
                continue
            if len(row) != len(header):
                raise SourceError(f"{self.path}: line {line}: {len(row)} fields, header has "
                                  f"{len(header)}")
            try:
                number = int(row[0])
                pos = np.zeros((n, 3))
                occ = np.zeros(n, dtype=bool)
                for k in range(n):
                    cells = [c.strip() for c in row[1 + 3 * k:4 + 3 * k]]
                    if any(c == "" for c in cells):
                        occ[k] = True
                        continue
                    pos[k] = [float(c) for c in cells]
                    occ[k] = bool(np.all(pos[k] == 0.0)) or not np.all(np.isfinite(pos[k]))
            except ValueError as exc:
                raise SourceError(f"{self.path}: line {line}: {exc}") from None
            self.frames.append(RawFrame(tuple(names), pos, occ, number))
        if not self.frames:
            raise SourceError(f"{self.path}: no frames")

    def next_frame(self) -> RawFrame | None:
        if self._i >= len(self.frames):
            if not self.loop:
                self.finished = True
                return None
            self._i = 0
        frame = self.frames[self._i]
        self._i += 1
        return frame

    def close(self) -> None:
        pass


def write_csv(path: str | Path, frames: Sequence[RawFrame]) -> None:
    """Write frames (positions in mm) in the CsvSource format; occluded markers stay empty."""
    names = frames[0].names
    with Path(path).open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["frame_number"] + [f"{n}_{a}" for n in names for a in "xyz"])
        for fr in frames:
            cells: list[str] = [str(fr.frame_number)]
            for p, o in zip(fr.positions_mm, fr.occluded, strict=True):
                cells += ["", "", ""] if o else [repr(float(v)) for v in p]
            w.writerow(cells)


# ---------------------------------------------------------------------------------- rigid bodies
#: capture systems of the motioncapture wheel (libmotioncapture's ``connect`` types)
MOTIONCAPTURE_TYPES: tuple[str, ...] = ("vicon", "optitrack", "optitrack_closed_source",
                                        "qualisys", "vrpn", "nokov", "motionanalysis",
                                        "fzmotion", "mock")


@dataclass(frozen=True)
class PoseFrame:
    """One capture frame of rigid bodies: a pose (4, 4) per subject, metres, capture frame;
    all NaN where a subject is not tracked in this frame."""

    names: tuple[str, ...]
    poses: np.ndarray  # (n, 4, 4)
    frame_number: int


def pose_frame(subjects: Sequence[str], bodies: dict[str, Any], number: int) -> PoseFrame:
    """The frame of ``subjects`` from the library's rigid bodies by name (``position`` (3,) m,
    ``rotation`` with w, x, y, z); a missing one, or one with non-finite numbers, is all NaN."""
    poses = np.full((len(subjects), 4, 4), np.nan)
    for i, name in enumerate(subjects):
        rb = bodies.get(name)
        if rb is None:
            continue
        q = rb.rotation
        g = np.eye(4)
        g[:3, :3] = se3.rotation_of_quaternion(float(q.w), float(q.x), float(q.y), float(q.z))
        g[:3, 3] = np.asarray(rb.position, dtype=float).reshape(3)
        if np.all(np.isfinite(g)):
            poses[i] = g
    return PoseFrame(tuple(subjects), poses, number)


def motioncapture_connect() -> Callable[[str, dict[str, str]], Any]:
    """``motioncapture.connect``, or SourceError saying how to get it."""
    try:
        import motioncapture  # imported here: only this backend needs it
    except ImportError as exc:
        raise SourceError(
            "backend 'motioncapture' needs the Python package 'motioncapture' (the binding of "
            f"libmotioncapture, pinned in requirements.txt), which is not installed ({exc}). "
            "Install it with 'pip install -r requirements.txt'.") from None
    return motioncapture.connect


class MotionCaptureSource:
    """Rigid-body poses of the named subjects from a capture system through ``motioncapture``.

    The library's calls block (``connect`` until the server answers, ``waitForNextFrame`` until
    the next frame), so a reader thread owns the connection and keeps the newest frame;
    ``next_frame`` hands each frame out once, without waiting. A failed connect or a lost link
    is retried with exponential backoff. The library reports metres and unit quaternions.
    """

    def __init__(self, mocap_type: str, host: str, subjects: Sequence[str],
                 options: dict[str, str] | None = None,
                 connect_fn: Callable[[str, dict[str, str]], Any] | None = None,
                 backoff_initial: float = 0.5, backoff_max: float = 5.0) -> None:
        if mocap_type not in MOTIONCAPTURE_TYPES:
            raise SourceError(f"mocap_type: expected one of {MOTIONCAPTURE_TYPES}, got "
                              f"{mocap_type!r}")
        if not subjects:
            raise SourceError("subjects: the motioncapture backend needs the subject names "
                              "(base plate first, then each tip in marker-set order)")
        self.mocap_type = mocap_type
        self.subjects = tuple(subjects)
        self.config = {"hostname": host, **(options or {})}
        self._connect_fn = connect_fn
        self.backoff_initial = backoff_initial
        self.backoff_max = backoff_max
        self.connected = False
        self.connects = 0
        self.failures = 0
        self.frames = 0
        self.last_error = ""
        self._lock = threading.Lock()
        self._latest: PoseFrame | None = None
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def connect(self) -> None:
        """Start the reader thread (it connects, and reconnects on the backoff schedule)."""
        if self._connect_fn is None:
            self._connect_fn = motioncapture_connect()
        self._thread = threading.Thread(target=self._run, name="motioncapture", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        backoff = self.backoff_initial
        while not self._stop.is_set():
            try:
                mc = self._connect_fn(self.mocap_type, dict(self.config))
                self.connected = True
                self.connects += 1
                backoff = self.backoff_initial
                while not self._stop.is_set():
                    mc.waitForNextFrame()
                    frame = pose_frame(self.subjects, dict(mc.rigidBodies), self.frames)
                    with self._lock:
                        self._latest = frame
                        self.frames += 1
            except Exception as exc:  # noqa: BLE001 - any library failure means: retry later
                self.failures += 1
                self.last_error = f"{type(exc).__name__}: {exc}"
            self.connected = False
            self._stop.wait(backoff)
            backoff = min(2.0 * backoff, self.backoff_max)

    def next_frame(self) -> PoseFrame | None:
        with self._lock:
            frame, self._latest = self._latest, None
        return frame

    def close(self) -> None:
        # the thread may sit in a blocking library call: it is a daemon and ends with the node
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=0.5)
