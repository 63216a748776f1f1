"""The ``kobuki`` base backend: a TurtleBot2 Kobuki over its USB serial link, with pyserial.

Config keys (``robot_runtime.drivers.kobuki.config.KobukiConfig``): ``port``, ``dead_man_s``,
``command_rate_hz``, ``link_timeout_s``, ``feedback_stop_s``, ``reconnect_min_s``, ``reconnect_max_s``,
``reconnect_timeout_s``, ``start_timeout_s``, ``max_speed_m_s``, ``max_turn_rate_rad_s``,
``use_gyro``, ``guardian``.

One reader thread, owned and joined by the driver, does all port I/O: it feeds received bytes to
the streaming decoder, updates odometry and sensors, and answers every valid feedback frame with
one base-control frame (50 Hz lockstep, as the official driver does; at ``command_rate_hz`` when
feedback is missing). ``command()`` only records the wish. The firmware keeps its last command
forever, so the thread sends zero once no command has arrived for ``dead_man_s``, and while no
valid feedback frame has arrived for ``feedback_stop_s`` (a stalled base: bumper, cliff and wheel
drop unseen; ``BaseState.stale`` tells the loop); closing sends a stop frame before the port
closes. When the port vanishes the wheels are commanded to zero, the port is reopened with a
doubling back-off (the last attempt on the deadline) and odometry is re-initialised (the pose
carries on); a port away for ``reconnect_timeout_s`` fails the driver. A base that answers again
after that is sent a stop (the reader thread keeps looking until the close, and the close tries
once more), and the log says so.

Opening the port also starts the guardian (``guardian_client``, ``guardian``): a separate process
holding the same open port that stops the wheels when this process dies or freezes. The reader
thread sends its heartbeat and reads its news; a guardian that dies or falls silent for
``dead_man_s`` fails the driver (the wheels commanded to zero at once). A failed driver raises
``DeviceIOError`` from ``state()`` and from every command but a stop, so the run ends with the
wheels stopped. Closing sends the stop frame, then lets the guardian go, then closes the port.
pyserial errors become ``robot_runtime.core.errors`` types here.
"""

from __future__ import annotations

import collections
import errno
import logging
import math
import threading
import time
from collections.abc import Callable
from types import ModuleType
from typing import TYPE_CHECKING, Any

from robot_runtime.core import clock
from robot_runtime.core.errors import (
    ConfigError,
    DeviceIOError,
    DeviceStartError,
    DeviceTimeoutError,
    MissingDependencyError,
)
from robot_runtime.core.extras import install_command
from robot_runtime.drivers.context import BackendContext
from robot_runtime.drivers.kobuki import codec
from robot_runtime.drivers.kobuki.config import KobukiConfig
from robot_runtime.drivers.kobuki.decoder import FrameDecoder
from robot_runtime.drivers.kobuki.guardian_client import GuardianClient, GuardianLost
from robot_runtime.drivers.kobuki.odometry import Odometry
from robot_runtime.drivers.roles import Base, BaseLimits, BaseState, Pose

if TYPE_CHECKING:
    from serial import Serial

    from robot_runtime.drivers.kobuki.decoder import Frame

log = logging.getLogger("robot_runtime.drivers.kobuki")

_VERSION_REQUEST_PERIOD_S = 0.2
#: After the run gave up on a vanished base, how often to look whether it came back (to stop it).
_RETURN_POLL_S = 0.25
_READ_TIMEOUT_S = 0.01

FeedbackListener = Callable[[codec.Feedback, float], None]


def _import_serial() -> ModuleType:
    try:
        import serial
    except ImportError as err:
        raise MissingDependencyError(f"the kobuki backend needs pyserial: {install_command('robot')}") from err
    return serial


