"""``trials`` on the simulator (simulated clock): a series with two conditions and three repetitions,
interrupted between trials and resumed; a synthetic tracker file made from the simulator's true poses
(clock offset, noise, another frame and unit) imported; the analysis' tables and figure read back."""

from __future__ import annotations

import csv
import hashlib
import json
import math
import signal
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest

from robot_runtime.core.clock import wait_until
from tests.support import reap, run_cli, start_cli

DURATION_S = 40
OFFSET_S = 7.25  # the tracker's clock runs this far behind the series timeline
SERIES = [
    "--condition",
    "chemotaxis",
    "--condition",
    "random-walk",
    "--reps",
    "3",
    "--duration",
    DURATION_S,
    "--seed",
    "11",
    "--yes",
]


def _manifest(folder: Path) -> list[dict]:
    return list(csv.DictReader((folder / "explorer" / "manifest.csv").open()))


def _digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


@pytest.fixture(scope="module")
def series(tmp_path_factory):
    """A complete series, made in two sittings: stopped by SIGINT in the pause after a trial, then resumed."""
    out = tmp_path_factory.mktemp("trials") / "arena"
    proc = start_cli("trials", *SERIES, "--pause", "30", "--out", out)
    try:
        # SIGINT while the command waits before the second trial: the first one is finished and kept.
        assert wait_until(
            lambda: (
                (out / "explorer" / "manifest.csv").exists()
                and any(r["status"] == "done" for r in _manifest(out))
                or proc.poll() is not None
            ),
            120,
        )
        time.sleep(0.5)
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=60)
    finally:
        reap(proc)
    first = _manifest(out)
    assert proc.returncode == 130, err
    assert [r["status"] for r in first] == ["done"], first
    kept = {r["log"]: _digest(out / "explorer" / r["log"]) for r in first}
    res = run_cli("trials", *SERIES, "--pause", "0", "--out", out, timeout=300)
    assert res.returncode == 0, res.stderr
    assert "1 of 6 done" in res.stdout and "6 of 6 trials done" in res.stdout
    return out, first, kept


def test_the_series_is_complete_and_resumed_without_overwriting(series):
    out, first, kept = series
    rows = _manifest(out)
    assert len(rows) == 6 and all(r["status"] == "done" for r in rows)
    assert sorted(r["condition"] for r in rows) == ["chemotaxis"] * 3 + ["random-walk"] * 3
    assert len({r["seed"] for r in rows}) == 6 and [int(r["trial"]) for r in rows] == list(range(1, 7))
    assert {r["rep"] for r in rows if r["condition"] == "chemotaxis"} == {"1", "2", "3"}
    for log, digest in kept.items():  # the finished trial was not run again
        assert _digest(out / "explorer" / log) == digest
    plan = json.loads((out / "explorer" / "plan.json").read_text())
    assert plan["conditions"]["random-walk"] == {"control.multiplier_M": 1, "control.divisor_D": 1}
    assert plan["provenance"]["seed"] == 11 and plan["work_area_radius_m"] > 0
    for r in rows:
        log = out / "explorer" / r["log"]
        meta = json.loads(log.with_suffix(".meta.json").read_text())
        assert meta["rows"] == int(r["steps"]) == DURATION_S * 40
        assert meta["provenance"]["seed"] == int(r["seed"])
        assert meta["frame"]["name"] == "world"
        resolved = meta["provenance"]["config"]["control"]
        assert (resolved["multiplier_M"] == 1) == (r["condition"] == "random-walk")
    # The same command again has nothing to do, and says so.
    again = run_cli("trials", *SERIES, "--out", out)
    assert again.returncode == 0 and "nothing to run" in again.stdout


def _folder_state(out: Path) -> dict:
    return {p: p.stat().st_mtime_ns for p in out.rglob("*")}


@pytest.mark.parametrize(
    "change, words",
    [
        (["--set", "control.multiplier_M=4"], "another plan or configuration"),
        (["--condition", "no-such"], "unknown condition 'no-such'"),
    ],
)
def test_bad_series_input_is_refused_and_nothing_is_written(series, change, words):
    out, _, _ = series
    before = _folder_state(out)
    res = run_cli("trials", *SERIES, *change, "--out", out)
    assert res.returncode == 2 and words in res.stderr and len(res.stderr.strip().splitlines()) == 1, res.stderr
    assert _folder_state(out) == before


