"""The one control loop: read -> policy update -> write at a fixed rate, on an injected clock.

Every command that drives a base runs through ``ControlLoop``: the explorer, the nest robot,
the calibration walk-in and its drive-back. Each step reads the base state (and, for a policy
that listens, the newest microphone sample), hands the policy an ``Observation``, sends the
``Decision``'s command, tells the observers, and sleeps to the next absolute deadline
(start + k * dt). A ``SimClock`` makes the same loop run faster than real time.

A ``Policy`` decides; it never reads a clock, sleeps or touches a device, so it is tested with
plain observations. The safety rules live here, once, whatever the policy says:

- a microphone sample older than ``stale_sample_s`` (or none at all) stops the wheels until fresh
  samples return; the policy is not fed the stale sample (``Policy.on_stale`` is asked instead);
- a sample whose level no microphone can report (NaN, an infinity, a negative level, one above
  the microphone's ``full_scale`` or ``LEVEL_CEILING``) is stale in the same way: one warning,
  counted in ``invalid_samples``; driving resumes when valid samples return;
- a base whose feedback is too old to trust (``BaseState.stale``: bumper, cliff and wheel drop
  unseen) stops the wheels the same way, counted in ``stale_feedback_steps``;
- a cliff or wheel drop stops forward motion (the Base role refuses it) and is reported as an event;
- SIGINT, SIGTERM and SIGHUP end the run at the next step boundary, a second signal aborts at
  once (``signals.StopSignals``, installed by every run); the summary then says ``interrupted``;
- the wheels stop when the loop ends for any reason (normal end, policy done, exception, signal);
- a device that fails during a step (``DeviceError``: the Kobuki gone for good, its guardian
  dead) ends the run: the wheels are stopped, observers get the summary (``stop_reason``
  ``device failure: ...``), and ``RunFailed`` carries that summary to the caller.

Observer failures are reported once and the observer is dropped; they never stop the robot.
Every run returns the same summary shape: ``steps``, ``sim_time_s`` (the loop's time, steps x dt,
on the wall clock too: the key keeps its name because the summary is an output, ``--json``, the
log's sidecar, a recording, the API), ``wall_time_s``,
``overruns``, ``stale_steps``, ``invalid_samples``, ``stale_feedback_steps``, ``interrupted``,
``stop_reason`` (``duration``, the policy's own reason, a signal name, or what ``request_stop``
was given), extended by ``Policy.summary()``.
"""

from __future__ import annotations

import abc
import logging
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass

from robot_runtime.app.frame import Frame
from robot_runtime.app.records import Observers, RunInfo, RunObserver, StepRecord
from robot_runtime.app.signals import StopSignals
from robot_runtime.core.clock import Clock
from robot_runtime.core.errors import DeviceError
from robot_runtime.core.geometry import Pose
from robot_runtime.drivers.roles import Base, BaseState, Microphone, Sample

#: ``stop_reason`` of a run that lasted its whole duration.
DURATION = "duration"

#: No microphone's level scale reaches this: a larger level is a broken driver, not a sound.
LEVEL_CEILING = 1e9

log = logging.getLogger("robot_runtime.app.loop")


def invalid_level(level: float, full_scale: float = math.inf) -> str | None:
    """Why ``level`` cannot be a microphone's reading, or None when it can."""
    try:
        level = float(level)
    except (TypeError, ValueError):
        return f"{level!r} is not a number"
    if not math.isfinite(level):
        return f"{level!r} is not finite"
    if level < 0.0:
        return f"{level!r} is negative"
    if level > min(full_scale, LEVEL_CEILING):
        return f"{level!r} is above the microphone's full scale ({min(full_scale, LEVEL_CEILING):g})"
    return None


@dataclass(frozen=True)
class Observation:
    """What a policy sees in one step."""

    time_s: float  # since the run started, on the loop's clock
    state: BaseState
    sample: Sample | None = None  # the newest sample, fresh; None when stale or not listening


@dataclass(frozen=True)
class Decision:
    """A policy's command for one step and what it decided (the policy's fields of ``StepRecord``)."""

    speed_m_s: float = 0.0
    turn_rate_rad_s: float = 0.0
    # "forward", "turning", "reversing"...; recorded as "stopped" if the base refused the motion
    action: str = "stopped"
    filtered: float = math.nan
    gradient: int = 0
    probability: float = 0.0
    new_turn: bool = False
    pose: Pose | None = None  # the pose to record when it is not the base's own (a nest on its path)
    nest_xy_m: tuple[float, float] | None = None  # where the nest is, when the policy knows
    events: tuple[str, ...] = ()
    done: str | None = None  # end the run after this step, for this reason


