"""Odometry of the Kobuki from its feedback: wheel ticks with 16-bit wrap, heading from the gyro.

Pure state machine, fed one basic-sensor packet (and the inertial packet of the same frame)
at a time. The first sample after a start or a re-initialisation only records the counters;
a reconnect (``reinit()``) or a timestamp that jumps backwards starts over the same way, while
the pose carries on where it was (the robot did not move because the counters restarted).

The gyro heading of the firmware cannot be reset, so the heading is the gyro angle minus an
offset captured at (re-)initialisation. Without a gyro packet the wheels give the heading.
"""

from __future__ import annotations

import math

from robot_runtime.core.geometry import wrap_angle
from robot_runtime.drivers.kobuki import codec


def tick_delta(prev: int, cur: int) -> int:
    """Signed difference of two 16-bit counters (wraps both ways)."""
    d = (cur - prev) & 0xFFFF
    return d - 65536 if d >= 32768 else d


class Odometry:
    def __init__(
        self,
        use_gyro: bool = True,
        metres_per_tick: float = codec.METRES_PER_TICK,
        wheel_base_m: float = codec.WHEEL_BASE_M,
    ) -> None:
        self.use_gyro = use_gyro
        self.metres_per_tick = metres_per_tick
        self.wheel_base_m = wheel_base_m
        self.x_m = 0.0
        self.y_m = 0.0
        self.heading_rad = 0.0
        self.distance_m = 0.0  # total signed path length, for diagnostics
        self.reinits = 0
        self._last: tuple[int, int, int] | None = None  # timestamp, left, right
        self._gyro_offset_rad: float | None = None

    def reinit(self) -> None:
        """Start over from the next sample (after a reconnect); the pose is kept."""
        self._last = None
        self._gyro_offset_rad = None
        self.reinits += 1

    def update(self, basic: codec.BasicSensors, inertial: codec.Inertial | None = None) -> None:
        stamp, left, right = basic.timestamp_ms, basic.left_encoder, basic.right_encoder
        if self._last is not None and tick_delta(self._last[0], stamp) < 0:
            # A timestamp going backwards means the firmware restarted: counters are not comparable.
            self.reinit()
        gyro = inertial.heading_rad if (inertial is not None and self.use_gyro) else None
        if self._last is None:
            self._last = (stamp, left, right)
            if gyro is not None:
                self._gyro_offset_rad = gyro - self.heading_rad
            return
        dl = tick_delta(self._last[1], left) * self.metres_per_tick
        dr = tick_delta(self._last[2], right) * self.metres_per_tick
        self._last = (stamp, left, right)
        dist = 0.5 * (dl + dr)
        # Compose with the previous heading, as the official driver does, then take the gyro's.
        self.x_m += dist * math.cos(self.heading_rad)
        self.y_m += dist * math.sin(self.heading_rad)
        self.distance_m += dist
        if gyro is not None:
            if self._gyro_offset_rad is None:
                self._gyro_offset_rad = gyro - self.heading_rad
            self.heading_rad = wrap_angle(gyro - self._gyro_offset_rad)
        else:
            self.heading_rad = wrap_angle(self.heading_rad + (dr - dl) / self.wheel_base_m)

    @property
    def pose(self) -> tuple[float, float, float]:
        return self.x_m, self.y_m, self.heading_rad
