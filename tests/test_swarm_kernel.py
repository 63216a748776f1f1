"""The compiled path against the plain controller path: same statistics, within their uncertainty.

The two paths share the rules but not their random streams (the kernel draws block means and turn
times in closed form), so they are compared in distribution: for each statistic the difference of
the means must lie within 4 standard errors of the difference (fixed seeds: the test is
deterministic; 4 SE keeps it from being fragile while a real bias, e.g. a wrong block mean, a wrong
gradient sign or turns at the wrong rate, moves the means by far more).
"""

from __future__ import annotations

from pathlib import Path

import numba as nb
import numpy as np
import pytest

from robot_runtime.core import geometry
from robot_runtime.model import chemotaxis_rules, nest, sound_model
from robot_runtime.swarm import config as swarm_config
from robot_runtime.swarm import engine, kernel, plain_engine, streams, world

REPS = 24


def both(data: dict) -> tuple[world.RunResults, world.RunResults]:
    cfgs = [
        swarm_config.load_config({**data, "swarm": {**data.get("swarm", {}), "engine": e}})
        for e in ("plain", "compiled")
    ]
    return tuple(engine.simulate(c, 42, 0, range(REPS)) for c in cfgs)


def assert_agree(a: np.ndarray, b: np.ndarray, what: str) -> None:
    se = np.sqrt(a.var(axis=0, ddof=1) / len(a) + b.var(axis=0, ddof=1) / len(b))
    diff = np.abs(a.mean(axis=0) - b.mean(axis=0))
    assert np.all(diff <= 4 * se + 1e-9), f"{what}: plain {a.mean(axis=0)} vs compiled {b.mean(axis=0)} (SE {se})"


def test_containment_statistic_agrees():
    # A small work area and 300 s: robots leave d_c often, so the chemotactic rules dominate.
    plain, fast = both(
        {"swarm": {"duration_s": 300, "distances_m": [1, 2, 3, 4, 6]}, "control": {"work_area_radius_m": 2.0}}
    )
    assert_agree(plain.within, fast.within, "robots within d_r")
    assert_agree(
        plain.mean_distance[:, -100:].mean(axis=1, keepdims=True),
        fast.mean_distance[:, -100:].mean(axis=1, keepdims=True),
        "mean distance",
    )
    # Chemotaxis is active: far fewer robots stray than in a plain random walk would.
    assert fast.within[:, -1].mean() > 8.0


def test_targets_found_with_a_wall_agree():
    plain, fast = both(
        {
            "swarm": {"duration_s": 200, "distances_m": [4], "targets": {"count": 40, "area": "circle", "radius_m": 4}},
            "control": {"multiplier_M": 1, "divisor_D": 1},
            "world": {"walls": {"kind": "circle", "radius_m": 4}},
        }
    )
    times = np.array([25.0, 50.0, 100.0, 200.0])
    count = [(r.found_time_s[:, :, None] <= times).sum(axis=1) for r in (plain, fast)]
    assert_agree(count[0].astype(float), count[1].astype(float), "targets found")
    assert 5 < count[1][:, -1].mean() < 40


def test_moving_nest_agrees():
    plain, fast = both(
        {
            "swarm": {"duration_s": None, "distances_m": [2, 3, 5, 8]},
            "control": {"work_area_radius_m": 3, "multiplier_M": 6},
            "nest": {"motion": "line", "speed_fraction": 0.25, "line_length_m": 30},
        }
    )
    assert_agree(plain.within, fast.within, "robots within d_r of a moving nest")


def test_robot_contact_in_a_crowded_arena_agrees():
    plain, fast = both(
        {
            "swarm": {"duration_s": 60, "robots": 6, "robot_contact": True, "distances_m": [0.5, 0.8, 1.1]},
            "world": {"start_distance_m": [0.0, 1.2], "walls": {"kind": "circle", "radius_m": 1.5}},
            "control": {"work_area_radius_m": 0.5},
        }
    )
    assert_agree(plain.within, fast.within, "robots within d_r with robot contact")
    assert_agree(
        plain.mean_distance.mean(axis=1, keepdims=True),
        fast.mean_distance.mean(axis=1, keepdims=True),
        "mean distance with robot contact",
    )


def test_rotate_turns_agree():
    plain, fast = both(
        {
            "swarm": {"duration_s": 300, "distances_m": [1, 2, 3, 4, 6]},
            "control": {"work_area_radius_m": 2.0, "turn_mode": "rotate", "turn_rate_rad_s": 1.5},
            "world": {"walls": {"kind": "rectangle", "min_xy_m": [-5, -5], "max_xy_m": [5, 5]}},
        }
    )
    assert_agree(plain.within, fast.within, "robots within d_r with rotate turns")


def test_a_quieter_nest_agrees():
    # nest.volume scales the source term in both paths: a half-volume nest holds the robots closer
    # (its level falls to A_th nearer the nest).
    data = {"swarm": {"duration_s": 300, "distances_m": [1, 2, 3, 4, 6]}, "control": {"work_area_radius_m": 3.0}}
    plain, fast = both({**data, "nest": {"volume": 0.5}})
    assert_agree(plain.within, fast.within, "robots within d_r of a half-volume nest")
    _, loud = both(data)
    assert fast.within[:, 1].mean() > loud.within[:, 1].mean() + 1.0


