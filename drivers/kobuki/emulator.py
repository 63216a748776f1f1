"""A Kobuki firmware emulator on a pseudo-terminal: a base for people without a robot, and a test bed.

``KobukiEmulator`` opens a pty with ``os.openpty`` (optionally behind a stable symlink, which
survives a simulated unplug and return the way ``/dev/kobuki`` does; a path that exists and is
not a symlink is refused, never replaced, and only a link to its own pty is ever removed),
streams feedback every 20 ms in the firmware's order (basic sensors, docking IR, inertial,
cliff, current, raw gyro, general-purpose input), integrates wheel encoders and the gyro from
the base-control commands it receives with the real geometry, answers request-extra
(hardware/firmware version, unique id) and get-gain, and keeps its last command forever, as the
real firmware does.

Public API, driven by the tests and by ``robot-runtime kobuki emulate``:

- sensors: ``set_sensors(bumper=, cliff=, wheel_drop=, charger=, battery_v=, buttons=)`` and a
  ``world`` callable ``(t_s, x_m, y_m, heading_rad) -> dict | None`` evaluated every cycle;
- truth: ``pose()``, ``command``, ``wheel_speeds_m_s``, ``commands`` (counts by name),
  ``base_control_log`` (time, speed, radius), ``intact_timestamps`` (feedback sent unmodified);
- faults: ``inject(kind, count)`` for one-off faults, ``set_fault_rate(p, kinds)`` for a fault on
  a random fraction of frames (kinds in ``FAULT_KINDS``; the bytes are made by
  ``robot_runtime.drivers.kobuki.faults``), ``stall(seconds)``, ``disconnect(down_s=None)`` (the pty closes) and
  ``reconnect()`` (a new pty, same symlink).
"""

from __future__ import annotations

import collections
import errno
import math
import os
import random
import select
import threading
import time
import tty
from collections.abc import Callable
from typing import Any

from robot_runtime.core import clock
from robot_runtime.core.errors import InputError
from robot_runtime.drivers.kobuki import codec
from robot_runtime.drivers.kobuki.decoder import FrameDecoder
from robot_runtime.drivers.kobuki.faults import FAULT_KINDS as FAULT_KINDS  # the emulator's API names them
from robot_runtime.drivers.kobuki.faults import FaultInjector


