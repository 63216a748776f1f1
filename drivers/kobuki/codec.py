"""Kobuki serial protocol codec: commands to bytes, feedback sub-payloads to typed packets. No I/O.

A frame on the wire (both directions) is ``AA 55 | length | payload | checksum`` where the
payload is a run of sub-payloads ``id | len | data`` and the checksum is the XOR of the length
byte and every payload byte. ``frame()`` wraps one or several sub-payloads into a complete frame;
``parse_feedback()`` turns the sub-payloads of a validated frame (see ``robot_runtime.drivers.kobuki.decoder``)
into a ``Feedback`` of typed packets, ``parse_commands()`` does the same for host-to-base frames.

Every sub-payload is described once, in the tables ``COMMAND_FORMATS`` and ``FEEDBACK_FORMATS``
(id, field names, struct codes, ranges, scale factors, the packet type; the row type is
``formats.PacketFormat``), and that one description both builds and parses it: the command
builders (``base_control``, ``sound``, ...) and the feedback builders the emulator speaks
(``fb_basic``, ...) are one line each over the table, and the accepted lengths
(``COMMAND_LENGTHS``, ``FEEDBACK_LENGTHS``) are derived from it.

Also here: the (linear, angular) velocity <-> (speed, radius) conversion of the base-control
command, exactly as the firmware expects it, and the geometry constants it depends on.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

from robot_runtime.drivers.kobuki.formats import INT16_MAX as INT16_MAX  # the emulator clamps with them
from robot_runtime.drivers.kobuki.formats import INT16_MIN as INT16_MIN
from robot_runtime.drivers.kobuki.formats import Field, PacketFormat, Samples
from robot_runtime.drivers.kobuki.formats import subpayload as subpayload  # part of the codec's API

HEADER = b"\xaa\x55"

# Geometry (kobuki_core): see the protocol notes in docs/kobuki.md.
WHEEL_BASE_M = 0.230
WHEEL_RADIUS_M = 0.035
METRES_PER_TICK = 0.000085292090497737556558
TICKS_PER_METRE = 1.0 / METRES_PER_TICK
MAX_SPEED_M_S = 0.70
MAX_TURN_RATE_RAD_S = math.pi  # 180 deg/s
GYRO_DEG_S_PER_DIGIT = 0.00875

_HALF_BASE_MM = WHEEL_BASE_M * 1000.0 / 2.0  # 115 mm
_EPS = 1e-4

# Command ids (host -> base).
CMD_BASE_CONTROL = 1
CMD_SOUND = 3
CMD_SOUND_SEQUENCE = 4
CMD_REQUEST_EXTRA = 9
CMD_GP_OUTPUT = 12
CMD_SET_GAIN = 13
CMD_GET_GAIN = 14

# Feedback ids (base -> host).
FB_BASIC = 1
FB_DOCK_IR = 3
FB_INERTIAL = 4
FB_CLIFF = 5
FB_CURRENT = 6
FB_HW_VERSION = 10
FB_FW_VERSION = 11
FB_RAW_GYRO = 13
FB_GP_INPUT = 16
FB_UDID = 19
FB_CONTROLLER = 21
#: The order the firmware streams its sub-payloads in every cycle.
STREAM_ORDER = (FB_BASIC, FB_DOCK_IR, FB_INERTIAL, FB_CLIFF, FB_CURRENT, FB_RAW_GYRO, FB_GP_INPUT)

REQUEST_HW_VERSION = 0x01
REQUEST_FW_VERSION = 0x02
REQUEST_UDID = 0x08

SOUND_SEQUENCES = {"on": 0, "off": 1, "recharge": 2, "button": 3, "error": 4, "cleaning-start": 5, "cleaning-end": 6}

#: General-purpose output bits; the shadow word starts with every power rail on.
GP_OUTPUT_DEFAULT = 0x00F0
GP_LED1_RED, GP_LED1_GREEN, GP_LED2_RED, GP_LED2_GREEN = 0x100, 0x200, 0x400, 0x800

RECOMMENDED_FIRMWARE = ((1, 1, 4), (1, 2, 0))
COMPATIBLE_FIRMWARE_MAJOR = 1


# ---------------------------------------------------------------------------------------------
# Frames
# ---------------------------------------------------------------------------------------------


def checksum(body: bytes) -> int:
    """XOR of the length byte and every payload byte (``body`` = length byte + payload)."""
    c = 0
    for b in body:
        c ^= b
    return c


def frame(*subpayloads: bytes) -> bytes:
    """Wrap sub-payloads into one frame: header, length, payload, checksum."""
    payload = b"".join(subpayloads)
    if not payload:
        raise ValueError("a frame needs at least one sub-payload")
    if len(payload) > 255:
        raise ValueError(f"payload of {len(payload)} bytes does not fit a frame (at most 255)")
    body = bytes([len(payload)]) + payload
    return HEADER + body + bytes([checksum(body)])


def hex_string(data: bytes) -> str:
    """Spaced upper-case hex, the notation of the protocol notes and the CLI."""
    return " ".join(f"{b:02X}" for b in data)


def parse_hex(text: str) -> bytes:
    """Bytes from hex text; spaces, commas and ``0x`` prefixes are ignored."""
    cleaned = text.replace(",", " ").replace("0x", "").replace("0X", "")
    digits = "".join(cleaned.split())
    try:
        return bytes.fromhex(digits)
    except ValueError as err:
        raise ValueError(f"not hex bytes: {text!r} ({err})") from err


# ---------------------------------------------------------------------------------------------
# Feedback packets (base -> host)
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class BasicSensors:
    timestamp_ms: int
    bumper: int  # 0x01 right, 0x02 centre, 0x04 left
    wheel_drop: int  # 0x01 right, 0x02 left
    cliff: int  # 0x01 right, 0x02 centre, 0x04 left
    left_encoder: int
    right_encoder: int
    left_pwm: int
    right_pwm: int
    buttons: int
    charger: int
    battery_raw: int  # 0.1 V
    over_current: int  # 0x01 left, 0x02 right

    @property
    def battery_v(self) -> float:
        return self.battery_raw / 10.0

    @property
    def adapter(self) -> bool:
        return bool(self.charger & 0x10)

    @property
    def charging(self) -> bool:
        return (self.charger & 0x0F) == 6

    @property
    def charged(self) -> bool:
        return (self.charger & 0x0F) == 2


@dataclass(frozen=True)
class DockingIR:
    right: int
    central: int
    left: int


@dataclass(frozen=True)
class Inertial:
    angle_cdeg: int  # heading [0.01 deg]; cannot be reset, keep an offset
    angle_rate_cdeg_s: int

    @property
    def heading_rad(self) -> float:
        return math.radians(self.angle_cdeg / 100.0)


@dataclass(frozen=True)
class CliffADC:
    right: int
    central: int
    left: int


@dataclass(frozen=True)
class MotorCurrent:
    left: int  # 10 mA per unit (per the docs, unverified)
    right: int


@dataclass(frozen=True)
class Version:
    major: int
    minor: int
    patch: int

    def __str__(self) -> str:
        return f"{self.major}.{self.minor}.{self.patch}"

    @property
    def as_tuple(self) -> tuple[int, int, int]:
        return self.major, self.minor, self.patch


@dataclass(frozen=True)
class RawGyro:
    frame_id: int
    samples_deg_s: tuple[tuple[float, float, float], ...]  # robot frame (x, y, z), remapped and scaled


@dataclass(frozen=True)
class GPInput:
    digital: int  # 0x01-0x08 = DI0-3
    analog: tuple[int, int, int, int]  # 12-bit


@dataclass(frozen=True)
class UniqueDeviceId:
    udid: tuple[int, int, int]


@dataclass(frozen=True)
class ControllerInfo:
    type: int
    p: int
    i: int
    d: int


@dataclass(frozen=True)
class Feedback:
    """Everything one frame carried; absent sub-payloads are ``None``."""

    basic: BasicSensors | None = None
    docking_ir: DockingIR | None = None
    inertial: Inertial | None = None
    cliff_adc: CliffADC | None = None
    current: MotorCurrent | None = None
    hw_version: Version | None = None
    fw_version: Version | None = None
    raw_gyro: RawGyro | None = None
    gp_input: GPInput | None = None
    udid: UniqueDeviceId | None = None
    controller_info: ControllerInfo | None = None
    unknown_ids: tuple[int, ...] = field(default_factory=tuple)


def _u8(*names: str) -> tuple[Field, ...]:
    return tuple(Field(n, "B") for n in names)


def _versions(sub_id: int, name: str, old_numbers: dict[int, tuple[Any, ...]]) -> tuple[PacketFormat, PacketFormat]:
    """The version formats: patch, minor, major, 0; and old firmware's 2-byte number."""
    return (
        PacketFormat(sub_id, name, _u8("patch", "minor", "major"), unused=1, packet=Version),
        PacketFormat(sub_id, name, (Field("number", "H"),), packet=Version, known=old_numbers, known_default=(0, 0, 0)),
    )


