# The paper's simulation study over topics (Section V): ccr_sim in lockstep with perfect
# sensing, the controller on the sim's ground-truth state, one control update per plant step.
#   ccr-launch sim mode:=nominal scenario:=tracking record:=true output:=bags/tracking.mcap
arguments:
  mode: adaptive            # adaptive | nominal | baseline | oracle
  scenario: regulation      # regulation | tracking | trajectory (trajectory_file)
  trajectory_file: ""       # the reference of scenario trajectory (ccr_controller/reference.py)
  control_period: $(scenario_dt)   # s, lockstep period: the scenario's dt (ccr_controller/gains.py)
  record: "false"           # true: record every ccr/* topic, /clock and /diagnostics to MCAP
  output: ""                # bag path ("" = the recorder's timestamped default)
  start_paused: "false"     # true: the sim waits for ~/pause false (ccr-experiment does that)
  inertia_scale: "0.7"      # plant inertia / nominal (sim; controller: V and the oracle)
  seed: "0"                 # of the sim's marker noise (no effect on this graph's perfect sensing)
ready:                      # ccr-experiment starts the run once these exist
  - {topic: ccr/plant_state, node: ccr_controller}
  - {topic: ccr/tendon_command, node: ccr_sim}
stop:                       # the graph at once, the recorder last (it hears everything)
  - [controller, sim]
  - [recorder]
nodes:
  # first started, last stopped: nothing published by the others is lost
  - name: recorder
    condition: $(record)
    package: ccr_bringup
    executable: ccr_recorder
    params_files: [package://ccr_bringup/config/recorder.yaml]
    # four messages per 0.35 ms step: a timer takes every queue each 10 ms instead of an
    # executor wake-up per message, a third of the recorder's CPU (docs/bags.md)
    parameters: {use_sim_time: true, output: $(output), take_period: 0.01}
  # the sim and the controller take turns every step: one process (ccr_container) saves the
  # hop between processes, a third of the period (docs/lockstep.md)
  - name: sim
    package: ccr_sim
    executable: ccr_sim_node
    container: loop
    params_files: [package://ccr_sim/config/sim.yaml]
    env: {CCR_EXECUTOR: events}           # rclpy's EventsExecutor: half the per-period cost
    parameters:
      timing_mode: lockstep
      dt: $(scenario_dt)                  # the scenario's (ccr_controller/gains.py)
      control_period: $(control_period)
      integrator: euler                   # the paper's integrator
      start_state: nominal_equilibrium    # as ccr-simulate
      # perfect sensing: the plant state carries the true midpoint, the controller takes it
      # from there (midpoint_from_state), so no midpoint topic per period
      publish_midpoint: false
      # the stamps carry the time of the exchange; /clock only for the time sources and the
      # recorder's log time (docs/lockstep.md)
      clock_rate: 100.0
      start_paused: $(start_paused)
      inertia_scale: $(inertia_scale)
      seed: $(seed)
    required: true
  - name: controller
    package: ccr_controller
    executable: ccr_controller_node
    container: loop
    params_files: [package://ccr_controller/config/controller.yaml]
    env: {CCR_EXECUTOR: events}
    parameters:
      use_sim_time: true
      state_source: plant
      mode: $(mode)
      scenario: $(scenario)
      trajectory_file: $(trajectory_file)
      true_inertia_scale: $(inertia_scale)  # V with the plant's true theta; the oracle's theta
      # lockstep: the sim waits for the command, so waiting for the plant state's own midpoint
      # costs nothing; the default 0.05 s would, after a stall of the 2 cores, update with the
      # previous midpoint and the run would leave the offline loop's trajectory
      sync_timeout: 5.0
      midpoint_from_state: true           # the sim's true midpoint, in the plant state
    required: true
