"""The default rerun viewer layout: the map on the left, the sound level and turn probability right.

rerun's entity filters only support a ``/**`` suffix (no ``robots/*/level``), so the plot views
list each robot by name; a runtime knows its own name, the swarm logger knows all of them. The
turn probability takes the values P_b / D, P_b and P_b M (2.5e-6, 0.0025 and 0.025 by default),
so its plot gets the range 0 to ``PROBABILITY_HEADROOM`` x P_b M: on the viewer's default
-1..1 axis all three lie on one flat line. The map view takes everything 2-D under the root, so
robots logged by other runtimes into the same recording appear there even when this layout does
not name them.

rerun is imported inside the functions: importing this module is free.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

#: The probability plot's top, as a multiple of P_b M (so the P_b M line is not on the frame).
PROBABILITY_HEADROOM = 1.1


def probability_range(max_turn_probability: float | None) -> tuple[float, float] | None:
    """The y range of the turn-probability plot, or None when P_b M is not known."""
    if max_turn_probability is None or not math.isfinite(max_turn_probability) or max_turn_probability <= 0:
        return None
    return 0.0, PROBABILITY_HEADROOM * float(max_turn_probability)


def robot_blueprint(robot_names: Sequence[str], *, prefix: str = "robots", max_turn_probability: float | None = None):
    """Layout for one or more runtimes: map | (level, probability, events / loop / gradient tabs).

    ``max_turn_probability`` (P_b M) fixes the probability plot's range at 0 .. 1.1 P_b M.
    """
    import rerun.blueprint as rrb

    names = list(robot_names)
    y_range = probability_range(max_turn_probability)
    axis = rrb.ScalarAxis(range=y_range, zoom_lock=False) if y_range else None

    def paths(suffix: str) -> list[str]:
        return [f"+ /{prefix}/{n}/{suffix}" for n in names] or [f"+ /{prefix}/**"]

    level = rrb.TimeSeriesView(name="sound level (sample, filtered, threshold)", origin="/", contents=paths("level/**"))
    probability = rrb.TimeSeriesView(
        name="turn probability per step", origin="/", contents=paths("probability"), axis_y=axis
    )
    details = rrb.Tabs(
        rrb.TextLogView(name="events", origin="/", contents=paths("events")),
        rrb.TimeSeriesView(name="gradient sign and action", origin="/", contents=paths("gradient") + paths("action")),
        rrb.TimeSeriesView(name="safety flags", origin="/", contents=paths("safety")),
        rrb.TimeSeriesView(name="loop timing", origin="/", contents=paths("loop/**")),
        rrb.TimeSeriesView(name="base (battery, link)", origin="/", contents=paths("base/**")),
    )
    right = rrb.Vertical(level, probability, details, row_shares=[2, 2, 2])
    return rrb.Blueprint(rrb.Horizontal(_map_view(), right, column_shares=[3, 2]), *_panels())


def swarm_blueprint():
    """Layout for a swarm run: the map, and the number of targets found over time."""
    import rerun.blueprint as rrb

    found = rrb.TimeSeriesView(name="targets found", origin="/", contents=["+ /targets/found_count"])
    return rrb.Blueprint(rrb.Horizontal(_map_view(), found, column_shares=[3, 1]), *_panels())


def _map_view():
    import rerun.blueprint as rrb

    return rrb.Spatial2DView(name="map (x, y in metres)", origin="/", contents=["+ /**"])


def _panels():
    """Side panels folded away; the time panel open and following the newest data (live view)."""
    import rerun.blueprint as rrb

    return (
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
        rrb.TimePanel(state="expanded", timeline="control_time", play_state="following"),
    )
