"""Simulated speaker: its volume scales the source term of the simulated sound field.

Config keys (``backends.speaker``): ``backend: sim``. Stopped, the field is ambient only.
"""

from __future__ import annotations

from drivers.roles import Speaker


class SimSpeaker(Speaker):
    def __init__(self, world) -> None:
        super().__init__()
        self.world = world
        self.world.volume = 0.0  # silent until started, like a real speaker

    @classmethod
    def from_config(cls, config, context) -> SimSpeaker:
        speaker = cls(context.world)
        speaker._volume = context.runtime_config.nest.volume if context.runtime_config else 1.0
        return speaker

    def _start(self) -> None:
        self.world.volume = self._volume

    def _stop(self) -> None:
        self.world.volume = 0.0

    def _apply_volume(self, volume: float) -> None:
        if self.playing:
            self.world.volume = volume
