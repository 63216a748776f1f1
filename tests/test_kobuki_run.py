"""``robot-runtime run`` with the Kobuki backend on the emulator's pty and the simulated microphone.

The whole hardware path except audio: YAML config -> registry -> KobukiBase over pyserial ->
emulator firmware; the emulator's odometry, placed at the simulated world's start pose, feeds
the simulated sound field (``robot_runtime.app.robot.explorer_pose``), and the chemotaxis loop runs in real time.
"""

from __future__ import annotations

import csv
import json
import math

from robot_runtime.app import config as config_mod
from robot_runtime.app.robot import make_context
from robot_runtime.core.clock import SimClock
from robot_runtime.drivers.roles import Pose
from tests.support import EMULATOR_CONFIG, run_cli

DURATION_S = 5.0


def _world_pose(start: Pose, x: float, y: float, h: float) -> Pose:
    c, s = math.cos(start.heading_rad), math.sin(start.heading_rad)
    return Pose(start.x_m + c * x - s * y, start.y_m + s * x + c * y, start.heading_rad + h)


def test_chemotaxis_run_on_the_emulator(kobuki_emulator, tmp_path):
    emu = kobuki_emulator(seed=1)
    link = emu.port
    log = tmp_path / "run.csv"
    res = run_cli(
        "run",
        "--config",
        EMULATOR_CONFIG,
        "--set",
        f"backends.base.port={link}",
        "--duration",
        DURATION_S,
        "--seed",
        "4",
        "--log",
        log,
        "--json",
        timeout=90,
    )
    assert res.returncode == 0, res.stderr
    # The loop closed the base: the emulator's wheels were left at zero.
    assert emu.wait_until(lambda: emu.command == (0, 0), 1.0)
    truth = emu.pose()
    controls = emu.commands["base_control"]
    summary = json.loads(res.stdout)
    assert summary["stop_reason"] == "duration" and not summary["interrupted"]
    assert summary["steps"] >= 0.8 * DURATION_S * 40
    assert summary["base"]["link_up"] == 1 and summary["base"]["frames"] >= 0.8 * DURATION_S * 50
    assert summary["base"]["firmware_major"] == 1
    assert controls >= 0.8 * DURATION_S * 50  # lockstep with the 50 Hz feedback
    rows = list(csv.DictReader(log.open()))
    last = rows[-1]
    ox, oy, oh = float(last["odom_x_m"]), float(last["odom_y_m"]), float(last["odom_heading_rad"])
    # The loop saw the emulator's motion through odometry, and it moved at the configured speed.
    assert math.hypot(truth[0], truth[1]) > 1.0
    assert math.hypot(ox - truth[0], oy - truth[1]) < 0.05
    assert abs(math.remainder(oh - truth[2], 2 * math.pi)) < math.radians(2)

    # One frame, declared: the log's pose is the odometry placed at the simulated world's start pose,
    # which is where the sound field hears the explorer (OdometryInWorld), to 1 mm at every step.
    cfg = config_mod.load(EMULATOR_CONFIG, [f"backends.base.port={link}", "run.seed=4"])
    start = make_context(cfg, SimClock()).world.start_pose
    meta = json.loads(log.with_suffix(".meta.json").read_text())
    assert meta["frame"]["name"] == "world" and meta["frame"]["source"] == "simulated start pose + odometry"
    assert meta["frame"]["odometry_origin"][:2] == [start.x_m, start.y_m]
    for r in rows:
        field = _world_pose(start, float(r["odom_x_m"]), float(r["odom_y_m"]), float(r["odom_heading_rad"]))
        assert math.hypot(float(r["x_m"]) - field.x_m, float(r["y_m"]) - field.y_m) < 1e-3
        assert abs(math.remainder(float(r["heading_rad"]) - field.heading_rad, 2 * math.pi)) < 1e-3
        assert float(r["utc_s"]) > 1.7e9  # the wall clock logs each step's absolute time
    nx, ny = cfg.nest.start_xy_m
    model = cfg.sound_model

    # The summary's distances are the log's own.
    distances = [
        math.hypot(float(r["x_m"]) - float(r["nest_x_m"]), float(r["y_m"]) - float(r["nest_y_m"])) for r in rows
    ]
    assert summary["frame"] == "world"
    assert math.isclose(summary["mean_distance_m"], sum(distances) / len(distances), rel_tol=1e-9)
    assert math.isclose(summary["max_distance_m"], max(distances), rel_tol=1e-9)

    def residual(x_col, y_col) -> float:
        errs = []
        for r in rows:
            if r["sample"] in ("", "nan"):
                continue
            d = math.hypot(float(r[x_col]) - nx, float(r[y_col]) - ny)
            errs.append(abs(float(r["sample"]) / float(model.level(d)) - 1.0))
        errs.sort()
        return errs[len(errs) // 2]

    # The sound heard fits the logged world pose, and would not fit the raw odometry.
    in_world = residual("x_m", "y_m")
    in_odometry_frame = residual("odom_x_m", "odom_y_m")
    print(f"median residual: world frame {in_world:.4f}, odometry frame {in_odometry_frame:.4f}")
    assert in_world < 2 * model.sigma  # median |e| of N(0, sigma) is 0.67 sigma
    assert in_odometry_frame > 1.5 * in_world  # the wrong frame would not fit the field
