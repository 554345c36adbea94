# ccr_vicon_source_node parameters (--ros-args --params-file source.yaml), written by `make params`
# from SCHEMA in ccr_vicon_bridge/source_params.py: change the schema, not this file. The
# capture-system source of the hardware graph (markers or rigid-body poses).
/**:  # any node name, any namespace (ccr-launch GRAPH namespace:=/NS)
  ros__parameters:
    backend: datastream          # motioncapture (rigid-body poses of any capture system) |
                                 # datastream (Vicon markers, needs pyvicon-datastream) | csv
                                 # (marker replay)
    host: localhost:801          # capture server (DataStream: host:port)
    subjects: [""]               # datastream: subjects to read, [''] = every subject |
                                 # motioncapture: the base plate's subject, then one per tip in
                                 # marker-set order (required)
    mocap_type: vicon            # motioncapture: the capture system; one of: vicon | optitrack |
                                 # optitrack_closed_source | qualisys | vrpn | nokov |
                                 # motionanalysis | fzmotion | mock
    mocap_options: [""]          # motioncapture: extra key=value settings of the library (e.g.
                                 # mock's rigid_bodies)
    csv_file: ""                 # backend csv: capture file, a header row frame_number, <name>_x,
                                 # <name>_y, <name>_z per marker, then one row per frame (mm; an
                                 # empty or all-zero trio: occluded)
    loop: false                  # backend csv: start over at the end (else exit 0)
    rate: 250.0                  # Hz: DataStream polling rate, or CSV frames per second; > 0
    frame_id: vicon              # frame of the published positions
    reconnect_initial: 0.5       # s before the first reconnect attempt; doubles after each failure;
                                 # > 0
    reconnect_max: 5.0           # s, cap of the reconnect backoff; > 0
    wait_for_subscribers: 0      # > 0: publish only once the output topic has this many
                                 # subscribers; >= 0
    wait_timeout: 10.0           # s (wall clock) of such waiting, then it publishes; > 0
