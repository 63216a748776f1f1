"""The walk-in experiment: drive the explorer straight at the nest's speaker, logging the level.

``WalkinRecorder`` works on any ``Base`` and ``Microphone`` (drivers/roles.py) and an injected
clock, so the same code records on the TurtleBot2 and, in CI, on the simulated base and
microphone. One run:

- waits for the first microphone sample, notes the start pose, then drives forward at the
  configured speed; the heading is held on the start heading with a small proportional turn
  rate from the odometry (``heading_gain_per_s`` times the heading error, at most
  ``max_correction_rad_s``);
- distance to the speaker = start distance minus the odometry travelled along the start heading;
- writes one row (time, distance, level) per control step that brings a new sample;
- stops at ``min_distance_m``, on the bumper, on a cliff or wheel drop, when the microphone goes
  stale, after a generous time limit, or on Ctrl-C (the rows so far are kept; the stop reason is
  the file's last comment line).

``drive_back`` reverses along the same line to the run's start pose (used between runs with
``--yes``; the Kobuki has no rear bumper, so on hardware only do this on a clear line). A bumper
within the first ``BUMPER_GRACE_M`` of reversing is the contact the run ended with and is ignored.
``record_command`` is the ``calibrate record`` handler: it builds the robot from the runtime
config; with a simulated world it places the explorer ``--start-distance`` metres from the nest,
facing it (``world.start_pose``).
"""

from __future__ import annotations

import datetime as _dt
import math
import sys
from dataclasses import dataclass
from pathlib import Path

from calibration.errors import CalibrationError
from calibration.walkin_csv import WalkinWriter
from drivers.roles import Base, Microphone, Pose
from robot_runtime.chemotaxis_rules import wrap_angle
from robot_runtime.clock import Clock
from robot_runtime.errors import DeviceTimeoutError

FIRST_SAMPLE_TIMEOUT_S = 5.0
BUMPER_GRACE_M = 0.3  # reversing this far from a contact may still report it


@dataclass(frozen=True)
class WalkinSettings:
    start_distance_m: float = 15.0
    min_distance_m: float = 0.3
    speed_m_s: float = 0.1
    dt_s: float = 0.025
    heading_gain_per_s: float = 1.0
    max_correction_rad_s: float = 0.5
    stale_sample_s: float = 0.5
    return_speed_m_s: float = 0.3

    def validate(self) -> None:
        if not self.speed_m_s > 0:
            raise CalibrationError(f"--speed must be positive, got {self.speed_m_s:g} m/s")
        if not self.min_distance_m >= 0:
            raise CalibrationError(f"--min-distance must be >= 0, got {self.min_distance_m:g} m")
        if not self.start_distance_m > self.min_distance_m:
            raise CalibrationError(f"--start-distance {self.start_distance_m:g} m must be larger than "
                                   f"--min-distance {self.min_distance_m:g} m")

    @property
    def time_limit_s(self) -> float:
        # Twice the nominal walk plus a margin: a robot that is stuck without bumping still stops.
        return 2.0 * (self.start_distance_m - self.min_distance_m) / self.speed_m_s + 30.0


@dataclass(frozen=True)
class RunOutcome:
    reason: str  # min_distance, bumper, cliff, wheel_drop, microphone_stale, timeout, interrupted
    rows: int
    final_distance_m: float
    duration_s: float
    start_pose: Pose




