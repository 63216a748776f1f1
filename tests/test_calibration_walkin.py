"""The walk-in recorder on the simulated base and microphone, end to end.

``calibrate record`` drives 5 simulated walk-ins (simulated clock, so 15 m at 0.1 m/s takes well
under a second), ``calibrate fit`` recovers the simulator's sound model from them and writes the
YAML and the PNG, and a ``run`` whose config includes the fitted model starts and applies the
threshold from ``calibrate threshold``. In-process tests cover the walk-in and drive-back policies
on plain observations, their stop rules through the control loop (minimum distance, bumper, stale
microphone, Ctrl-C), the heading hold and the distance bookkeeping against the simulator's truth.
"""

from __future__ import annotations

import csv
import math
import os
import re
import signal
import subprocess

import pytest
import yaml

import robot_runtime
from robot_runtime.app import config as config_mod
from robot_runtime.app.loop import Observation
from robot_runtime.app.robot import open_robot
from robot_runtime.calibration.model_file import load_sound_model
from robot_runtime.calibration.recorder import DriveBackPolicy, WalkinPolicy, WalkinRecorder, WalkinSettings
from robot_runtime.calibration.walkin_csv import WalkinWriter, read_walkin
from robot_runtime.drivers.roles import BaseState, Pose, Sample
from robot_runtime.model.sound_model import SoundModel
from tests.support import run_cli as cli

PAPER_FIT = SoundModel()


@pytest.fixture(scope="module")
def session(tmp_path_factory):
    """Five walk-ins recorded from the paper's simulated field, and their fit."""
    base = tmp_path_factory.mktemp("walkin")
    rec = cli(
        "calibrate",
        "record",
        "--start-distance",
        15,
        "--speed",
        0.1,
        "--reps",
        5,
        "--yes",
        "--seed",
        1,
        "--out",
        base / "runs",
    )
    fit = cli(
        "calibrate",
        "fit",
        *sorted((base / "runs").glob("*.csv")),
        "--out",
        base / "sound_model.yaml",
        "--plot",
        base / "fit.png",
    )
    return base, rec, fit


def test_record_writes_five_runs_with_headers(session):
    base, rec, _ = session
    assert rec.returncode == 0, rec.stderr
    files = sorted((base / "runs").glob("*.csv"))
    assert [f.name for f in files] == [f"walkin_{k:02d}.csv" for k in range(1, 6)]
    for f in files:
        run = read_walkin(f)
        md = run.metadata
        assert md["config"].endswith("sim.yaml") and md["base"].startswith("sim")
        assert md["microphone"].startswith("sim") and re.match(r"\d{4}-\d\d-\d\dT", md["date"])
        assert md["software"].startswith(f"robot-runtime {robot_runtime.__version__}") and md["seed"] == "1"
        assert "calibrate record" in md["command"] and "--reps 5" in md["command"]
        # the simulated nest's body stops the explorer by its bumper at 0.176 + 0.176 m
        assert md["stopped"] == "bumper"
        assert run.distance_m[0] == pytest.approx(15.0, abs=2e-3)
        assert run.distance_m[-1] == pytest.approx(0.352, abs=3e-3)
        assert len(run) == pytest.approx((15 - 0.352) / 0.1 * 40, abs=3)  # one row per 25 ms step
        assert (run.time_s[1:] - run.time_s[:-1]) == pytest.approx(0.025, abs=1.5e-3)
    assert "next: robot-runtime calibrate fit" in rec.stdout


def test_recorded_walkins_fit_back_to_the_simulator_model(session):
    base, _, fit = session
    assert fit.returncode == 0, fit.stderr
    model = load_sound_model(base / "sound_model.yaml")
    for name in ("A0", "alpha_per_m", "Ae"):
        assert abs(getattr(model, name) - getattr(PAPER_FIT, name)) / getattr(PAPER_FIT, name) < 0.02, name
    assert abs(model.sigma - PAPER_FIT.sigma) / PAPER_FIT.sigma < 0.10
    png = (base / "fit.png").read_bytes()
    assert png[:4] == b"\x89PNG" and len(png) > 20_000


