"""The relative noise sigma of the sound level, measured the paper's way (pure: no I/O).

Each walk-in run is cut into segments of ``segment_m`` metres (1 m in the paper). In each segment
a straight line is fitted to level against distance, which removes the fall of the mean level
across the segment; the standard deviation of the samples about that line, divided by the
segment's mean level, is the segment's relative noise. The overall sigma pools the segments
(the RMS of the ratios weighted by their degrees of freedom, i.e. the relative noise of one
sample). The paper assumed that this ratio is the same at every distance; ``analyse_noise``
tests that by regressing the ratio on the segment's mean level and reporting the slope with its
confidence interval, and how much the fitted ratio changes across the observed levels.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from robot_runtime.calibration.errors import CalibrationError


@dataclass(frozen=True)
class Segment:
    run: int  # index of the run the segment comes from
    start_m: float
    end_m: float
    n: int
    mean_distance_m: float
    mean_level: float
    std_about_line: float
    ratio: float  # std_about_line / mean_level


@dataclass(frozen=True)
class NoiseResult:
    segments: tuple[Segment, ...]
    segment_m: float
    sigma: float  # pooled relative noise (use this as the sound model's sigma)
    sigma_mean: float  # plain mean of the segment ratios
    sigma_ci_low: float  # confidence interval of the mean ratio over segments
    sigma_ci_high: float
    slope_per_level: float  # d(ratio)/d(mean level); NaN with fewer than 3 segments
    slope_ci_low: float
    slope_ci_high: float
    intercept: float
    relative_change: float  # fitted ratio change across the observed level range / sigma
    constant: bool  # the slope's interval contains 0, or the change is within the tolerance
    tolerance: float
    confidence: float

    def verdict(self) -> str:
        if not math.isfinite(self.slope_per_level):
            return "not tested (fewer than 3 segments)"
        levels = [s.mean_level for s in self.segments]
        span = f"from level {min(levels):.4g} to {max(levels):.4g}"
        change = f"the ratio changes by {100 * self.relative_change:+.0f} % {span}"
        if self.slope_ci_low <= 0.0 <= self.slope_ci_high:
            return f"yes: {change}, slope interval contains 0"
        if self.constant:
            return f"yes, within {100 * self.tolerance:.0f} %: {change}"
        return (
            f"no: {change}; the paper's constant-ratio noise is only an approximation for this "
            "hardware (consider fitting sigma over the working range only)"
        )


def segment_run(distance_m, level, run: int = 0, segment_m: float = 1.0, min_samples: int = 10) -> list[Segment]:
    """The segments of one run that hold at least ``min_samples`` samples."""
    d = np.asarray(distance_m, float)
    y = np.asarray(level, float)
    if d.size == 0:
        return []
    first = math.floor(d.min() / segment_m)
    index = np.floor(d / segment_m).astype(int) - first
    out = []
    for k in np.unique(index):
        mask = index == k
        n = int(mask.sum())
        if n < max(min_samples, 4):
            continue
        dk, yk = d[mask], y[mask]
        if np.ptp(dk) > 0:
            coef = np.polyfit(dk, yk, 1)
            resid = yk - np.polyval(coef, dk)
            dof = n - 2
        else:  # the robot stood still: no trend to remove
            resid = yk - yk.mean()
            dof = n - 1
        std = float(np.sqrt(np.sum(resid**2) / dof))
        mean = float(yk.mean())
        start = (first + k) * segment_m
        out.append(
            Segment(
                run=run,
                start_m=float(start),
                end_m=float(start + segment_m),
                n=n,
                mean_distance_m=float(dk.mean()),
                mean_level=mean,
                std_about_line=std,
                ratio=std / mean if mean > 0 else float("nan"),
            )
        )
    return out


def analyse_noise(
    runs: Sequence[tuple],
    segment_m: float = 1.0,
    min_samples: int = 10,
    confidence: float = 0.95,
    tolerance: float = 0.25,
) -> NoiseResult:
    """Relative noise per segment and overall; ``runs`` is a sequence of (distance, level) arrays."""
    from scipy import stats

    if not segment_m > 0:
        raise CalibrationError(f"segment length must be positive, got {segment_m!r} m")
    segments = [s for i, (d, y) in enumerate(runs) for s in segment_run(d, y, i, segment_m, min_samples)]
    segments = [s for s in segments if math.isfinite(s.ratio)]
    if not segments:
        raise CalibrationError(
            f"no {segment_m:g} m segment holds {min_samples} samples with a positive level: the runs "
            "are too short or too sparse to measure the noise (record at the control rate, 40 Hz)"
        )
    ratio = np.array([s.ratio for s in segments])
    dof = np.array([s.n - 2 for s in segments], float)
    sigma = float(np.sqrt(np.sum(dof * ratio**2) / np.sum(dof)))
    m = ratio.size
    mean = float(ratio.mean())
    if m >= 2:
        half = float(stats.t.ppf(0.5 + confidence / 2, m - 1)) * float(ratio.std(ddof=1)) / math.sqrt(m)
    else:
        half = float("nan")

    slope = lo = hi = intercept = change = float("nan")
    constant = True
    if m >= 3:
        level = np.array([s.mean_level for s in segments])
        if np.ptp(level) > 0:
            reg = stats.linregress(level, ratio)
            tq = float(stats.t.ppf(0.5 + confidence / 2, m - 2))
            slope, intercept = float(reg.slope), float(reg.intercept)
            lo, hi = slope - tq * float(reg.stderr), slope + tq * float(reg.stderr)
            change = slope * float(np.ptp(level)) / sigma if sigma > 0 else float("nan")
            constant = bool(lo <= 0.0 <= hi or abs(change) <= tolerance)
    return NoiseResult(
        segments=tuple(segments),
        segment_m=segment_m,
        sigma=sigma,
        sigma_mean=mean,
        sigma_ci_low=mean - half,
        sigma_ci_high=mean + half,
        slope_per_level=slope,
        slope_ci_low=lo,
        slope_ci_high=hi,
        intercept=intercept,
        relative_change=change,
        constant=constant,
        tolerance=tolerance,
        confidence=confidence,
    )
