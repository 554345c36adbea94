"""Marker sources: the DataStream adapter against a fake wrapper client, and CSV replay."""

from __future__ import annotations

import builtins
import enum

import numpy as np
import pytest

from ccr_vicon_bridge.sources import (
    CsvSource,
    DataStreamSource,
    RawFrame,
    SourceError,
    datastream_client_factory,
    to_metres,
    write_csv,
)


class Result(enum.Enum):
    """The wrapper's Result values the adapter meets."""

    Success = 2
    ClientConnectionFailed = 6
    NotConnected = 9
    NoFrame = 10


class FakeServer:
    """What the Vicon server holds: subjects -> {marker: (x, y, z) mm or None}, a frame counter."""

    def __init__(self) -> None:
        self.subjects = {
            "arm1": {"arm1_tip_0": (100.0, 200.0, 300.0), "arm1_tip_1": (0.0, 0.0, 0.0)},
            "plate": {"base_0": (-5.5, 12.25, 1000.0)},
        }
        self.frame_number = 41
        self.up = True
        self.refuse_connects = 0


class FakeClient:
    """Mimics pyvicon_datastream.PyViconDatastream's methods used by the adapter."""

    def __init__(self, server: FakeServer) -> None:
        self.server = server
        self.connected = False
        self.marker_data = False
        self.connect_calls = 0

    def connect(self, host: str) -> Result:
        self.connect_calls += 1
        if not self.server.up or self.server.refuse_connects > 0:
            self.server.refuse_connects -= 1
            return Result.ClientConnectionFailed
        self.connected = True
        return Result.Success

    def disconnect(self) -> Result:
        self.connected = False
        return Result.Success

    def is_connected(self) -> bool:
        return self.connected and self.server.up

    def enable_marker_data(self) -> Result:
        self.marker_data = True
        return Result.Success

    def get_frame(self) -> Result:
        if not self.is_connected():
            self.connected = False
            return Result.NotConnected
        self.server.frame_number += 1
        return Result.Success

    def get_frame_number(self) -> int:
        return self.server.frame_number

    def get_subject_count(self) -> int:
        return len(self.server.subjects)

    def get_subject_name(self, index: int) -> str:
        return list(self.server.subjects)[index]

    def get_marker_count(self, subject: str) -> int:
        return len(self.server.subjects[subject])

    def get_marker_name(self, subject: str, index: int) -> str:
        return list(self.server.subjects[subject])[index]

    def get_marker_global_translation(self, subject: str, marker: str):
        xyz = self.server.subjects[subject][marker]
        return None if xyz is None else tuple(xyz)


class Clock:
    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


def make(server: FakeServer, clock: Clock, **kw) -> tuple[DataStreamSource, list[FakeClient]]:
    made: list[FakeClient] = []

    def factory() -> FakeClient:
        made.append(FakeClient(server))
        return made[-1]

    src = DataStreamSource("vicon-pc:801", client_factory=factory, clock=clock, **kw)
    return src, made


def test_adapter_converts_mm_to_m_flags_occlusion_and_passes_frame_numbers() -> None:
    server, clock = FakeServer(), Clock()
    src, clients = make(server, clock)
    src.connect()
    assert src.connected and clients[0].marker_data
    frame = src.next_frame()
    assert frame is not None and frame.frame_number == 42
    names, pos, occ, number = to_metres(frame)
    assert names == ["arm1_tip_0", "arm1_tip_1", "base_0"]
    np.testing.assert_allclose(pos, [[0.1, 0.2, 0.3], [0.0, 0.0, 0.0], [-0.0055, 0.01225, 1.0]],
                               atol=1e-15)
    assert occ.tolist() == [False, True, False] and number == 42
    server.subjects["arm1"]["arm1_tip_0"] = None  # the wrapper's answer when the SDK fails
    assert src.next_frame().frame_number == 43
    f = src.next_frame()
    assert f.frame_number == 44 and f.occluded.tolist() == [True, True, False]
    assert np.all(f.positions_mm[0] == 0.0)


def test_adapter_reads_only_the_configured_subjects() -> None:
    server, clock = FakeServer(), Clock()
    src, _ = make(server, clock, subjects=["plate"])
    src.connect()
    assert src.next_frame().names == ("base_0",)


