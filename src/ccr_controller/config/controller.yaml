# ccr_controller_node parameters (--ros-args --params-file controller.yaml), written by `make
# params` from SCHEMA in ccr_controller/params.py: change the schema, not this file. SI units. A
# gain left unset takes the default of the scenario and state source (ccr_controller/gains.py,
# docs/gains.md; the same for every mode).
/**:  # any node name, any namespace (ccr-launch GRAPH namespace:=/NS)
  ros__parameters:
    mode: adaptive               # control law (identical gains); one of: adaptive | nominal |
                                 # baseline | oracle
    state_source: model          # model: the rig's scheme (own model, displacements) | plant: sim
                                 # ground truth
    scenario: regulation         # regulation | tracking (Section V) | trajectory (trajectory_file)
    trajectory_file: ""          # trajectory YAML for scenario trajectory
    reference_frame: equilibrium # equilibrium: the scenario's motion from this model's rest
                                 # midpoint | paper: absolute
    system_file: ""              # system YAML; '' = ccr_model's config/ccr_two_arm.yaml
    # gains:
      # lambda:                  # Lambda, 1/s: 1 (x I3), 3 (diagonal) or 9 (row-major) entries;
                                 # unset: scenario's
      # ks:                      # K_s: 1 (x I_n), n or n*n entries; unset: scenario's
      # gamma:                   # Gamma: 1 (x I_p), p or p*p entries; unset: scenario's
    adaptation:
      law: composite             # adaptive mode's theta_hat_dot: composite (scaled, projected,
                                 # prediction error) | paper (eq. 46)
      kappa: 30.0                # composite law: weight of the normalized prediction-error term;
                                 # >= 0
      band: [0.2, 5.0]           # composite law: theta_hat kept within [low, high] x nominal;
                                 # 2 entries
      filter_time: 0.0           # s, composite law: low-pass of the prediction-error regression;
                                 # >= 0
    scheme: two_dof              # model source: two_dof (the law on the model's own midpoint, the
                                 # measurement through the observer's offset, the delay compensated;
                                 # Lambda 10 1/s with the constrained task inverse) | paper (the
                                 # measured midpoint held over each period; gains 0.03 x Table II)
    # observer:
      # time_constant:           # s, model source: e uses the model's midpoint plus the measured
                                 # offset low-passed with this time constant; 0 = the measured
                                 # midpoint held (the paper's scheme); unset: the scheme's (two_dof
                                 # 0.5, paper 0); >= 0
    delay:
      # compensate:              # model source: send the displacements the model has when the
                                 # servos will have reached them (measured delay + servo_lag past
                                 # the period); unset: the scheme's (two_dof true, paper false)
      servo_lag: 0.03            # s, model source: how long the servos take to follow a goal, added
                                 # to the measured delay (the AX-12A's position loop: about 30 ms);
                                 # >= 0
      # servo_inverse:           # model source, with the compensation: the servos' lag taken by
                                 # sending the goal that brings a first-order servo of that lag to
                                 # the displacement by the period's end, instead of aiming servo_lag
                                 # further ahead; unset: the scheme's (false in both)
      initial: 0.02              # s, model source: the delay from capture to actuation assumed
                                 # until ccr/command_applied reports one; >= 0
      window: 25                 # model source: reported delays in the median of the delay
                                 # estimate; >= 1
    # task_inverse:              # how qdot_r is made from xdot_r: projected (the paper's P J^+, eq.
                                 # 37) | constrained ((J P)^+: J qdot_r = xdot_r exactly, Lambda in
                                 # 1/s); unset: the scheme's with the model source (two_dof
                                 # constrained, paper projected), projected with the plant source
    # tendon_stiffness:          # N/m, model source: each tendon pair's stiffness between servo and
                                 # backbone; the displacements sent add the stretch u / k under the
                                 # model's tensions (0: inextensible); unset: the scheme's (two_dof
                                 # 3e+06, the simulated rig's, paper 0); >= 0
    shaper:
      # enabled:                 # model source: shape the displacements sent (a ZVD shaper) not to
                                 # ring the plant's own mode with the displacements held; unset: the
                                 # scheme's (two_dof true, paper false)
      kind: zvd                  # model source: zvd (three impulses over a period of the mode:
                                 # robust to 20 % off its frequency) | zv (two, over half a period:
                                 # a faster start, less robust)
      start: zv                  # model source: the shaper of the first step from rest (the
                                 # displacement the first measurement asks for), the motion after it
                                 # shaped by shaper.kind: zv (half a period: the start a ZVD would
                                 # spend a whole period on, its ringing of a mode off the model's
                                 # decayed by the tail) | same (shaper.kind's)
      frequency: 0.0             # Hz, model source: the mode the shaper is for; 0 = the
                                 # controller's model's own with the displacements held, at its rest
                                 # state (ccr_model/held_modes.py); >= 0
      # damping_ratio:           # model source: that mode's damping ratio; unset: the model's (with
                                 # shaper.frequency 0) or 0; [0, 0.99]
    tension_bound: 20.0          # N, per tendon pair; > 0
    model_integrator: linear_implicit # model source: linear_implicit (the law's velocity feedback
                                 # at the new velocity, stable to 8 ms) | semi_implicit | euler (the
                                 # paper's)
    # model_dt:                  # s, model substep (state_source model); unset: 0.004 s for
                                 # linear_implicit, the scenario's dt for the explicit integrators;
                                 # > 0
    measurement_period: 0.04     # s, midpoint period the model integrates per sample; > 0
    max_period: 0.2              # s, a longer gap restarts the model clock instead of integrating
                                 # it; > 0
    midpoint_timeout: 0.25       # s (wall clock) without a midpoint: hold the last command, WARN;
                                 # > 0
    watchdog_rate: 10.0          # Hz: diagnostics, held commands while stale; > 0
    sync_midpoint: true          # plant source: pair each plant state with the midpoint of its
                                 # stamp
    sync_timeout: 0.05           # s (wall clock) to wait for that midpoint; >= 0
    midpoint_from_state: false   # plant source: the plant state's own midpoint (perfect sensing)
                                 # instead of the midpoint topic
    true_inertia_scale: 0.0      # > 0 (simulation): V computed with theta = scale x nominal; >= 0
    frame_id: world              # frame of the published messages
