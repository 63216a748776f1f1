"""Swarm world: seeds replay single runs, chunking never changes numbers, the pieces behave as specified."""

from __future__ import annotations

import numpy as np
import pytest

from robot_runtime.core.errors import ConfigError
from robot_runtime.core.schema import to_dict
from robot_runtime.model.nest import front_blocked
from robot_runtime.swarm import config as swarm_config
from robot_runtime.swarm import distributed, engine, kernel, plain_engine, world


def small(**over) -> swarm_config.SwarmConfig:
    data = {"swarm": {"duration_s": 60, "distances_m": [2, 4, 8]}, "control": {"work_area_radius_m": 3}}
    for key, value in over.items():
        node = data
        parts = key.split("__")
        for p in parts[:-1]:
            node = node.setdefault(p, {})
        node[parts[-1]] = value
    return swarm_config.load_config(data)


def assert_same(a: world.RunResults, b: world.RunResults) -> None:
    for f in ("within", "found_time_s", "mean_distance", "nest_end"):
        np.testing.assert_array_equal(getattr(a, f), getattr(b, f))


# Motion noise draws on streams of its own (the kernel: one per robot); the seeding must hold with it too.
NOISE = {"robot__motion__heading_noise_rad_per_sqrt_s": 0.35, "robot__motion__speed_noise_rel": 0.1}


@pytest.mark.parametrize("noise", [{}, NOISE])
@pytest.mark.parametrize("engine_name", ["compiled", "plain"])
def test_a_run_replayed_alone_equals_the_run_inside_the_batch(engine_name, noise):
    cfg = small(
        swarm__engine=engine_name,
        swarm__targets__count=20,
        swarm__targets__radius_m=4,
        world__walls__kind="circle",
        world__walls__radius_m=4,
        **noise,
    )
    batch = engine.simulate(cfg, 7, 2, range(5))
    alone = engine.simulate(cfg, 7, 2, [3])
    assert_same(
        alone,
        world.RunResults(
            *(getattr(batch, f)[3:4] for f in ("within", "found_time_s", "mean_distance", "nest_end", "reps"))
        ),
    )
    other_seed = engine.simulate(cfg, 8, 2, [3])
    assert not np.array_equal(other_seed.within, alone.within)


def test_recorded_run_is_the_same_run():
    cfg = small(swarm__targets__count=30, swarm__targets__radius_m=3)
    batch = engine.simulate(cfg, 3, 0, range(3))
    rec = engine.record_run(cfg, 3, 0, 1, every_n_steps=40)
    np.testing.assert_array_equal(rec.target_found_time_s, batch.found_time_s[1])
    init = world.initial_state(cfg, 3, 0, [1])
    np.testing.assert_array_equal(rec.robots_xy[0, :, 0], init.x[0])
    n = cfg.swarm.robots
    assert rec.robots_xy.shape == (len(rec.times_s), n, 2) and rec.robots_heading.shape == (len(rec.times_s), n)
    assert rec.nest_xy.shape == (len(rec.times_s), 2)
    # The recorded mean distance every block matches the batch statistic of that run.
    d = np.hypot(*(rec.robots_xy - rec.nest_xy[:, None, :]).transpose(2, 0, 1)).mean(axis=1)
    np.testing.assert_allclose(d, batch.mean_distance[1], rtol=1e-12)


@pytest.mark.parametrize("noise", [{}, NOISE])
def test_robot_order_does_not_change_the_kernel_numbers(noise):
    cfg = small(swarm__targets__count=20, swarm__targets__radius_m=4, **noise)
    a, _ = kernel._run(cfg, 5, 0, range(4))
    b, _ = kernel._run(cfg, 5, 0, range(4), step_major=True)
    assert_same(a, b)


