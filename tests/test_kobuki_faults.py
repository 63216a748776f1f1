"""Byte-level tests of the Kobuki fault injection (``robot_runtime.drivers.kobuki.faults``) against the decoder.

Every fault is checked for what it does to the bytes, and a long seeded stream of faulted
frames goes through the streaming decoder: every frame the faults leave intact comes out, and
nothing else does. This is the fault storm of the driver test, without a pty or a clock.
"""

from __future__ import annotations

import random

import pytest

from robot_runtime.drivers.kobuki import codec
from robot_runtime.drivers.kobuki.decoder import FrameDecoder
from robot_runtime.drivers.kobuki.faults import FAULT_KINDS, FaultInjector, apply, plant_headers


def feedback_frame(stamp: int = 1000, gyro_samples: int = 2) -> bytes:
    """A frame as the firmware streams it every 20 ms (the emulator's layout)."""
    basic = codec.BasicSensors(stamp, 0, 0, 0, (7 * stamp) & 0xFFFF, (5 * stamp) & 0xFFFF, 10, -10, 0, 0, 162, 0)
    return codec.frame(
        codec.fb_basic(basic),
        codec.fb_docking_ir(),
        codec.fb_inertial(stamp % 3000, 5),
        codec.fb_cliff_adc(2000, 2000, 2000),
        codec.fb_current(0, 0),
        codec.fb_raw_gyro(stamp & 0xFF, [(1, -2, 300)] * gyro_samples),
        codec.fb_gp_input(),
    )


def decode(data: bytes) -> list[bytes]:
    """The frames in ``data`` followed by clean frames, as on a live link that keeps streaming.

    (A bogus header's claimed length can reach past the end of ``data``; only later bytes
    settle it, so they are supplied, and the frames decoded from them are left out.)
    """
    tail = [feedback_frame(60000 + 20 * k) for k in range(4)]
    dec = FrameDecoder()
    got = [f.raw for f in dec.feed(data + b"".join(tail))]
    return got[: -len(tail)] if got[-len(tail) :] == tail else got


FRAME = feedback_frame()
NEXT = feedback_frame(1020, gyro_samples=3)


@pytest.mark.parametrize("seed", range(20))
def test_garbage_and_fake_headers_are_prefixes_and_the_frame_survives(seed):
    rng = random.Random(seed)
    garbage = apply("garbage", FRAME, rng)
    assert garbage.intact and garbage.data.endswith(FRAME) and 1 <= len(garbage.data) - len(FRAME) <= 40
    fake = apply("fake_header", FRAME, rng)
    prefix = fake.data[: -len(FRAME)]
    assert fake.intact and fake.data.endswith(FRAME) and prefix[:2] == codec.HEADER and 3 <= len(prefix) <= 9
    assert prefix[2] >= 1  # a claimed length, so the bogus candidate reaches into the real frame
    for out in (garbage, fake):
        assert decode(out.data + NEXT) == [FRAME, NEXT]


@pytest.mark.parametrize("seed", range(20))
def test_a_flipped_bit_or_a_cut_loses_the_frame_but_not_the_next(seed):
    rng = random.Random(seed)
    flipped = apply("bit_flip", FRAME, rng)
    assert not flipped.intact and len(flipped.data) == len(FRAME)
    assert sum(bin(a ^ b).count("1") for a, b in zip(flipped.data, FRAME, strict=True)) == 1
    cut = apply("truncate", FRAME, rng)
    assert not cut.intact and FRAME.startswith(cut.data) and 3 <= len(cut.data) < len(FRAME)
    for out in (flipped, cut):
        assert decode(out.data + NEXT)[-1:] == [NEXT]
        assert FRAME not in decode(out.data + NEXT)


def test_wrong_length_passes_the_checksum_and_is_caught_by_the_sub_payload_length():
    out = apply("wrong_length", FRAME, random.Random(0))
    assert not out.intact and len(out.data) == len(FRAME) - 1
    assert out.data[2] == FRAME[2] - 1 and codec.checksum(out.data[2:-1]) == out.data[-1]
    assert out.data[3:5] == bytes([codec.FB_BASIC, 14])  # basic sensors claim 14 bytes, not 15
    dec = FrameDecoder()
    assert [f.raw for f in dec.feed(out.data + NEXT)] == [NEXT]
    assert dec.rejected["sub_length"] == 1 and dec.rejected_total == 1


