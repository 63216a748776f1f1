"""Sub-payload formats: a table row (id, fields, struct codes, ranges, scale) that builds and parses.

``PacketFormat`` describes one sub-payload of the Kobuki protocol: its fixed little-endian
integer fields (``Field``), unused trailing bytes, an optional run of samples (``Samples``, the
raw gyro's variable part) and the typed packet it stands for. ``build(**fields)`` checks every
value against its field's range and returns the sub-payload bytes; ``parse(data)`` returns the
typed packet. The protocol's own tables live in ``codec``; this module knows nothing of Kobuki ids.
"""

from __future__ import annotations

import struct
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from functools import cached_property
from typing import Any

INT16_MIN, INT16_MAX = -32768, 32767

#: The range of each struct code a field can have.
CODE_RANGES = {"B": (0, 0xFF), "b": (-0x80, 0x7F), "H": (0, 0xFFFF), "h": (INT16_MIN, INT16_MAX), "I": (0, 0xFFFFFFFF)}


def check_int(name: str, value: int, lo: int, hi: int) -> int:
    """``value`` if it is an integer in [lo, hi]; else a ValueError naming ``name`` and the range."""
    if isinstance(value, bool) or not isinstance(value, int):
        raise ValueError(f"{name} must be an integer, got {value!r}")
    if not lo <= value <= hi:
        raise ValueError(f"{name} must be in [{lo}, {hi}], got {value}")
    return value


@dataclass(frozen=True)
class Field:
    """One little-endian integer field (or ``count`` of them, as a tuple) of a sub-payload."""

    name: str
    code: str  # struct code: B, b, H, h or I
    count: int = 1
    hi: int | None = None  # a tighter upper bound than the code's (a command's allowed values)
    wraps: bool = False  # a counter that wraps (timestamp, encoders): building keeps its low bits

    @property
    def struct_code(self) -> str:
        return f"{self.count}{self.code}" if self.count > 1 else self.code

    def raw(self, value: Any) -> list[int]:
        """The wire integers of ``value`` (an int, or ``count`` of them), checked against the field's range."""
        values = list(value) if self.count > 1 else [value]
        if len(values) != self.count:
            raise ValueError(f"{self.name} needs {self.count} values, got {len(values)}")
        lo, hi = CODE_RANGES[self.code]
        out = []
        for v in values:
            if self.wraps and isinstance(v, int) and not isinstance(v, bool):
                v = ((v - lo) & (hi - lo)) + lo
            out.append(check_int(self.name, v, lo, hi if self.hi is None else self.hi))
        return out


@dataclass(frozen=True)
class Samples:
    """A run of N samples after the fixed fields, each ``width`` integers (raw gyro).

    ``count_field`` (a fixed field) holds ``width`` x N; a typed sample is ``scale`` x the raw
    values, component k taken from raw index ``axes[k][0]`` with sign ``axes[k][1]``.
    """

    name: str
    code: str
    width: int
    count_field: str
    scale: float
    axes: tuple[tuple[int, int], ...]

    @property
    def size(self) -> int:
        return self.width * struct.calcsize(f"<{self.code}")

    def raw(self, samples: Iterable[Sequence[int]]) -> list[int]:
        lo, hi = CODE_RANGES[self.code]
        out = []
        for sample in samples:
            values = list(sample)
            if len(values) != self.width:
                raise ValueError(f"a {self.name} sample has {self.width} values, got {len(values)}")
            out += [check_int(self.name, v, lo, hi) for v in values]
        return out


@dataclass(frozen=True)
class PacketFormat:
    """How one sub-payload id is laid out, and the typed packet it stands for."""

    sub_id: int
    name: str  # Feedback attribute or command name
    fields: tuple[Field, ...] = ()
    unused: int = 0  # trailing bytes sent as zero and ignored on reading
    samples: Samples | None = None
    packet: type | None = None  # the packet dataclass (feedback); None: a dict of the fields
    known: dict[int, tuple[Any, ...]] | None = None  # legacy form: the one field indexes this table of packet values
    known_default: tuple[Any, ...] = ()  # the packet values of a number the table does not list

    @cached_property
    def wire(self) -> struct.Struct:
        """The fixed part as a little-endian struct (unused bytes as pad bytes)."""
        codes = "".join(f.struct_code for f in self.fields) + (f"{self.unused}x" if self.unused else "")
        return struct.Struct("<" + codes)

    @property
    def size(self) -> int:
        """Length of the fixed part (all of it, without samples)."""
        return self.wire.size

    def length_ok(self, length: int) -> bool:
        if self.samples is None:
            return length == self.size
        extra = length - self.size
        return extra >= self.samples.size and extra % self.samples.size == 0

    def build(self, *, samples: Iterable[Sequence[int]] = (), **values: Any) -> bytes:
        """The sub-payload for these field values (wire integers); ``samples``: raw integer tuples."""
        raw_samples: list[int] = []
        if self.samples is not None:
            raw_samples = self.samples.raw(samples)
            values[self.samples.count_field] = len(raw_samples)  # the count the firmware sends
        names = [f.name for f in self.fields]
        if sorted(values) != sorted(names):
            raise ValueError(f"{self.name} has the fields {', '.join(names) or 'none'}, got {', '.join(values)}")
        data = self.wire.pack(*(v for f in self.fields for v in f.raw(values[f.name])))
        if raw_samples and self.samples is not None:
            data += struct.pack(f"<{len(raw_samples)}{self.samples.code}", *raw_samples)
        return subpayload(self.sub_id, data)

    def build_packet(self, packet: object) -> bytes:
        """The sub-payload of a typed packet (the inverse of ``parse``)."""
        return self.build(**{f.name: getattr(packet, f.name) for f in self.fields})

    def values(self, data: bytes) -> dict[str, Any]:
        """Field name -> raw value(s) of a sub-payload's data; samples typed (scaled, in robot axes)."""
        flat = iter(self.wire.unpack_from(data))
        out = {f.name: (tuple(next(flat) for _ in range(f.count)) if f.count > 1 else next(flat)) for f in self.fields}
        if self.samples is not None:
            s = self.samples
            n = (len(data) - self.size) // s.size
            raw = struct.unpack_from(f"<{n * s.width}{s.code}", data, self.size)
            out.pop(s.count_field)
            out[s.name] = tuple(tuple(sign * raw[s.width * k + i] * s.scale for i, sign in s.axes) for k in range(n))
        return out

    def parse(self, data: bytes) -> Any:
        """The typed packet (or, without a packet type, the dict of field values)."""
        values = self.values(data)
        if self.known is not None and self.packet is not None:  # (a table always comes with its packet)
            (number,) = values.values()
            return self.packet(*self.known.get(number, self.known_default))
        return values if self.packet is None else self.packet(**values)


def subpayload(sub_id: int, data: bytes) -> bytes:
    """``id | len | data``: one sub-payload of a frame's payload."""
    if not 0 <= sub_id <= 255 or len(data) > 255:
        raise ValueError(f"sub-payload id {sub_id} with {len(data)} data bytes does not fit")
    return bytes([sub_id, len(data)]) + data
