"""End-to-end tests of the Kobuki driver over the real pyserial stack on the emulator's pty.

The fault-storm test runs for ``KOBUKI_FAULT_SECONDS`` seconds (default 30, the acceptance
length; ``KOBUKI_FAULT_SECONDS=5`` for a quick local run).
"""

from __future__ import annotations

import logging
import math
import os
import threading
import time

import pytest

from robot_runtime.core.errors import ConfigError, DeviceStartError, DeviceTimeoutError
from robot_runtime.drivers.kobuki import codec
from robot_runtime.drivers.kobuki.config import KobukiConfig
from robot_runtime.drivers.kobuki.driver import KobukiBase
from robot_runtime.drivers.kobuki.emulator import FAULT_KINDS, KobukiEmulator
from robot_runtime.drivers.roles import BaseState

FAULT_SECONDS = float(os.environ.get("KOBUKI_FAULT_SECONDS", "30"))


@pytest.fixture
def emulator(kobuki_emulator):
    return kobuki_emulator(seed=3)


def make_base(emu: KobukiEmulator, **overrides) -> KobukiBase:
    settings = {"port": emu.port, "start_timeout_s": 5.0, "reconnect_min_s": 0.1, "reconnect_max_s": 0.4}
    settings.update(overrides)
    return KobukiBase(KobukiConfig(**settings))


@pytest.fixture
def base(emulator):
    b = make_base(emulator)
    yield b
    b.close()


