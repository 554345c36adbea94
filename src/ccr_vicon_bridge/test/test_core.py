"""The bridge core without ROS, and its parameters (config/bridge.yaml, errors naming the key)."""

from __future__ import annotations

import numpy as np
import pytest

from ccr_common.params import load_param_file
from ccr_model import se3
from ccr_model.state import ChainState
from ccr_model.task import task
from ccr_vicon_bridge.core import BridgeCore
from ccr_vicon_bridge.params import (
    DEFAULTS,
    NODE_NAME,
    BridgeParams,
    ParameterError,
    default_param_file,
)

T_VW = se3.pose(np.array([1.1, -0.3, 0.2]), se3.rpy_to_rotation(np.array([0.1, -0.05, 1.9])))


def feed(core, ms, pose, markers_of, stamp, occluded=None, noise=0.0, rng=None, number=None):
    pos = markers_of(ms, pose.tips, T_VW, noise, rng)
    occ = np.zeros(len(pos), bool) if occluded is None else occluded
    pos = pos.copy()
    pos[occ] = 0.0
    return core.process(ms.names, pos, occ, stamp, number)


def test_bridge_yaml_holds_exactly_the_code_defaults() -> None:
    values = load_param_file(default_param_file(), NODE_NAME)
    assert values == DEFAULTS
    BridgeParams.from_mapping(values)


@pytest.mark.parametrize("key,value", [
    ("estimator", "spline"),
    ("fit_residual_bound", -1.0),
    ("fit_residual_bound", float("nan")),
    ("base_frame_frames", 0),
    ("base_frame_frames", 2.5),
    ("stale_timeout", "soon"),
    ("inertia_scale", 0.0),
    ("filter_bandwidth", -3.0),
    ("system_file", 3),
    ("frame_id", ""),
    ("bogus", 1),
])
def test_bad_parameters_name_the_key(key, value) -> None:
    with pytest.raises(ParameterError, match=f"parameter '{key}'"):
        BridgeParams.from_mapping({key: value})


def test_frames_give_the_true_tip_poses_and_midpoint(marker_set, tensioned, markers_of) -> None:
    core = BridgeCore(BridgeParams.from_mapping({"base_frame_frames": 3}), marker_set)
    for k in range(2):
        out = feed(core, marker_set, tensioned, markers_of, 0.01 * k)
        assert out.midpoint is None and "world frame" in out.reason
    out = feed(core, marker_set, tensioned, markers_of, 0.02, number=7)
    np.testing.assert_allclose(core.world.T_vw, T_VW, atol=1e-12)
    for g, body in zip(out.tip_poses, ("arm1", "arm2"), strict=True):
        np.testing.assert_allclose(g, tensioned.tips[body], atol=1e-12)
    assert np.linalg.norm(out.midpoint - tensioned.midpoint) < 1e-9
    assert out.estimate.method == DEFAULTS["estimator"] == "chain"


def test_occluded_tip_is_held_then_withheld_after_the_timeout(marker_set, rest, tensioned,
                                                            markers_of) -> None:
    core = BridgeCore(BridgeParams.from_mapping({"base_frame_frames": 1, "stale_timeout": 0.1}),
                      marker_set)
    feed(core, marker_set, rest, markers_of, 0.0)
    occ = np.zeros(len(marker_set.names), bool)
    occ[[4, 5]] = True  # two of arm2's four markers: 2 visible, no fit
    out = feed(core, marker_set, tensioned, markers_of, 0.05, occluded=occ)
    st = core.tips[1]
    assert st.stale and st.last_fit.status == "too_few" and st.last_fit.visible == 2
    # arm2 held at its rest pose, arm1 follows: the midpoint is still published (within timeout)
    np.testing.assert_allclose(out.tip_poses[1], rest.tips["arm2"], atol=1e-12)
    np.testing.assert_allclose(out.tip_poses[0], tensioned.tips["arm1"], atol=1e-12)
    assert out.midpoint is not None and np.all(np.isfinite(out.midpoint))
    out = feed(core, marker_set, tensioned, markers_of, 0.15, occluded=occ)
    assert out.midpoint is None and "arm2" in out.reason and out.tip_poses is not None
    out = feed(core, marker_set, tensioned, markers_of, 0.16)
    assert not core.tips[1].stale
    assert np.linalg.norm(out.midpoint - tensioned.midpoint) < 1e-9