class RunFailed(DeviceError):
    """A device failed during a run; the wheels were stopped and ``summary`` says how the run ended."""

    def __init__(self, summary: dict, cause: DeviceError) -> None:
        super().__init__(str(cause))
        self.summary = summary


class Policy(abc.ABC):
    """Decides each step's command from an observation; pure (no clock, no device)."""

    #: True when the policy needs the microphone: the loop reads it and applies the stale rule.
    uses_microphone = False

    @abc.abstractmethod
    def update(self, observation: Observation) -> Decision:
        """The command for this step (``observation.sample`` is fresh if the policy listens)."""

    def on_stale(self, observation: Observation) -> Decision:
        """Asked instead of ``update`` while the microphone is stale; the wheels stay stopped
        whatever it returns, but it may record its state or end the run (``done``)."""
        return Decision()

    def summary(self) -> dict:
        """What the policy adds to the run's summary."""
        return {}


class _Safety:
    """The loop's memory between steps, for events on transitions only."""

    def __init__(self) -> None:
        self.stale = False
        self.blocked = False
        self.heard = False  # a fresh sample has arrived since the run started
        self.invalid = False
        self.base_stale = False
        self.warned_invalid = self.warned_base = False  # one log warning per run for each

    def fault_events(self, invalid: str | None, base_stale: bool) -> list[str]:
        """Events (and one warning per run) for an impossible level and for stale base feedback."""
        events = []
        if invalid is not None and not self.invalid:
            events.append(f"microphone level invalid ({invalid}): wheels stopped")
            if not self.warned_invalid:
                self.warned_invalid = True
                log.warning(
                    "the microphone reported an impossible level (%s): a stale sample, the wheels "
                    "stop until valid samples return",
                    invalid,
                )
        elif invalid is None and self.invalid:
            events.append("valid microphone levels resumed")
        if base_stale and not self.base_stale:
            events.append("base feedback stale: wheels stopped")
            if not self.warned_base:
                self.warned_base = True
                log.warning(
                    "the base's feedback is too old to trust (bumper, cliff and wheel drop unseen): "
                    "the wheels stop until fresh feedback returns"
                )
        elif self.base_stale and not base_stale:
            events.append("base feedback resumed")
        self.invalid, self.base_stale = invalid is not None, base_stale
        return events

    def events(self, stale: bool, state: BaseState) -> list[str]:
        events = []
        if stale and not self.stale:
            events.append("microphone stale: wheels stopped" if self.heard else "waiting for the first sample")
        elif not stale and self.stale:
            events.append("microphone samples resumed" if self.heard else "first microphone sample")
        blocked = state.must_not_advance
        if blocked and not self.blocked:
            events.append(f"{'cliff' if state.cliff else 'wheel drop'}: forward motion refused")
        elif self.blocked and not blocked:
            events.append("cliff and wheel drop clear")
        self.stale, self.blocked = stale, blocked
        self.heard |= not stale
        return events


