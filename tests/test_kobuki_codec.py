"""Byte-level tests of the Kobuki codec, decoder and odometry (vectors from tests/kobuki_vectors.json)."""

from __future__ import annotations

import math
import random

import pytest

from robot_runtime.core.errors import ConfigError
from robot_runtime.core.schema import build
from robot_runtime.drivers.kobuki import codec
from robot_runtime.drivers.kobuki.config import KobukiConfig
from robot_runtime.drivers.kobuki.decoder import FrameDecoder
from robot_runtime.drivers.kobuki.formats import CODE_RANGES
from robot_runtime.drivers.kobuki.odometry import Odometry, tick_delta
from tests.support import KOBUKI_VECTORS as VECTORS
from tests.support import run_python


def _decode_one(hex_text: str) -> codec.Feedback:
    dec = FrameDecoder()
    frames = dec.feed(codec.parse_hex(hex_text))
    assert len(frames) == 1, dec.stats()
    return codec.parse_feedback(frames[0].subpayloads)


@pytest.mark.parametrize("vec", VECTORS["commands"], ids=lambda v: v["name"])
def test_command_vectors(vec):
    if "build" in vec:
        name, *args = vec["build"]
        sub = getattr(codec, name)(*args)
    else:
        sr = codec.twist_to_speed_radius(*vec["twist"])
        assert list(sr) == vec["expect_sr"]
        sub = codec.base_control(*sr)
    assert codec.hex_string(codec.frame(sub)) == vec["hex"]


@pytest.mark.parametrize("vec", VECTORS["twist_edge_cases"], ids=lambda v: v["name"])
def test_twist_edge_cases(vec):
    assert list(codec.twist_to_speed_radius(*vec["twist"])) == vec["expect_sr"]


@pytest.mark.parametrize("vec", VECTORS["feedback"], ids=lambda v: v["name"])
def test_feedback_vectors(vec):
    fb = _decode_one(vec["hex"])
    for packet, fields in vec["expect"].items():
        got = getattr(fb, packet)
        assert got is not None, packet
        for key, value in fields.items():
            actual = getattr(got, key)
            assert (list(actual) if isinstance(actual, tuple) else actual) == value, (packet, key)


@pytest.mark.parametrize("vec", VECTORS["streams"], ids=lambda v: v["name"])
def test_stream_vectors(vec):
    data = codec.parse_hex(vec["hex"])
    whole = FrameDecoder()
    assert len(whole.feed(data)) == vec["expect_frames"]
    assert whole.rejected_total >= 1
    # Byte-at-a-time delivery must give the same frames and the same verdicts.
    trickle = FrameDecoder()
    frames = [f for b in data for f in trickle.feed(bytes([b]))]
    assert len(frames) == vec["expect_frames"]
    assert trickle.rejected == whole.rejected


@pytest.mark.parametrize("vec", VECTORS["odometry"], ids=lambda v: v["name"])
def test_odometry_wrap_vectors(vec):
    assert tick_delta(vec["prev"], vec["cur"]) == vec["delta"]


def test_twist_conversion_rules():
    assert codec.twist_to_speed_radius(0.0, 0.0) == (0, 0)
    # Truncation toward zero, both signs.
    assert codec.twist_to_speed_radius(0.0009, 0.0) == (0, 0)
    assert codec.twist_to_speed_radius(-0.0209, 0.0) == (-20, 0)
    # int16 clamping.
    assert codec.twist_to_speed_radius(50.0, 0.0) == (32767, 0)
    assert codec.twist_to_speed_radius(-50.0, 0.0) == (-32768, 0)
    assert codec.twist_to_speed_radius(100.0, 0.001) == (32767, 32767)
    # Tiny |v| with real w is a spin; negative radius arc; R exactly 1 mm is a spin.
    assert codec.twist_to_speed_radius(5e-5, -2.0) == (-230, 1)
    assert codec.twist_to_speed_radius(0.001, 1.0) == (115, 1)
    assert codec.twist_to_speed_radius(-0.2, 0.5) == (-257, -400)
    with pytest.raises(ValueError):
        codec.twist_to_speed_radius(math.nan, 0.0)


