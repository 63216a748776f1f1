"""Simulated speaker: its volume scales the source term of the simulated sound field.

Config keys (``backends.speaker``): ``backend: sim``; it plays at the world's configured volume
(``nest.volume``) unless told otherwise. Stopped, the field is ambient only.
"""

from __future__ import annotations

from robot_runtime.drivers.context import BackendContext
from robot_runtime.drivers.roles import Speaker
from robot_runtime.drivers.sim.config import SimSpeakerConfig
from robot_runtime.drivers.sim.world import SimWorld, require_world


class SimSpeaker(Speaker):
    def __init__(self, world: SimWorld, volume: float = 1.0) -> None:
        super().__init__()
        self.world = world
        self._volume = volume
        self.world.volume = 0.0  # silent until started, like a real speaker

    @classmethod
    def from_config(cls, config: SimSpeakerConfig | None, context: BackendContext) -> SimSpeaker:
        world = require_world(context)
        return cls(world, world.settings.volume)

    def _start(self) -> None:
        self.world.volume = self._volume

    def _stop(self) -> None:
        self.world.volume = 0.0

    def _apply_volume(self, volume: float) -> None:
        if self.playing:
            self.world.volume = volume
