"""Running a trial series on one robot: one explorer run per trial, a manifest kept as it goes.

``open_series`` finds or starts a robot's series in ``OUT/ROBOT/`` (``plan.json``, ``manifest.csv``
with its provenance sidecar, one step log per trial attempt): a folder whose plan or configuration
differs is refused (``ConfigError``) before anything runs, so a series is only ever continued by
the command that started it. ``run_series`` runs the pending trials in plan order through the one
explorer loop (``app.explorer.run_explorer``: the loop's safety rules, its stop signals), asking
``before`` first (the operator's prompt lives in the command line). A finished trial is never run
again and no log is overwritten: a trial that was stopped or failed gets a new attempt file.
The manifest is rewritten (atomically) when a trial starts and when it ends, so a series killed at
any moment still lists every finished trial; an attempt still ``running`` in it was cut off.

The series timeline (``timeline_start_s``) is where each trial starts on the clock a tracker or a
nest's log is joined on: the UTC time on the wall clock; on the simulated clock, a simulated
timeline from the series' creation (each trial one duration plus ``SIM_GAP_S`` after the last).
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from robot_runtime.app import trial_plan as tp
from robot_runtime.app.config import RuntimeConfig
from robot_runtime.app.explorer import run_explorer
from robot_runtime.app.loop import DURATION, RunFailed
from robot_runtime.app.observers import CsvLog
from robot_runtime.app.records import RunObserver
from robot_runtime.core import provenance
from robot_runtime.core.clock import Clock
from robot_runtime.core.errors import ConfigError
from robot_runtime.core.schema import to_dict

PLAN_FILE, MANIFEST_FILE = "plan.json", "manifest.csv"
#: Simulated time between two trials on the simulated clock's timeline (the operator resetting the robot).
SIM_GAP_S = 60.0


@dataclass
class Series:
    folder: Path  # OUT/ROBOT
    plan: tp.Plan
    config: dict  # the robot's resolved configuration (before any condition)
    rows: list[dict] = field(default_factory=list)
    created_utc_s: float = 0.0
    provenance: dict = field(default_factory=dict)
    work_area_radius_m: float | None = None  # d_c of the robot's configuration (also from A_th)

    @property
    def manifest_path(self) -> Path:
        return self.folder / MANIFEST_FILE

    def pending(self) -> list[tp.Trial]:
        done = tp.finished(self.rows)
        return [t for t in self.plan.trials if t.index not in done]

    def log_path(self, trial: tp.Trial) -> tuple[int, Path]:
        """The next attempt's number and its log file, never one that exists."""
        n = tp.attempts(self.rows, trial.index) + 1
        while True:
            path = self.folder / (f"{trial.name}.csv" if n == 1 else f"{trial.name}-a{n}.csv")
            if not path.exists():
                return n, path
            n += 1

    def write_manifest(self) -> None:
        self.folder.mkdir(parents=True, exist_ok=True)
        plan_path = self.folder / PLAN_FILE
        if not plan_path.exists():
            doc = {
                **self.plan.to_dict(),
                "config": self.config,
                "work_area_radius_m": self.work_area_radius_m,
                "created_utc_s": self.created_utc_s,
                "provenance": self.provenance,
            }
            _atomic(plan_path, json.dumps(provenance.json_safe(doc), indent=1) + "\n")
        _atomic(self.manifest_path, tp.manifest_text(self.rows))
        provenance.write_sidecar(
            self.manifest_path,
            self.provenance,
            description="one row per trial attempt",
            columns=MANIFEST_UNITS,
            rows=len(self.rows),
        )


MANIFEST_UNITS = {
    "trial": "1-based index in run order",
    "condition": "the condition's name (plan.json: its keys)",
    "rep": "repetition of the condition",
    "seed": "the trial's run.seed",
    "attempt": "1, 2... (a re-run of a stopped or failed trial)",
    "log": "the attempt's step log (this folder)",
    "start_utc": "ISO 8601 UTC",
    "end_utc": "ISO 8601 UTC (empty while running)",
    "timeline_start_s": "the trial's start on the series timeline: UTC s since 1970 on the wall clock, "
    "a simulated timeline on the simulated clock",
    "status": "running (cut off), done, stopped, fault",
    "stop_reason": "the loop's stop reason",
    "steps": "control steps",
}


def _atomic(path: Path, text: str) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text, encoding="utf-8")
    os.replace(tmp, path)