def test_header_in_data_is_a_valid_frame_with_headers_inside():
    out = apply("header_in_data", FRAME, random.Random(0))
    assert out.frame == out.data != FRAME and len(out.data) == len(FRAME)
    assert out.data.count(codec.HEADER) >= 3  # the real header, in the IR data, in the analog data
    (raw,) = decode(out.data)
    assert raw == out.data
    dec = FrameDecoder()
    fb = codec.parse_feedback(dec.feed(out.data)[0].subpayloads)
    assert fb.docking_ir == codec.DockingIR(0xAA, 0x55, 0) and fb.gp_input.analog == (0x55AA, 0xAA55, 0x55AA, 0)
    assert fb.basic == codec.parse_feedback(FrameDecoder().feed(FRAME)[0].subpayloads).basic
    with pytest.raises(ValueError, match="docking-IR"):
        plant_headers(codec.frame(codec.fb_current(1, 2)))


def test_no_fault_and_unknown_faults():
    assert apply(None, FRAME, random.Random(0)).data == FRAME
    with pytest.raises(ValueError, match="unknown fault 'noise'"):
        apply("noise", FRAME, random.Random(0))
    with pytest.raises(ValueError, match="complete frame"):
        apply("wrong_length", FRAME[:-3], random.Random(0))


def test_the_same_seed_gives_the_same_bytes():
    def stream(seed):
        inj = FaultInjector(seed)
        inj.set_rate(0.5)
        return b"".join(inj(feedback_frame(20 * k)).data for k in range(200))

    assert stream(4) == stream(4)
    assert stream(4) != stream(5)


def test_one_off_faults_come_first_in_the_order_of_the_kinds():
    inj = FaultInjector(0)
    inj.inject("truncate", 2)
    inj.inject("garbage")
    assert [inj(FRAME).kind for _ in range(4)] == ["garbage", "truncate", "truncate", None]
    assert inj.injected == {"garbage": 1, "truncate": 2}
    with pytest.raises(ValueError):
        inj.inject("noise")


def test_the_rate_and_the_kinds_are_honoured():
    inj = FaultInjector(1)
    inj.set_rate(0.3, ("bit_flip", "garbage"))
    kinds = [inj.pick() for _ in range(20000)]
    faulted = [k for k in kinds if k is not None]
    assert len(faulted) / len(kinds) == pytest.approx(0.3, abs=0.02)
    assert set(faulted) == {"bit_flip", "garbage"}
    inj.set_rate(0.0)
    assert {inj.pick() for _ in range(1000)} == {None}
    for rate, kinds in ((1.5, FAULT_KINDS), (0.5, ("noise",)), (0.5, ())):
        with pytest.raises(ValueError):
            inj.set_rate(rate, kinds)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_a_storm_of_faults_loses_no_intact_frame_and_lets_nothing_else_through(seed):
    inj = FaultInjector(seed)
    inj.set_rate(0.5)
    sent, intact = [], []
    for k in range(3000):
        out = inj(feedback_frame(20 * k, gyro_samples=3 if k % 8 == 7 else 2))
        sent.append(out.data)
        if out.intact:
            intact.append(out.frame)
    assert set(inj.injected) == set(FAULT_KINDS)
    tail = [feedback_frame(60000 + 20 * k) for k in range(4)]  # the link keeps streaming
    stream = b"".join(sent + tail)
    intact += tail
    rng = random.Random(seed)
    cuts = sorted(rng.sample(range(1, len(stream)), 400))  # any chunking, as a serial port delivers
    dec = FrameDecoder()
    got = [f.raw for a, b in zip([0, *cuts], [*cuts, len(stream)], strict=True) for f in dec.feed(stream[a:b])]
    assert got == intact
