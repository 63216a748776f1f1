"""Assembling a robot from its configuration: clock, context and backends.

Everything is built in dependency order, once, from typed inputs (like an HTTP client built
from its transport): ``make_context`` fixes what the backends share (clock, random streams,
control period, the simulated world if any simulated backend is used); ``open_robot`` opens
the base, then the microphone with ``explorer_pose`` (where the simulated sound field hears the
explorer: the world's body, or a real base's odometry placed at the world's start pose), then the
speaker, inside an ``ExitStack`` so whatever was opened is closed again (the base stopped first)
however the run ends. Nothing is patched after construction, so the order in which a caller lists
the roles cannot change a run. A simulated clock with a real device is refused before anything
opens (``check_clock``). The explorer (``app.explorer``), the nest robot
(``app.nest_robot``) and the calibration walk-in share this assembly; only the policy they run in
the control loop (``app.loop``) differs.
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from typing import TypeVar

from robot_runtime.app.config import RuntimeConfig
from robot_runtime.app.frame import Frame, base_frame
from robot_runtime.app.records import RunInfo
from robot_runtime.core import provenance
from robot_runtime.core.clock import Clock, SimClock, WallClock
from robot_runtime.core.errors import ConfigError
from robot_runtime.core.geometry import Pose
from robot_runtime.core.schema import to_dict
from robot_runtime.drivers import registry
from robot_runtime.drivers.context import BackendContext, PoseSource, RandomStreams
from robot_runtime.drivers.roles import Base, Microphone, Speaker
from robot_runtime.drivers.sim.world import OdometryInWorld, SimWorld, WorldBody, WorldSettings

ROLES = ("base", "microphone", "speaker")

D = TypeVar("D", Base, Microphone, Speaker)


def make_clock(cfg: RuntimeConfig) -> Clock:
    return SimClock() if cfg.run.clock == "sim" else WallClock()


def world_settings(cfg: RuntimeConfig) -> WorldSettings:
    """The simulated world's settings, taken from a runtime configuration."""
    return WorldSettings(
        sound_model=cfg.sound_model,
        nest_path=cfg.nest_path(),
        nest_speed_m_s=cfg.nest_speed_m_s,
        nest_radius_m=cfg.nest.radius_m,
        nest_pause_distance_m=cfg.nest.pause_distance_m,
        nest_is_obstacle=cfg.world.nest_is_obstacle,
        wall=cfg.world.walls.wall(),
        robot_radius_m=cfg.robot.radius_m,
        start_pose=operator_start_pose(cfg),
        start_distance_m=cfg.world.start_distance_m,
        volume=cfg.nest.volume,
        dt_s=cfg.control.dt_s,
        motion=cfg.robot.motion,
    )


def make_context(cfg: RuntimeConfig, clock: Clock, roles: Sequence[str] = ROLES) -> BackendContext:
    """What the backends of ``roles`` share; the simulated world exists when one of them is simulated."""
    rng = RandomStreams(cfg.run.seed)
    world = None
    if any(getattr(cfg.backends, role).name == "sim" for role in roles):
        world = SimWorld(world_settings(cfg), rng.world)
    return BackendContext(clock=clock, rng=rng, control_period_s=cfg.control.dt_s, world=world)


def explorer_pose(context: BackendContext, base: Base | None) -> PoseSource | None:
    """Where the simulated sound field hears the explorer (None without a simulated world).

    A simulated base drives the world's own body. A real base (the Kobuki emulator, a Kobuki on
    blocks) reports odometry from where it was switched on, which in the simulated field is the
    world's start pose. Without a base the explorer stays at the world's start.
    """
    if context.world is None:
        return None
    if base is None or base.odometry_in_world_frame:
        return WorldBody(context.world)
    return OdometryInWorld(base, context.world.start_pose)


@dataclass(frozen=True)
class Robot:
    """The opened devices of one robot (any of them may be ``None`` if its role is unused)."""

    config: RuntimeConfig
    clock: Clock
    context: BackendContext
    base: Base | None = None
    microphone: Microphone | None = None
    speaker: Speaker | None = None
    frame: Frame | None = None  # the frame of every pose the run records (``robot_frame``)

    def nest_position(self) -> tuple[float, float] | None:
        """Where the nest is in the run's frame now, or None when the robot cannot know."""
        if self.context.world is not None:
            x, y, _ = self.context.world.nest_pose()
            return x, y
        return self.frame.nest_xy_m if self.frame is not None else None

    @property
    def knows_nest(self) -> bool:
        return self.context.has_world or (self.frame is not None and self.frame.nest_xy_m is not None)


