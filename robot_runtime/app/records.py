"""What the control loop reports: one ``StepRecord`` per step, a ``RunInfo`` at the start.

Observers (the CSV log, the rerun telemetry, the summary) implement ``RunObserver`` and receive
these plain records; none of them can reach back into the loop, so a slow or failing observer
cannot change what the robot does (the loop catches and reports observer errors).

``CSV_COLUMNS`` is the per-step log's header (``run --log``); docs/outputs.md describes each column.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Iterable
from dataclasses import dataclass, field

log = logging.getLogger(__name__)

#: Columns of the per-step CSV log, in order (``StepRecord`` attribute names). Flags are 0/1,
#: ``events`` is the step's events joined by "; " (empty when none), NaN is written as "nan".
CSV_COLUMNS = (
    "time_s",
    "utc_s",
    "x_m",
    "y_m",
    "heading_rad",
    "odom_x_m",
    "odom_y_m",
    "odom_heading_rad",
    "nest_x_m",
    "nest_y_m",
    "sample",
    "filtered",
    "gradient",
    "probability",
    "action",
    "new_turn",
    "speed_m_s",
    "turn_rate_rad_s",
    "bumper",
    "cliff",
    "wheel_drop",
    "stale",
    "lateness_s",
    "overruns",
    "events",
)


@dataclass(frozen=True)
class RunInfo:
    robot_name: str
    role: str  # "explorer" or "nest"
    dt_s: float
    threshold_level: float
    work_area_radius_m: float  # d_c (from the config, or the sound model's inverse of A_th)
    nest_x_m: float = math.nan  # nest start in the robot's frame, when known
    nest_y_m: float = math.nan
    backends: dict = field(default_factory=dict)  # role -> backend name
    config_source: str | None = None
    seed: int = 0
    clock: str = "sim"  # "sim" or "wall": lateness means something only on the wall clock
    max_turn_probability: float = math.nan  # P_b M, the largest chemotaxis turn probability
    config: dict = field(default_factory=dict)  # the fully resolved configuration (plain data)
    frame: dict = field(default_factory=dict)  # the declared frame of every pose (``Frame.describe``)


@dataclass(frozen=True)
class StepRecord:
    step: int
    time_s: float
    x_m: float
    y_m: float
    heading_rad: float
    sample: float  # NaN when no fresh sample this step
    filtered: float  # NaN before the first block completes
    gradient: int
    probability: float
    action: str  # "forward", "turning" or "stopped"
    new_turn: bool = False
    bumper: bool = False
    cliff: bool = False
    wheel_drop: bool = False
    stale: bool = False
    speed_m_s: float = 0.0
    turn_rate_rad_s: float = 0.0
    nest_x_m: float = math.nan
    nest_y_m: float = math.nan
    lateness_s: float = 0.0  # how late this step started against its deadline
    overruns: int = 0  # total so far
    events: tuple[str, ...] = ()  # text events of this step (bumper, safety stops, resumes)
    odom_x_m: float = math.nan  # the base's raw odometry (x_m, y_m, heading_rad are in the run's frame)
    odom_y_m: float = math.nan
    odom_heading_rad: float = math.nan
    utc_s: float = math.nan  # wall clock: the step's absolute time (s since 1970, UTC); nan on the sim clock
    extra: dict = field(default_factory=dict)  # backend telemetry (battery, link statistics)


class RunObserver:
    """Receives the run as it happens. All methods are optional."""

    def on_start(self, info: RunInfo) -> None:
        pass

    def on_step(self, record: StepRecord) -> None:
        pass

    def on_finish(self, summary: dict) -> None:
        pass

    def close(self) -> None:
        pass


class Observers:
    """Fan-out to several observers; one that raises is reported once and switched off.

    Shared by every loop (explorer, nest) so no observer can ever stop a robot.
    """

    def __init__(self, observers: Iterable[RunObserver] = ()) -> None:
        self.active = list(observers)

    def notify(self, method: str, *args) -> None:
        for obs in list(self.active):
            try:
                getattr(obs, method)(*args)
            except Exception as err:  # an observer must never stop the robot
                log.warning(
                    "%s failed in %s (%s); it is switched off for the rest of the run", type(obs).__name__, method, err
                )
                self.active.remove(obs)

    def close(self) -> None:
        for obs in self.active:
            try:
                obs.close()
            except Exception as err:
                log.warning("%s failed to close (%s)", type(obs).__name__, err)
