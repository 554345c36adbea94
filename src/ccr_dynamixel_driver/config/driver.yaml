# ccr_dynamixel_driver_node parameters (--ros-args --params-file driver.yaml), written by `make
# params` from SCHEMA in ccr_dynamixel_driver/config.py: change the schema, not this file. One
# AX-12A per actuated tendon pair; every list is parallel to `ids`.
/**:  # any node name, any namespace (ccr-launch GRAPH namespace:=/NS)
  ros__parameters:
    port: /dev/ttyUSB0           # serial adapter (or the emulator's printed path)
    baud_rate: 1000000           # bit/s, one of [9600, 19200, 57600, 115200, 500000, 1000000]
                                 # (AX-12A factory default 1000000)
    ids: [1, 2, 3]               # servo ids, one per actuated tendon pair; each 0..253
    tendons: [u1, u2, u3]        # TendonCommand names, same order as ids
    directions: [1, 1, 1]        # +1: pulling the '+' tendon in raises the ticks; -1: lowers them;
                                 # each -1..1
    zero_ticks: [512, 512, 512]  # servo position at zero tendon displacement; each 0..1023
    min_ticks: [212, 212, 212]   # also written as CW Angle Limit; each 0..1023
    max_ticks: [812, 812, 812]   # also written as CCW Angle Limit; each 0..1023
    shaft_diameter: 0.01         # m, of the tendon shaft (placeholder until measured on the rig)
    rate: 25.0                   # Hz, command/feedback cycles (the paper's actuation rate);
                                 # (0, 1000]
    command_timeout: 0.25        # s; an older command holds position; > 0
    torque_off_timeout: 2.0      # s without a fresh command (after a first one) before torque goes
                                 # off on every servo; above command_timeout; > 0
    resume_ramp_time: 1.0        # s over which the goals move from where the servos held to the
                                 # commands, after a reconnect or a torque release (the controller
                                 # ran on meanwhile: no jump); >= 0
    moving_speed: 300            # 0.111 rpm units (300: about 3.5 rad/s); 0 = no speed limit;
                                 # 0..1023
    torque_limit: 512            # 0.1 % units of max torque; 1..1023
    return_delay: 0              # 2 us units; 0..254
    check_stamp_age: true        # refuse a command stamped more than command_timeout before or
                                 # after the driver's clock (the stamps must be on that clock:
                                 # system time on the rig and in the rehearsal graph); the stamps'
                                 # order is checked either way