def test_a_swapped_marker_is_rejected_and_the_pose_held(marker_set, rest, tensioned,
                                                      markers_of) -> None:
    core = BridgeCore(BridgeParams.from_mapping({"base_frame_frames": 1}), marker_set)
    feed(core, marker_set, rest, markers_of, 0.0)
    pos = markers_of(marker_set, tensioned.tips, T_VW)
    pos[[0, 2]] = pos[[2, 0]]  # arm1's labels 0 and 2 swapped
    out = core.process(marker_set.names, pos, np.zeros(len(pos), bool), 0.01)
    assert core.tips[0].last_fit.status == "rejected" and core.tips[0].stale
    assert core.tips[0].last_fit.residual > 0.003
    np.testing.assert_allclose(out.tip_poses[0], rest.tips["arm1"], atol=1e-12)


def test_noisy_frames_give_the_midpoint_within_a_millimetre(marker_set, tensioned,
                                                            markers_of) -> None:
    rng = np.random.default_rng(11)
    core = BridgeCore(BridgeParams.from_mapping({"estimator": "model"}), marker_set)
    errs, chord_errs = [], []
    chord = BridgeCore(BridgeParams.from_mapping({"estimator": "chord"}), marker_set)
    for k in range(60):
        out = feed(core, marker_set, tensioned, markers_of, 0.01 * k, noise=0.5e-3, rng=rng)
        out_c = chord.process(marker_set.names, markers_of(marker_set, tensioned.tips, T_VW,
                                                           0.5e-3, rng),
                              np.zeros(len(marker_set.names), bool), 0.01 * k)
        if out.midpoint is not None:
            errs.append(np.linalg.norm(out.midpoint - tensioned.midpoint))
            chord_errs.append(np.linalg.norm(out_c.midpoint - tensioned.midpoint))
    assert len(errs) == 60 - 9  # the world frame latches on frame 10
    rms = float(np.sqrt(np.mean(np.square(errs))))
    print(f"0.5 mm marker noise: model RMS {1e3 * rms:.3f} mm, chord RMS "
          f"{1e3 * np.sqrt(np.mean(np.square(chord_errs))):.2f} mm")
    assert rms < 1.0e-3
    assert np.mean(chord_errs) > 0.02


def test_chain_estimator_gives_the_chain_state_and_a_midpoint_as_good_as_model(
        marker_set, tensioned, markers_of) -> None:
    """The same noisy marker frames (0.5 mm) through the core with 'chain' and with 'model':
    'chain' outputs its (q, qdot) with each midpoint, on the manifold, q near the truth, and its
    midpoint RMS error is within 10 % of the model's (both printed; docs/state_estimation.md)."""
    from ccr_model.config import load_system

    chain = load_system(BridgeParams.from_mapping({}).system_path)
    cores = {k: BridgeCore(BridgeParams.from_mapping({"estimator": k}), marker_set)
             for k in ("chain", "model")}
    rng = np.random.default_rng(11)
    errs: dict[str, list[float]] = {k: [] for k in cores}
    q_errs = []
    for k in range(150):
        pos = markers_of(marker_set, tensioned.tips, T_VW, 0.5e-3, rng)
        occ = np.zeros(len(pos), bool)
        for name, core in cores.items():
            out = core.process(marker_set.names, pos, occ, 0.04 * k)
            if out.midpoint is None:
                continue
            errs[name].append(float(np.linalg.norm(out.midpoint - tensioned.midpoint)))
            if name == "chain":
                st = out.chain_state
                assert out.estimate.method == "chain" and st is not None
                assert st.constraint_error < 1e-9
                assert np.all(np.isfinite(st.qdot)) and st.kinetic_energy >= 0.0
                q_errs.append(np.abs(st.q - tensioned.q).max())
                kin = ChainState(chain, st.q)
                np.testing.assert_allclose(task(chain, kin).x, out.midpoint, atol=1e-12)
            else:
                assert out.chain_state is None
    rms = {k: float(np.sqrt(np.mean(np.square(v)))) for k, v in errs.items()}
    print(f"0.5 mm marker noise, {len(errs['chain'])} frames: chain RMS "
          f"{1e3 * rms['chain']:.3f} mm, model RMS {1e3 * rms['model']:.3f} mm, "
          f"chain q error median {np.median(q_errs):.3g}")
    assert len(errs["chain"]) == len(errs["model"]) == 150 - 9
    assert rms["chain"] < 1.0e-3 and rms["chain"] < 1.1 * rms["model"]


