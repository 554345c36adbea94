# ccr_dynamixel_driver_node parameters (load with --ros-args --params-file config/driver.yaml).
# One AX-12A per actuated tendon pair; every list is parallel to `ids`. The defaults are those
# of ccr_dynamixel_driver/config.py (SCHEMA); a test keeps them equal.
/**:
  ros__parameters:
    port: /dev/ttyUSB0          # serial adapter (or the emulator's printed path)
    baud_rate: 1000000          # AX-12A factory default, bit/s
    ids: [1, 2, 3]
    tendons: [u1, u2, u3]       # TendonCommand names, same order as ids
    directions: [1, 1, 1]       # +1: pulling the "+" tendon in raises the ticks
    zero_ticks: [512, 512, 512] # servo position at zero tendon displacement
    min_ticks: [212, 212, 212]  # also written as CW Angle Limit
    max_ticks: [812, 812, 812]  # also written as CCW Angle Limit
    shaft_diameter: 0.01        # m; placeholder until measured on the rig (not in the paper)
    rate: 25.0                  # Hz, the paper's actuation rate
    command_timeout: 0.25       # s; an older command holds position
    torque_off_timeout: 2.0     # s; no command this long (after a first one): torque off
    resume_ramp_time: 1.0       # s; after a reconnect or torque release, goals ramp to the commands
    moving_speed: 300           # 0.111 rpm units (about 3.5 rad/s); 0 = no speed limit
    torque_limit: 512           # 0.1 % units of max torque
    return_delay: 0             # 2 us units
    check_stamp_age: true       # refuse commands stamped over command_timeout off this clock
