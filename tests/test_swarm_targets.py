"""Target placement (``swarm.targets.placement``) and the sweep geometry keys of the moving nest."""

from __future__ import annotations

import textwrap

import numpy as np
import pytest

from robot_runtime.core.errors import ConfigError
from robot_runtime.model.nest import nest_path
from robot_runtime.swarm import config as swarm_config
from robot_runtime.swarm import engine, world
from tests.support import run_cli


def cfg_with(targets: dict, **sections) -> swarm_config.SwarmConfig:
    return swarm_config.load_config({"swarm": {"duration_s": 30, "targets": targets}, **sections})


def radii(cfg, reps=4) -> np.ndarray:
    t = world.initial_state(cfg, 1, 0, range(reps)).targets
    return np.hypot(t[..., 0] - 1.0, t[..., 1] + 2.0).ravel() / cfg.swarm.targets.radius_m


def test_uniform_area_and_uniform_radius_have_their_radial_laws():
    disc = {"count": 2000, "area": "circle", "center_xy_m": [1.0, -2.0], "radius_m": 10.0}
    area = radii(cfg_with(disc))
    radial = radii(cfg_with({**disc, "placement": "uniform-radius"}))
    assert area.max() <= 1.0 and radial.max() <= 1.0
    # Area-uniform: P(r < R q) = q^2, mean r / R = 2/3; radius-uniform: P = q, mean 1/2.
    assert np.mean(area < 0.5) == pytest.approx(0.25, abs=0.015)
    assert np.mean(radial < 0.5) == pytest.approx(0.5, abs=0.015)
    assert area.mean() == pytest.approx(2 / 3, abs=0.01) and radial.mean() == pytest.approx(0.5, abs=0.01)


@pytest.mark.parametrize("p", [0.5, 0.9, 1.0, 2.0])
def test_radial_power_follows_its_law_and_meets_the_named_laws_at_its_ends(p):
    disc = {"count": 3000, "area": "circle", "center_xy_m": [1.0, -2.0], "radius_m": 10.0}
    r = np.sort(radii(cfg_with({**disc, "placement": "radial-power", "radius_exponent": p})))
    # r = R u^p: P(r < R q) = q^(1/p). Kolmogorov-Smirnov distance against that law (12000 draws: 0.02 is
    # far beyond sampling noise, and the neighbouring exponents of the parametrisation are 0.05 to 0.25 away).
    cdf = np.arange(1, r.size + 1) / r.size
    assert np.max(np.abs(cdf - r ** (1.0 / p))) < 0.02
    if p == 1.0:  # the same draws as uniform-radius, to the bit
        np.testing.assert_array_equal(r, np.sort(radii(cfg_with({**disc, "placement": "uniform-radius"}))))


def test_the_default_placement_is_uniform_area_to_the_bit():
    disc = {"count": 50, "area": "circle", "radius_m": 14.0}
    a = world.initial_state(cfg_with(disc), 7, 2, range(3)).targets
    b = world.initial_state(cfg_with({**disc, "placement": "uniform-area"}), 7, 2, range(3)).targets
    np.testing.assert_array_equal(a, b)


def test_fixed_positions_are_the_same_in_every_run_and_set_the_count():
    positions = [[1.0, 2.0], [-3.0, 0.5], [0.0, -4.0]]
    cfg = cfg_with({"placement": "fixed", "positions_xy_m": positions})
    assert cfg.swarm.targets.count == 3
    t = world.initial_state(cfg, 1, 0, range(4)).targets
    np.testing.assert_array_equal(t, np.broadcast_to(positions, (4, 3, 2)))
    res = engine.simulate(cfg, 1, 0, range(2))
    assert res.found_time_s.shape == (2, 3)


