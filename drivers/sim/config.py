"""Settings of the simulated backends (imports nothing heavy; used to validate configs).

``backends.base: {backend: sim, max_speed_m_s, max_turn_rate_rad_s}``;
``backends.microphone: {backend: sim, dropouts: [[start_s, duration_s], ...]}``;
``backends.speaker: {backend: sim}``.
"""

from __future__ import annotations

from dataclasses import dataclass

from robot_runtime.core.errors import ConfigError
from robot_runtime.core.schema import spec


@dataclass(frozen=True)
class SimBaseConfig:
    max_speed_m_s: float = spec(2.0, gt=0, doc="hard speed limit of the simulated base (m/s)")
    max_turn_rate_rad_s: float = spec(1e6, gt=0, doc="hard turn-rate limit; large so instant turns fit in one step")


@dataclass(frozen=True)
class SimMicrophoneConfig:
    dropouts: tuple[tuple[float, float], ...] = spec(
        (), doc="[start_s, duration_s] intervals during which the microphone delivers nothing"
    )

    def validate(self) -> None:
        for start, duration in self.dropouts:
            if start < 0 or duration <= 0:
                raise ConfigError(
                    f"dropout [{start}, {duration}] needs start >= 0 and duration > 0",
                    key="backends.microphone.dropouts",
                )


@dataclass(frozen=True)
class SimSpeakerConfig:
    pass
