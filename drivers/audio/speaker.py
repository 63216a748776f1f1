"""The sounddevice speaker backend: the nest's continuous white noise on a real output stream.

Config keys (``robot_runtime.drivers.audio.config.SpeakerConfig``): ``device`` (name part or index, empty =
system default), ``sample_rate_hz`` (48000), ``volume`` (initial, 0..1), ``distribution``
('gaussian' or 'uniform', same RMS), ``seed`` (empty = from the run seed), ``fade_s`` (0.05),
``latency`` ('high').

Eight seconds of seeded noise are generated once, at construction; the output callback only
copies the next slice of that buffer (looping) and multiplies it by a gain ramp, a few
vectorised NumPy operations per block, so the stream keeps up for hours. Volume changes are
picked up by the callback and approached linearly (a full 0 -> 1 change takes ``fade_s``), which
also gives the fade in on ``start()``; ``stop()`` fades out, waits for the ramp to reach 0 and
then stops the stream after its buffers have played, so starting and stopping never click.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from robot_runtime.core.errors import DeviceIOError, DeviceStartError
from robot_runtime.drivers.audio.config import SpeakerConfig
from robot_runtime.drivers.audio.devices import find_device, import_sounddevice, open_stream
from robot_runtime.drivers.audio.levels import NoiseSource, VolumeRamp, make_noise
from robot_runtime.drivers.context import BackendContext
from robot_runtime.drivers.roles import Speaker


class SoundDeviceSpeaker(Speaker):
    """White noise on a PortAudio output stream; see the module docstring."""

    BUFFER_S = 8.0
    BLOCK_FRAMES = 1024

    def __init__(self, config: SpeakerConfig, rng: np.random.Generator | None = None) -> None:
        super().__init__()
        self.config = config
        sd = import_sounddevice()
        self._sd = sd
        self.device = find_device(sd, config.device, "output")
        self.sample_rate_hz = config.sample_rate_hz
        if rng is None or config.seed is not None:
            rng = np.random.default_rng(config.seed)
        buffer = make_noise(int(self.BUFFER_S * config.sample_rate_hz), config.distribution, rng)
        ramp = VolumeRamp(round(config.fade_s * config.sample_rate_hz), max_frames=self.BLOCK_FRAMES)
        self._source = NoiseSource(buffer, ramp, max_frames=self.BLOCK_FRAMES)
        self._volume = config.volume
        self._underflows = 0
        self._blocks = 0
        self._stream = open_stream(
            sd,
            "output",
            self.device,
            sample_rate_hz=config.sample_rate_hz,
            channels=1,
            blocksize=self.BLOCK_FRAMES,
            callback=self._callback,
            latency=config.latency,
        )

    @classmethod
    def from_config(cls, config: SpeakerConfig, context: BackendContext) -> SoundDeviceSpeaker:
        return cls(config, rng=context.rng("speaker noise"))

    # Runs on PortAudio's thread, once per block; it must always fill the whole buffer.
    def _callback(self, outdata: np.ndarray, frames: int, time_info: object, status: Any) -> None:
        if status and status.output_underflow:
            self._underflows += 1
        self._source.fill(outdata)
        self._blocks += 1

    def _start(self) -> None:
        ramp = self._source.ramp
        ramp.current = 0.0
        ramp.target = self._volume
        try:
            self._stream.start()
        except self._sd.PortAudioError as err:
            raise DeviceStartError(f"cannot start the output stream of {self.device.label()}: {err}") from err

    def _apply_volume(self, volume: float) -> None:
        if self._playing:
            self._source.ramp.target = volume  # the callback ramps toward it

    def _stop(self) -> None:
        ramp = self._source.ramp
        ramp.target = 0.0
        # Let the fade-out reach the stream, then stop(), which plays what is already buffered.
        # A stream that is not pulling blocks (a sound server still starting up, a stalled
        # device) would never finish the fade: after the deadline it is aborted instead.
        deadline = time.monotonic() + self.config.fade_s + 2 * float(self._stream.latency) + 0.5
        while ramp.current > 0.0 and self._stream.active and time.monotonic() < deadline:
            time.sleep(0.005)
        try:
            if ramp.current > 0.0:
                self._stream.abort()
                ramp.current = 0.0
            else:
                self._stream.stop()
        except self._sd.PortAudioError as err:
            raise DeviceIOError(f"the output stream of {self.device.label()} failed to stop: {err}") from err

    def _release(self) -> None:
        self._stream.close(ignore_errors=True)

    @property
    def applied_volume(self) -> float:
        """The gain the stream is playing at this moment (lags ``volume`` by the ramp)."""
        return self._source.ramp.current

    def stats(self) -> dict[str, Any]:
        return {
            "blocks": self._blocks,
            "underflows": self._underflows,
            "latency_s": float(self._stream.latency),
            "active": bool(self._stream.active),
            "device": self.device.label(),
        }
