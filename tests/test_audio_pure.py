"""The audio backends' pure parts: levels, high-pass, noise, ramps, config; and lazy imports."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import signal

from robot_runtime.core.errors import ConfigError
from robot_runtime.core.schema import build
from robot_runtime.drivers.audio.config import MicrophoneConfig, SpeakerConfig
from robot_runtime.drivers.audio.levels import NOISE_RMS, LevelMeter, NoiseSource, VolumeRamp, make_noise, rms
from tests.support import run_python

RATE = 48000


def sine(freq_hz: float, amplitude: float, n: int, rate: int = RATE) -> np.ndarray:
    return amplitude * np.sin(2 * np.pi * freq_hz * np.arange(n) / rate)


def test_level_is_gain_times_rms_of_the_chosen_channel():
    block = np.zeros((1200, 2), dtype=np.float32)
    block[:, 0] = sine(1000, 0.5, 1200)
    block[:, 1] = 0.1  # constant: RMS 0.1
    assert LevelMeter(gain=200.0, channel=0).level(block) == pytest.approx(200 * 0.5 / np.sqrt(2), rel=1e-4)
    assert LevelMeter(gain=200.0, channel=1).level(block) == pytest.approx(200 * 0.1, rel=1e-6)
    assert rms(np.zeros(0)) == 0.0


def test_highpass_cuts_rumble_keeps_noise_band_and_carries_state_across_blocks():
    n_blocks, frames = 40, 1200
    meter = LevelMeter(gain=1.0, highpass_hz=200.0, sample_rate_hz=RATE, max_frames=frames)
    rumble = sine(20, 0.5, n_blocks * frames)
    levels = [meter.level(rumble[i * frames : (i + 1) * frames, None]) for i in range(n_blocks)]
    # Second-order Butterworth, one decade below the corner: about -40 dB once settled.
    assert max(levels[10:]) < 0.5 / np.sqrt(2) * 0.02
    meter = LevelMeter(gain=1.0, highpass_hz=200.0, sample_rate_hz=RATE, max_frames=frames)
    tone = sine(2000, 0.5, n_blocks * frames)
    levels = [meter.level(tone[i * frames : (i + 1) * frames, None]) for i in range(n_blocks)]
    assert np.mean(levels[10:]) == pytest.approx(0.5 / np.sqrt(2), rel=0.02)
    # Blockwise filtering equals filtering the whole signal at once (the state carries over).
    x = np.random.default_rng(3).standard_normal(4 * frames)
    sos = signal.butter(2, 200.0, btype="highpass", fs=RATE, output="sos")
    whole = signal.sosfilt(sos, x)
    meter = LevelMeter(gain=1.0, highpass_hz=200.0, sample_rate_hz=RATE, max_frames=frames)
    for i in range(4):
        assert meter.level(x[i * frames : (i + 1) * frames, None]) == pytest.approx(
            rms(whole[i * frames : (i + 1) * frames]), rel=1e-9
        )


@pytest.mark.parametrize("distribution", ["gaussian", "uniform"])
def test_noise_buffer_has_the_stated_rms_is_clipped_and_seeded(distribution):
    a = make_noise(RATE * 2, distribution, np.random.default_rng(7))
    b = make_noise(RATE * 2, distribution, np.random.default_rng(7))
    c = make_noise(RATE * 2, distribution, np.random.default_rng(8))
    assert a.dtype == np.float32
    assert np.array_equal(a, b) and not np.array_equal(a, c)
    assert np.max(np.abs(a)) <= 1.0
    assert rms(a) == pytest.approx(NOISE_RMS, rel=0.005)
    # White: neighbouring samples are uncorrelated.
    assert abs(np.corrcoef(a[:-1], a[1:])[0, 1]) < 0.02
    with pytest.raises(ValueError, match="gaussian"):
        make_noise(10, "pink", np.random.default_rng(0))


def test_volume_ramp_is_linear_bounded_and_settles():
    ramp = VolumeRamp(full_ramp_frames=100, max_frames=64)
    ramp.target = 0.5
    g = np.concatenate([np.atleast_1d(ramp.gains(64)).copy(), np.atleast_1d(ramp.gains(64)).copy()])
    assert g[0] == pytest.approx(0.01) and g[49] == pytest.approx(0.5)
    assert np.all(np.diff(g[:50]) == pytest.approx(0.01))
    assert np.all(g[50:] == 0.5) and ramp.settled and ramp.gains(64) == 0.5
    ramp.target = 0.2
    g = np.atleast_1d(ramp.gains(64))
    assert g.min() == pytest.approx(0.2) and np.all(np.diff(g) <= 0)
    jump = VolumeRamp(full_ramp_frames=0, max_frames=8)
    jump.target = 0.7
    assert np.all(jump.gains(8) == 0.7) and jump.settled


def test_noise_source_loops_the_buffer_and_applies_the_gain_to_every_channel():
    buffer = np.arange(1, 11, dtype=np.float32) / 10
    ramp = VolumeRamp(full_ramp_frames=0, start=0.5)
    source = NoiseSource(buffer, ramp, max_frames=8)
    out = np.zeros((7, 2), dtype=np.float32)
    got = []
    for _ in range(4):
        source.fill(out)
        assert np.array_equal(out[:, 0], out[:, 1])
        got.append(out[:, 0].copy())
    assert np.allclose(np.concatenate(got), 0.5 * np.tile(buffer, 3)[:28])
    ramp.target = ramp.current = 0.0
    source.fill(out)
    assert not out.any()


def test_configs_validate_with_clear_errors():
    mic = build(
        MicrophoneConfig, {"device": "pulse", "highpass_hz": 100}, source="robot.yaml", prefix="backends.microphone"
    )
    assert mic.block_frames == 1200 and mic.device == "pulse"
    assert build(MicrophoneConfig, {"device": 3}).device == 3
    assert build(MicrophoneConfig, {"sample_rate_hz": 44100}).block_frames == 1102  # rounded
    with pytest.raises(ConfigError, match="highpass_hz.*half the sample rate"):
        build(MicrophoneConfig, {"sample_rate_hz": 8000, "highpass_hz": 5000})
    with pytest.raises(ConfigError, match=r"robot.yaml: backends.speaker.volum: unknown key; did you mean"):
        build(SpeakerConfig, {"volum": 0.5}, source="robot.yaml", prefix="backends.speaker")
    with pytest.raises(ConfigError, match="distribution.*gaussian, uniform"):
        build(SpeakerConfig, {"distribution": "pink"})
    with pytest.raises(ConfigError, match="volume.*<= 1"):
        build(SpeakerConfig, {"volume": 2})


def test_importing_drivers_config_and_cli_does_not_import_sounddevice():
    code = (
        "import sys\n"
        "import robot_runtime.drivers, robot_runtime.drivers.registry, robot_runtime.drivers.roles\n"
        "import robot_runtime.drivers.context, robot_runtime.drivers.audio, robot_runtime.drivers.audio.config\n"
        "import robot_runtime.drivers.audio.levels, robot_runtime.cli.audio, robot_runtime.cli\n"
        "from robot_runtime.drivers.registry import config_class, BACKENDS\n"
        "for role in BACKENDS:\n"
        "    for name in BACKENDS[role]:\n"
        "        try:\n"
        "            config_class(role, name)\n"
        "        except Exception:\n"
        "            pass  # other backends may not exist yet on this branch\n"
        "robot_runtime.cli.build_parser()\n"
        "try:\n"
        "    import robot_runtime.drivers.sim.microphone, robot_runtime.drivers.sim.speaker\n"
        "    import robot_runtime.drivers.sim.base\n"
        "except ImportError:\n"
        "    pass\n"
        "assert config_class('microphone', 'sounddevice').__name__ == 'MicrophoneConfig'\n"
        "print(sorted(m for m in sys.modules if m.split('.')[0] in ('sounddevice', '_sounddevice')))\n"
    )
    out = run_python(code)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "[]"
