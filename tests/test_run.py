"""End to end: ``robot-runtime run`` on the simulated robot, its log, its summary, its signals."""

from __future__ import annotations

import csv
import json
import math
import signal
import time

import numpy as np
import pytest

from robot_runtime.core.clock import wait_until
from tests.support import start_cli

LOOP_SUMMARY_KEYS = {"steps", "sim_time_s", "wall_time_s", "overruns", "stale_steps", "interrupted", "stop_reason"}


def test_default_run_600s_holds_the_explorer(cli, tmp_path):
    log = tmp_path / "run.csv"
    t0 = time.perf_counter()
    result = cli("run", "--duration", "600", "--seed", "1", "--log", str(log), "--json")
    wall = time.perf_counter() - t0
    assert result.returncode == 0, result.stderr
    summary = json.loads(result.stdout)
    with open(log, newline="") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 24000
    assert list(rows[0]) == [
        "time_s",
        "utc_s",
        "x_m",
        "y_m",
        "heading_rad",
        "odom_x_m",
        "odom_y_m",
        "odom_heading_rad",
        "nest_x_m",
        "nest_y_m",
        "sample",
        "filtered",
        "gradient",
        "probability",
        "action",
        "new_turn",
        "speed_m_s",
        "turn_rate_rad_s",
        "bumper",
        "cliff",
        "wheel_drop",
        "stale",
        "lateness_s",
        "overruns",
        "events",
    ]
    x = np.array([float(r["x_m"]) for r in rows])
    y = np.array([float(r["y_m"]) for r in rows])
    within = np.mean(np.hypot(x, y) < 14.0)  # the nest is stationary at the origin
    assert within >= 0.80
    assert summary["share_within_dc_plus_4"] == within
    assert summary["steps"] == 24000 and summary["sim_time_s"] == 600
    assert LOOP_SUMMARY_KEYS <= summary.keys() and summary["stop_reason"] == "duration"
    print(f"600 s simulated in {wall:.2f} s wall (process), {within:.1%} within 14 m")
    times = np.array([float(r["time_s"]) for r in rows])
    assert np.allclose(np.diff(times), 0.025)
    # The filtered level changes once per 40-step block, and the probability only with it.
    filtered = np.array([float(r["filtered"]) for r in rows])
    change = np.nonzero(np.diff(np.nan_to_num(filtered)))[0] + 1
    assert np.all(change % 40 == 39)
    assert {r["action"] for r in rows} <= {"forward", "turning", "stopped"}


def test_same_seed_same_run(cli, tmp_path):
    a, b, c = (tmp_path / f"{n}.csv" for n in "abc")
    for path, seed in ((a, 5), (b, 5), (c, 6)):
        assert cli("run", "--duration", "30", "--seed", str(seed), "--log", str(path)).returncode == 0
    assert a.read_text() == b.read_text()
    assert a.read_text() != c.read_text()


def test_human_summary_names_what_happened(cli):
    result = cli("run", "--duration", "60")
    assert result.returncode == 0, result.stderr
    for label in (
        "simulated time",
        "wall time",
        "time inside d_c",
        "mean distance from nest",
        "max distance from nest",
        "turns",
        "loop overruns",
    ):
        assert label in result.stdout


def _start_wall_clock_run(tmp_path, extra=()):
    log = tmp_path / "wall.csv"
    proc = start_cli("run", "--clock", "wall", "--duration", "60", "--log", log, "--json", *extra)
    wait_until(lambda: log.exists() and log.stat().st_size > 2000, 30, 0.05)  # until the loop really runs
    return proc, log


@pytest.mark.realtime
def test_sigint_stops_the_wheels(tmp_path):
    proc, log = _start_wall_clock_run(tmp_path)
    time.sleep(0.5)
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=20)
    assert proc.returncode == 130, err
    summary = json.loads(out)
    assert summary["interrupted"] is True and summary["stop_reason"] == "SIGINT"
    assert summary["final_command"] == [0.0, 0.0]
    assert 0 < summary["steps"] < 2400
    rows = log.read_text().strip().splitlines()
    assert len(rows) - 1 == summary["steps"]  # nothing logged was lost


@pytest.mark.realtime
def test_sigterm_stops_the_wheels(tmp_path):
    proc, _ = _start_wall_clock_run(tmp_path)
    proc.send_signal(signal.SIGTERM)
    out, err = proc.communicate(timeout=20)
    assert proc.returncode == 130, err
    summary = json.loads(out)
    assert summary["final_command"] == [0.0, 0.0] and summary["stop_reason"] == "SIGTERM"


def test_exit_status_says_whether_the_job_was_done():
    from robot_runtime.cli.run import exit_status

    assert exit_status({"stop_reason": "duration", "interrupted": False}) == 0
    assert exit_status({"stop_reason": "SIGHUP", "interrupted": True}) == 130
    assert exit_status({"stop_reason": "requested", "interrupted": False}) == 1  # cut short: not done


@pytest.mark.realtime
def test_wall_clock_run_keeps_time(cli, tmp_path):
    log = tmp_path / "w.csv"
    t0 = time.perf_counter()
    result = cli("run", "--clock", "wall", "--duration", "2", "--log", str(log), "--json")
    wall = time.perf_counter() - t0
    assert result.returncode == 0, result.stderr
    summary = json.loads(result.stdout)
    assert summary["steps"] == 80
    assert summary["wall_time_s"] >= 1.95 and wall < 15
    with open(log, newline="") as f:
        lateness = [float(r["lateness_s"]) for r in csv.DictReader(f)]
    assert len(lateness) == 80 and all(math.isfinite(v) and v >= 0 for v in lateness)


def test_help_teaches(cli):
    result = cli("run", "--help")
    assert result.returncode == 0
    for text in ("--config", "--duration", "--seed", "--log", "--set", "examples:", "time_s, utc_s, x_m"):
        assert text in result.stdout
    top = cli("--help")
    assert "run" in top.stdout and "nest" in top.stdout


def test_no_command_prints_help_and_exits_2(cli):
    result = cli()
    assert result.returncode == 2 and "usage" in result.stdout


def test_nest_command_runs_its_path(cli):
    result = cli(
        "nest",
        "--duration",
        "100",
        "--set",
        "nest.motion=line",
        "--set",
        "nest.speed_fraction=0.25",
        "--json",
        "--set",
        "backends.base={backend: sim}",
        "--set",
        "backends.speaker={backend: sim}",
    )
    assert result.returncode == 0, result.stderr
    summary = json.loads(result.stdout)
    assert math.isclose(summary["nest_travelled_m"], 100 * 0.25 * 0.605, rel_tol=0.02)
    # the loop's summary shape, as for every command that drives a base
    assert LOOP_SUMMARY_KEYS <= summary.keys() and summary["stop_reason"] == "duration"
    assert summary["steps"] == 4000 and summary["interrupted"] is False


def test_config_keys_lists_everything(cli):
    result = cli("config-keys")
    assert result.returncode == 0
    for key in (
        "control.multiplier_M",
        "control.work_area_radius_m",
        "sound_model.A0",
        "world.walls.kind",
        "nest.pause_distance_m",
        "run.clock",
    ):
        assert key in result.stdout