def open_port(url: str, serial_module: ModuleType | None = None) -> Serial:
    """Open a Kobuki port (device path or pyserial URL) at 115200 8N1, translating errors."""
    serial = serial_module or _import_serial()
    try:
        port: Serial = serial.serial_for_url(
            url,
            baudrate=115200,
            bytesize=serial.EIGHTBITS,
            parity=serial.PARITY_NONE,
            stopbits=serial.STOPBITS_ONE,
            rtscts=False,
            xonxoff=False,
            dsrdtr=False,
            timeout=_READ_TIMEOUT_S,
            write_timeout=0.5,
            exclusive=True,
        )
        return port
    except ValueError as err:
        raise ConfigError(
            f"cannot use {url!r} as a serial port ({err}); give a device path such as "
            "/dev/kobuki or a pyserial URL such as spy:///dev/kobuki",
            key="port",
        ) from err
    except serial.SerialException as err:
        code = getattr(err, "errno", None)
        if code == errno.ENOENT:
            hint = (
                "no such device: is the base switched on and its USB cable plugged in? "
                "/dev/kobuki needs the udev rule 99-kobuki.rules (robot-runtime config init udev)"
            )
        elif code == errno.EACCES:
            hint = "permission denied: add yourself to the dialout group (then log in again)"
        elif code in (errno.EBUSY, errno.EAGAIN, errno.EWOULDBLOCK):
            hint = "the port is in use by another program (another robot-runtime or kobuki monitor?)"
        else:
            hint = str(err)
        raise DeviceStartError(f"cannot open the Kobuki port {url}: {hint}") from err


def port_fd(port: Serial | None) -> int | None:
    """The open port's file descriptor, or None for a URL without one (``loop://``)."""
    if port is None:
        return None
    try:
        fd: int = port.fileno()
        return fd
    except Exception:  # pyserial raises several kinds for "no descriptor"
        return None


