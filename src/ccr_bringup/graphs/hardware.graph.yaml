# The rig: motion capture (rigid-body subjects through the motioncapture wheel) -> bridge ->
# controller (own model, 25 Hz) -> AX-12A driver. The driver is a lifecycle node: the launcher
# configures it (port opened, servos checked) and activates it (torque on); stopping it turns
# torque off on every servo. The capture software tracks three subjects (docs/hardware.md): the
# base plate, whose frame is the world frame, and each arm's tip, whose frame is that arm's tip
# frame.
#   ccr-launch hardware port:=/dev/ttyUSB0 vicon_host:=192.168.10.1 record:=true
#   ccr-launch hardware mocap_type:=optitrack vicon_host:=192.168.10.2
# The split a lab uses (docs/hardware.md, "Two or three PCs"): the capture PC runs the source
# (`capture`), the control PC the bridge, the controller and the recorder (`control`), the
# computer at the servo bus the driver (`bus`; on the control PC where there is no third one):
#   ccr-launch hardware --host capture vicon_host:=localhost        # on the capture PC
#   ccr-launch hardware --host control,bus port:=/dev/ttyUSB0       # on the control PC
# Started whole on one PC (no --host), discovery stays on that PC (LOCALHOST).
arguments:
  mode: adaptive
  scenario: regulation
  port: /dev/ttyUSB0        # the servos' serial adapter
  mocap_type: vicon         # vicon | optitrack | qualisys | vrpn | nokov | ... (ccr_vicon_bridge README)
  vicon_host: "localhost"   # the capture server's host (as the capture system's SDK takes it)
  subjects: "[base_plate, arm1_tip, arm2_tip]"  # base plate, then each tip in marker-set order
  record: "true"
  output: ""
  mocap_options: '[""]'     # the capture system's options (e.g. the `mock` system's bodies)
  # real-time scheduling (docs/hardware.md, "Preparing a lab PC"); refused: a WARN, normal run
  rt_priority: "50"         # SCHED_FIFO priority of the bridge and the controller (0: none)
  # the driver's (0: none): its port handler sleeps on the port while a status packet is
  # on its way (ccr_dynamixel_driver/blocking_port.py), so it leaves the core to the others
  driver_rt_priority: "50"
  rt_cpus: ""               # CPUs of the real-time nodes, e.g. [1] (a core kept by isolcpus)
  lock_memory: "false"      # mlockall in the real-time nodes
ready:                      # ccr-experiment and the hosts' launchers wait for these
  - {topic: ccr/vicon/subject_poses, node: ccr_vicon_bridge}
  - {topic: ccr/midpoint, node: ccr_controller}
  - {topic: ccr/tendon_command, node: ccr_dynamixel_driver}
nodes:
  - name: recorder
    condition: $(record)
    package: ccr_bringup
    executable: ccr_recorder
    params_files: [package://ccr_bringup/config/recorder.yaml]
    parameters: {output: $(output)}
    host: control
  - name: vicon_source
    package: ccr_vicon_bridge
    executable: ccr_vicon_source_node
    params_files: [package://ccr_vicon_bridge/config/source.yaml]
    parameters: {backend: motioncapture, mocap_type: $(mocap_type), host: $(vicon_host),
                 subjects: $(subjects), mocap_options: $(mocap_options)}
    required: true
    host: capture
  - name: bridge
    package: ccr_vicon_bridge
    executable: ccr_vicon_bridge_node
    params_files: [package://ccr_vicon_bridge/config/bridge.yaml]
    parameters: {input: subject_poses}
    required: true
    ros_name: ccr_vicon_bridge
    host: control
    rt_priority: $(rt_priority)
    cpu_affinity: $(rt_cpus)
    lock_memory: $(lock_memory)
  - name: controller
    package: ccr_controller
    executable: ccr_controller_node
    params_files: [package://ccr_controller/config/controller.yaml]
    parameters: {state_source: model, mode: $(mode), scenario: $(scenario)}
    required: true
    ros_name: ccr_controller
    host: control
    rt_priority: $(rt_priority)
    cpu_affinity: $(rt_cpus)
    lock_memory: $(lock_memory)
  - name: driver
    package: ccr_dynamixel_driver
    executable: ccr_dynamixel_driver_node
    params_files: [package://ccr_dynamixel_driver/config/driver.yaml]
    parameters: {port: $(port)}
    ros_name: ccr_dynamixel_driver
    lifecycle: true           # ccr-launch configures, then activates it (torque on)
    required: true
    host: bus
    rt_priority: $(driver_rt_priority)
    cpu_affinity: $(rt_cpus)
    lock_memory: $(lock_memory)
