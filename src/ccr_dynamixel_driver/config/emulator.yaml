# ccr_dynamixel_emulator_node parameters (--ros-args --params-file emulator.yaml), written by `make
# params` from SCHEMA in ccr_dynamixel_driver/emulator_node.py: change the schema, not this file.
# The emulated AX-12A bus of the rehearsal graph.
/**:  # any node name, any namespace (ccr-launch GRAPH namespace:=/NS)
  ros__parameters:
    link: /tmp/ccr_ttyDXL        # path of the port symlink the driver opens (its `port` parameter)
    ids: [1, 2, 3]               # emulated servo ids (the driver's ids); each 0..253
    position: 512                # initial position of every servo, ticks; 0..1023
    time_constant: 0.03          # s, first-order lag of the emulated position loop; (0, 10]
    publish_rate: 50.0           # Hz of /ccr/servo_states and /ccr/servo_goals; (0, 1000]
    diagnostics_period: 0.5      # s of wall time between /diagnostics; > 0
    disconnect_duration: 2.0     # s the port stays gone after ~/disconnect; > 0; may change while
                                 # running
    fault_servo_id: 1            # the servo ~/overload acts on; 0..253; may change while running
