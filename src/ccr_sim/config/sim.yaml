# ccr_sim_node parameters (--ros-args --params-file sim.yaml), written by `make params` from SCHEMA
# in ccr_sim/params.py: change the schema, not this file. SI units unless a name says otherwise;
# ccr_sim/actuation.py documents the tendon model, ccr_sim/markers.py the simulated Vicon.
/**:  # any node name, any namespace (ccr-launch GRAPH namespace:=/NS)
  ros__parameters:
    system_file: ""              # system YAML; '' = ccr_model's config/ccr_two_arm.yaml
    inertia_scale: 0.7           # true screw inertia = scale x nominal (mass and gravity); > 0
    start_state: equilibrium     # equilibrium: the true plant's rest point | nominal_equilibrium:
                                 # ccr_model's (as ccr-simulate starts)
    dt: 3.5e-4                   # s, integration step (the paper's); [1e-06, 0.05]
    integrator: semi_implicit    # plant integrator (euler: the paper's); one of: euler |
                                 # semi_implicit | rk4
    baumgarte_time: 0.01         # s, loop-closure stabilisation time constant; > 0
    actuation_mode: tension      # tension (force-driven) | displacement (position-controlled); may
                                 # change while running
    tension_bound: 20.0          # N, |u| is clipped to this in both modes (Table I); > 0
    tendon_stiffness: 3.0e+6     # N/m, k of displacement mode's tendon: u = k (S_cmd - S) - c Sdot;
                                 # > 0
    tendon_damping: 4000.0       # N s/m, c of that tendon; >= 0
    actuation_source: command    # command: /ccr/tendon_command | servo_states: the servos' shaft
                                 # angles on /ccr/servo_states (servo_coupling.py; displacement
                                 # mode)
    servo_joints: [id_1, id_2, id_3] # servo_states: the servo joint winding each actuated pair, in
                                 # the plant's order
    servo_directions: [1, 1, 1]  # servo_states: +1: a rising angle pulls the pair's '+' tendon in;
                                 # each -1..1
    servo_zero_angles: [0.0, 0.0, 0.0] # servo_states: rad, shaft angle at zero tendon displacement
    servo_shaft_diameter: 0.01   # servo_states and servo_motion: m, of the tendon shafts; > 0
    servo_motion: false          # displacement mode, command source: each tendon follows its
                                 # command like an AX-12A (a lag of servo_time_constant, the speed
                                 # limit servo_speed; servo_motion.py); false: at the command at
                                 # once (ideal servos)
    servo_time_constant: 0.03    # servo_motion: s, first-order lag of the servos' position loop
                                 # (the bus emulator's); [0, 1]
    servo_speed: 3.487           # servo_motion: rad/s of the shaft, the speed limit (AX-12A at
                                 # Moving Speed 300: 300 x 0.111 rpm); tendon speed = this x
                                 # servo_shaft_diameter / 2; 0 = no limit; >= 0
    timing_mode: realtime        # realtime (wall-clock paced) | lockstep (deterministic)
    start_paused: false          # true: wait for ~/pause false (e.g. until every node of the graph
                                 # is up)
    stamp_clock: sim             # clock of every published stamp (markers, plant state, shape,
                                 # diagnostics, command_applied): sim = sim time | system = the
                                 # system time of that plant instant (realtime; nodes without
                                 # use_sim_time); /clock always carries sim time
    real_time_factor: 1.0        # realtime: sim seconds per wall second; > 0
    control_period: 0.0035       # s, lockstep period (a multiple of dt); > 0
    plant_state_rate: 100.0      # Hz (lockstep: once per control period); > 0
    marker_rate: 25.0            # Hz, as the rig's Vicon; > 0
    publish_midpoint: false      # perfect sensing: true midpoint on /ccr/midpoint
    midpoint_rate: 100.0         # Hz (lockstep: once per control period); > 0
    clock_rate: 1000.0           # Hz of sim time, /clock; > 0
    shape_rate: 10.0             # Hz of sim time, backbone curves on /ccr/shape; 0 = off; >= 0
    shape_in_lockstep: false     # lockstep: publish /ccr/shape too (off: a lockstep run is a batch
                                 # job)
    marker_noise_mm: 0.5         # mm, standard deviation per axis; >= 0
    marker_occlusion_probability: 0.01 # per marker and frame; [0, 1]; may change while running
    occluded_markers: ""         # comma-separated marker names occluded in every frame ('' = none;
                                 # fault rehearsals); may change while running
    seed: 0                      # of the marker noise and occlusion generator (and, its own stream,
                                 # of the capture jitter); >= 0
    world_to_vicon: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0] # pose of the world in the Vicon frame: x y z
                                 # (m), roll pitch yaw (rad); 6 entries
    marker_set_file: ""          # tip templates + base markers; '' = ccr_model's
                                 # config/ccr_two_arm_markers.yaml
    frame_number_start: 0        # first Vicon frame number; >= 0
    capture_latency: 0.0         # s, mean delay from a marker frame's capture (its stamp) to its
                                 # publication, as Vicon's processing (capture_delay.py); [0, 1]
    capture_jitter: 0.0          # s, standard deviation of that delay, frame to frame (seeded by
                                 # seed; frames keep their order); [0, 1]
    diagnostics_period: 1.0      # s of wall time between /diagnostics; > 0
    overrun_tolerance: 0.005     # s behind schedule that counts as an overrun; > 0
    max_lag: 0.25                # s behind schedule before the schedule slips (that sim time is
                                 # lost); > 0
    max_chunk: 0.02              # s of sim time stepped per lock hold, at most; > 0
    lockstep_resend_period: 0.5  # s of wall time waiting before the boundary is re-sent; > 0