@pytest.mark.parametrize(
    "over",
    [{}, {"swarm__duration_s": None, "nest__motion": "line", "nest__speed_fraction": 0.3, "nest__line_length_m": 15.0}],
)
def test_a_target_two_robots_reach_in_one_block_takes_the_earlier_time(over):
    # Dense targets where the robots crowd: two robots come within reach of one target in the same
    # block, the one stepped later reaching it first. Stepped robot by robot (a block each), its found
    # time must still be the earlier one, as when every robot takes each step together.
    cfg = small(swarm__targets__count=400, swarm__targets__radius_m=2.5, **over)
    a, _ = kernel._run(cfg, 5, 0, range(12))
    b, _ = kernel._run(cfg, 5, 0, range(12), step_major=True)
    assert_same(a, b)
    assert np.isfinite(a.found_time_s).sum() > 2000


@pytest.mark.parametrize("noise", [{}, NOISE])
def test_a_moving_nest_gives_the_same_numbers_with_far_robots_stepped_alone(noise):
    # Without contact or targets, robots that cannot pause the nest in a block run that block alone
    # (robot by robot); step_major steps every robot together at every step instead.
    cfg = small(
        swarm__duration_s=None, nest__motion="line", nest__speed_fraction=0.3, nest__line_length_m=15.0, **noise
    )
    a, _ = kernel._run(cfg, 5, 0, range(8))
    b, _ = kernel._run(cfg, 5, 0, range(8), step_major=True)
    assert_same(a, b)
    # Robots did come into the nest's front (it paused, so it did not reach the line's end in time),
    # so blocks with robots stepped together were mixed with blocks of robots alone.
    assert (a.nest_end[:, 0] < 15.0 - 1e-6).any()


@pytest.mark.parametrize(
    "over",
    [
        {},
        {"world__walls__kind": "circle", "world__walls__radius_m": 3.0},
        {"swarm__duration_s": None, "nest__motion": "line", "nest__speed_fraction": 0.3, "nest__line_length_m": 15.0},
    ],
)
def test_skipping_target_checks_does_not_change_what_is_found(over):
    cfg = small(swarm__targets__count=200, swarm__targets__radius_m=5, **over)
    a, _ = kernel._run(cfg, 9, 0, range(6))
    b, _ = kernel._run(cfg, 9, 0, range(6), no_skip=True)
    assert_same(a, b)
    assert np.isfinite(a.found_time_s).sum() > 50


@pytest.mark.parametrize("noise", [{}, NOISE])
def test_chunking_does_not_change_numbers(noise):
    cfgs = [small(**noise), small(control__multiplier_M=4, **noise)]
    whole = distributed.run_sweep(cfgs, 11, 6, chunk_reps=30)
    pieces = distributed.run_sweep(cfgs, 11, 6, chunk_reps=4)
    assert distributed.results_equal(whole, pieces)


def test_start_positions_are_in_the_annulus_with_random_headings():
    cfg = small(swarm__robots=200)
    init = world.initial_state(cfg, 1, 0, [0])
    r = np.hypot(init.x, init.y)
    assert r.min() >= 0.5 and r.max() <= 3.0
    assert abs(np.median(r**2) - (0.25 + 9) / 2) < 0.8  # uniform over the annulus' area
    assert np.ptp(init.heading) > 5.5


def test_nest_front_check_of_the_kernel_equals_the_shared_rule():
    rng = np.random.default_rng(0)
    for _ in range(300):
        nx, ny, nh = rng.normal(size=3) * 0.5
        x, y = rng.normal(size=(2, 5)) * 0.5
        expect = bool(front_blocked(np.array([nx, ny]), nh, np.column_stack([x, y]), 0.176, 0.176, 0.1))
        assert (
            kernel.front_blocked_run(nx, ny, np.cos(nh), np.sin(nh), x, y, np.ones(5, np.bool_), 0.176, 0.176, 0.1)
            == expect
        )


