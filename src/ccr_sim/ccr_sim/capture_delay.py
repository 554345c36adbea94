"""The simulated capture system's processing delay: a marker frame is stamped with its capture
time and published later (``capture_latency``, ``capture_jitter``). No ROS here.

A real Vicon system hands a frame to its clients some milliseconds after the cameras exposed it
(its DataStream reports that pipeline latency), and the delay varies from frame to frame. Here
each frame captured at plant step k gets its own delay

    d = max(0, capture_latency + capture_jitter * z),  z ~ N(0, 1),

drawn from a generator seeded by ``seed`` (its own stream, so the marker noise of a seed stays
what it was), and is published at the first plant step at or after t_k + d, never before the
frame captured ahead of it: frames keep their order. The delay is counted in sim time, and a
step is dt long, so the measured delay is d rounded up to the step (on average dt / 2 more).
With a latency of at least three times the jitter the mean and the spread of the delays are the
configured ones; smaller latencies are cut at 0. Both at 0 (the default): every frame goes out
at its capture step, as without this model.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

from .markers import MarkerFrame

#: the capture delay's stream of the seed (the marker model draws from the seed's first)
_STREAM = 1


@dataclass(frozen=True)
class CapturedFrame:
    """A frame waiting for its publication: what was seen, its stamp, when it was captured."""

    frame: MarkerFrame
    stamp_ns: int
    captured_step: int


class CaptureDelay:
    """Frames in flight between the cameras and the capture system's clients."""

    def __init__(self, latency: float, jitter: float, seed: int, dt_ns: int) -> None:
        if not (np.isfinite(latency) and latency >= 0.0):
            raise ValueError(f"capture_latency: expected >= 0 s, got {latency}")
        if not (np.isfinite(jitter) and jitter >= 0.0):
            raise ValueError(f"capture_jitter: expected >= 0 s, got {jitter}")
        self.latency = float(latency)
        self.jitter = float(jitter)
        self.dt_ns = int(dt_ns)
        self._rng = np.random.default_rng([int(seed), _STREAM])
        self._pending: deque[tuple[int, CapturedFrame]] = deque()
        self._last_step = 0

    def delay(self) -> float:
        """The next frame's delay [s] (draws from the generator only where there is jitter)."""
        z = self._rng.standard_normal() if self.jitter > 0.0 else 0.0
        return max(0.0, self.latency + self.jitter * z)

    def push(self, captured: CapturedFrame) -> int:
        """A frame captured at its step; returns the step it is published at."""
        delay_ns = round(self.delay() * 1e9)
        step = captured.captured_step + -(-delay_ns // self.dt_ns)  # ceil: at or after
        step = max(step, self._last_step)  # never before the frame ahead of it
        self._last_step = step
        self._pending.append((step, captured))
        return step

    @property
    def next_step(self) -> int | None:
        """The step of the next publication, None when no frame is in flight."""
        return self._pending[0][0] if self._pending else None

    def due(self, k: int) -> bool:
        return bool(self._pending) and self._pending[0][0] <= k

    def pop(self, k: int) -> list[CapturedFrame]:
        """The frames published at step k, in capture order."""
        out = []
        while self._pending and self._pending[0][0] <= k:
            out.append(self._pending.popleft()[1])
        return out
