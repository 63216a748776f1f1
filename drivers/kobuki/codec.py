"""Kobuki serial protocol codec: commands to bytes, feedback sub-payloads to typed packets. No I/O.

A frame on the wire (both directions) is ``AA 55 | length | payload | checksum`` where the
payload is a run of sub-payloads ``id | len | data`` and the checksum is the XOR of the length
byte and every payload byte. Command builders here return one *sub-payload*; ``frame()`` wraps one
or several of them into a complete frame. ``parse_feedback()`` turns the sub-payloads of a
validated frame (see ``drivers.kobuki.decoder``) into a ``Feedback`` of typed packets.

Also here: the (linear, angular) velocity <-> (speed, radius) conversion of the base-control
command, exactly as the firmware expects it, and the geometry constants it depends on.
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass, field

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
INT16_MIN, INT16_MAX = -32768, 32767

# Command ids (host -> base) and the exact data length of each.
CMD_BASE_CONTROL = 1
CMD_SOUND = 3
CMD_SOUND_SEQUENCE = 4
CMD_REQUEST_EXTRA = 9
CMD_GP_OUTPUT = 12
CMD_SET_GAIN = 13
CMD_GET_GAIN = 14
COMMAND_LENGTHS: dict[int, tuple[int, ...]] = {
    CMD_BASE_CONTROL: (4,), CMD_SOUND: (3,), CMD_SOUND_SEQUENCE: (1,), CMD_REQUEST_EXTRA: (2,),
    CMD_GP_OUTPUT: (2,), CMD_SET_GAIN: (13,), CMD_GET_GAIN: (1,),
}

# Feedback ids (base -> host). Raw gyro (13) has a variable length, checked by its own rule.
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
FEEDBACK_LENGTHS: dict[int, tuple[int, ...]] = {
    FB_BASIC: (15,), FB_DOCK_IR: (3,), FB_INERTIAL: (7,), FB_CLIFF: (6,), FB_CURRENT: (2,),
    FB_HW_VERSION: (2, 4), FB_FW_VERSION: (2, 4), FB_GP_INPUT: (16,), FB_UDID: (12,),
    FB_CONTROLLER: (13,),
}
#: The order the firmware streams its sub-payloads in every cycle.
STREAM_ORDER = (FB_BASIC, FB_DOCK_IR, FB_INERTIAL, FB_CLIFF, FB_CURRENT, FB_RAW_GYRO, FB_GP_INPUT)

REQUEST_HW_VERSION = 0x01
REQUEST_FW_VERSION = 0x02
REQUEST_UDID = 0x08

SOUND_SEQUENCES = {"on": 0, "off": 1, "recharge": 2, "button": 3, "error": 4,
                   "cleaning-start": 5, "cleaning-end": 6}

#: General-purpose output bits; the shadow word starts with every power rail on.
GP_OUTPUT_DEFAULT = 0x00F0
GP_LED1_RED, GP_LED1_GREEN, GP_LED2_RED, GP_LED2_GREEN = 0x100, 0x200, 0x400, 0x800

RECOMMENDED_FIRMWARE = ((1, 1, 4), (1, 2, 0))
COMPATIBLE_FIRMWARE_MAJOR = 1


def raw_gyro_length_ok(length: int) -> bool:
    """Raw gyro data is a frame id, a count and 3 int16 per sample: 2 + 6 N bytes, N >= 1."""
    return length >= 8 and (length - 2) % 6 == 0


# ---------------------------------------------------------------------------------------------
# Frames and commands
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


def subpayload(sub_id: int, data: bytes) -> bytes:
    if not 0 <= sub_id <= 255 or len(data) > 255:
        raise ValueError(f"sub-payload id {sub_id} with {len(data)} data bytes does not fit")
    return bytes([sub_id, len(data)]) + data


def _check_int(name: str, value: int, lo: int, hi: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise ValueError(f"{name} must be an integer, got {value!r}")
    if not lo <= value <= hi:
        raise ValueError(f"{name} must be in [{lo}, {hi}], got {value}")
    return value


def base_control(speed_mm_s: int, radius_mm: int) -> bytes:
    """Base control: outer-wheel speed [mm/s] and turn radius [mm] (0 straight, 1 spin in place)."""
    _check_int("speed_mm_s", speed_mm_s, INT16_MIN, INT16_MAX)
    _check_int("radius_mm", radius_mm, INT16_MIN, INT16_MAX)
    return subpayload(CMD_BASE_CONTROL, struct.pack("<hh", speed_mm_s, radius_mm))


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
    _check_int("note", note, 0, 0xFFFF)
    _check_int("duration_ms", duration_ms, 0, 255)
    return subpayload(CMD_SOUND, struct.pack("<HB", note, duration_ms))


def sound_sequence(number: int) -> bytes:
    """One of the built-in sequences: 0 on, 1 off, 2 recharge, 3 button, 4 error, 5/6 cleaning."""
    _check_int("sequence", number, 0, 6)
    return subpayload(CMD_SOUND_SEQUENCE, bytes([number]))


def request_extra(flags: int) -> bytes:
    """Ask for hardware version (0x01), firmware version (0x02) and/or unique device id (0x08)."""
    _check_int("flags", flags, 0, 0xFFFF)
    return subpayload(CMD_REQUEST_EXTRA, struct.pack("<H", flags))


def gp_output(bits: int) -> bytes:
    """The whole general-purpose output word (digital outs, power rails, LEDs)."""
    _check_int("bits", bits, 0, 0xFFFF)
    return subpayload(CMD_GP_OUTPUT, struct.pack("<H", bits))


def set_controller_gain(gain_type: int, p: int, i: int, d: int) -> bytes:
    """Wheel PID gains (x1000); type 0 restores factory gains, 1 sets user gains (firmware >= 1.2.0)."""
    _check_int("type", gain_type, 0, 1)
    for name, value in (("P", p), ("I", i), ("D", d)):
        _check_int(name, value, 0, 0xFFFFFFFF)
    return subpayload(CMD_SET_GAIN, struct.pack("<BIII", gain_type, p, i, d))


def get_controller_gain() -> bytes:
    """Ask for the wheel PID gains; the answer is feedback id 21 in a later frame."""
    return subpayload(CMD_GET_GAIN, b"\x00")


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


# ---------------------------------------------------------------------------------------------
# Feedback packets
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


# Old firmware sent versions as a 2-byte number; the official driver maps the known ones.
_OLD_HW_VERSIONS = {104: (1, 0, 4)}
_OLD_FW_VERSIONS = {123: (1, 0, 0), 10100: (1, 1, 0), 110: (1, 1, 0), 10101: (1, 1, 1), 111: (1, 1, 1)}


def _version(data: bytes, old_table: dict) -> Version:
    if len(data) == 2:
        return Version(*old_table.get(struct.unpack("<H", data)[0], (0, 0, 0)))
    patch, minor, major, _ = data
    return Version(major, minor, patch)


def _raw_gyro(data: bytes) -> RawGyro:
    frame_id, _count = data[0], data[1]
    n = (len(data) - 2) // 6
    raw = struct.unpack(f"<{3 * n}h", data[2:2 + 6 * n])
    s = GYRO_DEG_S_PER_DIGIT
    # The gyro chip is mounted rotated: robot x = -raw y, robot y = +raw x, robot z = +raw z.
    samples = tuple((-raw[3 * k + 1] * s, raw[3 * k] * s, raw[3 * k + 2] * s) for k in range(n))
    return RawGyro(frame_id, samples)


def _decode_one(sub_id: int, data: bytes):
    """(attribute name, packet) for a known feedback id with a validated length."""
    if sub_id == FB_BASIC:
        return "basic", BasicSensors(*struct.unpack("<HBBBHHbbBBBB", data))
    if sub_id == FB_DOCK_IR:
        return "docking_ir", DockingIR(*data)
    if sub_id == FB_INERTIAL:
        angle, rate = struct.unpack("<hh", data[:4])
        return "inertial", Inertial(angle, rate)
    if sub_id == FB_CLIFF:
        return "cliff_adc", CliffADC(*struct.unpack("<HHH", data))
    if sub_id == FB_CURRENT:
        return "current", MotorCurrent(data[0], data[1])
    if sub_id == FB_HW_VERSION:
        return "hw_version", _version(data, _OLD_HW_VERSIONS)
    if sub_id == FB_FW_VERSION:
        return "fw_version", _version(data, _OLD_FW_VERSIONS)
    if sub_id == FB_RAW_GYRO:
        return "raw_gyro", _raw_gyro(data)
    if sub_id == FB_GP_INPUT:
        values = struct.unpack("<8H", data)
        return "gp_input", GPInput(values[0], tuple(values[1:5]))
    if sub_id == FB_UDID:
        return "udid", UniqueDeviceId(tuple(struct.unpack("<III", data)))
    if sub_id == FB_CONTROLLER:
        return "controller_info", ControllerInfo(*struct.unpack("<BIII", data))
    return None


def parse_feedback(subpayloads) -> Feedback:
    """Typed packets from the (id, data) pairs of one validated feedback frame."""
    fields: dict = {}
    unknown = []
    for sub_id, data in subpayloads:
        decoded = _decode_one(sub_id, bytes(data))
        if decoded is None:
            unknown.append(sub_id)
        else:
            fields[decoded[0]] = decoded[1]
    return Feedback(**fields, unknown_ids=tuple(unknown))


# ---------------------------------------------------------------------------------------------
# Feedback builders (the emulator and the tests speak the firmware's side)
# ---------------------------------------------------------------------------------------------

def fb_basic(s: BasicSensors) -> bytes:
    return subpayload(FB_BASIC, struct.pack(
        "<HBBBHHbbBBBB", s.timestamp_ms & 0xFFFF, s.bumper, s.wheel_drop, s.cliff,
        s.left_encoder & 0xFFFF, s.right_encoder & 0xFFFF, s.left_pwm, s.right_pwm, s.buttons,
        s.charger, s.battery_raw, s.over_current))


def fb_docking_ir(right: int = 0, central: int = 0, left: int = 0) -> bytes:
    return subpayload(FB_DOCK_IR, bytes([right, central, left]))


def fb_inertial(angle_cdeg: int, rate_cdeg_s: int) -> bytes:
    return subpayload(FB_INERTIAL, struct.pack("<hh", angle_cdeg, rate_cdeg_s) + b"\x00\x00\x00")


def fb_cliff_adc(right: int, central: int, left: int) -> bytes:
    return subpayload(FB_CLIFF, struct.pack("<HHH", right, central, left))


def fb_current(left: int, right: int) -> bytes:
    return subpayload(FB_CURRENT, bytes([left, right]))


def fb_version(sub_id: int, version: tuple[int, int, int]) -> bytes:
    major, minor, patch = version
    return subpayload(sub_id, bytes([patch, minor, major, 0]))


def fb_raw_gyro(frame_id: int, raw_samples) -> bytes:
    """``raw_samples``: (x, y, z) int16 triplets in the chip's own axes."""
    flat = [c for sample in raw_samples for c in sample]
    return subpayload(FB_RAW_GYRO, bytes([frame_id & 0xFF, len(flat)]) + struct.pack(f"<{len(flat)}h", *flat))


