"""Command-line options of the rerun telemetry, shared by ``run``, ``nest`` and the simulators.

``make_options(...)`` checks the values of the ``--telemetry``, ``--telemetry-url``,
``--record``, ``--recording-id`` and ``--robot-name`` options (added by
``robot_runtime.cli.telemetry_args``) into ``TelemetryOptions``; ``rerun_sink.observer_for(options)``
is the ``RunObserver`` they ask for. This module imports nothing else of the telemetry package, so
the stream, layout and observer modules can all import it.

This module never imports rerun: a run without telemetry must not pay for (or depend on) it.
The values are checked here, before the robot moves, so a typo in a URL is a one-line
configuration error instead of a silent run without a viewer.
"""

from __future__ import annotations

import os
import re
import uuid
from dataclasses import dataclass
from pathlib import Path
from urllib.parse import urlsplit

from robot_runtime.core.errors import ConfigError
from robot_runtime.core.files import output_file_problem

MODES = ("none", "spawn", "connect")
DEFAULT_PORT = 9876
DEFAULT_URL = f"rerun+http://127.0.0.1:{DEFAULT_PORT}/proxy"
APPLICATION_ID = "robot-runtime"
_NAME_RE = re.compile(r"^[A-Za-z0-9_-]+$")
_URL_SCHEMES = ("rerun+http", "rerun+https", "rerun")


@dataclass(frozen=True)
class TelemetryOptions:
    """Where the telemetry goes. ``mode`` none + no ``record_path`` means telemetry is off."""

    mode: str = "none"  # "none", "spawn" (start a local viewer) or "connect" (stream to url)
    url: str = DEFAULT_URL  # viewer address for connect; its port is the spawned viewer's port
    record_path: str | None = None  # also save everything to this .rrd file
    recording_id: str | None = None  # shared id so several robots land in one recording
    robot_name: str | None = None  # entity prefix robots/NAME; None: the config's robot name
    application_id: str = APPLICATION_ID

    @property
    def enabled(self) -> bool:
        return self.mode != "none" or self.record_path is not None

    @property
    def streams(self) -> bool:
        """True when data should go to a live viewer (spawned or remote)."""
        return self.mode in ("spawn", "connect")


def parse_url(url: str) -> tuple[str, str, int]:
    """Normalise a viewer address into (url, host, port); ``HOST:PORT`` alone is accepted."""
    text = url.strip()
    if "://" not in text:
        text = f"rerun+http://{text}"
    parts = urlsplit(text)
    hint = f"expected rerun+http://HOST:{DEFAULT_PORT}/proxy (or HOST:PORT)"
    if parts.scheme not in _URL_SCHEMES:
        raise ConfigError(f"unsupported scheme {parts.scheme!r} in {url!r}; {hint}", key="--telemetry-url")
    try:
        port = parts.port or DEFAULT_PORT
    except ValueError as err:
        raise ConfigError(f"bad port in {url!r}; {hint}", key="--telemetry-url") from err
    host = parts.hostname
    if not host:
        raise ConfigError(f"no host in {url!r}; {hint}", key="--telemetry-url")
    if parts.path not in ("", "/", "/proxy"):
        raise ConfigError(f"path {parts.path!r} in {url!r} is not /proxy; {hint}", key="--telemetry-url")
    scheme = "rerun+http" if parts.scheme == "rerun" else parts.scheme
    shown_host = f"[{host}]" if ":" in host else host
    return f"{scheme}://{shown_host}:{port}/proxy", host, port


def check_name(name: str, key: str) -> str:
    if not _NAME_RE.match(name):
        raise ConfigError(
            f"{name!r} may only contain letters, digits, '_' and '-' "
            "(it becomes part of the rerun entity path robots/NAME)",
            key=key,
        )
    return name


def entity_name(name: str) -> str:
    """A config robot name made safe for an entity path (spaces and slashes become '_')."""
    cleaned = re.sub(r"[^A-Za-z0-9_-]+", "_", name.strip()).strip("_")
    return cleaned or "robot"


#: Values of rerun's own off switch, the ``RERUN`` environment variable.
RERUN_OFF = ("0", "false", "no", "off")


def _check_rerun_enabled(option: str) -> None:
    """rerun ignores every call while ``RERUN=off``: a recording would be empty, a viewer blank."""
    value = os.environ.get("RERUN", "")
    if value.strip().lower() in RERUN_OFF:
        raise ConfigError(
            f"the environment sets RERUN={value}, which switches rerun off: nothing would be "
            "recorded or shown; unset RERUN (or set RERUN=on)",
            key=option,
        )


def make_options(
    *,
    mode: str = "none",
    url: str = DEFAULT_URL,
    record_path: str | Path | None = None,
    recording_id: str | None = None,
    robot_name: str | None = None,
    overwrite: bool = False,
    record_option: str = "--record",
) -> TelemetryOptions:
    """Validated ``TelemetryOptions`` (raises ``ConfigError`` with the offending option named).

    ``record_path`` must be a new file in a folder that takes files, or an existing one with
    ``overwrite`` (``--force``); ``record_option`` is how the command line calls it.
    """
    if mode not in MODES:
        raise ConfigError(f"{mode!r} is not one of {', '.join(MODES)}", key="--telemetry")
    if mode != "none" or record_path is not None:
        _check_rerun_enabled(record_option if record_path is not None else "--telemetry")
    norm_url = parse_url(url)[0]
    record = None
    if record_path is not None:
        path = Path(record_path)
        if path.suffix != ".rrd":
            raise ConfigError(f"{str(path)!r} should end in .rrd", key=record_option)
        problem = output_file_problem(path, force=overwrite)  # a folder that takes files, no file lost
        if problem:
            raise ConfigError(problem, key=record_option)
        record = str(path)
    if recording_id is not None and not recording_id.strip():
        raise ConfigError("the recording id is empty", key="--recording-id")
    if robot_name is not None:
        check_name(robot_name, "--robot-name")
    return TelemetryOptions(
        mode=mode,
        url=norm_url,
        record_path=record,
        recording_id=recording_id.strip() if recording_id else None,
        robot_name=robot_name,
    )


def new_recording_id() -> str:
    return str(uuid.uuid4())