def test_without_a_terminal_the_prompt_is_refused_in_one_line(tmp_path):
    res = run_cli("trials", "--reps", "1", "--out", tmp_path / "t", stdin=subprocess.DEVNULL)
    assert res.returncode == 2 and "stdin is not a terminal" in res.stderr
    assert len(res.stderr.strip().splitlines()) == 1 and not (tmp_path / "t").exists()


def _tracker_file(out: Path, path: Path, rng) -> tuple[float, float]:
    """The trials' true poses (the simulator's world pose) as a tracker would export them: its own clock
    (OFFSET_S behind), its own frame (rotated 40 degrees, shifted), millimetres, 3 mm noise, 20 Hz."""
    angle = math.radians(40)
    c, s = math.cos(angle), math.sin(angle)
    shift = (3.0, -1.5)
    with path.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["Time", "Body", "X (mm)", "Y (mm)"])
        for r in _manifest(out):
            for row in list(csv.DictReader((out / "explorer" / r["log"]).open()))[::2]:
                t = float(r["timeline_start_s"]) + float(row["time_s"]) - OFFSET_S
                x, y = float(row["x_m"]), float(row["y_m"])
                X, Y = shift[0] + c * x - s * y, shift[1] + s * x + c * y
                w.writerow([repr(t), "robot-3", repr(1000 * X + rng.normal(0, 3)), repr(1000 * Y + rng.normal(0, 3))])
    return 1000 * shift[0], 1000 * shift[1]  # where the nest (at the world's origin) is in the tracker's frame


TRACK_OPTIONS = [
    "--robot-id",
    "robot-3",
    "--time-col",
    "Time",
    "--id-col",
    "Body",
    "--x-col",
    "X (mm)",
    "--y-col",
    "Y (mm)",
    "--length-unit",
    "mm",
]


@pytest.fixture(scope="module")
def tracked(series, tmp_path_factory):
    out, _, _ = series
    path = tmp_path_factory.mktemp("tracker") / "mocap.csv"
    nest = _tracker_file(out, path, np.random.default_rng(5))
    res = run_cli("trials", "import-track", out, path, *TRACK_OPTIONS, "--nest", f"{nest[0]},{nest[1]}")
    assert res.returncode == 0, res.stderr
    return out, path, nest, res


def test_the_tracker_import_recovers_the_offset_and_the_distances(tracked):
    out, _, _, res = tracked
    report = json.loads((out / "explorer" / "tracking.json").read_text())
    assert abs(report["offset_s"] - OFFSET_S) < 0.1, report["offset_estimates_s"]
    assert len(report["trials"]) == 6 and report["offset_source"] == "start of motion"
    assert f"clock offset +{report['offset_s']:.3f} s" in res.stdout
    for t in report["trials"]:
        assert t["coverage"] > 0.95
        assert t["drift_max_m"] < 0.1  # the simulator's odometry is its truth: only the tracker's noise is left
        row = next(r for r in _manifest(out) if int(r["trial"]) == t["trial"])
        log = list(csv.DictReader((out / "explorer" / row["log"]).open()))
        track = list(csv.DictReader((out / "explorer" / t["track"]).open()))
        truth = np.array([math.hypot(float(r["x_m"]), float(r["y_m"])) for r in log])
        got = np.array([float(r["distance_m"]) for r in track])
        ok = np.isfinite(got)
        err = np.abs(got[ok] - truth[ok])
        assert np.median(err) < 0.01 and err.max() < 0.08, (np.median(err), err.max())


@pytest.mark.parametrize(
    "options, words",
    [
        (["--robot-id", "robot-9"], "robot id robot-9 matches no row"),
        (["--x-col", "x"], "no column 'x'"),
        (["--offset", "1e7"], "no time in common"),
    ],
)
def test_bad_tracker_input_is_refused_and_nothing_is_written(tracked, options, words):
    out, path, nest, _ = tracked
    before = _folder_state(out)
    res = run_cli(
        "trials", "import-track", out, path, *TRACK_OPTIONS, *options, "--nest", f"{nest[0]},{nest[1]}", "--force"
    )
    assert res.returncode == 2 and words in res.stderr and len(res.stderr.strip().splitlines()) == 1, res.stderr
    assert _folder_state(out) == before


