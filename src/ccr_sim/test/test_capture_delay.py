"""The simulated capture system's delay (capture_delay.py): mean and spread of the delay from a
frame's stamp to its publication, in sim time; frames keep their order; off by default."""

from __future__ import annotations

import numpy as np
import pytest

from ccr_common.params import ParameterError
from ccr_sim.capture_delay import CaptureDelay, CapturedFrame
from ccr_sim.markers import MarkerFrame
from ccr_sim.params import SimParams
from ccr_sim.simulation import Simulation

DT_NS = 1_000_000  # 1 ms steps


def _frame(number: int) -> MarkerFrame:
    return MarkerFrame(("m",), np.zeros((1, 3)), np.zeros(1, dtype=bool), number)


def _delays(line: CaptureDelay, frames: int, every: int) -> tuple[np.ndarray, list[int]]:
    """Push a frame every `every` steps and pop each step: delays [s] in publication order
    and the frame numbers in that order."""
    published: list[tuple[int, CapturedFrame]] = []
    promised: dict[int, int] = {}  # frame number -> the step push said it leaves at
    for k in range(frames * every + 2000):
        if k % every == 0 and k // every < frames:
            n = k // every
            promised[n] = line.push(CapturedFrame(_frame(n), n * every * DT_NS, k))
        published += [(k, c) for c in line.pop(k)]
    assert line.next_step is None and len(published) == frames
    assert all(k == promised[c.frame.frame_number] for k, c in published)
    delays = np.array([(k - c.captured_step) * DT_NS * 1e-9 for k, c in published])
    return delays, [c.frame.frame_number for _, c in published]


def test_the_delay_has_the_configured_mean_and_spread() -> None:
    delays, order = _delays(CaptureDelay(0.030, 0.005, seed=3, dt_ns=DT_NS), 4000, 40)
    # the publication waits for the next whole step: on average half a step more
    assert delays.mean() == pytest.approx(0.030 + 0.0005, abs=4e-4)
    assert delays.std() == pytest.approx(0.005, rel=0.06)
    assert delays.min() >= 0.0 and order == sorted(order)


def test_frames_keep_their_order_when_the_jitter_would_swap_them() -> None:
    """A jitter larger than the frame spacing: a frame never overtakes the one ahead of it."""
    line = CaptureDelay(0.050, 0.030, seed=0, dt_ns=DT_NS)
    delays, order = _delays(line, 2000, 10)
    assert order == list(range(2000))
    # the order rule had work to do: without it some frame would have left before its elder
    raw = CaptureDelay(0.050, 0.030, seed=0, dt_ns=DT_NS)
    drawn = np.array([raw.delay() for _ in range(2000)])
    assert np.any(np.diff(np.arange(2000) * 0.010 + drawn) < 0)


def test_the_same_seed_gives_the_same_delays() -> None:
    a, _ = _delays(CaptureDelay(0.02, 0.004, seed=11, dt_ns=DT_NS), 200, 40)
    b, _ = _delays(CaptureDelay(0.02, 0.004, seed=11, dt_ns=DT_NS), 200, 40)
    c, _ = _delays(CaptureDelay(0.02, 0.004, seed=12, dt_ns=DT_NS), 200, 40)
    assert np.array_equal(a, b) and not np.array_equal(a, c)


def _run(sim: Simulation, steps: int) -> list[tuple[int, int, int]]:
    """Step as the node does (markers captured when due, published when their delay is over):
    (publication sim time ns, stamp ns, frame number) of every frame published."""
    out = []
    while sim.k < steps:
        due = sim.pop_due()
        if "markers" in due:
            sim.capture_markers()
        if "markers" in due or "capture" in due:
            out += [(sim.t_ns, c.stamp_ns, c.frame.frame_number) for c in sim.capture.pop(sim.k)]
        sim.advance(steps - sim.k)
    return out


def test_the_simulated_markers_are_published_after_their_delay(chain, true_start) -> None:
    """Through the simulation's own schedule: 8 s of sim time, 200 frames at 25 Hz."""
    p = SimParams.from_mapping({"dt": 1e-3, "marker_rate": 25.0, "capture_latency": 0.03,
                                "capture_jitter": 0.005, "seed": 5})
    sim = Simulation(p, chain=chain, q_start=true_start)
    frames = _run(sim, 8000)
    delays = np.array([(t - stamp) * 1e-9 for t, stamp, _ in frames])
    assert len(frames) >= 199
    assert [stamp for _, stamp, _ in frames] == [40_000_000 * j for j in range(len(frames))]
    assert [n for _, _, n in frames] == list(range(len(frames)))
    assert delays.mean() == pytest.approx(0.0305, abs=1.2e-3)
    assert delays.std() == pytest.approx(0.005, abs=1e-3)


def test_by_default_every_frame_goes_out_when_it_is_captured(chain, true_start) -> None:
    sim = Simulation(SimParams.from_mapping({"dt": 1e-3, "marker_rate": 25.0}), chain=chain,
                     q_start=true_start)
    state = sim.capture._rng.bit_generator.state
    frames = _run(sim, 400)
    assert len(frames) == 10 and all(t == stamp for t, stamp, _ in frames)
    assert sim.capture._rng.bit_generator.state == state  # no draw without a jitter


@pytest.mark.parametrize("key,value", [("capture_latency", -0.01), ("capture_jitter", 2.0),
                                       ("capture_latency", float("nan"))])
def test_bad_capture_delays_name_the_key(key, value) -> None:
    with pytest.raises(ParameterError, match=f"'{key}'"):
        SimParams.from_mapping({key: value})