def fb_gp_input(digital: int = 0, analog=(0, 0, 0, 0)) -> bytes:
    return subpayload(FB_GP_INPUT, struct.pack("<8H", digital, *analog, 0, 0, 0))


def fb_udid(udid) -> bytes:
    return subpayload(FB_UDID, struct.pack("<III", *udid))


def fb_controller_info(gain_type: int, p: int, i: int, d: int) -> bytes:
    return subpayload(FB_CONTROLLER, struct.pack("<BIII", gain_type, p, i, d))


# ---------------------------------------------------------------------------------------------
# Commands as the base sees them (the emulator and ``kobuki decode --commands``)
# ---------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class Command:
    name: str
    values: dict


def parse_commands(subpayloads) -> list[Command]:
    """Typed commands from the (id, data) pairs of one validated host-to-base frame."""
    out = []
    for sub_id, data in subpayloads:
        data = bytes(data)
        if sub_id == CMD_BASE_CONTROL:
            speed, radius = struct.unpack("<hh", data)
            out.append(Command("base_control", {"speed_mm_s": speed, "radius_mm": radius}))
        elif sub_id == CMD_SOUND:
            note, duration = struct.unpack("<HB", data)
            out.append(Command("sound", {"note": note, "duration_ms": duration}))
        elif sub_id == CMD_SOUND_SEQUENCE:
            out.append(Command("sound_sequence", {"sequence": data[0]}))
        elif sub_id == CMD_REQUEST_EXTRA:
            out.append(Command("request_extra", {"flags": struct.unpack("<H", data)[0]}))
        elif sub_id == CMD_GP_OUTPUT:
            out.append(Command("gp_output", {"bits": struct.unpack("<H", data)[0]}))
        elif sub_id == CMD_SET_GAIN:
            t, p, i, d = struct.unpack("<BIII", data)
            out.append(Command("set_controller_gain", {"type": t, "p": p, "i": i, "d": d}))
        elif sub_id == CMD_GET_GAIN:
            out.append(Command("get_controller_gain", {}))
        else:
            out.append(Command("unknown", {"id": sub_id, "data": hex_string(data)}))
    return out