@pytest.mark.parametrize("v,w", [(0.3, 0.5), (0.1, -0.5), (-0.2, 0.4), (0.0, 1.3), (0.0, -0.7), (0.45, 0.0)])
def test_inverse_conversion_round_trip(v, w):
    back_v, back_w = codec.speed_radius_to_twist(*codec.twist_to_speed_radius(v, w))
    assert back_v == pytest.approx(v, abs=3e-3)
    assert back_w == pytest.approx(w, abs=1e-2)


def test_every_feedback_subpayload_round_trips():
    basic = codec.BasicSensors(65535, 0x04, 0x02, 0x01, 12345, 54321, -100, 100, 0x04, 0x16, 152, 0x02)
    raw = [(100, 200, 300), (-1, -2, -3), (7, 8, 9)]
    payload = [
        codec.fb_basic(basic),
        codec.fb_docking_ir(0x01, 0x08, 0x20),
        codec.fb_inertial(-9000, 150),
        codec.fb_cliff_adc(1, 2, 4095),
        codec.fb_current(3, 250),
        codec.fb_raw_gyro(42, raw),
        codec.fb_gp_input(0x0F, (1, 2, 3, 4095)),
        codec.fb_version(codec.FB_HW_VERSION, (1, 0, 4)),
        codec.fb_version(codec.FB_FW_VERSION, (1, 1, 4)),
        codec.fb_udid((1, 2, 0xFFFFFFFF)),
        codec.fb_controller_info(1, 100000, 100, 2000),
        codec.subpayload(200, b"\x01\x02\x03"),
    ]
    fb = _decode_one(codec.hex_string(codec.frame(*payload)))
    assert fb.basic == basic
    assert fb.basic.battery_v == pytest.approx(15.2) and fb.basic.adapter and fb.basic.charging
    assert fb.docking_ir == codec.DockingIR(0x01, 0x08, 0x20)
    assert fb.inertial.angle_cdeg == -9000 and fb.inertial.heading_rad == pytest.approx(-math.pi / 2)
    assert fb.cliff_adc == codec.CliffADC(1, 2, 4095)
    assert fb.current == codec.MotorCurrent(3, 250)
    s = codec.GYRO_DEG_S_PER_DIGIT
    assert fb.raw_gyro.frame_id == 42 and len(fb.raw_gyro.samples_deg_s) == 3
    assert fb.raw_gyro.samples_deg_s[0] == pytest.approx((-200 * s, 100 * s, 300 * s))
    assert fb.gp_input == codec.GPInput(0x0F, (1, 2, 3, 4095))
    assert str(fb.hw_version) == "1.0.4" and str(fb.fw_version) == "1.1.4"
    assert fb.udid.udid == (1, 2, 0xFFFFFFFF)
    assert fb.controller_info == codec.ControllerInfo(1, 100000, 100, 2000)
    assert fb.unknown_ids == (200,)


def test_streamed_frame_sizes_match_the_protocol():
    emu_like = [
        codec.fb_basic(codec.BasicSensors(*[0] * 12)),
        codec.fb_docking_ir(),
        codec.fb_inertial(0, 0),
        codec.fb_cliff_adc(0, 0, 0),
        codec.fb_current(0, 0),
        codec.fb_raw_gyro(0, [(0, 0, 0)] * 2),
        codec.fb_gp_input(),
    ]
    assert len(codec.frame(*emu_like)) == 81
    emu_like[5] = codec.fb_raw_gyro(0, [(0, 0, 0)] * 3)
    assert len(codec.frame(*emu_like)) == 87


def test_old_two_byte_version_forms():
    old = codec.frame(
        codec.subpayload(codec.FB_HW_VERSION, (104).to_bytes(2, "little")),
        codec.subpayload(codec.FB_FW_VERSION, (10101).to_bytes(2, "little")),
    )
    fb = _decode_one(codec.hex_string(old))
    assert fb.hw_version.as_tuple == (1, 0, 4) and fb.fw_version.as_tuple == (1, 1, 1)