# Old firmware sent versions as a 2-byte number; the official driver maps the known ones.
_OLD_HW_VERSIONS = {104: (1, 0, 4)}
_OLD_FW_VERSIONS = {123: (1, 0, 0), 10100: (1, 1, 0), 110: (1, 1, 0), 10101: (1, 1, 1), 111: (1, 1, 1)}

#: Every feedback sub-payload: id -> its formats (two for the versions: current and legacy).
FEEDBACK_FORMATS: dict[int, tuple[PacketFormat, ...]] = {
    f[0].sub_id: f
    for f in (
        (
            PacketFormat(
                FB_BASIC,
                "basic",
                (
                    Field("timestamp_ms", "H", wraps=True),
                    *_u8("bumper", "wheel_drop", "cliff"),
                    Field("left_encoder", "H", wraps=True),
                    Field("right_encoder", "H", wraps=True),
                    Field("left_pwm", "b"),
                    Field("right_pwm", "b"),
                    *_u8("buttons", "charger", "battery_raw", "over_current"),
                ),
                packet=BasicSensors,
            ),
        ),
        (PacketFormat(FB_DOCK_IR, "docking_ir", _u8("right", "central", "left"), packet=DockingIR),),
        (
            PacketFormat(
                FB_INERTIAL,
                "inertial",
                (Field("angle_cdeg", "h"), Field("angle_rate_cdeg_s", "h")),
                unused=3,
                packet=Inertial,
            ),
        ),
        (
            PacketFormat(
                FB_CLIFF, "cliff_adc", tuple(Field(n, "H") for n in ("right", "central", "left")), packet=CliffADC
            ),
        ),
        (PacketFormat(FB_CURRENT, "current", _u8("left", "right"), packet=MotorCurrent),),
        _versions(FB_HW_VERSION, "hw_version", _OLD_HW_VERSIONS),
        _versions(FB_FW_VERSION, "fw_version", _OLD_FW_VERSIONS),
        # The gyro chip is mounted rotated: robot x = -raw y, robot y = +raw x, robot z = +raw z.
        (
            PacketFormat(
                FB_RAW_GYRO,
                "raw_gyro",
                (Field("frame_id", "B", wraps=True), Field("count", "B")),
                samples=Samples("samples_deg_s", "h", 3, "count", GYRO_DEG_S_PER_DIGIT, ((1, -1), (0, 1), (2, 1))),
                packet=RawGyro,
            ),
        ),
        (
            PacketFormat(
                FB_GP_INPUT,
                "gp_input",
                (Field("digital", "H"), Field("analog", "H", count=4)),
                unused=6,
                packet=GPInput,
            ),
        ),
        (PacketFormat(FB_UDID, "udid", (Field("udid", "I", count=3),), packet=UniqueDeviceId),),
        (
            PacketFormat(
                FB_CONTROLLER,
                "controller_info",
                (Field("type", "B"), *(Field(n, "I") for n in "pid")),
                packet=ControllerInfo,
            ),
        ),
    )
}

