# ccr_vicon_bridge_node parameters (ccr_vicon_bridge_node --ros-args --params-file config/bridge.yaml).
# SI units. The defaults are those of ccr_vicon_bridge/params.py (SCHEMA); a test keeps them equal.
/**:
  ros__parameters:
    input: markers               # markers (/ccr/vicon/markers, fitted per tip) | subject_poses (/ccr/vicon/subject_poses: base plate, then each tip in marker-set order)
    system_file: ""              # system YAML; "" = ccr_model's config/ccr_two_arm.yaml
    marker_set_file: ""          # marker layout; "" = ccr_model's config/ccr_two_arm_markers.yaml
    estimator: chain             # chain (the whole chain fitted to both tips; also publishes /ccr/chain_estimate) | model (the rod's statics between the measured clamps) | chord
    model_fallback: withhold     # model or chain solve failed: withhold (no midpoint, the controller holds) | chord (~30 mm off)
    inertia_scale: 1.0           # rod weight = scale x nominal in the model estimator (no effect with the rig's rod basis)
    rotation_weight: 0.02        # m/rad: clamp angle errors against clamp position errors in the model fit
    filter_bandwidth: 2.0        # Hz, chain estimator: bandwidth of the (q, qdot) filter (critically damped alpha-beta)
    fit_residual_bound: 0.003    # m, RMS residual above which a tip fit is rejected (swapped/ghost marker)
    base_frame_frames: 10        # frames with all 3 base markers averaged to latch the world frame
    base_frame_max_frames: 1000  # later frames (within base_move_bound) refine that average up to this many
    base_move_bound: 0.005       # m, a base marker this far from its latched place (for base_frame_frames frames) = moved
    stale_timeout: 0.2           # s of marker-stamp time a tip may be held before no midpoint is published
    frame_id: world              # frame of /ccr/midpoint and /ccr/tip_poses
    shape_rate: 10.0             # Hz of stamp time, the chain estimator's shape on /ccr/shape_estimate (visualization_msgs/MarkerArray); 0 = off
    diagnostics_period: 1.0      # s of wall time between /diagnostics messages
