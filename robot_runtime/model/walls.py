"""Wall geometry for the simulators: keep a robot's body inside a circle or a rectangle.

One implementation serves the single-robot world and the swarm simulator: the functions use
only arithmetic and NumPy ufuncs, so they take Python floats, NumPy arrays, and compile unchanged
with Numba. ``confine_*`` pushes a body that crossed the wall back onto it and reports contact,
which the robot's bumper turns into a contact turn.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from robot_runtime.core.geometry import Real

CONTACT_TOLERANCE_M = 1e-9


def confine_circle(
    x: Real, y: Real, cx: Real, cy: Real, radius_m: Real, body_radius_m: Real
) -> tuple[Real, Real, Real]:
    """Keep a body of ``body_radius_m`` inside the circle; returns (x, y, contact)."""
    dx = x - cx
    dy = y - cy
    dist = np.sqrt(dx * dx + dy * dy)
    limit = radius_m - body_radius_m
    # A body pushed back onto the circle can read a hair beyond it next step through rounding;
    # the tolerance (1 nm, far below one step's travel) keeps that from counting as a new contact.
    over = dist > limit + CONTACT_TOLERANCE_M
    scale = over * (limit / np.maximum(dist, 1e-12)) + (1 - over) * 1.0
    return cx + dx * scale, cy + dy * scale, over


def confine_rectangle(
    x: Real, y: Real, xmin: Real, ymin: Real, xmax: Real, ymax: Real, body_radius_m: Real
) -> tuple[Real, Real, Real]:
    """Keep a body inside the axis-aligned rectangle; returns (x, y, contact)."""
    nx = np.minimum(np.maximum(x, xmin + body_radius_m), xmax - body_radius_m)
    ny = np.minimum(np.maximum(y, ymin + body_radius_m), ymax - body_radius_m)
    return nx, ny, (nx != x) | (ny != y)


@dataclass(frozen=True)
class Wall:
    """A wall as configured: ``kind`` is "none", "circle" or "rectangle"."""

    kind: str = "none"
    center: tuple[float, float] = (0.0, 0.0)
    radius_m: float = 0.0
    min_xy: tuple[float, float] = (0.0, 0.0)
    max_xy: tuple[float, float] = (0.0, 0.0)

    def confine(self, x: Real, y: Real, body_radius_m: Real) -> tuple[Real, Real, Real]:
        if self.kind == "circle":
            return confine_circle(x, y, self.center[0], self.center[1], self.radius_m, body_radius_m)
        if self.kind == "rectangle":
            return confine_rectangle(
                x, y, self.min_xy[0], self.min_xy[1], self.max_xy[0], self.max_xy[1], body_radius_m
            )
        return x, y, np.zeros(np.shape(x), dtype=bool) if np.ndim(x) else False

    def contains(self, x: Real, y: Real) -> np.ndarray:
        """True where a point lies inside the wall (everywhere for "none")."""
        if self.kind == "circle":
            dist = np.hypot(np.asarray(x) - self.center[0], np.asarray(y) - self.center[1])
            inside: np.ndarray = dist <= self.radius_m
            return inside
        if self.kind == "rectangle":
            x, y = np.asarray(x), np.asarray(y)
            return (x >= self.min_xy[0]) & (x <= self.max_xy[0]) & (y >= self.min_xy[1]) & (y <= self.max_xy[1])
        return np.ones(np.shape(x), dtype=bool)