#: Exact data lengths of the fixed-size feedback ids (raw gyro varies: ``raw_gyro_length_ok``).
FEEDBACK_LENGTHS: dict[int, tuple[int, ...]] = {
    sub_id: tuple(sorted(f.size for f in formats))
    for sub_id, formats in FEEDBACK_FORMATS.items()
    if all(f.samples is None for f in formats)
}


def raw_gyro_length_ok(length: int) -> bool:
    """Raw gyro data is a frame id, a count and 3 int16 per sample: 2 + 6 N bytes, N >= 1."""
    return FEEDBACK_FORMATS[FB_RAW_GYRO][0].length_ok(length)


def parse_feedback(subpayloads: Iterable[tuple[int, bytes]]) -> Feedback:
    """Typed packets from the (id, data) pairs of one validated feedback frame."""
    fields: dict[str, Any] = {}
    unknown = []
    for sub_id, data in subpayloads:
        data = bytes(data)
        formats = FEEDBACK_FORMATS.get(sub_id)
        if formats is None:
            unknown.append(sub_id)
            continue
        fmt = next((f for f in formats if f.length_ok(len(data))), None)
        if fmt is None:
            raise ValueError(f"feedback id {sub_id} ({formats[0].name}) cannot have {len(data)} data bytes")
        fields[fmt.name] = fmt.parse(data)
    return Feedback(**fields, unknown_ids=tuple(unknown))


# Feedback builders (the emulator and the tests speak the firmware's side).


