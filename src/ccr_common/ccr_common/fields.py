"""Message field values that rclpy takes without checking them element by element.

A generated message checks a list given for a float64[] field in Python, one element at a time
(type and range); an array.array of typecode 'd' it takes as it is. At a few thousand messages
a second of 16-element arrays that check is a measurable share of a period (docs/lockstep.md).
"""

from __future__ import annotations

import array

import numpy as np


def float_array(values: np.ndarray) -> array.array:
    """The value for a float64[] field: the numbers of ``values`` as an array.array('d')."""
    return array.array("d", np.ascontiguousarray(values, dtype=float).tobytes())
