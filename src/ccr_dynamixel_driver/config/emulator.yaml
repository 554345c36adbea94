# ccr_dynamixel_emulator_node parameters (the rehearsal graph's emulated AX-12A bus). The
# defaults are those of ccr_dynamixel_driver/emulator_node.py (SCHEMA).
/**:
  ros__parameters:
    link: /tmp/ccr_ttyDXL        # port symlink the driver opens (its `port` parameter)
    ids: [1, 2, 3]               # emulated servo ids (driver.yaml's ids)
    position: 512                # initial position of every servo, ticks
    time_constant: 0.03          # s, first-order lag of the emulated position loop
    publish_rate: 50.0           # Hz of /ccr/servo_states and /ccr/servo_goals
    diagnostics_period: 0.5      # s between /diagnostics
    disconnect_duration: 2.0     # s the port stays gone after ~/disconnect
    fault_servo_id: 1            # the servo ~/overload acts on
