"""The nest's sound field: mean level A(d) = A0 exp(-alpha d) + Ae and its multiplicative noise.

Units: a linear microphone level (the RMS of the samples on the robot's own scale), not dB.
All functions accept scalars or NumPy arrays. The speaker volume scales the source term only;
ambient noise Ae is there whether the nest plays or not.

The mean level is written once, as plain functions of numbers (``mean_level`` and the two parts it
is made of), so the compiled swarm kernel compiles the very same code that ``SoundModel.level``
runs; the kernel advances ``attenuation`` incrementally between steps and adds the rest with
``level_from_attenuation``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from robot_runtime.core.errors import ConfigError
from robot_runtime.core.geometry import Real
from robot_runtime.core.schema import spec


def attenuation(distance_m: Real, alpha_per_m: Real) -> Real:
    """exp(-alpha d): the fraction of the source level left at ``distance_m``."""
    return np.exp(-alpha_per_m * distance_m)


def level_from_attenuation(attenuation_factor: Real, A0: Real, Ae: Real, volume: Real) -> Real:
    """volume A0 exp(-alpha d) + Ae, given exp(-alpha d)."""
    return volume * A0 * attenuation_factor + Ae


def mean_level(distance_m: Real, A0: Real, alpha_per_m: Real, Ae: Real, volume: Real) -> Real:
    """A(d) = volume A0 exp(-alpha d) + Ae (NumPy arrays, or plain floats in compiled code)."""
    return level_from_attenuation(attenuation(distance_m, alpha_per_m), A0, Ae, volume)


@dataclass(frozen=True)
class SoundModel:
    """Parameters of the fitted sound model (defaults: the paper's TurtleBot2 fit)."""

    A0: float = spec(140.5193, gt=0, doc="source level above ambient at the speaker (level units)")
    alpha_per_m: float = spec(0.1193, gt=0, doc="attenuation rate (1/m)")
    Ae: float = spec(48.1824, ge=0, doc="ambient level far from the nest (level units)")
    sigma: float = spec(0.06, ge=0, lt=1, doc="relative noise: std/mean of one sample")

    def level(self, distance_m: Real, volume: Real = 1.0) -> Real:
        """Mean level at ``distance_m`` metres with the speaker at ``volume`` (0..1)."""
        return mean_level(np.asarray(distance_m, float), self.A0, self.alpha_per_m, self.Ae, volume)

    def distance(self, level: Real) -> np.ndarray:
        """Inverse of ``level``: d = -ln((A - Ae) / A0) / alpha.

        Levels at or below ambient have no finite distance and give ``inf``; levels above A(0)
        give a negative distance (the sample was louder than the model's source).
        """
        excess = np.asarray(level, float) - self.Ae
        with np.errstate(divide="ignore", invalid="ignore"):
            d = -np.log(excess / self.A0) / self.alpha_per_m
        return np.where(excess > 0, d, np.inf)

    def threshold(self, work_area_radius_m: float) -> float:
        """A_th = A(d_c): the level at the edge of the work area."""
        return float(self.level(work_area_radius_m))

    def sample(self, distance_m: Real, rng: np.random.Generator, volume: Real = 1.0) -> Real:
        """Noisy samples A_i = A(d) (1 - e), e ~ Normal(0, sigma), one per distance given."""
        mean = self.level(distance_m, volume)
        return mean * (1.0 - self.sigma * rng.standard_normal(np.shape(mean)))

    def validate(self) -> None:
        if not math.isfinite(self.A0 + self.alpha_per_m + self.Ae + self.sigma):
            raise ConfigError("sound model parameters must be finite numbers")
