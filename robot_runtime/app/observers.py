"""Built-in run observers: the per-step CSV log and the end-of-run statistics.

``CsvLog`` writes one row per control step with the columns of ``records.CSV_COLUMNS`` (floats
written with full precision so other tools can compare them exactly, flags as 0/1) and a sidecar
``NAME.meta.json`` with the run's provenance, its settings and, at the end, its summary, so
``pandas.read_csv(NAME)`` reads the table as it is; it counts the rows the file really holds and
says what a write error cost (``loss()``). ``RunStats`` measures what the summary prints: share
of time inside d_c, mean and maximum distance from the nest.
"""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path

from robot_runtime.app.records import CSV_COLUMNS, RunInfo, RunObserver, StepRecord
from robot_runtime.core import provenance
from robot_runtime.core.errors import ConfigError

#: Units and meaning of the log's columns, written into the sidecar.
CSV_UNITS = {
    "time_s": "s since the run started (loop clock)",
    "utc_s": "wall clock: the step's absolute time, s since 1970-01-01 UTC (nan on the simulated clock)",
    "x_m": "m, in the run's frame (meta 'frame': the world frame when known, else odometry)",
    "y_m": "m",
    "heading_rad": "rad, in the run's frame",
    "odom_x_m": "m, the base's raw odometry (zero where it was switched on; the world's own on a simulated base)",
    "odom_y_m": "m",
    "odom_heading_rad": "rad",
    "nest_x_m": "m, the nest's position when known (simulated world, nest robot), else nan",
    "nest_y_m": "m",
    "sample": "microphone level (nan when stale)",
    "filtered": "block mean (nan before the first)",
    "gradient": "-1, 0 or 1",
    "probability": "turn probability of this step",
    "action": "forward, turning, stopped",
    "new_turn": "0/1, a turn started",
    "speed_m_s": "m/s commanded (after the base's limits)",
    "turn_rate_rad_s": "rad/s commanded",
    "bumper": "0/1",
    "cliff": "0/1",
    "wheel_drop": "0/1",
    "stale": "0/1, microphone stale: wheels stopped",
    "lateness_s": "s the step started after its deadline (wall clock; nan on the simulated clock, which is never late)",
    "overruns": "late steps so far",
    "events": "'; '-joined events",
}


