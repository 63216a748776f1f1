"""The default rerun viewer layout: the map on the left, the sound level and turn probability right.

rerun's entity filters only support a ``/**`` suffix (no ``robots/*/level``), so the plot views
list each robot by name. A runtime knows its own name; the swarm logger knows all of them.
The map view takes everything 2-D under the root, so robots logged by other runtimes into the
same recording appear there even when this layout does not name them.

rerun is imported inside the functions: importing this module is free.
"""

from __future__ import annotations

from collections.abc import Sequence


def robot_blueprint(robot_names: Sequence[str], *, prefix: str = "robots"):
    """Layout for one or more runtimes: map | (level, probability, events / loop / gradient tabs)."""
    import rerun.blueprint as rrb

    names = list(robot_names)

    def paths(suffix: str) -> list[str]:
        return [f"+ /{prefix}/{n}/{suffix}" for n in names] or [f"+ /{prefix}/**"]

    level = rrb.TimeSeriesView(name="sound level (sample, filtered, threshold)", origin="/",
                               contents=paths("level/**"))
    probability = rrb.TimeSeriesView(name="turn probability", origin="/", contents=paths("probability"))
    details = rrb.Tabs(
        rrb.TextLogView(name="events", origin="/", contents=paths("events")),
        rrb.TimeSeriesView(name="gradient sign and action", origin="/",
                           contents=paths("gradient") + paths("action")),
        rrb.TimeSeriesView(name="safety flags", origin="/", contents=paths("safety")),
        rrb.TimeSeriesView(name="loop timing", origin="/", contents=paths("loop/**")),
        rrb.TimeSeriesView(name="base (battery, link)", origin="/", contents=paths("base/**")),
    )
    right = rrb.Vertical(level, probability, details, row_shares=[2, 2, 2])
    return rrb.Blueprint(rrb.Horizontal(_map_view(), right, column_shares=[3, 2]), *_panels())


def swarm_blueprint(*, prefix: str = "robots"):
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

    return (rrb.BlueprintPanel(state="collapsed"), rrb.SelectionPanel(state="collapsed"),
            rrb.TimePanel(state="expanded", timeline="control_time", play_state="following"))
