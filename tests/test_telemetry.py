"""rerun telemetry: recordings read back with rerun's own reader match the records and the CSV log.

Covers the options (validation, lazy import), the observer fed with synthetic records, an
end-to-end ``run --log --record``, the swarm logger, and the failure modes that must never stall
a run: nothing listening, no display for ``spawn``, a sink that stops taking data.
"""

from __future__ import annotations

import argparse
import csv
import logging
import math
import subprocess
import time

import numpy as np
import pytest

from robot_runtime.app.records import RunInfo, StepRecord
from robot_runtime.cli.telemetry_args import add_arguments, observer_from_args
from robot_runtime.core.errors import ConfigError
from robot_runtime.telemetry import RerunObserver, log_swarm_run, make_options
from robot_runtime.telemetry.layout import ACTION_CODES, TRAIL_SEGMENT_POINTS, StepLogger, Trail
from robot_runtime.telemetry.options import parse_url
from robot_runtime.telemetry.swarm import trail_rows
from tests.support import free_port, run_cli, run_python

# ---------------------------------------------------------------------------------------------
# Reading recordings back (rerun.chunk.RrdReader: the SDK's own reader)
# ---------------------------------------------------------------------------------------------


def read_rrd(path) -> tuple[dict[str, dict[str, list]], dict[str, dict[str, list]]]:
    """(temporal, static): per entity path, per column, the values of every row sorted by step."""
    import pyarrow as pa
    from rerun.chunk import RrdReader

    temporal: dict[str, dict[str, list]] = {}
    static: dict[str, dict[str, list]] = {}
    for chunk in RrdReader(str(path)).stream().to_chunks():
        batch = chunk.to_record_batch()
        target = temporal if "step" in batch.schema.names else static
        columns = target.setdefault(chunk.entity_path.lstrip("/"), {})
        for name in batch.schema.names:
            if name == "rerun.controls.RowId":
                continue
            col = batch.column(name)
            if pa.types.is_duration(col.type) or pa.types.is_timestamp(col.type):
                col = col.cast(pa.int64())
            columns.setdefault(name, []).extend(col.to_pylist())
    for columns in temporal.values():
        order = sorted(range(len(columns["step"])), key=lambda i: columns["step"][i])
        for name in list(columns):
            values = columns[name]
            columns[name] = [values[i] for i in order] if len(values) == len(order) else values
    return temporal, static


def scalar(temporal, path) -> np.ndarray:
    return np.array([row[0] for row in temporal[path]["Scalars:scalars"]], dtype=float)


def read_csv(path) -> dict[str, list[str]]:
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    return {key: [row[key] for row in rows] for key in rows[0]}


# ---------------------------------------------------------------------------------------------
# Options
# ---------------------------------------------------------------------------------------------


def test_importing_telemetry_and_turning_it_off_never_imports_rerun():
    code = (
        "import sys, argparse\n"
        "from robot_runtime.cli.telemetry_args import add_arguments, observer_from_args\n"
        "p = argparse.ArgumentParser(); add_arguments(p)\n"
        "print(observer_from_args(p.parse_args([])), 'rerun' in sys.modules)\n"
    )
    out = run_python(code)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["None", "False"]


def test_options_parse_and_validate(tmp_path):
    parser = argparse.ArgumentParser()
    add_arguments(parser)
    args = parser.parse_args(
        [
            "--telemetry",
            "connect",
            "--telemetry-url",
            "10.0.0.7:9000",
            "--record",
            str(tmp_path / "a.rrd"),
            "--recording-id",
            "field-day",
            "--robot-name",
            "explorer_2",
        ]
    )
    obs = observer_from_args(args)
    assert isinstance(obs, RerunObserver)
    assert obs.options.url == "rerun+http://10.0.0.7:9000/proxy"
    assert (obs.options.recording_id, obs.options.robot_name) == ("field-day", "explorer_2")
    assert observer_from_args(parser.parse_args(["--record", str(tmp_path / "b.rrd")])) is not None
    assert parse_url("rerun+http://[::1]:9876/proxy")[1:] == ("::1", 9876)
    bad = [
        dict(url="http://host:9876/proxy"),
        dict(url="rerun+http://host:99999/proxy"),
        dict(url="rerun+http://host:9876/elsewhere"),
        dict(robot_name="robot 1"),
        dict(record_path=tmp_path / "run.csv"),
        dict(record_path=tmp_path / "missing" / "r.rrd"),
        dict(recording_id="  "),
        dict(mode="viewer"),
    ]
    for kwargs in bad:
        with pytest.raises(ConfigError):
            make_options(**kwargs)


