"""The control loop's safety rules, signals and robustness, on simulated devices and clocks."""

from __future__ import annotations

import math
import os
import signal
import time

import numpy as np
import pytest

from robot_runtime.app import config
from robot_runtime.app.explorer import ExplorerPolicy, run_explorer
from robot_runtime.app.loop import ControlLoop, Decision, Policy, RunFailed
from robot_runtime.app.records import RunInfo, RunObserver
from robot_runtime.app.signals import STOP_SIGNALS, SignalAbort
from robot_runtime.core.clock import SimClock, WallClock
from robot_runtime.core.errors import DeviceIOError
from robot_runtime.drivers.roles import Base, BaseState, Microphone, Pose, Sample
from robot_runtime.model.controller import ChemotaxisController


class Recorder(RunObserver):
    def __init__(self):
        self.records = []

    def on_step(self, record):
        self.records.append(record)


def sim_config(*overrides):
    return config.from_mapping(config.apply_overrides({}, list(overrides)))


def test_stale_microphone_stops_wheels_and_resumes():
    cfg = sim_config("backends.microphone={backend: sim, dropouts: [[10.0, 2.0]]}", "run.duration_s=20")
    rec = Recorder()
    summary = run_explorer(cfg, [rec])
    by_time = {round(r.time_s, 3): r for r in rec.records}
    # The last sample arrived just before 10 s; after 0.5 s without samples the wheels stop.
    assert not by_time[10.45].stale and by_time[10.45].action != "stopped"
    assert by_time[10.525].stale and by_time[10.525].action == "stopped"
    assert by_time[10.525].speed_m_s == 0 and by_time[10.525].turn_rate_rad_s == 0
    assert by_time[12.0].stale is False and by_time[12.0].action != "stopped"
    events = [e for r in rec.records for e in r.events]
    assert "microphone stale: wheels stopped" in events and "microphone samples resumed" in events
    assert summary["stale_steps"] == pytest.approx(60, abs=2)


class FailingObserver(RunObserver):
    def on_step(self, record):
        raise RuntimeError("viewer went away")


def test_failing_observer_never_stops_the_robot(caplog):
    cfg = sim_config("run.duration_s=5")
    rec = Recorder()
    summary = run_explorer(cfg, [FailingObserver(), rec])
    assert summary["steps"] == 200 and len(rec.records) == 200
    assert sum("switched off" in m for m in caplog.messages) == 1


class ScriptedBase(Base):
    """A base whose k-th ``state()`` call (1-based) can fail, signal the process or hang."""

    def __init__(self, fail_at=None, cliff_from=None, signals_at=None, hang_after_signals=False):
        super().__init__()
        self.sent = []
        self.k = 0
        self.fail_at = fail_at
        self.cliff_from = cliff_from
        self.signals_at = signals_at or {}  # call number -> signals sent to this process
        self.hang_after_signals = hang_after_signals

    def _send_velocity(self, v, w):
        self.sent.append((v, w))

    def _read_state(self):
        self.k += 1
        if self.fail_at is not None and self.k == self.fail_at:
            raise OSError("cable pulled")
        for signum in self.signals_at.get(self.k, ()):
            os.kill(os.getpid(), signum)
        if self.k in self.signals_at and self.hang_after_signals:
            while True:  # a device call that never returns
                time.sleep(0.01)
        cliff = self.cliff_from is not None and self.k >= self.cliff_from
        return BaseState(Pose(), cliff=cliff)


class SteadyMic(Microphone):
    def __init__(self, clock):
        super().__init__()
        self.clock = clock

    def _read(self):
        return Sample(100.0, self.clock.now())


def make_loop(base, clock=None, observers=()):
    clock = clock or SimClock()
    params = sim_config().controller_params()
    policy = ExplorerPolicy(ChemotaxisController(params, 1, np.random.default_rng(0)))
    return ControlLoop(
        policy, base, clock, dt_s=0.025, microphone=SteadyMic(clock), stale_sample_s=0.5, observers=observers
    )


INFO = RunInfo("t", "explorer", 0.025, 100.0, 10.0)


