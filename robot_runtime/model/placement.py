"""Where simulated robots start: uniformly over the area of an annulus around the nest.

The paper does not give the start; the project's default (docs/model.md) is 0.5 to 3 m from the
nest with random headings. Uniform over the annulus's area (radius = sqrt of a uniform draw
between the squared bounds) is what reproduces the paper's tables; the single-robot world and the
swarm simulator both place robots with this one function, so the same seed and settings start a
robot in the same place in either.
"""

from __future__ import annotations

import math

import numpy as np

from robot_runtime.core.geometry import Real
from robot_runtime.model.walls import Wall


def start_poses(
    rng: np.random.Generator,
    n: int,
    nest_xy: tuple[Real, Real],
    min_m: float,
    max_m: float,
    wall: Wall | None = None,
    body_radius_m: float = 0.0,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``n`` start poses (x, y, heading arrays); a ``wall`` (``walls.Wall``) keeps them inside it.

    Draw order (fixed, so seeds stay meaningful): radii, bearings, then headings.
    """
    r = np.sqrt(rng.uniform(min_m * min_m, max_m * max_m, n))
    a = rng.uniform(0.0, 2.0 * math.pi, n)
    x, y = float(nest_xy[0]) + r * np.cos(a), float(nest_xy[1]) + r * np.sin(a)
    if wall is not None:
        x, y, _ = wall.confine(x, y, body_radius_m)
    heading = rng.uniform(-math.pi, math.pi, n)
    return np.asarray(x, float), np.asarray(y, float), heading