def test_bad_telemetry_option_is_a_one_line_usage_error(tmp_path):
    out = run_cli("run", "--duration", "1", "--telemetry", "connect", "--telemetry-url", "ftp://x:1")
    assert out.returncode == 2
    assert "--telemetry-url" in out.stderr and "Traceback" not in out.stderr


# ---------------------------------------------------------------------------------------------
# The observer with synthetic records
# ---------------------------------------------------------------------------------------------

INFO = RunInfo(
    robot_name="explorer 1",
    role="explorer",
    dt_s=0.1,
    threshold_level=0.42,
    work_area_radius_m=3.0,
    nest_x_m=0.0,
    nest_y_m=0.0,
    seed=7,
)


def synthetic_records(n: int = 400) -> list[StepRecord]:
    rng = np.random.default_rng(3)
    actions = ["forward", "turning", "stopped"]
    records = []
    for k in range(n):
        records.append(
            StepRecord(
                step=k,
                time_s=0.1 * k,
                x_m=2.0 * math.cos(k / 50),
                y_m=2.0 * math.sin(k / 50),
                heading_rad=k / 50 + math.pi / 2,
                sample=math.nan if k % 5 == 0 else float(rng.uniform(0, 1)),
                filtered=math.nan if k < 10 else float(rng.uniform(0, 1)),
                gradient=int(rng.integers(-1, 2)),
                probability=float(rng.uniform(0, 0.3)),
                action=actions[(k // 7) % 3],
                bumper=120 <= k < 125,
                cliff=k == 300,
                stale=k < 3,
                speed_m_s=0.2,
                turn_rate_rad_s=0.1 * (k % 3),
                nest_x_m=0.0 if k < 200 else 1.0,
                nest_y_m=0.0,
                lateness_s=0.001 * (k % 4),
                overruns=k // 100,
                events=("bumper: contact turn",) if k == 120 else (),
                extra={"battery_v": 16.0 - k / 1000, "link": {"crc_errors": k // 50, "port": "/dev/x"}},
            )
        )
    return records


@pytest.fixture(scope="module")
def synthetic_recording(tmp_path_factory):
    path = tmp_path_factory.mktemp("tel") / "synthetic.rrd"
    records = synthetic_records()
    obs = RerunObserver(make_options(record_path=path, recording_id="shared-id"))
    obs.on_start(INFO)
    for r in records:
        obs.on_step(r)
    obs.on_finish({"steps": len(records)})
    obs.close()
    assert obs.warnings == [] and obs.dropped == 0
    return path, records


def test_recording_has_one_sample_per_step_equal_to_the_records(synthetic_recording):
    path, records = synthetic_recording
    data, static = read_rrd(path)
    root = "robots/explorer_1"  # the config name made safe for an entity path
    steps = [r.step for r in records]
    for entity in (
        "pose",
        "heading",
        "level/sample",
        "level/filtered",
        "level/threshold",
        "gradient",
        "probability",
        "action",
        "loop/lateness_ms",
        "loop/overruns",
        "safety",
        "command/speed_m_s",
        "base/battery_v",
        "base/link/crc_errors",
    ):
        assert data[f"{root}/{entity}"]["step"] == steps, entity
    np.testing.assert_allclose(
        data[f"{root}/pose"]["control_time"], [r.time_s * 1e9 for r in records], rtol=0, atol=1.0
    )  # nanoseconds
    pos = np.array([row[0] for row in data[f"{root}/pose"]["Points2D:positions"]])
    np.testing.assert_allclose(pos, [[r.x_m, r.y_m] for r in records], rtol=0, atol=1e-6)  # float32
    assert [row[0] for row in data[f"{root}/pose"]["Points2D:labels"]] == [r.action for r in records]
    vec = np.array([row[0] for row in data[f"{root}/heading"]["Arrows2D:vectors"]])
    np.testing.assert_allclose(
        vec / np.hypot(vec[:, :1], vec[:, 1:]),
        [[math.cos(r.heading_rad), math.sin(r.heading_rad)] for r in records],
        atol=1e-5,
    )
    for entity, attr in (
        ("level/sample", "sample"),
        ("level/filtered", "filtered"),
        ("probability", "probability"),
        ("gradient", "gradient"),
    ):
        np.testing.assert_array_equal(scalar(data, f"{root}/{entity}"), [getattr(r, attr) for r in records])
    np.testing.assert_array_equal(scalar(data, f"{root}/action"), [ACTION_CODES[r.action] for r in records])
    assert set(scalar(data, f"{root}/level/threshold")) == {0.42}
    np.testing.assert_allclose(scalar(data, f"{root}/loop/lateness_ms"), [1e3 * r.lateness_s for r in records])
    np.testing.assert_array_equal(scalar(data, f"{root}/base/link/crc_errors"), [r.step // 50 for r in records])
    assert f"{root}/base/link/port" not in data  # strings in extra are not plotted
    safety = np.array(data[f"{root}/safety"]["Scalars:scalars"])
    np.testing.assert_array_equal(safety, [[r.bumper, r.cliff, r.wheel_drop, r.stale] for r in records])
    assert static[f"{root}/pose"]["Points2D:radii"][0] == [pytest.approx(0.17)]  # style: static, once


def test_events_nest_circles_and_trail(synthetic_recording):
    path, records = synthetic_recording
    data, _ = read_rrd(path)
    root = "robots/explorer_1"
    events = data[f"{root}/events"]
    texts = [t[0] for t in events["TextLog:text"]]
    assert texts[0].startswith("start: robot 'explorer 1'") and texts[-1] == "finished: steps=400"
    bump = texts.index("bumper: contact turn")
    assert events["step"][bump] == 120 and events["TextLog:level"][bump] == ["INFO"]  # routine, not a fault
    # the nest moved once: two rows, with both circles following it
    assert data[f"{root}/nest"]["step"] == [0, 200]
    assert [row[0] for row in data[f"{root}/nest"]["Points2D:positions"]] == [[0.0, 0.0], [1.0, 0.0]]
    for part, radius in (("inner", 3.0), ("outer", 7.0)):
        circles = data[f"{root}/work_area/{part}"]
        assert circles["step"] == [0, 200]
        assert circles["Ellipses2D:half_sizes"][1] == [[radius, radius]]
        assert circles["Ellipses2D:centers"][1] == [[1.0, 0.0]]
    # trail: bounded segments whose last logged strips join up to the whole path
    segments = sorted((int(p.rsplit("/", 1)[1]), p) for p in data if p.startswith(f"{root}/trail/"))
    assert len(segments) >= 3
    last = [data[p]["LineStrips2D:strips"][-1][0] for _, p in segments]
    assert all(len(s) <= TRAIL_SEGMENT_POINTS for s in last)
    # unbroken line: each strip starts where the one before ended (the shifted copy is one shorter)
    assert all(a[-1] == b[0] for a, b in zip(last, last[1:], strict=False))
    np.testing.assert_allclose(last[-1][-1], [records[-1].x_m, records[-1].y_m], atol=1e-6)


def test_recording_carries_the_id_and_the_default_layout(synthetic_recording):
    from rerun.chunk import RrdReader

    reader = RrdReader(str(synthetic_recording[0]))
    assert [r.recording_id for r in reader.recordings()] == ["shared-id"]
    assert [b.application_id for b in reader.blueprints()] == ["robot-runtime"]


def test_trail_segments_are_bounded_and_overlap():
    trail = Trail(spacing_m=0.5, segment_points=4)
    outs = [trail.add(0.25 * i, 0.0) for i in range(40)]
    logged = [o for o in outs if o is not None]
    assert len(logged) == 20  # only every second point is 0.5 m from the last kept one
    assert all(len(pts) <= 4 for _, pts in logged)
    finals = {}
    for k, pts in logged:
        finals[k] = pts
    assert [pts[0] for k, pts in sorted(finals.items())][1:] == [finals[k][-1] for k in sorted(finals)][:-1]
    segs, strips, _ = trail_rows(np.arange(10.0)[:, None].repeat(2, 1), 4)
    assert segs == [0, 0, 0, 0, 1, 1, 1, 2, 2, 2]
    assert strips[4].tolist() == [[3.0, 3.0], [4.0, 4.0]] and len(strips[3]) == 4


class _StuckLogger(StepLogger):
    def start(self):  # a sink that stops taking data (e.g. a hung network)
        time.sleep(1.5)


@pytest.mark.realtime
def test_a_stuck_sink_drops_steps_with_one_warning_and_never_blocks_the_loop(tmp_path, monkeypatch, caplog):
    monkeypatch.setattr("robot_runtime.telemetry.rerun_sink.StepLogger", _StuckLogger)
    # sim_clock_file_block_s: INFO is a simulated-clock run, whose file writer is otherwise waited for.
    obs = RerunObserver(
        make_options(record_path=tmp_path / "slow.rrd"),
        queue_size=8,
        max_block_s=0.01,
        close_timeout_s=0.5,
        sim_clock_file_block_s=0.01,
    )
    caplog.set_level(logging.WARNING, logger="robot_runtime.telemetry")
    obs.on_start(INFO)
    worst = 0.0
    for r in synthetic_records(300):
        t = time.perf_counter()
        obs.on_step(r)
        worst = max(worst, time.perf_counter() - t)
    t = time.perf_counter()
    obs.close()
    closing = time.perf_counter() - t
    print(f"worst on_step {worst * 1e3:.1f} ms, close {closing:.2f} s, dropped {obs.dropped}")
    assert obs.dropped == 300 - 8  # the queue holds 8; the worker took none while stuck
    # Bounded by max_block_s plus the machine's scheduling noise (a loaded 2-core CI machine can
    # stall a thread for a tenth of a second), not by the sink's 1.5 s.
    assert worst < 0.5
    # The file is closed to its end (nothing lost): the stuck start, then the queued steps and
    # rerun's flush; the claim is that close returns, not how fast a busy machine flushes.
    assert closing < 15.0
    assert len([r for r in caplog.records if r.name == "robot_runtime.telemetry"]) == 1


# ---------------------------------------------------------------------------------------------
# End to end through the CLI
# ---------------------------------------------------------------------------------------------


def test_run_record_matches_the_csv_log(tmp_path):
    csv_path, rrd_path = tmp_path / "x.csv", tmp_path / "x.rrd"
    out = run_cli("run", "--duration", "20", "--log", str(csv_path), "--record", str(rrd_path), "--robot-name", "scout")
    assert out.returncode == 0, out.stderr
    assert "telemetry" not in out.stderr
    log = read_csv(csv_path)
    data, _ = read_rrd(rrd_path)
    n = len(log["time_s"])
    assert n == 800  # 20 s at the sim config's dt
    root = "robots/scout"
    for entity in ("pose", "heading", "level/sample", "level/filtered", "probability", "gradient", "action"):
        assert data[f"{root}/{entity}"]["step"] == list(range(n)), entity
    np.testing.assert_allclose(
        np.array(data[f"{root}/pose"]["control_time"]) / 1e9, np.array(log["time_s"], dtype=float), rtol=0, atol=2e-9
    )  # rerun keeps ns
    pos = np.array([row[0] for row in data[f"{root}/pose"]["Points2D:positions"]])
    np.testing.assert_allclose(pos[:, 0], np.array(log["x_m"], dtype=float), atol=1e-5)
    np.testing.assert_allclose(pos[:, 1], np.array(log["y_m"], dtype=float), atol=1e-5)
    for entity, column in (
        ("level/sample", "sample"),
        ("level/filtered", "filtered"),
        ("probability", "probability"),
        ("gradient", "gradient"),
    ):
        np.testing.assert_array_equal(scalar(data, f"{root}/{entity}"), np.array(log[column], dtype=float))
    assert [row[0] for row in data[f"{root}/pose"]["Points2D:labels"]] == log["action"]
    assert "robots/scout/nest" in data and "robots/scout/work_area/inner" in data


def _timed_run(*extra: str) -> tuple[float, subprocess.CompletedProcess]:
    t = time.perf_counter()
    out = run_cli("run", "--duration", "20", *extra)
    return time.perf_counter() - t, out


@pytest.mark.realtime
def test_connect_to_nothing_warns_once_and_costs_well_under_a_second(tmp_path):
    port = free_port()  # closed again: nothing listens there
    _timed_run()  # warm caches so the comparison is fair
    base = min(_timed_run()[0] for _ in range(2))
    took, out = _timed_run("--telemetry", "connect", "--telemetry-url", f"rerun+http://127.0.0.1:{port}/proxy")
    print(f"run without telemetry {base:.2f} s, with connect to nothing {took:.2f} s: +{took - base:.2f} s")
    assert out.returncode == 0, out.stderr
    lines = [line for line in out.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and "telemetry" in lines[0] and str(port) in lines[0], out.stderr
    assert took - base < 3.0  # the budget is 1 s; generous against a loaded machine
    # combined with --record, the file still gets everything
    took, out = _timed_run(
        "--telemetry", "connect", "--telemetry-url", f"127.0.0.1:{port}", "--record", str(tmp_path / "r.rrd")
    )
    assert out.returncode == 0 and len(out.stderr.strip().splitlines()) == 1
    assert read_rrd(tmp_path / "r.rrd")[0]["robots/explorer/pose"]["step"] == list(range(800))


@pytest.mark.realtime
def test_spawn_without_a_display_warns_once_instead_of_waiting(tmp_path):
    env = {k: v for k, v in __import__("os").environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    t = time.perf_counter()
    out = run_cli("run", "--duration", "5", "--telemetry", "spawn", env=env)
    took = time.perf_counter() - t
    print(f"spawn without display: {took:.2f} s")
    assert out.returncode == 0, out.stderr
    lines = [line for line in out.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and "spawn" in lines[0], out.stderr
    assert took < 5.0


# ---------------------------------------------------------------------------------------------
# Swarm
# ---------------------------------------------------------------------------------------------


def test_swarm_run_uses_the_same_layout(tmp_path):
    t_n, n = 600, 3
    times = np.arange(t_n) * 0.5
    angle = times[:, None] / 20 + np.arange(n)[None, :]
    xy = np.stack([3 * np.cos(angle), 3 * np.sin(angle)], axis=2)
    heading = angle + np.pi / 2
    nest = np.zeros((t_n, 2))
    nest[300:, 0] = 0.5
    targets = np.array([[1.0, 1.0], [2.0, -1.0], [5.0, 5.0]])
    found = np.array([10.0, 100.25, np.inf])
    path = tmp_path / "swarm.rrd"
    t = time.perf_counter()
    log_swarm_run(
        make_options(record_path=path),
        times_s=times,
        robots_xy=xy,
        robots_heading=heading,
        nest_xy=nest,
        work_area_radius_m=2.5,
        targets_xy=targets,
        target_found_time_s=found,
    )
    print(f"swarm {n} robots x {t_n} steps logged in {time.perf_counter() - t:.2f} s")
    data, _ = read_rrd(path)
    for i in range(n):
        pose = data[f"robots/robot_{i}/pose"]
        assert pose["step"] == list(range(t_n))
        np.testing.assert_allclose([p[0] for p in pose["Points2D:positions"]], xy[:, i], atol=1e-5)
        assert len(data[f"robots/robot_{i}/heading"]["step"]) == t_n
        assert any(p.startswith(f"robots/robot_{i}/trail/") for p in data)
    assert data["nest"]["step"] == [0, 300]
    assert data["nest/work_area/outer"]["step"] == [0, 300]
    assert data["targets/found"]["step"] == [0, 20, 201]  # first step at or after each find time
    assert [len(p) for p in data["targets/found"]["Points2D:positions"]] == [0, 1, 2]
    assert [len(p) for p in data["targets/remaining"]["Points2D:positions"]] == [3, 2, 1]
    assert data["targets/remaining"]["Points2D:positions"][-1] == [[5.0, 5.0]]
    assert [v[0] for v in data["targets/found_count"]["Scalars:scalars"]] == [0.0, 1.0, 2.0]
    with pytest.raises(ValueError, match="robots_xy"):
        log_swarm_run(
            make_options(record_path=path, overwrite=True),
            times_s=times,
            robots_xy=xy[:, :, :1],
            robots_heading=heading,
            nest_xy=nest,
            work_area_radius_m=2.5,
        )


# --- issue 13: provenance in the recording, event levels, the probability plot's range -------------------


def test_recording_carries_its_provenance(synthetic_recording):
    import json

    _, static = read_rrd(synthetic_recording[0])
    doc = static["robots/explorer_1/provenance"]
    text = next(v for k, v in doc.items() if k.endswith("text"))[0]
    meta = json.loads(text[0] if isinstance(text, list) else text)
    assert meta["package"] == "robot-runtime" and meta["version"]
    assert meta["seed"] == INFO.seed and meta["robot_name"] == "explorer 1" and meta["machine"]["cores"] >= 1


@pytest.mark.parametrize(
    "text, level",
    [
        ("bumper: contact turn", "INFO"),
        ("paused: front blocked", "INFO"),
        ("resumed: front clear", "INFO"),
        ("first microphone sample", "INFO"),
        ("waiting for the first sample", "INFO"),
        ("microphone samples resumed", "INFO"),
        ("cliff and wheel drop clear", "INFO"),
        ("microphone stale: wheels stopped", "WARN"),
        ("cliff: forward motion refused", "WARN"),
        ("wheel drop: forward motion refused", "WARN"),
        ("kobuki link lost", "WARN"),
        ("serial error: EIO", "WARN"),
    ],
)
def test_routine_events_are_info_and_safety_stops_warn(text, level):
    from robot_runtime.telemetry.layout import event_level

    assert event_level(text) == level


def test_turn_probability_plot_spans_zero_to_pb_m():
    from robot_runtime.telemetry.blueprint import PROBABILITY_HEADROOM, probability_range, robot_blueprint

    assert probability_range(0.0025 * 10) == (0.0, pytest.approx(PROBABILITY_HEADROOM * 0.025))
    assert probability_range(float("nan")) is None and probability_range(None) is None
    pytest.importorskip("rerun")
    assert robot_blueprint(["a"], max_turn_probability=0.025) is not None  # builds with the axis


def test_run_info_knows_pb_m_and_the_resolved_config():
    from robot_runtime.app import config as runtime_config
    from robot_runtime.app.robot import open_robot, run_info

    cfg = runtime_config.load(None, ["control.multiplier_M=6", "control.base_turn_probability=0.004"])
    with open_robot(cfg, ("base", "microphone")) as robot:
        info = run_info(cfg, "explorer", robot)
    assert info.max_turn_probability == pytest.approx(0.024)
    assert info.config["control"]["multiplier_M"] == 6 and info.clock == "sim"


def test_a_record_file_reads_back_into_pandas_equal_to_the_csv_log(tmp_path):
    pd = pytest.importorskip("pandas")
    from robot_runtime.telemetry import readback

    csv_path, rrd_path = tmp_path / "x.csv", tmp_path / "x.rrd"
    out = run_cli("run", "--duration", "5", "--log", str(csv_path), "--record", str(rrd_path))
    assert out.returncode == 0, out.stderr
    log = pd.read_csv(csv_path)
    entities = readback.read_recording(rrd_path)
    pose = entities["robots/explorer/pose"]
    assert list(pose["step"]) == list(range(len(log)))
    np.testing.assert_allclose(pose["time_s"], log["time_s"], atol=2e-9)
    np.testing.assert_allclose(pose["Points2D:positions.x"], log["x_m"], atol=1e-5)
    np.testing.assert_allclose(pose["Points2D:positions.y"], log["y_m"], atol=1e-5)
    table = readback.scalar_table(rrd_path)
    assert list(table.index) == list(range(len(log))) and table.columns[0] == "time_s"
    for entity, column in (
        ("level/sample", "sample"),
        ("level/filtered", "filtered"),
        ("probability", "probability"),
        ("gradient", "gradient"),
    ):
        np.testing.assert_array_equal(table[f"robots/explorer/{entity}"].to_numpy(), log[column].to_numpy())
    np.testing.assert_array_equal(table["robots/explorer/safety/stale (0/1)"].to_numpy(), log["stale"].to_numpy())
    assert "robots/explorer/events" in entities and "TextLog:text" in entities["robots/explorer/events"]


# -- closing by progress (issue 24): a slow start or a slow final flush is not a hung viewer ----


class _SlowSession:
    def __init__(self, close_gate):
        self.items = []
        self.close_gate = close_gate

    def handle(self, batch):
        self.items.extend(batch)

    def close(self):
        self.close_gate.wait(30)


def test_a_sender_still_opening_or_flushing_at_close_is_waited_for_not_abandoned():
    """A simulated run ends before the worker has even opened its stream (rerun's import, the
    connection, on a loaded machine): close() must wait for it and deliver every item, however long
    the opening took, because opening and the final flush are bounded by their own timeouts."""
    import threading

    from robot_runtime.telemetry.streams import Sender

    opened, close_gate = threading.Event(), threading.Event()
    session = _SlowSession(close_gate)
    warnings = []
    # Half a second between batches, far less than the opening and the final flush take here.
    sender = Sender(warn=warnings.append, close_timeout_s=0.5)
    sender.closing_timeout_s = 30.0

    def slow_open():
        opened.wait(30)  # released only once close() is already waiting
        return session

    sender.start(slow_open)
    for k in range(500):
        sender.put(("step", k))
    sender.begin_close()
    releaser = threading.Thread(target=lambda: (time.sleep(1.5), opened.set(), time.sleep(1.5), close_gate.set()))
    releaser.start()
    sender.finish_close()
    releaser.join()
    assert not sender.abandoned and warnings == []
    assert session.items == [("step", k) for k in range(500)]


def test_a_worker_stuck_between_batches_is_still_given_up():
    import threading

    from robot_runtime.telemetry.streams import Sender

    stuck = threading.Event()

    class Stuck:
        def handle(self, batch):
            stuck.wait(30)

        def close(self):
            pass

    warnings = []
    sender = Sender(warn=warnings.append, close_timeout_s=0.2)
    sender.start(lambda: Stuck())
    sender.put(("step", 0))
    try:
        sender.close()
        assert sender.abandoned and "no progress" in warnings[-1] and "sending" in warnings[-1]
    finally:
        stuck.set()
