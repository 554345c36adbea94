# ccr_recorder parameters (--ros-args --params-file recorder.yaml), written by `make params` from
# SCHEMA in ccr_bringup/recording.py: change the schema, not this file. Topic patterns are
# shell-style globs over the whole name ("*" also matches "/"); a list or one comma-separated string
# ("" = none: a params file cannot hold an empty list). Relative patterns are in the recorder's
# namespace (ccr/* under /rig2 is /rig2/ccr/*); names without wildcards follow the node's remaps
# (/clock remapped to /rig2/clock).
/**:  # any node name, any namespace (ccr-launch GRAPH namespace:=/NS)
  ros__parameters:
    output: ""                   # bag: a .mcap file, or any other name a rosbag2 bag folder
                                 # (metadata.yaml + <name>_0.mcap); '' = <bags_dir>/ccr_<UTC
                                 # yyyymmdd_hhmmss>.mcap
    bags_dir: bags               # folder of the automatic bag names, relative to the working
                                 # directory
    topics: ["ccr/*", "/clock", "/diagnostics"] # topics to record: globs, a list or
                                 # comma-separated; relative ones in the recorder's namespace
    exclude: ""                  # topics not to record (globs, as topics; e.g. ccr/vicon/*); '' =
                                 # none
    discovery_period: 0.5        # s (wall) between looks for new topics; > 0
    flush_period: 1.0            # s (wall): a crash loses at most this much; > 0
    flush_messages: 2000         # ... or this many messages, whichever comes first; >= 1
    compression: zstd            # chunk compression; one of: zstd | lz4 | none
    chunk_size: 4194304          # bytes per chunk at most (chunks are also closed at every flush);
                                 # >= 1024
    depth: 10000                 # subscription history depth per topic (the buffer while the
                                 # recorder is starved); >= 1
    diagnostics_period: 1.0      # s (wall) between /diagnostics; > 0
    take_period: 0.0             # s (wall) between takes of every topic's queue by a timer; 0: one
                                 # callback per message (the lockstep sim graph uses 0.01); >= 0
    use_sim_time: false          # rclpy's own: true: log time = /clock time (the sim's), else
                                 # system time
