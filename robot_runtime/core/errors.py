"""The project's exception hierarchy: one root, split by the phase in which things go wrong.

Each class mixes in the matching built-in exception so callers that only know Python's own
hierarchy (``except OSError``, ``except TimeoutError``) still catch the right things. Library
errors (pyserial, PortAudio, YAML) are translated into these at the boundary where they occur,
with ``raise ... from err`` so the original cause stays visible in debug output.
"""

from __future__ import annotations


class RobotRuntimeError(Exception):
    """Root of every error this project raises on purpose."""


class InputError(RobotRuntimeError, ValueError):
    """What the user gave cannot be used (a file, an option, recorded data); the CLI exits with 2."""


class ConfigError(InputError):
    """A configuration file or command-line value is missing, malformed or out of range.

    The message is one line that names the file, the key, the value and what is allowed.
    """

    def __init__(self, message: str, *, source: str | None = None, key: str | None = None):
        self.source = source
        self.key = key
        prefix = ""
        if source:
            prefix += f"{source}: "
        if key:
            prefix += f"{key}: "
        super().__init__(prefix + message)


class BackendNotFoundError(ConfigError):
    """The configuration names a backend that is not registered."""


class OutputError(RobotRuntimeError, OSError):
    """An output could not be written completely (a write error, a full disk, a recording cut short).

    The message says what was kept and what was lost; the CLI exits with 1, never 0.
    """


class MissingDependencyError(RobotRuntimeError, ImportError):
    """A backend needs an optional library or system package that is not installed."""


class DeviceError(RobotRuntimeError, OSError):
    """Root of errors raised by device drivers."""


class DeviceStartError(DeviceError):
    """A device could not be opened or configured (missing, busy, unsupported setting)."""


class DeviceIOError(DeviceError):
    """A device that was working failed while reading or writing (cable pulled, stream died)."""


class DeviceTimeoutError(DeviceError, TimeoutError):
    """A device did not answer within its deadline."""


class DeviceClosedError(DeviceError):
    """An operation was attempted on a driver that has already been closed."""