class ControlLoop:
    def __init__(
        self,
        policy: Policy,
        base: Base,
        clock: Clock,
        *,
        dt_s: float,
        microphone: Microphone | None = None,
        stale_sample_s: float = 0.5,
        observers: Sequence[RunObserver] = (),
        frame: Frame | None = None,
    ) -> None:
        if policy.uses_microphone and microphone is None:
            raise ValueError(f"{type(policy).__name__} listens to the microphone, but none was given")
        if not dt_s > 0:
            raise ValueError(f"the control period must be positive, got {dt_s!r}")
        self.policy = policy
        self.base = base
        self.clock = clock
        self.dt_s = dt_s
        self.microphone = microphone if policy.uses_microphone else None
        self.stale_sample_s = stale_sample_s
        self.frame = frame  # where the base's odometry sits in the world (None: it is the world's own)
        self._observers = Observers(observers)
        self._stop_reason: str | None = None
        self._interrupted = False
        self.steps = 0
        self.stale_steps = 0
        self.invalid_samples = 0
        self.stale_feedback_steps = 0

    def request_stop(self, reason: str = "requested") -> None:
        """Ask the loop to finish after the current step (safe from a signal handler or an observer)."""
        if self._stop_reason is None:
            self._stop_reason = reason

    def _stop_by_signal(self, signal_name: str) -> None:
        if not self._interrupted:  # the first signal names the stop, whatever else ended the run
            self._interrupted = True
            self._stop_reason = signal_name

    def add_observer(self, observer: RunObserver) -> None:
        """Attach one more observer (before ``run``), e.g. one that calls ``request_stop``."""
        self._observers.active.append(observer)

    def _notify(self, method: str, *args) -> None:
        self._observers.notify(method, *args)

    def run(self, duration_s: float | None = None, info: RunInfo | None = None) -> dict:
        """Run for ``duration_s`` (None: until the policy is done or a stop); returns the summary."""
        n_steps = None if duration_s is None else int(round(duration_s / self.dt_s))
        self.steps = self.stale_steps = self.invalid_samples = self.stale_feedback_steps = 0
        self._stop_reason, self._interrupted = None, False
        wall_start = time.perf_counter()
        overruns_before = self.clock.overruns
        t0 = self.clock.now()
        if info is not None:
            self._notify("on_start", info)
        safety = _Safety()
        signals = StopSignals(self._stop_by_signal)
        failure: DeviceError | None = None
        with signals:
            try:
                k = 0
                while n_steps is None or k < n_steps:
                    if self._stop_reason is not None:
                        break
                    deadline = t0 + k * self.dt_s
                    record, done = self._step(k, t0, deadline, safety, overruns_before)
                    self._notify("on_step", record)
                    self.steps = k + 1
                    if done is not None:
                        self.request_stop(done)
                        break
                    k += 1
                    self.clock.sleep_until(deadline + self.dt_s)
            except DeviceError as err:
                failure = err
                self._stop_reason = f"device failure: {err}"
            finally:
                # Whatever ended the loop, the wheels stop before anything else happens.
                signals.shutting_down = True
                self.base.stop()
        summary = {
            "steps": self.steps,
            "sim_time_s": self.steps * self.dt_s,
            "wall_time_s": time.perf_counter() - wall_start,
            "overruns": self.clock.overruns - overruns_before,
            "stale_steps": self.stale_steps,
            "invalid_samples": self.invalid_samples,
            "stale_feedback_steps": self.stale_feedback_steps,
            "interrupted": self._interrupted,
            "stop_reason": self._stop_reason or DURATION,
        }
        summary.update(self.policy.summary())
        self._notify("on_finish", summary)
        if failure is not None:
            raise RunFailed(summary, failure) from failure
        return summary

    def _step(
        self, k: int, t0: float, deadline: float, safety: _Safety, overruns_before: int
    ) -> tuple[StepRecord, str | None]:
        now = self.clock.now()
        state = self.base.state()
        sample = self.microphone.read() if self.microphone is not None else None
        old = self.microphone is not None and (sample is None or now - sample.timestamp_s > self.stale_sample_s)
        invalid = None
        if self.microphone is not None and sample is not None and not old:  # (not old: a sample arrived)
            invalid = invalid_level(sample.level, getattr(self.microphone, "full_scale", math.inf))
            self.invalid_samples += invalid is not None
        events = safety.events(old, state) + safety.fault_events(invalid, state.stale)
        # An impossible level is as good as no sample: nothing of it reaches the policy.
        stale = old or invalid is not None
        observation = Observation(now - t0, state, None if stale else sample)
        if state.stale:
            self.stale_feedback_steps += 1
        if stale or state.stale:
            self.stale_steps += stale
            # A blind base with a good sample: the policy is not asked (nothing it decides can be
            # sent, and a walk-in must not end as if the microphone had failed).
            decision = self.policy.on_stale(observation) if stale else Decision()
            self.base.stop()
            v = w = 0.0
            action = "stopped"
        else:
            decision = self.policy.update(observation)
            v, w = self.base.command(decision.speed_m_s, decision.turn_rate_rad_s)
            # The base refused the motion asked for (a cliff or wheel drop): the robot stands still.
            refused = v == w == 0.0 and (decision.speed_m_s != 0.0 or decision.turn_rate_rad_s != 0.0)
            action = "stopped" if refused else decision.action
        # Every pose is recorded in the run's one frame; the raw odometry beside it.
        odom = state.pose
        if decision.pose is not None:
            pose = decision.pose
        else:
            pose = odom if self.frame is None else self.frame.to_world(odom)
        nx, ny = decision.nest_xy_m if decision.nest_xy_m is not None else (math.nan, math.nan)
        record = StepRecord(
            step=k,
            time_s=now - t0,
            x_m=pose.x_m,
            y_m=pose.y_m,
            heading_rad=pose.heading_rad,
            odom_x_m=odom.x_m,
            odom_y_m=odom.y_m,
            odom_heading_rad=odom.heading_rad,
            utc_s=math.nan if self.clock.simulated else time.time(),
            sample=observation.sample.level if observation.sample is not None else math.nan,
            filtered=decision.filtered,
            gradient=decision.gradient,
            probability=decision.probability,
            action=action,
            new_turn=decision.new_turn,
            bumper=state.bumper,
            cliff=state.cliff,
            wheel_drop=state.wheel_drop,
            stale=stale or state.stale,
            speed_m_s=v,
            turn_rate_rad_s=w,
            nest_x_m=nx,
            nest_y_m=ny,
            lateness_s=max(0.0, now - deadline),
            overruns=self.clock.overruns - overruns_before,
            events=(*events, *decision.events),
            extra=state.extra,
        )
        return record, decision.done