class CsvLog(RunObserver):
    """The per-step CSV log. ``rows`` is what the file holds, never what was merely attempted.

    Rows are written in chunks of ``chunk_rows`` (10 s at 40 Hz) straight to the file, without a
    hidden buffer in between. A write error (a full disk, a device such as ``/dev/full``, a
    removed USB stick) stops the log: the file is cut back to its last complete chunk, so it never
    ends in half a row, and ``failure`` says what happened; the run itself goes on (an observer
    never stops a robot) and the command reports the loss. A path that cannot take even the
    header is refused at construction, before the run starts.
    """

    def __init__(self, path: str | Path, *, chunk_rows: int = 400) -> None:
        self.path = Path(path)
        self.chunk_rows = max(1, int(chunk_rows))
        self.rows = 0  # complete rows in the file
        self.attempted = 0  # rows the run produced
        self.failure: str | None = None
        self._pending = io.StringIO()
        self._writer = csv.writer(self._pending)
        self._good = 0  # bytes of the file known to be complete rows
        # Collected now, before the loop's clock starts: it runs git, which a step must not wait for.
        self._provenance = provenance.collect()
        self._meta: dict = {"columns": CSV_UNITS}
        self._wall = True
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._file = open(self.path, "wb", buffering=0)  # noqa: SIM115 - closed in close()
            self._writer.writerow(CSV_COLUMNS)
            self._write_pending()
        except OSError as err:
            raise ConfigError(f"cannot write the log file {self.path}: {err.strerror or err}", key="--log") from None

    def on_start(self, info: RunInfo) -> None:
        self._wall = info.clock == "wall"
        self._provenance.update(seed=info.seed, config=provenance.json_safe(info.config))
        self._meta["run"] = {
            "robot_name": info.robot_name,
            "role": info.role,
            "dt_s": info.dt_s,
            "clock": info.clock,
            "threshold_level": info.threshold_level,
            "work_area_radius_m": info.work_area_radius_m,
            "backends": info.backends,
            "config_source": info.config_source,
        }
        self._meta["frame"] = info.frame
        provenance.write_sidecar(self.path, self._provenance, **self._meta)

    def on_step(self, record: StepRecord) -> None:
        self.attempted += 1
        if self.failure is not None:
            return
        r = record
        self._writer.writerow(
            [
                repr(r.time_s),
                repr(r.utc_s) if self._wall else "nan",
                repr(r.x_m),
                repr(r.y_m),
                repr(r.heading_rad),
                repr(r.odom_x_m),
                repr(r.odom_y_m),
                repr(r.odom_heading_rad),
                repr(r.nest_x_m),
                repr(r.nest_y_m),
                repr(r.sample),
                repr(r.filtered),
                r.gradient,
                repr(r.probability),
                r.action,
                int(r.new_turn),
                repr(r.speed_m_s),
                repr(r.turn_rate_rad_s),
                int(r.bumper),
                int(r.cliff),
                int(r.wheel_drop),
                int(r.stale),
                repr(r.lateness_s) if self._wall else "nan",
                r.overruns,
                "; ".join(r.events),
            ]
        )
        if self.attempted - self.rows >= self.chunk_rows:
            self._flush()

    def _write_pending(self) -> None:
        data = memoryview(self._pending.getvalue().encode("utf-8"))
        self._pending.seek(0)
        self._pending.truncate()
        while data:
            n = self._file.write(data)
            data = data[n:]
        self._good = self._file.tell() if self._file.seekable() else self._good

    def _flush(self) -> None:
        chunk = self.attempted - self.rows
        try:
            self._write_pending()
        except OSError as err:
            self._fail(err)
            return
        self.rows += chunk

    def _fail(self, err: OSError) -> None:
        self.failure = err.strerror or str(err)
        try:  # what was written of the failed chunk is an incomplete tail: cut it off
            if self._file.seekable():
                self._file.truncate(self._good)
        except OSError:
            pass
        try:
            self._file.close()
        except OSError:
            pass

    def loss(self) -> str | None:
        """One line on what the log is missing, or ``None`` when it holds every row."""
        if self.failure is None and self.rows == self.attempted:
            return None
        return (
            f"log {self.path}: only {self.rows} of {self.attempted} rows were written "
            f"({self.failure or 'not closed'}); the file holds the first {self.rows}"
        )

    def on_finish(self, summary: dict) -> None:
        if self.failure is None and self.attempted > self.rows:
            self._flush()  # the sidecar counts the rows the file holds
        self._meta["rows"] = self.rows
        self._meta["summary"] = {k: v for k, v in summary.items() if isinstance(v, bool | int | float | str)}
        provenance.write_sidecar(self.path, self._provenance, **self._meta)

    def close(self) -> None:
        if self._file.closed:
            return
        if self.failure is None and self.attempted > self.rows:
            self._flush()
        if self.failure is None:
            try:
                self._file.close()
            except OSError as err:  # some file systems (NFS) report a failed write only here
                self.failure = err.strerror or str(err)


#: What a summary says instead of a distance when the nest's position in the run's frame is unknown.
UNKNOWN = "unknown"


class RunStats(RunObserver):
    """Distances from the nest over the run, from the logged (world-frame) pose, when the nest's
    position is known; otherwise the distances are ``"unknown"`` and ``distance_note`` says why."""

    def __init__(self) -> None:
        self.work_area_radius_m = math.nan
        self.frame: dict = {}
        self.n = 0
        self.inside = 0
        self.steps_within_dc_plus_4 = 0
        self.sum_d = 0.0
        self.max_d = 0.0
        self.bumps = 0
        self.stale_events = 0

    def on_start(self, info: RunInfo) -> None:
        self.work_area_radius_m = info.work_area_radius_m
        self.frame = info.frame

    def on_step(self, r: StepRecord) -> None:
        if r.bumper:
            self.bumps += 1
        if math.isnan(r.nest_x_m):
            return
        d = math.hypot(r.x_m - r.nest_x_m, r.y_m - r.nest_y_m)
        self.n += 1
        self.inside += d < self.work_area_radius_m
        self.steps_within_dc_plus_4 += d < self.work_area_radius_m + 4.0
        self.sum_d += d
        self.max_d = max(self.max_d, d)

    def summary(self) -> dict:
        frame = {"frame": self.frame["name"]} if self.frame else {}
        if not self.n:
            unknown = {
                key: UNKNOWN
                for key in ("share_inside_dc", "share_within_dc_plus_4", "mean_distance_m", "max_distance_m")
            }
            note = self.frame.get("note", "the nest's position was never known in this run's frame")
            return {**frame, **unknown, "distance_note": note, "bumps": self.bumps}
        return {
            **frame,
            "share_inside_dc": self.inside / self.n,
            "share_within_dc_plus_4": self.steps_within_dc_plus_4 / self.n,
            "mean_distance_m": self.sum_d / self.n,
            "max_distance_m": self.max_d,
            "bumps": self.bumps,
        }
