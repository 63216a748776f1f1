"""Nest paths and the pause rule, wall geometry, the simulated world and how a robot is assembled in it."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from robot_runtime.app import config
from robot_runtime.app.loop import ControlLoop
from robot_runtime.app.nest_robot import NestPolicy, follow_path, place_nest
from robot_runtime.app.records import RunObserver
from robot_runtime.app.robot import explorer_pose, make_context, open_robot
from robot_runtime.core.clock import SimClock
from robot_runtime.core.geometry import compose
from robot_runtime.drivers import registry
from robot_runtime.drivers.context import RandomStreams
from robot_runtime.drivers.roles import Base, BaseState, Pose
from robot_runtime.drivers.sim.base import SimBase
from robot_runtime.drivers.sim.microphone import SimMicrophone
from robot_runtime.drivers.sim.world import OdometryInWorld, WorldBody
from robot_runtime.model.nest import NestMotion, NestPath, front_blocked
from robot_runtime.model.sound_model import SoundModel
from robot_runtime.model.walls import Wall, confine_circle, confine_rectangle


def test_sweep_is_vertical_then_horizontal_from_lower_left():
    path = NestPath.sweep((0, 0), (100, 100), 12.0, 2000)
    w = path.waypoints
    assert tuple(w[0]) == (12, 12)  # lower-left inset corner
    assert tuple(w[1]) == (12, 84)  # first lane vertical
    assert w[2][0] - w[1][0] == 24  # lanes 2 d_c apart
    seg = np.diff(w, axis=0)
    vertical = seg[:, 0] == 0
    # The first pass's lanes are vertical, the second pass's lanes horizontal.
    first_pass_end = 7
    assert vertical[:first_pass_end:2].all()
    assert (seg[first_pass_end::2][:3, 1] == 0).all()  # lanes along x
    assert np.all((w >= 12) & (w <= 88))  # inset d_c from the border
    assert path.length_m >= 2000


def test_sweep_passes_stop_the_nest_where_the_last_pass_ends():
    endless = NestPath.sweep((0, 0), (100, 100), 12.0, 2000)
    one = NestPath.sweep((0, 0), (100, 100), 12.0, 2000, passes=1)
    two = NestPath.sweep((0, 0), (100, 100), 12.0, 10.0, passes=2)
    # One pass: the four vertical lanes (72 m each) and the three 24 m steps between them, ending bottom right.
    assert one.length_m == 4 * 72 + 3 * 24 and tuple(one.waypoints[-1]) == (84, 12)
    assert np.array_equal(one.waypoints, endless.waypoints[: len(one.waypoints)])
    # Two passes however short the run (min length 10 m): vertical, then horizontal back up to the top right.
    assert two.length_m == 2 * one.length_m and tuple(two.waypoints[-1]) == (84, 84)
    assert [float(v) for v in one.position(one.length_m + 500.0)[:2]] == [84.0, 12.0]  # it stays put


def test_sweep_passes_is_a_validated_nest_key():
    base = {
        "swarm": {"duration_s": 10000},
        "control": {"work_area_radius_m": 12},
        "nest": {"motion": "sweep", "speed_fraction": 0.1},
    }
    from robot_runtime.core.errors import ConfigError
    from robot_runtime.swarm.config import load_config

    assert load_config(base).nest_path().length_m == 720  # default: sweeps again until the run ends
    assert load_config({**base, "nest": {**base["nest"], "sweep_passes": 1}}).nest_path().length_m == 360
    for bad in (0, 1.5, True):
        with pytest.raises(ConfigError, match="nest.sweep_passes"):
            load_config({**base, "nest": {**base["nest"], "sweep_passes": bad}})


def test_path_position_and_heading():
    line = NestPath.line((1.0, 2.0), math.pi / 2, 100.0)
    x, y, h = line.position(np.array([0.0, 50.0, 150.0]))
    assert np.allclose(x, 1.0) and np.allclose(y, [2, 52, 102]) and np.allclose(h, math.pi / 2)
    still = NestPath.stationary((3.0, 4.0))
    assert [float(v) for v in still.position(10.0)] == [3.0, 4.0, 0.0]


def test_front_blocked_only_ahead_and_close():
    r = 0.176
    gap_ahead = (2 * r + 0.05, 0.0)
    assert front_blocked((0, 0), 0.0, [gap_ahead], r, r, 0.1)
    assert not front_blocked((0, 0), 0.0, [(2 * r + 0.15, 0.0)], r, r, 0.1)  # too far
    assert not front_blocked((0, 0), 0.0, [(-2 * r - 0.05, 0.0)], r, r, 0.1)  # behind
    batch = front_blocked(np.zeros((3, 2)), np.zeros(3), np.array([[gap_ahead], [(5, 5)], [(0.1, 0.4)]]), r, r, 0.1)
    assert batch.tolist() == [True, False, True]


def test_nest_motion_pauses_and_resumes():
    motion = NestMotion(NestPath.line((0, 0), 0.0, 10.0), 0.1)
    for _ in range(10):
        motion.step(0.1, blocked=False)
    assert motion.travelled_m == pytest.approx(0.1)
    motion.step(0.1, blocked=True)
    assert motion.paused and motion.travelled_m == pytest.approx(0.1) and motion.paused_s == pytest.approx(0.1)
    motion.step(0.1, blocked=False)
    assert not motion.paused and motion.travelled_m == pytest.approx(0.11)


def test_follow_path_turns_in_place_then_drives():
    path = NestPath.line((0, 0), 0.0, 10.0)
    v, w = follow_path(Pose(0, 0, math.pi), path, 0.0, 0.1)
    assert v == 0.0 and abs(w) > 0
    v, w = follow_path(Pose(0, 0.01, 0.0), path, 0.0, 0.1)
    assert v == 0.1 and w < 0  # slightly left of the path: steer right


class PressBumper(RunObserver):
    """Holds the simulated nest's bumper pressed from ``t0`` to ``t1`` (seconds); keeps the records."""

    def __init__(self, t0, t1):
        self.t0, self.t1 = t0, t1
        self.world = None
        self.records = []

    def on_step(self, r):
        self.records.append(r)
        # set after step r: the next step's state reports it (the world's latch is read once)
        self.world.bumper_latched = self.t0 <= r.time_s + 0.025 < self.t1


