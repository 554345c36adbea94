"""Parameters of ccr_vicon_bridge_node (config/bridge.yaml); errors name the parameter."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ccr_common.params import Param, ParameterError, Schema
from ccr_model.config import default_system_path
from ccr_model.configuration_estimate import DEFAULT_FILTER_BANDWIDTH
from ccr_model.marker_set import default_marker_set_path
from ccr_model.paths import package_config_file

from .midpoint import ESTIMATORS

NODE_NAME = "ccr_vicon_bridge"

#: what a frame gets when the model or chain solve fails: no midpoint (the controller holds on a
#: stale stream), or the chord point (~30 mm off on the rig: for ablation, never for control)
MODEL_FALLBACKS: tuple[str, ...] = ("withhold", "chord")

#: what the bridge listens to: labelled markers (MARKERS) or the capture system's rigid-body
#: poses (SUBJECT_POSES: the base plate, then one subject per marked tip)
INPUTS: tuple[str, ...] = ("markers", "subject_poses")

SCHEMA = Schema(NODE_NAME, [
    Param("input", "string", "markers",
          "markers: /ccr/vicon/markers, fitted per tip | subject_poses: "
          "/ccr/vicon/subject_poses (base plate, then each tip in marker-set order)",
          choices=INPUTS),
    Param("system_file", "string", "", "system YAML; '' = ccr_model's config/ccr_two_arm.yaml"),
    Param("marker_set_file", "string", "",
          "marker layout; '' = ccr_model's config/ccr_two_arm_markers.yaml"),
    Param("estimator", "string", "chain",
          "chain: the whole chain's configuration fitted to both tip poses (also publishes "
          "/ccr/chain_estimate) | model: the rod's statics between the measured clamps | chord",
          choices=ESTIMATORS),
    Param("model_fallback", "string", "withhold",
          "when the model or chain solve fails: withhold (no midpoint: the controller "
          "holds) | chord (~30 mm off)",
          choices=MODEL_FALLBACKS),
    Param("inertia_scale", "double", 1.0,
          "rod weight = scale x nominal in the model estimator (no effect with the rig's rod "
          "basis)", positive=True),
    Param("rotation_weight", "double", 0.02,
          "m/rad: clamp angle errors against clamp position errors in the model fit",
          positive=True),
    Param("filter_bandwidth", "double", DEFAULT_FILTER_BANDWIDTH,
          "Hz, chain estimator: bandwidth of the (q, qdot) filter (critically damped "
          "alpha-beta)", positive=True),
    Param("fit_residual_bound", "double", 0.003,
          "m, RMS residual above which a tip fit is rejected (a swapped or ghost marker)",
          positive=True),
    Param("base_frame_frames", "integer", 10,
          "frames with all 3 base markers averaged to latch the world frame", minimum=1),
    Param("base_frame_max_frames", "integer", 1000,
          "later frames refine that average up to this many (>= base_frame_frames)",
          minimum=1),
    Param("base_move_bound", "double", 0.005,
          "m, a base marker this far from its latched place = the base moved", positive=True),
    Param("stale_timeout", "double", 0.2,
          "s of marker-stamp time a tip may be held before no midpoint is published",
          positive=True),
    Param("frame_id", "string", "world", "frame of /ccr/midpoint and /ccr/tip_poses"),
    Param("shape_rate", "double", 10.0,
          "Hz of stamp time, the chain estimator's shape on /ccr/shape_estimate; 0 = off",
          minimum=0.0),
    Param("diagnostics_period", "double", 1.0, "s of wall time between /diagnostics",
          positive=True),
])
DEFAULTS = SCHEMA.defaults()


@dataclass(frozen=True)
class BridgeParams:
    input: str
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
    shape_rate: float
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
        d = SCHEMA.validate(values)
        if d["base_frame_max_frames"] < d["base_frame_frames"]:
            raise ParameterError("base_frame_max_frames", f"expected an integer >= "
                                 f"base_frame_frames ({d['base_frame_frames']}), got "
                                 f"{d['base_frame_max_frames']!r}")
        if not d["frame_id"]:
            raise ParameterError("frame_id", "expected a non-empty frame name, got ''")
        return cls(**d)


def default_param_file() -> Path:
    """config/bridge.yaml next to the package (source tree) or in its install share directory."""
    return package_config_file(__file__, "ccr_vicon_bridge", "bridge.yaml")
