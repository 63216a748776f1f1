"""Streaming frame decoder for the Kobuki link: bytes in any chunking, validated frames out.

``FrameDecoder.feed(data)`` never raises on any input. A candidate starting at ``AA 55`` is
accepted only when its length is non-zero, its sub-payload walk ends exactly at the payload end,
every known id has its exact length (and variable-length ids pass their own rule), and the XOR
checksum holds. The structure is checked before the checksum so that a hopeless candidate is
dropped as soon as its first bad sub-payload header arrives, instead of holding up the stream
until its claimed length has been received. After a rejection the search resumes one byte after
the rejected header, so a real frame that starts inside a rejected candidate is still found.
At the end of a capture (``flush``) the same holds for a candidate the stream ended inside.

An 8-bit XOR passes one corrupted candidate in 256, so a truncated frame that swallows the start
of the next real frame can pass every check by chance. Such a candidate is recognised because a
second valid frame starts inside it and runs past its end: the outer candidate is then rejected
("overlap") in favour of the inner one, so the real frame is not lost. (A real frame whose data
happens to hold ``AA 55`` waits for the bytes that settle the question: at most one frame's time.)

The same class decodes both directions: the driver uses the feedback id table, the emulator the
command table.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from robot_runtime.drivers.kobuki import codec

#: Why candidates were rejected: zero length, a sub-payload running past the payload end (or a
#: stray byte left at the end), a known id with the wrong length, a failed XOR.
#: An "overlap" is a candidate that passed, but a valid frame starts inside it and runs past its end.
#: "truncated": a candidate still incomplete when the stream ended (``flush``: a capture file).
REJECT_REASONS = ("empty", "overrun", "sub_length", "checksum", "overlap", "truncated")


@dataclass(frozen=True)
class Frame:
    payload: bytes
    subpayloads: tuple[tuple[int, bytes], ...]
    offset: int  # stream position of the header, counted from the decoder's first byte

    @property
    def raw(self) -> bytes:
        body = bytes([len(self.payload)]) + self.payload
        return codec.HEADER + body + bytes([codec.checksum(body)])


def _raw_gyro_ok(data: bytes) -> bool:
    return codec.raw_gyro_length_ok(len(data)) and data[1] == (len(data) - 2) // 2


class FrameDecoder:
    """Incremental decoder with rejection statistics."""

    def __init__(
        self,
        known_lengths: dict[int, tuple[int, ...]] | None = None,
        variable_rules: dict[int, Callable[[bytes], bool]] | None = None,
    ) -> None:
        if known_lengths is None:
            known_lengths = codec.FEEDBACK_LENGTHS
            if variable_rules is None:
                variable_rules = {codec.FB_RAW_GYRO: _raw_gyro_ok}
        self._known = dict(known_lengths)
        self._variable = dict(variable_rules or {})
        self._buf = bytearray()
        self._offset = 0
        self._final = False
        self.frames = 0
        self.bytes_in = 0
        self.bytes_skipped = 0
        self.rejected = dict.fromkeys(REJECT_REASONS, 0)

    @classmethod
    def for_commands(cls) -> FrameDecoder:
        return cls(codec.COMMAND_LENGTHS, {})

    @property
    def rejected_total(self) -> int:
        return sum(self.rejected.values())

    @property
    def pending(self) -> int:
        """Bytes held back while waiting for the rest of a candidate."""
        return len(self._buf)

    def reset(self) -> None:
        """Forget a half-received candidate (after a reconnect); statistics are kept."""
        self._offset += len(self._buf)
        self._buf.clear()

    def stats(self) -> dict[str, int | dict[str, int]]:
        return {
            "frames": self.frames,
            "bytes_in": self.bytes_in,
            "bytes_skipped": self.bytes_skipped,
            "rejected": dict(self.rejected),
        }

    def flush(self) -> list[Frame]:
        """The stream has ended (a capture file): decide what was held back waiting for more bytes.

        A candidate that can no longer complete is rejected as "truncated" and the search goes on
        inside it, so every valid frame of the capture is reported; afterwards nothing is pending.
        """
        self._final = True
        try:
            return self.feed(b"")
        finally:
            self._final = False

    def feed(self, data: bytes) -> list[Frame]:
        buf = self._buf
        buf += data
        self.bytes_in += len(data)
        n = len(buf)
        out: list[Frame] = []
        pos = 0
        while True:
            j = buf.find(codec.HEADER, pos)
            if j < 0:
                # Keep a trailing AA: it may be the first half of the next header (unless the stream has ended).
                keep = n - 1 if n > pos and buf[-1] == 0xAA and not self._final else n
                self.bytes_skipped += keep - pos
                pos = keep
                break
            self.bytes_skipped += j - pos
            pos = j
            verdict, subs = self._examine(buf, j, n)
            if verdict is None:
                if not self._final:
                    break
                # The stream has ended: this candidate can never be completed, but a real frame may
                # start inside it (a fake header ``AA 55 FF`` just before a frame), so search on.
                verdict = "truncated"
            if verdict == "ok" and subs is not None:  # ("ok" always comes with its sub-payloads)
                length = buf[j + 2]
                out.append(Frame(bytes(buf[j + 3 : j + 3 + length]), subs, self._offset + j))
                self.frames += 1
                pos = j + 4 + length
            else:
                self.rejected[verdict] += 1
                self.bytes_skipped += 1
                pos = j + 1
        del buf[:pos]
        self._offset += pos
        return out

    def _examine(self, buf: bytearray, j: int, n: int) -> tuple[str | None, tuple[tuple[int, bytes], ...] | None]:
        """("ok", subs), (reason, None), or (None, None) when more bytes are needed to decide."""
        verdict, subs = self._examine_one(buf, j, n)
        if verdict != "ok":
            return verdict, subs
        end = j + 3 + buf[j + 2]  # index of the checksum byte
        limit = min(n, end + 2)  # an inner header may start on the outer's checksum byte
        k = buf.find(codec.HEADER, j + 1, limit)
        if buf[end] == 0xAA and n <= end + 1 and not self._final:
            return None, None  # the checksum byte may be the start of a header: see the next byte
        while k >= 0:
            inner, _ = self._examine_one(buf, k, n)
            if inner is None:
                if self._final:
                    break  # the stream has ended: the inner candidate can never complete
                return None, None  # wait until the inner candidate can be judged
            if inner == "ok" and k + 3 + buf[k + 2] > end:
                return "overlap", None
            k = buf.find(codec.HEADER, k + 1, limit)
        return verdict, subs

    def _examine_one(self, buf: bytearray, j: int, n: int) -> tuple[str | None, tuple[tuple[int, bytes], ...] | None]:
        """The checks of one candidate on its own (structure, then checksum)."""
        if n - j < 3:
            return None, None
        length = buf[j + 2]
        if length == 0:
            return "empty", None
        end = j + 3 + length
        p = j + 3
        spans = []
        while p < end:
            if p + 1 >= end:
                return "overrun", None
            if p + 1 >= n:
                return None, None
            sub_id, sub_len = buf[p], buf[p + 1]
            q = p + 2 + sub_len
            if q > end:
                return "overrun", None
            allowed = self._known.get(sub_id)
            if allowed is not None and sub_len not in allowed:
                return "sub_length", None
            spans.append((sub_id, p + 2, q))
            p = q
        if n <= end:
            return None, None
        subs = tuple((sub_id, bytes(buf[a:b])) for sub_id, a, b in spans)
        for sub_id, data in subs:
            rule = self._variable.get(sub_id)
            if rule is not None and not rule(data):
                return "sub_length", None
        x = 0
        for b in buf[j + 2 : end + 1]:
            x ^= b
        if x:
            return "checksum", None
        return "ok", subs