def test_the_analysis_tables_and_figure(tracked, tmp_path):
    out, _, _, _ = tracked
    # A trial that ended on a fault is left out with a note, never averaged in.
    manifest = out / "explorer" / "manifest.csv"
    original = manifest.read_text()
    rows = _manifest(out)
    faulted = next(r for r in rows if r["condition"] == "random-walk")
    manifest.write_text(_with_status(original, faulted["trial"], "fault"))
    try:
        res = run_cli("trials", "analyze", out, "--out", tmp_path / "a", "--sim-reps", "4", timeout=600)
    finally:
        manifest.write_text(original)
    assert res.returncode == 0, res.stderr
    assert f"trial {faulted['trial']} (random-walk, attempt 1) ended on a fault" in res.stdout
    table = list(csv.DictReader((tmp_path / "a" / "trials-distance.csv").open()))
    for condition, n_trials in (("chemotaxis", 3), ("random-walk", 2)):
        mine = [r for r in table if r["condition"] == condition and r["source"] == "trials"]
        sim = [r for r in table if r["condition"] == condition and r["source"] == "simulation"]
        assert {int(r["n"]) for r in mine} == {n_trials} and {int(r["n"]) for r in sim} == {4}
        assert {r["distance_source"] for r in mine} == {"tracker"}
        assert len(mine) == len(sim) == DURATION_S  # one block a second, the same grid as the simulator's
        assert all(float(r["ci95_m"]) > 0 and float(r["mean_m"]) > 0 for r in mine + sim)
    per_trial = list(csv.DictReader((tmp_path / "a" / "trials-per-trial.csv").open()))
    assert len(per_trial) == 5 and {r["distance_source"] for r in per_trial} == {"tracker"}
    doc = json.loads((tmp_path / "a" / "trials-analysis.json").read_text())
    assert doc["distance_sources"] == ["tracker"] and len(doc["left_out"]) == 1
    assert (tmp_path / "a" / "trials-distance.png").stat().st_size > 20_000

    # The figure holds what the table says: a solid and a dashed curve with a band per condition, and the source.
    from robot_runtime.swarm.trial_figures import distance_figure

    rows = [
        {**r, "t_s": float(r["t_s"]), "mean_m": float(r["mean_m"]), "ci95_m": float(r["ci95_m"]), "n": int(r["n"])}
        for r in table
    ]
    fig = distance_figure(rows, title="t", source_text="tracker")
    ax = fig.axes[0]
    labels = [line.get_label() for line in ax.get_lines()]
    assert labels == [
        "chemotaxis: trials (n = 3)",
        "chemotaxis: simulated (n = 4)",
        "random-walk: trials (n = 2)",
        "random-walk: simulated (n = 4)",
    ]
    assert len(ax.collections) == 4  # the bands
    assert "tracker" in " ".join(t.get_text() for t in ax.texts)
    first = [r for r in rows if r["condition"] == "chemotaxis" and r["source"] == "trials"]
    assert np.allclose(ax.get_lines()[0].get_ydata(), [r["mean_m"] for r in first])


def _with_status(text: str, trial: str, status: str) -> str:
    lines = text.splitlines(keepends=True)
    header = lines[0].strip().split(",")
    k = header.index("status")
    for i, line in enumerate(lines[1:], start=1):
        cells = line.rstrip("\n").split(",")
        if cells[0] == trial:
            cells[k] = status
            lines[i] = ",".join(cells) + "\n"
    return "".join(lines)