def test_nest_pauses_while_the_bumper_is_pressed():
    cfg = config.from_mapping(
        config.apply_overrides({}, ["nest.motion=line", "nest.speed_fraction=0.25", "run.duration_s=10"])
    )
    cfg, path, start = place_nest(cfg)
    press = PressBumper(2.0, 4.0)
    with open_robot(cfg, ("base",), SimClock()) as robot:
        press.world = robot.context.world
        policy = NestPolicy(path, cfg.nest_speed_m_s, start, robot.base.odometry_in_world_frame)
        loop = ControlLoop(policy, robot.base, robot.clock, dt_s=cfg.control.dt_s, observers=[press])
        summary = loop.run(cfg.run.duration_s)
        assert robot.base.last_command == (0.0, 0.0)
    pressed = [r for r in press.records if r.bumper]
    assert len(pressed) == 80 and pressed[0].time_s == pytest.approx(2.0)
    assert all(r.speed_m_s == 0 and r.turn_rate_rad_s == 0 and r.action == "stopped" for r in pressed)
    assert "paused: front blocked" in pressed[0].events
    assert "resumed: front clear" in press.records[press.records.index(pressed[-1]) + 1].events
    assert {(r.x_m, r.y_m) for r in pressed} == {(pressed[0].x_m, pressed[0].y_m)}  # it stood still
    assert summary["nest_paused_s"] == pytest.approx(2.0)
    # The path's progress paused too: 10 s less the pause (and the first step, which has no elapsed time).
    assert summary["nest_travelled_m"] == pytest.approx(cfg.nest_speed_m_s * (10.0 - 0.025 - 2.0))
    assert math.hypot(press.records[-1].x_m - start.x_m, press.records[-1].y_m - start.y_m) == pytest.approx(
        summary["nest_travelled_m"], abs=0.03
    )  # and the robot followed it
    assert summary["stop_reason"] == "duration" and not summary["interrupted"]


def test_walls_confine_and_report_contact():
    x, y, hit = confine_circle(np.array([20.0, 1.0]), np.array([0.0, 0.0]), 0.0, 0.0, 14.0, 0.176)
    assert hit.tolist() == [True, False] and x[0] == pytest.approx(14 - 0.176) and x[1] == 1.0
    x, y, hit = confine_rectangle(-5.0, 0.0, -1.5, -3.2, 1.5, 3.2, 0.176)
    assert hit and x == pytest.approx(-1.5 + 0.176)
    assert Wall("rectangle", min_xy=(-1, -1), max_xy=(1, 1)).contains(0.5, 0.5)
    assert not Wall("circle", radius_m=1.0).contains(2.0, 0.0)


