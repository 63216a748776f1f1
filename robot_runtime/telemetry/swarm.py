"""One swarm-simulator run in rerun: all robots, the nest, targets found and remaining.

Uses the entity layout of the single-robot telemetry (``layout``: its paths, styles and y-axis
flip), so a swarm run and a live robot look the same in the viewer:

    robots/robot_I/pose, robots/robot_I/heading, robots/robot_I/trail/K
    nest, nest/work_area/inner (d_c), nest/work_area/outer (d_c + 4 m)
    targets/found, targets/remaining (Points2D), targets/found_count (Scalars)
    provenance (TextDocument, static): JSON of how the run was made, when the caller gives it

Everything is sent column-wise with ``send_columns`` (one call per entity for the whole run), which
is what makes logging 10 robots x 10 000 steps take a fraction of a second. The trail is thinned
to at most ``max_trail_rows`` updates per robot so the recording stays small.
"""

from __future__ import annotations

import json
import math

import numpy as np

from robot_runtime.core.errors import OutputError
from robot_runtime.core.provenance import json_safe
from robot_runtime.telemetry.layout import (
    COLORS,
    NEST_RADIUS_M,
    OUTER_MARGIN_M,
    ROBOT_RADIUS_M,
    flip_y,
    heading_vectors,
)
from robot_runtime.telemetry.options import TelemetryOptions
from robot_runtime.telemetry.streams import close_stream, log, open_stream

_PALETTE = [
    (40, 120, 255),
    (60, 200, 90),
    (230, 60, 160),
    (150, 90, 255),
    (0, 190, 200),
    (200, 170, 0),
    (255, 100, 60),
    (120, 200, 255),
    (180, 255, 120),
    (255, 160, 220),
]
TARGET_RADIUS_M = 0.12


