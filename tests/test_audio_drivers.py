"""The sounddevice microphone and speaker on a real sound server (the PulseAudio test bed).

One 10 s recording is shared by the acceptance checks: the speaker plays seeded noise at volume
0.05 for 5 s, then at 0.5 for 5 s, into the null sink while the microphone records its monitor.
"""

from __future__ import annotations

import math
import time

import numpy as np
import pytest

from robot_runtime.core.clock import WallClock, wait_until
from robot_runtime.core.errors import DeviceClosedError
from robot_runtime.drivers import registry
from robot_runtime.drivers.audio.config import MicrophoneConfig, SpeakerConfig
from robot_runtime.drivers.audio.levels import NOISE_RMS
from robot_runtime.drivers.context import BackendContext, RandomStreams

pytestmark = pytest.mark.realtime  # seconds of real streams on the wall clock (and audio: the test bed)

GAIN = 1000.0
SETTLE_S = 0.5  # skip this long after a volume change: stream latency plus the ramp


def wait_for_first_sample(mic, timeout_s: float = 10.0) -> None:
    """PortAudio's ALSA/pulse input takes up to ~2 s to deliver its first block."""
    assert wait_until(lambda: mic.read() is not None, timeout_s, 0.02), "the microphone delivered no sample"


@pytest.fixture(scope="module")
def recording(audio_testbed):
    clock = WallClock()
    context = BackendContext(clock=clock, rng=RandomStreams(5), control_period_s=0.025)
    mic = registry.create("microphone", "sounddevice", MicrophoneConfig(gain=GAIN), context)
    speaker = registry.create("speaker", "sounddevice", SpeakerConfig(volume=0.05, fade_s=0.02), context)
    with mic, speaker:
        speaker.start()
        wait_for_first_sample(mic)
        time.sleep(SETTLE_S)
        mic.drain()
        before = mic.stats()
        t_start = clock.now()
        samples, ages = [], []
        change_at = None
        while clock.now() - t_start < 10.0:
            time.sleep(0.1)
            new = mic.drain()
            if new:
                ages.append(clock.now() - new[-1].timestamp_s)
            samples.extend(new)
            if change_at is None and clock.now() - t_start >= 5.0:
                speaker.set_volume(0.5)
                change_at = clock.now()
        t_end = clock.now()
        after = mic.stats()
    return {
        "samples": samples,
        "t_start": t_start,
        "t_end": t_end,
        "change_at": change_at,
        "before": before,
        "after": after,
        "ages": ages,
    }


def _levels(rec, lo_s, hi_s):
    return np.array([s.level for s in rec["samples"] if lo_s <= s.timestamp_s < hi_s])


def test_level_ratio_follows_the_speaker_volume(recording):
    quiet = _levels(recording, recording["t_start"], recording["change_at"])
    loud = _levels(recording, recording["change_at"] + SETTLE_S, recording["t_end"])
    assert len(quiet) > 150 and len(loud) > 150
    ratio = loud.mean() / quiet.mean()
    assert ratio == pytest.approx(10.0, rel=0.05), f"level ratio {ratio:.3f}"
    # The null sink passes samples unchanged, so the level is gain x RMS of what was played.
    assert loud.mean() == pytest.approx(GAIN * NOISE_RMS * 0.5, rel=0.05)
    # One 25 ms block of white noise: the RMS varies by about 1/sqrt(2 x 1200) = 2 %.
    assert 0.005 < loud.std() / loud.mean() < 0.05


def test_forty_samples_per_second_without_overflows(recording):
    duration = recording["t_end"] - recording["t_start"]
    delivered = recording["after"]["samples"] - recording["before"]["samples"]
    assert delivered / duration == pytest.approx(40.0, abs=1.0)
    assert len(recording["samples"]) == delivered  # drain() lost nothing
    assert recording["after"]["overflows"] == 0
    assert recording["after"]["underflows"] == 0


def test_timestamps_are_on_the_loop_clock(recording):
    t = np.array([s.timestamp_s for s in recording["samples"]])
    steps = np.diff(t)
    assert np.all(steps > 0)
    assert np.median(steps) == pytest.approx(0.025, abs=0.002)
    assert t[0] >= recording["t_start"] - 1.0 and t[-1] <= recording["t_end"]
    # Once the stream has settled, the newest sample, when read, describes audio that ended a
    # block or so ago. (In its first ~1.5 s the ALSA/pulse path reports capture times up to
    # ~0.6 s old while its buffers fill; the recording starts only 0.5 s after the first block.)
    ages = np.array(recording["ages"])
    assert np.all(ages >= 0) and ages.max() < 1.0
    assert ages[len(ages) // 2 :].max() < 0.15


def test_devices_by_name_and_index_and_clean_lifecycle(audio_testbed):
    context = BackendContext(clock=WallClock(), rng=RandomStreams(0), control_period_s=0.025)
    mic = registry.create("microphone", "sounddevice", MicrophoneConfig(device="pulse"), context)
    assert "pulse" in mic.device.name
    mic.close()
    mic.close()  # idempotent
    with pytest.raises(DeviceClosedError):
        mic.read()
    speaker = registry.create(
        "speaker", "sounddevice", SpeakerConfig(device=mic.device.index, volume=0.3, fade_s=0.1), context
    )
    with speaker:
        speaker.start()
        # The null sink pulls a new stream slowly for its first ~2 s: wait until blocks flow.
        deadline = time.monotonic() + 5.0
        blocks = []
        while time.monotonic() < deadline and not (len(blocks) > 5 and blocks[-1] - blocks[-6] >= 8):
            blocks.append(speaker.stats()["blocks"])
            time.sleep(0.05)
        assert speaker.applied_volume == pytest.approx(0.3)  # faded in to the target
        speaker.stop()
        assert speaker.applied_volume == 0.0 and not speaker.playing  # faded out before stopping
        assert speaker.stats()["underflows"] == 0 and not speaker.stats()["active"]
    assert speaker.closed


def test_microphone_follows_the_control_rate_of_the_runtime(audio_testbed):
    context = BackendContext(clock=WallClock(), rng=RandomStreams(0), control_period_s=0.05)  # 20 Hz
    with registry.create("microphone", "sounddevice", MicrophoneConfig(), context) as mic:
        assert mic.block_frames == 2400
        wait_for_first_sample(mic)
        time.sleep(1.0)
        t = [s.timestamp_s for s in mic.drain()]
    assert np.median(np.diff(t)) == pytest.approx(0.05, abs=0.004)
    assert math.isfinite(t[-1])
