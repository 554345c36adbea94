"""Parameters of ccr_vicon_bridge_node (config/bridge.yaml); errors name the parameter."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from ccr_model.config import default_system_path
from ccr_model.configuration_estimate import DEFAULT_FILTER_BANDWIDTH
from ccr_model.marker_set import default_marker_set_path
from ccr_model.paths import package_config_file

from .midpoint import ESTIMATORS

NODE_NAME = "ccr_vicon_bridge"

#: what a frame gets when the model or chain solve fails: no midpoint (the controller holds on a
#: stale stream), or the chord point (~30 mm off on the rig: for ablation, never for control)
MODEL_FALLBACKS: tuple[str, ...] = ("withhold", "chord")

#: Parameters and defaults (config/bridge.yaml holds the same values; a test keeps them equal).
DEFAULTS: dict[str, Any] = {
    "system_file": "",
    "marker_set_file": "",
    "estimator": "chain",
    "model_fallback": "withhold",
    "inertia_scale": 1.0,
    "rotation_weight": 0.02,
    "filter_bandwidth": DEFAULT_FILTER_BANDWIDTH,
    "fit_residual_bound": 0.003,
    "base_frame_frames": 10,
    "base_frame_max_frames": 1000,
    "base_move_bound": 0.005,
    "stale_timeout": 0.2,
    "frame_id": "world",
    "diagnostics_period": 1.0,
}


class ParameterError(ValueError):
    """A bridge parameter is malformed; the message names it and the expected form."""


def _fail(key: str, expected: str, got: Any) -> ParameterError:
    return ParameterError(f"parameter '{key}': expected {expected}, got {got!r}")


def _num(d: Mapping[str, Any], key: str, positive: bool = False) -> float:
    v = d[key]
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(float(v)):
        raise _fail(key, "a finite number", v)
    if positive and v <= 0:
        raise _fail(key, "a positive number", v)
    return float(v)


def _str(d: Mapping[str, Any], key: str, what: str) -> str:
    v = d[key]
    if not isinstance(v, str):
        raise _fail(key, what, v)
    return v


@dataclass(frozen=True)
class BridgeParams:
    system_file: str
    marker_set_file: str
    estimator: str
    model_fallback: str
    inertia_scale: float
    rotation_weight: float
    filter_bandwidth: float
    fit_residual_bound: float
    base_frame_frames: int
    base_frame_max_frames: int
    base_move_bound: float
    stale_timeout: float
    frame_id: str
    diagnostics_period: float

    @property
    def system_path(self) -> Path:
        return Path(self.system_file) if self.system_file else default_system_path()

    @property
    def marker_set_path(self) -> Path:
        return Path(self.marker_set_file) if self.marker_set_file else default_marker_set_path()

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any]) -> BridgeParams:
        """Validate parameters given over the defaults; unknown keys are an error."""
        unknown = sorted(set(values) - set(DEFAULTS))
        if unknown:
            raise ParameterError(f"parameter '{unknown[0]}': unknown (known: {sorted(DEFAULTS)})")
        d = {**DEFAULTS, **values}
        estimator = d["estimator"]
        if estimator not in ESTIMATORS:
            raise _fail("estimator", f"one of {list(ESTIMATORS)}", estimator)
        fallback = d["model_fallback"]
        if fallback not in MODEL_FALLBACKS:
            raise _fail("model_fallback", f"one of {list(MODEL_FALLBACKS)}", fallback)
        frames = d["base_frame_frames"]
        if isinstance(frames, bool) or not isinstance(frames, int) or frames < 1:
            raise _fail("base_frame_frames", "an integer >= 1", frames)
        max_frames = d["base_frame_max_frames"]
        if isinstance(max_frames, bool) or not isinstance(max_frames, int) or max_frames < frames:
            raise _fail("base_frame_max_frames", f"an integer >= base_frame_frames ({frames})",
                        max_frames)
        frame_id = _str(d, "frame_id", "a frame name")
        if not frame_id:
            raise _fail("frame_id", "a non-empty frame name", frame_id)
        return cls(
            system_file=_str(d, "system_file", "a path or '' (ccr_model's rig)"),
            marker_set_file=_str(d, "marker_set_file", "a path or '' (ccr_model's rig markers)"),
            estimator=estimator,
            model_fallback=fallback,
            inertia_scale=_num(d, "inertia_scale", positive=True),
            rotation_weight=_num(d, "rotation_weight", positive=True),
            filter_bandwidth=_num(d, "filter_bandwidth", positive=True),
            fit_residual_bound=_num(d, "fit_residual_bound", positive=True),
            base_frame_frames=frames,
            base_frame_max_frames=max_frames,
            base_move_bound=_num(d, "base_move_bound", positive=True),
            stale_timeout=_num(d, "stale_timeout", positive=True),
            frame_id=frame_id,
            diagnostics_period=_num(d, "diagnostics_period", positive=True),
        )


def load_param_file(path: str | Path, node_name: str = NODE_NAME) -> dict[str, Any]:
    """The ros__parameters of a ROS 2 params file for this node ('/**' and its own name)."""
    data = yaml.safe_load(Path(path).read_text()) or {}
    out: dict[str, Any] = {}
    for key in ("/**", node_name, "/" + node_name):
        section = data.get(key)
        if isinstance(section, dict):
            out.update(section.get("ros__parameters", {}) or {})
    return out


def default_param_file() -> Path:
    """config/bridge.yaml next to the package (source tree) or in its install share directory."""
    return package_config_file(__file__, "ccr_vicon_bridge", "bridge.yaml")
