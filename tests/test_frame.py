"""The one declared frame of a run's poses (``app.frame``) and what a summary says when the nest is unknown."""

from __future__ import annotations

import math

from robot_runtime.app.frame import ODOMETRY, WORLD, base_frame
from robot_runtime.app.observers import UNKNOWN, RunStats
from robot_runtime.app.records import RunInfo, StepRecord
from robot_runtime.core.geometry import Pose


def test_frame_cases_in_order():
    start = Pose(1.0, -2.0, math.pi / 2)
    assert base_frame(True, start, start, (0, 0), True).origin is None  # a simulated base is the world
    sim = base_frame(False, start, None, (0, 0), True)
    assert sim.name == WORLD and sim.origin == start and sim.nest_xy_m is None  # the world knows its nest
    op = base_frame(False, None, start, (0.5, 0.5), True)
    assert op.name == WORLD and op.nest_xy_m == (0.5, 0.5)
    assert base_frame(False, None, start, (0.5, 0.5), False).nest_xy_m is None  # a moving nest: its own log
    unknown = base_frame(False, None, None, (0, 0), True)
    assert unknown.name == ODOMETRY and not unknown.world_known and "unknown" in unknown.describe()["note"]
    # Odometry 1 m straight ahead from a start facing +y is 1 m up in the world.
    p = op.to_world(Pose(1.0, 0.0, 0.0))
    assert math.isclose(p.x_m, 1.0, abs_tol=1e-12) and math.isclose(p.y_m, -1.0)
    assert math.isclose(p.heading_rad, math.pi / 2)


def _stats(frame, nest_xy):
    stats = RunStats()
    stats.on_start(RunInfo("e", "explorer", 0.025, 180.0, 0.5, frame=frame.describe()))
    for k in range(4):
        stats.on_step(
            StepRecord(
                k,
                k * 0.025,
                3.0 + k,
                4.0,
                0.0,
                math.nan,
                math.nan,
                0,
                0.0,
                "forward",
                nest_x_m=nest_xy[0],
                nest_y_m=nest_xy[1],
            )
        )
    return stats.summary()


def test_summary_says_unknown_without_a_nest_position():
    s = _stats(base_frame(False, None, None, (0, 0), True), (math.nan, math.nan))
    assert s["frame"] == ODOMETRY and s["mean_distance_m"] == UNKNOWN and s["max_distance_m"] == UNKNOWN
    assert "no start pose" in s["distance_note"]
    s = _stats(base_frame(False, None, Pose(3, 4, 0), (0, 0), True), (0.0, 0.0))
    assert s["frame"] == WORLD and math.isclose(s["mean_distance_m"], sum(math.hypot(3 + k, 4) for k in range(4)) / 4)