def test_other_simulated_model_lies_in_the_intervals(tmp_path):
    true = SoundModel(A0=95.0, alpha_per_m=0.22, Ae=30.0, sigma=0.05)
    sets = [f"--set=sound_model.{k}={getattr(true, k)}" for k in ("A0", "alpha_per_m", "Ae", "sigma")]
    rec = cli("calibrate", "record", "--reps", 3, "--yes", "--seed", 4, "--out", tmp_path / "runs", *sets)
    assert rec.returncode == 0, rec.stderr
    fit = cli("calibrate", "fit", tmp_path / "runs", "--out", tmp_path / "m.yaml")
    assert fit.returncode == 0, fit.stderr
    params = yaml.safe_load((tmp_path / "m.yaml").read_text())["fit"]["parameters"]
    for name, p in params.items():
        lo, hi = p["ci95"]
        assert lo <= getattr(true, name) <= hi, (name, p)


def test_runtime_with_the_fitted_model_honours_the_threshold(session, tmp_path):
    base, _, fit = session
    assert fit.returncode == 0, fit.stderr
    thr = cli("calibrate", "threshold", "--model", base / "sound_model.yaml", "--dw", 10)
    assert thr.returncode == 0, thr.stderr
    a_th = float(re.search(r"control\.threshold_level: ([0-9.]+)", thr.stdout).group(1))
    model = load_sound_model(base / "sound_model.yaml")
    assert a_th == pytest.approx(model.threshold(6.0), rel=1e-5)
    (tmp_path / "sound_model.yaml").write_text((base / "sound_model.yaml").read_text())
    (tmp_path / "robot.yaml").write_text(
        "sound_model: {include: sound_model.yaml}\n"
        f"control: {{threshold_level: {a_th}, multiplier_M: 10, divisor_D: 1000}}\n"
        "world: {start_distance_m: [0.5, 3.0]}\n"
    )
    cfg = config_mod.load(tmp_path / "robot.yaml")
    assert cfg.sound_model == model and cfg.work_area_radius_m == pytest.approx(6.0, rel=1e-4)
    run = cli("run", "--config", tmp_path / "robot.yaml", "--duration", 600, "--seed", 2, "--log", tmp_path / "run.csv")
    assert run.returncode == 0, run.stderr
    assert f"d_c = 6.00 m (A_th = {a_th:.2f})" in run.stdout
    rows = list(csv.DictReader(open(tmp_path / "run.csv")))
    assert len(rows) == 600 * 40
    p_b = 0.0025
    seen = {"above": 0, "falling": 0, "rising": 0}
    for r in rows:
        filtered, gradient, p = float(r["filtered"]), int(r["gradient"]), float(r["probability"])
        if math.isnan(filtered):
            continue
        if filtered >= a_th:
            seen["above"] += 1
            assert p == pytest.approx(p_b)
        elif gradient == -1:
            seen["falling"] += 1
            assert p == pytest.approx(p_b * 10)
        elif gradient == 1:
            seen["rising"] += 1
            assert p == pytest.approx(p_b / 1000)
    assert min(seen.values()) > 0, seen  # every branch of the rule was exercised
    # and the robot behaves: it keeps within d_c + 4 m (the paper: 95 % of a swarm, over 1500 s)
    share = float(re.search(r"time within d_c \+ 4 m\s+([0-9.]+)%", run.stdout).group(1))
    assert share > 80


def _recorder(overrides, start_distance_m=15.0, **settings):
    cfg = config_mod.load(None, [f"world.start_pose=[{start_distance_m}, 0, 180]", *overrides])
    return cfg, WalkinSettings(start_distance_m=start_distance_m, dt_s=cfg.control.dt_s, **settings)


def test_stops_at_min_distance_and_distance_matches_the_truth(tmp_path):
    cfg, s = _recorder(["world.nest_is_obstacle=false"], start_distance_m=15.0, min_distance_m=0.3)
    with open_robot(cfg, ("base", "microphone")) as robot:
        rec = WalkinRecorder(robot.base, robot.microphone, robot.clock, s)
        with WalkinWriter(tmp_path / "r.csv", {}) as w:
            out = rec.record_run(w)
        truth = robot.context.world.distance_to_nest()
        assert robot.base.last_command == (0.0, 0.0)
    assert out.reason == "min_distance"
    assert 0.3 - 0.1 * 0.025 - 1e-9 <= out.final_distance_m <= 0.3
    assert out.final_distance_m == pytest.approx(truth, abs=1e-6)


