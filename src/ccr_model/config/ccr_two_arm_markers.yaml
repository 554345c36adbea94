# The rig's motion-capture marker layout: the one place it is written. ccr_sim draws its simulated
# Vicon frames from it and ccr_vicon_bridge fits the measured markers to it
# (ccr_model/marker_set.py reads and checks it).
#
# tips: one entry per marked body tip (the order is the order of /ccr/tip_poses). Marker
#   positions are x, y, z in metres in that body's tip frame (local x along the backbone, as
#   ccr_model's kinematics). At least 3 markers, not collinear; irregular, so the rigid fit has one
#   answer and arm 1's plate is never taken for arm 2's.
# base: the three base-plate markers p0, p1, p2 in world coordinates (m). Their frame (origin p0,
#   x along p1 - p0, z = x cross (p2 - p0), y = z cross x; docs/hardware.md) must be the world
#   frame: p0 at the origin, p1 on +x, p2 in the xy-plane with y > 0.
# Marker names are the labels of the capture system (MarkerArray.names); they must be unique.
tips:
  - body: arm1
    markers:
      arm1_tip_0: [0.000, 0.030, 0.000]
      arm1_tip_1: [0.000, -0.015, 0.022]
      arm1_tip_2: [0.000, -0.012, -0.025]
      arm1_tip_3: [0.015, 0.006, 0.004]
  - body: arm2
    markers:
      arm2_tip_0: [0.000, 0.028, 0.004]
      arm2_tip_1: [0.000, -0.020, 0.020]
      arm2_tip_2: [0.000, -0.008, -0.026]
      arm2_tip_3: [0.018, -0.004, 0.006]
base:
  markers:
    base_0: [0.000, 0.000, 0.000]   # p0: the world origin (arm 1's base)
    base_1: [0.200, 0.000, 0.000]   # p1: on +x, toward arm 2
    base_2: [0.050, 0.150, 0.000]   # p2: in the plate plane, +y side
