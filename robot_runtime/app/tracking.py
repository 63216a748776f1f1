"""An external tracker's poses (overhead camera, motion capture) aligned with a trial series.

Pure arrays, no files: ``TrackLayout`` says which column is what and in which units (the command
line reads the CSV through the one file reader and hands the columns here). The tracker's clock is
aligned with the series timeline (``trials.timeline_start``): ``timeline = tracker time + offset``,
the offset either stated or estimated from the start of motion, trial by trial (the first moment the
robot is ``ONSET_M`` from where it stood, in the tracker and in the trial's odometry), with the
spread of the per-trial estimates reported as the residual. The tracked poses are then interpolated
at every step of the trial; the odometry, placed at the tracked start pose, is compared with them
(the drift of dead reckoning).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from robot_runtime.core.errors import ConfigError

#: How far the robot must be from where it stood for its motion to have started (m).
ONSET_M = 0.05
#: How much before a trial's start the tracker is searched for the robot at rest (s).
LEAD_S = 5.0

LENGTH_UNITS = {"m": 1.0, "cm": 0.01, "mm": 0.001}
TIME_UNITS = {"s": 1.0, "ms": 1e-3, "us": 1e-6, "ns": 1e-9}
HEADING_UNITS = {"rad": 1.0, "deg": math.pi / 180}


@dataclass(frozen=True)
class TrackLayout:
    time: str = "time"
    robot_id: str = "id"
    x: str = "x"
    y: str = "y"
    heading: str | None = None
    length_unit: str = "m"
    time_unit: str = "s"
    heading_unit: str = "rad"

    def check(self, header: list[str], source: str) -> None:
        for name, unit, units in (
            ("length_unit", self.length_unit, LENGTH_UNITS),
            ("time_unit", self.time_unit, TIME_UNITS),
            ("heading_unit", self.heading_unit, HEADING_UNITS),
        ):
            if unit not in units:
                raise ConfigError(f"{name} {unit!r} is not one of {', '.join(units)}", source=source)
        wanted = [c for c in (self.time, self.robot_id, self.x, self.y, self.heading) if c is not None]
        missing = [c for c in wanted if c not in header]
        if missing:
            raise ConfigError(
                f"the tracker file has no column {missing[0]!r} (its columns: "
                f"{', '.join(header[:12])}); name the columns with --time-col, --id-col, "
                "--x-col, --y-col, --heading-col or a --layout file",
                source=source,
            )


#: Presets of common exports (column names still overridable): see docs/trials.md.
PRESETS = {
    "plain": TrackLayout(),
    "mocap-mm": TrackLayout("time", "id", "x", "y", "heading", "mm", "s", "deg"),
    "camera-m": TrackLayout("timestamp", "marker_id", "x", "y", "yaw", "m", "s", "rad"),
}


@dataclass
class Track:
    """One tracked body: times on the tracker's clock (s), positions (m), heading (rad) or None."""

    t: np.ndarray
    x: np.ndarray
    y: np.ndarray
    heading: np.ndarray | None


def tracks_from_rows(rows: list[dict], layout: TrackLayout, source: str) -> dict[str, Track]:
    """The rows of a tracker CSV, by robot id, sorted by time, in metres, seconds and radians."""
    by_id: dict[str, list] = {}
    for i, row in enumerate(rows, start=2):
        try:
            t = float(row[layout.time]) * TIME_UNITS[layout.time_unit]
            x = float(row[layout.x]) * LENGTH_UNITS[layout.length_unit]
            y = float(row[layout.y]) * LENGTH_UNITS[layout.length_unit]
            h = float(row[layout.heading]) * HEADING_UNITS[layout.heading_unit] if layout.heading else math.nan
        except (TypeError, ValueError):
            raise ConfigError(
                f"line {i} of the tracker file is not numeric in its time, x, y or heading", source=source
            ) from None
        if math.isfinite(t) and math.isfinite(x) and math.isfinite(y):  # a lost marker is a gap, not a pose
            by_id.setdefault(str(row[layout.robot_id]).strip(), []).append((t, x, y, h))
    out = {}
    for key, values in by_id.items():
        a = np.array(sorted(values))
        out[key] = Track(a[:, 0], a[:, 1], a[:, 2], a[:, 3] if layout.heading else None)
    return out