def test_exception_in_a_device_still_stops_the_wheels():
    base = ScriptedBase(fail_at=50)
    loop = make_loop(base)
    with pytest.raises(OSError, match="cable pulled"):
        loop.run(10, INFO)
    assert base.sent[-1] == (0.0, 0.0) and any(v > 0 for v, _ in base.sent)


class VanishingBase(ScriptedBase):
    def _read_state(self):
        if self.k + 1 == self.fail_at:
            self.k += 1
            raise DeviceIOError("the base vanished")
        return super()._read_state()


def test_a_device_failure_ends_the_run_with_its_summary():
    """A driver's own failure (the Kobuki gone for good, its guardian dead) is a DeviceError: the
    wheels stop, observers get the summary, and RunFailed carries it to the command."""

    class Finish(RunObserver):
        summary = None

        def on_finish(self, summary):
            self.summary = summary

    base, finish = VanishingBase(fail_at=50), Finish()
    loop = make_loop(base, observers=[finish])
    with pytest.raises(RunFailed, match="the base vanished") as failed:
        loop.run(10, INFO)
    summary = failed.value.summary
    assert summary["stop_reason"] == "device failure: the base vanished" and summary["steps"] == 49
    assert finish.summary is summary and not summary["interrupted"]
    assert isinstance(failed.value.__cause__, DeviceIOError)
    assert base.sent[-1] == (0.0, 0.0) and any(v > 0 for v, _ in base.sent)


def test_cliff_refuses_forward_motion():
    base = ScriptedBase(cliff_from=30)
    rec = Recorder()
    loop = make_loop(base, observers=[rec])
    loop.run(5, INFO)
    after = [r for r in rec.records if r.step >= 30]
    assert all(r.speed_m_s == 0 for r in after)
    assert all(v == 0 for v, _ in base.sent[30:])
    assert "cliff: forward motion refused" in rec.records[29].events
    assert any(v > 0 for v, _ in base.sent[:29])


def test_stop_request_ends_at_step_boundary():
    base = ScriptedBase()

    class StopAt(RunObserver):
        def on_step(self, r):
            if r.step == 99:
                loop.request_stop()

    loop = make_loop(base, observers=[StopAt()])
    summary = loop.run(60, INFO)
    assert summary["steps"] == 100 and summary["stop_reason"] == "requested"
    assert not summary["interrupted"]  # asked by the program, not by a signal
    assert base.sent[-1] == (0.0, 0.0)


def _handlers():
    return {s: signal.getsignal(s) for s in STOP_SIGNALS}


@pytest.mark.parametrize("signum", STOP_SIGNALS, ids=lambda s: signal.Signals(s).name)
def test_a_stop_signal_ends_the_run_at_the_step_boundary(signum):
    before = _handlers()
    base = ScriptedBase(signals_at={50: [signum]})
    rec = Recorder()
    summary = make_loop(base, observers=[rec]).run(60, INFO)
    # The step during which the signal came is finished and recorded, then the wheels stop.
    assert summary["steps"] == 50 and len(rec.records) == 50
    assert summary["interrupted"] and summary["stop_reason"] == signal.Signals(signum).name
    assert any(v > 0 for v, _ in base.sent) and base.sent[-1] == (0.0, 0.0)
    assert _handlers() == before  # the loop put back the handlers it found


def test_a_second_signal_aborts_a_step_stuck_in_a_device_call():
    before = _handlers()
    base = ScriptedBase(signals_at={30: [signal.SIGTERM, signal.SIGHUP]}, hang_after_signals=True)
    with pytest.raises(SignalAbort, match="second stop signal SIGHUP"):
        make_loop(base).run(60, INFO)
    assert any(v > 0 for v, _ in base.sent) and base.sent[-1] == (0.0, 0.0)
    assert _handlers() == before


class Listener(Policy):
    """Drives forward while it hears; remembers what it was given."""

    uses_microphone = True

    def __init__(self, done_at_s=None):
        self.fed = []
        self.stale_calls = 0
        self.done_at_s = done_at_s

    def update(self, obs):
        self.fed.append(obs)
        done = "far enough" if self.done_at_s is not None and obs.time_s >= self.done_at_s else None
        return Decision(speed_m_s=0.2, action="forward", done=done)

    def on_stale(self, obs):
        assert obs.sample is None
        self.stale_calls += 1
        return Decision(speed_m_s=0.5)  # ignored: the wheels stay stopped while stale


