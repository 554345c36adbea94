# ccr_vicon_source_node parameters (ccr_vicon_source_node --ros-args --params-file config/source.yaml).
# The defaults are those of ccr_vicon_bridge/source_params.py (SCHEMA); a test keeps them equal.
/**:
  ros__parameters:
    backend: datastream          # datastream (live Vicon, needs pyvicon-datastream) | csv (replay)
    host: localhost:801          # DataStream server, host:port
    subjects: [""]               # subjects to read; [""] = every subject the server streams
    csv_file: ""                 # backend csv: capture file (frame_number, name_x, name_y, name_z ... in mm)
    loop: false                  # backend csv: start over at the end (else exit 0)
    rate: 250.0                  # Hz: DataStream polling rate, or CSV replay frames per second
    frame_id: vicon              # frame of the published positions
    reconnect_initial: 0.5       # s before the first reconnect attempt; doubles after each failure
    reconnect_max: 5.0           # s, cap of the reconnect backoff
    wait_for_subscribers: 0      # > 0: start publishing once /ccr/vicon/markers has this many subscribers
    wait_timeout: 10.0           # s of wall time such a wait lasts at most
