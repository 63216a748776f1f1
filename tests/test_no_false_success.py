"""No false success: an output that misses data makes the command exit 1 and say what was lost.

Covers the per-step CSV log (a full disk mid-run, ``/dev/full``, an existing file without
``--force``), the ``--record`` file (a sink that fails, a file rerun cannot create), the swarm's
and the calibration's result files, and the walk-in CSV. Failures are injected in-process (a file
object that fills up after so many bytes, a logger that raises), so nothing here depends on timing
or on a real full disk.
"""

from __future__ import annotations

import errno
import io
import json
from pathlib import Path

import pytest

from robot_runtime.app import observers
from robot_runtime.app.observers import CsvLog
from robot_runtime.app.records import CSV_COLUMNS, StepRecord
from robot_runtime.cli import main
from robot_runtime.core.errors import ConfigError, OutputError
from tests.support import run_main


class FillingFile(io.FileIO):
    """A real file that takes ``room`` bytes and then fails like a full disk (after a partial write)."""

    room = 0

    def write(self, data) -> int:
        left = FillingFile.room - self.tell()
        if left <= 0:
            raise OSError(errno.ENOSPC, "No space left on device")
        if len(data) > left:  # the kernel writes what fits, the next call fails
            return super().write(bytes(data[:left]))
        return super().write(data)


@pytest.fixture
def disk_with_room(monkeypatch):
    """``disk_with_room(n)``: every CSV log opened from now on fills up after ``n`` bytes."""

    def set_room(n: int) -> None:
        FillingFile.room = n
        monkeypatch.setattr(observers, "open", lambda path, mode, buffering=-1: FillingFile(path, "w"), raising=False)

    return set_room


def record(k: int) -> StepRecord:
    return StepRecord(
        step=k,
        time_s=0.025 * k,
        x_m=1.0,
        y_m=2.0,
        heading_rad=0.5,
        sample=90.0,
        filtered=91.0,
        gradient=1,
        probability=0.0025,
        action="forward",
    )


# ---------------------------------------------------------------------------------------------
# The CSV log
# ---------------------------------------------------------------------------------------------


def test_a_full_disk_cuts_the_log_back_to_whole_rows_and_counts_only_those(tmp_path, disk_with_room):
    disk_with_room(20_000)
    log = CsvLog(tmp_path / "run.csv", chunk_rows=50)
    for k in range(1000):
        log.on_step(record(k))
    log.close()
    lines = (tmp_path / "run.csv").read_text().splitlines()
    assert lines[0].split(",") == list(CSV_COLUMNS)
    assert len(lines) - 1 == log.rows and 0 < log.rows < 1000 and log.rows % 50 == 0
    assert all(line.count(",") == len(CSV_COLUMNS) - 1 for line in lines)  # no half row at the end
    assert log.attempted == 1000
    assert f"only {log.rows} of 1000 rows" in log.loss() and "No space left on device" in log.loss()


def test_a_log_that_holds_every_row_reports_no_loss(tmp_path):
    log = CsvLog(tmp_path / "run.csv", chunk_rows=7)
    for k in range(100):
        log.on_step(record(k))
    log.close()
    assert log.rows == 100 and log.loss() is None
    assert len((tmp_path / "run.csv").read_text().splitlines()) == 101


def test_a_log_that_cannot_take_its_header_is_refused_before_the_run(tmp_path, disk_with_room):
    disk_with_room(10)
    with pytest.raises(ConfigError, match="No space left on device"):
        CsvLog(tmp_path / "run.csv")


def test_run_with_a_disk_that_fills_up_exits_1_and_says_how_many_rows_the_file_holds(tmp_path, capsys, disk_with_room):
    disk_with_room(100_000)
    path = tmp_path / "run.csv"
    status, out, err = run_main(capsys, "run", "--duration", "60", "--log", path)
    rows = len(path.read_text().splitlines()) - 1
    assert status == 1
    assert 0 < rows < 2400
    assert f"log: {path} ({rows} rows)" in out  # the summary counts what the file holds
    assert f"only {rows} of 2400 rows were written (No space left on device)" in err


@pytest.mark.skipif(not Path("/dev/full").exists(), reason="no /dev/full on this system")
def test_run_log_to_dev_full_is_refused_before_the_robot_moves(capsys):
    status, out, err = run_main(capsys, "run", "--duration", "10", "--log", "/dev/full")
    assert status == 2 and out == ""
    # A device is no place for a log (a real file on a full disk is tested below).
    assert err.strip() == "robot-runtime: configuration error: --log: '/dev/full' is a device, not a file"


