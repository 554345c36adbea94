# The rig loop's timing as the controller sees it, one message per control update (state
# source model). Seconds; NaN where a figure is not known yet.

# stamp: the stamp of the measurement this update answers (the capture time).
std_msgs/Header header

# Receipt of the measurement minus its stamp (capture -> controller; needs the stamps and the
# controller on one clock).
float64 input_age

# Wall time from the receipt of the measurement to the command's publication.
float64 compute_time

# The delay estimate from capture to actuation, from the appliers' ccr/command_applied.
float64 delay_estimate

# How far past the stamp the displacements sent were computed: the measurement period, plus
# with the delay compensation the delay estimate and the servos' lag (the centre of the
# shaped displacements).
float64 horizon

# Measurements skipped so far (gaps in the stamps of more than one period, and samples
# replaced by a newer one before they were taken).
uint32 skipped_inputs