def test_sound_model_inverse_and_threshold():
    m = SoundModel()
    assert float(m.level(0.0)) == pytest.approx(188.7017, abs=1e-3)
    d = np.array([0.0, 0.54, 5.0, 20.0])
    assert np.allclose(m.distance(m.level(d)), d)
    assert m.threshold(10.0) == pytest.approx(float(m.level(10.0)))
    assert m.distance(40.0) == np.inf  # below ambient: no distance
    assert float(m.distance(180.0)) == pytest.approx(0.54, abs=0.01)  # the paper's hardware A_th
    samples = m.sample(np.full(200000, 3.0), np.random.default_rng(0))
    assert samples.mean() == pytest.approx(float(m.level(3.0)), rel=1e-3)
    assert samples.std() / samples.mean() == pytest.approx(0.06, rel=0.02)


def world_for(*overrides, roles=("base", "microphone", "speaker")):
    cfg = config.from_mapping(config.apply_overrides({}, list(overrides)))
    clock = SimClock()
    return cfg, clock, make_context(cfg, clock, roles)


def test_unicycle_kinematics_and_wall_bumper():
    cfg, clock, ctx = world_for(
        "world.start_pose=[0, 0, 0]", "world.walls={kind: circle, radius_m: 2.0}", "world.nest_is_obstacle=false"
    )
    base = SimBase.from_config(None, ctx)
    base.command(0.5, 0.0)
    clock.advance(1.0)
    s = base.state()
    assert s.pose.x_m == pytest.approx(0.5) and s.pose.y_m == pytest.approx(0.0) and not s.bumper
    base.command(0.0, math.pi / 2)
    clock.advance(1.0)
    assert base.state().pose.heading_rad == pytest.approx(math.pi / 2)
    base.command(0.5, 0.0)
    clock.advance(10.0)
    s = base.state()
    assert s.bumper and math.hypot(s.pose.x_m, s.pose.y_m) == pytest.approx(2.0 - 0.176)
    assert not base.state().bumper  # the latch was read
    base.close()
    assert base.last_command == (0.0, 0.0)


def test_sim_microphone_follows_distance_and_volume():
    cfg, clock, ctx = world_for("world.start_pose=[4, 0, 0]")
    base = SimBase.from_config(None, ctx)
    mic = SimMicrophone.from_config(None, ctx, explorer=WorldBody(ctx.world))
    levels = []
    for _ in range(4000):
        base.state()
        levels.append(mic.read().level)
        clock.advance(0.025)
    assert np.mean(levels) == pytest.approx(float(cfg.sound_model.level(4.0)), rel=0.01)
    ctx.world.volume = 0.0  # speaker off: ambient only
    clock.advance(0.025)
    quiet = [mic.read().level for _ in range(1)]
    assert quiet[0] == pytest.approx(cfg.sound_model.Ae, rel=0.3)


def test_the_world_is_built_from_the_configuration_it_describes():
    cfg, _, ctx = world_for(
        "world.start_pose=[1, 2, 90]",
        "nest.motion=line",
        "nest.speed_fraction=0.5",
        "nest.volume=0.25",
        "world.walls={kind: circle, radius_m: 7}",
    )
    world = ctx.world
    assert world.start_pose == Pose(1.0, 2.0, math.pi / 2) and world.true_pose() == world.start_pose
    assert world.nest.speed_m_s == pytest.approx(0.5 * cfg.robot.speed_m_s) == cfg.nest_speed_m_s
    assert world.settings.volume == 0.25 and (world.wall.kind, world.wall.radius_m) == ("circle", 7.0)
    assert ctx.control_period_s == cfg.control.dt_s == world.dt
    # Only the roles that use a simulated backend need the world.
    real = ("backends.base={backend: kobuki}", "backends.microphone={backend: sounddevice}", "control.turn_mode=rotate")
    assert world_for(*real, roles=("base", "microphone"))[2].world is None
    assert world_for(*real, roles=("base", "microphone", "speaker"))[2].world is not None


def test_random_streams_keep_their_derivation_from_the_run_seed():
    # A seed gives the numbers it always gave: streams derive from (seed, purpose) alone.
    streams = RandomStreams(7)
    assert streams("controller") is streams("controller")
    expected = np.random.default_rng(np.random.SeedSequence([7, *(ord(c) for c in "controller")]))
    assert streams("controller").random(3).tolist() == expected.random(3).tolist()
    world = np.random.default_rng(np.random.SeedSequence([7, 1]))
    assert RandomStreams(7).world.integers(2**63) == world.integers(2**63)
    assert RandomStreams(7)("speaker noise").random() != RandomStreams(8)("speaker noise").random()


