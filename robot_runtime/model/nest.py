"""The nest's motion: where it goes (stationary, straight line, sweep) and when it pauses.

Shared by the simulators and the nest robot itself. A ``NestPath`` is a polyline parameterised
by distance travelled; ``position(s)`` works on arrays so a batch of nests that paused for
different times can be evaluated at once. ``NestMotion`` advances one nest along its path at
``v_n * v_r`` and holds still while ``front_blocked`` says something is in front of it.

``nest_path`` builds the path from the ``nest`` configuration section; the single-robot world,
the nest robot and the swarm simulator all call it. ``in_front`` is the pause rule for one body,
plain arithmetic the compiled swarm kernel compiles as it is; ``front_blocked`` applies it to a
batch.

The sweep follows the defaults of docs/model.md ("The nest"): a vertical boustrophedon (lawn-mower) over the area, then
the same pattern transposed (horizontal lanes), repeated; lanes ``2 d_c`` apart, inset ``d_c``
from the border, starting at the lower-left inset corner. Each new pass starts from the corner
where the previous one ended, so the path is continuous.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Protocol

import numpy as np
import numpy.typing as npt

from robot_runtime.core.geometry import Real


def _lanes(lo: float, hi: float, spacing: float) -> np.ndarray:
    """Lane coordinates from ``lo`` to ``hi`` (inclusive when it fits) every ``spacing``."""
    if hi <= lo:
        return np.array([(lo + hi) / 2.0])
    count = int(math.floor((hi - lo) / spacing + 1e-9)) + 1
    return lo + spacing * np.arange(count)


def _boustrophedon(
    start: tuple[float, float], lo: np.ndarray, hi: np.ndarray, spacing: float, vertical: bool
) -> list[tuple[float, float]]:
    """One lawn-mower pass over the inset box [lo, hi], starting at corner ``start``.

    ``vertical`` lanes run along y and step in x. The pass steps away from the start corner and
    sweeps each lane in alternating directions.
    """
    across, along = (0, 1) if vertical else (1, 0)
    lanes = _lanes(lo[across], hi[across], spacing)
    if not math.isclose(start[across], lanes[0], abs_tol=1e-9):
        lanes = lanes[::-1] if math.isclose(start[across], lanes[-1], abs_tol=1e-9) else lanes
    forward = math.isclose(start[along], lo[along], abs_tol=1e-9)
    points = []
    for lane in lanes:
        ends = (lo[along], hi[along]) if forward else (hi[along], lo[along])
        for e in ends:
            p = [0.0, 0.0]
            p[across], p[along] = lane, e
            points.append((p[0], p[1]))
        forward = not forward
    return points


@dataclass(frozen=True)
class NestPath:
    """A polyline the nest follows, by distance travelled ``s`` (metres)."""

    waypoints: np.ndarray  # (K, 2)
    if TYPE_CHECKING:  # set in __post_init__; for the type checker only, so not a field at run time
        _cumulative: np.ndarray = field(init=False)  # distance along the path at each waypoint

    def __post_init__(self) -> None:
        w = np.asarray(self.waypoints, float).reshape(-1, 2)
        object.__setattr__(self, "waypoints", w)
        seg = np.hypot(*np.diff(w, axis=0).T) if len(w) > 1 else np.zeros(0)
        object.__setattr__(self, "_cumulative", np.concatenate([[0.0], np.cumsum(seg)]))

    @property
    def length_m(self) -> float:
        return float(self._cumulative[-1])

    @classmethod
    def stationary(cls, position: tuple[float, float]) -> NestPath:
        return cls(np.array([position]))

    @classmethod
    def line(cls, start: tuple[float, float], heading_rad: float, length_m: float) -> NestPath:
        end = (start[0] + length_m * math.cos(heading_rad), start[1] + length_m * math.sin(heading_rad))
        return cls(np.array([start, end]))

    @classmethod
    def sweep(
        cls,
        area_min: tuple[float, float],
        area_max: tuple[float, float],
        work_area_radius_m: float,
        min_length_m: float,
        lane_spacing_m: float | None = None,
        inset_m: float | None = None,
        passes: int | None = None,
    ) -> NestPath:
        """Alternating vertical and horizontal lawn-mower passes until ``min_length_m`` is covered.

        Lanes ``lane_spacing_m`` apart (default 2 d_c), inset ``inset_m`` from the border (default d_c).
        With ``passes`` the path is exactly that many passes (1: the vertical one, 2: vertical then
        horizontal, ...), however long the run: the nest then stops where the last pass ends.
        """
        inset = work_area_radius_m if inset_m is None else inset_m
        lo = np.asarray(area_min, float) + inset
        hi = np.asarray(area_max, float) - inset
        lo, hi = np.minimum(lo, (lo + hi) / 2), np.maximum(hi, (lo + hi) / 2)
        spacing = 2.0 * work_area_radius_m if lane_spacing_m is None else lane_spacing_m
        # Snap the box to the lane grid so vertical and horizontal passes meet at the same corners.
        hi = np.array([_lanes(lo[i], hi[i], spacing)[-1] if hi[i] > lo[i] else hi[i] for i in range(2)])
        # Start at the lower-left inset corner (or the lane nearest it if the box is degenerate).
        start = (float(_lanes(lo[0], hi[0], spacing)[0]), float(_lanes(lo[1], hi[1], spacing)[0]))
        points = [start]
        vertical = True
        length = 0.0
        done = 0
        while True:
            pass_points = _boustrophedon(points[-1], lo, hi, spacing, vertical)
            before = len(points)
            for p in pass_points:
                if not np.allclose(p, points[-1]):
                    length += math.dist(p, points[-1])
                    points.append(p)
            vertical = not vertical
            done += 1
            enough = length >= min_length_m if passes is None else done >= passes
            if enough or len(points) == before:
                break
        return cls(np.array(points))

    def position(self, s: Real) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(x, y, heading) at distance ``s`` along the path; ``s`` may be an array.

        Beyond the end the nest stays at the last waypoint. A stationary path has heading 0.
        """
        s = np.clip(np.asarray(s, float), 0.0, self.length_m)
        w = self.waypoints
        if len(w) == 1:
            zeros = np.zeros_like(s)
            return zeros + w[0, 0], zeros + w[0, 1], zeros
        x = np.interp(s, self._cumulative, w[:, 0])
        y = np.interp(s, self._cumulative, w[:, 1])
        seg = np.clip(np.searchsorted(self._cumulative, s, side="right") - 1, 0, len(w) - 2)
        d = w[seg + 1] - w[seg]
        heading = np.arctan2(d[..., 1], d[..., 0])
        return x, y, heading