@pytest.mark.parametrize("engine_name", ["compiled", "plain"])
def test_a_robot_in_front_pauses_the_nest(engine_name):
    # One robot 0.3 m from the nest that never drives (it turns in place at every step): in front
    # (x > 0) it holds the nest for good.
    cfg = small(
        swarm__engine=engine_name,
        swarm__robots=1,
        world__start_distance_m=[0.3, 0.3],
        swarm__duration_s=None,
        nest__motion="line",
        nest__speed_fraction=1.0,
        nest__line_length_m=0.5,
        control__turn_mode="rotate",
        control__base_turn_probability=1.0,
        control__multiplier_M=1,
        control__divisor_D=1,
    )
    data = to_dict(cfg)
    data["swarm"]["duration_s"] = 2.0
    cfg = swarm_config.load_config(data)
    init = world.initial_state(cfg, 1, 0, range(12))
    res = engine.simulate(cfg, 1, 0, range(12))
    ahead = init.x[:, 0] > 0
    assert ahead.any() and (~ahead).any()
    np.testing.assert_array_equal(res.nest_end[ahead, 0], 0.0)
    assert np.all(res.nest_end[~ahead, 0] > 0.0)


def test_walls_keep_robots_inside():
    cfg = small(
        world__walls__kind="rectangle",
        world__walls__min_xy_m=[-2, -1],
        world__walls__max_xy_m=[2, 1],
        world__start_distance_m=[0.0, 0.8],
        control__base_turn_probability=1e-9,
    )
    rec = engine.record_run(cfg, 2, 0, 0, every_n_steps=1)
    xy = rec.robots_xy
    assert xy[..., 0].min() >= -2 + 0.176 - 1e-9 and xy[..., 0].max() <= 2 - 0.176 + 1e-9
    assert xy[..., 1].min() >= -1 + 0.176 - 1e-9 and xy[..., 1].max() <= 1 - 0.176 + 1e-9
    # Robots that never turn on their own still turn: every wall contact makes a random turn.
    turned = np.abs(np.diff(rec.robots_heading, axis=0)) > 1e-9
    assert turned.sum() > 10


def test_robot_contact_keeps_robots_apart():
    cfg = small(
        swarm__robot_contact=True,
        swarm__robots=10,
        world__start_distance_m=[0.0, 1.0],
        world__walls__kind="circle",
        world__walls__radius_m=1.5,
    )
    rec = engine.record_run(cfg, 4, 0, 0, every_n_steps=1)
    last = rec.robots_xy[-1]
    gaps = np.hypot(*(last[:, None, :] - last[None, :, :]).transpose(2, 0, 1))[np.triu_indices(10, 1)]
    assert gaps.min() > 2 * 0.176 * 0.8  # pairwise separation (a wall push can re-overlap a little)


def test_moving_nest_ends_its_line_and_duration_is_automatic():
    cfg = small(swarm__duration_s=None, nest__motion="line", nest__speed_fraction=0.5, nest__line_length_m=10.0)
    assert cfg.n_steps == round(10.0 / (0.5 * 0.605) / 0.025)
    res = engine.simulate(cfg, 1, 0, range(3))
    assert np.all(res.nest_end[:, 0] <= 10.0 + 1e-9) and np.all(res.nest_end[:, 0] > 8.0)


@pytest.mark.parametrize("engine_name", ["compiled", "plain"])
def test_rotate_turns_turn_in_place_at_the_turn_rate(engine_name):
    cfg = small(
        swarm__engine=engine_name,
        control__turn_mode="rotate",
        control__turn_rate_rad_s=1.5,
        world__walls__kind="circle",
        world__walls__radius_m=3.0,
    )
    rec = engine.record_run(cfg, 1, 0, 0, every_n_steps=1)
    dh = np.abs(np.diff(rec.robots_heading, axis=0))
    moved = np.hypot(*np.diff(rec.robots_xy, axis=0).transpose(2, 0, 1)) > 1e-12
    assert dh.max() <= 1.5 * 0.025 + 1e-9 and (dh > 1e-9).sum() > 50
    assert not np.any(moved & (dh > 1e-9))  # no driving while rotating


