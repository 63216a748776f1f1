"""The nest robot's runtime: play white noise and drive the configured path, pausing when blocked.

The path is the same ``NestPath`` the simulators use. The nest follows it on its own odometry
with a pure-pursuit steering law (``follow_path``, pure and tested on its own), as the loop
policy ``NestPolicy``. On a real Kobuki the only sensor that sees something in front is the
bumper, so "something within d_n of the front" means the bumper is pressed; the nest pauses
(and so does its progress along the path) until it clears; a cliff or wheel drop pauses it too.
``run_nest`` starts the speaker before the base moves and stops it when the run ends, however
it ends; the loop (``app.loop``) owns the timing, the signals and the final stop.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import replace

from robot_runtime.app.config import RuntimeConfig
from robot_runtime.app.frame import SIMULATED, WORLD, Frame
from robot_runtime.app.loop import ControlLoop, Decision, Observation, Policy, RunFailed
from robot_runtime.app.records import Observers, RunObserver
from robot_runtime.app.robot import open_robot, opened, run_info
from robot_runtime.core.clock import Clock
from robot_runtime.core.geometry import Pose, compose, wrap_angle
from robot_runtime.model.nest import NestMotion, NestPath


def follow_path(
    pose: Pose,
    path: NestPath,
    travelled_m: float,
    speed_m_s: float,
    *,
    lookahead_m: float = 0.3,
    gain: float = 2.0,
    max_rate_rad_s: float = 1.5,
    align_rad: float = 0.6,
) -> tuple[float, float]:
    """(speed, turn rate) steering ``pose`` to the path point ``lookahead_m`` ahead of ``travelled_m``.

    Far off heading, it rotates in place first (a Kobuki turns on the spot), then drives.
    """
    tx, ty, _ = path.position(min(path.length_m, travelled_m + lookahead_m))
    dx, dy = float(tx) - pose.x_m, float(ty) - pose.y_m
    if math.hypot(dx, dy) < 0.02:
        return 0.0, 0.0
    error = float(wrap_angle(math.atan2(dy, dx) - pose.heading_rad))
    rate = max(-max_rate_rad_s, min(max_rate_rad_s, gain * error))
    return (0.0 if abs(error) > align_rad else speed_m_s), rate


class NestPolicy(Policy):
    """Pure pursuit along ``path`` on the base's odometry, pausing while the front is blocked.

    ``start`` is where the odometry's origin lies on the path (a real base counts from where it
    was switched on); a base whose odometry is already in the world frame is used as it is.
    The path's progress (``NestMotion``) advances with the loop's time, not with the step count,
    so a late step does not leave the target behind.
    """

    def __init__(self, path: NestPath, speed_m_s: float, start: Pose, odometry_in_world_frame: bool) -> None:
        self.path = path
        self.speed_m_s = speed_m_s
        self.start = start
        self.odometry_in_world_frame = odometry_in_world_frame
        self.motion = NestMotion(path, speed_m_s)
        self._last_time_s: float | None = None

    def update(self, observation: Observation) -> Decision:
        state = observation.state
        pose = state.pose if self.odometry_in_world_frame else compose(self.start, state.pose)
        dt = 0.0 if self._last_time_s is None else observation.time_s - self._last_time_s
        self._last_time_s = observation.time_s
        blocked = state.bumper or state.must_not_advance
        was_paused = self.motion.paused
        v, w = (0.0, 0.0) if blocked else follow_path(pose, self.path, self.motion.travelled_m, self.speed_m_s)
        # Rotating in place to face the path is not progress along it either.
        self.motion.step(dt, blocked or (v == 0.0 and w != 0.0))
        events: tuple[str, ...] = ()
        if blocked and not was_paused:
            events = ("paused: front blocked",)
        elif was_paused and not blocked:
            events = ("resumed: front clear",)
        return Decision(
            speed_m_s=v,
            turn_rate_rad_s=w,
            action="stopped" if v == w == 0.0 else "forward",
            pose=pose,
            nest_xy_m=(pose.x_m, pose.y_m),
            events=events,
        )

    def summary(self) -> dict:
        return {"nest_travelled_m": self.motion.travelled_m, "nest_paused_s": self.motion.paused_s}


def place_nest(cfg: RuntimeConfig) -> tuple[RuntimeConfig, NestPath, Pose]:
    """The nest's path, its start pose, and ``cfg`` with a simulated world that starts it there."""
    path = cfg.nest_path()
    x0, y0, heading0 = (float(v) for v in path.position(0.0))
    start = Pose(x0, y0, heading0)
    # In simulation the nest robot is the world's only robot: place it at the path start.
    cfg = replace(
        cfg, world=replace(cfg.world, start_pose=(start.x_m, start.y_m, math.degrees(heading0)), nest_is_obstacle=False)
    )
    return cfg, path, start


def run_nest(cfg: RuntimeConfig, observers: Sequence[RunObserver] = (), clock: Clock | None = None) -> dict:
    """Run the nest robot for ``cfg.run.duration_s``: speaker on, base along its path; the summary."""
    cfg, path, start = place_nest(cfg)
    with open_robot(cfg, ("base", "speaker"), clock) as robot:
        base, speaker = opened(robot.base, "base"), opened(robot.speaker, "speaker")
        in_world = base.odometry_in_world_frame
        # The nest places itself on its path: its odometry's zero is the path's start.
        robot = replace(robot, frame=SIMULATED if in_world else Frame(WORLD, "nest path start + odometry", start))
        policy = NestPolicy(path, cfg.nest_speed_m_s, start, in_world)
        loop = ControlLoop(policy, base, robot.clock, dt_s=cfg.control.dt_s, observers=observers, frame=robot.frame)
        try:
            speaker.set_volume(cfg.nest.volume)
            speaker.start()
            summary = loop.run(cfg.run.duration_s, run_info(cfg, "nest", robot))
        except RunFailed as failed:
            failed.summary["final_command"] = list(base.last_command)
            raise
        finally:
            speaker.stop()
            Observers(observers).close()
        summary["final_command"] = list(base.last_command)
    return summary
