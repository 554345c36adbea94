# The rig: Vicon DataStream markers -> bridge -> controller (own model, 25 Hz) -> AX-12A
# driver. The driver is a lifecycle node: the launcher configures it (port opened, servos
# checked) and activates it (torque on); stopping it turns torque off on every servo.
#   ccr-launch hardware port:=/dev/ttyUSB0 vicon_host:=192.168.10.1:801 record:=true
arguments:
  mode: adaptive
  scenario: regulation
  port: /dev/ttyUSB0        # the servos' serial adapter
  vicon_host: "localhost:801"  # the Vicon DataStream server, host:port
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
    parameters: {backend: datastream, host: $(vicon_host)}
    required: true
  - name: bridge
    package: ccr_vicon_bridge
    executable: ccr_vicon_bridge_node
    params_files: [package://ccr_vicon_bridge/config/bridge.yaml]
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