@pytest.mark.parametrize("engine_name", ["plain", "compiled"])
def test_both_paths_honour_the_configured_turn_angle(engine_name):
    # Normal(90 deg, 0 deg): every turn is exactly a quarter turn to the left.
    cfg = swarm_config.load_config(
        {
            "swarm": {"duration_s": 120, "engine": engine_name},
            "control": {"turn_angle_mean_deg": 90, "turn_angle_std_deg": 0},
        }
    )
    rec = engine.record_run(cfg, 3, 0, 0, every_n_steps=1)
    dh = np.angle(np.exp(1j * np.diff(rec.robots_heading, axis=0)))
    turned = np.abs(dh) > 1e-9
    assert turned.sum() > 50
    np.testing.assert_allclose(dh[turned], np.pi / 2, atol=1e-9)


def test_kernel_compiles_the_shared_rules_themselves():
    # The compiled functions are built from the rule module's own code objects.
    for name in ("block_decision", "turn_angle", "wrap_angle", "rotation_step"):
        assert getattr(kernel, name).py_func.__code__ is getattr(chemotaxis_rules, name).__code__
    assert chemotaxis_rules.wrap_angle is geometry.wrap_angle
    g, p = kernel.block_decision(100.0, 101.0, 120.0, 0.0025, 10.0, 1000.0)
    assert (g, p) == chemotaxis_rules.block_decision(100.0, 101.0, 120.0, 0.0025, 10.0, 1000.0)
    for name in ("attenuation", "level_from_attenuation", "mean_level"):
        assert getattr(kernel, name).py_func.__code__ is getattr(sound_model, name).__code__
    assert kernel.in_front.py_func.__code__ is nest.in_front.__code__
    model = sound_model.SoundModel(A0=120.0, alpha_per_m=0.2, Ae=40.0)
    for d, volume in ((0.0, 1.0), (3.7, 1.0), (12.5, 0.3)):
        assert kernel.mean_level(d, model.A0, model.alpha_per_m, model.Ae, volume) == pytest.approx(
            float(model.level(d, volume)), rel=1e-15
        )


@nb.njit
def _geometric_draws(seed, p, n):
    out = np.empty(n, np.int64)
    s = np.uint64(seed)
    for k in range(n):
        out[k], s = streams.geometric(s, p)
    return out


@pytest.mark.parametrize("p", [0.0025, 0.025, 0.5])
def test_geometric_turn_times_have_the_bernoulli_rate(p):
    draws = _geometric_draws(12345, p, 20000)
    assert draws.min() >= 1
    assert abs(draws.mean() - 1 / p) < 4 * np.sqrt((1 - p) / p**2 / len(draws))


def test_kernel_cache_is_stamped_with_exactly_the_files_compiled_into_the_kernel():
    # Numba stamps a cache with the function's own file; an edit of the rules must invalidate the kernel.
    import hashlib

    from numba.core import caching
    from numba.core.registry import CPUDispatcher

    from robot_runtime.model import motion, walls
    from robot_runtime.swarm import kernel_cache

    assert kernel_cache.CACHE and kernel.CACHE is kernel_cache.CACHE
    compiled_from = {
        Path(f.py_func.__code__.co_filename).resolve()
        for m in (kernel, streams)
        for f in vars(m).values()
        if isinstance(f, CPUDispatcher)
    }
    assert compiled_from == set(kernel_cache.SOURCES)
    for module in (geometry, chemotaxis_rules, walls, sound_model, nest, motion, kernel, streams):
        assert Path(module.__file__).resolve() in kernel_cache.SOURCES
    # The world and the plain engine are not compiled into the kernel: a comment edit there must not
    # recompile it.
    assert Path(world.__file__).resolve() not in kernel_cache.SOURCES
    assert Path(plain_engine.__file__).resolve() not in kernel_cache.SOURCES
    with pytest.raises(ValueError, match="not in kernel_cache.SOURCES"):
        kernel_cache.compile_shared(world, ["nest_track"])
    impl = getattr(caching, "CacheImpl", None) or caching._CacheImpl
    ours = [c for c in impl._locator_classes if c.__name__.startswith("RobotRuntime")]
    locator = next(filter(None, (c.from_function(kernel._run_one.py_func, kernel.__file__) for c in ours)))
    digest = hashlib.sha256(b"".join(p.read_bytes() for p in kernel_cache.SOURCES)).hexdigest()
    assert digest in locator.get_source_stamp()
    assert all(c.from_function(np.mean, np.__file__) is None for c in ours)  # other files untouched
    assert all(c.from_function(world.nest_track, world.__file__) is None for c in ours)


def test_the_world_and_the_engine_do_not_import_the_kernel():
    # The engine dispatches to the kernel only when asked; the world and the plain engine never
    # import it, so the plain path compiles nothing.
    import subprocess
    import sys

    code = (
        "import sys, robot_runtime.swarm.engine, robot_runtime.swarm.plain_engine, robot_runtime.swarm.world; "
        "print('robot_runtime.swarm.kernel' in sys.modules, 'numba' in sys.modules)"
    )
    out = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        check=True,
        cwd=Path(kernel.__file__).resolve().parents[2],
    )
    assert out.stdout.split() == ["False", "False"]
