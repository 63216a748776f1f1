"""The real audio path inside the control loop, on the PulseAudio test bed, in wall-clock time.

1. ``robot-runtime run`` with the sounddevice microphone on the monitor and the simulated base
   runs 10 s and logs the measured levels.
2. Sound in the loop: a sounddevice speaker whose volume follows the simulated robot's distance
   from the nest (volume = A(d) / A(0), the microphone's gain set so its level reads A(d)), the
   real microphone recording the monitor, and the unchanged runtime pieces (``open_robot``,
   the explorer's ``ControlLoop``) bring a robot that starts 3 m outside d_c, facing
   away from the nest, back inside d_c within 60 s.

From 3 m outside d_c the paper's controller returns within 60 s in only about 80-90 % of
simulated runs (it is a biased random walk), so the seed is chosen first in pure simulation, as
one whose simulated robot returns within 30 s. The controller's random draws then repeat in the
real run, but every turn decision depends on the gradient the real microphone measures: with a
broken audio path (no level change, or a wrong sign) the robot keeps driving away.
"""

from __future__ import annotations

import csv
import math
import subprocess
import time

import numpy as np
import pytest

from robot_runtime.app import config as config_mod
from robot_runtime.app.explorer import make_explorer_loop, run_explorer
from robot_runtime.app.records import RunObserver
from robot_runtime.app.robot import open_robot, run_info
from robot_runtime.core.clock import SimClock
from robot_runtime.drivers.audio.levels import NOISE_RMS
from tests.support import run_cli, start_cli

pytestmark = pytest.mark.realtime  # wall-clock runs of 10 s and up (and audio: the test bed)

D_C = 3.0
START = "[6.0, 0.0, 0.0]"  # x, y, heading (deg): 3 m outside d_c, facing away from the nest at (0, 0)


def test_run_with_the_real_microphone_logs_measured_levels(audio_testbed, tmp_path):
    log = tmp_path / "run.csv"
    noise = start_cli("audio", "noise", "--volume", "0.2", "--duration", "16", stdout=subprocess.DEVNULL)
    try:
        time.sleep(1.0)
        started = time.monotonic()
        out = run_cli(
            "run",
            "--clock",
            "wall",
            "--duration",
            "10",
            "--log",
            log,
            "--set",
            "backends.microphone={backend: sounddevice, device: pulse}",
            timeout=60,
        )
        wall = time.monotonic() - started
    finally:
        noise.kill()
        noise.communicate()
    assert out.returncode == 0, out.stderr
    assert wall >= 10.0
    rows = list(csv.DictReader(log.open()))
    assert len(rows) == 400
    assert float(rows[-1]["time_s"]) == pytest.approx(10.0, abs=0.1)
    levels = np.array([float(r["sample"]) for r in rows])
    measured = levels[~np.isnan(levels)]
    # The first ~2 s the server's stream is starting: those steps are stale (NaN, wheels stopped).
    assert len(measured) >= 250
    # Default gain 1000 x noise RMS 0.25 x volume 0.2 = 50, and each step its own block.
    assert np.median(measured) == pytest.approx(50.0, rel=0.05)
    assert np.mean(measured[1:] == measured[:-1]) < 0.25  # "the newest sample" repeated ~40 %
    assert any(r["action"] == "forward" for r in rows)


class FollowDistance(RunObserver):
    """Sets the speaker's volume to A(d) / A(0) every step; stops the loop once inside d_c."""

    def __init__(self, speaker, model, loop_stop=None) -> None:
        self.speaker = speaker
        self.model = model
        self.loop_stop = loop_stop
        self.records = []
        self.entered_at_s = None

    def on_step(self, r) -> None:
        d = math.hypot(r.x_m - r.nest_x_m, r.y_m - r.nest_y_m)
        if self.speaker is not None:
            self.speaker.set_volume(float(self.model.level(d) / self.model.level(0.0)))
        self.records.append((r, d))
        if self.entered_at_s is None and d < D_C:
            self.entered_at_s = r.time_s
            if self.loop_stop is not None:
                self.loop_stop()


def _config(seed: int, audio: bool, gain: float = 1000.0):
    overrides = [
        "robot.speed_m_s=0.3",
        f"control.work_area_radius_m={D_C}",
        f"world.start_pose={START}",
        f"run.seed={seed}",
        "run.duration_s=30",
    ]
    if audio:
        overrides += [
            "run.clock=wall",
            f"backends.microphone={{backend: sounddevice, gain: {gain}}}",
            "backends.speaker={backend: sounddevice, fade_s: 0.02}",
        ]
    else:  # the simulated microphone with the real stream's noise: one 25 ms block's RMS, ~2 %
        overrides += ["sound_model.sigma=0.02"]
    return config_mod.load(None, overrides)


def _seed_that_returns_in_simulation() -> int:
    for seed in range(20):
        watch = FollowDistance(None, None)
        run_explorer(_config(seed, audio=False), [watch], clock=SimClock())
        if watch.entered_at_s is not None and watch.entered_at_s < 30.0:
            return seed
    pytest.fail("no seed in 0..19 brings the simulated robot back within 30 s")


def test_sound_in_the_loop_brings_the_robot_back_inside_dc(audio_testbed):
    seed = _seed_that_returns_in_simulation()
    model = config_mod.load(None).sound_model
    cfg = _config(seed, audio=True, gain=float(model.level(0.0)) / NOISE_RMS)  # level reads A(d)
    started = time.monotonic()
    with open_robot(cfg, ("base", "microphone", "speaker")) as robot:
        loop = make_explorer_loop(cfg, robot)
        follow = FollowDistance(robot.speaker, model, loop.request_stop)
        loop.add_observer(follow)
        robot.speaker.set_volume(float(model.level(6.0) / model.level(0.0)))
        robot.speaker.start()
        summary = loop.run(60.0, run_info(cfg, "explorer", robot))
        mic_stats = robot.microphone.stats()
    wall = time.monotonic() - started
    assert follow.entered_at_s is not None, f"not back inside d_c after {wall:.0f} s: {summary}"
    assert wall < 60.0 + 5.0  # the 60 s run plus opening the streams
    assert mic_stats["overflows"] == 0
    fresh = [(r, d) for r, d in follow.records if not r.stale]
    # The robot heard the gradient: the level fell while it drove away (so it turned at P_b x M)
    # and rose on the way in (P_b / D), and the measured levels are the sound model's A(d).
    assert any(r.gradient == -1 for r, _ in fresh) and any(r.gradient == 1 for r, _ in fresh)
    assert summary["turns"] >= 1
    ratios = np.array([r.sample / model.level(d) for r, d in fresh[40:]])
    assert np.median(ratios) == pytest.approx(1.0, abs=0.05)