class FrozenMic(Microphone):
    """Delivers samples until ``freeze_s``, then keeps returning the last one (a dead stream)."""

    def __init__(self, clock, freeze_s):
        super().__init__()
        self.clock, self.freeze_s, self.last = clock, freeze_s, None

    def _read(self):
        if self.clock.now() < self.freeze_s:
            self.last = Sample(50.0, self.clock.now())
        return self.last


def test_a_stale_sample_never_reaches_the_policy():
    clock = SimClock()
    policy = Listener()
    base = ScriptedBase()
    rec = Recorder()
    loop = ControlLoop(
        policy, base, clock, dt_s=0.025, microphone=FrozenMic(clock, 1.0), stale_sample_s=0.5, observers=[rec]
    )
    summary = loop.run(3.0, INFO)
    assert all(clock_age <= 0.5 for clock_age in (o.time_s - o.sample.timestamp_s for o in policy.fed))
    assert policy.stale_calls == summary["stale_steps"] > 0
    stale = [r for r in rec.records if r.stale]
    assert stale and all(r.speed_m_s == 0 and r.action == "stopped" and math.isnan(r.sample) for r in stale)
    assert len(policy.fed) + policy.stale_calls == summary["steps"] == 120


def test_policy_done_ends_the_run_after_that_step():
    clock = SimClock()
    base = ScriptedBase()
    loop = ControlLoop(Listener(done_at_s=1.0), base, clock, dt_s=0.025, microphone=SteadyMic(clock))
    summary = loop.run(None)  # no duration: until the policy is done
    assert summary["stop_reason"] == "far enough" and summary["steps"] == 41
    assert not summary["interrupted"] and base.sent[-1] == (0.0, 0.0)
    assert clock.now() == pytest.approx(1.0)  # no sleep after the last step


def test_a_policy_that_does_not_listen_runs_without_a_microphone():
    class Still(Policy):
        def update(self, obs):
            assert obs.sample is None
            return Decision(turn_rate_rad_s=0.3, action="turning")

    base = ScriptedBase()
    summary = ControlLoop(Still(), base, SimClock(), dt_s=0.025).run(1.0)
    assert summary["steps"] == 40 and summary["stale_steps"] == 0
    assert base.sent[:-1] == [(0.0, 0.3)] * 40
    with pytest.raises(ValueError, match="listens to the microphone"):
        ControlLoop(Listener(), base, SimClock(), dt_s=0.025)


def test_wall_clock_is_drift_free_and_counts_overruns(monkeypatch):
    """Deadlines are absolute: a late step does not push the later ones back, and only a deadline
    missed by more than the tolerance counts. On a fake timeline, so a busy machine cannot decide it."""
    from robot_runtime.core import clock as clock_mod

    now = [100.0]
    sleeps = []

    def fake_sleep(s):
        sleeps.append(s)
        now[0] += s + 0.0001  # every wake-up a little late, as a real one is

    monkeypatch.setattr(clock_mod.time, "monotonic", lambda: now[0])
    monkeypatch.setattr(clock_mod.time, "sleep", fake_sleep)
    clock = WallClock()
    start = clock.now()
    for k in range(1, 21):
        if k == 5:
            now[0] += 0.003  # work that overran its step a little: within the tolerance
        clock.sleep_until(start + k * 0.01)
        assert clock.now() >= start + k * 0.01  # never early
    assert clock.now() - start == pytest.approx(0.2, abs=0.001)  # no drift from the late step
    assert clock.overruns == 0
    clock.sleep_until(clock.now() - 0.1)  # a deadline long past: counted, no sleep
    assert clock.overruns == 1 and clock.worst_lateness_s >= 0.1
    assert all(s <= 0.05 for s in sleeps)  # short slices: a signal handler that raises is seen promptly


def test_wall_clock_sleeps_in_real_time():
    clock = WallClock()
    clock.sleep_until(clock.now() + 0.05)
    assert clock.now() >= 0.05  # never early; how late depends on the machine


