# The rig: motion capture (rigid-body subjects through the motioncapture wheel) -> bridge ->
# controller (own model, 25 Hz) -> AX-12A driver. The driver is a lifecycle node: the launcher
# configures it (port opened, servos checked) and activates it (torque on); stopping it turns
# torque off on every servo. The capture software tracks three subjects (docs/hardware.md): the
# base plate, whose frame is the world frame, and each arm's tip, whose frame is that arm's tip
# frame.
#   ccr-launch hardware port:=/dev/ttyUSB0 vicon_host:=192.168.10.1 record:=true
#   ccr-launch hardware mocap_type:=optitrack vicon_host:=192.168.10.2
arguments:
  mode: adaptive
  scenario: regulation
  port: /dev/ttyUSB0        # the servos' serial adapter
  mocap_type: vicon         # vicon | optitrack | qualisys | vrpn | nokov | ... (ccr_vicon_bridge README)
  vicon_host: "localhost"   # the capture server's host (as the capture system's SDK takes it)
  subjects: "[base_plate, arm1_tip, arm2_tip]"  # base plate, then each tip in marker-set order
  record: "true"
  output: ""
nodes:
  - name: recorder
    condition: $(record)
    package: ccr_bringup
    executable: ccr_recorder
    params_files: [package://ccr_bringup/config/recorder.yaml]
    parameters: {output: $(output)}
  - name: vicon_source
    package: ccr_vicon_bridge
    executable: ccr_vicon_source_node
    params_files: [package://ccr_vicon_bridge/config/source.yaml]
    parameters: {backend: motioncapture, mocap_type: $(mocap_type), host: $(vicon_host),
                 subjects: $(subjects)}
    required: true
  - name: bridge
    package: ccr_vicon_bridge
    executable: ccr_vicon_bridge_node
    params_files: [package://ccr_vicon_bridge/config/bridge.yaml]
    parameters: {input: subject_poses}
    required: true
  - name: controller
    package: ccr_controller
    executable: ccr_controller_node
    params_files: [package://ccr_controller/config/controller.yaml]
    parameters: {state_source: model, mode: $(mode), scenario: $(scenario)}
    required: true
  - name: driver
    package: ccr_dynamixel_driver
    executable: ccr_dynamixel_driver_node
    params_files: [package://ccr_dynamixel_driver/config/driver.yaml]
    parameters: {port: $(port)}
    ros_name: ccr_dynamixel_driver
    lifecycle: true           # ccr-launch configures, then activates it (torque on)
    required: true
