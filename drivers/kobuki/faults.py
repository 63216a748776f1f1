"""Faults a Kobuki byte stream can suffer, applied to one frame at a time: bytes in, bytes out, seeded.

The emulator (``robot_runtime.drivers.kobuki.emulator``) passes every feedback frame it sends through a
``FaultInjector``; tests use the same functions at the byte level. No clock, no I/O: the
randomness comes from the ``random.Random`` handed in (or owned by the injector, from its seed).

Kinds (``FAULT_KINDS``) and what a receiver sees:

- ``garbage``: 1 to 40 random bytes before the frame (the frame itself is intact);
- ``fake_header``: ``AA 55``, a random length and up to 6 random bytes before the frame, a bogus
  candidate whose claimed length reaches into the real frame behind it (intact);
- ``bit_flip``: one bit of the frame inverted (lost);
- ``truncate``: the frame cut after 3 to len - 1 bytes (lost);
- ``wrong_length``: the first sub-payload one byte short, with a frame length and XOR that agree,
  so only the sub-payload length check can catch it (lost);
- ``header_in_data``: not a fault for the receiver: the same frame with ``AA 55`` in the data of
  its docking-IR and general-purpose-input sub-payloads, which a decoder must not mistake for a
  header (intact, but different bytes).
"""

from __future__ import annotations

import collections
import random
from dataclasses import dataclass

from robot_runtime.drivers.kobuki import codec

FAULT_KINDS = ("garbage", "bit_flip", "truncate", "fake_header", "wrong_length", "header_in_data")


@dataclass(frozen=True)
class Faulted:
    """What goes on the wire for one frame."""

    data: bytes
    kind: str | None  # the fault applied, None for none
    frame: bytes | None  # the valid frame inside ``data`` that a receiver must decode; None: lost

    @property
    def intact(self) -> bool:
        return self.frame is not None


def _subpayloads(frame: bytes) -> list[tuple[int, bytes]]:
    """(id, data) pairs of a well-formed frame (header, length, payload, checksum)."""
    payload = frame[3:-1]
    if frame[:2] != codec.HEADER or len(payload) != frame[2]:
        raise ValueError("not a complete frame (AA 55, length, payload, checksum)")
    out, i = [], 0
    while i < len(payload):
        sub_id, n = payload[i], payload[i + 1]
        out.append((sub_id, payload[i + 2 : i + 2 + n]))
        i += 2 + n
    return out


def _random_bytes(rng: random.Random, n: int) -> bytes:
    return bytes(rng.randrange(256) for _ in range(n))


def plant_headers(frame: bytes) -> bytes:
    """The frame with ``AA 55`` in its docking-IR and analog-input data, length and XOR recomputed."""
    planted = False
    subs = []
    for sub_id, data in _subpayloads(frame):
        if sub_id == codec.FB_DOCK_IR:
            data, planted = bytes([0xAA, 0x55]) + data[2:], True
        elif sub_id == codec.FB_GP_INPUT:
            # analog inputs 0x55AA, 0xAA55, 0x55AA: the header on both byte alignments
            data, planted = data[:2] + bytes.fromhex("AA 55 55 AA AA 55") + data[8:], True
        subs.append(codec.subpayload(sub_id, data))
    if not planted:
        raise ValueError("header_in_data needs a docking-IR or general-purpose-input sub-payload")
    return codec.frame(*subs)


def apply(kind: str | None, frame: bytes, rng: random.Random) -> Faulted:
    """``frame`` (one complete frame) after the fault ``kind``; ``None`` leaves it as it is."""
    if kind is None:
        return Faulted(frame, None, frame)
    if kind == "garbage":
        return Faulted(_random_bytes(rng, rng.randint(1, 40)) + frame, kind, frame)
    if kind == "fake_header":
        junk = _random_bytes(rng, rng.randint(0, 6))
        return Faulted(codec.HEADER + bytes([rng.randint(1, 255)]) + junk + frame, kind, frame)
    if kind == "bit_flip":
        i = rng.randrange(len(frame))
        return Faulted(frame[:i] + bytes([frame[i] ^ (1 << rng.randrange(8))]) + frame[i + 1 :], kind, None)
    if kind == "truncate":
        return Faulted(frame[: rng.randint(3, len(frame) - 1)], kind, None)
    if kind == "wrong_length":
        (first_id, first), *rest = _subpayloads(frame)
        if not first:
            raise ValueError("wrong_length needs a first sub-payload with data")
        short = codec.subpayload(first_id, first[:-1])
        return Faulted(codec.frame(short, *(codec.subpayload(i, d) for i, d in rest)), kind, None)
    if kind == "header_in_data":
        planted = plant_headers(frame)
        return Faulted(planted, kind, planted)
    raise ValueError(f"unknown fault {kind!r}; choose one of {', '.join(FAULT_KINDS)}")


class FaultInjector:
    """Which fault each frame gets: one-off faults first, then a random fraction of frames.

    Not thread-safe on its own: the emulator calls it under its lock.
    """

    def __init__(self, seed: int = 0) -> None:
        self.rng = random.Random(seed)
        self.rate = 0.0
        self.kinds: tuple[str, ...] = FAULT_KINDS
        self.pending: collections.Counter[str] = collections.Counter()
        self.injected: collections.Counter[str] = collections.Counter()

    def inject(self, kind: str, count: int = 1) -> None:
        """Apply ``kind`` to the next ``count`` frames (one fault per frame)."""
        if kind not in FAULT_KINDS:
            raise ValueError(f"unknown fault {kind!r}; choose one of {', '.join(FAULT_KINDS)}")
        self.pending[kind] += count

    def set_rate(self, rate: float, kinds: tuple[str, ...] = FAULT_KINDS) -> None:
        """Give each frame a fault with probability ``rate``, of a kind drawn from ``kinds``."""
        bad = [k for k in kinds if k not in FAULT_KINDS]
        if bad or not kinds or not 0.0 <= rate <= 1.0:
            raise ValueError(f"fault rate must be in [0, 1] and kinds in {FAULT_KINDS}, got {rate}, {kinds}")
        self.rate = rate
        self.kinds = tuple(kinds)

    def pick(self) -> str | None:
        """The fault for the next frame (None: none)."""
        for kind in FAULT_KINDS:
            if self.pending[kind] > 0:
                self.pending[kind] -= 1
                return kind
        if self.rate > 0.0 and self.rng.random() < self.rate:
            return self.rng.choice(self.kinds)
        return None

    def __call__(self, frame: bytes) -> Faulted:
        """The next frame as it goes on the wire."""
        out = apply(self.pick(), frame, self.rng)
        if out.kind is not None:
            self.injected[out.kind] += 1
        return out