class WalkinRecorder:
    def __init__(self, base: Base, microphone: Microphone, clock: Clock, settings: WalkinSettings) -> None:
        settings.validate()
        self.base = base
        self.microphone = microphone
        self.clock = clock
        self.settings = settings

    def _correction(self, pose: Pose, heading: float) -> float:
        s = self.settings
        w = s.heading_gain_per_s * wrap_angle(heading - pose.heading_rad)
        return max(-s.max_correction_rad_s, min(s.max_correction_rad_s, w))

    @staticmethod
    def _along(start: Pose, pose: Pose) -> float:
        return ((pose.x_m - start.x_m) * math.cos(start.heading_rad)
                + (pose.y_m - start.y_m) * math.sin(start.heading_rad))

    def _first_sample(self):
        t0 = self.clock.now()
        k = 0
        while True:
            sample = self.microphone.read()
            if sample is not None and self.clock.now() - sample.timestamp_s <= self.settings.stale_sample_s:
                return sample
            if self.clock.now() - t0 > FIRST_SAMPLE_TIMEOUT_S:
                raise DeviceTimeoutError(f"the microphone delivered no sample within "
                                         f"{FIRST_SAMPLE_TIMEOUT_S:g} s: is it connected and capturing?")
            k += 1
            self.clock.sleep_until(t0 + k * self.settings.dt_s)

    def record_run(self, writer: WalkinWriter) -> RunOutcome:
        """Drive one walk-in, writing rows to ``writer``; the wheels are stopped on return."""
        s = self.settings
        self._first_sample()
        start = self.base.state().pose
        t0 = self.clock.now()
        last_stamp = -math.inf
        distance = s.start_distance_m
        reason = "timeout"
        try:
            k = 0
            while True:
                now = self.clock.now()
                state = self.base.state()
                distance = s.start_distance_m - self._along(start, state.pose)
                sample = self.microphone.read()
                if sample is not None and sample.timestamp_s > last_stamp:
                    writer.write(now - t0, distance, sample.level)
                    last_stamp = sample.timestamp_s
                if distance <= s.min_distance_m:
                    reason = "min_distance"
                    break
                if state.bumper:
                    reason = "bumper"
                    break
                if state.must_not_advance:
                    reason = "cliff" if state.cliff else "wheel_drop"
                    break
                if sample is None or now - sample.timestamp_s > s.stale_sample_s:
                    reason = "microphone_stale"
                    break
                if now - t0 > s.time_limit_s:
                    reason = "timeout"
                    break
                self.base.command(s.speed_m_s, self._correction(state.pose, start.heading_rad))
                k += 1
                self.clock.sleep_until(t0 + k * s.dt_s)
        except KeyboardInterrupt:
            reason = "interrupted"
        finally:
            self.base.stop()
        return RunOutcome(reason, writer.rows, distance, self.clock.now() - t0, start)

    def drive_back(self, start: Pose) -> str:
        """Reverse along the walk-in line to ``start``; returns why it stopped."""
        s = self.settings
        speed = min(max(s.return_speed_m_s, s.speed_m_s), self.base.limits.max_speed_m_s)
        t0 = self.clock.now()
        limit = 2.0 * (s.start_distance_m - s.min_distance_m) / speed + 30.0
        first = None
        try:
            k = 0
            while True:
                state = self.base.state()
                left = self._along(start, state.pose)  # metres still to reverse
                first = left if first is None else first
                if left <= 1e-3:  # a millimetre: floating-point arrival never lands on exactly 0
                    return "start"
                # The run may have ended pressed against the nest: a bumper while backing away from
                # it is that contact; only a contact further back means the robot hit something.
                if state.bumper and first - left > BUMPER_GRACE_M:
                    return "bumper"
                if self.clock.now() - t0 > limit:
                    return "timeout"
                # slow down over the last step so the robot ends within a few millimetres
                v = min(speed, left / s.dt_s)
                self.base.command(-v, self._correction(state.pose, start.heading_rad))
                k += 1
                self.clock.sleep_until(t0 + k * s.dt_s)
        finally:
            self.base.stop()


def _describe_backend(choice) -> str:
    from robot_runtime.schema import to_dict

    settings = to_dict(choice.settings) if choice.settings is not None else {}
    extra = ", ".join(f"{k}={v}" for k, v in settings.items())
    return f"{choice.name} ({extra})" if extra else choice.name


def _ask_operator(k: int, runs: int, settings: WalkinSettings) -> bool:
    prompt = (f"put the robot back {settings.start_distance_m:g} m from the speaker, facing it, then "
              f"press Enter for run {k + 1} of {runs} (q then Enter stops): ")
    try:
        answer = input(prompt)
    except EOFError:
        print("\nno operator input (stdin closed): stopping; use --yes to continue unattended",
              file=sys.stderr)
        return False
    return answer.strip().lower() not in ("q", "quit", "n", "no", "stop")


