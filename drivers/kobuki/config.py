"""Settings of the ``kobuki`` base backend (``backends.base: {backend: kobuki, ...}``).

Validated when the configuration is loaded, before any port is touched; this module must not
import ``serial``. Keys:

- ``port``: serial port or pyserial URL (``/dev/kobuki``, ``/dev/ttyUSB0``, ``spy:///dev/kobuki``).
- ``dead_man_s``: no new command for this long -> the driver sends zero (the firmware keeps its
  last command forever); the guardian process uses the same period for the runtime's heartbeat.
- ``guardian``: start the out-of-process guardian that stops the wheels when the runtime dies or
  freezes (default true; it needs a port with a file descriptor: a device, ``spy://``,
  ``socket://``).
- ``command_rate_hz``: base-control frames go out after every valid feedback frame (50 Hz in
  lockstep); when feedback stops they still go out at this rate.
- ``link_timeout_s``: no valid frame for this long -> the link is reported down.
- ``feedback_stop_s``: no valid frame for this long -> the wheels are commanded to zero until
  feedback returns (the bumper, cliff and wheel-drop sensors are unseen meanwhile); the default
  is eight control periods at 40 Hz, ten feedback frames.
- ``reconnect_min_s`` / ``reconnect_max_s``: back-off between attempts to reopen a vanished port
  (doubling from min to max).
- ``reconnect_timeout_s``: a port that stays away this long ends the run (the driver fails every
  further call; the wheels were commanded to zero when it vanished).
- ``start_timeout_s``: how long to wait at start for the firmware version answer.
- ``max_speed_m_s`` / ``max_turn_rate_rad_s``: hard limits every command is clamped to.
- ``use_gyro``: heading from the gyro (true) or from the wheels (false).
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass

from robot_runtime.core.errors import ConfigError
from robot_runtime.core.schema import spec


def _spy_file(port: str) -> str | None:
    """The file a ``spy://...?file=NAME`` URL writes its traffic to, or None."""
    if not port.startswith("spy://"):
        return None
    from urllib.parse import parse_qs, urlsplit

    found = parse_qs(urlsplit(port).query).get("file")
    return found[-1] if found else None


@dataclass(frozen=True)
class KobukiConfig:
    port: str = spec("/dev/kobuki", doc="serial port or pyserial URL of the base")
    dead_man_s: float = spec(0.6, gt=0.0, le=5.0, doc="send zero when no command came for this long [s]")
    command_rate_hz: float = spec(
        20.0, ge=10.0, le=100.0, doc="minimum base-control rate when feedback is missing [Hz]"
    )
    link_timeout_s: float = spec(0.1, gt=0.0, le=5.0, doc="no valid frame for this long = link down [s]")
    feedback_stop_s: float = spec(
        0.2, gt=0.0, le=5.0, doc="no valid frame for this long = wheels stopped until feedback returns [s]"
    )
    reconnect_min_s: float = spec(0.5, gt=0.0, le=60.0, doc="first delay before reopening a lost port [s]")
    reconnect_max_s: float = spec(5.0, gt=0.0, le=600.0, doc="longest delay between reopen attempts [s]")
    reconnect_timeout_s: float = spec(
        3.0, gt=0.0, le=3600.0, doc="a base away this long ends the run with an error [s]"
    )
    start_timeout_s: float = spec(3.0, gt=0.0, le=60.0, doc="wait this long for the firmware version [s]")
    max_speed_m_s: float = spec(0.7, gt=0.0, le=0.7, doc="speed limit [m/s] (the base's own is 0.7)")
    max_turn_rate_rad_s: float = spec(
        math.pi, gt=0.0, le=math.pi, doc="turn-rate limit [rad/s] (the gyro degrades above 1.9)"
    )
    use_gyro: bool = spec(True, doc="heading from the gyro (true) or from wheel odometry (false)")
    guardian: bool = spec(True, doc="a separate process stops the wheels if the runtime dies or freezes")

    def validate(self) -> None:
        if not self.port.strip():
            raise ConfigError("port is empty: give a device such as /dev/kobuki or a pyserial URL", key="port")
        spy_file = _spy_file(self.port)
        if spy_file is not None and os.path.lexists(spy_file):
            raise ConfigError(
                f"the spy:// log file {spy_file!r} already exists: pyserial would write over it; "
                "remove it or name a new file",
                key="port",
            )
        if self.reconnect_max_s < self.reconnect_min_s:
            raise ConfigError(
                f"reconnect_max_s ({self.reconnect_max_s}) is below reconnect_min_s "
                f"({self.reconnect_min_s}); make it at least as large",
                key="reconnect_max_s",
            )
