"""The robot's motion model, array-first: turn, drive, walls, the nest's body, robot separation.

One model serves every simulator. The single-robot simulated world moves its robot (a batch of
one) with ``arc``; the plain swarm path moves every robot with ``turn_then_drive``; the compiled
swarm kernel compiles the functions it calls from this file (``swarm.kernel_cache.compile_shared``;
the calls at the top of ``swarm/kernel.py`` list them) and drives on its cached cosine and sine of
the heading. The functions are plain arithmetic with per-robot choices written as 0/1 multipliers
(as in ``chemotaxis_rules``), so they take Python floats and NumPy arrays and compile with Numba
on scalars.

The explorer's commands never drive and turn at once (an instant turn is one step at speed 0, a
rotation stops forward motion), so for it ``turn_then_drive`` and the exact arc give the same
numbers; the nest robot's pure pursuit does both at once, which is why the world keeps ``arc``.

Headings are not wrapped here: a wrap changes the last bits of the heading, hence of its cosine
and sine and of the whole trajectory; a pose is wrapped where it is reported.

Motion realism (``MotionRealism``, the ``robot.motion`` keys): the commanded speed and turn rate
reach the wheels through acceleration limits (``limit_change``), and a driving robot's speed and
heading are perturbed each step (``perturb``). Every simulator applies them the same way: limit,
perturb, turn by the heading change, then the exact ``arc``. With the defaults (no noise, no limits)
the simulators skip this and their numbers are those of the plain model, to the bit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from robot_runtime.core.errors import ConfigError
from robot_runtime.core.geometry import Real
from robot_runtime.core.schema import spec
from robot_runtime.model.walls import CONTACT_TOLERANCE_M, Wall, confine_circle, confine_rectangle

# Below this turn rate the arc is a straight line (its formula divides by the rate).
STRAIGHT_BELOW_RAD_S = 1e-12
WALL_NONE, WALL_CIRCLE, WALL_RECTANGLE = 0, 1, 2
WALL_KINDS = {"none": WALL_NONE, "circle": WALL_CIRCLE, "rectangle": WALL_RECTANGLE}
# The relative speed error of one step is clipped to this, so a step is never longer than twice the
# commanded one (the compiled kernel's target-check skipping relies on a bound).
SPEED_NOISE_CLIP = 1.0


@dataclass(frozen=True)
class MotionRealism:
    """``robot.motion``: how far the simulated wheels follow the commands (docs/model.md, "Motion realism").

    Used by the simulated base and the swarm simulators; a real base has its own physics. The
    defaults are an ideal robot: the paper's kinematic model.
    """

    heading_noise_rad_per_sqrt_s: float = spec(
        0.0,
        ge=0,
        le=5.0,
        doc="heading diffusion while driving: the heading changes by N(0, s^2 dt) each step (rad/sqrt(s))",
    )
    speed_noise_rel: float = spec(
        0.0,
        ge=0,
        le=0.3,
        doc="relative speed error of each driving step, N(0, s^2), clipped to +-1 (fraction of the speed)",
    )
    max_linear_accel_m_s2: float | None = spec(
        None, gt=0, doc="linear acceleration limit (m/s^2); empty: none (a Kobuki velocity smoother: 0.3)"
    )
    max_angular_accel_rad_s2: float | None = spec(
        None,
        gt=0,
        doc="angular acceleration limit (rad/s^2), rotate turns only; empty: none (a Kobuki velocity smoother: 3.5)",
    )

    @property
    def active(self) -> bool:
        """Whether any noise or limit is set (otherwise the simulators take the plain model's path)."""
        return self.numbers() != (0.0, 0.0, math.inf, math.inf)

    def numbers(self) -> tuple[float, float, float, float]:
        """(heading noise, speed noise, linear limit, angular limit) as ``realize`` takes them; inf: no limit."""
        inf = math.inf
        return (
            self.heading_noise_rad_per_sqrt_s,
            self.speed_noise_rel,
            inf if self.max_linear_accel_m_s2 is None else self.max_linear_accel_m_s2,
            inf if self.max_angular_accel_rad_s2 is None else self.max_angular_accel_rad_s2,
        )

    def validate(self) -> None:
        if not all(v >= 0 for v in self.numbers()):
            raise ConfigError("motion noise and limits must not be negative")


def turn(heading_rad: Real, angle_rad: Real) -> Real:
    """The heading after turning by ``angle_rad`` (a rate times a step, or an instant turn)."""
    return heading_rad + angle_rad


def drive_straight(x: Real, y: Real, cos_heading: Real, sin_heading: Real, distance_m: Real) -> tuple[Real, Real]:
    """(x, y) after driving ``distance_m`` along the heading given by its cosine and sine."""
    return x + distance_m * cos_heading, y + distance_m * sin_heading


def turn_then_drive(
    x: Real, y: Real, heading_rad: Real, speed_m_s: Real, turn_rate_rad_s: Real, dt_s: Real
) -> tuple[Real, Real, Real]:
    """One step as the swarm takes it: turn by rate x dt, then drive speed x dt on the new heading.

    Returns (x, y, heading). Equal to ``arc`` whenever speed or turn rate is zero.
    """
    heading_rad = turn(heading_rad, turn_rate_rad_s * dt_s)
    x, y = drive_straight(x, y, np.cos(heading_rad), np.sin(heading_rad), speed_m_s * dt_s)
    return x, y, heading_rad


def arc(
    x: Real, y: Real, heading_rad: Real, speed_m_s: Real, turn_rate_rad_s: Real, dt_s: Real
) -> tuple[Real, Real, Real]:
    """One step of a unicycle at constant (speed, turn rate): the exact arc; returns (x, y, heading).

    A turn rate below ``STRAIGHT_BELOW_RAD_S`` drives straight on the old heading (the
    heading still turns by rate x dt); speed 0 turns in place and leaves (x, y) exactly as they are.
    """
    turning = np.abs(turn_rate_rad_s) >= STRAIGHT_BELOW_RAD_S
    new_heading = turn(heading_rad, turn_rate_rad_s * dt_s)
    # The rate is replaced by 1 where the robot drives straight, so the unused arc stays finite.
    radius = speed_m_s / (turning * turn_rate_rad_s + (1 - turning) * 1.0)
    cos_h, sin_h = np.cos(heading_rad), np.sin(heading_rad)
    arc_x = x + radius * (np.sin(new_heading) - sin_h)
    arc_y = y - radius * (np.cos(new_heading) - cos_h)
    line_x, line_y = drive_straight(x, y, cos_h, sin_h, speed_m_s * dt_s)
    return (turning * arc_x + (1 - turning) * line_x, turning * arc_y + (1 - turning) * line_y, new_heading)


def limit_change(current: Real, target: Real, max_change: Real) -> Real:
    """``target``, but no further than ``max_change`` from ``current`` (an infinite limit: ``target`` exactly)."""
    return np.minimum(np.maximum(target, current - max_change), current + max_change)


def perturb(
    speed_m_s: Real, dt_s: Real, heading_noise: Real, speed_noise: Real, z_heading: Real, z_speed: Real
) -> tuple[Real, Real]:
    """(speed, heading change) of one step with motion noise, from standard normal draws.

    The speed is scaled by 1 + speed_noise z (clipped to +-``SPEED_NOISE_CLIP``); the heading of a
    robot that drives (speed not 0) diffuses by heading_noise sqrt(dt) z, so its variance grows
    by heading_noise^2 per second driven, whatever the step.
    """
    factor = 1.0 + np.minimum(np.maximum(speed_noise * z_speed, -SPEED_NOISE_CLIP), SPEED_NOISE_CLIP)
    driving = speed_m_s != 0.0
    return speed_m_s * factor, driving * (heading_noise * np.sqrt(dt_s) * z_heading)


def realize(
    speed_cmd: Real,
    rate_cmd: Real,
    speed_prev: Real,
    rate_prev: Real,
    dt_s: Real,
    heading_noise: Real,
    speed_noise: Real,
    max_linear_accel: Real,
    max_angular_accel: Real,
    z_heading: Real,
    z_speed: Real,
) -> tuple[Real, Real, Real, Real, Real]:
    """What the wheels do with one step's command: (speed, turn rate, heading change, held speed, held rate).

    The held speed and rate (after the acceleration limits, before noise) are the next step's
    ``speed_prev`` and ``rate_prev``. The caller turns by the heading change, then moves along the
    ``arc`` of (speed, turn rate).
    """
    speed = limit_change(speed_prev, speed_cmd, max_linear_accel * dt_s)
    rate = limit_change(rate_prev, rate_cmd, max_angular_accel * dt_s)
    noisy_speed, kick = perturb(speed, dt_s, heading_noise, speed_noise, z_heading, z_speed)
    return noisy_speed, rate, kick, speed, rate


def wall_numbers(wall: Wall) -> tuple[int, tuple[float, float, float, float, float, float, float]]:
    """A configured wall as ``confine`` takes it: (kind code, (cx, cy, radius, xmin, ymin, xmax, ymax))."""
    return WALL_KINDS[wall.kind], (
        float(wall.center[0]),
        float(wall.center[1]),
        float(wall.radius_m),
        float(wall.min_xy[0]),
        float(wall.min_xy[1]),
        float(wall.max_xy[0]),
        float(wall.max_xy[1]),
    )


def confine(
    x: Real,
    y: Real,
    wall_kind: int,
    wall_geometry: tuple[float, float, float, float, float, float, float],
    body_radius_m: Real,
) -> tuple[Real, Real, Real]:
    """Keep bodies inside the wall (``wall_numbers``); returns (x, y, contact)."""
    cx, cy, radius, xmin, ymin, xmax, ymax = wall_geometry
    if wall_kind == WALL_CIRCLE:
        return confine_circle(x, y, cx, cy, radius, body_radius_m)
    if wall_kind == WALL_RECTANGLE:
        return confine_rectangle(x, y, xmin, ymin, xmax, ymax, body_radius_m)
    # No wall: contact False with the shape of x (0 * x is 0 or NaN, never above 1).
    return x, y, 0.0 * x > 1.0


def push_out_of_nest(x: Real, y: Real, nest_x: Real, nest_y: Real, min_distance_m: Real) -> tuple[Real, Real, Real]:
    """Keep bodies at least ``min_distance_m`` (robot + nest radius) from the nest's centre.

    Returns (x, y, contact). A body already outside keeps its coordinates exactly. A body pushed
    onto the edge may read a hair inside it next step through rounding; the tolerance (1 nm, as
    for walls) keeps that from counting as a new contact.
    """
    dx = x - nest_x
    dy = y - nest_y
    dist = np.sqrt(dx * dx + dy * dy)
    inside = dist < min_distance_m - CONTACT_TOLERANCE_M
    scale = min_distance_m / np.maximum(dist, CONTACT_TOLERANCE_M)
    return (
        inside * (nest_x + dx * scale) + (1 - inside) * x,
        inside * (nest_y + dy * scale) + (1 - inside) * y,
        inside,
    )


def separate_robots(x: np.ndarray, y: np.ndarray, contact: np.ndarray, min_gap_m: float) -> None:
    """Robot-robot contact for one run: push overlapping pairs apart and flag both as in contact.

    Works in place on 1-D arrays. Pairs are pushed a hair (1e-9 relative) beyond touching, so a
    pair that was separated and then only turns in place is not found "in contact" again by
    rounding, which would make it turn at every step. Plain loops, so the compiled kernel compiles
    this very function.
    """
    n = x.shape[0]
    target = min_gap_m * (1.0 + 1e-9)
    for i in range(n):
        for j in range(i + 1, n):
            dx = x[j] - x[i]
            dy = y[j] - y[i]
            d2 = dx * dx + dy * dy
            if d2 < min_gap_m * min_gap_m:
                d = math.sqrt(d2)
                if d < 1e-12:
                    dx, dy, d = 1.0, 0.0, 1.0
                push = 0.5 * (target - d) / d
                x[i] -= dx * push
                y[i] -= dy * push
                x[j] += dx * push
                y[j] += dy * push
                contact[i] = True
                contact[j] = True