def test_an_existing_log_is_kept_unless_force(tmp_path, capsys):
    path = tmp_path / "run.csv"
    path.write_text("an earlier run\n")
    status, _, err = run_main(capsys, "run", "--duration", "2", "--log", path)
    assert status == 2 and "already exists: add --force" in err
    assert path.read_text() == "an earlier run\n"
    status, out, _ = run_main(capsys, "run", "--duration", "2", "--log", path, "--force")
    assert status == 0 and "(80 rows)" in out and len(path.read_text().splitlines()) == 81


# ---------------------------------------------------------------------------------------------
# The --record file
# ---------------------------------------------------------------------------------------------


class FailingLogger:
    """Stands in for ``layout.StepLogger``: every batch of steps fails to log."""

    def __init__(self, *args, **kwargs) -> None:
        pass

    def start(self) -> None:
        pass

    def steps(self, records) -> None:
        if records:
            raise RuntimeError("the sink refused the batch")

    def finish(self, summary) -> None:
        pass


def test_a_recording_that_misses_steps_makes_run_exit_1(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr("robot_runtime.telemetry.rerun_sink.StepLogger", FailingLogger)
    path = tmp_path / "run.rrd"
    status, _, err = run_main(capsys, "run", "--duration", "5", "--record", path)
    assert status == 1
    assert f"the recording {path} is incomplete" in err and "failed to log (RuntimeError" in err


def test_a_recording_rerun_cannot_create_makes_run_exit_1(tmp_path, capsys, monkeypatch):
    def refuse(options, **kwargs):
        raise OutputError(f"cannot write the recording {options.record_path}: the disk is read-only")

    monkeypatch.setattr("robot_runtime.telemetry.rerun_sink.open_stream", refuse)
    path = tmp_path / "run.rrd"
    status, _, err = run_main(capsys, "run", "--duration", "5", "--record", path)
    assert status == 1 and f"the recording {path} could not be written" in err and "read-only" in err


def test_a_complete_recording_is_no_problem(tmp_path, capsys):
    path = tmp_path / "run.rrd"
    status, _, err = run_main(capsys, "run", "--duration", "5", "--record", path)
    assert status == 0, err
    assert path.stat().st_size > 0


def test_an_existing_recording_is_kept_unless_force(tmp_path, capsys):
    path = tmp_path / "run.rrd"
    path.write_bytes(b"earlier")
    status, _, err = run_main(capsys, "nest", "--duration", "2", "--record", path)
    assert status == 2 and "--record" in err and "--force" in err and path.read_bytes() == b"earlier"


# ---------------------------------------------------------------------------------------------
# Result files of the simulator and the calibration, and the walk-in CSV
# ---------------------------------------------------------------------------------------------


def full_disk(*args, **kwargs):
    raise OSError(errno.ENOSPC, "No space left on device")


def test_swarm_json_that_cannot_be_written_exits_1(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(Path, "write_text", full_disk)
    status, out, err = run_main(capsys, "swarm", "--reps", "2", "--set", "swarm.duration_s=10", "--out", tmp_path)
    assert status == 1 and "robots within d_r" in out  # the numbers are shown, the file is not claimed
    assert (
        err.strip().splitlines()[-1] == f"robot-runtime: could not write the results into {tmp_path}: "
        "No space left on device"
    )


@pytest.fixture
def walkins(tmp_path):
    from robot_runtime.calibration.walkin_csv import WalkinWriter
    from robot_runtime.model.sound_model import SoundModel

    model = SoundModel()
    for run in (1, 2):
        with WalkinWriter(tmp_path / f"walkin_{run:02d}.csv", {"run": run}) as writer:
            for k in range(300):
                d = 15.0 - 0.049 * k
                writer.write(0.025 * k, d, float(model.level(d)) * (1 + 0.01 * ((k * 7 + run) % 5 - 2)))
    return tmp_path


def test_a_sound_model_that_cannot_be_written_exits_1(walkins, capsys, monkeypatch):
    monkeypatch.setattr(Path, "write_text", full_disk)
    out_path = walkins / "model.yaml"
    status, _, err = run_main(capsys, "calibrate", "fit", walkins, "--out", out_path)
    assert status == 1 and f"could not write {out_path}: No space left on device" in err


def test_an_existing_sound_model_is_kept_unless_force(walkins, capsys):
    out_path = walkins / "model.yaml"
    out_path.write_text("mine\n")
    status, _, err = run_main(capsys, "calibrate", "fit", walkins, "--out", out_path)
    assert status == 2 and "--force" in err and out_path.read_text() == "mine\n"
    status, _, err = run_main(capsys, "calibrate", "fit", walkins, "--out", out_path, "--force")
    assert status == 0, err
    assert out_path.read_text() != "mine\n"


class RowsThenFull:
    """Wraps a walk-in file: the 101st data row fails like a full disk."""

    def __init__(self, file) -> None:
        self.file = file
        self.rows = 0

    def write(self, text: str) -> int:
        if text[:1].isdigit():
            self.rows += 1
            if self.rows > 100:
                raise OSError(errno.ENOSPC, "No space left on device")
        return self.file.write(text)

    def __getattr__(self, name):
        return getattr(self.file, name)


def test_a_walkin_that_cannot_be_written_stops_the_run_and_exits_1(tmp_path, capsys, monkeypatch):
    from robot_runtime.calibration import walkin_csv

    real_init = walkin_csv.WalkinWriter.__init__

    def init(self, *args, **kwargs):
        real_init(self, *args, **kwargs)
        self._file = RowsThenFull(self._file)

    monkeypatch.setattr(walkin_csv.WalkinWriter, "__init__", init)
    status, out, err = run_main(
        capsys, "calibrate", "record", "--out", tmp_path / "w", "--reps", "2", "--yes", "--start-distance", "5"
    )
    assert status == 1
    assert "could not write row 101 of the walk-in file" in err and "at most the first 80 of 100 rows" in err
    assert "run 1:" not in out  # the run is not reported as recorded


# ---------------------------------------------------------------------------------------------
# kobuki decode: the streamed JSON is exactly json.dumps of the whole result
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("extra", [[], ["--commands"]])
def test_streamed_decode_output_is_the_json_it_always_was(tmp_path, capsys, extra):
    from robot_runtime.drivers.kobuki import codec

    if extra:
        data = codec.frame(codec.base_control(200, 0)) + b"\xaa\x55\x02" + codec.frame(codec.sound(826, 100))
    else:
        data = (
            b"\x01\xaa"
            + codec.frame(codec.fb_inertial(100, 5))
            + b"\xaa\x55\xff"
            + codec.frame(codec.fb_cliff_adc(1, 2, 3), codec.fb_current(4, 5))
        )
    capture = tmp_path / "capture.bin"
    capture.write_bytes(data)
    status, out, _ = run_main(capsys, "kobuki", "decode", "--file", capture, *extra)
    assert status == 0
    parsed = json.loads(out)
    assert out == json.dumps(parsed, indent=1) + "\n"
    assert parsed["frame_count"] == 2 and len(parsed["frames"]) == 2
    status, empty, _ = run_main(capsys, "kobuki", "decode", "00", "01")
    assert empty == json.dumps(json.loads(empty), indent=1) + "\n" and json.loads(empty)["frames"] == []


def test_decode_file_memory_does_not_grow_with_the_capture(tmp_path, monkeypatch, capsys):
    """The old decoder held the whole file and every frame's JSON: about 145 times the file (measured)."""
    import os
    import sys
    import tracemalloc

    from robot_runtime.drivers.kobuki import codec

    frame = codec.frame(codec.fb_inertial(100, 5), codec.fb_cliff_adc(1, 2, 3), codec.fb_current(4, 5))
    capture = tmp_path / "capture.bin"
    capture.write_bytes(frame * 10)
    with open(os.devnull, "w") as sink:
        monkeypatch.setattr(sys, "stdout", sink)
        assert main(["kobuki", "decode", "--file", str(capture)]) == 0  # what it imports is not the capture's
        capture.write_bytes(frame * (300_000 // len(frame)))  # 0.3 MB of frames
        tracemalloc.start()
        try:
            assert main(["kobuki", "decode", "--file", str(capture)]) == 0
            _, peak = tracemalloc.get_traced_memory()
        finally:
            tracemalloc.stop()
            monkeypatch.undo()
    print(f"decode of a 0.3 MB capture: peak Python allocations {peak / 1e6:.2f} MB")
    assert peak < 4_000_000  # measured 2.3 MB, the same for 0.25 MB and 2 MB captures (was 40 MB)


# -- issue 24 ---------------------------------------------------------------------------------


def test_a_recording_that_holds_nothing_exits_1(tmp_path, repo_root):
    """rerun's own off switch, set behind the start-up check's back: the file stays empty or missing."""
    pytest.importorskip("rerun")
    import os
    import subprocess
    import sys

    record = tmp_path / "run.rrd"
    code = (
        "import sys, os\n"
        "from robot_runtime.telemetry import options\n"
        "options._check_rerun_enabled = lambda option: None\n"
        "os.environ['RERUN'] = 'off'\n"
        "from robot_runtime.cli import main\n"
        "sys.exit(main(sys.argv[1:]))\n"
    )
    res = subprocess.run(
        [sys.executable, "-c", code, "run", "--duration", "5", "--record", str(record)],
        cwd=repo_root,
        capture_output=True,
        text=True,
        timeout=120,
        env={**os.environ},
    )
    assert res.returncode == 1, res.stderr
    assert f"robot-runtime: the recording {record} holds nothing" in res.stderr
