# ccr_vicon_source_node parameters (ccr_vicon_source_node --ros-args --params-file config/source.yaml).
# The defaults are those of ccr_vicon_bridge/source_params.py (SCHEMA); a test keeps them equal.
/**:
  ros__parameters:
    backend: datastream          # motioncapture (rigid-body poses, any capture system) | datastream (Vicon markers, needs pyvicon-datastream) | csv (marker replay)
    host: localhost:801          # capture server (DataStream: host:port)
    subjects: [""]               # datastream: subjects to read, [""] = every subject | motioncapture: base plate's subject, then one per tip in marker-set order
    mocap_type: vicon            # motioncapture: vicon | optitrack | optitrack_closed_source | qualisys | vrpn | nokov | motionanalysis | fzmotion | mock
    mocap_options: [""]          # motioncapture: extra key=value settings of the library, [""] = none
    csv_file: ""                 # backend csv: capture file (frame_number, name_x, name_y, name_z ... in mm)
    loop: false                  # backend csv: start over at the end (else exit 0)
    rate: 250.0                  # Hz: DataStream polling rate, or CSV replay frames per second
    frame_id: vicon              # frame of the published positions
    reconnect_initial: 0.5       # s before the first reconnect attempt; doubles after each failure
    reconnect_max: 5.0           # s, cap of the reconnect backoff
    wait_for_subscribers: 0      # > 0: start publishing once the output topic (markers or subject poses) has this many subscribers
    wait_timeout: 10.0           # s of wall time such a wait lasts at most
