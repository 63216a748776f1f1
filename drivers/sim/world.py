"""The simulated world of one explorer: nest, walls, sound field, and the explorer's body.

``SimWorld`` is built from typed ``WorldSettings`` (what the world needs, nothing of the rest of
a configuration) and its own random generator, which places the start pose and then draws the
sound noise. Time advances only through ``advance_to(t)``, which the simulated devices call with
the clock's time before they read or write; motion is integrated in steps of at most ``dt`` with
the last commanded velocity (zero-order hold, like a real base between commands) by the shared
motion model (``model.motion``: the exact unicycle arc, walls, the nest's body; with
``robot.motion`` set, acceleration limits and motion noise from the world's own motion stream).
Contact with a wall or the nest's body pushes the body back and latches a bumper event until the
base reads it.

Where the explorer is, for the sound field and the nest's pause rule, is given by the caller:
``sample_level(t, explorer)`` and ``advance_to(t, explorer)`` take a ``PoseSource``; without one
it is this world's own body (driven by a simulated base). ``WorldBody`` and ``OdometryInWorld``
are the two sources the runtime uses (``robot_runtime.app.robot`` picks one per run).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from robot_runtime.core.geometry import Pose, Real, compose, wrap_angle
from robot_runtime.drivers.context import BackendContext, PoseSource
from robot_runtime.drivers.roles import Base
from robot_runtime.model import motion
from robot_runtime.model.motion import MotionRealism
from robot_runtime.model.nest import NestMotion, NestPath, front_blocked
from robot_runtime.model.placement import start_poses
from robot_runtime.model.sound_model import SoundModel
from robot_runtime.model.walls import Wall


@dataclass(frozen=True, eq=False)
class WorldSettings:
    """Everything the simulated world is made of (units in the names)."""

    sound_model: SoundModel
    nest_path: NestPath
    nest_speed_m_s: float  # the nest's actual speed along its path (0: it does not move)
    nest_radius_m: float
    nest_pause_distance_m: float  # d_n: the nest pauses while the explorer is this close to its front
    nest_is_obstacle: bool  # the nest's body triggers the explorer's bumper
    wall: Wall
    robot_radius_m: float
    start_pose: Pose | None  # None: a random start, start_distance_m from the nest, random heading
    start_distance_m: tuple[float, float]
    volume: float  # the nest speaker's volume (0..1); a simulated speaker plays at it
    dt_s: float  # longest integration step
    motion: MotionRealism = MotionRealism()  # noise and acceleration limits of the body's wheels


_TIME_TOLERANCE_S = 1e-9


class SimWorld:
    def __init__(self, settings: WorldSettings, rng: np.random.Generator) -> None:
        self.settings = settings
        self.dt = settings.dt_s
        self.model = settings.sound_model
        self.wall = settings.wall
        self.robot_radius = settings.robot_radius_m
        self.nest = NestMotion(settings.nest_path, settings.nest_speed_m_s)
        self.volume = settings.volume
        self.noise_rng = np.random.default_rng(rng.integers(2**63))
        self.time_s = 0.0
        self.command = (0.0, 0.0)
        self.bumper_latched = False
        self.start_pose = self._start_pose(rng)
        # Drawn after the start pose, so a run's start and sound noise are the same with or without it.
        self.motion_rng = np.random.default_rng(rng.integers(2**63))
        self._realism = settings.motion.numbers() if settings.motion.active else None
        self._held = (0.0, 0.0)  # speed and turn rate after the acceleration limits (at rest at the start)
        self.x, self.y, self.heading = self.start_pose.x_m, self.start_pose.y_m, self.start_pose.heading_rad
        self._body = WorldBody(self)
        self._explorer: PoseSource = self._body

    def _start_pose(self, rng: np.random.Generator) -> Pose:
        s = self.settings
        if s.start_pose is not None:
            return s.start_pose
        nx, ny, _ = self.nest.pose()
        x, y, h = start_poses(rng, 1, (nx, ny), *s.start_distance_m, wall=self.wall, body_radius_m=self.robot_radius)
        return Pose(float(x[0]), float(y[0]), float(h[0]))

    def true_pose(self) -> Pose:
        # The heading is kept unwrapped (like the swarm's) and wrapped where it is reported.
        return Pose(self.x, self.y, wrap_angle(self.heading))

    def nest_pose(self) -> tuple[float, float, float]:
        return self.nest.pose()

    def pose_of_explorer(self) -> Pose:
        """Where the explorer is while the world advances (see ``advance_to``)."""
        return self._explorer.pose()

    def distance_to_nest(self, pose: Pose | None = None) -> float:
        """Distance from ``pose`` (default: this world's body) to the nest's centre."""
        pose = pose or self.true_pose()
        nx, ny, _ = self.nest.pose()
        return math.hypot(pose.x_m - nx, pose.y_m - ny)

    def set_command(self, speed_m_s: float, turn_rate_rad_s: float, now_s: float) -> None:
        self.advance_to(now_s)
        self.command = (speed_m_s, turn_rate_rad_s)

    def advance_to(self, t_s: float, explorer: PoseSource | None = None) -> None:
        """Integrate up to ``t_s``; the nest's pause rule sees the explorer at ``explorer`` meanwhile
        (default: this world's body)."""
        self._explorer = explorer or self._body
        try:
            while t_s - self.time_s > _TIME_TOLERANCE_S:
                left = t_s - self.time_s
                # A clock step of dt (to rounding) is integrated as exactly dt, and world time then
                # takes the clock's value: a simulated run steps exactly like the swarm, with no
                # rounding slivers; a clock between steps (a wall clock) ends on a shorter step.
                h = self.dt if left >= self.dt - _TIME_TOLERANCE_S else left
                self._integrate(h)
                self.time_s = t_s if left - h <= _TIME_TOLERANCE_S else self.time_s + h
        finally:
            self._explorer = self._body

    def _integrate(self, h: float) -> None:
        # One step of the shared motion model (``model.motion``) on a batch of one robot.
        v: Real
        w: Real
        v, w = self.command
        if self._realism is not None:
            # Draw order as the swarm's plain path: heading, then speed, each only when that noise is on.
            heading_noise, speed_noise, max_lin, max_ang = self._realism
            z_heading = self.motion_rng.standard_normal() if heading_noise > 0 else 0.0
            z_speed = self.motion_rng.standard_normal() if speed_noise > 0 else 0.0
            v, w, kick, *held = motion.realize(
                v, w, *self._held, h, heading_noise, speed_noise, max_lin, max_ang, z_heading, z_speed
            )
            self._held = (float(held[0]), float(held[1]))
            self.heading = float(motion.turn(self.heading, float(kick)))
        x, y, heading = motion.arc(self.x, self.y, self.heading, v, w, h)
        x, y, hit = motion.confine(x, y, *motion.wall_numbers(self.wall), self.robot_radius)
        nx, ny, nh = self.nest.pose()
        if self.settings.nest_is_obstacle:
            x, y, on_nest = motion.push_out_of_nest(x, y, nx, ny, self.robot_radius + self.settings.nest_radius_m)
            hit = bool(hit) | bool(on_nest)
        self.x, self.y, self.heading = float(x), float(y), float(heading)
        self.bumper_latched |= bool(hit)
        pose = self.pose_of_explorer()
        blocked = front_blocked(
            (nx, ny),
            nh,
            [(pose.x_m, pose.y_m)],
            self.settings.nest_radius_m,
            self.robot_radius,
            self.settings.nest_pause_distance_m,
        )
        self.nest.step(h, bool(blocked))

    def take_bumper(self) -> bool:
        hit, self.bumper_latched = self.bumper_latched, False
        return hit

    def sample_level(self, now_s: float, explorer: PoseSource | None = None) -> float:
        """One noisy sound sample where ``explorer`` is (default: this world's body):
        A(d) (1 - e) with the speaker volume."""
        self.advance_to(now_s, explorer)
        pose = (explorer or self._body).pose()
        return float(self.model.sample(self.distance_to_nest(pose), self.noise_rng, self.volume))


@dataclass(frozen=True)
class WorldBody:
    """The explorer is the world's own body: the pose a simulated base drives."""

    world: SimWorld

    def pose(self) -> Pose:
        return self.world.true_pose()


@dataclass(frozen=True)
class OdometryInWorld:
    """The explorer is a real base (e.g. the Kobuki emulator): its odometry, which starts at zero
    where the base was switched on, placed at the world's start pose."""

    base: Base
    start: Pose

    def pose(self) -> Pose:
        return compose(self.start, self.base.last_state.pose)


def require_world(context: BackendContext) -> SimWorld:
    """The context's simulated world, or a clear error for a runtime assembled without one."""
    world = context.world
    if world is None:  # a context made for hardware backends only (no simulated role chosen)
        raise RuntimeError("a simulated backend needs the simulated world, and this runtime has none")
    return world
