# ccr_recorder parameters (ccr_bringup/recording.py validates them; unknown names are refused).
# Topic patterns are shell-style globs over the whole name ("*" also matches "/"); a list or
# one comma-separated string ("" = none: a params file cannot hold an empty list). Relative
# patterns are in the recorder's namespace (ccr/* under /rig2 is /rig2/ccr/*); names without
# wildcards follow the node's remaps (/clock remapped to /rig2/clock).
/**:  # any namespace (ccr-launch GRAPH namespace:=/NS)
  ros__parameters:
    output: ""                   # bag file; "" = <bags_dir>/ccr_<UTC yyyymmdd_hhmmss>.mcap
    bags_dir: bags               # relative to the working directory
    topics: ["ccr/*", "/clock", "/diagnostics"]
    exclude: ""                  # e.g. "ccr/vicon/*"
    discovery_period: 0.5        # s (wall) between looks for new topics
    flush_period: 1.0            # s (wall): after a crash at most this much is lost
    flush_messages: 2000         # ... or this many messages, whichever comes first
    compression: zstd            # zstd | lz4 | none (per chunk)
    chunk_size: 4194304          # bytes; chunks are also closed at every flush
    depth: 10000                 # subscription history depth per topic (buffer while starved)
    diagnostics_period: 1.0      # s (wall) between /diagnostics
    take_period: 0.0             # s (wall): > 0 takes every queue on a timer (high rates)
    use_sim_time: false          # true: log time = /clock time (the sim's), else system time
