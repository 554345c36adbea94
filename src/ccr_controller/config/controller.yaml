# ccr_controller_node parameters (ccr_controller/params.py validates them; unknown names are
# refused). SI units. A gain not given here takes the default of the scenario and state source
# (ccr_controller/gains.py: the same for the three modes; its docstring has the gain study).
# No gains are set here, so each scenario and state source gets its own defaults (regulation,
# plant: Lambda diag(9e5, 4.5e4, 2.25e5) = 0.3 x Table II; model: 0.03 x Table II, sampled at
# 25 Hz). To fix gains for every run, uncomment the block below.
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
    observer:                    # state_source model (ccr_controller/rig_observer.py)
      time_constant: 0.0         # s: e uses the model's midpoint + the measured offset low-passed with it; 0 = measured midpoint held (the paper's)
    tension_bound: 20.0          # N, per tendon pair
    # model_dt: 3.5e-4           # s, model substep (state_source: model); unset: the scenario's dt (ccr_controller/gains.py)
    measurement_period: 0.04     # s, midpoint period the model integrates per sample (25 Hz rig)
    max_period: 0.2              # s, a longer gap restarts the model clock instead of integrating it
    midpoint_timeout: 0.25       # s (wall clock) without a midpoint: hold the last command, WARN
    watchdog_rate: 10.0          # Hz: diagnostics, held commands while stale
    sync_midpoint: true          # plant source: pair each plant state with the midpoint of its stamp
    sync_timeout: 0.05           # s (wall clock) to wait for that midpoint
    midpoint_from_state: false   # plant source: the plant state's own midpoint (perfect sensing) instead of the midpoint topic
    true_inertia_scale: 0.0      # > 0 (simulation): V computed with theta = scale x nominal
    frame_id: world
