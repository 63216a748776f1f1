"""The entity layout: what one robot's run looks like in rerun, and the path-trail bookkeeping.

Entity layout (``NAME`` is the robot name; several runtimes can share one recording id):

    robots/NAME/pose                 Points2D, label = action        (every step)
    robots/NAME/heading              Arrows2D from the pose           (every step)
    robots/NAME/trail/K              LineStrips2D, segments of the path travelled
    robots/NAME/nest                 Points2D, the nest as this robot knows it (when it changes)
    robots/NAME/work_area/inner      Ellipses2D, radius d_c around the nest
    robots/NAME/work_area/outer      Ellipses2D, radius d_c + 4 m
    robots/NAME/level/{sample,filtered,threshold}   Scalars          (every step)
    robots/NAME/gradient, probability, action       Scalars          (every step; action code below)
    robots/NAME/command/{speed_m_s,turn_rate_rad_s} Scalars          (every step)
    robots/NAME/loop/{lateness_ms,overruns}         Scalars          (every step)
    robots/NAME/base/KEY             Scalars from StepRecord.extra (battery, link statistics)
    robots/NAME/safety               Scalars [bumper, cliff, wheel_drop, stale] as 0/1 (every step)
    robots/NAME/events               TextLog: the loop's events (bumper, safety stops, resumes);
                                     WARN for safety stops and faults, INFO otherwise (``event_level``)
    robots/NAME/provenance           TextDocument (static): JSON of version, commit, seed, config, machine

Timelines: ``control_time`` (duration, the loop's time) and ``step`` (sequence). The swarm logger
(``telemetry.swarm``) uses the same paths, styles and y-axis flip, so a swarm replay and a live
robot look alike. ``StepLogger`` is handed the ``rerun`` module and a stream: this module does not
import rerun itself.
"""

from __future__ import annotations

import json
import math

import numpy as np

from robot_runtime.app.records import RunInfo, StepRecord
from robot_runtime.core import provenance
from robot_runtime.telemetry.options import entity_name

ACTION_CODES = {"stopped": 0, "forward": 1, "turning": 2}
OUTER_MARGIN_M = 4.0  # the second circle is d_c + 4 m (where the paper counts explorers as lost)
TRAIL_SPACING_M = 0.02
TRAIL_SEGMENT_POINTS = 100
MAX_EXTRA_KEYS = 32
HEADING_ARROW_M = 0.3
ROBOT_RADIUS_M = 0.17
NEST_RADIUS_M = 0.2

COLORS = {
    "robot": (40, 120, 255),
    "heading": (255, 255, 255),
    "trail": (40, 120, 255, 140),
    "nest": (255, 150, 0),
    "inner": (60, 200, 90),
    "outer": (230, 60, 60),
    "sample": (150, 150, 150),
    "filtered": (40, 120, 255),
    "threshold": (230, 60, 60),
}
SAFETY_FLAGS = ("bumper", "cliff", "wheel_drop", "stale")
# Events that stop the wheels or report a fault; everything else (a bumper turn, a nest pause,
# samples resuming) is routine and logged at INFO so the viewer's warnings mean something.
_WARN_PREFIXES = ("microphone stale", "cliff:", "wheel drop:")
_WARN_WORDS = ("fault", "error", "failed", "lost", "timeout", "interrupted")


def event_level(text: str) -> str:
    """rerun's log level of one event: WARN for safety stops and faults, INFO for routine events."""
    low = text.lower()
    return "WARN" if low.startswith(_WARN_PREFIXES) or any(w in low for w in _WARN_WORDS) else "INFO"


def flip_y(rr, rec, root: str) -> None:
    """The map is drawn in a 2-D view whose y axis points down; flip ``root`` so +y is up on screen."""
    rec.log(root, rr.Transform3D(scale=[1.0, -1.0, 1.0]), static=True)


def heading_vectors(heading_rad: np.ndarray) -> np.ndarray:
    """(N, 2) arrows of ``HEADING_ARROW_M`` along each heading."""
    return HEADING_ARROW_M * np.stack([np.cos(heading_rad), np.sin(heading_rad)], axis=1)


class Trail:
    """The path travelled, as segments of at most ``segment_points`` points.

    Re-logging the whole path every step would cost O(steps) per step; a finished segment is
    never logged again, so each step costs at most one segment and scrubbing back in time still
    shows the path as it was (segments logged later do not exist yet at that time).
    """

    def __init__(self, spacing_m: float = TRAIL_SPACING_M, segment_points: int = TRAIL_SEGMENT_POINTS):
        self.spacing_m = spacing_m
        self.segment_points = segment_points
        self.index = 0
        self.points: list[tuple[float, float]] = []

    def add(self, x: float, y: float) -> tuple[int, list[tuple[float, float]]] | None:
        """(segment index, its points) when the path changed, else None."""
        if not (math.isfinite(x) and math.isfinite(y)):
            return None
        if self.points and math.hypot(x - self.points[-1][0], y - self.points[-1][1]) < self.spacing_m:
            return None
        if len(self.points) >= self.segment_points:
            self.index += 1
            self.points = [self.points[-1]]  # segments share an end point so the line is unbroken
        self.points.append((x, y))
        return self.index, list(self.points)