def record_command(args) -> int:
    from robot_runtime import config as config_mod
    from robot_runtime.runtime import open_robot

    if args.runs < 1:
        raise CalibrationError(f"--runs must be at least 1, got {args.runs}")
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise CalibrationError(f"--out {out} is a file; give a directory for the run CSVs")
    existing = sorted(out.glob("walkin_*.csv")) if out.is_dir() else []
    if existing:
        raise CalibrationError(f"{out} already holds walk-in files ({existing[0].name}, ...): give a new "
                               "--out directory or move them away, so sessions do not mix")
    overrides = list(args.set)
    if args.seed is not None:
        overrides.append(f"run.seed={args.seed}")
    base_cfg = config_mod.load(args.config, overrides)
    nx, ny = base_cfg.nest.start_xy_m
    # A simulated world puts the explorer on the +x side of the nest, facing it. Real backends
    # never read world settings, so this changes nothing on hardware.
    overrides.append(f"world.start_pose=[{nx + args.start_distance}, {ny}, 180.0]")
    cfg = config_mod.load(args.config, overrides)
    settings = WalkinSettings(start_distance_m=args.start_distance, min_distance_m=args.min_distance,
                              speed_m_s=args.speed, dt_s=cfg.control.dt_s,
                              stale_sample_s=cfg.control.stale_sample_s)
    settings.validate()
    header = {
        "date": _dt.datetime.now(_dt.UTC).replace(microsecond=0).isoformat(),
        "config": cfg.source,
        "base": _describe_backend(cfg.backends.base),
        "microphone": _describe_backend(cfg.backends.microphone),
        "start_distance_m": settings.start_distance_m,
        "min_distance_m": settings.min_distance_m,
        "speed_m_s": settings.speed_m_s,
        "dt_s": settings.dt_s,
        "seed": cfg.run.seed,
    }
    if cfg.backends.microphone.name == "sim":
        m = cfg.sound_model
        header["simulated_sound_model"] = (f"A0={m.A0}, alpha_per_m={m.alpha_per_m}, Ae={m.Ae}, "
                                           f"sigma={m.sigma}")
    outcomes: list[tuple[Path, RunOutcome]] = []
    interrupted = False
    with open_robot(cfg, ("base", "microphone")) as robot:
        if settings.speed_m_s > robot.base.limits.max_speed_m_s:
            raise CalibrationError(f"--speed {settings.speed_m_s:g} m/s is above the base's limit of "
                                   f"{robot.base.limits.max_speed_m_s:g} m/s")
        recorder = WalkinRecorder(robot.base, robot.microphone, robot.clock, settings)
        for k in range(args.runs):
            if k > 0:
                try:
                    if args.yes:
                        # back to the first run's start, so small arrival errors do not add up
                        back = recorder.drive_back(outcomes[0][1].start_pose)
                        if back != "start":
                            print(f"driving back stopped early ({back}): stopping", file=sys.stderr)
                            break
                    elif not _ask_operator(k, args.runs, settings):
                        break
                except KeyboardInterrupt:
                    interrupted = True
                    break
            path = out / f"walkin_{k + 1:02d}.csv"
            with WalkinWriter(path, {**header, "run": f"{k + 1} of {args.runs}"}) as writer:
                outcome = recorder.record_run(writer)
                writer.close(stopped=outcome.reason, final_distance_m=f"{outcome.final_distance_m:.4f}")
            outcomes.append((path, outcome))
            print(f"run {k + 1}: {outcome.rows} rows, {settings.start_distance_m:g} -> "
                  f"{outcome.final_distance_m:.2f} m in {outcome.duration_s:.1f} s, stopped: "
                  f"{outcome.reason} -> {path}")
            if outcome.reason == "interrupted":
                interrupted = True
                break
    if outcomes:
        print(f"next: robot-runtime calibrate fit {out}/*.csv --out sound_model.yaml --plot fit.png")
    return 130 if interrupted else 0
