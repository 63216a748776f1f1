"""The walk-in experiment: drive the explorer straight at the nest's speaker, logging the level.

Two control-loop policies (``robot_runtime.app.loop``), so the loop's timing, safety rules and
signal handling apply to calibration as to every other command that drives a base:

- ``WalkinPolicy``: waits for the first fresh microphone sample (at most
  ``FIRST_SAMPLE_TIMEOUT_S``), notes the start pose, then drives forward at the configured speed,
  holding the start heading with a small proportional turn rate from the odometry
  (``heading_gain_per_s`` times the heading error, at most ``max_correction_rad_s``). Distance to
  the speaker = start distance minus the odometry travelled along the start heading. It hands one
  row (time, distance, level) to its row sink for every step that brings a new sample, and ends
  the run at ``min_distance_m``, on the bumper, on a cliff or wheel drop, when the microphone goes
  stale, or after a generous time limit.
- ``DriveBackPolicy``: reverses along the same line to the run's start pose (between runs with
  ``--yes``; the Kobuki has no rear bumper, so on hardware only on a clear line). A bumper within
  the first ``BUMPER_GRACE_M`` of reversing is the contact the run ended with and is ignored.

``WalkinRecorder`` runs them on any ``Base`` and ``Microphone`` with an injected clock, so the
same code records on the TurtleBot2 and, in CI, on the simulated devices. A stop signal ends a
run as ``interrupted`` with the rows so far kept. The ``calibrate record`` command
(``robot_runtime.cli.calibrate``) builds the robot, prompts the operator and prints.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Protocol

from robot_runtime.app.loop import ControlLoop, Decision, Observation, Policy
from robot_runtime.calibration.errors import CalibrationError
from robot_runtime.core.clock import Clock
from robot_runtime.core.geometry import wrap_angle
from robot_runtime.drivers.roles import Base, Microphone, Pose

FIRST_SAMPLE_TIMEOUT_S = 5.0
BUMPER_GRACE_M = 0.3  # reversing this far from a contact may still report it
ARRIVED_M = 1e-3  # a millimetre: floating-point arrival never lands on exactly 0

#: Why a walk-in ended, when it did not end the way a walk-in should (at the speaker or its body).
RUN_FAULTS = {
    "cliff": "a cliff sensor fired",
    "wheel_drop": "a wheel dropped",
    "microphone_stale": "the microphone stopped delivering samples",
    "no_sample": f"the microphone delivered no sample within {FIRST_SAMPLE_TIMEOUT_S:g} s: "
    "is it connected and capturing?",
    "timeout": "the time limit passed before the robot got there (stuck?)",
}
INTERRUPTED = "interrupted"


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
            raise CalibrationError(
                f"--start-distance {self.start_distance_m:g} m must be larger than "
                f"--min-distance {self.min_distance_m:g} m"
            )

    @property
    def time_limit_s(self) -> float:
        return drive_time_limit_s(self, self.speed_m_s)


def drive_time_limit_s(settings: WalkinSettings, speed_m_s: float) -> float:
    """How long a walk-in or a drive-back at ``speed_m_s`` may take: twice the nominal drive plus a
    margin, so a robot that is stuck without bumping still stops."""
    return 2.0 * (settings.start_distance_m - settings.min_distance_m) / speed_m_s + 30.0


@dataclass(frozen=True)
class RunOutcome:
    reason: str  # min_distance, bumper, interrupted, or one of RUN_FAULTS
    rows: int
    final_distance_m: float
    duration_s: float
    start_pose: Pose | None  # None if the run never started (no sample)
    summary: dict = field(default_factory=dict)  # the control loop's summary

    @property
    def fault(self) -> str | None:
        """What went wrong, in words, when the run did not end as a walk-in should."""
        return RUN_FAULTS.get(self.reason)


class RowSink(Protocol):
    def write(self, time_s: float, distance_m: float, level: float) -> None: ...


def heading_hold(settings: WalkinSettings, pose: Pose, heading_rad: float) -> float:
    """The turn rate that steers ``pose`` back onto ``heading_rad``, limited."""
    w = settings.heading_gain_per_s * wrap_angle(heading_rad - pose.heading_rad)
    return max(-settings.max_correction_rad_s, min(settings.max_correction_rad_s, w))


def along(start: Pose, pose: Pose) -> float:
    """How far ``pose`` lies from ``start`` along the start heading (metres, negative behind)."""
    return (pose.x_m - start.x_m) * math.cos(start.heading_rad) + (pose.y_m - start.y_m) * math.sin(start.heading_rad)


class WalkinPolicy(Policy):
    """One walk-in (see the module doc); rows go to ``rows`` as they are measured."""

    uses_microphone = True

    def __init__(self, settings: WalkinSettings, rows: RowSink) -> None:
        self.settings = settings
        self.rows = rows
        self.start: Pose | None = None
        self.started_at_s = 0.0
        self.last_time_s = 0.0
        self.distance_m = settings.start_distance_m
        self.rows_written = 0
        self._last_stamp = -math.inf

    def update(self, observation: Observation) -> Decision:
        s = self.settings
        pose = observation.state.pose
        if self.start is None:
            self.start, self.started_at_s = pose, observation.time_s
        self.last_time_s = observation.time_s
        self.distance_m = s.start_distance_m - along(self.start, pose)
        sample = observation.sample
        if sample is not None and sample.timestamp_s > self._last_stamp:
            self.rows.write(observation.time_s - self.started_at_s, self.distance_m, sample.level)
            self.rows_written += 1
            self._last_stamp = sample.timestamp_s
        state = observation.state
        if self.distance_m <= s.min_distance_m:
            return Decision(done="min_distance")
        if state.bumper:
            return Decision(done="bumper")
        if state.must_not_advance:
            return Decision(done="cliff" if state.cliff else "wheel_drop")
        if observation.time_s - self.started_at_s > s.time_limit_s:
            return Decision(done="timeout")
        return Decision(
            speed_m_s=s.speed_m_s, turn_rate_rad_s=heading_hold(s, pose, self.start.heading_rad), action="forward"
        )

    def on_stale(self, observation: Observation) -> Decision:
        if self.start is not None:
            self.last_time_s = observation.time_s
            return Decision(done="microphone_stale")
        if observation.time_s > FIRST_SAMPLE_TIMEOUT_S:
            return Decision(done="no_sample")
        return Decision()  # still waiting for the first sample

    def summary(self) -> dict:
        return {"final_distance_m": self.distance_m, "rows": self.rows_written}


class DriveBackPolicy(Policy):
    """Reverse to ``start`` along its heading at ``speed_m_s``, slowing over the last step."""

    def __init__(self, settings: WalkinSettings, start: Pose, speed_m_s: float) -> None:
        self.settings = settings
        self.start = start
        self.speed_m_s = speed_m_s
        self.time_limit_s = drive_time_limit_s(settings, speed_m_s)
        self._first_left_m: float | None = None

    def update(self, observation: Observation) -> Decision:
        s = self.settings
        state = observation.state
        left = along(self.start, state.pose)  # metres still to reverse
        if self._first_left_m is None:
            self._first_left_m = left
        if left <= ARRIVED_M:
            return Decision(done="start")
        # The run may have ended pressed against the nest: a bumper while backing away from it
        # is that contact; only a contact further back means the robot hit something.
        if state.bumper and self._first_left_m - left > BUMPER_GRACE_M:
            return Decision(done="bumper")
        if observation.time_s > self.time_limit_s:
            return Decision(done="timeout")
        v = min(self.speed_m_s, left / s.dt_s)
        return Decision(
            speed_m_s=-v, turn_rate_rad_s=heading_hold(s, state.pose, self.start.heading_rad), action="reversing"
        )


class WalkinRecorder:
    """Runs walk-ins and drive-backs on one robot's base and microphone."""

    def __init__(self, base: Base, microphone: Microphone, clock: Clock, settings: WalkinSettings) -> None:
        settings.validate()
        self.base = base
        self.microphone = microphone
        self.clock = clock
        self.settings = settings

    def _loop(self, policy: Policy) -> ControlLoop:
        s = self.settings
        return ControlLoop(
            policy, self.base, self.clock, dt_s=s.dt_s, microphone=self.microphone, stale_sample_s=s.stale_sample_s
        )

    def record_run(self, writer: RowSink) -> RunOutcome:
        """Drive one walk-in, writing rows to ``writer``; the wheels are stopped on return."""
        policy = WalkinPolicy(self.settings, writer)
        summary = self._loop(policy).run()
        reason = INTERRUPTED if summary["interrupted"] else summary["stop_reason"]
        return RunOutcome(
            reason,
            policy.rows_written,
            policy.distance_m,
            policy.last_time_s - policy.started_at_s,
            policy.start,
            summary,
        )

    def drive_back(self, start: Pose) -> str:
        """Reverse along the walk-in line to ``start``; returns why it stopped ("start" when there)."""
        s = self.settings
        speed = min(max(s.return_speed_m_s, s.speed_m_s), self.base.limits.max_speed_m_s)
        summary = self._loop(DriveBackPolicy(s, start, speed)).run()
        return INTERRUPTED if summary["interrupted"] else summary["stop_reason"]