def flatten_numbers(mapping: dict, prefix: str = "") -> dict[str, float]:
    """Numeric leaves of a nested dict as {'a/b': value}; strings and the like are skipped."""
    out: dict[str, float] = {}
    for key, value in mapping.items():
        name = f"{prefix}/{entity_name(str(key))}" if prefix else entity_name(str(key))
        if isinstance(value, dict):
            out.update(flatten_numbers(value, name))
        elif isinstance(value, bool | int | float) and not isinstance(value, complex):
            out[name] = float(value)
    return out


class StepLogger:
    """Translates one robot's ``RunInfo`` / ``StepRecord`` batches into rerun calls on one stream.

    Records arrive in batches (whatever queued up since the last send, see ``RerunObserver``) and
    go out column-wise, one ``send_columns`` per entity and batch: a batch of one costs about as
    much as a few ``log`` calls, a backlog of a fast simulated run costs almost nothing per step.
    """

    def __init__(self, rr, rec, name: str, info: RunInfo, *, prefix: str = "robots"):
        self.rr = rr
        self.rec = rec
        self.root = f"{prefix}/{name}"
        self.info = info
        self.trail = Trail()
        self._nest: tuple[float, float] | None = None
        self._extra_keys: set[str] = set()
        self._last_step: tuple[int, float] = (0, 0.0)

    def start(self) -> None:
        rr, rec, root, info = self.rr, self.rec, self.root, self.info
        flip_y(rr, rec, root.split("/")[0])
        styles = {
            "level/sample": ("sample", COLORS["sample"]),
            "level/filtered": ("filtered level", COLORS["filtered"]),
            "level/threshold": ("threshold A_th", COLORS["threshold"]),
            "probability": ("turn probability", COLORS["filtered"]),
            "gradient": ("gradient sign", COLORS["nest"]),
            "action": ("action (0 stopped, 1 forward, 2 turning)", COLORS["inner"]),
            "loop/lateness_ms": ("lateness (ms)", COLORS["nest"]),
            "loop/overruns": ("overruns (total)", COLORS["outer"]),
        }
        for path, (label, color) in styles.items():
            rec.log(f"{root}/{path}", rr.SeriesLines(names=[label], colors=[color]), static=True)
        rec.log(f"{root}/safety", rr.SeriesLines(names=[f"{f} (0/1)" for f in SAFETY_FLAGS]), static=True)
        rec.log(
            f"{root}/pose",
            rr.Points2D.from_fields(radii=[ROBOT_RADIUS_M], colors=[COLORS["robot"]], show_labels=True),
            static=True,
        )
        rec.log(f"{root}/heading", rr.Arrows2D.from_fields(colors=[COLORS["heading"]]), static=True)
        rec.log(
            f"{root}/provenance",
            rr.TextDocument(json.dumps(self._provenance(), indent=1), media_type="text/plain"),
            static=True,
        )
        rec.set_time("step", sequence=0)
        rec.set_time("control_time", duration=0.0)
        self._text(
            f"start: robot {info.robot_name!r}, role {info.role}, dt {info.dt_s:g} s, "
            f"d_c {info.work_area_radius_m:g} m, threshold {info.threshold_level:g}, "
            f"seed {info.seed}, backends {info.backends}, config {info.config_source}",
            "INFO",
        )

    def steps(self, records: list[StepRecord]) -> None:
        if not records:
            return
        rr, root = self.rr, self.root
        n = len(records)
        step = np.array([r.step for r in records], dtype=np.int64)
        time_s = np.array([r.time_s for r in records], dtype=np.float64)
        self._last_step = (int(step[-1]), float(time_s[-1]))

        def send(path: str, columns, rows=None) -> None:
            sel = slice(None) if rows is None else np.asarray(rows, dtype=np.int64)
            self.rec.send_columns(
                f"{root}/{path}",
                indexes=[
                    rr.TimeColumn("step", sequence=step[sel]),
                    rr.TimeColumn("control_time", duration=time_s[sel]),
                ],
                columns=columns,
            )

        def col(attr: str) -> np.ndarray:
            return np.array([getattr(r, attr) for r in records], dtype=np.float64)

        xy = np.stack([col("x_m"), col("y_m")], axis=1)
        heading = col("heading_rad")
        send("pose", rr.Points2D.columns(positions=xy, labels=[r.action for r in records]))
        send("heading", rr.Arrows2D.columns(origins=xy, vectors=heading_vectors(heading)))
        scalars = {
            "level/sample": col("sample"),
            "level/filtered": col("filtered"),
            "level/threshold": np.full(n, float(self.info.threshold_level)),
            "gradient": col("gradient"),
            "probability": col("probability"),
            "action": np.array([ACTION_CODES.get(r.action, -1) for r in records], dtype=np.float64),
            "command/speed_m_s": col("speed_m_s"),
            "command/turn_rate_rad_s": col("turn_rate_rad_s"),
            "loop/lateness_ms": 1000.0 * col("lateness_s"),
            "loop/overruns": col("overruns"),
        }
        for path, values in scalars.items():
            send(path, rr.Scalars.columns(scalars=values))
        flags = np.array([[float(getattr(r, f)) for f in SAFETY_FLAGS] for r in records], dtype=np.float64)
        send("safety", rr.Scalars.columns(scalars=flags.ravel()).partition([len(SAFETY_FLAGS)] * n))

        trail: dict[int, tuple[list[int], list]] = {}
        for i, r in enumerate(records):
            seg = self.trail.add(r.x_m, r.y_m)
            if seg is not None:
                rows, strips = trail.setdefault(seg[0], ([], []))
                rows.append(i)
                strips.append(np.asarray(seg[1], dtype=np.float32))
        for k, (rows, strips) in trail.items():
            send(
                f"trail/{k}",
                rr.LineStrips2D.columns(
                    strips=strips, colors=[COLORS["trail"]] * len(rows), radii=np.full(len(rows), 0.02)
                ),
                rows,
            )

        self._nest_and_circles(records, send)

        extra: dict[str, tuple[list[int], list[float]]] = {}
        texts: tuple[list[int], list[str], list[str]] = ([], [], [])
        for i, r in enumerate(records):
            for key, value in flatten_numbers(r.extra).items() if r.extra else ():
                if key not in self._extra_keys and len(self._extra_keys) >= MAX_EXTRA_KEYS:
                    continue  # bounded: a backend that invents keys cannot grow the per-step cost
                self._extra_keys.add(key)
                rows, values = extra.setdefault(key, ([], []))
                rows.append(i)
                values.append(value)
            for event in r.events:
                text = str(event)
                texts[0].append(i)
                texts[1].append(text)
                texts[2].append(event_level(text))
        for key, (rows, values) in extra.items():
            send(f"base/{key}", rr.Scalars.columns(scalars=np.asarray(values, dtype=np.float64)), rows)
        if texts[0]:
            send("events", rr.TextLog.columns(text=texts[1], level=texts[2]), texts[0])

    def _provenance(self) -> dict:
        info = self.info
        return provenance.collect(
            seed=info.seed,
            config=info.config,
            robot_name=info.robot_name,
            role=info.role,
            clock=info.clock,
            backends=info.backends,
            config_source=info.config_source,
        )

    def finish(self, summary: dict) -> None:
        self.rec.set_time("step", sequence=self._last_step[0])
        self.rec.set_time("control_time", duration=self._last_step[1])
        items = ", ".join(f"{k}={v}" for k, v in summary.items()) if summary else "no summary"
        self._text(f"finished: {items}", "INFO")

    def _text(self, text: str, level: str) -> None:
        self.rec.log(f"{self.root}/events", self.rr.TextLog(text, level=level))

    def _nest_and_circles(self, records: list[StepRecord], send) -> None:
        rows, centers = [], []
        for i, r in enumerate(records):
            nest = (r.nest_x_m, r.nest_y_m)
            if not all(math.isfinite(v) for v in nest):
                nest = (self.info.nest_x_m, self.info.nest_y_m)
            if not all(math.isfinite(v) for v in nest):
                if self.info.role != "nest":
                    continue
                nest = (r.x_m, r.y_m)  # the nest robot is the nest
            if self._nest is not None and math.hypot(nest[0] - self._nest[0], nest[1] - self._nest[1]) < 0.01:
                continue
            self._nest = nest
            rows.append(i)
            centers.append(nest)
        if not rows:
            return
        rr = self.rr
        centers_a = np.asarray(centers, dtype=np.float64)
        m = len(rows)
        send(
            "nest",
            rr.Points2D.columns(
                positions=centers_a, radii=np.full(m, NEST_RADIUS_M), colors=[COLORS["nest"]] * m, labels=["nest"] * m
            ),
            rows,
        )
        d_c = self.info.work_area_radius_m
        if math.isfinite(d_c) and d_c > 0:
            for part, radius in (("inner", d_c), ("outer", d_c + OUTER_MARGIN_M)):
                send(
                    f"work_area/{part}",
                    rr.Ellipses2D.columns(
                        centers=centers_a,
                        half_sizes=np.full((m, 2), radius),
                        colors=[COLORS[part]] * m,
                        line_radii=np.full(m, 0.03),
                    ),
                    rows,
                )
