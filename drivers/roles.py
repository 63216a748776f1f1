"""The device roles the runtime talks to: Microphone, Speaker and Base.

Each role is one small abstract class. Shared policy (closed-state checks, clamping to limits,
refusing to drive forward while a cliff or wheel drop is reported, stopping the wheels before a
base closes) lives here once; a backend implements only the primitives whose names start with
an underscore. Every driver is a context manager and ``close()`` is idempotent.

A backend is built by the registry through its role's ``from_config(config, context, ...)``;
``config`` is the backend's own settings dataclass (or None when it has none): the registry
pairs a backend with its settings class by name, so each backend narrows the parameter itself.
"""

from __future__ import annotations

import abc
import math
import threading
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Self

from robot_runtime.core.errors import DeviceClosedError
from robot_runtime.core.geometry import Pose

if TYPE_CHECKING:
    from robot_runtime.drivers.context import BackendContext, PoseSource

__all__ = ["Pose"]  # re-exported for backends: a base reports a Pose


@dataclass(frozen=True)
class Sample:
    """One sound-intensity sample: the level of one control step and when it was taken.

    ``timestamp_s`` is on the same clock as the control loop (``Clock.now()``), so the loop can
    tell how old the newest sample is.
    """

    level: float
    timestamp_s: float


@dataclass(frozen=True)
class BaseState:
    """What the base reports each step besides its pose.

    ``bumper`` means the robot is in contact with something (a contact turn is due);
    ``cliff`` or ``wheel_drop`` mean it must not drive forward until they clear.
    ``stale`` means the base's own feedback is too old to trust (bumper, cliff and wheel drop are
    unseen): the loop stops the wheels until it is fresh again.
    ``extra`` carries backend-specific telemetry (battery, link statistics) as plain numbers.
    """

    pose: Pose = field(default_factory=Pose)
    bumper: bool = False
    cliff: bool = False
    wheel_drop: bool = False
    extra: dict[str, float] = field(default_factory=dict)
    stale: bool = False

    @property
    def must_not_advance(self) -> bool:
        return self.cliff or self.wheel_drop


class Device(abc.ABC):
    """Lifecycle shared by every driver: open on construction or ``open()``, close once."""

    role = "device"

    def __init__(self) -> None:
        self._closed = False
        self._close_lock = threading.Lock()

    @property
    def closed(self) -> bool:
        return self._closed

    def _check_open(self) -> None:
        if self._closed:
            raise DeviceClosedError(f"{type(self).__name__}: the {self.role} is already closed")

    def close(self) -> None:
        """Release the device. Safe to call more than once and from a signal-driven shutdown."""
        with self._close_lock:
            if self._closed:
                return
            try:
                self._close()
            finally:
                self._closed = True

    def _close(self) -> None:  # noqa: B027 - optional hook, default does nothing
        """Backend hook: release resources."""

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()


class Microphone(Device):
    """Delivers one intensity sample per control step (the RMS level of that step's audio)."""

    role = "microphone"

    #: The largest level this microphone can physically report; the loop takes a larger one as a
    #: fault (a stale sample). A backend that knows its scale says so.
    full_scale: float = math.inf

    @classmethod
    def from_config(cls, config: Any, context: BackendContext, *, explorer: PoseSource | None = None) -> Self:
        """Build the backend from its settings and the shared context; ``explorer`` is where the
        robot is in a simulated sound field (None: the world's own body, or a real microphone)."""
        raise NotImplementedError(f"{cls.__name__} is not a registered {cls.role} backend (no from_config)")

    def read(self) -> Sample | None:
        """Return the next sample of the stream, or ``None`` if none has arrived yet.

        Samples are handed out in order, one per call; a backend that falls behind skips ahead
        to stay near the newest. The control loop judges staleness from ``Sample.timestamp_s``:
        a microphone that stops delivering keeps returning its last sample (or ``None``).
        """
        self._check_open()
        return self._read()

    @abc.abstractmethod
    def _read(self) -> Sample | None: ...

    def stats(self) -> dict[str, Any]:
        """Counters worth reporting (samples delivered, overflows...)."""
        return {}


