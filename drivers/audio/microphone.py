"""The sounddevice microphone backend: one level sample per control step from a real input stream.

Config keys (``robot_runtime.drivers.audio.config.MicrophoneConfig``): ``device`` (name part or index, empty =
system default), ``sample_rate_hz`` (48000), ``channel`` (0), ``gain`` (level per RMS unit),
``control_rate_hz`` (empty = the loop's ``control.rate_hz``), ``highpass_hz`` (off),
``latency`` ('high').

The input stream runs with a fixed block of ``sample_rate_hz / control_rate_hz`` frames (1200 at
48 kHz and 40 Hz, i.e. 25 ms), so each PortAudio callback is one control step's audio. The
callback computes that block's level (``gain * RMS``) into preallocated work buffers, writes the
level and the block's capture time into a preallocated ring and bumps a counter: no I/O, no
locks, no growing containers.

Hand-off. The loop and the audio run at the same nominal rate on different clocks, so "the
newest sample" would, with a little jitter, give the loop the same block twice and skip the next
one (about 40 % of steps in a 10 s test-bed run). ``read()`` therefore hands out blocks in order,
one per call, and only skips ahead when it has fallen more than ``MAX_LAG`` (2) blocks behind the
newest, so each step gets its own block and is at most ~50 ms late. When no new block has arrived
it returns the previous one again; ``stats()`` counts both (``repeated``, ``skipped``).

Timestamps. PortAudio stamps each block with ``inputBufferAdcTime`` (when its first frame was
captured) on the stream's own clock, the one ``Stream.time`` reads. The callback stores the time
of the block's *last* frame (ADC time + frames / rate): the level describes the block that has
just ended. ``read()``, which runs on the control loop's thread, converts it to the loop's clock
by the offset ``clock.now() - stream.time`` measured right then (two cheap calls made back to
back), so ``Sample.timestamp_s`` is directly comparable with ``context.clock.now()`` and the
loop's staleness rule works. The offset is only refreshed while the stream clock advances: if
the stream dies (sound server gone) its clock may stop or read 0, and then the last good offset
keeps old samples looking old instead of fresh.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import numpy as np

from robot_runtime.core.clock import Clock, WallClock
from robot_runtime.core.errors import DeviceStartError
from robot_runtime.drivers.audio.config import MicrophoneConfig
from robot_runtime.drivers.audio.devices import find_device, import_sounddevice, open_stream
from robot_runtime.drivers.audio.levels import LevelMeter
from robot_runtime.drivers.context import BackendContext, PoseSource
from robot_runtime.drivers.roles import Microphone, Sample


class SoundDeviceMicrophone(Microphone):
    """Levels from a PortAudio input stream; see the module docstring for timing."""

    RING = 256  # > 6 s of samples at 40 Hz: the loop reads far more often than that
    MAX_LAG = 2  # read() hands out samples in order, but never more than this many blocks behind

    def __init__(self, config: MicrophoneConfig, clock: Clock | None = None) -> None:
        super().__init__()
        self.config = config
        self.clock = clock or WallClock()
        sd = import_sounddevice()
        self.device = find_device(sd, config.device, "input")
        if config.channel >= self.device.max_input_channels:
            raise DeviceStartError(
                f"microphone channel {config.channel} does not exist: input device {self.device.label()} "
                f"has {self.device.max_input_channels} channel(s) (channel counts from 0)"
            )
        self.block_frames = config.block_frames
        self.sample_rate_hz = config.sample_rate_hz
        self._block_s = self.block_frames / config.sample_rate_hz
        # Input samples are within full scale (|x| <= 1), so RMS <= 1; twice that leaves room for
        # the high-pass filter's overshoot. Anything above is a fault, not a sound (the loop's rule).
        self.full_scale = 2.0 * config.gain
        self._meter = LevelMeter(
            gain=config.gain,
            channel=config.channel,
            max_frames=self.block_frames,
            highpass_hz=config.highpass_hz,
            sample_rate_hz=config.sample_rate_hz,
        )
        self._levels = np.zeros(self.RING)
        self._times = np.zeros(self.RING)
        self._count = 0  # blocks published; written only by the callback thread
        self._drained = 0
        self._next = 0  # next block read() hands out
        self._repeated = 0
        self._skipped = 0
        self._overflows = 0
        self._underflows = 0
        self._offset_s: float | None = None
        self._last_stream_time = 0.0
        self._stream = open_stream(
            sd,
            "input",
            self.device,
            sample_rate_hz=config.sample_rate_hz,
            channels=config.channel + 1,
            blocksize=self.block_frames,
            callback=self._callback,
            latency=config.latency,
        )
        try:
            self._stream.start()
        except sd.PortAudioError as err:
            self._stream.close(ignore_errors=True)
            raise DeviceStartError(f"cannot start the input stream of {self.device.label()}: {err}") from err

    @classmethod
    def from_config(
        cls, config: MicrophoneConfig, context: BackendContext, *, explorer: PoseSource | None = None
    ) -> SoundDeviceMicrophone:
        # ``explorer`` locates the robot in a simulated sound field; a real microphone hears the real one.
        if config.control_rate_hz is None:
            # One level per control step: follow the loop's rate unless told otherwise.
            config = replace(config, control_rate_hz=1.0 / context.control_period_s)
        return cls(config, clock=context.clock)

    # Runs on PortAudio's thread, once per block.
    def _callback(self, indata: np.ndarray, frames: int, time: Any, status: Any) -> None:
        if status:
            if status.input_overflow:
                self._overflows += 1
            if status.input_underflow:
                self._underflows += 1
        # Some host APIs leave the ADC time at 0; the callback time is the next best estimate.
        adc = time.inputBufferAdcTime or (time.currentTime - frames / self.sample_rate_hz)
        i = self._count % self.RING
        self._levels[i] = self._meter.level(indata)
        self._times[i] = adc + frames / self.sample_rate_hz
        self._count += 1  # publish last, so a reader never sees a half-written slot

    def _offset(self) -> float | None:
        now = self.clock.now()
        stream_time = self._stream.time
        if stream_time > self._last_stream_time:
            self._last_stream_time = stream_time
            self._offset_s = now - stream_time
        return self._offset_s

    def _sample(self, k: int, offset: float, now: float) -> Sample:
        i = k % self.RING
        # Never in the future: the stream clock and the loop clock are read a few microseconds apart.
        return Sample(level=float(self._levels[i]), timestamp_s=min(float(self._times[i]) + offset, now))

    def _read(self) -> Sample | None:
        count = self._count
        offset = self._offset()
        if count == 0 or offset is None:
            return None
        if self._next < count - self.MAX_LAG:
            self._skipped += count - self.MAX_LAG - self._next
            self._next = count - self.MAX_LAG
        if self._next < count:
            k = self._next
            self._next += 1
        else:  # no new block yet: the same sample again (its timestamp lets the loop judge its age)
            k = count - 1
            self._repeated += 1
        return self._sample(k, offset, self.clock.now())

    def drain(self) -> list[Sample]:
        """Every sample published since the previous ``drain()`` (at most the ring's size)."""
        self._check_open()
        count = self._count
        offset = self._offset()
        if offset is None:
            return []
        first = max(self._drained, count - self.RING)
        self._drained = count
        now = self.clock.now()
        return [self._sample(k, offset, now) for k in range(first, count)]

    def stats(self) -> dict[str, Any]:
        return {
            "samples": self._count,
            "overflows": self._overflows,
            "underflows": self._underflows,
            "repeated": self._repeated,
            "skipped": self._skipped,
            "block_frames": self.block_frames,
            "sample_rate_hz": self.sample_rate_hz,
            "latency_s": float(self._stream.latency),
            "active": bool(self._stream.active),
            "device": self.device.label(),
        }

    def _close(self) -> None:
        # abort(): no need to wait for pending input; close() frees the device for others.
        self._stream.abort(ignore_errors=True)
        self._stream.close(ignore_errors=True)