def test_fixed_positions_from_a_file_next_to_the_config(tmp_path):
    (tmp_path / "arena").mkdir()
    (tmp_path / "arena" / "targets.yaml").write_text("- [0.5, 0.5]\n- [1.0, -1.0]\n")
    path = tmp_path / "swarm.yaml"
    path.write_text(
        textwrap.dedent("""\
        swarm:
          duration_s: 30
          targets: {placement: fixed, positions_file: arena/targets.yaml}
        """)
    )
    cfg, _ = swarm_config.load_file(path, [])
    assert cfg.swarm.targets.positions_xy_m == ((0.5, 0.5), (1.0, -1.0)) and cfg.swarm.targets.count == 2


@pytest.mark.parametrize(
    "targets, message",
    [
        ({"placement": "uniform-radius", "area": "rectangle"}, "needs area 'circle'"),
        ({"placement": "fixed"}, "needs positions_xy_m or positions_file"),
        ({"positions_xy_m": [[1.0, 2.0]]}, "need placement 'fixed'"),
        ({"placement": "fixed", "positions_xy_m": [[1.0, 2.0]], "count": 5}, "differs from the 1 fixed positions"),
        ({"placement": "fixed", "positions_xy_m": [[1.0, 2.0, 3.0]]}, r"positions_xy_m\[0\]"),
        ({"placement": "uniform-raduis"}, "did you mean 'uniform-radius'"),
        ({"placement": "radial-power"}, "needs radius_exponent"),
        ({"placement": "radial-power", "radius_exponent": 0.9, "area": "rectangle"}, "'radial-power' needs area"),
        ({"radius_exponent": 0.9}, "radius_exponent needs placement 'radial-power'"),
        ({"placement": "radial-power", "radius_exponent": 0}, "radius_exponent"),
    ],
)
def test_bad_placements_are_one_line_config_errors(targets, message):
    with pytest.raises(ConfigError, match=message) as err:
        cfg_with(targets)
    assert "\n" not in str(err.value)


def test_a_bad_positions_file_exits_2_naming_the_file(tmp_path):
    (tmp_path / "targets.yaml").write_text("- [0.5, zero]\n")
    cfg = tmp_path / "swarm.yaml"
    cfg.write_text("swarm: {duration_s: 10, targets: {placement: fixed, positions_file: targets.yaml}}\n")
    res = run_cli("swarm", "--config", str(cfg), "--reps", "2")
    assert res.returncode == 2 and "targets.yaml" in res.stderr and "Traceback" not in res.stderr
    cfg.write_text("swarm: {duration_s: 10, targets: {placement: fixed, positions_file: missing.yaml}}\n")
    res = run_cli("swarm", "--config", str(cfg), "--reps", "2")
    assert res.returncode == 2 and "not found" in res.stderr


def test_sweep_lane_spacing_and_inset_move_the_lanes():
    base = {
        "swarm": {"duration_s": 100},
        "control": {"work_area_radius_m": 12},
        "nest": {"motion": "sweep", "speed_fraction": 0.25, "sweep_min_xy_m": [0, 0], "sweep_max_xy_m": [100, 100]},
    }

    def lanes(**nest) -> list[float]:
        cfg = swarm_config.load_config({**base, "nest": {**base["nest"], **nest}})
        path = nest_path(cfg.nest, cfg.work_area_radius_m, cfg.robot.speed_m_s, 3000.0)
        first_pass = path.waypoints[: np.argmax(np.diff(path.waypoints[:, 0]) < 0) + 1]
        return sorted(set(np.round(first_pass[:, 0], 6)))

    assert lanes() == [12.0, 36.0, 60.0, 84.0]  # the defaults: 2 d_c apart, inset d_c
    assert lanes(sweep_lane_spacing_m=18.0) == [12.0, 30.0, 48.0, 66.0, 84.0]
    assert lanes(sweep_inset_m=20.0) == [20.0, 44.0, 68.0]
    with pytest.raises(ConfigError, match="nest.sweep_lane_spacing_m"):
        cfg_with({}, nest={"sweep_lane_spacing_m": 0})
