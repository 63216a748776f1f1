"""The one boundary to sounddevice: importing it, finding devices, translating PortAudio's errors.

Every PortAudio or sounddevice failure leaves this module as a ``robot_runtime.core.errors`` exception
with one line that says what went wrong and what to do: the PortAudio library missing (install the
Debian package ``libportaudio2``), no such device (the message lists the devices that exist), the
sound server not running (no devices at all), a busy device, an unsupported sample rate or
channel. PortAudio takes its list of devices once, when sounddevice is first imported, so a sound
server started later in the same process is not seen.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Any

from robot_runtime.core.errors import DeviceStartError, MissingDependencyError
from robot_runtime.core.extras import install_command

# PortAudio error codes (portaudio.h, PaErrorCode) this module explains.
PA_UNANTICIPATED_HOST_ERROR = -9999
PA_INVALID_CHANNEL_COUNT = -9998
PA_INVALID_SAMPLE_RATE = -9997
PA_INVALID_DEVICE = -9996
PA_DEVICE_UNAVAILABLE = -9985
EBUSY = 16

PORTAUDIO_HINT = (
    "the PortAudio library is missing: install the system package libportaudio2 "
    "(Debian/Ubuntu: apt-get install libportaudio2)"
)


def import_sounddevice() -> Any:
    """Import sounddevice, or explain which package is missing."""
    try:
        import sounddevice
    except OSError as err:  # raised by sounddevice itself when libportaudio cannot be loaded
        raise MissingDependencyError(f"cannot use the audio backends: {PORTAUDIO_HINT} ({err})") from err
    except ImportError as err:
        raise MissingDependencyError(
            f"cannot use the audio backends: the Python package sounddevice is missing "
            f"({install_command('robot')}) ({err})"
        ) from err
    return sounddevice


@dataclass(frozen=True)
class DeviceInfo:
    index: int
    name: str
    hostapi: str
    max_input_channels: int
    max_output_channels: int
    default_samplerate: float
    default_input: bool = False
    default_output: bool = False

    def channels(self, kind: str) -> int:
        return self.max_input_channels if kind == "input" else self.max_output_channels

    def label(self) -> str:
        return f"[{self.index}] {self.name} ({self.hostapi})"


def list_devices(sd: Any) -> list[DeviceInfo]:
    """Every device PortAudio knows, with the system defaults marked."""
    try:
        raw = sd.query_devices()
        hostapis = sd.query_hostapis()
    except sd.PortAudioError as err:
        raise DeviceStartError(f"cannot list the audio devices: {err}") from err
    din, dout = _default_indices(sd)
    return [
        DeviceInfo(
            index=i,
            name=d["name"],
            hostapi=hostapis[d["hostapi"]]["name"],
            max_input_channels=int(d["max_input_channels"]),
            max_output_channels=int(d["max_output_channels"]),
            default_samplerate=float(d["default_samplerate"]),
            default_input=(i == din),
            default_output=(i == dout),
        )
        for i, d in enumerate(raw)
    ]


def _default_indices(sd: Any) -> tuple[int, int]:
    try:
        din, dout = sd.default.device
    except (TypeError, ValueError):
        return -1, -1
    return _as_index(sd, din, "input"), _as_index(sd, dout, "output")


def _as_index(sd: Any, value: Any, kind: str) -> int:
    if value is None:
        return -1
    if isinstance(value, int):
        return value
    try:  # sd.default.device may have been set to a name
        return int(sd.query_devices(value, kind)["index"])
    except (ValueError, sd.PortAudioError):
        return -1


def device_table(devices: list[DeviceInfo]) -> str:
    """A plain-text table: index, defaults, name, host API, channels in/out, default rate."""
    if not devices:
        return "(no audio devices)"
    rows = [("", "index", "name", "host api", "in", "out", "default rate")]
    for d in devices:
        mark = (">" if d.default_input else " ") + ("<" if d.default_output else " ")
        rows.append(
            (
                mark,
                str(d.index),
                d.name,
                d.hostapi,
                str(d.max_input_channels),
                str(d.max_output_channels),
                f"{d.default_samplerate:g} Hz",
            )
        )
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    lines = [
        "  ".join(
            c.rjust(w) if i in (1, 4, 5) else c.ljust(w) for i, (c, w) in enumerate(zip(r, widths, strict=True))
        ).rstrip()
        for r in rows
    ]
    lines.append("> default input, < default output")
    return "\n".join(lines)


def server_hint() -> str:
    where = os.environ.get("PULSE_SERVER")
    server = f" at PULSE_SERVER={where}" if where else ""
    return (
        f"PortAudio sees no sound card and no sound server{server}: is the sound server "
        f"(pulseaudio or pipewire) running, and was it running before this program started?"
    )


def _available(devices: list[DeviceInfo], kind: str) -> str:
    if not devices:
        return "there are no audio devices at all: " + server_hint()
    usable = [d for d in devices if d.channels(kind) > 0]
    if not usable:
        return f"there are no {kind} devices: " + "; ".join(d.label() for d in devices)
    return f"{kind} devices: " + "; ".join(f"{d.label()}, {d.channels(kind)} ch" for d in usable)


def find_device(sd: Any, device: str | int | None, kind: str) -> DeviceInfo:
    """The device named by a name substring or an index (None or '' = the system default).

    A name matches case-insensitively as a substring; an exact name wins over substrings; two or
    more substring matches are an error that lists them.
    """
    assert kind in ("input", "output")
    devices = list_devices(sd)
    if isinstance(device, str):
        device = device.strip()
        if device.isdigit():
            device = int(device)
        elif not device:
            device = None
    if device is None:
        chosen = [d for d in devices if (d.default_input if kind == "input" else d.default_output)]
        if not chosen:
            raise DeviceStartError(f"no default {kind} device; {_available(devices, kind)}")
        return chosen[0]
    if isinstance(device, int):
        if not 0 <= device < len(devices):
            raise DeviceStartError(f"no audio device with index {device}; {_available(devices, kind)}")
        found = devices[device]
    else:
        wanted = device.lower()
        candidates = [d for d in devices if d.channels(kind) > 0]
        exact = [d for d in candidates if d.name.lower() == wanted]
        matches = exact or [d for d in candidates if wanted in d.name.lower()]
        if not matches:
            raise DeviceStartError(f"no {kind} device matches {device!r}; {_available(devices, kind)}")
        if len(matches) > 1:
            listed = "; ".join(d.label() for d in matches)
            raise DeviceStartError(
                f"{device!r} matches {len(matches)} {kind} devices ({listed}): give more of the name or the index"
            )
        found = matches[0]
    if found.channels(kind) == 0:
        raise DeviceStartError(f"device {found.label()} has no {kind} channels; {_available(devices, kind)}")
    return found


def translate(
    err: BaseException, sd: Any, device: DeviceInfo, kind: str, sample_rate_hz: float, channels: int
) -> DeviceStartError:
    """A PortAudio error on opening a stream, as one line that says what to change."""
    code = err.args[1] if len(err.args) > 1 and isinstance(err.args[1], int) else None
    host = err.args[2] if len(err.args) > 2 else None
    text = str(err)
    where = f"{kind} device {device.label()}"
    if code == PA_INVALID_SAMPLE_RATE:
        return DeviceStartError(
            f"the {where} does not support a sample rate of {sample_rate_hz:.0f} Hz "
            f"(its default rate is {device.default_samplerate:g} Hz): set sample_rate_hz"
        )
    if code == PA_INVALID_CHANNEL_COUNT:
        return DeviceStartError(
            f"the {where} has {device.channels(kind)} channel(s), "
            f"{channels} were asked for: set channel to a smaller index"
        )
    busy = (
        code == PA_DEVICE_UNAVAILABLE
        or "busy" in text.lower()
        or (
            code == PA_UNANTICIPATED_HOST_ERROR
            and isinstance(host, tuple)
            and len(host) > 1
            and abs(int(host[1])) == EBUSY
        )
    )
    if busy:
        return DeviceStartError(
            f"the {where} is busy (another program is using it): close that program "
            f"or choose the sound server's device (e.g. 'pulse' or 'default') ({text})"
        )
    if code == PA_INVALID_DEVICE:
        return DeviceStartError(f"the {where} is no longer available ({text}); {_available(list_devices(sd), kind)}")
    return DeviceStartError(f"cannot open the {where} at {sample_rate_hz:.0f} Hz: {text}")


def open_stream(
    sd: Any,
    kind: str,
    device: DeviceInfo,
    *,
    sample_rate_hz: int,
    channels: int,
    blocksize: int,
    callback: Any,
    latency: str,
) -> Any:
    """Check the settings and open (not start) an input or output stream of float32 samples."""
    check = sd.check_input_settings if kind == "input" else sd.check_output_settings
    cls = sd.InputStream if kind == "input" else sd.OutputStream
    try:
        check(device=device.index, channels=channels, dtype="float32", samplerate=sample_rate_hz)
        return cls(
            device=device.index,
            channels=channels,
            dtype="float32",
            samplerate=sample_rate_hz,
            blocksize=blocksize,
            callback=callback,
            latency=latency,
        )
    except sd.PortAudioError as err:
        raise translate(err, sd, device, kind, sample_rate_hz, channels) from err
    except ValueError as err:  # sounddevice's own argument checks
        raise DeviceStartError(f"cannot open the {kind} device {device.label()}: {err}") from err
