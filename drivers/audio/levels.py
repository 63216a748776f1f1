"""Pure signal processing of the audio backends: block RMS level, high-pass, noise buffer, volume ramps.

Nothing here touches a device, so every piece is tested on plain arrays. The two classes used
inside stream callbacks (``LevelMeter`` and ``NoiseSource``) allocate their work buffers when they
are built; per block they only copy into those buffers and do a few vectorised NumPy operations
(the optional high-pass uses ``scipy.signal.sosfilt`` with a carried state, which returns one new
block-sized array per call: the only allocation on that path).
"""

from __future__ import annotations

import math

import numpy as np

#: RMS of the noise buffer at volume 1. Gaussian noise of this RMS exceeds full scale (|x| > 1)
#: once per ~16,000 samples; those peaks are clipped. Uniform noise is scaled to the same RMS so
#: both distributions give the same level.
NOISE_RMS = 0.25


def rms(samples: np.ndarray) -> float:
    """Root mean square of a 1-D block (0 for an empty block)."""
    x = np.asarray(samples, dtype=np.float64).ravel()
    return math.sqrt(float(np.dot(x, x)) / x.size) if x.size else 0.0


def highpass_sos(corner_hz: float, sample_rate_hz: float, order: int = 2) -> np.ndarray:
    """Butterworth high-pass as second-order sections (designed once, at construction)."""
    from scipy import signal

    sos: np.ndarray = signal.butter(order, corner_hz, btype="highpass", fs=sample_rate_hz, output="sos")
    return sos


class LevelMeter:
    """Turns one block of input (frames x channels) into one level: ``gain * RMS(channel)``.

    The high-pass state carries over from block to block, so the filter sees one continuous
    signal; its start-up transient (the first few blocks) is small for a high-pass on audio.
    """

    def __init__(
        self,
        *,
        gain: float,
        channel: int = 0,
        max_frames: int = 4096,
        highpass_hz: float | None = None,
        sample_rate_hz: float = 48000.0,
    ) -> None:
        self.gain = float(gain)
        self.channel = int(channel)
        self._work = np.zeros(max_frames, dtype=np.float64)
        self._sos = None
        self._zi = None
        if highpass_hz is not None:
            self._sos = highpass_sos(highpass_hz, sample_rate_hz)
            self._zi = np.zeros((self._sos.shape[0], 2))

    def level(self, block: np.ndarray) -> float:
        frames = block.shape[0]
        if frames == 0:
            return 0.0
        if frames > self._work.size:  # never with a fixed PortAudio blocksize; kept correct anyway
            self._work = np.zeros(frames, dtype=np.float64)
        x = self._work[:frames]
        np.copyto(x, block[:, self.channel] if block.ndim == 2 else block)
        if self._sos is not None:
            from scipy.signal import sosfilt

            y, self._zi = sosfilt(self._sos, x, zi=self._zi)
            x[:] = y
        return self.gain * math.sqrt(float(np.dot(x, x)) / frames)


def make_noise(n_frames: int, distribution: str, rng: np.random.Generator) -> np.ndarray:
    """White noise of RMS ``NOISE_RMS``, clipped to [-1, 1], as float32 (the output buffer)."""
    if distribution == "gaussian":
        x = rng.standard_normal(n_frames)
    elif distribution == "uniform":
        x = rng.uniform(-1.0, 1.0, n_frames)
    else:
        raise ValueError(f"unknown noise distribution {distribution!r}: use 'gaussian' or 'uniform'")
    x *= NOISE_RMS / rms(x)
    np.clip(x, -1.0, 1.0, out=x)
    return x.astype(np.float32)


class VolumeRamp:
    """A gain that moves linearly toward its target at a bounded rate (no clicks).

    ``full_ramp_frames`` is how many frames a 0 -> 1 change takes; 0 jumps at once.
    """

    def __init__(self, full_ramp_frames: int, max_frames: int = 4096, start: float = 0.0) -> None:
        self.current = float(start)
        self.target = float(start)
        self.step = 1.0 / full_ramp_frames if full_ramp_frames > 0 else math.inf
        self._steps = np.arange(1, max_frames + 1, dtype=np.float64)
        self._gains = np.zeros(max_frames, dtype=np.float64)

    @property
    def settled(self) -> bool:
        return self.current == self.target

    def gains(self, frames: int) -> np.ndarray | float:
        """Per-frame gains for the next ``frames`` frames (a float when the ramp is settled)."""
        target, current = self.target, self.current  # read once: another thread may set target
        if current == target:
            return current
        if frames > self._steps.size:
            self._steps = np.arange(1, frames + 1, dtype=np.float64)
            self._gains = np.zeros(frames, dtype=np.float64)
        g = self._gains[:frames]
        if math.isinf(self.step):
            g.fill(target)
        elif target > current:
            np.multiply(self._steps[:frames], self.step, out=g)
            g += current
            np.minimum(g, target, out=g)
        else:
            np.multiply(self._steps[:frames], -self.step, out=g)
            g += current
            np.maximum(g, target, out=g)
        self.current = float(g[-1])
        return g


class NoiseSource:
    """Fills output blocks from a precomputed noise buffer, looping, times a ramped volume."""

    def __init__(self, buffer: np.ndarray, ramp: VolumeRamp, max_frames: int = 4096) -> None:
        if buffer.ndim != 1 or buffer.size == 0:
            raise ValueError("the noise buffer must be a non-empty 1-D array")
        self.buffer = buffer
        self.ramp = ramp
        self.position = 0
        self._mono = np.zeros(max_frames, dtype=buffer.dtype)

    def fill(self, out: np.ndarray) -> None:
        """Write the next ``len(out)`` frames into ``out`` (frames x channels), every channel alike."""
        frames = out.shape[0]
        if frames > self._mono.size:
            self._mono = np.zeros(frames, dtype=self.buffer.dtype)
        mono = self._mono[:frames]
        n = self.buffer.size
        done = 0
        while done < frames:  # at most two slices unless the block is longer than the buffer
            take = min(frames - done, n - self.position)
            mono[done : done + take] = self.buffer[self.position : self.position + take]
            done += take
            self.position = (self.position + take) % n
        g = self.ramp.gains(frames)
        if isinstance(g, float):
            if g == 0.0:
                out.fill(0.0)
                return
            mono *= g
        else:
            np.multiply(mono, g, out=mono, casting="unsafe")
        out[:] = mono[:, None] if out.ndim == 2 else mono
