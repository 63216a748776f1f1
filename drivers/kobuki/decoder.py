"""Streaming frame decoder for the Kobuki link: bytes in any chunking, validated frames out.

``FrameDecoder.feed(data)`` never raises on any input. A candidate starting at ``AA 55`` is
accepted only when its length is non-zero, its sub-payload walk ends exactly at the payload end,
every known id has its exact length (and variable-length ids pass their own rule), and the XOR
checksum holds. The structure is checked before the checksum so that a hopeless candidate is
dropped as soon as its first bad sub-payload header arrives, instead of holding up the stream
until its claimed length has been received. After a rejection the search resumes one byte after
the rejected header, so a real frame that starts inside a rejected candidate is still found.

The same class decodes both directions: the driver uses the feedback id table, the emulator the
command table.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from drivers.kobuki import codec

#: Why candidates were rejected: zero length, a sub-payload running past the payload end (or a
#: stray byte left at the end), a known id with the wrong length, a failed XOR.
REJECT_REASONS = ("empty", "overrun", "sub_length", "checksum")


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

    def __init__(self, known_lengths: dict[int, tuple[int, ...]] | None = None,
                 variable_rules: dict[int, Callable[[bytes], bool]] | None = None) -> None:
        if known_lengths is None:
            known_lengths = codec.FEEDBACK_LENGTHS
            if variable_rules is None:
                variable_rules = {codec.FB_RAW_GYRO: _raw_gyro_ok}
        self._known = dict(known_lengths)
        self._variable = dict(variable_rules or {})
        self._buf = bytearray()
        self._offset = 0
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

    def stats(self) -> dict:
        return {"frames": self.frames, "bytes_in": self.bytes_in, "bytes_skipped": self.bytes_skipped,
                "rejected": dict(self.rejected)}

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
                # Keep a trailing AA: it may be the first half of the next header.
                keep = n - 1 if n > pos and buf[-1] == 0xAA else n
                self.bytes_skipped += keep - pos
                pos = keep
                break
            self.bytes_skipped += j - pos
            pos = j
            verdict, subs = self._examine(buf, j, n)
            if verdict is None:
                break
            if verdict == "ok":
                length = buf[j + 2]
                out.append(Frame(bytes(buf[j + 3:j + 3 + length]), subs, self._offset + j))
                self.frames += 1
                pos = j + 4 + length
            else:
                self.rejected[verdict] += 1
                self.bytes_skipped += 1
                pos = j + 1
        del buf[:pos]
        self._offset += pos
        return out

    def _examine(self, buf: bytearray, j: int, n: int):
        """("ok", subs), (reason, None), or (None, None) when more bytes are needed to decide."""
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
        for b in buf[j + 2:end + 1]:
            x ^= b
        if x:
            return "checksum", None
        return "ok", subs
