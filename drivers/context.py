"""What the backends of one robot share, fixed before any of them is opened.

``BackendContext`` is frozen and built in one place (``robot_runtime.app.robot.make_context``):
the loop's clock, the run's random streams, the control period and the simulated world (``None``
when no simulated backend is used). No backend writes to it, so backends can be opened in any
order. ``PoseSource`` is the one thing a backend may need that another backend provides (a
simulated microphone hears the field where the explorer is); the assembly passes it to that
backend's constructor.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Protocol

import numpy as np

from robot_runtime.core.clock import Clock
from robot_runtime.core.geometry import Pose

if TYPE_CHECKING:
    # For the type only: the hardware drivers import this module and must not load the simulated
    # backends (the import contracts skip imports made for the type checker).
    from robot_runtime.drivers.sim.world import SimWorld

#: The seed key of the simulated world's generator: older than the purpose names below, kept so
#: that a seed gives the same start pose and sound noise it always gave.
_WORLD_KEY = (1,)


@dataclass(frozen=True)
class RandomStreams:
    """The run's random generators, one per purpose, each derived from the run seed alone.

    ``rng("controller")`` is the generator of that purpose (the same object on every call);
    drawing from one never shifts another, so adding a backend cannot change a run's numbers.
    """

    seed: int
    _made: dict[tuple[int, ...], np.random.Generator] = field(
        default_factory=dict, init=False, repr=False, compare=False
    )

    def __call__(self, purpose: str) -> np.random.Generator:
        return self._stream(tuple(ord(c) for c in purpose))

    @property
    def world(self) -> np.random.Generator:
        """The simulated world's generator (its start pose, then its sound noise)."""
        return self._stream(_WORLD_KEY)

    def _stream(self, key: tuple[int, ...]) -> np.random.Generator:
        if key not in self._made:
            self._made[key] = np.random.default_rng(np.random.SeedSequence([self.seed, *key]))
        return self._made[key]


class PoseSource(Protocol):
    """Where the explorer is now, in the simulated world's frame."""

    def pose(self) -> Pose: ...


@dataclass(frozen=True)
class BackendContext:
    """Everything several backends of one robot share; passed to every backend's ``from_config``."""

    clock: Clock
    rng: RandomStreams
    control_period_s: float
    #: The simulated world the simulated backends live in, or None when no backend is simulated.
    world: SimWorld | None = None

    @property
    def has_world(self) -> bool:
        return self.world is not None