def drive_until(base: KobukiBase, v: float, w: float, done, timeout_s: float, period_s: float = 0.05) -> BaseState:
    """Command (v, w) at 20 Hz like the control loop does, until ``done(state)`` or the timeout."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        state = base.state()
        if done(state):
            break
        base.command(v, w)
        time.sleep(period_s)
    base.command(0.0, 0.0)
    return state


def settle(emu: KobukiEmulator, base: KobukiBase) -> None:
    assert emu.wait_until(lambda: emu.command == (0, 0), 2.0)
    time.sleep(0.15)  # a few more frames so the odometry has seen the final ticks
    base.state()


def test_starts_with_version_check_and_reports_link_and_battery(emulator, base):
    assert str(base.fw_version) == "1.2.0" and str(base.hw_version) == "1.0.4"
    assert base.udid == emulator.udid and base.controller_info.p == 100000
    emulator.set_sensors(battery_v=15.1, charger=0x16)
    assert emulator.wait_until(lambda: base.state().extra.get("battery_v") == pytest.approx(15.1), 2.0)
    extra = base.state().extra
    assert extra["charging"] == 1 and extra["adapter"] == 1 and extra["link_up"] == 1
    assert emulator.wait_until(lambda: base.stats()["frames_per_s"] >= 35.0, 3.0)  # 50 Hz streaming
    assert base.stats()["frames_per_s"] <= 60.0
    assert all(isinstance(v, (int, float)) for v in extra.values())
    assert emulator.commands["request_extra"] >= 1 and emulator.commands["get_controller_gain"] >= 1


def test_drive_one_metre_odometry_within_one_percent(emulator, base):
    x0 = base.state().pose.x_m
    start = time.monotonic()
    drive_until(base, 0.2, 0.0, lambda s: s.pose.x_m - x0 >= 1.0, timeout_s=15.0)
    elapsed = time.monotonic() - start
    settle(emulator, base)
    odo = base.state().pose.x_m - x0
    true_x = emulator.pose()[0]
    assert 4.5 < elapsed < 8.0  # it really drove at 0.2 m/s
    assert true_x == pytest.approx(1.0, abs=0.05)
    assert odo == pytest.approx(true_x, rel=0.01)
    assert abs(base.state().pose.y_m) < 0.005
    # The left encoder started at 65300, so this drive crossed its 16-bit wrap.
    assert base.latest().basic.left_encoder < 65300


def test_ninety_degree_turn_gyro_heading_within_one_degree(emulator, base):
    target = math.pi / 2
    drive_until(base, 0.0, 1.0, lambda s: s.pose.heading_rad >= target - 0.02, timeout_s=10.0, period_s=0.02)
    settle(emulator, base)
    heading = base.state().pose.heading_rad
    true_heading = emulator.pose()[2]
    assert true_heading == pytest.approx(target, abs=math.radians(6))
    assert math.degrees(abs(heading - true_heading)) < 1.0
    # The emulator's gyro has a 37.5 deg offset at power-on: the driver subtracted it.
    assert abs(base.latest().inertial.angle_cdeg / 100 - math.degrees(true_heading) - 37.5) < 0.1


def test_dead_man_zeroes_the_wheels_within_0_7_s(emulator, base):
    for _ in range(6):
        base.command(0.2, 0.0)
        time.sleep(0.05)
    base.command(0.2, 0.0)
    last = time.monotonic()
    assert emulator.wait_until(lambda: emulator.command == (200, 0), 1.0)
    assert emulator.wait_until(lambda: emulator.command == (0, 0), 2.0)
    stop_at = next(t for t, s, r in emulator.base_control_log if t > last and (s, r) == (0, 0))
    assert 0.5 < stop_at - last <= 0.7
    assert base.stats()["dead_man_stops"] == 1


def test_faults_at_a_high_rate_lose_no_valid_frame(emulator, base):
    received = []
    lock = threading.Lock()

    def listener(fb, _t):
        if fb.basic is not None:
            with lock:
                received.append(fb.basic.timestamp_ms)

    base.subscribe(listener)
    emulator.set_fault_rate(0.5, FAULT_KINDS)
    deadline = time.monotonic() + FAULT_SECONDS
    while time.monotonic() < deadline:
        base.command(0.1, 0.3)
        base.state()
        time.sleep(0.05)
    emulator.set_fault_rate(0.0)
    time.sleep(0.3)
    with lock:
        got = list(received)
    sent_intact = list(emulator.intact_timestamps)
    window = [t for t in sent_intact if got[0] <= t <= got[-1]]
    assert set(window) <= set(got), f"lost {len(set(window) - set(got))} valid frames"
    assert set(got) <= set(sent_intact), "a corrupted frame was accepted"
    stats = base.stats()
    for kind in ("garbage", "bit_flip", "truncate", "fake_header", "wrong_length", "header_in_data"):
        assert emulator.faults_injected[kind] > 0, kind
    assert stats["rejected_checksum"] > 0 and stats["rejected_sub_length"] > 0
    assert stats["rejected_total"] >= emulator.faults_injected["wrong_length"]
    assert stats["reconnects"] == 0 and stats["link_up"] == 1
    # Still driving after the storm.
    base.command(0.0, 0.5)
    assert emulator.wait_until(lambda: emulator.command == codec.twist_to_speed_radius(0.0, 0.5), 1.0)


def test_stall_marks_the_link_down_then_recovers(emulator, base):
    emulator.stall(0.6)
    assert emulator.wait_until(lambda: base.stats()["link_up"] == 0, 1.0)
    assert emulator.wait_until(lambda: base.stats()["link_up"] == 1, 2.0)
    assert base.stats()["reconnects"] == 0


def test_disconnect_and_return_reconnects_by_itself(emulator, base):
    drive_until(base, 0.2, 0.0, lambda s: False, timeout_s=0.3)
    base.command(0.2, 0.0)
    assert emulator.wait_until(lambda: emulator.command == (200, 0), 1.0)
    before = base.state().pose
    emulator.disconnect(down_s=0.6)
    assert emulator.wait_until(lambda: base.stats()["disconnects"] == 1, 2.0)
    # The base kept its last command while unplugged (like the firmware); on return the driver zeroes it.
    assert emulator.wait_until(lambda: base.stats()["reconnects"] == 1 and base.stats()["link_up"] == 1, 10.0)
    assert emulator.wait_until(lambda: emulator.command == (0, 0), 1.0)
    assert base.stats()["odometry_reinits"] >= 1
    # It rolled on while unplugged, but the counters after a reconnect cannot be trusted (the base
    # may have been power-cycled), so odometry re-initialises: no jump, the pose carries on.
    after = base.state().pose
    true_moved = emulator.pose()[0] - before.x_m
    assert true_moved > 0.1
    assert math.hypot(after.x_m - before.x_m, after.y_m - before.y_m) < 0.05
    base.command(0.0, -0.5)
    assert emulator.wait_until(lambda: emulator.command == codec.twist_to_speed_radius(0.0, -0.5), 1.0)


def test_close_sends_a_stop_and_leaves_the_wheels_at_zero(emulator):
    base = make_base(emulator)
    base.command(0.3, 0.5)
    assert emulator.wait_until(lambda: emulator.command == (357, 600), 1.0)
    base.close()
    closed_at = time.monotonic()
    assert emulator.wait_until(lambda: emulator.command == (0, 0), 0.3)
    last_t = emulator.base_control_log[-1][0]
    time.sleep(0.2)
    assert emulator.base_control_log[-1][0] == last_t  # nothing more after close
    assert last_t - closed_at < 0.3
    base.close()  # idempotent


def test_cliff_and_wheel_drop_refuse_forward_bumper_reported(emulator, base):
    emulator.set_sensors(cliff=0x02)
    assert emulator.wait_until(lambda: base.state().cliff, 1.0)
    assert base.command(0.2, 0.0) == (0.0, 0.0)
    assert emulator.wait_until(lambda: emulator.command == (0, 0), 0.5)
    assert base.command(0.0, 1.0) == (0.0, 1.0)  # turning away stays allowed
    assert emulator.wait_until(lambda: emulator.command == (115, 1), 0.5)
    emulator.set_sensors(cliff=0, wheel_drop=0x01)
    assert emulator.wait_until(lambda: base.state().wheel_drop and not base.state().cliff, 1.0)
    assert base.command(0.2, 0.0)[0] == 0.0
    emulator.set_sensors(wheel_drop=0, bumper=0x04)
    assert emulator.wait_until(lambda: base.state().bumper and not base.state().must_not_advance, 1.0)
    assert base.command(0.2, 0.0) == (0.2, 0.0)


def test_scripted_world_bumper(emulator, base):
    emulator.world = lambda t, x, y, h: {"bumper": 0x02 if x > 0.05 else 0}
    state = drive_until(base, 0.3, 0.0, lambda s: s.bumper, timeout_s=3.0)
    assert state.bumper and 0.04 < emulator.pose()[0] < 0.2


def test_gp_output_shadow_sound_and_gains(emulator, base):
    assert base.gp_output == 0x00F0
    assert base.set_gp_output(codec.GP_LED1_GREEN, mask=0x0300) == 0x02F0
    assert emulator.wait_until(lambda: emulator.gp_output == 0x02F0, 1.0)
    assert base.set_gp_output(0, mask=0x0040) == 0x02B0  # one rail off, the LED stays
    assert emulator.wait_until(lambda: emulator.gp_output == 0x02B0, 1.0)
    base.play_tone(440.0, 100)
    assert emulator.wait_until(lambda: any(c.values.get("note") == 826 for c in emulator.sounds), 1.0)
    base.set_controller_gain(1, 90000, 200, 1000)
    assert emulator.wait_until(lambda: emulator.gain == (1, 90000, 200, 1000), 1.0)


def test_firmware_major_mismatch_is_refused(kobuki_emulator):
    emu = kobuki_emulator(firmware=(2, 0, 0))
    with pytest.raises(DeviceStartError, match="major"):
        make_base(emu)


def test_old_firmware_warns(kobuki_emulator, caplog):
    emu = kobuki_emulator(firmware=(1, 1, 1), old_version_format=True)
    with caplog.at_level(logging.WARNING, logger="robot_runtime.drivers.kobuki"):
        b = make_base(emu)
    b.close()
    assert str(b.fw_version) == "1.1.1"
    assert any("recommended" in r.getMessage() for r in caplog.records)


def test_no_answer_to_version_request_times_out(kobuki_emulator):
    emu = kobuki_emulator(answer_requests=False)
    start = time.monotonic()
    with pytest.raises(DeviceTimeoutError, match="did not answer the version request"):
        make_base(emu, start_timeout_s=0.5)
    assert time.monotonic() - start < 3.0


def test_port_errors_are_translated(tmp_path):
    with pytest.raises(DeviceStartError, match="udev rule"):
        KobukiBase(KobukiConfig(port=str(tmp_path / "missing")))
    with pytest.raises(ConfigError, match="pyserial URL"):
        KobukiBase(KobukiConfig(port="nosuchscheme://x"))
    # loop:// opens (URLs work) but has no file descriptor to hand the guardian: refused, unless
    # the guardian is off; then our own commands are no feedback: a clear timeout.
    with pytest.raises(DeviceStartError, match="guardian needs a port with a file descriptor"):
        KobukiBase(KobukiConfig(port="loop://", start_timeout_s=0.3))
    with pytest.raises(DeviceTimeoutError, match="no feedback"):
        KobukiBase(KobukiConfig(port="loop://", start_timeout_s=0.3, guardian=False))


def test_spy_url_records_the_traffic(emulator, tmp_path):
    log_file = tmp_path / "spy.txt"
    b = KobukiBase(KobukiConfig(port=f"spy://{emulator.port}?file={log_file}", start_timeout_s=5.0))
    b.command(0.1, 0.0)
    time.sleep(0.2)
    b.close()
    text = log_file.read_text()
    assert "AA 55" in text.upper() or "aa 55" in text


# -- link faults are safety stops (issue 24) --------------------------------------------------


class _Commander:
    """Commands (v, w) at 20 Hz from a thread, as the control loop would, until stopped."""

    def __init__(self, base, v, w):
        self.base, self.v, self.w = base, v, w
        self.stale_seen = False
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self):
        while not self._stop.is_set():
            self.stale_seen |= self.base.state().stale
            self.base.command(self.v, self.w)
            time.sleep(0.05)

    def stop(self):
        self._stop.set()
        self._thread.join(5.0)


def test_a_feedback_stall_stops_the_wheels_until_feedback_returns(emulator, base, caplog):
    commander = _Commander(base, 0.2, 0.0)
    try:
        assert emulator.wait_until(lambda: emulator.command == (200, 0), 2.0)
        emulator.stall(3.0)  # commands still arrive, feedback does not
        stalled = time.monotonic()
        assert emulator.wait_until(lambda: emulator.command == (0, 0), 2.0), "the base drove on blind"
        assert time.monotonic() - stalled < 2.5  # stopped inside the stall, not after it
        assert emulator.wait_until(lambda: commander.stale_seen, 2.0), "state() did not say stale"
        assert base.stats()["feedback_stops"] == 1
        # Feedback returns: the host's command is followed again.
        assert emulator.wait_until(lambda: emulator.command == (200, 0), 10.0)
        assert not base.state().stale
    finally:
        commander.stop()
    assert any("feedback_stop_s" in m for m in caplog.messages)


def test_a_base_back_just_inside_the_reconnect_timeout_is_reconnected(emulator):
    # Attempts 1, 3 s after the loss, and the next one (7 s) would be past the 6 s timeout: the
    # last attempt lands on the deadline instead, so a base back at 4 s is taken back (2 s margin
    # for a loaded machine; the defaults, 0.5 s doubling and 3 s, have the same shape).
    base = make_base(emulator, reconnect_min_s=1.0, reconnect_max_s=10.0, reconnect_timeout_s=6.0)
    try:
        emulator.disconnect(down_s=4.0)
        assert emulator.wait_until(lambda: base.stats()["reconnects"] == 1, 15.0), "the driver gave up"
        assert emulator.wait_until(lambda: base.stats()["link_up"] == 1, 5.0)
        base.command(0.2, 0.0)  # still drivable: it did not fail
        assert emulator.wait_until(lambda: emulator.command == (200, 0), 2.0)
    finally:
        base.close()


def test_a_base_back_after_the_driver_gave_up_is_sent_a_stop(emulator, caplog):
    base = make_base(emulator, reconnect_timeout_s=0.5)
    try:
        base.command(0.2, 0.0)
        assert emulator.wait_until(lambda: emulator.command == (200, 0), 2.0)
        emulator.disconnect()  # the firmware keeps its last command while away
        assert emulator.wait_until(lambda: _fails(base), 5.0)
        assert emulator.command == (200, 0)
        emulator.reconnect()
        assert emulator.wait_until(lambda: emulator.command == (0, 0), 5.0), "nothing stopped the returned base"
    finally:
        base.close()
    assert any("came back after the run gave up on it: a stop command was sent" in m for m in caplog.messages)


def test_the_close_stops_a_base_that_answers_again_at_the_end(emulator, caplog):
    base = make_base(emulator, reconnect_timeout_s=0.3)
    base._stop_returned_base = lambda now: base._stop_event.wait(0.05)  # only the close may look
    try:
        base.command(0.2, 0.0)
        assert emulator.wait_until(lambda: emulator.command == (200, 0), 2.0)
        emulator.disconnect()
        assert emulator.wait_until(lambda: _fails(base), 5.0)
        emulator.reconnect()
    finally:
        base.close()
    assert emulator.wait_until(lambda: emulator.command == (0, 0), 2.0)
    assert any("answered again at the close: a stop command was sent" in m for m in caplog.messages)


def _fails(base) -> bool:
    try:
        base.state()
    except Exception:
        return True
    return False


def test_an_impossible_microphone_level_stops_the_real_driver_and_driving_resumes(emulator, base):
    from robot_runtime.app.loop import ControlLoop, Decision, Policy
    from robot_runtime.app.records import RunObserver
    from robot_runtime.core.clock import WallClock
    from robot_runtime.drivers.roles import Microphone, Sample

    class Forward(Policy):
        uses_microphone = True

        def update(self, observation):
            return Decision(speed_m_s=0.2, action="forward")

    clock = WallClock()

    class NanMic(Microphone):  # NaN from 1 s to 2.5 s of the run
        def __init__(self):
            super().__init__()
            self.t0 = clock.now()

        def _read(self):
            now = clock.now()
            return Sample(math.nan if 1.0 <= now - self.t0 < 2.5 else 100.0, now)

    class Watch(RunObserver):
        def __init__(self):
            self.seen = []  # (time, stale, what the base follows now)

        def on_step(self, record):
            self.seen.append((record.time_s, record.stale, emulator.command))

    watch = Watch()
    summary = ControlLoop(Forward(), base, clock, dt_s=0.025, microphone=NanMic(), observers=[watch]).run(4.0)
    late_in_fault = [cmd for t, stale, cmd in watch.seen if 1.5 <= t < 2.5]
    assert late_in_fault and all(cmd == (0, 0) for cmd in late_in_fault)
    assert any(cmd == (200, 0) for t, _, cmd in watch.seen if t < 1.0)
    assert any(cmd == (200, 0) for t, _, cmd in watch.seen if t >= 3.0)  # valid samples: it drives again
    assert summary["invalid_samples"] > 0