class KobukiBase(Base):
    """Base role over the Kobuki serial protocol. Build with ``from_config`` or directly."""

    def __init__(self, config: KobukiConfig | None = None, *, verify_firmware: bool = True) -> None:
        self.config = config or KobukiConfig()
        cfg = self.config
        super().__init__(BaseLimits(cfg.max_speed_m_s, cfg.max_turn_rate_rad_s))
        self._serial = _import_serial()
        self._lock = threading.Lock()
        self._stop_event = threading.Event()
        self._version_event = threading.Event()
        self._decoder = FrameDecoder()
        self._odom = Odometry(use_gyro=cfg.use_gyro)
        self._listeners: list[FeedbackListener] = []
        self._port: Serial | None = None
        self._thread_error: BaseException | None = None
        # Why this driver can no longer drive (the guardian is gone, the base did not come back).
        self._failure: DeviceIOError | None = None
        self._lost_at: float | None = None
        self._guardian: GuardianClient | None = None
        self._guardian_gone = False
        self._returned_stopped = False  # a base that came back after the failure was sent a stop
        self._feedback_stale = False
        self.feedback_stops = 0
        # What the host wants sent (speed mm/s, radius mm) and when it last said so.
        self._target = (0, 0)
        self._target_time: float | None = None
        self._sent = (0, 0)
        self._last_sent_time = 0.0
        self._outbox: list[bytes] = []
        self._gp_shadow = codec.GP_OUTPUT_DEFAULT
        # Latest feedback.
        self._feedback: dict[str, Any] = {}
        self._last_frame_time: float | None = None
        self._frame_times: collections.deque[float] = collections.deque()
        self._link_was_up = False
        self.hw_version: codec.Version | None = None
        self.fw_version: codec.Version | None = None
        self.udid: tuple[int, int, int] | None = None
        self.controller_info: codec.ControllerInfo | None = None
        self._want_version = True
        self._last_version_request = 0.0
        # Link statistics.
        self.reconnects = 0
        self.disconnects = 0
        self.dead_man_stops = 0
        self.write_timeouts = 0
        self.guardian_stops = 0
        self.guardian_frames = 0
        self._next_attempt = 0.0
        self._backoff_s = cfg.reconnect_min_s

        self._port = open_port(cfg.port, self._serial)
        self._thread = threading.Thread(target=self._run, name="kobuki-reader", daemon=True)
        try:
            # The guardian first, so nothing is ever sent to the base unguarded.
            self._guardian = self._start_guardian()
            self._thread.start()
            self._wait_for_version(verify_firmware)
        except BaseException:
            self._shutdown()
            self._closed = True
            raise

    @classmethod
    def from_config(cls, config: KobukiConfig, context: BackendContext | None = None) -> KobukiBase:
        return cls(config)

    # -- start-up -----------------------------------------------------------------------------

    def _start_guardian(self) -> GuardianClient | None:
        cfg = self.config
        if not cfg.guardian:
            log.warning(
                "the Kobuki guardian is off (guardian: false): if this process dies or freezes, "
                "the base keeps its last command"
            )
            return None
        fd = port_fd(self._port)
        if fd is None:
            raise DeviceStartError(
                f"the Kobuki guardian needs a port with a file descriptor and {cfg.port} "
                "has none; use a device or spy:// URL, or set guardian: false (then the "
                "base keeps its last command if this process dies)"
            )
        return GuardianClient(
            fd,
            port=cfg.port,
            stop_frame=codec.frame(codec.base_control(0, 0)),
            dead_man_s=cfg.dead_man_s,
            start_timeout_s=cfg.start_timeout_s,
        )

    def _wait_for_version(self, verify: bool) -> None:
        cfg = self.config
        if not self._version_event.wait(cfg.start_timeout_s):
            self._raise_if_failed()
            if self._last_frame_time is None:
                raise DeviceTimeoutError(
                    f"no feedback from the Kobuki on {cfg.port} within {cfg.start_timeout_s} s: is the base "
                    "switched on (the power switch is on its side) and is this the right port?"
                )
            raise DeviceTimeoutError(
                f"the Kobuki on {cfg.port} streams feedback but did not answer the version request within "
                f"{cfg.start_timeout_s} s; check the firmware (recommended 1.1.4 or 1.2.0)"
            )
        fw = self.fw_version
        if verify and fw is not None and fw.major != codec.COMPATIBLE_FIRMWARE_MAJOR:
            raise DeviceStartError(
                f"the Kobuki firmware is {fw}, but this driver speaks major version "
                f"{codec.COMPATIBLE_FIRMWARE_MAJOR}; flash firmware 1.2.0 (or 1.1.4)"
            )
        if fw is not None and fw.as_tuple not in codec.RECOMMENDED_FIRMWARE:
            log.warning(
                "Kobuki firmware %s is not one of the recommended versions 1.1.4 or 1.2.0; "
                "it should work, but consider flashing 1.2.0",
                fw,
            )
        # The gain answer is wanted too, but old firmware may not know the request (unverified).
        clock.wait_until(lambda: self.controller_info is not None, 0.5, poll_s=0.02)
        if self.controller_info is None:
            log.warning("the Kobuki did not report its controller gains (firmware %s)", fw)

    # -- the Base role ----------------------------------------------------------------------

    def _send_velocity(self, speed_m_s: float, turn_rate_rad_s: float) -> None:
        sr = codec.twist_to_speed_radius(speed_m_s, turn_rate_rad_s)
        if sr != (0, 0):  # a stop is always accepted: shutdown paths call it blindly
            self._raise_if_failed()
        with self._lock:
            self._target = sr
            self._target_time = time.monotonic()

    def _read_state(self) -> BaseState:
        self._raise_if_failed()
        with self._lock:
            basic: codec.BasicSensors | None = self._feedback.get("basic")
            pose = Pose(*self._odom.pose)
            extra = self._stats_locked()
            stale = self._feedback_stale_locked(time.monotonic())
        if basic is None:
            return BaseState(pose=pose, extra=extra, stale=stale)
        return BaseState(
            pose=pose,
            bumper=basic.bumper != 0,
            cliff=basic.cliff != 0,
            wheel_drop=basic.wheel_drop != 0,
            extra=extra,
            stale=stale,
        )

    def _release(self) -> None:
        self._shutdown()

    # -- extras: sounds, LEDs and power rails, gains, telemetry -------------------------------

    def play_tone(self, frequency_hz: float, duration_ms: int) -> None:
        self._queue(codec.sound(codec.note_for_frequency(frequency_hz), duration_ms))

    def play_sequence(self, number: int) -> None:
        self._queue(codec.sound_sequence(number))

    def set_gp_output(self, bits: int, mask: int = 0xFFFF) -> int:
        """Change only the ``mask`` bits of the general-purpose output word; returns the new word.

        The word is always written whole, so a shadow (starting with every power rail on) keeps
        the bits nobody asked to change.
        """
        with self._lock:
            self._gp_shadow = (self._gp_shadow & ~mask & 0xFFFF) | (bits & mask)
            word = self._gp_shadow
        self._queue(codec.gp_output(word))
        return word

    @property
    def gp_output(self) -> int:
        return self._gp_shadow

    def set_controller_gain(self, gain_type: int, p: int, i: int, d: int) -> None:
        self._queue(codec.set_controller_gain(gain_type, p, i, d))

    def subscribe(self, listener: FeedbackListener) -> None:
        """Call ``listener(feedback, monotonic_time)`` from the reader thread for every valid frame."""
        with self._lock:
            self._listeners.append(listener)

    def latest(self) -> codec.Feedback:
        with self._lock:
            return codec.Feedback(**self._feedback)

    def stats(self) -> dict[str, Any]:
        with self._lock:
            return self._stats_locked()

    def _queue(self, sub: bytes) -> None:
        self._check_open()
        with self._lock:
            self._outbox.append(sub)

    def _stats_locked(self) -> dict[str, Any]:
        now = time.monotonic()
        while self._frame_times and now - self._frame_times[0] > 1.0:
            self._frame_times.popleft()
        # -1 until the first frame: plain finite numbers keep the JSON summaries valid.
        age = now - self._last_frame_time if self._last_frame_time is not None else -1.0
        d = self._decoder
        up = self._port is not None and 0.0 <= age < self.config.link_timeout_s
        out = {
            "link_up": 1 if up else 0,
            "frames": d.frames,
            "frames_per_s": float(len(self._frame_times)),
            "feedback_age_s": age,
            "rejected_total": d.rejected_total,
            "bytes_skipped": d.bytes_skipped,
            "reconnects": self.reconnects,
            "disconnects": self.disconnects,
            "dead_man_stops": self.dead_man_stops,
            "feedback_stops": self.feedback_stops,
            "write_timeouts": self.write_timeouts,
            "odometry_reinits": self._odom.reinits,
            "guardian_pid": self._guardian.pid if self._guardian is not None else 0,
            "guardian_stops": self.guardian_stops,
            "guardian_frames": self.guardian_frames,
        }
        for reason, count in d.rejected.items():
            out[f"rejected_{reason}"] = count
        basic: codec.BasicSensors | None = self._feedback.get("basic")
        if basic is not None:
            out.update(
                battery_v=basic.battery_v,
                charger=basic.charger,
                charging=int(basic.charging),
                charged=int(basic.charged),
                adapter=int(basic.adapter),
                buttons=basic.buttons,
                over_current=basic.over_current,
                bumper_bits=basic.bumper,
                cliff_bits=basic.cliff,
                wheel_drop_bits=basic.wheel_drop,
            )
        if self.fw_version is not None:
            out.update(
                firmware_major=self.fw_version.major,
                firmware_minor=self.fw_version.minor,
                firmware_patch=self.fw_version.patch,
            )
        return out

    # -- the reader thread ------------------------------------------------------------------

    def _raise_if_failed(self) -> None:
        if self._thread_error is not None:
            err = self._thread_error
            raise DeviceIOError(f"the Kobuki reader thread failed: {err}") from err
        if self._failure is not None:
            raise self._failure

    def _fail(self, message: str) -> None:
        """From now on the base cannot be driven: zero at once, and every call but a stop raises."""
        with self._lock:
            if self._failure is not None:
                return
            self._failure = DeviceIOError(message)
            self._target, self._target_time = (0, 0), None
        # Not logged: the next state() or command() raises it, and the caller reports it once.

    def _run(self) -> None:
        try:
            while not self._stop_event.is_set():
                self._tend_guardian(time.monotonic())
                if self._port is None:
                    self._try_reconnect()
                    continue
                try:
                    self._poll_once()
                except self._serial.SerialTimeoutException:
                    self.write_timeouts += 1
                except (self._serial.SerialException, OSError) as err:
                    self._lost(err)
        except BaseException as err:  # a bug must not leave the wheels turning silently
            self._thread_error = err
            log.exception("Kobuki reader thread failed")

    def _poll_once(self) -> None:
        port = self._port
        if port is None:  # (the reader reconnects before it polls)
            return
        data = port.read(max(1, min(4096, port.in_waiting)))
        now = time.monotonic()
        lockstep = False
        if data:
            for frame in self._decoder.feed(data):
                lockstep |= self._handle(frame, now)
        cfg = self.config
        with self._lock:
            up = self._last_frame_time is not None and now - self._last_frame_time < cfg.link_timeout_s
            if self._link_was_up and not up:
                log.warning("Kobuki link quiet: no valid frame for %.0f ms", 1000 * cfg.link_timeout_s)
                self._want_version = True  # the base may have been power-cycled
            self._link_was_up = up
        if lockstep or now - self._last_sent_time >= 1.0 / cfg.command_rate_hz or self._dead_man_due(now):
            self._send_command(now)

    def _tend_guardian(self, now: float) -> None:
        guardian = self._guardian
        if guardian is None or self._guardian_gone:
            return
        try:
            news = guardian.tick(now)
        except GuardianLost as err:
            self._guardian_failed(str(err))
            return
        if news:
            self.guardian_stops += news.stops
            self.guardian_frames += news.frames
            if news.stops:
                log.warning(
                    "the Kobuki guardian stopped the wheels: this process sent it no heartbeat for "
                    "more than %g s (was it frozen?); carrying on from a stopped base",
                    self.config.dead_man_s,
                )

    def _dead_man_due(self, now: float) -> bool:
        with self._lock:
            expired = self._target_time is None or now - self._target_time > self.config.dead_man_s
            return expired and self._sent != (0, 0)

    def _handle(self, frame: Frame, now: float) -> bool:
        fb = codec.parse_feedback(frame.subpayloads)
        with self._lock:
            for name in ("basic", "docking_ir", "inertial", "cliff_adc", "current", "raw_gyro", "gp_input"):
                value = getattr(fb, name)
                if value is not None:
                    self._feedback[name] = value
            if fb.hw_version is not None:
                self.hw_version = fb.hw_version
            if fb.udid is not None:
                self.udid = fb.udid.udid
            if fb.controller_info is not None:
                self.controller_info = fb.controller_info
            if fb.fw_version is not None:
                self.fw_version = fb.fw_version
                self._want_version = False
                self._version_event.set()
            if fb.basic is not None:
                self._odom.update(fb.basic, fb.inertial)
            self._last_frame_time = now
            self._frame_times.append(now)
            listeners = list(self._listeners)
        for listener in listeners:
            try:
                listener(fb, now)
            except Exception:
                log.exception("a Kobuki feedback listener failed")
        return fb.basic is not None

    def _feedback_stale_locked(self, now: float) -> bool:
        """No valid frame for ``feedback_stop_s``: bumper, cliff and wheel drop are unseen."""
        return self._last_frame_time is None or now - self._last_frame_time > self.config.feedback_stop_s

    def _send_command(self, now: float) -> None:
        with self._lock:
            sr = self._target
            if self._target_time is None or now - self._target_time > self.config.dead_man_s:
                if sr != (0, 0) and self._sent != (0, 0):
                    self.dead_man_stops += 1
                sr = (0, 0)
            stale = self._feedback_stale_locked(now)
            if stale and not self._feedback_stale:
                self.feedback_stops += 1
                log.warning(
                    "no valid Kobuki feedback for %.0f ms (feedback_stop_s): wheels commanded to zero "
                    "until feedback returns",
                    1000 * self.config.feedback_stop_s,
                )
            elif self._feedback_stale and not stale:
                log.warning("Kobuki feedback is back: the wheels follow the host's commands again")
            self._feedback_stale = stale
            if stale:
                # Driving blind is never safe: zero while the base cannot tell us what it senses.
                sr = (0, 0)
            subs = [codec.base_control(*sr)] + self._outbox
            self._outbox = []
            if self._want_version and now - self._last_version_request >= _VERSION_REQUEST_PERIOD_S:
                self._last_version_request = now
                subs += [
                    codec.request_extra(codec.REQUEST_HW_VERSION | codec.REQUEST_FW_VERSION | codec.REQUEST_UDID),
                    codec.get_controller_gain(),
                ]
        port = self._port
        assert port is not None  # called by _poll_once, on an open port
        port.write(codec.frame(*subs))
        self._sent = sr
        self._last_sent_time = now

    def _lost(self, err: BaseException) -> None:
        log.warning("Kobuki port %s lost (%s); wheels commanded to zero, reconnecting", self.config.port, err)
        self._close_port_quietly()
        self._guardian_call("drop_port")
        now = time.monotonic()
        if self._lost_at is None:
            self._lost_at = now
        with self._lock:
            self.disconnects += 1
            # Nothing stale may resume after the return: zero until the host commands again.
            self._target, self._target_time, self._sent = (0, 0), None, (0, 0)
            self._decoder.reset()
            self._odom.reinit()
            self._want_version = True
            self._link_was_up = False
            self._backoff_s = self.config.reconnect_min_s
            self._next_attempt = now + self._backoff_s

    def _guardian_call(self, method: str, *args: object) -> None:
        if self._guardian is not None and not self._guardian_gone:
            try:
                getattr(self._guardian, method)(*args)
            except GuardianLost as err:
                self._guardian_failed(str(err))
            except OSError as err:
                self._guardian_failed(f"the Kobuki guardian (pid {self._guardian.pid}) cannot be reached ({err})")

    def _guardian_failed(self, what: str) -> None:
        self._guardian_gone = True
        self._fail(f"{what}: the wheels were stopped; ending rather than driving unguarded")

    def _try_reconnect(self) -> None:
        now = time.monotonic()
        cfg = self.config
        if self._failure is not None:
            self._stop_returned_base(now)  # nobody will drive it again, but it may still be moving
            return
        if now < self._next_attempt:
            self._stop_event.wait(min(0.05, self._next_attempt - now))
            return
        try:
            port = open_port(self.config.port, self._serial)
        except (DeviceStartError, ConfigError) as err:
            away = now - self._lost_at if self._lost_at is not None else 0.0
            if away >= cfg.reconnect_timeout_s:
                self._fail(
                    f"the Kobuki on {cfg.port} vanished {away:.1f} s ago and did not come back "
                    f"within reconnect_timeout_s = {cfg.reconnect_timeout_s:g} s (USB cable, power switch?); "
                    "no stop command can reach it: if it was moving when it vanished, it may still be"
                )
                return
            self._backoff_s = min(self.config.reconnect_max_s, self._backoff_s * 2.0)
            # The last attempt lands on the deadline: a base back at 2.9 s of 3 s is not given up.
            deadline = self._lost_at + cfg.reconnect_timeout_s if self._lost_at is not None else math.inf
            self._next_attempt = min(time.monotonic() + self._backoff_s, deadline)
            log.debug("Kobuki reconnect failed (%s); next try in %.1f s", err, self._next_attempt - now)
            return
        fd = port_fd(port)
        if fd is not None:
            self._guardian_call("give_port", fd)
        with self._lock:
            self._port = port
            self.reconnects += 1
            self._odom.reinit()
            self._lost_at = None
        log.warning("Kobuki port %s is back (reconnect %d)", self.config.port, self.reconnects)

    def _stop_returned_base(self, now: float) -> None:
        """After the run gave up on a vanished base: if it answers again, send it a stop (once)."""
        if self._port is not None or self._returned_stopped or now < self._next_attempt:
            self._stop_event.wait(0.05)
            return
        self._next_attempt = now + _RETURN_POLL_S
        try:
            port = open_port(self.config.port, self._serial)
        except (DeviceStartError, ConfigError):
            return
        try:
            self._returned_stopped = self._write_stop(port)
        finally:
            try:
                port.close()
            except Exception:  # a device that vanishes again can fail its close in many ways
                pass
        if self._returned_stopped:
            log.warning(
                "the Kobuki on %s came back after the run gave up on it: a stop command was sent", self.config.port
            )

    def _write_stop(self, port: Serial) -> bool:
        try:
            port.write(codec.frame(codec.base_control(0, 0)))
            port.flush()
        except (self._serial.SerialException, OSError) as err:
            log.warning("could not send the stop frame to the Kobuki: %s", err)
            return False
        return True

    def _close_port_quietly(self) -> None:
        port, self._port = self._port, None
        if port is not None:
            try:
                port.close()
            except Exception:  # closing a vanished device can fail in many ways; it is gone anyway
                pass

    def _shutdown(self) -> None:
        """Stop the thread, send a stop frame, let the guardian go, close the port."""
        self._stop_event.set()
        if self._thread.is_alive() and self._thread is not threading.current_thread():
            self._thread.join(timeout=2.0)
        try:
            self._send_final_stop()
        finally:
            if self._guardian is not None:
                self._guardian.close()  # after the stop frame: it may leave without writing
            self._close_port_quietly()

    def _send_final_stop(self) -> None:
        port = self._port
        if port is not None:
            self._write_stop(port)
            return
        if self._returned_stopped:
            return
        # The base vanished: one last try, in case it answers again now (it may still be moving).
        try:
            port = open_port(self.config.port, self._serial)
        except (DeviceStartError, ConfigError):
            log.warning("Kobuki port %s is not connected: could not send the stop frame", self.config.port)
            return
        try:
            if self._write_stop(port):
                self._returned_stopped = True
                log.warning("the Kobuki on %s answered again at the close: a stop command was sent", self.config.port)
        finally:
            try:
                port.close()
            except Exception:  # see _stop_returned_base
                pass
