"""The per-step CSV log of ``run --log``: its columns, its sidecar metadata, and how it loads."""

from __future__ import annotations

import csv
import json
import math

import numpy as np
import pytest

from robot_runtime.app.observers import CSV_UNITS, CsvLog
from robot_runtime.app.records import CSV_COLUMNS, RunInfo, StepRecord


def test_every_column_is_documented():
    assert set(CSV_UNITS) == set(CSV_COLUMNS)


def test_rows_carry_flags_commands_events_and_lateness(tmp_path):
    path = tmp_path / "log.csv"
    log = CsvLog(path)
    log.on_start(
        RunInfo(
            robot_name="r",
            role="explorer",
            dt_s=0.025,
            threshold_level=90.0,
            work_area_radius_m=10.0,
            seed=3,
            clock="wall",
            config={"control": {"multiplier_M": 6}},
        )
    )
    log.on_step(
        StepRecord(
            step=0,
            time_s=0.0,
            x_m=1.0,
            y_m=2.0,
            heading_rad=0.5,
            sample=math.nan,
            filtered=math.nan,
            gradient=0,
            probability=0.0025,
            action="stopped",
            stale=True,
            nest_x_m=0.5,
            nest_y_m=-0.5,
            lateness_s=0.004,
            events=("waiting for the first sample",),
        )
    )
    log.on_step(
        StepRecord(
            step=1,
            time_s=0.025,
            x_m=1.1,
            y_m=2.0,
            heading_rad=0.5,
            sample=80.0,
            filtered=81.5,
            gradient=-1,
            probability=0.025,
            action="turning",
            new_turn=True,
            bumper=True,
            cliff=True,
            speed_m_s=0.0,
            turn_rate_rad_s=3.14,
            nest_x_m=0.6,
            nest_y_m=-0.5,
            overruns=1,
            events=("bumper: contact turn", "cliff: forward motion refused"),
        )
    )
    log.on_finish({"steps": 2, "stop_reason": "duration", "microphone": {"reads": 2}})
    log.close()
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    assert list(rows[0]) == list(CSV_COLUMNS)
    first, second = rows
    assert (first["stale"], first["bumper"], first["nest_x_m"], first["lateness_s"]) == ("1", "0", "0.5", "0.004")
    assert first["sample"] == "nan" and first["events"] == "waiting for the first sample"
    assert (second["bumper"], second["cliff"], second["wheel_drop"], second["new_turn"]) == ("1", "1", "0", "1")
    assert second["turn_rate_rad_s"] == "3.14" and second["overruns"] == "1"
    assert second["events"] == "bumper: contact turn; cliff: forward motion refused"
    meta = json.loads((tmp_path / "log.meta.json").read_text())
    assert meta["file"] == "log.csv" and meta["rows"] == 2 and meta["run"]["clock"] == "wall"
    assert meta["provenance"]["seed"] == 3 and meta["provenance"]["config"]["control"]["multiplier_M"] == 6
    assert meta["summary"] == {"steps": 2, "stop_reason": "duration"}  # scalars only
    assert set(meta["columns"]) == set(CSV_COLUMNS)


def test_a_moving_nest_can_be_recomputed_from_the_log(cli, tmp_path):
    pd = pytest.importorskip("pandas")
    log = tmp_path / "run.csv"
    res = cli(
        "run",
        "--duration",
        "120",
        "--seed",
        "2",
        "--log",
        str(log),
        "--json",
        "--set",
        "nest.motion=line",
        "--set",
        "nest.speed_fraction=0.25",
    )
    assert res.returncode == 0, res.stderr
    summary = json.loads(res.stdout)
    df = pd.read_csv(log)  # plain read_csv: no comment lines, no arguments
    assert len(df) == 4800 and list(df.columns) == list(CSV_COLUMNS)
    assert df["nest_x_m"].iloc[-1] - df["nest_x_m"].iloc[0] > 10  # the nest moved, and the log says where
    d = np.hypot(df.x_m - df.nest_x_m, df.y_m - df.nest_y_m)
    assert d.mean() == pytest.approx(summary["mean_distance_m"], rel=1e-9)
    assert set(df["bumper"].unique()) <= {0, 1} and (df["stale"] == 0).all() and df["lateness_s"].isna().all()
    assert df["new_turn"].sum() == summary["turns"]
    assert ((df["speed_m_s"] > 0) == (df["action"] == "forward")).all()
    meta = json.loads((tmp_path / "run.meta.json").read_text())
    prov = meta["provenance"]
    assert prov["seed"] == 2 and prov["config"]["nest"]["speed_fraction"] == 0.25
    assert prov["command"][-2:] == ["--set", "nest.speed_fraction=0.25"] and prov["machine"]["cpu"] is not None