def open_series(out_dir: str | Path, plan: tp.Plan, config: RuntimeConfig, prov: dict) -> Series:
    """The robot's series in ``out_dir``: continued when the folder holds the same one, refused when
    it holds another (the keys that differ are named)."""
    folder = Path(out_dir) / plan.robot
    resolved = provenance.json_safe(to_dict(config))
    plan_path = folder / PLAN_FILE
    if not plan_path.exists():
        return Series(folder, plan, resolved, [], time.time(), prov, config.work_area_radius_m)
    try:
        old = json.loads(plan_path.read_text(encoding="utf-8"))
        rows = (
            tp.parse_manifest((folder / MANIFEST_FILE).read_text(encoding="utf-8"))
            if (folder / MANIFEST_FILE).exists()
            else []
        )
    except (OSError, ValueError, KeyError) as err:
        raise ConfigError(f"{folder} holds a trial series that cannot be read ({err}): give another --out") from None
    new_doc = provenance.json_safe(plan.to_dict())
    diff = tp.differences(tp.identity(old, old.get("config", {})), tp.identity(new_doc, resolved))
    if diff:
        raise ConfigError(
            f"{folder} holds a trial series of another plan or configuration (differs in "
            f"{', '.join(diff[:4])}{' ...' if len(diff) > 4 else ''}): give another --out"
        )
    return Series(
        folder,
        plan,
        old.get("config", resolved),
        rows,
        float(old.get("created_utc_s", 0.0)),
        old.get("provenance", prov),
        old.get("work_area_radius_m"),
    )


def timeline_start(series: Series, trial: tp.Trial, wall: bool) -> float:
    if wall:
        return time.time()
    return series.created_utc_s + (trial.index - 1) * (series.plan.duration_s + SIM_GAP_S)


def run_series(
    series: Series,
    configs: dict[int, RuntimeConfig],
    before: Callable[[tp.Trial, int], bool],
    observers_for: Callable[[tp.Trial], Sequence[RunObserver]] = lambda trial: (),
    clock_for: Callable[[], Clock] | None = None,
) -> str:
    """Run the pending trials; returns how the series ended: ``complete``, ``stopped`` (the operator
    declined, or a stop signal ended a trial: the wheels were stopped) or ``fault`` (a device failed,
    or a trial's log misses data). ``before(trial, position)`` returns False to stop before the trial."""
    pending = series.pending()
    for position, trial in enumerate(pending, start=1):
        if not before(trial, position):
            return tp.STOPPED
        cfg = configs[trial.index]
        attempt, path = series.log_path(trial)
        log = CsvLog(path)
        row = {
            "trial": trial.index,
            "condition": trial.condition,
            "rep": trial.rep,
            "seed": trial.seed,
            "attempt": attempt,
            "log": path.name,
            "start_utc": provenance.now_utc(),
            "timeline_start_s": repr(timeline_start(series, trial, cfg.run.clock == "wall")),
            "status": tp.RUNNING,
            "stop_reason": "",
            "steps": 0,
        }
        series.rows.append(row)
        series.write_manifest()
        failure: RunFailed | None = None
        try:
            summary = run_explorer(cfg, [log, *observers_for(trial)], clock_for() if clock_for else None)
        except RunFailed as err:
            failure, summary = err, err.summary
        except BaseException as err:
            # The robot could not be opened, or a second stop signal aborted at once: the attempt is
            # recorded as what it was before the error goes on to the command.
            log.close()
            aborted = isinstance(err, KeyboardInterrupt)
            row.update(
                end_utc=provenance.now_utc(),
                status=tp.STOPPED if aborted else tp.FAULT,
                stop_reason=str(err) or type(err).__name__,
            )
            series.write_manifest()
            raise
        finally:
            log.close()
        row.update(
            end_utc=provenance.now_utc(), stop_reason=summary.get("stop_reason", ""), steps=summary.get("steps", 0)
        )
        if failure is not None or log.loss():
            row["status"] = tp.FAULT
            if log.loss():
                row["stop_reason"] = f"{row['stop_reason']}; {log.loss()}"
        elif summary.get("stop_reason") == DURATION:
            row["status"] = tp.DONE
        else:
            row["status"] = tp.STOPPED
        series.write_manifest()
        if row["status"] != tp.DONE:
            return str(row["status"])
    return "complete"
