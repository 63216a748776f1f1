"""Property tests of the Kobuki stream decoder: it never raises, and it loses no valid frame."""

from __future__ import annotations

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from robot_runtime.drivers.kobuki import codec
from robot_runtime.drivers.kobuki.decoder import FrameDecoder

SETTINGS = settings(max_examples=300, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])

# Noise rich in header bytes, so fake headers and half headers are common.
noise_byte = st.one_of(st.integers(0, 255), st.sampled_from([0xAA, 0x55]))
noise = st.lists(noise_byte, max_size=40).map(bytes)


@st.composite
def subpayload(draw):
    known = draw(st.booleans())
    if known:
        sub_id = draw(st.sampled_from(sorted(codec.FEEDBACK_LENGTHS)))
        length = draw(st.sampled_from(codec.FEEDBACK_LENGTHS[sub_id]))
        return codec.subpayload(sub_id, draw(st.binary(min_size=length, max_size=length)))
    if draw(st.booleans()):
        n = draw(st.integers(1, 3))
        samples = draw(st.lists(st.tuples(*[st.integers(-32768, 32767)] * 3), min_size=n, max_size=n))
        return codec.fb_raw_gyro(draw(st.integers(0, 255)), samples)
    unknown_ids = [i for i in range(256) if i not in codec.FEEDBACK_LENGTHS and i != codec.FB_RAW_GYRO]
    sub_id = draw(st.sampled_from(unknown_ids))
    return codec.subpayload(sub_id, draw(st.binary(max_size=20)))


@st.composite
def valid_frame(draw):
    subs = draw(st.lists(subpayload(), min_size=1, max_size=6))
    while sum(map(len, subs)) > 255:
        subs.pop()
    return codec.frame(*subs)


def chunked(data: bytes, cuts: list[int]) -> list[bytes]:
    points = sorted({c % (len(data) + 1) for c in cuts})
    out, last = [], 0
    for p in [*points, len(data)]:
        out.append(data[last:p])
        last = p
    return out


def corrupted_stream(items) -> tuple[bytes, list[bytes]]:
    """(junk and frames joined, the frames left intact) for items (junk, frame, corrupt).

    ``corrupt`` < 0 keeps the frame intact; 0-2 flip a bit, 3-4 cut it short, 5-6 give the first
    sub-payload a wrong length byte.
    """
    stream = b""
    intact = []
    for junk, frame, corrupt in items:
        stream += junk
        if corrupt < 0:
            intact.append(frame)
        elif corrupt <= 2:
            i = (corrupt * 7919) % len(frame)
            frame = frame[:i] + bytes([frame[i] ^ (1 << corrupt)]) + frame[i + 1 :]
        elif corrupt <= 4:
            frame = frame[: len(frame) // 2]
        else:
            frame = frame[:4] + bytes([(frame[4] + 1) & 0xFF]) + frame[5:]
        stream += frame
    return stream, intact


@SETTINGS
@given(st.binary(max_size=600), st.lists(st.integers(0, 10_000), max_size=8))
def test_never_raises_on_random_bytes(data, cuts):
    dec = FrameDecoder()
    frames = [f for chunk in chunked(data, cuts) for f in dec.feed(chunk)]
    assert dec.bytes_in == len(data)
    assert dec.pending <= 259  # never more than one maximal candidate is held back
    for f in frames:
        assert f.raw[:2] == codec.HEADER and len(f.payload) >= 2


@SETTINGS
@given(
    st.lists(st.tuples(noise, valid_frame(), st.integers(-1, 6)), min_size=1, max_size=8),
    noise,
    st.lists(st.integers(0, 10_000), max_size=10),
)
def test_spliced_frames_are_recovered_in_order(items, tail, cuts):
    """Frames between noise are all found, in order, intact; only corrupted ones may be lost.

    The third element of each item corrupts that frame when >= 0: 0-2 flip a bit, 3-4 cut it
    short, 5-6 give the first sub-payload a wrong length byte.
    """
    stream, intact = corrupted_stream(items)
    # Zeros at the end settle every open candidate (a live stream always brings more bytes).
    stream += tail + bytes(260)
    dec = FrameDecoder()
    got = [f.raw for chunk in chunked(stream, cuts) for f in dec.feed(chunk)]
    # Every intact frame must come out, in order (noise may yield extra frames of its own).
    it = iter(got)
    missing = [f for f in intact if not any(g == f for g in it)]
    assert not missing, (missing, got)


# What a capture may end with: nothing, half a header, a fake header whose length runs past the
# end, the start of a real frame, or a header with a plausible first sub-payload.
_REAL = codec.frame(codec.fb_inertial(1234, -56), codec.fb_cliff_adc(1, 2, 3))
ENDINGS = [
    b"",
    b"\xaa",
    b"\xaa\x55",
    b"\xaa\x55\xff",
    b"\xaa\x55\x10\x04\x07",
    _REAL[:5],
    _REAL[:-1],
    b"\xaa\x55\x03\x04",
]


@SETTINGS
@given(
    st.lists(st.tuples(noise, valid_frame(), st.integers(-1, 6)), min_size=1, max_size=8),
    st.one_of(st.sampled_from(ENDINGS), noise.map(lambda b: b + b"\xaa\x55\xff")),
    st.lists(st.integers(0, 10_000), max_size=10),
)
def test_every_intact_frame_is_reported_when_the_capture_ends(items, ending, cuts):
    """A capture ends wherever it ends: ``flush`` settles every open candidate, nothing stays pending.

    No trailing bytes settle the candidates here (unlike a live stream): an unfinished fake header
    or a cut frame at the very end must not hide a valid frame before or inside it.
    """
    stream, intact = corrupted_stream(items)
    stream += ending
    dec = FrameDecoder()
    got = [f.raw for chunk in chunked(stream, cuts) for f in dec.feed(chunk)] + [f.raw for f in dec.flush()]
    it = iter(got)
    missing = [f for f in intact if not any(g == f for g in it)]
    assert not missing, (missing, got)
    assert dec.pending == 0 and dec.bytes_in == len(stream)


@pytest.mark.parametrize("ending", ENDINGS, ids=[e.hex() or "nothing" for e in ENDINGS])
@pytest.mark.parametrize(
    "before",
    [b"", b"\xaa\x55\xff", b"\xaa\x55", b"\xaa", b"\xaa\x55\x05\x01"],
    ids=["clean", "fake-header", "half-header", "lone-aa", "short-candidate"],
)
def test_a_valid_frame_after_an_unfinished_fake_header_is_reported(before, ending):
    """The case of issue 14: ``AA 55 FF`` and then a valid frame, at the end of a capture, gave 0 frames."""
    frame = codec.frame(codec.fb_inertial(100, 5))
    dec = FrameDecoder()
    frames = dec.feed(before + frame + ending) + dec.flush()
    assert [f.raw for f in frames][:1] == [frame]
    assert frames[0].offset == len(before) and dec.pending == 0