class NestSettings(Protocol):
    """The ``nest`` section's keys a path is made of (``app.config.NestConfig``)."""

    @property
    def motion(self) -> str: ...
    @property
    def start_xy_m(self) -> tuple[float, float]: ...
    @property
    def heading_deg(self) -> float: ...
    @property
    def speed_fraction(self) -> float: ...
    @property
    def line_length_m(self) -> float: ...
    @property
    def sweep_min_xy_m(self) -> tuple[float, float]: ...
    @property
    def sweep_max_xy_m(self) -> tuple[float, float]: ...
    @property
    def sweep_lane_spacing_m(self) -> float | None: ...
    @property
    def sweep_inset_m(self) -> float | None: ...
    @property
    def sweep_passes(self) -> int | None: ...


def nest_path(
    nest: NestSettings, work_area_radius_m: float, robot_speed_m_s: float, duration_s: float | None
) -> NestPath:
    """The path of a ``NestConfig`` (``nest`` section).

    A nest that does not move (``stationary``, or speed fraction 0) stays at ``start_xy_m``. A sweep
    is long enough for ``duration_s`` at the nest's speed (v_n * v_r); its lanes are ``2 d_c``
    apart and inset ``d_c`` unless ``sweep_lane_spacing_m`` / ``sweep_inset_m`` say otherwise; it
    repeats until the run ends unless ``sweep_passes`` stops it after that many passes.
    """
    if nest.motion == "stationary" or nest.speed_fraction == 0:
        return NestPath.stationary(nest.start_xy_m)
    if nest.motion == "line":
        return NestPath.line(nest.start_xy_m, math.radians(nest.heading_deg), nest.line_length_m)
    length = nest.speed_fraction * robot_speed_m_s * (duration_s or 0.0) + 1.0
    return NestPath.sweep(
        nest.sweep_min_xy_m,
        nest.sweep_max_xy_m,
        work_area_radius_m,
        length,
        nest.sweep_lane_spacing_m,
        nest.sweep_inset_m,
        nest.sweep_passes,
    )


def in_front(
    nest_x: Real,
    nest_y: Real,
    cos_heading: Real,
    sin_heading: Real,
    x: Real,
    y: Real,
    nest_radius_m: Real,
    other_radius_m: Real,
    pause_distance_m: Real,
) -> Real:
    """True where a body at (x, y) is within ``pause_distance_m`` of the nest's front.

    "Front" is the half-plane ahead of the nest's centre; a body is in the way when the gap between
    its edge and the nest's edge is below the pause distance. Plain arithmetic: works elementwise on
    NumPy arrays and on floats in compiled code.
    """
    rx = x - nest_x
    ry = y - nest_y
    return (rx * cos_heading + ry * sin_heading > 0.0) & (
        np.hypot(rx, ry) - nest_radius_m - other_radius_m < pause_distance_m
    )


def front_blocked(
    nest_xy: npt.ArrayLike,
    nest_heading: npt.ArrayLike,
    others_xy: npt.ArrayLike,
    nest_radius_m: float,
    other_radius_m: float,
    pause_distance_m: float,
) -> np.ndarray | np.bool_:
    """True where any of the bodies ``others_xy`` is ``in_front`` of the nest.

    Works on a batch: ``nest_xy`` (..., 2), ``nest_heading`` (...), ``others_xy`` (..., N, 2) -> (...)
    booleans.
    """
    nest_xy = np.asarray(nest_xy, float)
    others = np.asarray(others_xy, float)
    heading = np.asarray(nest_heading, float)[..., None]
    hit = in_front(
        nest_xy[..., None, 0],
        nest_xy[..., None, 1],
        np.cos(heading),
        np.sin(heading),
        others[..., 0],
        others[..., 1],
        nest_radius_m,
        other_radius_m,
        pause_distance_m,
    )
    blocked: np.ndarray | np.bool_ = np.any(hit, axis=-1)  # a single nest: one NumPy bool
    return blocked


class NestMotion:
    """One nest moving along a path at a fixed speed, pausing while its front is blocked."""

    def __init__(self, path: NestPath, speed_m_s: float) -> None:
        self.path = path
        self.speed_m_s = float(speed_m_s)
        self.travelled_m = 0.0
        self.paused = False
        self.paused_s = 0.0

    @property
    def moving(self) -> bool:
        return self.speed_m_s > 0 and self.path.length_m > 0

    @property
    def finished(self) -> bool:
        return self.travelled_m >= self.path.length_m

    def pose(self) -> tuple[float, float, float]:
        x, y, h = self.path.position(self.travelled_m)
        return float(x), float(y), float(h)

    def step(self, dt_s: float, blocked: bool) -> None:
        self.paused = bool(blocked) and self.moving
        if self.paused:
            self.paused_s += dt_s
        elif self.moving:
            self.travelled_m = min(self.path.length_m, self.travelled_m + self.speed_m_s * dt_s)