def test_chain_velocity_follows_a_slow_motion_through_noisy_markers(marker_set, chain, rest,
                                                                    truth_of, markers_of
                                                                    ) -> None:
    """Equilibria along a smooth tension cycle (10 N on u1..u3 and back in 3 s: the midpoint
    travels ~15 mm), 25 Hz frames with 0.5 mm marker noise: after the filter's first second the
    estimated midpoint velocity J qdot is within 50 % RMS of the path's (the rest is the marker
    noise through the filter and its lag; figures printed, docs/state_estimation.md)."""
    from ccr_model.statics import solve_equilibrium

    dt, frames = 0.04, 75
    u = lambda t: 10.0 * 0.5 * (1.0 - np.cos(2.0 * np.pi * t / 3.0)) * np.ones(3)  # noqa: E731
    qs, q = [], rest.q
    for k in range(frames + 1):
        q = solve_equilibrium(chain, tensions=u(k * dt), q0=q).q
        qs.append(q)
    core = BridgeCore(BridgeParams.from_mapping({"estimator": "chain", "base_frame_frames": 1}),
                      marker_set)
    rng = np.random.default_rng(3)
    v_err, v_true = [], []
    for k in range(1, frames):
        pose = truth_of(qs[k])
        out = feed(core, marker_set, pose, markers_of, k * dt, noise=0.5e-3, rng=rng)
        assert out.chain_state is not None
        if k * dt < 1.0:
            continue
        J = task(chain, ChainState(chain, qs[k])).J
        v = J @ (qs[k + 1] - qs[k - 1]) / (2 * dt)
        J_est = task(chain, ChainState(chain, out.chain_state.q)).J
        v_err.append(np.linalg.norm(J_est @ out.chain_state.qdot - v))
        v_true.append(np.linalg.norm(v))
    err, speed = (float(np.sqrt(np.mean(np.square(x)))) for x in (v_err, v_true))
    print(f"slow cycle: midpoint velocity error RMS {1e3 * err:.2f} mm/s, path speed RMS "
          f"{1e3 * speed:.2f} mm/s")
    assert speed > 5e-3 and err < 0.5 * speed


def test_a_marker_set_without_the_rods_holders_is_refused(marker_set) -> None:
    from dataclasses import replace
    only_arm1 = replace(marker_set, tips=marker_set.tips[:1])
    with pytest.raises(ValueError, match="'arm2'.*carries no markers"):
        BridgeCore(BridgeParams.from_mapping({}), only_arm1)


@pytest.mark.parametrize("fallback", ["withhold", "chord"])
def test_clamps_no_rod_can_join_withhold_the_midpoint_by_default(marker_set, tensioned,
                                                                 markers_of, fallback) -> None:
    """Arm 2's tip 5 cm off its true place: no rod shape meets both clamps, the model solve is
    refused. By default the frame gets no midpoint (the controller holds); 'chord' gives the
    chord point, which is tens of mm off and only for ablation."""
    import dataclasses

    tips = dict(tensioned.tips)
    tips["arm2"] = tips["arm2"].copy()
    tips["arm2"][:3, 3] += np.array([0.05, 0.0, 0.0])
    moved = dataclasses.replace(tensioned, tips=tips)
    core = BridgeCore(BridgeParams.from_mapping({"base_frame_frames": 1,
                                                 "model_fallback": fallback}), marker_set)
    good = feed(core, marker_set, tensioned, markers_of, 0.0)
    assert good.midpoint is not None and core.counters.fallbacks == 0
    out = feed(core, marker_set, moved, markers_of, 0.04)
    assert core.counters.fallbacks == 1 and not out.estimate.converged
    if fallback == "withhold":
        assert out.midpoint is None and "model solve failed" in out.reason
        assert out.tip_poses is not None  # the poses still go out
    else:
        assert out.midpoint is not None
        assert np.linalg.norm(out.midpoint - tensioned.midpoint) > 0.01
    assert feed(core, marker_set, tensioned, markers_of, 0.08).midpoint is not None  # recovers


def test_missing_frame_numbers_are_counted_as_skipped(marker_set, tensioned, markers_of) -> None:
    core = BridgeCore(BridgeParams.from_mapping({**DEFAULTS, "estimator": "chord"}))
    for number in (10, 11, 14, 15, 20):  # 12, 13 and 16..19 never arrive
        feed(core, marker_set, tensioned, markers_of, 0.04 * number, number=number)
    assert core.counters.frame_gaps == 2
    assert core.counters.frames_skipped == 6