def test_disconnect_reconnects_with_exponential_backoff() -> None:
    server, clock = FakeServer(), Clock()
    src, clients = make(server, clock, backoff_initial=0.5, backoff_max=2.0)
    src.connect()
    assert src.next_frame() is not None
    server.up = False
    assert src.next_frame() is None and not src.connected
    calls = clients[0].connect_calls
    attempts = []
    for _ in range(120):  # 6 s in 50 ms steps, the server down the whole time
        clock.t += 0.05
        src.next_frame()
        if clients[0].connect_calls > calls:
            attempts.append(round(clock.t, 2))
            calls = clients[0].connect_calls
    gaps = np.diff(attempts)
    # 0.5 s after the loss, then 1 s, then capped at 2 s
    assert attempts[0] == pytest.approx(0.5, abs=0.06)
    assert gaps[0] == pytest.approx(1.0, abs=0.06)
    assert np.all(np.abs(gaps[1:] - 2.0) < 0.06)
    server.up = True
    clock.t += 2.0
    frame = src.next_frame()
    assert src.connected and frame is not None and src.connects == 2
    # after a success the backoff starts small again
    server.up = False
    src.next_frame()
    t_lost = clock.t
    while clients[0].connect_calls == calls + 1:
        clock.t += 0.05
        src.next_frame()
    assert clock.t - t_lost == pytest.approx(0.5, abs=0.06)


def test_missing_wrapper_is_a_clear_error(monkeypatch) -> None:
    real_import = builtins.__import__

    def no_vicon(name, *args, **kwargs):
        if name == "pyvicon_datastream":
            raise ImportError("No module named 'pyvicon_datastream'")
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_vicon)
    with pytest.raises(SourceError, match="pyvicon-datastream.*not installed.*backend 'csv'"):
        datastream_client_factory()
    with pytest.raises(SourceError, match="pyvicon-datastream"):
        DataStreamSource("localhost:801").connect()


def test_csv_replay_round_trip(tmp_path) -> None:
    names = ("a_0", "a_1")
    frames = [RawFrame(names, np.array([[1.0, 2.0, 3.0], [4.0, 5.0, 6.5]]),
                       np.array([False, True]), 7),
              RawFrame(names, np.array([[1.5, 2.0, 3.0], [4.0, 5.0, 6.0]]),
                       np.array([False, False]), 9)]
    path = tmp_path / "capture.csv"
    write_csv(path, frames)
    with path.open("a") as f:
        f.write("10,0,0,0,4,5,6\n")  # an all-zero triple is occluded too
    src = CsvSource(path)
    src.connect()
    got = [src.next_frame() for _ in range(3)]
    assert src.next_frame() is None and src.finished
    assert [g.frame_number for g in got] == [7, 9, 10]
    assert [g.occluded.tolist() for g in got] == [[False, True], [False, False], [True, False]]
    _, pos, _, _ = to_metres(got[1])
    np.testing.assert_allclose(pos, [[1.5e-3, 2e-3, 3e-3], [4e-3, 5e-3, 6e-3]])
    looped = CsvSource(path, loop=True)
    looped.connect()
    assert [looped.next_frame().frame_number for _ in range(4)] == [7, 9, 10, 7]


@pytest.mark.parametrize("text,why", [
    ("", "empty"),
    ("frame,a_x,a_y,a_z\n1,0,0,0\n", "header"),
    ("frame_number,a_x,a_y,b_z\n1,0,0,0\n", "are not"),
    ("frame_number,a_x,a_y,a_z\n1,0,0\n", "line 2"),
    ("frame_number,a_x,a_y,a_z\nx,0,0,1\n", "line 2"),
    ("frame_number,a_x,a_y,a_z\n", "no frames"),
])
def test_bad_captures_are_refused(tmp_path, text, why) -> None:
    path = tmp_path / "bad.csv"
    path.write_text(text)
    with pytest.raises(SourceError, match=why):
        CsvSource(path).connect()


def test_source_yaml_holds_exactly_the_code_defaults_and_bad_values_are_named() -> None:
    from ccr_common.params import ParameterError, load_param_file
    from ccr_vicon_bridge.source_params import DEFAULTS, default_param_file, validate
    values = load_param_file(default_param_file(), node_name="ccr_vicon_source")
    assert values == DEFAULTS
    assert validate(values)["subjects"] == []  # [""] means every subject
    for key, value in (("backend", "optitrack"), ("rate", 0.0), ("loop", "yes"),
                       ("subjects", "arm1"), ("reconnect_max", float("inf")), ("port", 1),
                       ("wait_for_subscribers", -1), ("wait_timeout", 0.0)):
        with pytest.raises(ParameterError, match=f"parameter '{key}'"):
            validate({key: value})
