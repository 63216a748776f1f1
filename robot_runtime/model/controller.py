"""The chemotaxis controller of docs/model.md, array-first: one robot is a batch of size one.

Each control step it takes one sound sample per robot and the contact (bumper) state, and
returns a command (forward speed, turn rate) plus what it decided and why. It is pure: it never
reads a clock, sleeps or touches a device, and its randomness comes from injected NumPy
generators. The decision rules themselves live in ``chemotaxis_rules`` so compiled simulators
use the very same code.

Per step and robot:
1. add the sample to the current block; when ``block_size`` samples are in, the block mean
   becomes the filtered level A_f, its sign of change against the previous block mean becomes
   the gradient, and the turn probability P is recomputed; all three are held until the next
   block completes (before two blocks the gradient is 0, so P = P_b);
2. unless the robot is still rotating, it turns when a uniform draw is below P or on contact;
   the turn angle is Normal(180 deg, 90 deg) relative to the heading;
3. ``instant`` turns happen within one step (speed 0, rate = angle / dt); ``rotate`` turns stop
   forward motion and rotate by the wrapped angle at ``turn_rate_rad_s``, drawing no new turn
   until the rotation ends.

Random streams: with one generator the whole batch draws ``random(N)`` then
``standard_normal(N)`` each step; with a list of G generators robot group g (of N / G robots)
draws from generator g. One robot per generator therefore reproduces single-robot runs exactly.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from robot_runtime.core.errors import ConfigError
from robot_runtime.model import chemotaxis_rules as rules

FORWARD, TURNING, STOPPED = 0, 1, 2
ACTION_NAMES = ("forward", "turning", "stopped")


@dataclass(frozen=True)
class ControllerParams:
    """Everything the controller needs, already resolved to numbers (no distances to invert)."""

    speed_m_s: float
    threshold_level: float
    dt_s: float = 0.025
    block_size: int = 40
    p_base: float = 0.0025
    multiplier_m: float = 10.0
    divisor_d: float = 1000.0
    turn_mode: str = "instant"
    turn_rate_rad_s: float = math.pi
    turn_mean_rad: float = math.pi
    turn_std_rad: float = math.pi / 2

    def __post_init__(self) -> None:
        if self.turn_mode not in ("instant", "rotate"):
            raise ConfigError(f"turn_mode must be 'instant' or 'rotate', got {self.turn_mode!r}")
        if self.block_size < 1 or self.dt_s <= 0 or self.turn_rate_rad_s <= 0:
            raise ConfigError("block_size, dt_s and turn_rate_rad_s must be positive")


@dataclass
class ControllerOutput:
    """One step's result for every robot in the batch (arrays of shape (N,))."""

    forward_speed: np.ndarray
    turn_rate: np.ndarray
    filtered: np.ndarray
    gradient: np.ndarray
    probability: np.ndarray
    action: np.ndarray
    new_turn: np.ndarray
    block_completed: bool


class ChemotaxisController:
    """Stateful, pure controller for a batch of ``n_robots`` robots."""

    def __init__(
        self,
        params: ControllerParams,
        n_robots: int = 1,
        rng: np.random.Generator | Sequence[np.random.Generator] | None = None,
    ) -> None:
        self.params = params
        self.n = int(n_robots)
        if rng is None:
            raise ConfigError("the controller needs an injected random generator (rng=...)")
        if isinstance(rng, np.random.Generator):
            self._rngs = None
            self._rng = rng
        else:
            self._rngs = list(rng)
            if not self._rngs or self.n % len(self._rngs):
                raise ConfigError(f"{self.n} robots cannot be split evenly over {len(self._rngs)} random generators")
            self._group = self.n // len(self._rngs)
        n = self.n
        self._block_sum = np.zeros(n)
        self._block_count = 0
        self.previous_mean = np.full(n, np.nan)
        self.filtered = np.full(n, np.nan)
        self.gradient = np.zeros(n, dtype=np.int8)
        self.probability = np.full(n, params.p_base)
        self.rotation_left = np.zeros(n)
        self.turns = np.zeros(n, dtype=np.int64)
        self.steps = 0

    # The random draws of one step: uniform for the turn decision, normal for the angle.
    def _draw(self) -> tuple[np.ndarray, np.ndarray]:
        if self._rngs is None:
            return self._rng.random(self.n), self._rng.standard_normal(self.n)
        u = np.empty(self.n)
        z = np.empty(self.n)
        k = self._group
        for g, gen in enumerate(self._rngs):
            u[g * k : (g + 1) * k] = gen.random(k)
            z[g * k : (g + 1) * k] = gen.standard_normal(k)
        return u, z

    def update(self, levels: npt.ArrayLike, contact: npt.ArrayLike | None = None) -> ControllerOutput:
        """Advance one control step with one sample per robot and the contact flags."""
        p = self.params
        levels = np.broadcast_to(np.asarray(levels, dtype=float), (self.n,))
        contact = (
            np.zeros(self.n, dtype=bool)
            if contact is None
            else np.broadcast_to(np.asarray(contact, dtype=bool), (self.n,))
        )

        self._block_sum += levels
        self._block_count += 1
        block_completed = self._block_count == p.block_size
        if block_completed:
            mean = self._block_sum / p.block_size
            gradient, self.probability = rules.block_decision(
                mean, self.previous_mean, p.threshold_level, p.p_base, p.multiplier_m, p.divisor_d
            )
            self.gradient = gradient.astype(np.int8)
            self.previous_mean = mean
            self.filtered = mean
            self._block_sum = np.zeros(self.n)
            self._block_count = 0

        u, z = self._draw()
        rotating = self.rotation_left != 0.0
        new_turn = ~rotating & ((u < self.probability) | contact)
        self.turns += new_turn

        speed = np.where(rotating | new_turn, 0.0, p.speed_m_s)
        rate = np.zeros(self.n)
        angle = rules.wrap_angle(rules.turn_angle(z, p.turn_mean_rad, p.turn_std_rad))
        if p.turn_mode == "instant":
            rate = np.where(new_turn, angle / p.dt_s, 0.0)
        else:
            self.rotation_left = np.where(new_turn, angle, self.rotation_left)
            rate, self.rotation_left = rules.rotation_step(self.rotation_left, p.turn_rate_rad_s, p.dt_s)
        turning = rate != 0.0
        action = np.where(turning | new_turn, TURNING, FORWARD).astype(np.int8)
        self.steps += 1
        return ControllerOutput(
            speed,
            rate,
            self.filtered.copy(),
            self.gradient.copy(),
            self.probability.copy(),
            action,
            new_turn,
            block_completed,
        )
