"""The heat map's qualitative claims (``swarm.claims``) read off a summary, and their place in the report."""

from __future__ import annotations

import numpy as np

from robot_runtime.swarm import claims, reporting

MS = [1, 2, 4, 6, 8, 10, 20, 50]


def _summary(slow: list[float], fast: list[float], half: float = 0.1, d_gain: float = 0.5) -> dict:
    """Two nest speeds, d_r = 10 and 16 m, D = 1 and 1000: the D = 1000 column is the given one."""
    mean = np.zeros((2, 2, len(MS), 2))
    for a, col in enumerate((slow, fast)):
        mean[a, :, :, 1] = np.array(col)[None, :]
        mean[a, :, :, 0] = np.array(col)[None, :] - d_gain
    return {
        "order": ["vn", "dr", "M", "D"],
        "vn": [0, 0.25],
        "dr": [10.0, 16.0],
        "M": MS,
        "D": [1, 1000],
        "mean": mean.tolist(),
        "ci95": np.full(mean.shape, half).tolist(),
    }


def _by(found, claim, speed):
    return next(c for c in found if c["claim"] == claim and c["speed"] == speed)


def test_claims_hold_fail_or_stay_unresolved_by_the_intervals():
    slow = [2.0, 3.0, 4.0, 5.0, 5.5, 6.0, 6.1, 3.0]  # rises to M = 10, M = 50 worse, best M = 20
    fast = [2.0, 3.0, 3.5, 3.0, 2.5, 2.6, 2.0, 1.0]  # best M = 4, falls after it
    found = claims.check(_summary(slow, fast))
    assert _by(found, "larger M holds more robots up to about 10", 0)["verdict"] == "holds"
    rise = _by(found, "larger M holds more robots up to about 10", 0.25)
    assert rise["verdict"] == "does not hold" and rise["falls"] == ["4 -> 6", "6 -> 8"]
    assert _by(found, "M = 50 is worse", 0)["values"] == {"best M = 20": 6.1, "M = 50": 3.0}
    assert _by(found, "M = 50 is worse", 0)["verdict"] == "holds"
    assert _by(found, "larger D helps a little", 0)["verdict"] == "holds"
    prefer = _by(found, "faster nests prefer smaller M", None)
    assert prefer["verdict"] == "holds"
    assert prefer["values"] == {
        "best M at vn = 0": 20,
        "best M at vn = 0.25": 4,
        "at vn = 0.25: M = 4 minus M = 20": 1.5,
    }
    # The same means with wide intervals resolve nothing, and a fast nest that wants a larger M contradicts.
    wide = claims.check(_summary(slow, fast, half=2.0, d_gain=0.5))
    assert _by(wide, "larger D helps a little", 0)["verdict"] == "not resolved"
    assert _by(wide, "faster nests prefer smaller M", None)["verdict"] == "not resolved"  # 1.5 < 2 + 2
    assert _by(claims.check(_summary(fast, slow)), "faster nests prefer smaller M", None)["verdict"] == "does not hold"


def test_the_heatmap_report_states_the_claims_and_keeps_them_in_the_summary():
    summary = _summary([2.0, 3.0, 4.0, 5.0, 5.5, 6.0, 6.1, 3.0], [2.0, 3.0, 3.5, 3.0, 2.5, 2.6, 2.0, 1.0])
    lines = reporting.heatmap_markdown(summary)
    text = "\n".join(lines)
    assert "## The paper's claims" in text and "d_r = 10 m, D = 1000" in text
    assert "| M = 50 is worse | 0 | holds | best M = 20: 6.1, M = 50: 3 |" in text
    assert summary["claims"]["d_r_m"] == 10.0 and len(summary["claims"]["checks"]) == 7
