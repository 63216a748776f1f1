"""Every command ends on SIGTERM as on Ctrl-C (issue 24): one line, status 130, no traceback, whenever
the signal lands (while modules load, while the port opens, while it streams, on the way out).

A signal in the first moments of the interpreter, before any of the project's code runs, still
kills it (-15): nothing in the package can be running yet, so the delays count from the moment the
process catches SIGTERM (``/proc/PID/status``), which is the first line of ``python -m robot_runtime``."""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from robot_runtime.core.clock import wait_until
from robot_runtime.drivers.kobuki.emulator import KobukiEmulator
from tests.support import ROOT, reap

pytestmark = pytest.mark.realtime


def _catches_sigterm(pid: int) -> bool:
    """The process has installed a SIGTERM handler (its first line of code has run)."""
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("SigCgt:"):
            return bool(int(line.split()[1], 16) >> (signal.SIGTERM - 1) & 1)
    return False


def _interrupt(args, delay_s: float, signum) -> tuple[int, str]:
    proc = subprocess.Popen(
        [sys.executable, "-m", "robot_runtime", *args],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        # From the moment python -m robot_runtime runs its first line (it catches SIGTERM then);
        # before that the interpreter is still starting and no code of the package can act.
        assert wait_until(lambda: proc.poll() is not None or _catches_sigterm(proc.pid), 60.0)
        time.sleep(delay_s)  # when the signal lands after that; any moment must give the same answer
        proc.send_signal(signum)
        _, err = proc.communicate(timeout=60)
    finally:
        reap(proc)
    return proc.returncode, err


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM], ids=["INT", "TERM"])
@pytest.mark.parametrize("delay_s", [0.0, 0.3, 1.0, 2.5])
def test_kobuki_monitor_ends_on_a_stop_signal_as_on_ctrl_c(tmp_path, signum, delay_s):
    """A monitor runs until stopped: any stop signal is its normal end (status 0, the base let go);
    one that lands before the command has begun (modules still loading) is 130 with one line."""
    with KobukiEmulator(link=str(tmp_path / "kobuki"), seed=4) as emu:
        status, err = _interrupt(["kobuki", "monitor", emu.port], delay_s, signum)
    assert "Traceback" not in err, err
    assert status in (0, 130), err
    if status == 130:
        assert err.strip().splitlines()[-1].startswith("robot-runtime: interrupted"), err


@pytest.mark.parametrize("delay_s", [0.0, 0.3, 1.0])
def test_run_ends_on_sigterm_while_starting_with_130(delay_s):
    status, err = _interrupt(["run", "--duration", "600", "--clock", "wall"], delay_s, signal.SIGTERM)
    assert "Traceback" not in err, err
    assert status == 130, err


def test_sigterm_right_after_the_first_handler_is_130_every_time():
    """The window between installing the handlers and catching what they raise (it once ended a
    run with -2 and a bare "KeyboardInterrupt" one time in twelve): several tries, each the same."""
    for _ in range(5):
        status, err = _interrupt(["run", "--duration", "600", "--clock", "wall"], 0.0, signal.SIGTERM)
        assert "Traceback" not in err, err
        assert status == 130 and "KeyboardInterrupt" not in err, err


def test_sigterm_in_the_shutdown_window_of_run_is_130_not_minus_15():
    """The summary is printed, the process is on its way out: a SIGTERM then is still a stop signal."""
    statuses = []
    for _ in range(4):
        proc = subprocess.Popen(
            [sys.executable, "-m", "robot_runtime", "run", "--duration", "2", "--json"],
            cwd=ROOT,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        try:
            proc.stdout.readline()  # the summary's first line: the loop is over
            proc.send_signal(signal.SIGTERM)
            _, err = proc.communicate(timeout=60)
        finally:
            reap(proc)
        assert "Traceback" not in err, err
        statuses.append(proc.returncode)
    assert all(s in (0, 130) for s in statuses), statuses  # 0: it had already finished