class KobukiEmulator:
    def __init__(
        self,
        *,
        link: str | None = None,
        firmware: tuple[int, int, int] = (1, 2, 0),
        hardware: tuple[int, int, int] = (1, 0, 4),
        udid: tuple[int, int, int] = (97713968, 842422349, 1361404194),
        old_version_format: bool = False,
        answer_requests: bool = True,
        rate_hz: float = 50.0,
        seed: int = 0,
        initial_ticks: tuple[int, int] = (65300, 40),
        gyro_offset_deg: float = 37.5,
        battery_v: float = 16.2,
    ) -> None:
        self.link = link
        self.firmware = (firmware[0], firmware[1], firmware[2])
        self.hardware = (hardware[0], hardware[1], hardware[2])
        self.udid = tuple(udid)
        self.old_version_format = old_version_format
        self.answer_requests = answer_requests
        self.period_s = 1.0 / rate_hz
        self.world: Callable[[float, float, float, float], dict[str, Any] | None] | None = None
        self._rng = random.Random(seed)
        self._lock = threading.RLock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._master: int | None = None
        self._slave: int | None = None
        self.pty_path: str | None = None
        self._decoder = FrameDecoder.for_commands()
        # Physical state: truth pose, float encoder accumulators, commanded (speed, radius).
        self._x = self._y = self._heading = 0.0
        self._ticks = [float(initial_ticks[0]), float(initial_ticks[1])]
        self._gyro_offset_rad = math.radians(gyro_offset_deg)
        self._command = (0, 0)
        self._v = self._w = 0.0
        self._t0 = time.monotonic()
        self._last_step = self._t0
        self._sensors = {
            "bumper": 0,
            "cliff": 0,
            "wheel_drop": 0,
            "charger": 0,
            "buttons": 0,
            "battery_raw": int(round(battery_v * 10)),
        }
        self._pending_extra = 0
        self._pending_gain = False
        self.gain = (1, 100000, 100, 2000)  # type, P, I, D
        self.gp_output = 0x00F0
        self.sounds: list[codec.Command] = []
        # Faults (their own seeded generator: the gyro noise draws do not shift them).
        self._faults = FaultInjector(seed)
        self._stall_until = 0.0
        self._return_at: float | None = None
        self._request: str | None = None
        # Accounting.
        self.commands: collections.Counter[str] = collections.Counter()
        self.base_control_log: collections.deque[tuple[float, int, int]] = collections.deque(maxlen=20000)
        self.last_command_time: float | None = None
        self.frames_sent = 0
        self.frames_intact = 0
        self.intact_timestamps: collections.deque[int] = collections.deque(maxlen=200000)
        self.dropped_bytes = 0
        self.disconnects = 0
        self._frame_counter = 0

    # -- lifecycle ---------------------------------------------------------------------------

    def start(self) -> KobukiEmulator:
        if self._thread is not None:
            return self
        if self.link and os.path.lexists(self.link) and not os.path.islink(self.link):
            raise InputError(
                f"{self.link} exists and is not a symlink: not replacing it with the emulator's "
                "link (move it away or choose another path)"
            )
        self._open_pty()
        self._stop.clear()
        self._thread = threading.Thread(target=self._run, name="kobuki-emulator", daemon=True)
        self._thread.start()
        return self

    def close(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
            self._thread = None
        with self._lock:
            self._close_pty()

    def __enter__(self) -> KobukiEmulator:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.close()

    @property
    def port(self) -> str:
        """What a driver should open: the symlink if one was asked for, else the pty itself."""
        return self.link or self.pty_path or ""

    @property
    def connected(self) -> bool:
        return self._master is not None

    def _open_pty(self) -> None:
        master, slave = os.openpty()
        # Raw at once: a cooked pty would echo our own feedback back to us as "commands".
        tty.setraw(slave)
        os.set_blocking(master, False)
        self._master, self._slave = master, slave
        self.pty_path = os.ttyname(slave)
        if self.link:
            tmp = f"{self.link}.tmp{os.getpid()}"
            if os.path.lexists(tmp):
                os.unlink(tmp)
            os.symlink(self.pty_path, tmp)
            os.replace(tmp, self.link)
        self._decoder.reset()

    def _close_pty(self) -> None:
        if self.link and self.pty_path and os.path.islink(self.link) and os.readlink(self.link) == self.pty_path:
            os.unlink(self.link)  # ours only: whatever else took the path since is left alone
        for fd in (self._master, self._slave):
            if fd is not None:
                try:
                    os.close(fd)
                except OSError:
                    pass
        self._master = self._slave = None

    # -- public controls -------------------------------------------------------------------

    def now(self) -> float:
        return time.monotonic() - self._t0

    def set_sensors(
        self,
        *,
        bumper: int | None = None,
        cliff: int | None = None,
        wheel_drop: int | None = None,
        charger: int | None = None,
        battery_v: float | None = None,
        buttons: int | None = None,
    ) -> None:
        with self._lock:
            for key, value in (
                ("bumper", bumper),
                ("cliff", cliff),
                ("wheel_drop", wheel_drop),
                ("charger", charger),
                ("buttons", buttons),
            ):
                if value is not None:
                    self._sensors[key] = int(value)
            if battery_v is not None:
                self._sensors["battery_raw"] = int(round(battery_v * 10))

    def inject(self, kind: str, count: int = 1) -> None:
        """Apply a fault to the next ``count`` frames (one fault per frame)."""
        with self._lock:
            self._faults.inject(kind, count)

    def set_fault_rate(self, rate: float, kinds: tuple[str, ...] = FAULT_KINDS) -> None:
        """Give each frame a fault with probability ``rate`` (0 turns random faults off)."""
        with self._lock:
            self._faults.set_rate(rate, kinds)

    @property
    def faults_injected(self) -> collections.Counter[str]:
        """How many frames got each kind of fault."""
        with self._lock:
            return collections.Counter(self._faults.injected)

    def stall(self, seconds: float) -> None:
        """Send no feedback for ``seconds`` (commands are still received)."""
        with self._lock:
            self._stall_until = time.monotonic() + seconds

    def disconnect(self, down_s: float | None = None, timeout_s: float = 2.0) -> None:
        """Close the pty as an unplugged cable would; come back after ``down_s`` if given.

        The emulator thread does the closing (so it never selects on a recycled descriptor);
        this call waits until it has happened.
        """
        with self._lock:
            self._return_at = None if down_s is None else time.monotonic() + down_s
            self._request = "disconnect"
        self._wait_request(timeout_s)

    def reconnect(self, timeout_s: float = 2.0) -> None:
        """A new pty (and the symlink pointed at it): the base is plugged back in."""
        with self._lock:
            self._return_at = None
            self._request = "reconnect"
        self._wait_request(timeout_s)

    def _wait_request(self, timeout_s: float) -> None:
        if self._thread is None:
            self._handle_request()
            return
        clock.wait_until(lambda: self._request is None, timeout_s, poll_s=0.002)

    def _handle_request(self) -> None:
        with self._lock:
            request, self._request = self._request, None
            if (
                request is None
                and self._master is None
                and self._return_at is not None
                and time.monotonic() >= self._return_at
            ):
                request, self._return_at = "reconnect", None
            if request == "disconnect" and self._master is not None:
                self._close_pty()
                self.disconnects += 1
            elif request == "reconnect" and self._master is None:
                self._open_pty()

    def pose(self) -> tuple[float, float, float]:
        """The true pose (x, y, heading) integrated from the commands."""
        with self._lock:
            return self._x, self._y, self._heading

    @property
    def command(self) -> tuple[int, int]:
        """The (speed, radius) the wheels are following now."""
        with self._lock:
            return self._command

    @property
    def wheel_speeds_m_s(self) -> tuple[float, float]:
        with self._lock:
            return codec.wheel_speeds(self._v, self._w)

    def wait_until(self, predicate: Callable[[], bool], timeout_s: float, poll_s: float = 0.005) -> bool:
        """Poll ``predicate`` (about this emulator's state) until it holds or ``timeout_s`` passes."""
        return clock.wait_until(predicate, timeout_s, poll_s)

    # -- the firmware loop ----------------------------------------------------------------

    def _run(self) -> None:
        next_frame = time.monotonic()
        while not self._stop.is_set():
            now = time.monotonic()
            self._handle_request()
            with self._lock:
                master = self._master
            if master is None:
                self._integrate(now)
                time.sleep(0.005)
                continue
            wait = max(0.0, next_frame - now)
            try:
                ready, _, _ = select.select([master], [], [], wait)
            except (OSError, ValueError):
                continue
            if ready:
                self._receive(master)
            now = time.monotonic()
            if now >= next_frame:
                self._integrate(now)
                self._emit(now)
                next_frame += self.period_s
                if now - next_frame > 0.1:
                    next_frame = now + self.period_s  # a long scheduling hiccup: do not burst

    def _receive(self, master: int) -> None:
        try:
            data = os.read(master, 4096)
        except OSError as err:
            if err.errno in (errno.EAGAIN, errno.EWOULDBLOCK):
                return
            return  # EIO: nobody has the slave open right now (our own slave fd keeps this rare)
        for frame in self._decoder.feed(data):
            for cmd in codec.parse_commands(frame.subpayloads):
                self._apply(cmd)

    def _apply(self, cmd: codec.Command) -> None:
        with self._lock:
            self.commands[cmd.name] += 1
            if cmd.name == "base_control":
                self._integrate(time.monotonic())
                sr = (cmd.values["speed_mm_s"], cmd.values["radius_mm"])
                self._command = sr
                self._v, self._w = codec.speed_radius_to_twist(*sr)
                self.last_command_time = time.monotonic()
                self.base_control_log.append((self.last_command_time, *sr))
            elif cmd.name == "request_extra":
                self._pending_extra |= cmd.values["flags"]
            elif cmd.name == "get_controller_gain":
                self._pending_gain = True
            elif cmd.name == "set_controller_gain":
                if self.firmware >= (1, 2, 0):
                    v = cmd.values
                    self.gain = (v["type"], v["p"], v["i"], v["d"])
            elif cmd.name == "gp_output":
                self.gp_output = cmd.values["bits"]
            elif cmd.name in ("sound", "sound_sequence"):
                self.sounds.append(cmd)

    def _integrate(self, now: float) -> None:
        with self._lock:
            dt = now - self._last_step
            self._last_step = now
            if dt <= 0.0:
                return
            v, w = self._v, self._w
            left, right = codec.wheel_speeds(v, w)
            self._ticks[0] += left * dt * codec.TICKS_PER_METRE
            self._ticks[1] += right * dt * codec.TICKS_PER_METRE
            # Exact arc integration so the truth does not depend on the step size.
            mid = self._heading + 0.5 * w * dt
            chord = v * dt * (math.sin(0.5 * w * dt) / (0.5 * w * dt) if abs(w * dt) > 1e-9 else 1.0)
            self._x += chord * math.cos(mid)
            self._y += chord * math.sin(mid)
            self._heading = math.atan2(math.sin(self._heading + w * dt), math.cos(self._heading + w * dt))

    def _payload(self, now: float) -> tuple[int, bytes]:
        with self._lock:
            if self.world is not None:
                update = self.world(now - self._t0, self._x, self._y, self._heading)
                if update:
                    self.set_sensors(**update)
            s = self._sensors
            stamp = int((now - self._t0) * 1000.0) & 0xFFFF
            wheels = codec.wheel_speeds(self._v, self._w)
            left_pwm, right_pwm = (max(-127, min(127, int(x * 150))) for x in wheels)
            basic = codec.BasicSensors(
                stamp,
                s["bumper"],
                s["wheel_drop"],
                s["cliff"],
                math.floor(self._ticks[0]) & 0xFFFF,
                math.floor(self._ticks[1]) & 0xFFFF,
                left_pwm,
                right_pwm,
                s["buttons"],
                s["charger"],
                s["battery_raw"],
                0,
            )
            gyro = self._heading + self._gyro_offset_rad
            angle = int(round(math.degrees(math.atan2(math.sin(gyro), math.cos(gyro))) * 100.0))
            angle = max(codec.INT16_MIN, min(codec.INT16_MAX, angle))
            rate_deg = math.degrees(self._w)
            n = 3 if self._frame_counter % 8 == 7 else 2
            raw_z = int(round(rate_deg / codec.GYRO_DEG_S_PER_DIGIT))
            raw_z = max(codec.INT16_MIN, min(codec.INT16_MAX, raw_z))
            raw = [(self._rng.randint(-3, 3), self._rng.randint(-3, 3), raw_z) for _ in range(n)]
            parts = [
                codec.fb_basic(basic),
                codec.fb_docking_ir(),
                codec.fb_inertial(angle, int(round(rate_deg * 100.0))),
                codec.fb_cliff_adc(2000, 2000, 2000),
                codec.fb_current(0, 0),
                codec.fb_raw_gyro(self._frame_counter, raw),
                codec.fb_gp_input(),
            ]
            if self.answer_requests:
                parts += self._answers()
            self._frame_counter += 1
            return stamp, codec.frame(*parts)

    def _answers(self) -> list[bytes]:
        parts = []
        flags, self._pending_extra = self._pending_extra, 0
        if flags & codec.REQUEST_HW_VERSION:
            parts.append(self._version_sub(codec.FB_HW_VERSION, self.hardware))
        if flags & codec.REQUEST_FW_VERSION:
            parts.append(self._version_sub(codec.FB_FW_VERSION, self.firmware))
        if flags & codec.REQUEST_UDID:
            parts.append(codec.fb_udid(self.udid))
        if self._pending_gain:
            self._pending_gain = False
            parts.append(codec.fb_controller_info(*self.gain))
        return parts

    def _version_sub(self, sub_id: int, version: tuple[int, int, int]) -> bytes:
        if self.old_version_format:
            major, minor, patch = version  # old firmware counted 1.1.1 as 10101
            return codec.fb_old_version(sub_id, major * 10000 + minor * 100 + patch)
        return codec.fb_version(sub_id, version)

    def _emit(self, now: float) -> None:
        with self._lock:
            if now < self._stall_until:
                return
            master = self._master
        if master is None:
            return
        stamp, frame = self._payload(now)
        with self._lock:
            out = self._faults(frame)
        written = self._write(master, out.data)
        with self._lock:
            self.frames_sent += 1
            if written < len(out.data):
                self.dropped_bytes += len(out.data) - written
            if out.intact and written == len(out.data):
                self.frames_intact += 1
                self.intact_timestamps.append(stamp)

    def _write(self, master: int, data: bytes) -> int:
        done = 0
        while done < len(data):
            try:
                done += os.write(master, data[done:])
            except BlockingIOError:
                break  # nobody is reading: a real UART would drop the bytes too
            except OSError:
                break  # EIO and friends: treat as bytes lost on the wire
        return done
