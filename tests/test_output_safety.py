"""Outputs that cannot collide (issue 24): one writer per file or results folder, no output that is
an input, another output, a sidecar that exists, a FIFO or a dangling link; no zero-byte leftovers.

A second writer is played by a real second process where it matters (the lock is the kernel's
``flock``, which one process cannot contend with itself) and by ``OutputLock`` held in the test
process otherwise; every refusal is one line and exit status 2, checked before any work.
"""

from __future__ import annotations

import errno
import os
import subprocess
import sys
from pathlib import Path

import pytest
from test_calibration_cli import write_runs

from robot_runtime.core.files import FOLDER_LOCK_NAME, OutputBusyError, OutputLock
from robot_runtime.swarm import results
from tests.support import ROOT, run_cli, run_main


def refused(status, err, *words) -> str:
    assert "Traceback" not in err, err
    assert status == 2, err
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1, err
    assert all(w in lines[0] for w in words), lines[0]
    return lines[0]


# -- the lock ----------------------------------------------------------------------------------

HOLD = """
import sys
from robot_runtime.core.files import OutputLock
lock = OutputLock(sys.argv[1], folder=sys.argv[2] == "folder").acquire()
print("held", flush=True)
sys.stdin.read()
"""


@pytest.fixture
def other_process():
    """Start a second process that holds the lock on a path until the test ends."""
    procs = []

    def hold(path, folder=False):
        proc = subprocess.Popen(
            [sys.executable, "-c", HOLD, str(path), "folder" if folder else "file"],
            cwd=ROOT,
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            text=True,
        )
        assert proc.stdout.readline().strip() == "held"
        procs.append(proc)
        return proc

    yield hold
    for proc in procs:
        proc.stdin.close()
        proc.wait(30)


def test_a_lock_held_by_another_process_is_refused_with_its_pid(tmp_path, other_process):
    target = tmp_path / "run.csv"
    holder = other_process(target)
    with pytest.raises(OutputBusyError, match=f"pid {holder.pid}"):
        OutputLock(target).acquire()
    assert not target.exists()  # the refused writer created nothing


def test_a_lock_is_given_back_and_leaves_no_lock_file(tmp_path):
    target = tmp_path / "run.csv"
    with OutputLock(target):
        assert (tmp_path / ".run.csv.lock").exists()
    assert list(tmp_path.iterdir()) == []
    with OutputLock(target):  # and can be taken again
        pass


def test_two_runs_with_the_same_log_the_second_is_refused(tmp_path, other_process):
    log = tmp_path / "run.csv"
    other_process(log)
    res = run_cli("run", "--duration", "5", "--log", log, "--force")
    refused(res.returncode, res.stderr, "--log", "is writing", str(log))
    assert not log.exists()


def test_two_reproduce_into_the_same_out_the_second_is_refused(tmp_path, other_process):
    folder = results.result_dir(tmp_path, "containment", 1)
    folder.mkdir(parents=True)
    other_process(folder, folder=True)
    res = run_cli("reproduce", "containment", "--out", tmp_path, "--reps", "2", "--force")
    refused(res.returncode, res.stderr, "is writing", str(folder))
    assert sorted(p.name for p in folder.iterdir()) == [FOLDER_LOCK_NAME]  # only the holder's lock


def test_claim_dir_holds_the_folder_until_released(tmp_path):
    folder = tmp_path / "study"
    results.claim_dir(folder, "study")
    try:
        assert (folder / FOLDER_LOCK_NAME).exists()
        code = (
            "import sys; from robot_runtime.swarm import results\n"
            "try:\n    results.claim_dir(sys.argv[1], 'study')\n"
            "except Exception as err:\n    print(err)\n"
        )
        res = subprocess.run([sys.executable, "-c", code, str(folder)], cwd=ROOT, capture_output=True, text=True)
        assert f"pid {os.getpid()}" in res.stdout and "is writing" in res.stdout
    finally:
        results.release_dir(folder)
    assert not (folder / FOLDER_LOCK_NAME).exists()


def test_a_command_run_in_process_gives_its_locks_back(tmp_path, capsys):
    log = tmp_path / "run.csv"
    status, _, err = run_main(capsys, "run", "--duration", "5", "--log", log)
    assert status == 0, err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.csv", "run.meta.json"]