def test_decoder_rejection_reasons():
    good = codec.frame(codec.fb_current(1, 2))
    cases = {
        "empty": codec.HEADER + b"\x00\x00",
        "sub_length": codec.frame(codec.subpayload(codec.FB_CURRENT, b"\x01\x02\x03")),
        "overrun": codec.HEADER + bytes([4, 6, 5, 1, 2]) + bytes([4 ^ 6 ^ 5 ^ 1 ^ 2]),
        "checksum": good[:-1] + bytes([good[-1] ^ 0x40]),
    }
    for reason, bad in cases.items():
        dec = FrameDecoder()
        frames = dec.feed(bad + good)
        assert [f.raw for f in frames] == [good], reason
        assert dec.rejected[reason] == 1 and dec.rejected_total == 1, (reason, dec.rejected)
    # A stray byte after the last sub-payload is an overrun too.
    tail = codec.HEADER + bytes([5]) + codec.fb_current(1, 2) + b"\x07"
    tail += bytes([codec.checksum(tail[2:])])
    dec = FrameDecoder()
    assert dec.feed(tail) == [] and dec.rejected["overrun"] == 1
    # Raw gyro must carry a count that matches its length.
    bad_gyro = codec.frame(codec.subpayload(codec.FB_RAW_GYRO, bytes([0, 5]) + bytes(12)))
    dec = FrameDecoder()
    assert dec.feed(bad_gyro) == [] and dec.rejected["sub_length"] == 1


def test_real_frame_inside_a_rejected_candidate_is_found():
    real = bytes.fromhex(VECTORS["feedback"][0]["hex"].replace(" ", ""))
    # A fake header claiming 30 bytes: the real frame starts 3 bytes into its payload.
    stream = codec.HEADER + bytes([30]) + b"\x00\x00\x00" + real + real
    dec = FrameDecoder()
    frames = [f for chunk in (stream[:10], stream[10:40], stream[40:]) for f in dec.feed(chunk)]
    assert [f.raw for f in frames] == [real, real]
    assert [f.offset for f in frames] == [6, 6 + len(real)]
    assert dec.rejected_total == 1


def test_decoder_holds_a_half_frame_and_a_trailing_header_byte():
    real = codec.frame(codec.fb_current(1, 2))
    dec = FrameDecoder()
    assert dec.feed(b"\x01\x02" + real[:1]) == [] and dec.pending == 1
    assert dec.feed(real[1:5]) == [] and dec.pending == 5
    assert [f.raw for f in dec.feed(real[5:])] == [real]
    assert dec.bytes_skipped == 2 and dec.pending == 0


def test_odometry_drives_wraps_and_uses_the_gyro_with_an_offset():
    odo = Odometry()

    def basic(t, left, right):
        return codec.BasicSensors(t, 0, 0, 0, left & 0xFFFF, right & 0xFFFF, 0, 0, 0, 0, 160, 0)

    ticks = round(0.5 * codec.TICKS_PER_METRE)
    odo.update(basic(100, 65000, 65000), codec.Inertial(4500, 0))  # initialises only
    assert odo.pose == (0.0, 0.0, 0.0)
    odo.update(basic(120, 65000 + ticks, 65000 + ticks), codec.Inertial(4500, 0))
    assert odo.x_m == pytest.approx(0.5, abs=1e-4) and odo.y_m == 0.0
    odo.update(basic(140, 65000 + ticks, 65000 + ticks), codec.Inertial(13500, 0))  # gyro: +90 deg
    assert odo.heading_rad == pytest.approx(math.pi / 2)
    odo.update(basic(160, 65000 + 2 * ticks, 65000 + 2 * ticks), codec.Inertial(13500, 0))
    assert (odo.x_m, odo.y_m) == pytest.approx((0.5, 0.5), abs=1e-4)
    # Timestamp backwards (firmware restart): counters restart elsewhere, the pose stays.
    odo.update(basic(20, 7, 7), codec.Inertial(-3000, 0))
    assert (odo.x_m, odo.y_m) == pytest.approx((0.5, 0.5), abs=1e-4) and odo.reinits == 1
    assert odo.heading_rad == pytest.approx(math.pi / 2)
    odo.update(basic(40, 7 - ticks, 7 - ticks), codec.Inertial(-3000, 0))
    assert (odo.x_m, odo.y_m) == pytest.approx((0.5, 0.0), abs=1e-4)


