"""Physical consistency across configuration keys, checked when a configuration is loaded.

Each key can be valid on its own while the combination is impossible: instant turns on a real
base or with an angular acceleration limit, a threshold louder than
the nest at its own speaker (every robot would count as outside, d_c negative), a rectangle whose
lower-left corner lies above its upper-right one (a bump on every step), robots that would start
outside their wall, a stale-sample limit shorter than one control step, a control period longer
than the whole run (zero steps) or a block mean longer than the run (the filtered level never
appears). ``check_runtime`` (with ``check_sections``) and ``check_duration`` raise one
``ConfigError`` naming the key, the values and what would work; the runtime loader and the swarm
loader call them, so both refuse the same settings alike. Every check across the runtime's
sections is here; a section's own dataclass checks only its own keys (``validate``).
"""

from __future__ import annotations

import math

from robot_runtime.core.errors import ConfigError


def check_runtime(cfg, source: str | None) -> None:
    """A ``RuntimeConfig`` (every file is read as one first): its turn mode against its base, then
    ``check_sections``."""
    if cfg.control.turn_mode == "instant" and cfg.backends.base.name != "sim":
        raise ConfigError(
            "turn_mode 'instant' is only possible in simulation; a real base must use 'rotate'",
            source=source,
            key="control.turn_mode",
        )
    check_sections(cfg, source)


def check_sections(cfg, source: str | None) -> None:
    """Turn mode against motion limits, threshold against the sound model's range, the wall and
    start geometry, the nest's sweep area, the stale-sample limit against the control period.

    ``cfg`` is any ``RobotSections`` (a runtime or a swarm configuration).
    """
    _check_turn_limits(cfg, source)
    _check_threshold(cfg, source)
    _check_walls(cfg, source)
    _check_sweep(cfg, source)
    _check_stale(cfg, source)


def _check_turn_limits(cfg, source: str | None) -> None:
    # An instant turn takes no time, so it has no angular acceleration to limit.
    if cfg.robot.motion.max_angular_accel_rad_s2 is not None and cfg.control.turn_mode != "rotate":
        raise ConfigError(
            "an angular acceleration limit needs control.turn_mode 'rotate' (an instant turn takes no time)",
            source=source,
            key="robot.motion.max_angular_accel_rad_s2",
        )


def _check_threshold(cfg, source: str | None) -> None:
    m = cfg.sound_model
    loudest = m.A0 + m.Ae  # A(0): at the speaker, full volume
    level = cfg.control.threshold_level
    if level is not None:
        if level <= m.Ae:
            raise ConfigError(
                f"{level!r} is at or below the ambient level Ae = {m.Ae}: the robot could never "
                "be inside the work area",
                source=source,
                key="control.threshold_level",
            )
        if level >= loudest:
            dc = float(m.distance(level))
            raise ConfigError(
                f"{level!r} is at or above A(0) = A0 + Ae = {loudest:.2f}, the loudest level the "
                f"sound model gives (at the speaker), so d_c would be {dc:.2f} m and the robot "
                f"would count as outside everywhere; give a level between Ae = {m.Ae:g} and "
                f"{loudest:.2f}",
                source=source,
                key="control.threshold_level",
            )
        return
    dc = cfg.control.work_area_radius_m
    if not m.threshold(dc) > m.Ae:  # exp(-alpha d) underflows: the edge is indistinguishable from ambient
        raise ConfigError(
            f"{dc!r} m is so far from the nest that A(d_c) equals the ambient level "
            f"Ae = {m.Ae:g} (alpha_per_m = {m.alpha_per_m:g}): no gradient is left there",
            source=source,
            key="control.work_area_radius_m",
        )


def _check_walls(cfg, source: str | None) -> None:
    walls = cfg.world.walls
    body = cfg.robot.radius_m
    nx, ny = cfg.nest.start_xy_m
    if walls.kind == "rectangle":
        (x0, y0), (x1, y1) = walls.min_xy_m, walls.max_xy_m
        if not (x1 - x0 > 2 * body and y1 - y0 > 2 * body):
            raise ConfigError(
                f"min_xy_m {list(walls.min_xy_m)} and max_xy_m {list(walls.max_xy_m)} must be the "
                f"lower-left and upper-right corners, more than a robot ({2 * body:g} m) apart on "
                "both axes",
                source=source,
                key="world.walls",
            )
        if not (x0 < nx < x1 and y0 < ny < y1):
            raise ConfigError(
                f"the nest starts at {list(cfg.nest.start_xy_m)}, outside the rectangle "
                f"{list(walls.min_xy_m)} .. {list(walls.max_xy_m)}",
                source=source,
                key="nest.start_xy_m",
            )
        farthest = max(math.hypot(cx - nx, cy - ny) for cx in (x0, x1) for cy in (y0, y1))
    elif walls.kind == "circle":
        cx, cy = walls.center_xy_m
        if not walls.radius_m > body:
            raise ConfigError(
                f"radius_m {walls.radius_m:g} is not larger than a robot's body radius ({body:g} m)",
                source=source,
                key="world.walls.radius_m",
            )
        off = math.hypot(nx - cx, ny - cy)
        if off >= walls.radius_m:
            raise ConfigError(
                f"the nest starts at {list(cfg.nest.start_xy_m)}, outside the circle of radius "
                f"{walls.radius_m:g} m around {list(walls.center_xy_m)}",
                source=source,
                key="nest.start_xy_m",
            )
        farthest = off + walls.radius_m
    else:
        return
    lo = cfg.world.start_distance_m[0]
    if lo >= farthest:
        raise ConfigError(
            f"robots start at least {lo:g} m from the nest, but no point inside the "
            f"{walls.kind} wall is farther than {farthest:.2f} m from it: they would all start "
            "outside the wall",
            source=source,
            key="world.start_distance_m",
        )


def _check_sweep(cfg, source: str | None) -> None:
    nest = cfg.nest
    if nest.motion != "sweep":
        return
    (x0, y0), (x1, y1) = nest.sweep_min_xy_m, nest.sweep_max_xy_m
    if not (x1 > x0 and y1 > y0):
        raise ConfigError(
            f"sweep_min_xy_m {list(nest.sweep_min_xy_m)} must be below and left of "
            f"sweep_max_xy_m {list(nest.sweep_max_xy_m)}",
            source=source,
            key="nest",
        )


def _check_stale(cfg, source: str | None) -> None:
    c = cfg.control
    if c.stale_sample_s < c.dt_s:
        raise ConfigError(
            f"{c.stale_sample_s:g} s is shorter than one control step ({c.dt_s:g} s): a microphone "
            "delivers about one sample per step, so a real robot would find every sample stale and "
            "never move",
            source=source,
            key="control.stale_sample_s",
        )


def check_duration(duration_s: float, control, source: str | None, key: str, *, blocks: bool = True) -> None:
    """A run of ``duration_s`` must hold at least one control step and, for an explorer (``blocks``),
    one block mean of ``control.block_size`` samples."""
    dt = control.dt_s
    if duration_s < dt:
        raise ConfigError(
            f"{duration_s:g} s is shorter than one control step (1 / control.rate_hz = {dt:g} s): "
            "the run would have no step at all",
            source=source,
            key=key,
        )
    block_s = control.block_size * dt
    if blocks and duration_s < block_s - 1e-9 * block_s:
        raise ConfigError(
            f"{duration_s:g} s is shorter than one block mean (control.block_size x dt = "
            f"{block_s:g} s): the filtered level would never be computed",
            source=source,
            key=key,
        )