def _drive(base, mic, clock, steps=400) -> list:
    """A fixed command pattern; every pose and sample it produced."""
    out = []
    for k in range(steps):
        state = base.state()
        sample = mic.read()
        out.append((state.pose, state.bumper, sample.level))
        base.command(0.6 if k % 50 < 40 else 0.0, 0.0 if k % 50 < 40 else 2.0)
        clock.advance(0.025)
    return out


def test_backends_opened_in_any_order_give_the_same_run():
    overrides = ("nest.motion=line", "nest.speed_fraction=0.5", "world.walls={kind: circle, radius_m: 3}")
    runs = []
    for mic_first in (False, True):
        cfg, clock, ctx = world_for(*overrides)
        explorer = WorldBody(ctx.world)
        if mic_first:
            mic = registry.create("microphone", "sim", None, ctx, explorer=explorer)
            base = registry.create("base", "sim", None, ctx)
        else:
            base = registry.create("base", "sim", None, ctx)
            mic = registry.create("microphone", "sim", None, ctx, explorer=explorer)
        runs.append(_drive(base, mic, clock))
    assert runs[0] == runs[1]
    assert any(bumper for _, bumper, _ in runs[0])  # the run did touch the wall

    summaries = []
    for roles in (("base", "microphone"), ("microphone", "base"), ("microphone", "speaker", "base")):
        cfg = config.from_mapping(config.apply_overrides({}, [*overrides, "run.duration_s=20", "run.seed=3"]))
        with open_robot(cfg, roles) as robot:
            assert robot.microphone.explorer == WorldBody(robot.context.world)
            summaries.append(_drive(robot.base, robot.microphone, robot.clock))
    assert summaries[0] == summaries[1]
    # A speaker that was opened but not started leaves the field ambient: the same poses, other levels.
    assert [p for p, _, _ in summaries[2]] == [p for p, _, _ in summaries[0]]


class OdometryBase(Base):
    """A real base's behaviour: it reports odometry from where it was switched on."""

    def __init__(self) -> None:
        super().__init__()
        self.odometry = Pose()

    def _send_velocity(self, speed_m_s, turn_rate_rad_s) -> None:
        pass

    def _read_state(self) -> BaseState:
        return BaseState(pose=self.odometry)


@dataclasses.dataclass(frozen=True)
class Fixed:
    where: Pose

    def pose(self) -> Pose:
        return self.where


def test_a_real_base_is_heard_at_its_odometry_placed_at_the_world_start():
    overrides = (
        "world.start_pose=[2, 1, 90]",
        "nest.motion=line",
        "nest.speed_fraction=0.5",
        "nest.heading_deg=0",
        "world.nest_is_obstacle=false",
    )
    cfg, clock, ctx = world_for(*overrides, "backends.base={backend: kobuki}", "control.turn_mode=rotate")
    base = OdometryBase()
    explorer = explorer_pose(ctx, base)
    assert explorer == OdometryInWorld(base, Pose(2.0, 1.0, math.pi / 2))
    mic = SimMicrophone.from_config(None, ctx, explorer=explorer)
    # The same world (same seed, same noise) sampled at the composed pose directly.
    _, ref_clock, ref = world_for(*overrides)
    levels, expected = [], []
    for k in range(200):
        base.odometry = Pose(0.01 * k, -0.5, 0.3)
        base.state()
        levels.append(mic.read().level)
        expected.append(ref.world.sample_level(ref_clock.now(), Fixed(compose(Pose(2, 1, math.pi / 2), base.odometry))))
        clock.advance(0.025)
        ref_clock.advance(0.025)
    assert levels == expected
    assert ctx.world.true_pose() == Pose(2.0, 1.0, math.pi / 2)  # the world's own body never moved

    # The nest's pause rule sees the explorer where its odometry puts it: just ahead of the nest.
    nx, ny, _ = ctx.world.nest_pose()
    base.odometry = Pose(ny - 1.0, 2.0 - (nx + 0.45), 0.0)  # rotated by the start's 90 degrees
    base.state()
    ahead = compose(Pose(2, 1, math.pi / 2), base.odometry)
    assert (ahead.x_m, ahead.y_m) == pytest.approx((nx + 0.45, ny))  # a gap of 0.098 m < d_n ahead
    travelled = ctx.world.nest.travelled_m
    clock.advance(1.0)
    mic.read()
    assert ctx.world.nest.paused and ctx.world.nest.travelled_m == travelled