def test_heading_is_held_against_a_drifting_base(tmp_path):
    cfg, s = _recorder([], start_distance_m=10.0, min_distance_m=1.0)
    with open_robot(cfg, ("base", "microphone")) as robot:
        send = robot.base._send_velocity
        robot.base._send_velocity = lambda v, w: send(v, w + 0.05)  # wheels that pull to the left
        rec = WalkinRecorder(robot.base, robot.microphone, robot.clock, s)
        with WalkinWriter(tmp_path / "r.csv", {}) as w:
            out = rec.record_run(w)
        pose = robot.base.state().pose
    assert out.reason == "min_distance"
    heading_error = abs((pose.heading_rad - math.pi + math.pi) % (2 * math.pi) - math.pi)
    assert heading_error < 0.06  # proportional hold: steady error = drift / gain = 0.05 rad
    assert abs(pose.y_m) < 0.6  # uncorrected, this drift would drive a 2 m circle


def test_drive_back_returns_to_the_start_after_a_bumper_stop(tmp_path):
    cfg, s = _recorder([], start_distance_m=5.0)
    with open_robot(cfg, ("base", "microphone")) as robot:
        rec = WalkinRecorder(robot.base, robot.microphone, robot.clock, s)
        with WalkinWriter(tmp_path / "r.csv", {}) as w:
            out = rec.record_run(w)
        assert out.reason == "bumper"
        robot.context.world.bumper_latched = True  # still pressed against the nest, as on a wall clock
        assert rec.drive_back(out.start_pose) == "start"
        assert robot.context.world.distance_to_nest() == pytest.approx(5.0, abs=2e-3)


def test_ctrl_c_keeps_what_was_recorded(tmp_path):
    cfg, s = _recorder([], start_distance_m=15.0)
    with open_robot(cfg, ("base", "microphone")) as robot:
        read = robot.microphone.read
        calls = {"n": 0}

        def read_then_ctrl_c():
            calls["n"] += 1
            if calls["n"] == 500:
                os.kill(os.getpid(), signal.SIGINT)  # what Ctrl-C sends; the loop's handler takes it
            return read()

        robot.microphone.read = read_then_ctrl_c
        rec = WalkinRecorder(robot.base, robot.microphone, robot.clock, s)
        with WalkinWriter(tmp_path / "r.csv", {"config": "x"}) as w:
            out = rec.record_run(w)
            w.close(stopped=out.reason)
        assert robot.base.last_command == (0.0, 0.0)
    assert out.reason == "interrupted" and out.summary["stop_reason"] == "SIGINT"
    assert out.rows == 500  # the step the signal came in was finished, then the run stopped
    run = read_walkin(tmp_path / "r.csv")
    assert len(run) == out.rows and run.metadata["stopped"] == "interrupted"


class Rows:
    def __init__(self):
        self.rows = []

    def write(self, *row):
        self.rows.append(row)


def obs(t, x=0.0, level=50.0, fresh=True, **state):
    return Observation(t, BaseState(Pose(x, 0.0, 0.0), **state), Sample(level, t) if fresh else None)


def test_walkin_policy_stops_at_min_distance():
    s = WalkinSettings(start_distance_m=2.0, min_distance_m=0.5, speed_m_s=0.1)
    rows = Rows()
    policy = WalkinPolicy(s, rows)
    first = policy.update(obs(3.0, x=1.0))  # the start: wherever the first fresh sample finds it
    assert first.speed_m_s == 0.1 and first.done is None
    assert policy.update(obs(4.0, x=2.4)).done is None  # 1.4 m travelled: 0.6 m left
    last = policy.update(obs(5.0, x=2.5))
    assert last.done == "min_distance" and last.speed_m_s == 0.0
    assert rows.rows == [(0.0, 2.0, 50.0), (1.0, pytest.approx(0.6), 50.0), (2.0, pytest.approx(0.5), 50.0)]


def test_walkin_policy_stop_rules():
    s = WalkinSettings(start_distance_m=5.0, min_distance_m=0.3, speed_m_s=0.1)
    assert WalkinPolicy(s, Rows()).update(obs(0.0, bumper=True)).done == "bumper"
    assert WalkinPolicy(s, Rows()).update(obs(0.0, wheel_drop=True)).done == "wheel_drop"
    waiting = WalkinPolicy(s, Rows())
    assert waiting.on_stale(obs(1.0, fresh=False)).done is None  # no sample yet: keep waiting
    assert waiting.on_stale(obs(5.1, fresh=False)).done == "no_sample"
    running = WalkinPolicy(s, Rows())
    running.update(obs(0.0))
    assert running.on_stale(obs(0.6, fresh=False)).done == "microphone_stale"
    assert running.update(obs(s.time_limit_s + 0.1, x=0.1)).done == "timeout"


