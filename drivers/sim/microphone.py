"""Simulated microphone: one sample of the simulated sound field per read, where the explorer is.

Config keys (``backends.microphone``): ``backend: sim``, ``dropouts`` (intervals with no samples,
to exercise the stale-sample safety rule). Samples are stamped with the loop clock's time.
Where the explorer is comes from the ``explorer`` pose source given to the constructor (the
runtime's assembly decides it: the world's body, or a real base's odometry in the world).
"""

from __future__ import annotations

from robot_runtime.core.clock import Clock
from robot_runtime.drivers.context import BackendContext, PoseSource
from robot_runtime.drivers.roles import Microphone, Sample
from robot_runtime.drivers.sim.config import SimMicrophoneConfig
from robot_runtime.drivers.sim.world import SimWorld, require_world


class SimMicrophone(Microphone):
    def __init__(self, world: SimWorld, clock: Clock, config: SimMicrophoneConfig, explorer: PoseSource | None) -> None:
        super().__init__()
        self.world = world
        self.clock = clock
        self.config = config
        self.explorer = explorer
        self._last: Sample | None = None
        self.delivered = 0

    @classmethod
    def from_config(
        cls, config: SimMicrophoneConfig | None, context: BackendContext, *, explorer: PoseSource | None = None
    ) -> SimMicrophone:
        return cls(require_world(context), context.clock, config or SimMicrophoneConfig(), explorer)

    def _in_dropout(self, t: float) -> bool:
        return any(start <= t < start + duration for start, duration in self.config.dropouts)

    def _read(self) -> Sample | None:
        now = self.clock.now()
        if self._last is not None and self._last.timestamp_s == now:
            return self._last  # one sample per instant, however often the loop asks
        if not self._in_dropout(now):
            self._last = Sample(self.world.sample_level(now, self.explorer), now)
            self.delivered += 1
        return self._last

    def stats(self) -> dict[str, int]:
        return {"samples": self.delivered}