def test_the_operator_is_asked_where_to_put_the_robot_and_can_stop(tmp_path):
    import os
    import pty

    master, slave = pty.openpty()  # a terminal on stdin: the command asks before every trial
    out = tmp_path / "asked"
    try:
        proc = start_cli(
            "trials",
            "--condition",
            "chemotaxis",
            "--reps",
            "2",
            "--duration",
            "5",
            "--start-pose",
            "1.2,0,180",
            "--out",
            out,
            stdin=slave,
        )
        try:
            os.write(master, b"\n")  # go for the first trial
            assert wait_until(
                lambda: (
                    len(_manifest(out)) == 1 and _manifest(out)[0]["status"] == "done"
                    if (out / "explorer" / "manifest.csv").exists()
                    else proc.poll() is not None
                ),
                60,
            )
            os.write(master, b"q\n")  # and stop before the second
            stdout, stderr = proc.communicate(timeout=60)
        finally:
            reap(proc)
    finally:
        os.close(master)
        os.close(slave)
    assert proc.returncode == 1, stderr
    assert "put the robot back at x = 1.2 m, y = 0 m from the nest, heading 180 deg" in stdout
    assert "run the same command to continue" in stderr
    assert [r["status"] for r in _manifest(out)] == ["done"]
    first = next(csv.DictReader((out / "explorer" / _manifest(out)[0]["log"]).open()))
    # The simulated robot starts where the operator was told to put it (the nest is at the origin).
    assert (float(first["x_m"]), float(first["y_m"])) == (1.2, 0.0)
    assert math.isclose(abs(float(first["heading_rad"])), math.pi)


def test_two_explorers_of_one_series_are_analysed_together(tmp_path):
    out = tmp_path / "two"
    for name in ("explorer-a", "explorer-b"):
        res = run_cli(
            "trials",
            "--set",
            f"robot.name={name}",
            "--reps",
            "1",
            "--duration",
            "5",
            "--yes",
            "--seed",
            "3",
            "--out",
            out,
        )
        assert res.returncode == 0, res.stderr
    res = run_cli("trials", "analyze", out, "--sim-reps", "2", "--json", timeout=300)
    assert res.returncode == 0, res.stderr
    doc = json.loads((out / "analysis" / "trials-analysis.json").read_text())
    assert doc["robots"] == ["explorer-a", "explorer-b"] and doc["trials"] == 4
    table = list(csv.DictReader((out / "analysis" / "trials-distance.csv").open()))
    assert {int(r["n"]) for r in table if r["source"] == "trials"} == {2}
    assert json.loads(res.stdout)["distance_sources"] == ["simulated world"]


def test_the_nest_logs_its_steps_in_the_world_frame(tmp_path):
    res = run_cli(
        "nest",
        "--duration",
        "2",
        "--log",
        tmp_path / "nest.csv",
        "--set",
        "nest.motion=line",
        "--set",
        "nest.speed_fraction=0.5",
    )
    assert res.returncode == 0, res.stderr
    meta = json.loads((tmp_path / "nest.meta.json").read_text())
    assert meta["run"]["role"] == "nest" and meta["frame"]["name"] == "world" and meta["rows"] == 80
    rows = list(csv.DictReader((tmp_path / "nest.csv").open()))
    assert rows[-1]["x_m"] == rows[-1]["nest_x_m"] and float(rows[-1]["x_m"]) != float(rows[0]["x_m"])


def test_the_import_summary_says_when_a_trial_s_drift_is_unknown(capsys):
    # A trial the tracker saw at no time the odometry did has no drift: the line says so instead of
    # failing on a missing number.
    from types import SimpleNamespace

    from robot_runtime.cli import trials_track

    report = {
        "offset_s": 1.5,
        "offset_residual_mad_s": None,
        "left_out": [],
        "trials": [
            {
                "trial": 1,
                "condition": "chemotaxis",
                "coverage": 0.0,
                "drift_final_m": None,
                "drift_max_m": None,
                "track": "t1.csv",
            },
            {
                "trial": 2,
                "condition": "chemotaxis",
                "coverage": 1.0,
                "drift_final_m": 0.01,
                "drift_max_m": 0.02,
                "track": "t2.csv",
            },
        ],
    }
    trials_track._print_import(report, SimpleNamespace(offset=1.5), 0)
    out = capsys.readouterr().out
    assert "trial 1 (chemotaxis): 0% tracked, odometry drift unknown" in out
    assert "trial 2 (chemotaxis): 100% tracked, odometry drift 0.010 m at the end, 0.020 m at most" in out
