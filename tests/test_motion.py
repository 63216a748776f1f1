"""The one motion model: exact kinematics, walls, the nest's body, separation, arrays, compiled code.

The last tests run the single-robot simulator (the ``run`` command's ``run_explorer`` on the
simulated backends) and the plain swarm path with one robot from the same start pose and the same
random streams, and require the same trajectory step for step.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from robot_runtime.app import config as runtime_config
from robot_runtime.app.explorer import run_explorer
from robot_runtime.app.records import RunObserver
from robot_runtime.app.robot import make_context
from robot_runtime.core.clock import SimClock
from robot_runtime.core.geometry import wrap_angle
from robot_runtime.model import motion
from robot_runtime.model.walls import Wall
from robot_runtime.swarm import config as swarm_config
from robot_runtime.swarm import kernel, kernel_cache, plain_engine, world

CIRCLE = motion.wall_numbers(Wall("circle", (1.0, -0.5), 3.0))
RECTANGLE = motion.wall_numbers(Wall("rectangle", min_xy=(-2.0, -1.0), max_xy=(2.0, 1.0)))
NO_WALL = motion.wall_numbers(Wall())


def test_straight_drive_goes_speed_times_dt_along_the_heading():
    x, y, h = motion.arc(1.0, 2.0, math.pi / 3, 0.5, 0.0, 0.1)
    assert (x, y) == pytest.approx((1.0 + 0.05 * math.cos(math.pi / 3), 2.0 + 0.05 * math.sin(math.pi / 3)))
    assert h == math.pi / 3
    assert motion.turn_then_drive(1.0, 2.0, math.pi / 3, 0.5, 0.0, 0.1) == (x, y, h)


def test_arc_is_the_exact_unicycle_circle():
    # v = 1 m/s, w = pi/2 rad/s for 1 s from the origin facing +x: a quarter circle of radius 2/pi.
    x, y, h = motion.arc(0.0, 0.0, 0.0, 1.0, math.pi / 2, 1.0)
    assert (x, y, h) == pytest.approx((2 / math.pi, 2 / math.pi, math.pi / 2))
    # Exact, not a first-order step: ten tenth-steps land where one whole step does, on the circle.
    px, py, ph = 0.0, 0.0, 0.0
    for _ in range(10):
        px, py, ph = motion.arc(px, py, ph, 1.0, math.pi / 2, 0.1)
        assert math.hypot(px, py - 2 / math.pi) == pytest.approx(2 / math.pi, rel=1e-12)
    assert (px, py, ph) == pytest.approx((x, y, h), abs=1e-12)
    # Turning and driving at once differs from turning, then driving: that is what the arc is for.
    assert motion.turn_then_drive(0.0, 0.0, 0.0, 1.0, math.pi / 2, 1.0)[:2] != pytest.approx((x, y))


def test_turn_in_place_leaves_the_position_exactly():
    x, y, h = motion.arc(0.3, -0.7, 2.0, 0.0, -4.0, 0.025)
    assert (x, y) == (0.3, -0.7) and h == 2.0 - 4.0 * 0.025
    assert motion.turn_then_drive(0.3, -0.7, 2.0, 0.0, -4.0, 0.025) == (x, y, h)
    assert motion.turn(2.0, 0.5) == 2.5


def test_headings_are_not_wrapped():
    _, _, h = motion.arc(0.0, 0.0, 3.0, 0.0, 4.0, 1.0)
    assert h == 7.0


def test_turn_then_drive_equals_the_arc_for_explorer_commands():
    # The explorer never drives and turns at once: then both give exactly the same numbers.
    rng = np.random.default_rng(1)
    n = 1000
    x, y, h = rng.normal(size=(3, n)) * 5
    speed = np.where(rng.random(n) < 0.5, 0.0, 0.605)
    rate = np.where(speed == 0.0, rng.normal(size=n) * 100, 0.0)
    a = motion.arc(x, y, h, speed, rate, 0.025)
    b = motion.turn_then_drive(x, y, h, speed, rate, 0.025)
    for u, v in zip(a, b, strict=True):
        np.testing.assert_array_equal(u, v)


def test_walls_confine_and_flag_contact():
    x, y, hit = motion.confine(np.array([1.0, 10.0]), np.array([-0.5, -0.5]), *CIRCLE, 0.2)
    assert not hit[0] and hit[1]
    assert (x[0], y[0]) == (1.0, -0.5)
    assert (x[1], y[1]) == pytest.approx((1.0 + 2.8, -0.5))
    x, y, hit = motion.confine(np.array([0.0, 5.0]), np.array([0.0, -5.0]), *RECTANGLE, 0.2)
    np.testing.assert_array_equal(hit, [False, True])
    assert (x[1], y[1]) == (1.8, -0.8)
    x, y, hit = motion.confine(np.array([50.0, -3.0]), np.array([1.0, 2.0]), *NO_WALL, 0.2)
    np.testing.assert_array_equal(x, [50.0, -3.0])
    np.testing.assert_array_equal(hit, [False, False])
    # A body pushed onto the wall is not in contact again the next step.
    x, y, hit = motion.confine(10.0, -0.5, *CIRCLE, 0.2)
    assert hit and not motion.confine(x, y, *CIRCLE, 0.2)[2]


def test_nest_body_pushes_out_to_both_radii_and_flags_contact():
    limit = 0.176 + 0.2
    x, y, hit = motion.push_out_of_nest(np.array([0.1, 1.0]), np.array([0.2, 1.0]), 0.0, 0.1, limit)
    np.testing.assert_array_equal(hit, [True, False])
    assert math.hypot(x[0], y[0] - 0.1) == pytest.approx(limit)
    assert math.atan2(y[0] - 0.1, x[0]) == pytest.approx(math.atan2(0.1, 0.1))  # straight out
    assert (x[1], y[1]) == (1.0, 1.0)  # outside: untouched, to the bit
    # On the edge after a push: the 1e-9 tolerance keeps rounding from making a new contact.
    assert not motion.push_out_of_nest(x[0], y[0], 0.0, 0.1, limit)[2]
    assert motion.push_out_of_nest(0.0, 0.1 + limit - 2e-9, 0.0, 0.1, limit)[2]


def test_separation_pushes_overlapping_pairs_apart_and_flags_both():
    x, y = np.array([0.0, 0.2, 5.0]), np.array([0.0, 0.0, 5.0])
    contact = np.zeros(3, bool)
    motion.separate_robots(x, y, contact, 0.352)
    np.testing.assert_array_equal(contact, [True, True, False])
    assert x[1] - x[0] == pytest.approx(0.352) and x[1] - x[0] > 0.352
    assert (x[0] + x[1]) / 2 == pytest.approx(0.1) and (x[2], y[2]) == (5.0, 5.0)
    contact[:] = False
    motion.separate_robots(x, y, contact, 0.352)  # separated: no new contact from rounding
    assert not contact.any()


def random_states(n: int, seed: int = 3):
    rng = np.random.default_rng(seed)
    x, y = rng.uniform(-4, 4, (2, n))
    h = rng.uniform(-10, 10, n)
    speed = rng.choice([0.0, 0.605, 0.3], n)
    rate = rng.choice([0.0, 1.5, -60.0, 1e-13], n)
    return x, y, h, speed, rate


def test_array_calls_equal_scalar_calls():
    x, y, h, speed, rate = random_states(200)
    batch = {
        "arc": motion.arc(x, y, h, speed, rate, 0.025),
        "turn_then_drive": motion.turn_then_drive(x, y, h, speed, rate, 0.025),
        "circle": motion.confine(x, y, *CIRCLE, 0.176),
        "rectangle": motion.confine(x, y, *RECTANGLE, 0.176),
        "none": motion.confine(x, y, *NO_WALL, 0.176),
        "nest": motion.push_out_of_nest(x, y, 0.5, -0.5, 2.0),
    }
    for i in range(len(x)):
        one = {
            "arc": motion.arc(x[i], y[i], h[i], speed[i], rate[i], 0.025),
            "turn_then_drive": motion.turn_then_drive(x[i], y[i], h[i], speed[i], rate[i], 0.025),
            "circle": motion.confine(x[i], y[i], *CIRCLE, 0.176),
            "rectangle": motion.confine(x[i], y[i], *RECTANGLE, 0.176),
            "none": motion.confine(x[i], y[i], *NO_WALL, 0.176),
            "nest": motion.push_out_of_nest(x[i], y[i], 0.5, -0.5, 2.0),
        }
        for name, values in one.items():
            assert tuple(v[i] for v in batch[name]) == values, name
    assert batch["circle"][2].any() and not batch["circle"][2].all() and batch["nest"][2].any()


def test_the_kernel_compiles_the_motion_model_itself():
    for name in ("turn", "drive_straight", "confine", "separate_robots"):
        assert getattr(kernel, name).py_func.__code__ is getattr(motion, name).__code__


def test_compiled_motion_equals_python():
    compiled = kernel_cache.compile_shared(motion, ["turn", "drive_straight", "arc", "push_out_of_nest"])
    x, y, h, speed, rate = random_states(300, seed=8)
    c, s = np.cos(h), np.sin(h)
    for i in range(len(x)):
        assert kernel.turn(h[i], rate[i] * 0.025) == motion.turn(h[i], rate[i] * 0.025)
        assert kernel.drive_straight(x[i], y[i], c[i], s[i], 0.015) == motion.drive_straight(
            x[i], y[i], c[i], s[i], 0.015
        )
        for wall in (CIRCLE, RECTANGLE, NO_WALL):
            assert kernel.confine(x[i], y[i], *wall, 0.176) == tuple(motion.confine(x[i], y[i], *wall, 0.176))
        assert compiled["push_out_of_nest"](x[i], y[i], 0.5, -0.5, 2.0) == tuple(
            motion.push_out_of_nest(x[i], y[i], 0.5, -0.5, 2.0)
        )
        # Numba's sine and cosine may differ from NumPy's in the last bit.
        np.testing.assert_allclose(
            compiled["arc"](x[i], y[i], h[i], speed[i], rate[i], 0.025),
            motion.arc(x[i], y[i], h[i], speed[i], rate[i], 0.025),
            rtol=0,
            atol=1e-14,
        )
    xs, ys = np.array([0.0, 0.1, 0.3, 3.0]), np.array([0.0, 0.05, -0.1, 3.0])
    py_x, py_y, py_c = xs.copy(), ys.copy(), np.zeros(4, bool)
    motion.separate_robots(py_x, py_y, py_c, 0.352)
    nb_x, nb_y, nb_c = xs.copy(), ys.copy(), np.zeros(4, bool)
    kernel.separate_robots(nb_x, nb_y, nb_c, 0.352)
    np.testing.assert_array_equal(nb_x, py_x)
    np.testing.assert_array_equal(nb_y, py_y)
    np.testing.assert_array_equal(nb_c, py_c)


class Trajectory(RunObserver):
    def __init__(self) -> None:
        self.steps = []

    def on_step(self, record) -> None:
        self.steps.append(record)


@pytest.mark.parametrize(
    "sets",
    [
        ["world.walls={kind: circle, radius_m: 3.5}", "control.work_area_radius_m=2.5"],
        [
            "world.walls={kind: rectangle, min_xy_m: [-3, -2], max_xy_m: [4, 2]}",
            "control.turn_mode=rotate",
            "control.turn_rate_rad_s=1.5",
            "run.seed=11",
        ],
        # Motion realism: both simulators draw the noise from the world's motion stream in one order.
        [
            "world.walls={kind: circle, radius_m: 3.5}",
            "control.work_area_radius_m=2.5",
            "robot.motion={heading_noise_rad_per_sqrt_s: 0.3, speed_noise_rel: 0.1}",
        ],
        [
            "world.walls={kind: rectangle, min_xy_m: [-3, -2], max_xy_m: [4, 2]}",
            "control.turn_mode=rotate",
            "robot.motion={heading_noise_rad_per_sqrt_s: 0.2, max_linear_accel_m_s2: 1.0, "
            "max_angular_accel_rad_s2: 2.0}",
            "run.seed=5",
        ],
    ],
)
def test_single_robot_simulator_and_one_robot_swarm_take_the_same_trajectory(sets):
    # The nest is no obstacle in the swarm: it must not be one in the single-robot world either.
    sets = ["run.duration_s=150", "world.nest_is_obstacle=false", *sets]
    robot_cfg = runtime_config.load(runtime_config.DEFAULT_CONFIG, sets)
    data = runtime_config.apply_overrides(runtime_config.read_yaml(runtime_config.DEFAULT_CONFIG), sets)
    swarm_cfg = swarm_config.load_config({**data, "swarm": {"robots": 1, "engine": "plain"}})
    assert swarm_cfg.n_steps == round(robot_cfg.run.duration_s / robot_cfg.control.dt_s)

    # The single-robot run's start pose and streams, built by the same functions run_explorer uses.
    context = make_context(robot_cfg, SimClock())
    start = context.world.start_pose
    sound_rng, controller_rng = context.world.noise_rng, context.rng("controller")
    motion_rng = context.world.motion_rng

    trajectory = Trajectory()
    run_explorer(robot_cfg, [trajectory], SimClock())
    init = world.InitialState(
        np.array([[start.x_m]]), np.array([[start.y_m]]), np.array([[start.heading_rad]]), np.zeros((1, 0, 2))
    )
    out: dict = {}
    plain_engine.run_plain(
        swarm_cfg, init, [controller_rng], [sound_rng], [0], record_every=1, recording=out, motion_rngs=[motion_rng]
    )
    swarm = out["recording"]

    single_xy = np.array([(r.x_m, r.y_m) for r in trajectory.steps])
    single_heading = np.array([r.heading_rad for r in trajectory.steps])
    assert len(single_xy) == swarm_cfg.n_steps
    np.testing.assert_array_equal(single_xy, swarm.robots_xy[:, 0, :])
    np.testing.assert_array_equal(single_heading, wrap_angle(swarm.robots_heading[:, 0]))
    # The comparison covers what can diverge: many turns, and wall contacts among them.
    assert sum(r.new_turn for r in trajectory.steps) > 20
    assert sum(r.bumper for r in trajectory.steps) > 3