def _fb(sub_id: int) -> PacketFormat:
    return FEEDBACK_FORMATS[sub_id][0]


def fb_basic(s: BasicSensors) -> bytes:
    return _fb(FB_BASIC).build_packet(s)


def fb_docking_ir(right: int = 0, central: int = 0, left: int = 0) -> bytes:
    return _fb(FB_DOCK_IR).build(right=right, central=central, left=left)


def fb_inertial(angle_cdeg: int, rate_cdeg_s: int) -> bytes:
    return _fb(FB_INERTIAL).build(angle_cdeg=angle_cdeg, angle_rate_cdeg_s=rate_cdeg_s)


def fb_cliff_adc(right: int, central: int, left: int) -> bytes:
    return _fb(FB_CLIFF).build(right=right, central=central, left=left)


def fb_current(left: int, right: int) -> bytes:
    return _fb(FB_CURRENT).build(left=left, right=right)


def fb_version(sub_id: int, version: tuple[int, int, int]) -> bytes:
    major, minor, patch = version
    return _fb(sub_id).build(major=major, minor=minor, patch=patch)


def fb_old_version(sub_id: int, number: int) -> bytes:
    """A version in old firmware's 2-byte form (``number`` as that firmware counted it)."""
    return FEEDBACK_FORMATS[sub_id][1].build(number=number)


def fb_raw_gyro(frame_id: int, raw_samples: Iterable[Sequence[int]]) -> bytes:
    """``raw_samples``: (x, y, z) int16 triplets in the chip's own axes."""
    return _fb(FB_RAW_GYRO).build(frame_id=frame_id, samples=raw_samples)


def fb_gp_input(digital: int = 0, analog: Sequence[int] = (0, 0, 0, 0)) -> bytes:
    return _fb(FB_GP_INPUT).build(digital=digital, analog=analog)


def fb_udid(udid: Sequence[int]) -> bytes:
    return _fb(FB_UDID).build(udid=udid)


def fb_controller_info(gain_type: int, p: int, i: int, d: int) -> bytes:
    return _fb(FB_CONTROLLER).build(type=gain_type, p=p, i=i, d=d)


# ---------------------------------------------------------------------------------------------
# Commands (host -> base)
# ---------------------------------------------------------------------------------------------

#: Every command sub-payload: id -> its format; the field names are the keys of ``Command.values``.
COMMAND_FORMATS: dict[int, PacketFormat] = {
    f.sub_id: f
    for f in (
        PacketFormat(CMD_BASE_CONTROL, "base_control", (Field("speed_mm_s", "h"), Field("radius_mm", "h"))),
        PacketFormat(CMD_SOUND, "sound", (Field("note", "H"), Field("duration_ms", "B"))),
        PacketFormat(CMD_SOUND_SEQUENCE, "sound_sequence", (Field("sequence", "B", hi=6),)),
        PacketFormat(CMD_REQUEST_EXTRA, "request_extra", (Field("flags", "H"),)),
        PacketFormat(CMD_GP_OUTPUT, "gp_output", (Field("bits", "H"),)),
        PacketFormat(CMD_SET_GAIN, "set_controller_gain", (Field("type", "B", hi=1), *(Field(n, "I") for n in "pid"))),
        PacketFormat(CMD_GET_GAIN, "get_controller_gain", unused=1),
    )
}

#: The exact data length of each command id.
COMMAND_LENGTHS: dict[int, tuple[int, ...]] = {sub_id: (f.size,) for sub_id, f in COMMAND_FORMATS.items()}


def base_control(speed_mm_s: int, radius_mm: int) -> bytes:
    """Base control: outer-wheel speed [mm/s] and turn radius [mm] (0 straight, 1 spin in place)."""
    return COMMAND_FORMATS[CMD_BASE_CONTROL].build(speed_mm_s=speed_mm_s, radius_mm=radius_mm)


def note_for_frequency(frequency_hz: float) -> int:
    """The sound command's note value: 1 / (f x 2.75 us), truncated like the official driver."""
    if not (math.isfinite(frequency_hz) and frequency_hz > 0):
        raise ValueError(f"tone frequency must be a positive number of Hz, got {frequency_hz!r}")
    note = int(1.0 / (frequency_hz * 2.75e-6))
    if not 1 <= note <= 0xFFFF:
        raise ValueError(f"tone frequency {frequency_hz} Hz is out of range (the base plays 5.6 Hz and up)")
    return note


