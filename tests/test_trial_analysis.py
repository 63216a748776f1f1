"""The trial analysis' pure parts: the moving-nest segments and the nest's log joined by UTC time."""

from __future__ import annotations

import math

import numpy as np

from robot_runtime.swarm import trial_analysis as ta


def _trial(condition: str, d: np.ndarray, nest: np.ndarray | None, trial: int = 1) -> ta.TrialSeries:
    return ta.TrialSeries("e", condition, trial, trial, np.arange(len(d), dtype=float), d, "tracker", nest)


def test_segments_average_the_distance_per_metre_of_the_nest_journey():
    nest = np.linspace(0.0, 3.99, 400)  # 4 m of journey, 100 blocks per metre
    a = _trial("moving", np.repeat([1.0, 2.0, 3.0, 4.0], 100), nest, 1)
    b = _trial("moving", np.repeat([3.0, 2.0, 1.0, 0.0], 100), nest, 2)
    still = _trial("stationary", np.ones(400), np.zeros(400), 3)
    rows = ta.segment_rows([a, b, still], ["stationary", "moving"])
    assert [r["segment_start_m"] for r in rows] == [0.0, 1.0, 2.0, 3.0]  # a stationary nest has no segments
    assert [r["mean_m"] for r in rows] == [2.0, 2.0, 2.0, 2.0] and {r["n"] for r in rows} == {2}
    # The band is Student's t over the two trials: half-width t(0.975, 1) * sd / sqrt(2).
    assert math.isclose(rows[0]["ci95_m"], 12.706204736 * math.sqrt(2.0) / math.sqrt(2), rel_tol=1e-6)


def test_a_nest_log_is_joined_by_utc_time_only_when_it_covers_the_trial():
    log = {"utc_s": np.array([100.0, 110.0, 120.0]), "x_m": np.array([0.0, 1.0, 2.0]), "y_m": np.zeros(3)}
    x, y = ta._nest_from_logs([log], np.array([105.0, 115.0]))
    assert np.allclose(x, [0.5, 1.5]) and np.allclose(y, 0.0)
    assert ta._nest_from_logs([log], np.array([95.0, 115.0])) is None  # the trial started before the log
