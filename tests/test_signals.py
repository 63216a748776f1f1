"""Stop signals end every command that drives a base with the wheels at zero and exit status 130.

Each long-running command that can drive a base (``run``, ``nest``, ``calibrate record``) runs as
a subprocess on the wall clock against the Kobuki emulator, through the real serial stack
(pyserial on the emulator's pseudo-terminal). Once the emulator is following a non-zero speed
the test sends the signal and checks the exit status and the emulator's last command.

Timing: the loop stops the wheels at the next step boundary (at most one control period, 25 ms,
after the signal) and closing the Kobuki driver sends one more stop frame before the process
ends, so the emulator should have received speed zero by the time the process is gone. The
emulator stamps a command when its own thread reads it from the pty, and this test notices the
exit when ``waitpid`` returns; on a shared two-core machine either thread can be descheduled for
a few tens of milliseconds, so the check allows ``SCHEDULING_MARGIN_S`` on top of the period.
The old failure this guards against left the base at 100 mm/s for good (the firmware keeps its
last command forever), far outside any margin.
"""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from robot_runtime.calibration.walkin_csv import read_walkin
from robot_runtime.drivers.kobuki.emulator import KobukiEmulator
from tests.support import EMULATOR_CONFIG, ROOT, reap, wait_until_driving

pytestmark = pytest.mark.realtime

CONTROL_PERIOD_S = 0.025
SCHEDULING_MARGIN_S = 0.05
INTERRUPTED = 130


def command_line(name: str, port: str, tmp_path: Path) -> list[str]:
    common = ["--config", str(EMULATOR_CONFIG), "--set", f"backends.base.port={port}"]
    if name == "run":
        return ["run", *common, "--duration", "60", "--json"]
    if name == "nest":
        return [
            "nest",
            *common,
            "--duration",
            "60",
            "--json",
            "--set",
            "nest.motion=line",
            "--set",
            "nest.speed_fraction=0.5",
        ]
    if name == "calibrate":
        return [
            "calibrate",
            "record",
            *common,
            "--reps",
            "2",
            "--yes",
            "--start-distance",
            "15",
            "--speed",
            "0.1",
            "--out",
            str(tmp_path / "walkin"),
        ]
    raise ValueError(name)


def start(args: list[str], **kwargs) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "robot_runtime", *args],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        **kwargs,
    )


