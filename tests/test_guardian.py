"""The Kobuki guardian: the wheels stop when the runtime dies or freezes, and the runtime ends when it dies.

The end-to-end tests run the real command line (``python -m robot_runtime run``) against the
Kobuki emulator on a pseudo-terminal through pyserial, as on a robot: the runtime's driver, its
guardian process and the emulator thread of this test. "Commanded speed" is what the emulator's
firmware follows, stamped when its thread reads the frame. Which process wrote the frames is
counted by the kernel: ``/proc/PID/io`` ``syscw`` counts a process's write() calls (the
guardian's socket messages do not count), so a guardian that wrote nothing during a run shows
no change; the guardian also logs every stop it writes.

The bounds are the issue's: speed zero within 0.7 s of a SIGKILL or SIGSTOP of the runtime
(dead-man period 0.6 s). ``Watch`` (when to stop) is pure and tested with plain times.
"""

from __future__ import annotations

import json
import os
import signal
import statistics
import subprocess
import sys
import time
from pathlib import Path

import pytest

from robot_runtime.core.clock import wait_until
from robot_runtime.core.errors import DeviceIOError
from robot_runtime.drivers.kobuki import guardian
from robot_runtime.drivers.kobuki.config import KobukiConfig
from robot_runtime.drivers.kobuki.driver import KobukiBase
from robot_runtime.drivers.kobuki.guardian import GuardianSettings, Watch
from tests.support import EMULATOR_CONFIG, ROOT, reap, run_cli, wait_until_driving

DEAD_MAN_S = 0.6
BOUND_S = 0.7  # the bound for "the wheels stop" after the runtime dies or freezes
KILLS = 12
LOG_PREFIX = "robot-runtime kobuki guardian:"


# -- the pure decision part ------------------------------------------------------------------


def test_watch_trips_only_after_a_dead_man_period_of_silence_and_rearms_on_heartbeat():
    w = Watch(dead_man_s=0.6, beat_s=0.05, now=10.0)
    assert not w.trip_due(10.6) and w.trip_due(10.61)
    assert w.next_wake(10.0) == pytest.approx(10.0)  # the first alive tick is due at once
    w.said_alive(10.0)
    assert w.next_wake(10.0) == pytest.approx(10.05)
    assert w.heard(b"hhh", 10.5) == []
    assert not w.trip_due(11.0) and w.trip_due(11.2)
    w.tripped = True
    assert not w.trip_due(12.0)  # one stop per freeze
    w.said_alive(12.0)
    assert w.next_wake(12.0) == pytest.approx(12.05)  # tripped: only the alive ticks wake it
    w.heard(b"h", 12.0)  # the runtime is back
    assert not w.tripped and not w.trip_due(12.5) and w.trip_due(12.7)


def test_watch_hands_back_port_and_quit_commands_in_order():
    w = Watch(dead_man_s=0.6, beat_s=0.05, now=0.0)
    assert w.heard(b"hphdhq", 1.0) == [guardian.PORT, guardian.DROP_PORT, guardian.QUIT]
    assert w.quit and w.last_beat == 1.0


def test_settings_travel_as_json():
    s = GuardianSettings(
        socket_fd=5,
        dead_man_s=0.6,
        beat_s=0.05,
        stop_frame_hex="aa55",
        repeats=3,
        repeat_gap_s=0.02,
        port="/tmp/x",
        runtime_pid=42,
    )
    assert GuardianSettings.from_json(s.to_json()) == s


