"""Simulated base: unicycle kinematics in the ``SimWorld``, bumper at walls and the nest.

Config keys (``backends.base``): ``backend: sim``, ``max_speed_m_s``, ``max_turn_rate_rad_s``.
It drives the world's own body; its odometry is perfect (the true pose, already in the world's
frame); cliff and wheel drop never trigger.
"""

from __future__ import annotations

from robot_runtime.core.clock import Clock
from robot_runtime.drivers.context import BackendContext
from robot_runtime.drivers.roles import Base, BaseLimits, BaseState
from robot_runtime.drivers.sim.config import SimBaseConfig
from robot_runtime.drivers.sim.world import SimWorld, require_world


class SimBase(Base):
    odometry_in_world_frame = True

    def __init__(self, world: SimWorld, clock: Clock, limits: BaseLimits) -> None:
        super().__init__(limits)
        self.world = world
        self.clock = clock

    @classmethod
    def from_config(cls, config: SimBaseConfig | None, context: BackendContext) -> SimBase:
        config = config or SimBaseConfig()
        return cls(require_world(context), context.clock, BaseLimits(config.max_speed_m_s, config.max_turn_rate_rad_s))

    def _send_velocity(self, speed_m_s: float, turn_rate_rad_s: float) -> None:
        self.world.set_command(speed_m_s, turn_rate_rad_s, self.clock.now())

    def _read_state(self) -> BaseState:
        self.world.advance_to(self.clock.now())
        return BaseState(pose=self.world.true_pose(), bumper=self.world.take_bumper())