def test_bad_values_are_config_errors():
    with pytest.raises(ConfigError, match="swarm.robots"):
        swarm_config.load_config({"swarm": {"duration_s": 10, "robots": 0}})
    with pytest.raises(ConfigError, match="duration_s"):
        swarm_config.load_config({})
    with pytest.raises(ConfigError, match="exactly one of work_area_radius_m"):
        swarm_config.load_config(
            {"swarm": {"duration_s": 10}, "control": {"work_area_radius_m": 1, "threshold_level": 60}}
        )
    with pytest.raises(ConfigError, match="ambient"):
        swarm_config.load_config({"swarm": {"duration_s": 10}, "control": {"threshold_level": 40}})
    with pytest.raises(ConfigError, match="did you mean 'swarm'"):
        swarm_config.load_config({"swarms": {}})
    with pytest.raises(ConfigError, match="did you mean 'multiplier_M'"):
        swarm_config.load_config({"swarm": {"duration_s": 10}, "control": {"multiplier_m": 6}})


def test_plain_path_steps_every_robot_of_every_run_through_one_controller(monkeypatch):
    from robot_runtime.model.controller import ChemotaxisController

    made = []

    class Counting(ChemotaxisController):
        def __init__(self, *args, **kwargs):
            super().__init__(*args, **kwargs)
            made.append(self)

    monkeypatch.setattr(plain_engine, "ChemotaxisController", Counting)
    cfg = small(swarm__engine="plain", swarm__duration_s=5)
    engine.simulate(cfg, 1, 0, range(3))
    assert len(made) == 1 and made[0].n == 3 * cfg.swarm.robots and made[0].steps == cfg.n_steps


def test_swarm_and_single_robot_world_build_the_same_nest_path():
    # One function builds the path from the nest section: the swarm's sweep is the sim world's sweep.
    from robot_runtime.app import config as runtime_config
    from robot_runtime.app.robot import world_settings
    from robot_runtime.drivers.sim.world import SimWorld

    sets = [
        "nest.motion=sweep",
        "nest.speed_fraction=0.2",
        "nest.sweep_max_xy_m=[60, 40]",
        "control.work_area_radius_m=6",
        "run.duration_s=900",
    ]
    robot = runtime_config.load(runtime_config.DEFAULT_CONFIG, sets)
    data = runtime_config.apply_overrides(runtime_config.read_yaml(runtime_config.DEFAULT_CONFIG), sets)
    swarm = swarm_config.load_config(data)
    sim = SimWorld(world_settings(robot), np.random.default_rng(0))
    np.testing.assert_array_equal(swarm.nest_path().waypoints, sim.nest.path.waypoints)
    assert swarm.nest_path().length_m >= 0.2 * 0.605 * 900
    track = world.nest_track(swarm)
    np.testing.assert_allclose(track[0, :2], swarm.nest_path().waypoints[0])


@pytest.mark.parametrize("robots", [1, 3])
def test_a_recording_inside_a_block_shows_every_robot_where_it_is(robots):
    # Robots alone are stepped two at a time; with an odd count the last one steps alone, and a
    # frame taken inside a block (every 7 steps, a block is 40) must show it where it is then, as
    # stepping every robot together records it.
    cfg = small(swarm__robots=robots, swarm__duration_s=20)
    _, rec = kernel._run(cfg, 3, 0, [0], rec_every=7)
    _, together = kernel._run(cfg, 3, 0, [0], rec_every=7, step_major=True)
    np.testing.assert_array_equal(rec.robots_xy, together.robots_xy)
    np.testing.assert_array_equal(rec.robots_heading, together.robots_heading)
    assert np.ptp(rec.robots_xy[:, -1, 0]) > 0.1  # the last robot does move between frames
