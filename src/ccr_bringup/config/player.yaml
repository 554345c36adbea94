# ccr_player parameters (ccr_bringup/replay.py validates them; unknown names are refused).
/**:  # any namespace (ccr-launch GRAPH namespace:=/NS)
  ros__parameters:
    input: ""                    # the bag (.mcap); or give it as the first argument
    rate: 1.0                    # playback speed factor (> 0): 2.0 plays twice as fast
    start_offset: 0.0            # s of bag time skipped from the first message
    topics: ""                   # globs, list or comma-separated; "" = every topic of the bag
    loop: false                  # start over at the end (otherwise exit 0 after the last message)
    publish_clock: false         # publish /clock from the log times (the recorded /clock is skipped)
    clock_period: 0.01           # s (wall) between /clock ticks between messages
    wait_for_subscribers: 0      # > 0: first wait for this many subscribers on every topic
    wait_timeout: 10.0           # s (wall) that wait takes at most (then it plays anyway)
    start_delay: 1.0             # s (wall) after that, before the first message (discovery)
    depth: 100                   # publisher history depth