def test_sim_clock_jumps():
    clock = SimClock()
    clock.sleep_until(3600.0)
    assert clock.now() == 3600.0
    clock.sleep_until(10.0)  # never goes backwards
    assert clock.now() == 3600.0


def test_closed_base_refuses_commands_but_stop_is_safe():
    base = ScriptedBase()
    with base:
        base.command(0.3, 0.0)
    assert base.closed and base.sent[-1] == (0.0, 0.0)
    base.stop()  # no error on a closed base
    with pytest.raises(Exception, match="closed"):
        base.command(0.1, 0.0)


def test_base_clamps_and_rejects_non_finite():
    base = ScriptedBase()
    assert base.command(5.0, -9.0) == (base.limits.max_speed_m_s, -base.limits.max_turn_rate_rad_s)
    assert base.command(math.nan, 1.0) == (0.0, 0.0)


# -- impossible microphone levels and stale base feedback (issue 24, safety) ------------------


class Forward(Policy):
    """Drives straight on whatever it hears; counts the samples it was fed."""

    uses_microphone = True

    def __init__(self):
        self.fed = []

    def update(self, observation):
        self.fed.append(observation.sample.level)
        return Decision(speed_m_s=0.3, action="forward")


class FaultyMic(Microphone):
    """Reports ``bad`` for the loop-clock interval [start, end), 100.0 otherwise."""

    def __init__(self, clock, bad, start, end, full_scale=math.inf):
        super().__init__()
        self.clock, self.bad, self.start, self.end = clock, bad, start, end
        self.full_scale = full_scale

    def _read(self):
        now = self.clock.now()
        return Sample(self.bad if self.start <= now < self.end else 100.0, now)


class StillBase(Base):
    def __init__(self, stale_steps=()):
        super().__init__()
        self.sent, self.k, self.stale_steps = [], 0, set(stale_steps)

    def _send_velocity(self, v, w):
        self.sent.append((v, w))

    def _read_state(self):
        self.k += 1
        return BaseState(Pose(), stale=self.k in self.stale_steps)


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf, -1.0, 1e12, 5000.0])
def test_an_impossible_microphone_level_is_a_stale_sample(bad, caplog):
    clock = SimClock()
    policy, rec = Forward(), Recorder()
    mic = FaultyMic(clock, bad, 1.0, 2.0, full_scale=1000.0)
    loop = ControlLoop(policy, StillBase(), clock, dt_s=0.025, microphone=mic, observers=[rec])
    with caplog.at_level("WARNING", logger="robot_runtime.app.loop"):
        summary = loop.run(3.0, INFO)
    during = [r for r in rec.records if 1.0 <= r.time_s < 2.0]
    assert during and all(r.stale and r.speed_m_s == 0 and r.action == "stopped" for r in during)
    after = [r for r in rec.records if r.time_s >= 2.0]
    assert all(not r.stale and r.speed_m_s == 0.3 for r in after)  # driving resumes on valid samples
    assert all(level == 100.0 for level in policy.fed)  # nothing impossible reached the policy
    assert summary["invalid_samples"] == len(during) == 40
    events = [e for r in rec.records for e in r.events]
    assert sum(e.startswith("microphone level invalid") for e in events) == 1
    assert "valid microphone levels resumed" in events
    assert sum("impossible level" in m for m in caplog.messages) == 1


def test_stale_base_feedback_stops_the_wheels_and_is_counted(caplog):
    clock = SimClock()
    base, rec = StillBase(stale_steps=range(11, 31)), Recorder()
    loop = ControlLoop(Forward(), base, clock, dt_s=0.025, microphone=SteadyMic(clock), observers=[rec])
    with caplog.at_level("WARNING", logger="robot_runtime.app.loop"):
        summary = loop.run(2.0, INFO)
    stale = rec.records[10:30]
    assert all(r.stale and r.speed_m_s == 0 for r in stale)
    assert all(not r.stale and r.speed_m_s == 0.3 for r in rec.records[30:])
    assert summary["stale_feedback_steps"] == 20
    events = [e for r in rec.records for e in r.events]
    assert events.count("base feedback stale: wheels stopped") == 1 and "base feedback resumed" in events
    assert sum("too old to trust" in m for m in caplog.messages) == 1
