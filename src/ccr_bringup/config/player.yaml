# ccr_player parameters (--ros-args --params-file player.yaml), written by `make params` from SCHEMA
# in ccr_bringup/replay.py: change the schema, not this file. Replays a bag onto the topics it
# recorded.
/**:  # any node name, any namespace (ccr-launch GRAPH namespace:=/NS)
  ros__parameters:
    input: ""                    # the bag (a .mcap file or a bag folder); or give it as the first
                                 # argument
    rate: 1.0                    # playback speed factor: 2.0 plays twice as fast; > 0
    start_offset: 0.0            # s of bag time skipped from the first message; >= 0
    topics: ""                   # globs, a list or comma-separated; relative ones (ccr/*) match the
                                 # graph's topics of any recorded namespace; '' = every topic
    loop: false                  # start over at the end (else exit 0 after the last message)
    publish_clock: false         # publish /clock from the log times (the recorded /clock is
                                 # skipped)
    clock_period: 0.01           # s (wall) between /clock ticks between messages; > 0
    wait_for_subscribers: 0      # > 0: first wait for this many subscribers on every topic; >= 0
    wait_timeout: 10.0           # s (wall) that wait takes at most (then it plays anyway, with a
                                 # warning); >= 0
    start_delay: 1.0             # s (wall) after creating the publishers (discovery), before
                                 # playing; >= 0
    depth: 100                   # publisher history depth; >= 1