# -- outputs that are inputs, other outputs, sidecars, FIFOs, links ----------------------------


def test_run_log_naming_the_configuration_file_is_refused(tmp_path, capsys):
    config = tmp_path / "my.yaml"
    config.write_text("run: {duration_s: 5}\n")
    status, _, err = run_main(capsys, "run", "--config", config, "--log", config, "--force")
    refused(status, err, "--log", "the configuration file")
    assert config.read_text() == "run: {duration_s: 5}\n"


def test_run_log_over_an_existing_sidecar_needs_force(tmp_path, capsys):
    (tmp_path / "run.meta.json").write_text("{}")
    status, _, err = run_main(capsys, "run", "--duration", "5", "--log", tmp_path / "run.csv")
    refused(status, err, "--log's sidecar", "run.meta.json", "--force")
    assert (tmp_path / "run.meta.json").read_text() == "{}"


def test_log_and_record_naming_the_same_file_are_refused(tmp_path, capsys):
    pytest.importorskip("rerun")
    same = tmp_path / "x.rrd"
    status, _, err = run_main(capsys, "run", "--duration", "5", "--log", same, "--record", same)
    refused(status, err, "--log and --record name the same file")


def test_calibrate_fit_out_naming_an_input_is_refused(tmp_path):
    paths = write_runs(tmp_path, runs=2)
    before = paths[0].read_bytes()
    res = run_cli("calibrate", "fit", *paths, "--out", paths[0], "--force")
    refused(res.returncode, res.stderr, "--out", "walk-in file")
    assert paths[0].read_bytes() == before


@pytest.mark.parametrize("option", ["--log", "--record"])
@pytest.mark.parametrize("kind", ["fifo", "dangling-link"])
def test_a_fifo_or_a_dangling_link_as_output_is_refused(tmp_path, capsys, option, kind):
    if option == "--record":
        pytest.importorskip("rerun")
    path = tmp_path / ("out.rrd" if option == "--record" else "out.csv")
    target = tmp_path / "elsewhere.csv"
    if kind == "fifo":
        os.mkfifo(path)
    else:
        os.symlink(target, path)
    status, _, err = run_main(capsys, "run", "--duration", "5", option, path)
    refused(status, err, option, "pipe" if kind == "fifo" else "symbolic link")
    assert not target.exists()


def test_a_spy_url_over_an_existing_file_is_refused(tmp_path, capsys):
    traffic = tmp_path / "traffic.txt"
    traffic.write_text("earlier traffic\n")
    status, _, err = run_main(
        capsys,
        "run",
        "--clock",
        "wall",
        "--set",
        "control.turn_mode=rotate",
        "--set",
        f"backends.base={{backend: kobuki, port: 'spy://{tmp_path}/k?file={traffic}'}}",
    )
    refused(status, err, "spy://", "already exists")
    assert traffic.read_text() == "earlier traffic\n"


# -- no zero-byte file after a failure ----------------------------------------------------------


def test_calibrate_fit_on_a_full_disk_leaves_no_file(tmp_path, capsys, monkeypatch):
    from robot_runtime.calibration import model_file

    (tmp_path / "runs").mkdir()
    paths = write_runs(tmp_path / "runs", runs=2)
    out = tmp_path / "model.yaml"

    def full_disk(path, model, fit=None):
        Path(path).write_bytes(b"")  # opened and truncated, then the disk is full
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(model_file, "write_sound_model", full_disk)
    status, _, err = run_main(capsys, "calibrate", "fit", *paths, "--out", out)
    assert status == 1 and "No space left on device" in err, err
    assert not out.exists()


def test_a_walkin_without_its_end_marker_is_fitted_with_a_warning_naming_it(tmp_path):
    paths = write_runs(tmp_path, runs=3)
    for p in paths[:2]:  # the recorder writes the marker at the end of a run
        with open(p, "a") as fh:
            fh.write("# stopped: min_distance\n")
    res = run_cli("calibrate", "fit", *paths, "--out", tmp_path / "model.yaml")
    assert res.returncode == 0, res.stderr
    warned = [line for line in res.stderr.splitlines() if "stopped:" in line]
    assert len(warned) == 1 and str(paths[2]) in warned[0] and "cut short" in warned[0]