def onset(t: np.ndarray, x: np.ndarray, y: np.ndarray) -> float:
    """The first time the body is ``ONSET_M`` from its first position (nan if it never is)."""
    r = np.hypot(x - x[0], y - y[0])
    moved = r >= ONSET_M
    if not moved.any():
        return math.nan
    k = int(np.argmax(moved))
    if k == 0 or r[k] == r[k - 1]:
        return float(t[k])
    # The crossing between two samples, linearly: the tracker and the log sample at different rates.
    return float(t[k - 1] + (ONSET_M - r[k - 1]) / (r[k] - r[k - 1]) * (t[k] - t[k - 1]))


def estimate_offset(track: Track, trials: list[dict]) -> tuple[float, list[float]]:
    """The offset (timeline - tracker time) from the start of motion, and each trial's estimate.

    ``trials`` holds each trial's ``timeline`` (step times on the series timeline) and odometry
    ``ox``, ``oy``. The first trial with motion fixes a coarse offset from the tracker's first motion;
    every trial then gives its own estimate from the tracker around its start.
    """
    first_track = onset(track.t, track.x, track.y)
    estimates = []
    coarse = math.nan
    for tr in trials:
        t_onset = onset(tr["timeline"], tr["ox"], tr["oy"])
        if math.isnan(t_onset):
            continue
        if math.isnan(coarse):
            coarse = t_onset - first_track
        start, end = tr["timeline"][0] - coarse - LEAD_S, tr["timeline"][-1] - coarse
        sel = (track.t >= start) & (track.t <= end)
        if sel.sum() < 2:
            continue
        k_onset = onset(track.t[sel], track.x[sel], track.y[sel])
        if not math.isnan(k_onset):
            estimates.append(t_onset - k_onset)
    if not estimates:
        raise ConfigError(
            "the offset between the tracker's clock and the trials cannot be estimated: no "
            "start of motion found in both (give --offset SECONDS)"
        )
    return float(np.median(estimates)), estimates


def align_trial(track: Track, timeline: np.ndarray, offset: float) -> dict[str, np.ndarray] | None:
    """The tracked pose at each step of a trial (``timeline``), or None without overlap."""
    tt = track.t + offset
    inside = (timeline >= tt[0]) & (timeline <= tt[-1])
    if not inside.any():
        return None
    x = np.where(inside, np.interp(timeline, tt, track.x), np.nan)
    y = np.where(inside, np.interp(timeline, tt, track.y), np.nan)
    h = np.full_like(x, np.nan)
    if track.heading is not None:
        unwrapped = np.unwrap(track.heading)
        h = np.where(inside, np.angle(np.exp(1j * np.interp(timeline, tt, unwrapped))), np.nan)
    return {"x": x, "y": y, "heading": h}


#: How long the start of a trial is, over which the odometry is fitted to the tracker (s).
FIT_S = 10.0


def odometry_in_track(tracked: dict, time_s, ox, oy) -> tuple[np.ndarray, np.ndarray]:
    """The odometry placed in the tracker's frame by the rigid motion that fits the trial's first
    ``FIT_S`` seconds best (least squares): what dead reckoning from a measured start would give."""
    ok = np.isfinite(tracked["x"]) & np.isfinite(ox)
    fit = ok & (time_s <= time_s[ok][0] + FIT_S)
    tx, ty, px, py = tracked["x"][fit], tracked["y"][fit], ox[fit], oy[fit]
    cx, cy, qx, qy = tx.mean(), ty.mean(), px.mean(), py.mean()
    a, b = px - qx, py - qy
    u, v = tx - cx, ty - cy
    angle = math.atan2(float((a * v - b * u).sum()), float((a * u + b * v).sum())) if fit.sum() > 2 else 0.0
    c, s = math.cos(angle), math.sin(angle)
    dx, dy = ox - qx, oy - qy
    return cx + c * dx - s * dy, cy + s * dx + c * dy
