"""The one frame every logged, summarised and streamed pose is in, decided once per run.

A simulated base drives the simulated world's body, so its pose is the world's own (frame
``world``, source ``simulated world``). A real base (a Kobuki, the Kobuki emulator) reports
odometry from where it was switched on; it is placed in the world at a start pose when the
runtime knows one: the simulated world's start (the emulator in a simulated sound field) or the
operator's measured ``world.start_pose`` (``--start-pose``, relative to the nest). Without either
the world is unknown: poses stay in the odometry frame (frame ``odometry``) and nothing about the
distance from the nest can be said. The raw odometry is always logged beside the world pose.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from robot_runtime.core.geometry import Pose, compose

WORLD = "world"
ODOMETRY = "odometry"


@dataclass(frozen=True)
class Frame:
    """Where a base's odometry sits in the world, and whether the nest's position is known there."""

    name: str  # WORLD or ODOMETRY (the world is unknown)
    source: str  # how the world pose is known: simulated world, simulated start pose, operator's start pose
    origin: Pose | None = None  # the odometry's zero in the world frame; None: odometry is the world already
    nest_xy_m: tuple[float, float] | None = None  # a stationary nest the frame knows (no simulated world)

    @property
    def world_known(self) -> bool:
        return self.name == WORLD

    def to_world(self, odometry: Pose) -> Pose:
        """The world pose of an odometry reading (the reading itself when the world is unknown)."""
        return odometry if self.origin is None else compose(self.origin, odometry)

    def describe(self) -> dict:
        """The frame as the run's meta data declares it."""
        out: dict[str, object] = {"name": self.name, "source": self.source}
        if self.origin is not None:
            out["odometry_origin"] = [self.origin.x_m, self.origin.y_m, math.degrees(self.origin.heading_rad)]
        if self.nest_xy_m is not None:
            out["nest_xy_m"] = list(self.nest_xy_m)
        if not self.world_known:
            out["note"] = (
                "no start pose and no simulated world: poses are raw odometry and the nest's "
                "position is unknown, so distances from the nest are unknown"
            )
        return out


#: A simulated base: its odometry is the world's truth.
SIMULATED = Frame(WORLD, "simulated world")


def base_frame(
    odometry_in_world: bool,
    simulated_start: Pose | None,
    operator_start: Pose | None,
    nest_xy_m: tuple[float, float],
    nest_stationary: bool,
) -> Frame:
    """The frame of one run: see the module docstring for the order of the cases."""
    if odometry_in_world:
        return SIMULATED
    if simulated_start is not None:  # the simulated world knows the nest itself
        return Frame(WORLD, "simulated start pose + odometry", simulated_start)
    if operator_start is not None:
        # A moving nest's position is known only to the nest robot (its own log, joined by time).
        return Frame(
            WORLD,
            "operator's start pose + odometry",
            operator_start,
            (nest_xy_m[0], nest_xy_m[1]) if nest_stationary else None,
        )
    return Frame(ODOMETRY, "odometry only (no start pose)")
