"""``robot-runtime audio devices|level|noise`` as a user runs them, against the PulseAudio test bed."""

from __future__ import annotations

import re

import pytest

from robot_runtime.cli.audio import meter_line
from tests.support import run_cli as cli
from tests.support import start_cli


def test_devices_lists_the_server_devices_with_channels_and_rates(audio_testbed):
    out = cli("audio", "devices")
    assert out.returncode == 0, out.stderr
    rows = {line.split()[-6]: line for line in out.stdout.splitlines() if line.rstrip().endswith(" Hz")}
    assert {"pulse", "default"} <= set(rows)
    fields = rows["default"].split()
    assert fields[0] == "><"  # the system default for input and output
    assert int(fields[-4]) > 0 and int(fields[-3]) > 0  # input and output channels
    assert re.search(r"\d+ Hz$", rows["pulse"])


@pytest.mark.realtime
def test_level_meters_the_noise_that_noise_plays(audio_testbed):
    noise = start_cli("audio", "noise", "--volume", "0.4", "--duration", "7", "--seed", "3")
    try:
        level = cli("audio", "level", "--duration", "5", "--device", "pulse")
    finally:
        noise_out, noise_err = noise.communicate(timeout=30)
    assert level.returncode == 0, level.stderr
    assert noise.returncode == 0, noise_err
    lines = [ln for ln in level.stdout.splitlines() if "samples/s" in ln]
    assert len(lines) >= 2  # not a tty: one meter line per second
    last = lines[-1]
    assert last.startswith("[#") and "overflows 0" in last
    assert float(re.search(r"([\d.]+) samples/s", last).group(1)) == pytest.approx(40, abs=3)
    # Default gain 1000 x noise RMS 0.25 x volume 0.4 = 100.
    assert float(re.search(r"level\s+([\d.]+)", last).group(1)) == pytest.approx(100, rel=0.1)
    summary = level.stdout.splitlines()[-1]
    assert re.match(r"\d+ samples in 5\.\d s, mean level [\d.]+, overflows 0, underflows 0", summary)
    assert "playing gaussian noise on" in noise_out and "at volume 0.4 for 7 s" in noise_out
    assert re.search(r"underflows 0$", noise_out.strip())


def test_meter_line_scales_the_bar_in_decibels():
    full = meter_line(1000.0, 1000.0, 40.0, 0, width=30)  # RMS 1: 0 dBFS, full bar
    half = meter_line(1000.0 * 10 ** (-30 / 20), 1000.0, 40.0, 2, width=30)  # -30 dBFS: half bar
    silent = meter_line(0.0, 1000.0, 0.0, 0, width=30)
    assert full.startswith("[" + "#" * 30 + "]")
    assert half.startswith("[" + "#" * 15 + " " * 15 + "]") and "overflows 2" in half
    assert silent.startswith("[" + " " * 30 + "]") and "-inf dBFS" in silent


def test_bad_option_values_are_configuration_errors(audio_testbed):
    out = cli("audio", "noise", "--volume", "3", "--duration", "1")
    assert out.returncode == 2
    assert "volume: 3.0 is out of range: must be <= 1" in out.stderr
    out = cli("audio")
    assert out.returncode == 2 and "devices" in out.stdout