def wait_for_exit(proc: subprocess.Popen, timeout_s: float = 30.0) -> float:
    """Wait for the process to end; returns the monotonic time at which its end was seen."""
    try:
        proc.wait(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()
        pytest.fail(f"the command did not end within {timeout_s:g} s of the signal")
    return time.monotonic()


def zero_since(emu: KobukiEmulator) -> float | None:
    """When the emulator last went from a non-zero speed to zero (None if it is still moving)."""
    log = list(emu.base_control_log)
    if not log or log[-1][1] != 0:
        return None
    t = log[-1][0]
    for stamp, speed, _ in reversed(log):
        if speed != 0:
            break
        t = stamp
    return t


def check_stopped_at_exit(emu: KobukiEmulator, ended: float, sent: float) -> None:
    # Look at the emulator one control period (plus the margin) after the process was seen to end.
    time.sleep(max(0.0, ended + CONTROL_PERIOD_S + SCHEDULING_MARGIN_S - time.monotonic()))
    assert emu.command[0] == 0, f"the base is still commanded at {emu.command[0]} mm/s after the exit"
    since = zero_since(emu)
    assert since is not None
    when = (
        f"{1000 * (since - sent):.1f} ms after the signal"
        if since >= sent
        else "already before the signal (the driver's dead-man timer)"
    )
    print(f"speed zero {when}, {1000 * (since - ended):+.1f} ms from the process end")
    assert since <= ended + CONTROL_PERIOD_S + SCHEDULING_MARGIN_S


@pytest.mark.parametrize(
    "name, signum",
    [
        ("run", signal.SIGTERM),
        ("nest", signal.SIGTERM),
        ("calibrate", signal.SIGTERM),
        ("run", signal.SIGHUP),
    ],
    ids=["run-TERM", "nest-TERM", "calibrate-record-TERM", "run-HUP"],
)
def test_signal_stops_the_base_and_exits_130(tmp_path, name, signum):
    with KobukiEmulator(link=str(tmp_path / "kobuki"), seed=2) as emu:
        proc = start(command_line(name, emu.port, tmp_path))
        wait_until_driving(emu, proc)
        time.sleep(0.3)  # a few control steps at speed
        sent = time.monotonic()
        proc.send_signal(signum)
        ended = wait_for_exit(proc)
        out, err = proc.communicate()
        assert proc.returncode == INTERRUPTED, err
        check_stopped_at_exit(emu, ended, sent)
    name_of_signal = signal.Signals(signum).name
    if name in ("run", "nest"):
        summary = json.loads(out)
        assert summary["interrupted"] is True and summary["stop_reason"] == name_of_signal
        assert summary["final_command"] == [0.0, 0.0] and summary["steps"] > 0
    else:
        # The run that was under way keeps its rows and says why it stopped; no second run started.
        runs = sorted((tmp_path / "walkin").glob("*.csv"))
        assert [p.name for p in runs] == ["walkin_01.csv"]
        walkin = read_walkin(runs[0])
        assert walkin.metadata["stopped"] == "interrupted" and len(walkin) > 5
        assert "stopped: interrupted" in out


#: ``python -m robot_runtime`` whose CSV log gets stuck in a write after 40 rows, as a log on a
#: hung network mount would (a FIFO, the old stand-in, is now refused as an output).
STUCK_LOG_MAIN = """
import sys, time
from robot_runtime.app import observers
real = observers.CsvLog.on_step
def on_step(self, record):
    if record.step >= 40:
        open(str(self.path) + ".stuck", "w").close()  # tells the test the loop is stuck now
        while True:
            time.sleep(0.01)
    real(self, record)
observers.CsvLog.on_step = on_step
from robot_runtime.cli import main
sys.exit(main(sys.argv[1:]))
"""


def test_second_signal_aborts_a_stuck_run_at_once(tmp_path):
    """A run whose log write never returns (meanwhile the driver's dead-man timer stops the
    wheels). The first signal asks for a stop: the loop ends at its next step boundary, which
    never comes, so the process stays; the second signal aborts at once. (A second signal inside
    a step is also tested in test_loop.py.)"""
    with KobukiEmulator(link=str(tmp_path / "kobuki"), seed=2) as emu:
        args = command_line("run", emu.port, tmp_path) + ["--log", str(tmp_path / "log.csv")]
        proc = subprocess.Popen(
            [sys.executable, "-c", STUCK_LOG_MAIN, *args],
            cwd=ROOT,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        try:
            wait_until_driving(emu, proc)
            # The loop blocks in a write, commands stop, and the driver's dead-man timer brings
            # the emulator's wheels to zero while the process still runs. (Zero alone is no sign:
            # on a loaded machine a feedback gap stops the wheels too; the stub says when it is stuck.)
            stuck = tmp_path / "log.csv.stuck"
            assert emu.wait_until(lambda: stuck.exists() or proc.poll() is not None, 60.0), "the loop never got stuck"
            assert emu.wait_until(lambda: emu.command[0] == 0, 60.0), "the dead-man timer did not stop the wheels"
            proc.send_signal(signal.SIGTERM)
            time.sleep(0.5)
            assert proc.poll() is None  # still stuck: an orderly stop cannot finish
            sent = time.monotonic()
            proc.send_signal(signal.SIGINT)
            ended = wait_for_exit(proc)
        finally:
            reap(proc)
        out, err = proc.communicate()
        assert proc.returncode == INTERRUPTED, err
        check_stopped_at_exit(emu, ended, sent)
    assert out == ""  # aborted: no summary
    assert "interrupted (second stop signal SIGINT: aborted at once)" in err
