# Example user trajectory for ccr-simulate --trajectory FILE or the node's scenario: trajectory
# (ccr_controller/reference.py documents the three types). World frame, m and s. These points
# start at the shipped rig's zero-tension midpoint and move 10 mm in y, then 5 mm down.
trajectory:
  type: waypoints
  interpolation: minimum_jerk   # or cubic (a C2 spline through the points)
  points:
    - {t: 0.0, position: [0.3145, 0.0, 0.3509]}
    - {t: 1.5, position: [0.3145, 0.010, 0.3509]}
    - {t: 3.0, position: [0.3145, 0.010, 0.3459]}
