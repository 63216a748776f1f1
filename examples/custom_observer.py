"""One simulated robot through the real control loop, watched by an observer of your own.

Run from the repository root: ``python examples/custom_observer.py``. An observer receives
``on_start(RunInfo)``, one ``StepRecord`` per control step (pose, nest position, level,
probability, flags, command, events) and ``on_finish(summary)``; it cannot change what the robot
does. This one measures how far the explorer strays from a nest driving along a line.
"""

import math

from robot_runtime import api


class Distances(api.RunObserver):
    """Distance from the nest at every step, and the turns the controller started."""

    def __init__(self) -> None:
        self.distances: list[float] = []
        self.turns = 0
        self.events: list[str] = []

    def on_step(self, record: api.StepRecord) -> None:
        self.distances.append(math.hypot(record.x_m - record.nest_x_m, record.y_m - record.nest_y_m))
        self.turns += record.new_turn
        self.events += record.events


def main() -> None:
    watch = Distances()
    summary = api.run_robot(
        overrides=["nest.motion=line", "nest.speed_fraction=0.125"], duration_s=300, seed=2, observers=[watch]
    )
    far = sum(d > 14 for d in watch.distances) / len(watch.distances)
    print(f"{summary['steps']} steps, {watch.turns} turns (the loop counted {summary['turns']})")
    print(
        f"mean distance {sum(watch.distances) / len(watch.distances):.2f} m, "
        f"beyond 14 m {far:.1%} of the time, {len(watch.events)} events"
    )


if __name__ == "__main__":
    main()
