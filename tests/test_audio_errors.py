"""Every audio failure gives one clear message: missing PortAudio, no such device, stopped server,
busy device, unsupported rate or channel; a server that dies mid-run leaves the samples stale."""

from __future__ import annotations

import os
import re
import time

import pytest

from robot_runtime.core.clock import WallClock, wait_until
from robot_runtime.core.errors import DeviceStartError
from robot_runtime.drivers.audio.config import MicrophoneConfig, SpeakerConfig
from robot_runtime.drivers.audio.devices import DeviceInfo, find_device, import_sounddevice, translate
from robot_runtime.drivers.audio.microphone import SoundDeviceMicrophone
from robot_runtime.drivers.audio.speaker import SoundDeviceSpeaker
from tests.audio_testbed import SoundServer
from tests.support import run_cli as cli
from tests.support import run_python


def test_a_device_that_does_not_exist_lists_the_devices_that_do(audio_testbed):
    with pytest.raises(DeviceStartError) as err:
        SoundDeviceMicrophone(MicrophoneConfig(device="usb mic 7"))
    msg = str(err.value)
    assert msg.startswith("no input device matches 'usb mic 7'; input devices: ")
    assert re.search(r"\[\d+\] pulse \(ALSA\), \d+ ch", msg) and "default (ALSA)" in msg
    with pytest.raises(DeviceStartError, match=r"no audio device with index 99; output devices: .*pulse"):
        SoundDeviceSpeaker(SpeakerConfig(device=99))
    out = cli("audio", "noise", "--device", "hdmi", "--duration", "1")
    assert out.returncode == 2  # a device that cannot be opened is bad input, refused before the work
    assert out.stderr.startswith("robot-runtime: no output device matches 'hdmi'; output devices: ")
    assert "pulse" in out.stderr


def test_a_stopped_sound_server_is_named_as_the_cause(audio_testbed):
    stopped = SoundServer()
    stopped.start()
    env = {**os.environ, **stopped.env}
    stopped.stop()
    # level cannot open its device (bad input, 2); devices found none to list (1)
    for args, status in ((("audio", "level", "--duration", "1"), 2), (("audio", "devices"), 1)):
        out = cli(*args, env=env)
        assert out.returncode == status, out
        assert (
            "PortAudio sees no sound card and no sound server at "
            f"PULSE_SERVER={env['PULSE_SERVER']}: is the sound server (pulseaudio or pipewire) running" in out.stderr
        )
    assert (
        "no default input device; there are no audio devices at all"
        in cli("audio", "level", "--duration", "1", env=env).stderr
    )


def test_unsupported_sample_rate_and_channel(audio_testbed):
    with pytest.raises(
        DeviceStartError,
        match=r"does not support a sample rate of 1000000 Hz \(its default "
        r"rate is \d+ Hz\): set sample_rate_hz",
    ):
        SoundDeviceMicrophone(MicrophoneConfig(sample_rate_hz=1_000_000))
    channels = find_device(import_sounddevice(), None, "input").max_input_channels
    with pytest.raises(
        DeviceStartError,
        match=rf"microphone channel {channels} does not exist: input device "
        rf".* has {channels} channel\(s\)",
    ):
        SoundDeviceMicrophone(MicrophoneConfig(channel=channels))


def test_busy_device_errors_are_explained():
    sd = import_sounddevice()
    device = DeviceInfo(3, "hw:1,0 USB Audio", "ALSA", 1, 0, 44100.0)
    unavailable = sd.PortAudioError("Device unavailable", -9985)
    host_busy = sd.PortAudioError("Unanticipated host error", -9999, (0, -16, ""))
    for err in (unavailable, host_busy):
        msg = str(translate(err, sd, device, "input", 48000, 1))
        assert msg.startswith(
            "the input device [3] hw:1,0 USB Audio (ALSA) is busy (another program is "
            "using it): close that program or choose the sound server's device"
        )


def test_missing_portaudio_library_names_the_debian_package():
    # sounddevice looks the library up with ctypes.util.find_library; make that lookup fail.
    code = (
        "import ctypes.util, sys\n"
        "ctypes.util.find_library = lambda name: None\n"
        "from robot_runtime.cli import main\n"
        "sys.exit(main(['audio', 'devices']))\n"
    )
    out = run_python(code)
    assert out.returncode == 2
    assert (
        "robot-runtime: cannot use the audio backends: the PortAudio library is missing: install the "
        "system package libportaudio2 (Debian/Ubuntu: apt-get install libportaudio2)"
    ) in out.stderr


@pytest.mark.realtime
def test_a_server_that_dies_mid_run_leaves_the_samples_stale(audio_testbed):
    # A second server for this microphone only: the ALSA pulse plugin reads PULSE_SERVER when the
    # stream is opened, so the session's device list works for it too.
    server = SoundServer().start()
    saved = os.environ["PULSE_SERVER"]
    os.environ["PULSE_SERVER"] = server.env["PULSE_SERVER"]
    clock = WallClock()
    try:
        mic = SoundDeviceMicrophone(MicrophoneConfig(), clock)
    finally:
        os.environ["PULSE_SERVER"] = saved
    try:
        assert wait_until(lambda: mic.stats()["samples"] >= 10, 10, 0.05), "no samples from the second server"
        server.stop()
        time.sleep(0.8)
        count = mic.stats()["samples"]
        time.sleep(0.2)
        stats = mic.stats()
        sample = mic.read()
        assert stats["samples"] == count  # nothing arrives any more
        assert not stats["active"]
        assert clock.now() - sample.timestamp_s > 0.5  # the loop's stale rule stops the wheels
    finally:
        mic.close()
        server.stop()