def sound(note: int, duration_ms: int) -> bytes:
    """Sound tone with a raw note value (see ``note_for_frequency``) for up to 255 ms."""
    return COMMAND_FORMATS[CMD_SOUND].build(note=note, duration_ms=duration_ms)


def sound_sequence(number: int) -> bytes:
    """One of the built-in sequences: 0 on, 1 off, 2 recharge, 3 button, 4 error, 5/6 cleaning."""
    return COMMAND_FORMATS[CMD_SOUND_SEQUENCE].build(sequence=number)


def request_extra(flags: int) -> bytes:
    """Ask for hardware version (0x01), firmware version (0x02) and/or unique device id (0x08)."""
    return COMMAND_FORMATS[CMD_REQUEST_EXTRA].build(flags=flags)


def gp_output(bits: int) -> bytes:
    """The whole general-purpose output word (digital outs, power rails, LEDs)."""
    return COMMAND_FORMATS[CMD_GP_OUTPUT].build(bits=bits)


def set_controller_gain(gain_type: int, p: int, i: int, d: int) -> bytes:
    """Wheel PID gains (x1000); type 0 restores factory gains, 1 sets user gains (firmware >= 1.2.0)."""
    return COMMAND_FORMATS[CMD_SET_GAIN].build(type=gain_type, p=p, i=i, d=d)


def get_controller_gain() -> bytes:
    """Ask for the wheel PID gains; the answer is feedback id 21 in a later frame."""
    return COMMAND_FORMATS[CMD_GET_GAIN].build()


@dataclass(frozen=True)
class Command:
    """A command as the base sees it (the emulator and ``kobuki decode --commands``)."""

    name: str
    values: dict[str, Any]


def parse_commands(subpayloads: Iterable[tuple[int, bytes]]) -> list[Command]:
    """Typed commands from the (id, data) pairs of one validated host-to-base frame."""
    out = []
    for sub_id, data in subpayloads:
        data = bytes(data)
        fmt = COMMAND_FORMATS.get(sub_id)
        if fmt is None:
            out.append(Command("unknown", {"id": sub_id, "data": hex_string(data)}))
        else:
            out.append(Command(fmt.name, fmt.parse(data)))
    return out


# ---------------------------------------------------------------------------------------------
# (v, w) <-> (speed, radius)
# ---------------------------------------------------------------------------------------------


def _clamp_trunc(x: float) -> int:
    return int(min(float(INT16_MAX), max(float(INT16_MIN), x)))  # int() truncates toward zero


def twist_to_speed_radius(v_m_s: float, w_rad_s: float) -> tuple[int, int]:
    """Forward speed and turn rate to the base-control (speed [mm/s], radius [mm]) pair.

    The speed is that of the outer wheel. Cases are checked in the order the firmware's own
    driver uses: straight, spin in place (including radii of 1 mm or less), then arcs.
    """
    v, w = float(v_m_s), float(w_rad_s)
    if not (math.isfinite(v) and math.isfinite(w)):
        raise ValueError(f"velocity must be finite, got v={v_m_s!r}, w={w_rad_s!r}")
    if abs(w) < _EPS:
        speed, radius = 1000.0 * v, 0.0
    elif abs(v) < _EPS or abs(1000.0 * v / w) <= 1.0:
        speed, radius = _HALF_BASE_MM * w, 1.0
    else:
        radius = 1000.0 * v / w
        speed = (radius + _HALF_BASE_MM) * w if radius > 0 else (radius - _HALF_BASE_MM) * w
    return _clamp_trunc(speed), _clamp_trunc(radius)


def speed_radius_to_twist(speed_mm_s: int, radius_mm: int) -> tuple[float, float]:
    """The inverse: (speed, radius) back to (v [m/s], w [rad/s]).

    Radius 1 is a spin in place with the wheels at +-speed (positive = counter-clockwise);
    radius -1 is treated the same way (never produced by ``twist_to_speed_radius``; unverified).
    """
    if radius_mm == 0:
        return speed_mm_s / 1000.0, 0.0
    if abs(radius_mm) == 1:
        return 0.0, speed_mm_s / _HALF_BASE_MM
    outer = radius_mm + _HALF_BASE_MM if radius_mm > 0 else radius_mm - _HALF_BASE_MM
    w = speed_mm_s / outer
    return w * radius_mm / 1000.0, w


def wheel_speeds(v_m_s: float, w_rad_s: float) -> tuple[float, float]:
    """(left, right) wheel speeds in m/s of a differential drive with the Kobuki's wheel base."""
    half = WHEEL_BASE_M / 2.0
    return v_m_s - w_rad_s * half, v_m_s + w_rad_s * half
