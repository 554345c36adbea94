# The rig's graph with the simulator standing in for the hardware: simulated Vicon markers
# through the bridge, the controller's own model (the paper's experimental scheme) commanding
# tendon displacements, the plant paced by the wall clock. Only the processes differ from
# hardware.graph.yaml; every topic and message is the same.
#   ccr-launch sim_rig mode:=adaptive record:=true
arguments:
  mode: adaptive
  scenario: regulation      # regulation | tracking | trajectory (trajectory_file)
  trajectory_file: ""       # the reference of scenario trajectory (ccr_controller/reference.py)
  record: "false"
  output: ""
  start_paused: "false"     # true: the sim waits for ~/pause false (ccr-experiment does that)
  inertia_scale: "0.7"      # plant inertia / nominal (sim; controller: V and the oracle)
  seed: "0"                 # of the simulated markers' noise (ccr-experiment --trials varies it)
  # the plant's step: the scenario's 3.5e-4 s keeps real time on a 2-core machine (the servo
  # tension is compiled into the plant's run, ccr_sim/plant_run.py; docs/speed.md). For a slower
  # machine: the tendons are driven by displacements that change at 25 Hz, so plant_dt:=0.001
  # (semi-implicit) keeps the midpoint within 0.1 mm of the 3.5e-4 s step at about a third of
  # the sim's CPU (tests/test_sim_rig_plant_step.py). The paper's integrator:
  # plant_integrator:=euler
  plant_dt: $(scenario_dt)
  plant_integrator: semi_implicit
  sim_params: package://ccr_sim/config/sim.yaml   # the sim's parameter file (a lab's own)
  bridge_params: package://ccr_vicon_bridge/config/bridge.yaml
  controller_params: package://ccr_controller/config/controller.yaml
  # the simulated rig's timing: the servos' motion (AX-12A, below) and the capture system's
  # processing delay of each marker frame (s; mean and frame-to-frame spread)
  servo_motion: "true"
  capture_latency: "0.0"
  capture_jitter: "0.0"
ready:                      # ccr-experiment starts the run once these exist
  - {topic: ccr/vicon/markers, node: ccr_vicon_bridge}
  - {topic: ccr/midpoint, node: ccr_controller}
  - {topic: ccr/tendon_command, node: ccr_sim}
stop:                       # the graph at once (nothing here needs another to stop), the
  - [controller, bridge, sim]   # recorder last: it hears everything the others published
  - [recorder]
nodes:
  - name: recorder
    condition: $(record)
    package: ccr_bringup
    executable: ccr_recorder
    params_files: [package://ccr_bringup/config/recorder.yaml]
    parameters: {use_sim_time: true, output: $(output)}
  - name: sim
    package: ccr_sim
    executable: ccr_sim_node
    params_files: [$(sim_params)]
    parameters:
      timing_mode: realtime
      dt: $(plant_dt)
      integrator: $(plant_integrator)
      actuation_mode: displacement        # position-controlled tendons, as the servos
      # the servos' motion, as the rig's AX-12A move (ccr_sim/servo_motion.py): the emulator's
      # 0.03 s lag and driver.yaml's moving_speed 300 (300 x 0.111 rpm = 3.487 rad/s) on its
      # 10 mm placeholder shafts
      servo_motion: $(servo_motion)
      servo_time_constant: 0.03
      servo_speed: 3.487
      servo_shaft_diameter: 0.01
      publish_midpoint: false             # the midpoint comes from the markers
      start_paused: $(start_paused)
      inertia_scale: $(inertia_scale)
      seed: $(seed)
      marker_rate: 25.0                   # the rig's Vicon rate
      capture_latency: $(capture_latency)
      capture_jitter: $(capture_jitter)
      # every use_sim_time node handles each /clock message in Python: 100 Hz is plenty for
      # them (control runs on message stamps) and leaves the 2 cores to the graph
      clock_rate: 100.0
    required: true
  - name: bridge
    package: ccr_vicon_bridge
    executable: ccr_vicon_bridge_node
    params_files: [$(bridge_params)]
    parameters: {use_sim_time: true}
    required: true
  - name: controller
    package: ccr_controller
    executable: ccr_controller_node
    params_files: [$(controller_params)]
    parameters:
      use_sim_time: true
      state_source: model
      mode: $(mode)
      scenario: $(scenario)
      trajectory_file: $(trajectory_file)
      true_inertia_scale: $(inertia_scale)  # V with the plant's true theta; the oracle's theta
    required: true
