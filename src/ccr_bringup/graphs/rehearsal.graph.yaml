# The rig's graph (hardware.graph.yaml) before a servo moves: the same bridge, controller and driver
# with the same parameters, and two substitutions only. The Vicon source is the simulator's
# marker stream; the serial port is ccr_dynamixel_emulator_node's pseudo-terminal. The
# emulated servos' shaft angles (/ccr/servo_states) wind the simulated tendons, so the loop is
# markers -> bridge -> controller (model, 25 Hz) -> driver -> Protocol 1.0 over the pty ->
# emulated servos -> tendon displacements -> plant, the plant paced by the wall clock.
#   ccr-launch rehearsal record:=true
#   ccr-experiment --graph rehearsal --scenario regulation --controller adaptive --duration 30
# Split across hosts as the rig is (docs/hardware.md, "Two or three PCs"): the simulated rig,
# which is the capture system and the mechanics, on `capture`; bridge, controller and
# recorder on `control`; the emulated bus and its driver on `bus` (a pty is local).
#   ccr-launch rehearsal --host capture   # one terminal (or PC) per host
arguments:
  mode: adaptive
  scenario: regulation      # regulation | tracking | trajectory (trajectory_file)
  trajectory_file: ""       # the reference of scenario trajectory (ccr_controller/reference.py)
  port: /tmp/ccr_rehearsal_ttyDXL   # the emulator's port symlink, the driver's `port`
  record: "true"
  output: ""
  start_paused: "false"     # true: the sim waits for ~/pause false (ccr-experiment does that)
  inertia_scale: "0.7"      # plant inertia / nominal (the simulated rig)
  seed: "0"                 # of the simulated markers' noise
  plant_dt: "0.001"         # s, the simulated plant's step (semi-implicit)
  # the simulated capture system's processing delay of each marker frame (s; mean and
  # frame-to-frame spread)
  capture_latency: "0.0"
  capture_jitter: "0.0"
  # the parameter files of the nodes: a lab checks its rig's new ones by passing them here
  sim_params: package://ccr_sim/config/sim.yaml
  emulator_params: package://ccr_dynamixel_driver/config/emulator.yaml
  bridge_params: package://ccr_vicon_bridge/config/bridge.yaml
  controller_params: package://ccr_controller/config/controller.yaml
  driver_params: package://ccr_dynamixel_driver/config/driver.yaml
  # real-time scheduling (docs/hardware.md, "Preparing a lab PC"); refused: a WARN, normal run
  rt_priority: "50"         # SCHED_FIFO priority of the bridge and the controller (0: none)
  # the driver's (0: none): its port handler sleeps on the port while a status packet is
  # on its way (ccr_dynamixel_driver/blocking_port.py), so it leaves the core to the others
  driver_rt_priority: "50"
  rt_cpus: ""               # CPUs of the real-time nodes, e.g. [1] (a core kept by isolcpus)
  lock_memory: "false"      # mlockall in the real-time nodes
ready:                      # ccr-experiment starts the run once these exist
  - {topic: ccr/vicon/markers, node: ccr_vicon_bridge}
  - {topic: ccr/midpoint, node: ccr_controller}
  - {topic: ccr/tendon_command, node: ccr_dynamixel_driver}
  - {topic: ccr/servo_states, node: ccr_sim}
nodes:
  - name: recorder
    condition: $(record)
    package: ccr_bringup
    executable: ccr_recorder
    params_files: [package://ccr_bringup/config/recorder.yaml]
    parameters: {output: $(output)}
    host: control
  # substitution 1: the simulated rig as the Vicon source (and the plant the servos move)
  - name: sim
    package: ccr_sim
    executable: ccr_sim_node
    params_files: [$(sim_params)]
    parameters:
      timing_mode: realtime               # a driver and a serial line run in real time
      # the bridge, controller and driver run on the system clock, as on the rig: every stamp
      # the sim publishes is the system time of its plant instant (/clock stays sim time)
      stamp_clock: system
      # the plant stands in for the rig: its step is the simulator's own business (the
      # controller keeps its model step). 1 ms semi-implicit is stable with the tendon modes
      # (ccr_model/tendon_servo.py) and a third of the paper's 0.35 ms steps, so the plant
      # keeps up with the wall clock beside five other nodes on two cores
      dt: $(plant_dt)
      integrator: semi_implicit
      actuation_mode: displacement
      actuation_source: servo_states      # the emulated servo shafts wind the tendons
      # the rig's mechanics as config/driver.yaml describes them (zero_ticks 512 = angle 0,
      # directions +1, 10 mm shafts); a lab sets these to its rig as built
      servo_joints: [id_1, id_2, id_3]
      servo_directions: [1, 1, 1]
      servo_zero_angles: [0.0, 0.0, 0.0]
      servo_shaft_diameter: 0.01
      publish_midpoint: false             # the midpoint comes from the markers
      start_paused: $(start_paused)
      inertia_scale: $(inertia_scale)
      seed: $(seed)
      marker_rate: 25.0                   # the rig's Vicon rate
      capture_latency: $(capture_latency)
      capture_jitter: $(capture_jitter)
      clock_rate: 100.0                   # nothing here runs on /clock; the recorder's record
    required: true
    ros_name: ccr_sim
    host: capture                         # markers out; the servos' shafts (bus host) in
  # substitution 2: the emulated AX-12A bus behind the port symlink
  - name: emulator
    package: ccr_dynamixel_driver
    executable: ccr_dynamixel_emulator_node
    params_files: [$(emulator_params)]
    parameters: {link: $(port)}
    required: true
    host: bus
  # from here on hardware.graph.yaml's nodes, as it starts them
  - name: bridge
    package: ccr_vicon_bridge
    executable: ccr_vicon_bridge_node
    params_files: [$(bridge_params)]
    required: true
    ros_name: ccr_vicon_bridge
    host: control
    rt_priority: $(rt_priority)
    cpu_affinity: $(rt_cpus)
    lock_memory: $(lock_memory)
  - name: controller
    package: ccr_controller
    executable: ccr_controller_node
    params_files: [$(controller_params)]
    parameters: {state_source: model, mode: $(mode), scenario: $(scenario),
                 trajectory_file: $(trajectory_file)}
    required: true
    ros_name: ccr_controller
    host: control
    rt_priority: $(rt_priority)
    cpu_affinity: $(rt_cpus)
    lock_memory: $(lock_memory)
  - name: driver
    package: ccr_dynamixel_driver
    executable: ccr_dynamixel_driver_node
    params_files: [$(driver_params)]
    parameters: {port: $(port)}
    wait_for: $(port)                     # the emulator's pty is there before the handshake
    required: true
    ros_name: ccr_dynamixel_driver
    lifecycle: true                       # as on the rig: configured, then activated
    host: bus
    rt_priority: $(driver_rt_priority)
    cpu_affinity: $(rt_cpus)
    lock_memory: $(lock_memory)
