"""Poses between numpy (4 x 4 homogeneous matrices) and geometry_msgs, the one place for both
directions: rotation matrix -> geometry_msgs/Quaternion, g <-> geometry_msgs/Pose (the quaternion
-> matrix formula is ccr_model.se3.rotation_of_quaternion)."""

from __future__ import annotations

import numpy as np
from geometry_msgs.msg import Point, Pose, Quaternion

from ccr_model.se3 import rotation_of_quaternion


def quaternion_of(R: np.ndarray) -> Quaternion:
    """Unit quaternion (x, y, z, w) of a rotation matrix (Shepperd's branch choice)."""
    t = float(np.trace(R))
    if t > 0.0:
        s = 2.0 * np.sqrt(t + 1.0)
        w, x, y, z = 0.25 * s, (R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, \
            (R[1, 0] - R[0, 1]) / s
    else:
        i = int(np.argmax(np.diag(R)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * np.sqrt(max(1.0 + R[i, i] - R[j, j] - R[k, k], 1e-300))
        v = np.zeros(3)
        v[i] = 0.25 * s
        v[j] = (R[j, i] + R[i, j]) / s
        v[k] = (R[k, i] + R[i, k]) / s
        w = (R[k, j] - R[j, k]) / s
        x, y, z = v
    n = np.sqrt(w * w + x * x + y * y + z * z)
    return Quaternion(x=float(x / n), y=float(y / n), z=float(z / n), w=float(w / n))


def pose_msg(g: np.ndarray) -> Pose:
    """geometry_msgs/Pose of a homogeneous transform."""
    x, y, z = (float(v) for v in g[:3, 3])
    return Pose(position=Point(x=x, y=y, z=z), orientation=quaternion_of(g[:3, :3]))


def matrix_of(pose) -> np.ndarray:
    """Homogeneous transform (4, 4) of a geometry_msgs/Pose (or any object with its fields)."""
    o, p = pose.orientation, pose.position
    g = np.eye(4)
    g[:3, :3] = rotation_of_quaternion(float(o.w), float(o.x), float(o.y), float(o.z))
    g[:3, 3] = [float(p.x), float(p.y), float(p.z)]
    return g