class Speaker(Device):
    """Plays white noise (the nest's signal) with a volume in [0, 1]."""

    role = "speaker"

    def __init__(self) -> None:
        super().__init__()
        self._volume = 1.0
        self._playing = False

    @classmethod
    def from_config(cls, config: Any, context: BackendContext) -> Self:
        """Build the backend from its settings and the shared context."""
        raise NotImplementedError(f"{cls.__name__} is not a registered {cls.role} backend (no from_config)")

    @property
    def volume(self) -> float:
        return self._volume

    @property
    def playing(self) -> bool:
        return self._playing

    def set_volume(self, volume: float) -> None:
        self._check_open()
        if not math.isfinite(volume):
            raise ValueError(f"speaker volume must be a finite number in [0, 1], got {volume!r}")
        self._volume = min(1.0, max(0.0, float(volume)))
        self._apply_volume(self._volume)

    def start(self) -> None:
        self._check_open()
        if not self._playing:
            self._start()
            self._playing = True

    def stop(self) -> None:
        if self._playing and not self._closed:
            self._stop()
        self._playing = False

    def _close(self) -> None:
        self.stop()
        self._release()

    @abc.abstractmethod
    def _start(self) -> None: ...

    @abc.abstractmethod
    def _stop(self) -> None: ...

    @abc.abstractmethod
    def _apply_volume(self, volume: float) -> None: ...

    def _release(self) -> None:  # noqa: B027 - optional hook
        """Backend hook: free the output stream."""


@dataclass(frozen=True)
class BaseLimits:
    """Hard limits every base command is clamped to, whatever the controller asks for."""

    max_speed_m_s: float = 0.7
    max_turn_rate_rad_s: float = math.pi


class Base(Device):
    """A differential-drive base: velocity commands in, pose and contact sensors out."""

    role = "base"
    #: True when ``state().pose`` is already in the world frame (a simulated base's true pose);
    #: a real base reports odometry relative to where it was switched on.
    odometry_in_world_frame = False

    def __init__(self, limits: BaseLimits | None = None) -> None:
        super().__init__()
        self.limits = limits or BaseLimits()
        self._last_state = BaseState()
        self._last_command = (0.0, 0.0)

    @classmethod
    def from_config(cls, config: Any, context: BackendContext) -> Self:
        """Build the backend from its settings and the shared context."""
        raise NotImplementedError(f"{cls.__name__} is not a registered {cls.role} backend (no from_config)")

    @property
    def last_state(self) -> BaseState:
        """The state returned by the latest ``state()`` call (no device access)."""
        return self._last_state

    @property
    def last_command(self) -> tuple[float, float]:
        """The (speed m/s, turn rate rad/s) actually sent last, after clamping and safety."""
        return self._last_command

    def command(self, speed_m_s: float, turn_rate_rad_s: float) -> tuple[float, float]:
        """Drive at a forward speed and turn rate; returns what was actually sent.

        Values are clamped to ``limits``; non-finite values stop the base; forward motion is
        refused while the last state reports a cliff or a wheel drop (rotating in place and
        backing off stay allowed, so the robot can get itself out).
        """
        self._check_open()
        v, w = float(speed_m_s), float(turn_rate_rad_s)
        if not (math.isfinite(v) and math.isfinite(w)):
            v, w = 0.0, 0.0
        lim = self.limits
        v = min(lim.max_speed_m_s, max(-lim.max_speed_m_s, v))
        w = min(lim.max_turn_rate_rad_s, max(-lim.max_turn_rate_rad_s, w))
        if v > 0.0 and self._last_state.must_not_advance:
            v = 0.0
        self._send_velocity(v, w)
        self._last_command = (v, w)
        return v, w

    def stop(self) -> None:
        """Command zero velocity. Never raises on a closed base (shutdown paths call it blindly)."""
        if self._closed:
            return
        self._send_velocity(0.0, 0.0)
        self._last_command = (0.0, 0.0)

    def state(self) -> BaseState:
        """Pose and sensors as of now."""
        self._check_open()
        self._last_state = self._read_state()
        return self._last_state

    def _close(self) -> None:
        # Closing the base always stops it first, even if the stop itself fails half-way.
        try:
            self.stop()
        finally:
            self._release()

    @abc.abstractmethod
    def _send_velocity(self, speed_m_s: float, turn_rate_rad_s: float) -> None: ...

    @abc.abstractmethod
    def _read_state(self) -> BaseState: ...

    def _release(self) -> None:  # noqa: B027 - optional hook
        """Backend hook: close the port, join threads."""

    def stats(self) -> dict[str, Any]:
        return {}