def test_odometry_without_gyro_turns_from_the_wheels():
    odo = Odometry(use_gyro=False)
    quarter = round(math.pi / 2 * codec.WHEEL_BASE_M / 2 * codec.TICKS_PER_METRE)
    odo.update(codec.BasicSensors(0, 0, 0, 0, 100, 100, 0, 0, 0, 0, 0, 0))
    odo.update(codec.BasicSensors(20, 0, 0, 0, 100 - quarter, 100 + quarter, 0, 0, 0, 0, 0, 0), codec.Inertial(9000, 0))
    assert odo.heading_rad == pytest.approx(math.pi / 2, abs=1e-3)


def test_commands_reject_out_of_range_values():
    for call in (
        lambda: codec.base_control(40000, 0),
        lambda: codec.sound(826, 300),
        lambda: codec.sound_sequence(7),
        lambda: codec.request_extra(-1),
        lambda: codec.gp_output(0x10000),
        lambda: codec.set_controller_gain(2, 1, 1, 1),
        lambda: codec.note_for_frequency(0.0),
    ):
        with pytest.raises(ValueError):
            call()
    assert codec.parse_commands([(1, b"\x73\x00\x01\x00")])[0].values == {"speed_mm_s": 115, "radius_mm": 1}


def test_config_validation_and_no_serial_import():
    cfg = build(KobukiConfig, {"port": "/dev/ttyUSB0", "dead_man_s": 0.3})
    assert cfg.port == "/dev/ttyUSB0" and cfg.dead_man_s == 0.3 and cfg.max_speed_m_s == 0.7
    with pytest.raises(ConfigError, match="dead_man_s"):
        build(KobukiConfig, {"dead_man_s": 0.0}, source="robot.yaml", prefix="backends.base")
    with pytest.raises(ConfigError, match="max_speed_m_s"):
        build(KobukiConfig, {"max_speed_m_s": 2.0})
    with pytest.raises(ConfigError, match="did you mean 'port'"):
        build(KobukiConfig, {"prot": "/dev/kobuki"})
    with pytest.raises(ConfigError, match="reconnect_max_s"):
        build(KobukiConfig, {"reconnect_min_s": 3.0, "reconnect_max_s": 1.0})
    code = (
        "import sys, robot_runtime.drivers.kobuki.config, robot_runtime.drivers.kobuki.codec; "
        "import robot_runtime.cli.kobuki; "
        "print('serial' in sys.modules)"
    )
    out = run_python(code, check=True)
    assert out.stdout.strip() == "False"


def test_a_truncated_frame_that_passes_by_chance_does_not_swallow_the_next_frame():
    # An outer candidate whose payload ends with the first bytes of the next real frame and whose
    # "checksum" is the real frame's next byte, built so that it passes the walk and the XOR (as
    # one corrupted candidate in 256 does). Without the overlap rule the real frame would be lost.
    from robot_runtime.drivers.kobuki import codec as c

    real = c.frame(bytes([0x04, 0x02, 0x10, 0x20]))
    m, fill = 3, 4  # the outer payload holds real[:3] (AA 55 length); its checksum byte is real[3]
    length = 2 + fill + m
    filler = bytearray(fill)
    payload = bytes([0x30, length - 2]) + bytes(filler) + real[:m]
    x = length
    for b in payload + real[m : m + 1]:
        x ^= b
    filler[0] = x  # now XOR(length, payload, checksum byte) == 0
    stream = bytes([0xAA, 0x55, length, 0x30, length - 2]) + bytes(filler) + real + b"\x00"
    outer = stream[: 3 + length + 1]
    assert c.checksum(outer[2:-1]) == outer[-1]  # the outer candidate really passes the XOR on its own
    dec = FrameDecoder(known_lengths={})
    frames = dec.feed(stream) + dec.flush()
    assert [f.raw for f in frames] == [real]
    assert dec.rejected["overlap"] == 1


