"""Motion realism (``robot.motion``): noise and acceleration limits in the one motion model.

Zero noise and no limits must leave every simulator's numbers as they were: each test of that
kind runs the same configuration with the keys absent and with the keys present but zero (the
plain code path) and requires identical results. With realism on, the compiled kernel and the
plain path must agree in distribution, the single-robot world and the plain path step for step,
and the kernel's target-check skipping must stay exact.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from robot_runtime.app import config as runtime_config
from robot_runtime.core.errors import ConfigError
from robot_runtime.model import motion
from robot_runtime.swarm import config as swarm_config
from robot_runtime.swarm import engine, kernel, world

ZERO_MOTION = {
    "heading_noise_rad_per_sqrt_s": 0.0,
    "speed_noise_rel": 0.0,
    "max_linear_accel_m_s2": None,
    "max_angular_accel_rad_s2": None,
}
NOISY = {"heading_noise_rad_per_sqrt_s": 0.3, "speed_noise_rel": 0.2, "max_linear_accel_m_s2": 0.8}


def swarm(motion_keys: dict | None = None, **sections) -> swarm_config.SwarmConfig:
    data = {
        "swarm": {
            "duration_s": 60,
            "distances_m": [2, 4, 8],
            "targets": {"count": 60, "area": "circle", "radius_m": 5},
        },
        "control": {"work_area_radius_m": 3},
    }
    for name, section in sections.items():
        data[name] = {**data.get(name, {}), **section}
    if motion_keys is not None:
        data["robot"] = {**data.get("robot", {}), "motion": motion_keys}
    return swarm_config.load_config(data)


def assert_same(a: world.RunResults, b: world.RunResults) -> None:
    for f in ("within", "found_time_s", "mean_distance", "nest_end"):
        np.testing.assert_array_equal(getattr(a, f), getattr(b, f))


def test_an_infinite_limit_gives_the_target_exactly_and_a_finite_one_bounds_the_change():
    current = np.array([0.0, 0.3, 0.605, -1.0])
    target = np.array([0.605, 0.1 + 0.2, 0.0, 2.5])
    np.testing.assert_array_equal(motion.limit_change(current, target, math.inf), target)
    limited = motion.limit_change(current, target, 0.025)
    np.testing.assert_allclose(limited, [0.025, 0.3, 0.58, -0.975])
    assert motion.limit_change(0.6, 0.61, 0.025) == 0.61  # within reach: the target itself


def test_no_noise_leaves_speed_and_heading_exactly():
    speed = np.array([0.0, 0.605, 0.1])
    z = np.array([1.3, -2.0, 0.7])
    noisy, kick = motion.perturb(speed, 0.025, 0.0, 0.0, z, z)
    np.testing.assert_array_equal(noisy, speed)
    np.testing.assert_array_equal(kick, 0.0)


def test_heading_diffuses_with_the_configured_variance_per_second_and_only_while_driving():
    rng = np.random.default_rng(4)
    s, dt, steps, n = 0.3, 0.025, 40, 20000
    z = rng.standard_normal((steps, n))
    kicks = np.array([motion.perturb(0.605, dt, s, 0.0, z[k], 0.0)[1] for k in range(steps)])
    # One second of driving: variance s^2 (the standard error of a variance of 20000 draws is 1 %).
    assert kicks.sum(axis=0).var() == pytest.approx(s * s, rel=0.04)
    assert np.all(motion.perturb(0.0, dt, s, 0.0, z[0], 0.0)[1] == 0.0)


def test_speed_noise_is_relative_and_clipped_so_a_step_is_at_most_twice_as_long():
    z = np.array([-50.0, -1.0, 0.0, 1.0, 50.0])
    speed, _ = motion.perturb(0.5, 0.025, 0.0, 0.3, 0.0, z)
    np.testing.assert_allclose(speed, [0.0, 0.35, 0.5, 0.65, 1.0])


def test_realize_holds_the_limited_command_and_adds_noise_on_top():
    v, w, kick, held_v, held_w = motion.realize(0.605, 0.0, 0.0, 1.0, 0.025, 0.0, 0.1, 1.0, 2.0, 0.0, 1.0)
    assert (held_v, held_w) == pytest.approx((0.025, 0.95))
    assert v == pytest.approx(0.025 * 1.1) and w == held_w and kick == 0.0


def test_motion_keys_are_validated_with_the_key_named():
    cfg = swarm({"heading_noise_rad_per_sqrt_s": 0.2, "max_linear_accel_m_s2": 1.0})
    assert cfg.robot.motion.numbers() == (0.2, 0.0, 1.0, math.inf) and cfg.robot.motion.active
    assert not swarm(ZERO_MOTION).robot.motion.active
    with pytest.raises(ConfigError, match="robot.motion.speed_noise_rel"):
        swarm({"speed_noise_rel": 0.5})
    with pytest.raises(ConfigError, match="robot.motion.heading_noise_rad_per_sqrt_s"):
        swarm({"heading_noise_rad_per_sqrt_s": -0.1})
    with pytest.raises(ConfigError, match="did you mean 'heading_noise_rad_per_sqrt_s'"):
        swarm({"heading_noise_rad_per_sqrt": 0.1})
    with pytest.raises(ConfigError, match="needs control.turn_mode 'rotate'"):
        swarm({"max_angular_accel_rad_s2": 2.0})
    assert swarm({"max_angular_accel_rad_s2": 2.0}, control={"turn_mode": "rotate"}).robot.motion.active
    runtime = runtime_config.load(runtime_config.DEFAULT_CONFIG, ["robot.motion.speed_noise_rel=0.1"])
    assert runtime.robot.motion.speed_noise_rel == 0.1


@pytest.mark.parametrize("engine_name", ["compiled", "plain"])
@pytest.mark.parametrize(
    "sections", [{}, {"control": {"turn_mode": "rotate"}}, {"world": {"walls": {"kind": "circle", "radius_m": 4}}}]
)
def test_zero_noise_and_no_limits_give_todays_numbers_bit_for_bit(engine_name, sections):
    sections = {**sections, "swarm": {"engine": engine_name}}
    before = engine.simulate(swarm(None, **sections), 5, 0, range(3))
    after = engine.simulate(swarm(ZERO_MOTION, **sections), 5, 0, range(3))
    assert_same(before, after)
    assert np.isfinite(before.found_time_s).sum() > 10
    # And the realism path is really another path: the same runs with noise differ.
    noisy = engine.simulate(swarm(NOISY, **sections), 5, 0, range(3))
    assert not np.array_equal(noisy.mean_distance, before.mean_distance)


def test_realism_leaves_the_start_and_the_targets_of_a_run_unchanged():
    a = world.initial_state(swarm(None), 3, 0, range(2))
    b = world.initial_state(swarm(NOISY), 3, 0, range(2))
    for f in ("x", "y", "heading", "targets"):
        np.testing.assert_array_equal(getattr(a, f), getattr(b, f))


@pytest.mark.parametrize("sections", [{}, {"control": {"turn_mode": "rotate"}}])
def test_skipping_target_checks_stays_exact_with_noise(sections):
    cfg = swarm(NOISY, swarm={"targets": {"count": 200, "area": "circle", "radius_m": 5}}, **sections)
    a, _ = kernel._run(cfg, 9, 0, range(6))
    b, _ = kernel._run(cfg, 9, 0, range(6), no_skip=True)
    assert_same(a, b)
    assert np.isfinite(a.found_time_s).sum() > 50


@pytest.mark.parametrize("engine_name", ["compiled", "plain"])
def test_both_paths_diffuse_the_heading_at_the_configured_rate(engine_name):
    # Almost no turns (P_b = 1e-9, no chemotaxis): the heading changes only by diffusion.
    cfg = swarm(
        {"heading_noise_rad_per_sqrt_s": 0.25},
        swarm={"duration_s": 200, "engine": engine_name, "robots": 10, "targets": {"count": 0}},
        control={"base_turn_probability": 1e-9, "multiplier_M": 1, "divisor_D": 1},
    )
    rec = engine.record_run(cfg, 2, 0, 0, every_n_steps=40)
    increments = np.diff(rec.robots_heading, axis=0).ravel()  # one second each
    assert increments.var() == pytest.approx(0.25**2, rel=0.12)
    assert abs(increments.mean()) < 0.03


REPS = 24


def assert_agree(a: np.ndarray, b: np.ndarray, what: str) -> None:
    se = np.sqrt(a.var(axis=0, ddof=1) / len(a) + b.var(axis=0, ddof=1) / len(b))
    diff = np.abs(a.mean(axis=0) - b.mean(axis=0))
    assert np.all(diff <= 4 * se + 1e-9), f"{what}: plain {a.mean(axis=0)} vs compiled {b.mean(axis=0)} (SE {se})"


@pytest.mark.parametrize(
    "motion_keys, control",
    [
        (NOISY, {}),
        (
            {"heading_noise_rad_per_sqrt_s": 0.3, "max_linear_accel_m_s2": 1.0, "max_angular_accel_rad_s2": 2.0},
            {"turn_mode": "rotate"},
        ),
    ],
)
def test_the_kernel_and_the_plain_path_agree_with_realism_on(motion_keys, control):
    results = [
        engine.simulate(
            swarm(
                motion_keys,
                swarm={"duration_s": 150, "engine": e, "distances_m": [2, 4, 8]},
                control={"work_area_radius_m": 2.0, **control},
            ),
            42,
            0,
            range(REPS),
        )
        for e in ("plain", "compiled")
    ]
    plain, fast = results
    assert_agree(plain.within, fast.within, "robots within d_r")
    found = [np.isfinite(r.found_time_s).sum(axis=1).astype(float) for r in results]
    assert_agree(found[0], found[1], "targets found")
