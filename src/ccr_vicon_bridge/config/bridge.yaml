# ccr_vicon_bridge_node parameters (--ros-args --params-file bridge.yaml), written by `make params`
# from SCHEMA in ccr_vicon_bridge/params.py: change the schema, not this file. SI units.
/**:  # any node name, any namespace (ccr-launch GRAPH namespace:=/NS)
  ros__parameters:
    input: markers               # markers: /ccr/vicon/markers, fitted per tip | subject_poses:
                                 # /ccr/vicon/subject_poses (base plate, then each tip in marker-set
                                 # order)
    system_file: ""              # system YAML; '' = ccr_model's config/ccr_two_arm.yaml
    marker_set_file: ""          # marker layout; '' = ccr_model's config/ccr_two_arm_markers.yaml
    estimator: chain             # chain: the whole chain's configuration fitted to both tip poses
                                 # (also publishes /ccr/chain_estimate) | model: the rod's statics
                                 # between the measured clamps | chord
    model_fallback: withhold     # when the model or chain solve fails: withhold (no midpoint: the
                                 # controller holds) | chord (~30 mm off)
    inertia_scale: 1.0           # rod weight = scale x nominal in the model estimator (no effect
                                 # with the rig's rod basis); > 0
    rotation_weight: 0.02        # m/rad: clamp angle errors against clamp position errors in the
                                 # model fit; > 0
    filter_bandwidth: 2.0        # Hz, chain estimator: bandwidth of the (q, qdot) filter
                                 # (critically damped alpha-beta); > 0
    fit_residual_bound: 0.003    # m, RMS residual above which a tip fit is rejected (a swapped or
                                 # ghost marker); > 0
    base_frame_frames: 10        # frames with all 3 base markers averaged to latch the world frame;
                                 # >= 1
    base_frame_max_frames: 1000  # later frames refine that average up to this many (>=
                                 # base_frame_frames); >= 1
    base_move_bound: 0.005       # m, a base marker this far from its latched place = the base
                                 # moved; > 0
    stale_timeout: 0.2           # s of marker-stamp time a tip may be held before no midpoint is
                                 # published; > 0
    frame_id: world              # frame of /ccr/midpoint and /ccr/tip_poses
    shape_rate: 10.0             # Hz of stamp time, the chain estimator's shape on
                                 # /ccr/shape_estimate; 0 = off; >= 0
    diagnostics_period: 1.0      # s of wall time between /diagnostics; > 0
