# ccr_controller_node parameters (ccr_controller/params.py validates them; unknown names are
# refused). SI units. A gain not given here takes the default of the scenario and state source
# (ccr_controller/gains.py: the same for the three modes; its docstring has the gain study).
# No gains are set here, so each scenario, state source and scheme gets its own defaults
# (regulation, plant source and the model source's two_dof scheme: Lambda diag(9e5, 4.5e4,
# 2.25e5) = 0.3 x Table II; the model source's paper scheme: 0.03 x Table II, sampled at 25 Hz). To fix gains for every run, uncomment the block below.
/**:  # any namespace (ccr-launch GRAPH namespace:=/NS)
  ros__parameters:
    mode: adaptive               # adaptive | nominal | baseline | oracle (true theta; needs true_inertia_scale)
    state_source: model          # model: the rig's scheme (own model, displacements) | plant: sim ground truth
    scenario: regulation         # regulation | tracking (Section V) | trajectory (trajectory_file)
    trajectory_file: ""          # trajectory YAML (ccr_controller/reference.py) for scenario: trajectory
    reference_frame: equilibrium # equilibrium: the scenario's motion from this model's rest midpoint | paper: absolute
    system_file: ""              # system YAML; "" = ccr_model's config/ccr_two_arm.yaml
    # gains:
    #   lambda: [9.0e+5, 4.5e+4, 2.25e+5]  # Lambda: 1 (x I3), 3 (diagonal) or 9 (row-major) entries, 1/s
    #   ks: [1.0e-3]                     # K_s: 1 (x I_n), n or n*n entries
    #   gamma: [1.0]                     # Gamma: 1 (x I_p), p or p*p entries; composite law: on theta / theta_nom
    adaptation:                  # the adaptive mode's theta_hat_dot (ccr_controller/adaptation.py)
      law: composite             # composite: scaled, projected, prediction error | paper: eq. 46
      kappa: 30.0                # composite: weight of the normalized prediction-error term
      band: [0.2, 5.0]           # composite: theta_hat within [low, high] x nominal
      filter_time: 0.0           # s, composite: low-pass of the prediction-error regression
    scheme: two_dof              # model source: two_dof (law on the model's midpoint, measurement through the observer, delay compensated) | paper (measured midpoint held)
    # observer:                  # state_source model (ccr_controller/rig_observer.py)
    #   time_constant: 0.5       # s: e uses the model's midpoint + the measured offset low-passed with it; 0 = measured midpoint held (the paper's); unset: the scheme's
    delay:                       # state_source model: the delay compensation (ccr_controller/model_source.py)
      # compensate: true         # send the model's displacements for when the servos will have reached them; unset: the scheme's
      servo_lag: 0.03            # s the servos take to follow a goal, added to the measured delay
      initial: 0.02              # s from capture to actuation assumed until ccr/command_applied reports one
      window: 25                 # reported delays in the median
    # task_inverse: constrained   # qdot_r from xdot_r: projected (the paper's P J^+) | constrained ((J P)^+); unset: the scheme's (plant source: projected)
    # tendon_stiffness: 3.0e+6   # N/m between servo and backbone: the displacements sent add the stretch u / k; unset: the scheme's (paper: 0)
    tension_bound: 20.0          # N, per tendon pair
    model_integrator: linear_implicit  # model source: linear_implicit | semi_implicit | euler (the paper's)
    # model_dt: 4.0e-3           # s, model substep (state_source: model); unset: 4 ms linearly implicit, the scenario's dt explicit
    measurement_period: 0.04     # s, midpoint period the model integrates per sample (25 Hz rig)
    max_period: 0.2              # s, a longer gap restarts the model clock instead of integrating it
    midpoint_timeout: 0.25       # s (wall clock) without a midpoint: hold the last command, WARN
    watchdog_rate: 10.0          # Hz: diagnostics, held commands while stale
    sync_midpoint: true          # plant source: pair each plant state with the midpoint of its stamp
    sync_timeout: 0.05           # s (wall clock) to wait for that midpoint
    midpoint_from_state: false   # plant source: the plant state's own midpoint (perfect sensing) instead of the midpoint topic
    true_inertia_scale: 0.0      # > 0 (simulation): V computed with theta = scale x nominal
    frame_id: world
