"""Every protocol vector through ``robot-runtime kobuki encode`` / ``decode``, plus monitor and emulate."""

from __future__ import annotations

import json
import os
import time

import pytest

from tests.support import KOBUKI_VECTORS as VECTORS
from tests.support import run_cli, start_cli

# Vector builder names -> CLI encode arguments.
ENCODE_ARGS = {
    "base_control": lambda speed, radius: ["base-control", str(speed), str(radius)],
    "sound": lambda note, ms: ["sound", "--note", str(note), str(ms)],
    "sound_sequence": lambda n: ["sequence", str(n)],
    "request_extra": lambda flags: ["request-extra", hex(flags)],
    "get_controller_gain": lambda: ["get-gain"],
}


def cli(*args: str, timeout: float = 60.0):
    return run_cli("kobuki", *args, timeout=timeout)


def _encode_args(vec) -> list[str]:
    if "build" in vec:
        name, *args = vec["build"]
        return ENCODE_ARGS[name](*args)
    v, w = vec["twist"]
    return ["twist", repr(v), repr(w)]


@pytest.mark.parametrize("vec", VECTORS["commands"], ids=lambda v: v["name"])
def test_every_command_vector_encodes(vec):
    res = cli("encode", *_encode_args(vec))
    assert res.returncode == 0, res.stderr
    assert res.stdout == vec["hex"] + "\n"


def test_encode_other_kinds_and_errors():
    assert cli("encode", "sound", "440", "100").stdout.strip() == "AA 55 05 03 03 3A 03 64 58"
    assert cli("encode", "gp-output", "0x00F0").stdout.strip() == "AA 55 04 0C 02 F0 00 FA"
    out = cli("encode", "set-gain", "1", "100000", "100", "2000").stdout.split()
    assert out[:5] == ["AA", "55", "0F", "0D", "0D"] and len(out) == 19
    bad = cli("encode", "base-control", "40000", "0")
    assert bad.returncode == 2 and "speed_mm_s must be in [-32768, 32767]" in bad.stderr


def test_every_feedback_and_stream_vector_decodes(tmp_path):
    for vec in VECTORS["feedback"]:
        res = cli("decode", *vec["hex"].split())
        assert res.returncode == 0, res.stderr
        out = json.loads(res.stdout)
        assert out["frame_count"] == 1
        frame = out["frames"][0]
        assert frame["hex"] == vec["hex"]
        for packet, fields in vec["expect"].items():
            assert {k: frame[packet][k] for k in fields} == fields, (vec["name"], packet)
    for vec in VECTORS["streams"]:
        capture = tmp_path / "capture.bin"
        capture.write_bytes(bytes.fromhex(vec["hex"].replace(" ", "")))
        out = json.loads(cli("decode", "--file", str(capture)).stdout)
        assert out["frame_count"] == vec["expect_frames"]
        assert out["rejected"]["checksum"] == 1 and out["bytes_in"] == capture.stat().st_size


def test_decode_commands_and_bad_input():
    vec = VECTORS["commands"][0]
    out = json.loads(cli("decode", "--commands", vec["hex"]).stdout)
    assert out["frames"][0]["commands"] == [{"name": "base_control", "speed_mm_s": 200, "radius_mm": 0}]
    bad = cli("decode", "AA", "5G")
    assert bad.returncode == 2 and "hex" in bad.stderr
    assert cli("decode").returncode == 2


@pytest.mark.realtime
def test_emulate_and_monitor(tmp_path):
    link = tmp_path / "kobuki"
    emu = start_cli("kobuki", "emulate", "--link", link, "--duration", "30")
    try:
        first = emu.stdout.readline().strip()
        assert first == str(link)
        res = cli("monitor", str(link), "--interval", "0.3", "--count", "2", timeout=60)
        assert res.returncode == 0, res.stderr
        lines = res.stdout.strip().splitlines()
        assert "firmware 1.2.0" in lines[0]
        assert len(lines) == 3 and "link UP" in lines[-1] and "battery 16.2 V" in lines[-1]
    finally:
        emu.terminate()
        emu.wait(timeout=10)
    assert not os.path.lexists(link)  # the link itself, not just its target, is gone


@pytest.mark.parametrize(
    "args,needle", [(["monitor", "/nonexistent/kobuki"], "udev"), (["emulate", "--firmware", "one"], "--firmware")]
)
def test_errors_are_one_clear_line(args, needle):
    res = cli(*args)
    assert res.returncode in (1, 2) and needle in res.stderr
    assert len(res.stderr.strip().splitlines()) == 1


@pytest.mark.realtime
def test_monitor_runs_until_interrupted(tmp_path):
    link = tmp_path / "k2"
    emu = start_cli("kobuki", "emulate", "--link", link)
    try:
        assert emu.stdout.readline().strip() == str(link)
        mon = start_cli("kobuki", "monitor", link, "--interval", "0.2")
        assert mon.stdout.readline().startswith("Kobuki on")
        time.sleep(0.3)
        mon.send_signal(2)
        assert mon.wait(timeout=10) == 0
    finally:
        emu.send_signal(2)
        assert emu.wait(timeout=10) == 0