def trail_rows(xy: np.ndarray, segment_points: int) -> tuple[list[int], list[np.ndarray], list[int]]:
    """Split a thinned path (P, 2) into growing strips: (segment index, strip, path index) per row.

    Row p shows the segment containing point p, up to p. Segments overlap by one point, so the
    drawn line is unbroken; a finished segment stays as it was last logged.
    """
    step = segment_points - 1
    segs, strips, at = [], [], []
    for p in range(len(xy)):
        k = max(0, (p - 1) // step) if p else 0
        start = k * step
        segs.append(k)
        strips.append(xy[start : p + 1])
        at.append(p)
    return segs, strips, at


def found_rows(times_s: np.ndarray, found_time_s: np.ndarray) -> tuple[np.ndarray, list[np.ndarray]]:
    """Times at which the found set changes (the start included) and, per time, the found mask."""
    finite = found_time_s[np.isfinite(found_time_s)]
    rows = np.unique(np.concatenate([[times_s[0]], np.clip(finite, times_s[0], None)]))
    return rows, [found_time_s <= t for t in rows]


def _check(times_s, robots_xy, robots_heading, nest_xy, targets_xy, target_found_time_s):
    times_s = np.asarray(times_s, dtype=float)
    robots_xy = np.asarray(robots_xy, dtype=float)
    robots_heading = np.asarray(robots_heading, dtype=float)
    nest_xy = np.asarray(nest_xy, dtype=float)
    n_t = times_s.shape[0] if times_s.ndim == 1 else -1
    if n_t < 1:
        raise ValueError(f"times_s must be a non-empty 1-D array, got shape {times_s.shape}")
    if robots_xy.ndim != 3 or robots_xy.shape[0] != n_t or robots_xy.shape[2] != 2:
        raise ValueError(f"robots_xy must have shape (T={n_t}, N, 2), got {robots_xy.shape}")
    if robots_heading.shape != robots_xy.shape[:2]:
        raise ValueError(f"robots_heading must have shape {robots_xy.shape[:2]}, got {robots_heading.shape}")
    if nest_xy.shape != (n_t, 2):
        raise ValueError(f"nest_xy must have shape ({n_t}, 2), got {nest_xy.shape}")
    if targets_xy is not None:
        targets_xy = np.asarray(targets_xy, dtype=float).reshape(-1, 2)
        if target_found_time_s is None:
            target_found_time_s = np.full(len(targets_xy), np.inf)
        target_found_time_s = np.asarray(target_found_time_s, dtype=float)
        if target_found_time_s.shape != (len(targets_xy),):
            raise ValueError(
                f"target_found_time_s must have shape ({len(targets_xy)},), got {target_found_time_s.shape}"
            )
    return times_s, robots_xy, robots_heading, nest_xy, targets_xy, target_found_time_s


def log_swarm_run(
    stream_or_options,
    *,
    times_s: np.ndarray,
    robots_xy: np.ndarray,
    robots_heading: np.ndarray,
    nest_xy: np.ndarray,
    work_area_radius_m: float,
    targets_xy: np.ndarray | None = None,
    target_found_time_s: np.ndarray | None = None,
    name_prefix: str = "robots",
    max_trail_rows: int = 500,
    trail_segment_points: int = 50,
    provenance: dict | None = None,
) -> None:
    """Log a whole swarm run.

    ``stream_or_options``: a ``rerun.RecordingStream`` (used as is, left open) or
    ``TelemetryOptions`` (a stream is opened with the swarm layout and closed at the end; an
    unreachable viewer gives one warning, a file that cannot be written or finished raises
    ``OutputError``). Shapes: ``times_s`` (T,), ``robots_xy`` (T, N, 2),
    ``robots_heading`` (T, N), ``nest_xy`` (T, 2), ``targets_xy`` (K, 2),
    ``target_found_time_s`` (K,) with ``inf`` for targets never found. ``provenance`` (the
    study's, ``core.provenance.collect``) is stored as a static JSON document.
    """
    times_s, robots_xy, robots_heading, nest_xy, targets_xy, target_found_time_s = _check(
        times_s, robots_xy, robots_heading, nest_xy, targets_xy, target_found_time_s
    )
    owned = isinstance(stream_or_options, TelemetryOptions)
    if owned:
        from robot_runtime.telemetry.blueprint import swarm_blueprint

        rec = open_stream(stream_or_options, blueprint=swarm_blueprint)
        if rec is None:
            return
    else:
        rec = stream_or_options
    import rerun as rr

    n_t, n_robots = robots_xy.shape[:2]
    steps = np.arange(n_t)
    if provenance is not None:
        rec.log(
            "provenance",
            rr.TextDocument(json.dumps(json_safe(provenance), indent=1), media_type="text/plain"),
            static=True,
        )

    def indexes(rows: np.ndarray | slice | list):
        return [rr.TimeColumn("control_time", duration=times_s[rows]), rr.TimeColumn("step", sequence=steps[rows])]

    for root in (name_prefix.split("/")[0], "nest", "targets"):
        flip_y(rr, rec, root)

    stride = max(1, math.ceil(n_t / max_trail_rows))
    thin = np.arange(0, n_t, stride)
    for i in range(n_robots):
        root = f"{name_prefix}/robot_{i}"
        color = _PALETTE[i % len(_PALETTE)]
        xy = robots_xy[:, i, :]
        heading = robots_heading[:, i]
        rec.log(f"{root}/pose", rr.Points2D.from_fields(radii=[ROBOT_RADIUS_M], colors=[color]), static=True)
        rec.send_columns(f"{root}/pose", indexes=indexes(slice(None)), columns=rr.Points2D.columns(positions=xy))
        rec.send_columns(
            f"{root}/heading",
            indexes=indexes(slice(None)),
            columns=rr.Arrows2D.columns(origins=xy, vectors=heading_vectors(heading)),
        )
        seg_list, strips, at_list = trail_rows(xy[thin], trail_segment_points)
        segs, at = np.asarray(seg_list), np.asarray(at_list)
        for k in np.unique(segs):
            rows = np.flatnonzero(segs == k)
            path = f"{root}/trail/{k}"
            rec.log(path, rr.LineStrips2D.from_fields(colors=[color + (140,)], radii=[0.02]), static=True)
            rec.send_columns(
                path, indexes=indexes(thin[at[rows]]), columns=rr.LineStrips2D.columns(strips=[strips[j] for j in rows])
            )

    moved = np.concatenate([[True], np.hypot(*np.diff(nest_xy, axis=0).T) >= 0.01])
    nest_rows = np.flatnonzero(moved)
    rec.log(
        "nest", rr.Points2D.from_fields(radii=[NEST_RADIUS_M], colors=[COLORS["nest"]], labels=["nest"]), static=True
    )
    rec.send_columns("nest", indexes=indexes(nest_rows), columns=rr.Points2D.columns(positions=nest_xy[nest_rows]))
    for part, radius, edge in (
        ("inner", work_area_radius_m, COLORS["inner"]),
        ("outer", work_area_radius_m + OUTER_MARGIN_M, COLORS["outer"]),
    ):
        rec.log(
            f"nest/work_area/{part}",
            rr.Ellipses2D.from_fields(half_sizes=[[radius, radius]], colors=[edge], line_radii=[0.03]),
            static=True,
        )
        rec.send_columns(
            f"nest/work_area/{part}",
            indexes=indexes(nest_rows),
            columns=rr.Ellipses2D.columns(centers=nest_xy[nest_rows]),
        )

    if targets_xy is not None and len(targets_xy):
        row_times, masks = found_rows(times_s, target_found_time_s)
        row_steps = np.minimum(np.searchsorted(times_s, row_times, side="left"), n_t - 1)
        idx = [rr.TimeColumn("control_time", duration=row_times), rr.TimeColumn("step", sequence=row_steps)]
        rec.log(
            "targets/found", rr.Points2D.from_fields(radii=[TARGET_RADIUS_M], colors=[COLORS["inner"]]), static=True
        )
        rec.log(
            "targets/remaining", rr.Points2D.from_fields(radii=[TARGET_RADIUS_M], colors=[(160, 160, 160)]), static=True
        )
        for path, pick in (("targets/found", lambda m: m), ("targets/remaining", lambda m: ~m)):
            chosen = [targets_xy[pick(m)] for m in masks]
            rec.send_columns(
                path,
                indexes=idx,
                columns=rr.Points2D.columns(positions=np.concatenate(chosen).reshape(-1, 2)).partition(
                    [len(c) for c in chosen]
                ),
            )
        rec.send_columns(
            "targets/found_count", indexes=idx, columns=rr.Scalars.columns(scalars=[float(m.sum()) for m in masks])
        )
        rec.log("targets/found_count", rr.SeriesLines(names=["targets found"]), static=True)

    if owned:
        options = stream_or_options
        file_only = options.record_path is not None and not options.streams
        error = close_stream(rec, timeout_s=5.0, warn=log.warning, what=options.url, is_file=file_only)
        if error is not None and options.record_path is not None:
            raise OutputError(f"the recording {options.record_path} could not be finished ({error})")