def test_the_guardian_refuses_to_start_by_hand():
    res = subprocess.run(
        [sys.executable, "-m", "robot_runtime.drivers.kobuki.guardian"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert res.returncode == 2 and "started by the Kobuki driver only" in res.stderr


# -- helpers for the process tests -----------------------------------------------------------


def guardian_pids(port: str) -> list[int]:
    """Guardian processes watching ``port`` (their command line carries the settings)."""
    pids = []
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            cmdline = Path(f"/proc/{entry}/cmdline").read_bytes()
        except OSError:
            continue
        if b"robot_runtime.drivers.kobuki.guardian" in cmdline and json.dumps(port).encode() in cmdline:
            pids.append(int(entry))
    return pids


def alive(pid: int) -> bool:
    """The process exists and has not exited (a zombie waiting for its reaper has)."""
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (OSError, IndexError):
        return False
    return state not in ("Z", "X")


def write_calls(pid: int) -> int:
    """How many write() calls the process has made (the kernel's count)."""
    for line in Path(f"/proc/{pid}/io").read_text().splitlines():
        if line.startswith("syscw:"):
            return int(line.split()[1])
    raise AssertionError("no syscw in /proc/PID/io")


def start_run(port: str, *extra: str, duration_s: float = 60.0, **popen) -> subprocess.Popen:
    args = [
        sys.executable,
        "-m",
        "robot_runtime",
        "run",
        "--config",
        str(EMULATOR_CONFIG),
        "--set",
        f"backends.base.port={port}",
        "--duration",
        str(duration_s),
        "--json",
        *extra,
    ]
    return subprocess.Popen(args, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, **popen)


def first_zero_after(emu, t: float) -> float | None:
    """When the emulator first received speed zero after ``t`` (monotonic), or None."""
    return next(
        (stamp for stamp, speed, radius in list(emu.base_control_log) if stamp > t and (speed, radius) == (0, 0)), None
    )


def nothing_but_zero_after(emu, t: float) -> bool:
    return all((speed, radius) == (0, 0) for stamp, speed, radius in list(emu.base_control_log) if stamp >= t)


def guardian_lines(stderr: str) -> list[str]:
    return [line for line in stderr.splitlines() if line.startswith(LOG_PREFIX)]


# -- the runtime dies or freezes -------------------------------------------------------------


def test_sigkill_of_the_runtime_stops_the_wheels_within_the_dead_man_period(kobuki_emulator):
    """Half the kills hit the process, half its whole process group (the guardian has its own session)."""
    emu = kobuki_emulator(seed=5)
    delays = []
    for k in range(KILLS):
        proc = start_run(emu.port, start_new_session=True)
        try:
            wait_until_driving(emu, proc)
            time.sleep(0.2)
            assert emu.command[0] != 0
            (watcher,) = guardian_pids(emu.port)
            killed = time.monotonic()
            if k % 2:
                os.killpg(proc.pid, signal.SIGKILL)
            else:
                proc.kill()
            _, err = proc.communicate(timeout=30)  # stderr ends when the guardian, which shares it, has left
        finally:
            reap(proc)
        assert proc.returncode == -signal.SIGKILL
        zero = first_zero_after(emu, killed)
        assert zero is not None, f"kill {k}: the base is still commanded at {emu.command}"
        delays.append(zero - killed)
        assert wait_until(lambda pid=watcher: not alive(pid), 5.0), "the guardian outlived the runtime"
        time.sleep(0.3)
        assert emu.command == (0, 0) and nothing_but_zero_after(emu, zero)
        (line,) = guardian_lines(err)
        assert f"the runtime (pid {proc.pid}) is gone" in line and "wrote 3 stop frames" in line
    delays.sort()
    print(
        f"SIGKILL -> speed zero over {KILLS} kills: median {1000 * statistics.median(delays):.1f} ms, "
        f"worst {1000 * delays[-1]:.1f} ms, best {1000 * delays[0]:.1f} ms"
    )
    assert delays[-1] <= BOUND_S


def test_sigstop_stops_the_wheels_and_sigcont_carries_on_from_a_stopped_base(kobuki_emulator):
    emu = kobuki_emulator(seed=6)
    proc = start_run(emu.port, duration_s=8.0)
    try:
        wait_until_driving(emu, proc)
        time.sleep(0.3)
        (watcher,) = guardian_pids(emu.port)
        writes_before = write_calls(watcher)
        frozen = time.monotonic()
        proc.send_signal(signal.SIGSTOP)
        assert emu.wait_until(lambda: emu.command == (0, 0), 2.0)
        zero = first_zero_after(emu, frozen)
        time.sleep(1.2)  # frozen well past the dead-man period: nothing drives it meanwhile
        assert emu.command == (0, 0) and nothing_but_zero_after(emu, zero)
        # The kernel saw the guardian write: the stop frames (and its log line).
        assert write_calls(watcher) >= writes_before + 3
        resumed = time.monotonic()
        proc.send_signal(signal.SIGCONT)
        # The documented behaviour: the runtime carries on from the stopped base and drives again.
        assert emu.wait_until(lambda: emu.command != (0, 0), 5.0), "the run did not carry on after SIGCONT"
        driving_again = time.monotonic() - resumed
        out, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGCONT)
            proc.kill()
            proc.wait()
    print(
        f"SIGSTOP -> speed zero after {1000 * (zero - frozen):.0f} ms; driving again "
        f"{1000 * driving_again:.0f} ms after SIGCONT"
    )
    assert zero - frozen <= BOUND_S
    assert proc.returncode == 0, err
    summary = json.loads(out)
    assert summary["stop_reason"] == "duration" and summary["base"]["guardian_stops"] == 1
    assert summary["base"]["guardian_frames"] == 3
    (line,) = guardian_lines(err)
    assert "no heartbeat from the runtime" in line and "wrote 3 stop frames" in line
    assert "carrying on from a stopped base" in err
    assert emu.wait_until(lambda: emu.command == (0, 0), 1.0)
    assert wait_until(lambda: not guardian_pids(emu.port), 5.0)


HOLD_THE_GIL = """
import sys, time
from robot_runtime.drivers.kobuki.config import KobukiConfig
from robot_runtime.drivers.kobuki.driver import KobukiBase

def big_power(exponent):
    t = time.perf_counter()
    3 ** exponent  # one C call: no other thread runs until it returns
    return time.perf_counter() - t

# An exponent whose power takes about 2.5 s here (the cost grows as exponent ** 1.6); the margin over
# the 0.9 s the test needs absorbs a calibration measured while the machine was busy.
exponent, took = 100_000, 0.0
while took < 0.05:
    exponent *= 2
    took = big_power(exponent)
exponent = int(exponent * (2.5 / took) ** (1 / 1.6))
base = KobukiBase(KobukiConfig(port=sys.argv[1]))
for _ in range(20):
    base.command(0.2, 0.0)
    time.sleep(0.025)
print("hold", time.monotonic(), flush=True)
big_power(exponent)
print("released", time.monotonic(), flush=True)
for _ in range(20):
    base.command(0.2, 0.0)
    time.sleep(0.025)
base.close()
"""


def test_a_runtime_stuck_in_a_call_that_holds_the_gil_has_its_wheels_stopped(kobuki_emulator):
    """The driver's own dead-man timer is a thread: it cannot run while a C call holds the GIL."""
    emu = kobuki_emulator(seed=14)
    res = subprocess.run(
        [sys.executable, "-c", HOLD_THE_GIL, emu.port], cwd=ROOT, capture_output=True, text=True, timeout=120
    )
    assert res.returncode == 0, res.stderr
    times = dict(line.split() for line in res.stdout.splitlines())
    held, released = float(times["hold"]), float(times["released"])
    assert released - held > DEAD_MAN_S + 0.3, "the call was too short to tell"
    zero = first_zero_after(emu, held)
    assert zero is not None and zero - held <= BOUND_S
    assert all(
        (speed, radius) == (0, 0) for stamp, speed, radius in list(emu.base_control_log) if zero <= stamp < released
    )
    (line,) = guardian_lines(res.stderr)
    assert "no heartbeat from the runtime" in line
    print(f"GIL held for {released - held:.2f} s -> speed zero after {1000 * (zero - held):.0f} ms")


@pytest.mark.parametrize("signum", [signal.SIGKILL, signal.SIGTERM], ids=["KILL", "TERM"])
def test_a_signal_to_the_guardian_stops_the_wheels_and_ends_the_run_with_status_1(kobuki_emulator, signum):
    """SIGKILL: the runtime notices the guardian gone; SIGTERM (a system shutdown): the guardian
    stops the wheels itself first, then leaves, and the runtime ends the same way."""
    emu = kobuki_emulator(seed=7)
    proc = start_run(emu.port)
    try:
        wait_until_driving(emu, proc)
        time.sleep(0.3)
        (watcher,) = guardian_pids(emu.port)
        killed = time.monotonic()
        os.kill(watcher, signum)
        out, err = proc.communicate(timeout=30)
        ended = time.monotonic()
    finally:
        reap(proc)
    assert proc.returncode == 1, err
    zero = first_zero_after(emu, killed)
    assert zero is not None and zero - killed <= DEAD_MAN_S
    assert emu.command == (0, 0)
    name = signal.Signals(signum).name
    print(
        f"guardian {name} -> speed zero after {1000 * (zero - killed):.0f} ms, "
        f"the runtime gone after {1000 * (ended - killed):.0f} ms"
    )
    last = err.strip().splitlines()[-1]
    assert last == (
        f"robot-runtime: the Kobuki guardian (pid {watcher}) is gone (killed by {name}): the wheels "
        "were stopped; ending rather than driving unguarded"
    )
    expected = [f"{LOG_PREFIX} {name} received: wrote 3 stop frames to {emu.port}"] if signum == signal.SIGTERM else []
    assert guardian_lines(err) == expected
    summary = json.loads(out)
    assert summary["stop_reason"].startswith("device failure: the Kobuki guardian")
    assert summary["final_command"] == [0.0, 0.0]


def test_a_clean_run_leaves_no_guardian_and_the_guardian_never_wrote(kobuki_emulator):
    emu = kobuki_emulator(seed=8)
    proc = start_run(emu.port, duration_s=4.0)
    try:
        wait_until_driving(emu, proc)
        (watcher,) = guardian_pids(emu.port)
        writes_at_start = write_calls(watcher)
        time.sleep(2.0)  # most of the run, driving: the guardian must not have written
        writes_late = write_calls(watcher)
        out, err = proc.communicate(timeout=60)
    finally:
        reap(proc)
    assert proc.returncode == 0, err
    assert writes_late == writes_at_start, "the guardian wrote while the runtime was healthy"
    assert not alive(watcher) and guardian_pids(emu.port) == []
    assert guardian_lines(err) == []
    base = json.loads(out)["base"]
    assert base["guardian_pid"] == watcher and base["guardian_stops"] == base["guardian_frames"] == 0
    assert emu.command == (0, 0)


def test_ctrl_c_to_the_process_group_ends_the_run_not_the_guardian_first(kobuki_emulator):
    """A terminal's Ctrl-C goes to its whole foreground group: the runtime stops the wheels and
    ends with 130; the guardian, in its own session, is not signalled and leaves without writing."""
    emu = kobuki_emulator(seed=9)
    proc = start_run(emu.port, start_new_session=True)
    try:
        wait_until_driving(emu, proc)
        (watcher,) = guardian_pids(emu.port)
        assert os.getpgid(watcher) != os.getpgid(proc.pid)
        os.killpg(proc.pid, signal.SIGINT)
        out, err = proc.communicate(timeout=30)
    finally:
        reap(proc)
    assert proc.returncode == 130, err
    assert guardian_lines(err) == []  # a signalled guardian would have logged its stop
    assert json.loads(out)["interrupted"] is True
    assert emu.wait_until(lambda: emu.command == (0, 0), 0.5)
    assert wait_until(lambda: not guardian_pids(emu.port), 5.0)


def kill_after_a_reconnection(emu, down_s: float, connect_s: float, drive_s: float) -> tuple[float, str]:
    """Start a run, unplug the base for ``down_s`` once it drives, wait until the run drives again on
    the new pty, and SIGKILL it: (the time of the kill, the run's stderr)."""
    proc = start_run(emu.port)
    try:
        wait_until_driving(emu, proc)
        emu.disconnect(down_s=down_s)  # the firmware keeps its last command meanwhile
        assert emu.wait_until(lambda: emu.connected, connect_s)
        back = time.monotonic()
        # The run reconnects by itself and drives again: commands arrive on the new pty.
        assert emu.wait_until(
            lambda: any(t > back and speed != 0 for t, speed, _ in list(emu.base_control_log)), drive_s
        ), "the run did not drive again on the new port"
        killed = time.monotonic()
        proc.kill()
        _, err = proc.communicate(timeout=30)
    finally:
        reap(proc)
    return killed, err


def test_the_guardian_follows_the_port_across_an_unplug_and_return(kobuki_emulator):
    emu = kobuki_emulator(seed=10)
    killed, err = kill_after_a_reconnection(emu, down_s=0.5, connect_s=5.0, drive_s=10.0)
    zero = first_zero_after(emu, killed)
    assert zero is not None and zero - killed <= BOUND_S  # the guardian wrote on the new port
    assert "wrote 3 stop frames" in guardian_lines(err)[-1]


# -- the base vanishes for good --------------------------------------------------------------


def test_a_base_that_does_not_come_back_ends_the_run_with_status_1_and_says_so(kobuki_emulator):
    emu = kobuki_emulator(seed=11)
    proc = start_run(emu.port, "--set", "backends.base.reconnect_timeout_s=1.0")
    try:
        wait_until_driving(emu, proc)
        gone = time.monotonic()
        emu.disconnect()  # and it stays away
        out, err = proc.communicate(timeout=30)
        ended = time.monotonic()
    finally:
        reap(proc)
    assert proc.returncode == 1, err
    assert 1.0 <= ended - gone < 5.0
    last = err.strip().splitlines()[-1]
    assert last.startswith(f"robot-runtime: the Kobuki on {emu.port} vanished")
    assert "did not come back within reconnect_timeout_s = 1 s" in last
    summary = json.loads(out)
    assert summary["stop_reason"] == "device failure: " + last.removeprefix("robot-runtime: ")
    assert summary["final_command"] == [0.0, 0.0] and summary["base"]["disconnects"] == 1
    assert wait_until(lambda: not guardian_pids(emu.port), 5.0)


def test_the_driver_fails_after_the_reconnect_timeout_but_still_accepts_a_stop(kobuki_emulator):
    emu = kobuki_emulator(seed=12)
    base = KobukiBase(KobukiConfig(port=emu.port, reconnect_min_s=0.1, reconnect_max_s=0.2, reconnect_timeout_s=0.5))
    try:
        base.command(0.2, 0.0)
        emu.disconnect()
        assert emu.wait_until(lambda: base.stats()["disconnects"] == 1, 2.0)
        base.state()  # still within the timeout: the driver waits for the base to return
        failed = wait_until(lambda: _raises(base.state), 3.0)
        assert failed
        with pytest.raises(DeviceIOError, match="did not come back"):
            base.command(0.1, 0.0)
        base.stop()  # shutdown paths call it blindly
    finally:
        base.close()


def _raises(call) -> bool:
    try:
        call()
    except DeviceIOError:
        return True
    return False


# -- lifecycle in one process ----------------------------------------------------------------


def test_closing_the_driver_ends_its_guardian_and_guardian_false_starts_none(kobuki_emulator, caplog):
    emu = kobuki_emulator(seed=13)
    base = KobukiBase(KobukiConfig(port=emu.port))
    pid = base.stats()["guardian_pid"]
    assert guardian_pids(emu.port) == [pid]
    assert os.getsid(pid) == pid != os.getsid(0)  # a session (and process group) of its own
    base.close()
    assert not alive(pid) and guardian_pids(emu.port) == []
    with caplog.at_level("WARNING", logger="robot_runtime.drivers.kobuki"):
        unguarded = KobukiBase(KobukiConfig(port=emu.port, guardian=False))
    try:
        assert unguarded.stats()["guardian_pid"] == 0 and guardian_pids(emu.port) == []
        assert any("guardian is off" in r.getMessage() for r in caplog.records)
    finally:
        unguarded.close()


# -- a real device refuses the simulated clock -----------------------------------------------


@pytest.mark.parametrize(
    "overrides, named",
    [
        (["backends.base={backend: kobuki, port: /nonexistent/kobuki}"], "backends.base is 'kobuki'"),
        (
            ["backends.base={backend: sim}", "backends.microphone={backend: sounddevice}"],
            "backends.microphone is 'sounddevice'",
        ),
    ],
)
def test_a_real_device_with_the_simulated_clock_is_refused(overrides, named):
    sets = [arg for o in overrides for arg in ("--set", o)]
    res = run_cli("run", "--config", EMULATOR_CONFIG, *sets, "--clock", "sim", "--duration", "1")
    assert res.returncode == 2, res.stderr
    (line,) = res.stderr.strip().splitlines()
    assert "run.clock" in line and named in line and "--clock wall" in line
    assert "Traceback" not in res.stderr


# -- robot-runtime kobuki emulate --link -----------------------------------------------------


def _start_emulate(link: Path) -> subprocess.Popen:
    proc = subprocess.Popen(
        [sys.executable, "-m", "robot_runtime", "kobuki", "emulate", "--link", str(link)],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    assert proc.stdout.readline().strip() == str(link)
    return proc


def test_emulate_refuses_a_link_path_that_is_not_a_symlink(tmp_path):
    regular = tmp_path / "kobuki"
    regular.write_text("keep me\n")
    res = run_cli("kobuki", "emulate", "--link", regular, "--duration", "1")
    assert res.returncode == 2
    (line,) = res.stderr.strip().splitlines()
    assert f"{regular} exists and is not a symlink" in line
    assert regular.read_text() == "keep me\n"
    folder = tmp_path / "dir"
    folder.mkdir()
    res = run_cli("kobuki", "emulate", "--link", folder, "--duration", "1")
    assert res.returncode == 2 and folder.is_dir()
    # A live link to something that is not a pty (a udev link such as /dev/kobuki -> ttyUSB0) stays.
    udev_like = tmp_path / "kobuki-udev"
    udev_like.symlink_to(regular)
    res = run_cli("kobuki", "emulate", "--link", udev_like, "--duration", "1")
    assert res.returncode == 2
    (line,) = res.stderr.strip().splitlines()
    assert f"links to {regular}" in line and "udev" in line
    assert udev_like.is_symlink() and os.readlink(udev_like) == str(regular)


@pytest.mark.realtime
@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT, signal.SIGHUP], ids=["TERM", "INT", "HUP"])
def test_emulate_removes_its_link_on_every_stop_signal(tmp_path, signum):
    link = tmp_path / "kobuki"
    link.symlink_to(tmp_path / "a-stale-pty")  # a dangling link from an earlier emulator is replaced
    proc = _start_emulate(link)
    try:
        assert link.is_symlink() and link.exists()  # now it points at the live pty
        proc.send_signal(signum)
        assert proc.wait(timeout=10) == 0
    finally:
        reap(proc)
        proc.communicate()
    assert not os.path.lexists(link)


def test_the_guardian_follows_a_reconnection_late_in_the_reconnect_timeout(kobuki_emulator):
    """Away 2.5 s of the 3 s timeout (beyond the second back-off step): the run reconnects, drives,
    and a SIGKILL after that is still caught on the new port."""
    emu = kobuki_emulator(seed=14)
    killed, err = kill_after_a_reconnection(emu, down_s=2.5, connect_s=10.0, drive_s=15.0)
    zero = first_zero_after(emu, killed)
    assert zero is not None and zero - killed <= BOUND_S, f"the base is still commanded at {emu.command}"
    assert "wrote 3 stop frames" in guardian_lines(err)[-1]