def test_stale_microphone_ends_the_run_with_the_wheels_stopped(tmp_path):
    cfg, s = _recorder(["backends.microphone={backend: sim, dropouts: [[4.0, 3.0]]}"], start_distance_m=15.0)
    with open_robot(cfg, ("base", "microphone")) as robot:
        rec = WalkinRecorder(robot.base, robot.microphone, robot.clock, s)
        with WalkinWriter(tmp_path / "r.csv", {}) as w:
            out = rec.record_run(w)
        assert robot.base.last_command == (0.0, 0.0)
    # the last sample came just before 4 s; it is stale once older than 0.5 s
    assert out.reason == "microphone_stale" and out.fault and out.summary["stale_steps"] == 1
    assert out.duration_s == pytest.approx(4.5, abs=0.03) and out.rows == 160


def test_drive_back_policy_reverses_to_the_start_and_slows_at_the_end():
    s = WalkinSettings(start_distance_m=5.0, dt_s=0.025)
    policy = DriveBackPolicy(s, Pose(0.0, 0.0, 0.0), 0.3)
    far = policy.update(obs(0.0, x=4.0))
    assert far.speed_m_s == -0.3 and far.action == "reversing"
    assert policy.update(obs(1.0, x=0.005)).speed_m_s == pytest.approx(-0.2)  # 5 mm in one 25 ms step
    assert policy.update(obs(1.025, x=0.0005)).done == "start"
    # A contact right at the start is the one the walk-in ended with; further back it is not.
    assert DriveBackPolicy(s, Pose(), 0.3).update(obs(0.0, x=4.0, bumper=True)).done is None
    hit = DriveBackPolicy(s, Pose(), 0.3)
    hit.update(obs(0.0, x=4.0))
    assert hit.update(obs(2.0, x=3.5, bumper=True)).done == "bumper"


def test_operator_is_asked_between_runs(tmp_path):
    res = cli("calibrate", "record", "--reps", 3, "--start-distance", 6, "--out", tmp_path / "a", input="q\n")
    assert res.returncode == 0, res.stderr
    assert "put the robot back 6 m from the speaker" in res.stdout
    assert len(list((tmp_path / "a").glob("*.csv"))) == 1
    res = cli(
        "calibrate", "record", "--reps", 2, "--start-distance", 6, "--out", tmp_path / "b", stdin=subprocess.DEVNULL
    )
    assert "stdin closed" in res.stderr and len(list((tmp_path / "b").glob("*.csv"))) == 1
    assert res.returncode == 1  # one of two runs: the job is not done


def test_a_run_that_ends_on_a_fault_stops_the_session_with_status_1(tmp_path):
    res = cli(
        "calibrate",
        "record",
        "--reps",
        3,
        "--yes",
        "--start-distance",
        6,
        "--out",
        tmp_path / "a",
        "--set",
        "backends.microphone={backend: sim, dropouts: [[2.0, 5.0]]}",
    )
    assert res.returncode == 1, res.stderr
    assert "run 1 ended early: the microphone stopped delivering samples" in res.stderr
    assert [p.name for p in (tmp_path / "a").glob("*.csv")] == ["walkin_01.csv"]
    assert read_walkin(tmp_path / "a" / "walkin_01.csv").metadata["stopped"] == "microphone_stale"


@pytest.mark.parametrize(
    "args, message",
    [
        (["--start-distance", "0.2"], "must be larger than --min-distance"),
        (["--speed", "5"], "above the base's limit"),
        (["--reps", "0"], "argument --reps: 0 is out of range: give a whole number between 1 and 1000"),
    ],
)
def test_record_option_errors_exit_2(tmp_path, args, message):
    res = cli("calibrate", "record", "--out", tmp_path / "o", "--yes", *args)
    assert res.returncode == 2 and message in res.stderr, res.stderr


def test_record_refuses_to_mix_sessions(session):
    base, _, _ = session
    res = cli("calibrate", "record", "--out", base / "runs", "--yes", "--reps", 1)
    assert res.returncode == 2 and "already holds walk-in files" in res.stderr