def opened(device: D | None, role: str) -> D:
    """A device of a role the caller opened (``open_robot(cfg, (role, ...))``), never None."""
    if device is None:
        raise RuntimeError(f"the robot was opened without its {role}")
    return device


def operator_start_pose(cfg: RuntimeConfig) -> Pose | None:
    """``world.start_pose`` (x, y, heading in degrees; world frame) as a ``Pose``, when given."""
    start = cfg.world.start_pose
    return None if start is None else Pose(start[0], start[1], math.radians(start[2]))


def robot_frame(cfg: RuntimeConfig, context: BackendContext, base: Base | None) -> Frame:
    """The frame of a run on ``base``: the same start pose the simulated sound field places it at
    (``explorer_pose``), else the operator's start pose, else the odometry's own (world unknown)."""
    in_world = base is None or base.odometry_in_world_frame
    simulated_start = context.world.start_pose if context.world is not None else None
    return base_frame(
        in_world,
        simulated_start,
        operator_start_pose(cfg),
        cfg.nest.start_xy_m,
        cfg.nest.motion == "stationary" or cfg.nest.speed_fraction == 0,
    )


def check_clock(cfg: RuntimeConfig, clock: Clock, roles: Sequence[str]) -> None:
    """Refuse a simulated clock for real devices: they live in real time (a Kobuki would be
    commanded as fast as the loop can spin, its dead-man timer and guardian tripping at random)."""
    if not clock.simulated:
        return
    real = [
        f"backends.{role} is {getattr(cfg.backends, role).name!r}"
        for role in roles
        if getattr(cfg.backends, role).name != "sim"
    ]
    if real:
        raise ConfigError(
            f"the simulated clock is for simulated devices only, but {', '.join(real)}: "
            "use --clock wall (run.clock: wall)",
            source=cfg.source,
            key="run.clock",
        )


@contextlib.contextmanager
def open_robot(cfg: RuntimeConfig, roles: Sequence[str], clock: Clock | None = None) -> Iterator[Robot]:
    """Open the backends of ``roles`` (e.g. ("base", "microphone")) and close them afterwards."""
    unknown = set(roles) - set(ROLES)
    if unknown:
        raise ValueError(f"unknown roles {sorted(unknown)}; roles are {', '.join(ROLES)}")
    for role in roles:  # every backend's libraries first: a missing extra must not leave a base half-open
        registry.require(role, getattr(cfg.backends, role).name)
    clock = clock or make_clock(cfg)
    check_clock(cfg, clock, roles)
    context = make_context(cfg, clock, roles)
    base: Base | None = None
    microphone: Microphone | None = None
    speaker: Speaker | None = None
    with contextlib.ExitStack() as stack:
        # The base first: in a simulated sound field the microphone may need the base's odometry.
        if "base" in roles:
            choice = cfg.backends.base
            base = stack.enter_context(registry.create("base", choice.name, choice.settings, context))
        if "microphone" in roles:
            choice = cfg.backends.microphone
            microphone = stack.enter_context(
                registry.create(
                    "microphone", choice.name, choice.settings, context, explorer=explorer_pose(context, base)
                )
            )
        if "speaker" in roles:
            choice = cfg.backends.speaker
            speaker = stack.enter_context(registry.create("speaker", choice.name, choice.settings, context))
        yield Robot(cfg, clock, context, base, microphone, speaker, robot_frame(cfg, context, base))


def run_info(cfg: RuntimeConfig, role: str, robot: Robot) -> RunInfo:
    nest = robot.nest_position() or cfg.nest.start_xy_m
    return RunInfo(
        robot_name=cfg.robot.name,
        role=role,
        dt_s=cfg.control.dt_s,
        threshold_level=cfg.threshold_level,
        work_area_radius_m=cfg.work_area_radius_m,
        nest_x_m=nest[0],
        nest_y_m=nest[1],
        backends={r: getattr(cfg.backends, r).name for r in ("base", "microphone", "speaker")},
        config_source=provenance.portable_source(cfg.source),
        seed=cfg.run.seed,
        clock=cfg.run.clock,
        max_turn_probability=cfg.control.base_turn_probability * cfg.control.multiplier_M,
        config=provenance.portable_config(to_dict(cfg)),
        frame=robot.frame.describe() if robot.frame is not None else {},
    )