def test_lengths_derived_from_the_tables_are_the_protocol_s():
    assert codec.COMMAND_LENGTHS == {1: (4,), 3: (3,), 4: (1,), 9: (2,), 12: (2,), 13: (13,), 14: (1,)}
    assert codec.FEEDBACK_LENGTHS == {
        1: (15,),
        3: (3,),
        4: (7,),
        5: (6,),
        6: (2,),
        10: (2, 4),
        11: (2, 4),
        16: (16,),
        19: (12,),
        21: (13,),
    }
    assert [n for n in range(40) if codec.raw_gyro_length_ok(n)] == [8, 14, 20, 26, 32, 38]


def _random_values(fmt, rng):
    def one(f):
        lo, hi = CODE_RANGES[f.code]
        hi = hi if f.hi is None else f.hi
        draw = [rng.randint(lo, hi) for _ in range(f.count)]
        return tuple(draw) if f.count > 1 else draw[0]

    return {f.name: one(f) for f in fmt.fields}


@pytest.mark.parametrize("sub_id", sorted(codec.COMMAND_FORMATS))
def test_every_command_format_builds_what_it_parses(sub_id):
    fmt = codec.COMMAND_FORMATS[sub_id]
    rng = random.Random(sub_id)
    for _ in range(200):
        values = _random_values(fmt, rng)
        sub = fmt.build(**values)
        assert sub[0] == sub_id and sub[1] == len(sub) - 2 and (len(sub) - 2,) == codec.COMMAND_LENGTHS[sub_id]
        (command,) = codec.parse_commands([(sub[0], sub[2:])])
        assert command.name == fmt.name and command.values == values


@pytest.mark.parametrize("sub_id", sorted(codec.FEEDBACK_LENGTHS))
def test_every_fixed_feedback_format_builds_what_it_parses(sub_id):
    rng = random.Random(sub_id)
    for fmt in codec.FEEDBACK_FORMATS[sub_id]:
        for _ in range(200):
            values = _random_values(fmt, rng)
            sub = fmt.build(**values)
            assert len(sub) - 2 in codec.FEEDBACK_LENGTHS[sub_id]
            assert fmt.values(sub[2:]) == values
            packet = getattr(codec.parse_feedback([(sub[0], sub[2:])]), fmt.name)
            assert isinstance(packet, fmt.packet)


def test_table_builders_check_every_field_and_wrap_only_counters():
    with pytest.raises(ValueError, match=r"left_pwm must be in \[-128, 127\], got 200"):
        codec.fb_basic(codec.BasicSensors(0, 0, 0, 0, 0, 0, 200, 0, 0, 0, 0, 0))
    with pytest.raises(ValueError, match="bumper must be an integer"):
        codec.fb_basic(codec.BasicSensors(0, True, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0))
    wrapped = codec.fb_basic(codec.BasicSensors(65536 + 5, 0, 0, 0, -1, 70000, 0, 0, 0, 0, 0, 0))
    basic = codec.parse_feedback([(wrapped[0], wrapped[2:])]).basic
    assert (basic.timestamp_ms, basic.left_encoder, basic.right_encoder) == (5, 65535, 70000 - 65536)
    with pytest.raises(ValueError, match="analog needs 4 values"):
        codec.fb_gp_input(0, (1, 2, 3))
    with pytest.raises(ValueError, match="samples_deg_s"):
        codec.fb_raw_gyro(0, [(40000, 0, 0)])
    with pytest.raises(ValueError, match="base_control has the fields speed_mm_s, radius_mm"):
        codec.COMMAND_FORMATS[codec.CMD_BASE_CONTROL].build(speed_mm_s=1)
    old = codec.fb_old_version(codec.FB_FW_VERSION, 10101)
    assert codec.parse_feedback([(old[0], old[2:])]).fw_version.as_tuple == (1, 1, 1)
    unknown = codec.fb_old_version(codec.FB_HW_VERSION, 999)
    assert codec.parse_feedback([(unknown[0], unknown[2:])]).hw_version.as_tuple == (0, 0, 0)
