"""Planar geometry shared by every layer: the Pose type, the angle wrap and pose composition.

``wrap_angle`` is plain arithmetic on floats or NumPy arrays, so the compiled swarm kernel
compiles this very function (``swarm.kernel`` lists this file in its cache stamp).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TypeAlias, TypeVar

import numpy as np

#: A number or an array of numbers: the model's arithmetic works elementwise on both (NumPy in
#: Python, plain floats inside the compiled kernel).
Real: TypeAlias = float | np.ndarray
#: One of the two, the same in and out: a function of a float gives a float, of an array an array.
RealT = TypeVar("RealT", float, np.ndarray)

TWO_PI = 2.0 * math.pi


@dataclass(frozen=True)
class Pose:
    """A planar pose: position in metres, heading in radians (counter-clockwise from +x)."""

    x_m: float = 0.0
    y_m: float = 0.0
    heading_rad: float = 0.0


def wrap_angle(angle_rad: RealT) -> RealT:
    """Wrap to [-pi, pi): the rotation that reaches the same heading the shorter way."""
    wrapped: RealT = (angle_rad + math.pi) % TWO_PI - math.pi  # (NumPy types this arithmetic as Any)
    return wrapped


def compose(start: Pose, relative: Pose) -> Pose:
    """``relative`` (e.g. odometry since the base started) placed at ``start`` in the world frame."""
    c, s = math.cos(start.heading_rad), math.sin(start.heading_rad)
    return Pose(
        start.x_m + c * relative.x_m - s * relative.y_m,
        start.y_m + s * relative.x_m + c * relative.y_m,
        start.heading_rad + relative.heading_rad,
    )
