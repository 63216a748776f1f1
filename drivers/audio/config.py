"""Settings of the sounddevice microphone and speaker backends (no audio library imported here).

These dataclasses are what ``backends.microphone`` / ``backends.speaker`` with
``backend: sounddevice`` are validated against when the configuration is loaded, so a typo in a
device setting is reported before any stream is opened, also on a machine without PortAudio.

Microphone keys: ``device``, ``sample_rate_hz``, ``channel``, ``gain``, ``control_rate_hz``,
``highpass_hz``, ``latency``. Speaker keys: ``device``, ``sample_rate_hz``, ``volume``,
``distribution``, ``seed``, ``fade_s``, ``latency``.
"""

from __future__ import annotations

from dataclasses import dataclass

from robot_runtime.core.errors import ConfigError
from robot_runtime.core.schema import spec

DEVICE_DOC = (
    "PortAudio device: a case-insensitive part of its name (see `robot-runtime audio devices`) "
    "or its index; empty = the system's default device"
)
LATENCIES = ("low", "high")
DEFAULT_CONTROL_RATE_HZ = 40.0


def block_frames(sample_rate_hz: int, control_rate_hz: float) -> int:
    """Frames per control step: one microphone block yields one level sample."""
    return max(1, round(sample_rate_hz / control_rate_hz))


@dataclass(frozen=True)
class MicrophoneConfig:
    """One intensity sample per control step: gain x RMS of that step's audio samples."""

    device: str | int | None = spec(None, doc=DEVICE_DOC)
    sample_rate_hz: int = spec(48000, ge=1000, le=1_000_000, doc="sampling rate of the input stream")
    channel: int = spec(0, ge=0, doc="which input channel to measure (0 = the first)")
    gain: float = spec(
        1000.0,
        gt=0,
        doc="linear level per RMS unit of the float samples (the sound model is fitted "
        "on this scale, so keep it fixed once calibrated)",
    )
    control_rate_hz: float | None = spec(
        None,
        gt=0,
        le=1000,
        doc="level samples per second (block = sample rate / this); empty = the control loop's control.rate_hz (40)",
    )
    highpass_hz: float | None = spec(
        None, gt=0, doc="corner of a 2nd-order Butterworth high-pass that cuts motor rumble before the RMS; empty = off"
    )
    latency: str = spec("high", choices=LATENCIES, doc="PortAudio latency class: 'high' is robust, 'low' reacts faster")

    @property
    def rate_hz(self) -> float:
        """The level rate in force: the configured one, else the default control rate."""
        return self.control_rate_hz if self.control_rate_hz is not None else DEFAULT_CONTROL_RATE_HZ

    @property
    def block_frames(self) -> int:
        return block_frames(self.sample_rate_hz, self.rate_hz)

    def validate(self) -> None:
        if self.highpass_hz is not None and self.highpass_hz >= self.sample_rate_hz / 2:
            raise ConfigError(
                f"highpass_hz {self.highpass_hz} must be below half the sample rate ({self.sample_rate_hz / 2:g} Hz)",
                key="highpass_hz",
            )
        if self.block_frames < 16:
            raise ConfigError(
                f"control_rate_hz {self.rate_hz:g} leaves only {self.block_frames} "
                f"frames per block at {self.sample_rate_hz} Hz; lower it or raise the rate",
                key="control_rate_hz",
            )


@dataclass(frozen=True)
class SpeakerConfig:
    """Continuous white noise; ``volume`` scales it in [0, 1] (1 = the loudest safe level)."""

    device: str | int | None = spec(None, doc=DEVICE_DOC)
    sample_rate_hz: int = spec(48000, ge=1000, le=1_000_000, doc="sampling rate of the output stream")
    volume: float = spec(1.0, ge=0, le=1, doc="initial volume (0..1); the runtime may change it")
    distribution: str = spec(
        "gaussian", choices=("gaussian", "uniform"), doc="amplitude distribution of the noise (both have the same RMS)"
    )
    seed: int | None = spec(None, ge=0, doc="seed of the noise buffer; empty = derived from the run seed")
    fade_s: float = spec(
        0.05,
        ge=0,
        le=10,
        doc="time of a full 0->1 volume ramp: fades at start/stop and limits how fast "
        "volume changes are applied, so nothing clicks",
    )
    latency: str = spec("high", choices=LATENCIES, doc="PortAudio latency class: 'high' is robust against underruns")
