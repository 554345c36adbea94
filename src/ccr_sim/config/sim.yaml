# ccr_sim_node parameters (ccr_sim_node --ros-args --params-file config/sim.yaml).
# SI units unless a name says otherwise. The defaults are those of ccr_sim/params.py
# (SCHEMA); tests/test_node_parameters.py keeps the two equal.
/**:
  ros__parameters:
    # --- plant -------------------------------------------------------------------------
    system_file: ""              # system YAML; "" = ccr_model's config/ccr_two_arm.yaml
    inertia_scale: 0.7           # true screw inertia = 0.7 x nominal (mass and gravity)
    start_state: equilibrium     # equilibrium: the true plant's rest point | nominal_equilibrium: ccr_model's (as ccr-simulate)
    dt: 3.5e-4                   # s, integration step (the paper's)
    integrator: semi_implicit    # euler (the paper's) | semi_implicit | rk4
    baumgarte_time: 0.01         # s, loop-closure stabilisation time constant
    # --- actuation (ccr_sim/actuation.py documents the tendon model) -------------------
    actuation_mode: tension      # tension (force-driven) | displacement (position-controlled)
    tension_bound: 20.0          # N, |u| is clipped to this in both modes (Table I)
    tendon_stiffness: 3.0e+6     # N/m, displacement mode: u = k (S_cmd - S) - c Sdot
    tendon_damping: 4000.0       # N s/m
    actuation_source: command    # command: /ccr/tendon_command | servo_states: the servo shafts on /ccr/servo_states (servo_coupling.py)
    servo_joints: [id_1, id_2, id_3]     # servo_states: the servo joint winding each actuated pair
    servo_directions: [1, 1, 1]          # servo_states: +1: a rising angle pulls the "+" tendon in
    servo_zero_angles: [0.0, 0.0, 0.0]   # servo_states: rad, shaft angle at zero displacement
    servo_shaft_diameter: 0.01           # servo_states and servo_motion: m
    servo_motion: false          # displacement mode: each tendon follows its command like an AX-12A (servo_motion.py); false: at once
    servo_time_constant: 0.03    # s, servo_motion: first-order lag of the position loop (the bus emulator's)
    servo_speed: 3.487           # rad/s of the shaft, servo_motion: speed limit (AX-12A at Moving Speed 300: 300 x 0.111 rpm); 0 = none
    # --- timing ------------------------------------------------------------------------
    timing_mode: realtime        # realtime (wall-clock paced) | lockstep (deterministic)
    start_paused: false          # true: wait for ~/pause false (e.g. until every node is up)
    stamp_clock: sim             # stamps of every output: sim (sim time, as /clock) | system (the system time of that plant instant; realtime, nodes without use_sim_time)
    real_time_factor: 1.0        # realtime: sim seconds per wall second
    control_period: 0.0035       # s, lockstep period (an integer multiple of dt)
    clock_rate: 1000.0           # Hz of sim time, /clock (realtime: also with every output)
    overrun_tolerance: 0.005     # s behind schedule that counts as an overrun
    max_lag: 0.25                # s behind schedule before the schedule slips (time lost)
    max_chunk: 0.02              # s of sim time stepped per lock hold, at most
    lockstep_resend_period: 0.5  # s of wall time waiting before the boundary is re-sent
    diagnostics_period: 1.0      # s of wall time between /diagnostics messages
    # --- outputs -----------------------------------------------------------------------
    plant_state_rate: 100.0      # Hz (lockstep: once per control period)
    publish_midpoint: false      # perfect sensing: true midpoint on /ccr/midpoint
    midpoint_rate: 100.0         # Hz (lockstep: once per control period)
    marker_rate: 25.0            # Hz, as the rig's Vicon
    shape_rate: 10.0             # Hz of sim time, backbone curves on /ccr/shape (visualization_msgs/MarkerArray); 0 = off
    shape_in_lockstep: false     # lockstep: publish /ccr/shape too (off by default: a lockstep run is a batch job)
    # --- simulated Vicon (ccr_sim/markers.py documents the model) -----------------------
    marker_noise_mm: 0.5         # mm, standard deviation per axis
    marker_occlusion_probability: 0.01  # per marker and frame (may change while running)
    occluded_markers: ""         # comma-separated marker names occluded in every frame ("" = none; may change while running)
    seed: 0                      # of the marker noise and occlusion generator (and, its own stream, of the capture jitter)
    frame_number_start: 0
    capture_latency: 0.0         # s, mean delay from a frame's capture (its stamp) to its publication (Vicon's processing)
    capture_jitter: 0.0          # s, standard deviation of that delay frame to frame (frames keep their order)
    world_to_vicon: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]  # pose of the world in the Vicon frame: x y z (m), roll pitch yaw (rad)
    marker_set_file: ""          # tip templates + base markers; "" = ccr_model's config/ccr_two_arm_markers.yaml
