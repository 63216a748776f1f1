"""The chemotaxis decision rules (docs/model.md) as pure arithmetic: the one source of the rules.

These functions are the controller's logic. They work unchanged on Python floats, NumPy scalars
and NumPy arrays, and they use only arithmetic and comparisons so Numba can compile them as they
are (``numba.njit(turn_probability)``). The robot's controller (``model.controller``) and the
swarm simulator's compiled kernel (``swarm/kernel.py``) call these same functions, so the rules
themselves cannot differ between them. The state machine around the rules is written twice,
though: ``ChemotaxisController.update`` and the kernel's ``_decide`` each keep the block sums, the
held P, when the next turn is due and the rotation left, and the kernel draws differently (a block
mean as one Gaussian, turn times as geometric gaps), so the two agree in distribution, not number
for number. ``tests/test_swarm_kernel.py`` checks that agreement against the plain swarm path,
which runs the controller.

Selections are written as ``flag * a + (1 - flag) * b`` rather than ``1 + flag * (a - 1)`` so that
the selected value is exactly ``a`` (P is exactly P_b * M, not P_b * (1 + (M - 1))).
"""

from __future__ import annotations

from robot_runtime.core.geometry import RealT as R
from robot_runtime.core.geometry import wrap_angle

__all__ = ["wrap_angle"]  # re-exported: the kernel compiles it with the rules

# R: one robot's value (a float, as the compiled kernel passes it) or every robot's (an array, as
# the controller passes it); the parameters of the rules are plain numbers either way.


def block_gradient(new_mean: R, previous_mean: R) -> R:
    """Sign of the change between two block means: +1 rising, -1 falling, 0 equal or unknown.

    A NaN previous mean (fewer than two blocks so far) compares false both ways and gives 0.
    """
    return (new_mean > previous_mean) * 1 - (new_mean < previous_mean) * 1


def turn_probability(
    filtered_level: R, threshold_level: float, gradient: R, p_base: float, multiplier_m: float, divisor_d: float
) -> R:
    """P = P_b, or below the threshold P_b * M when falling and P_b / D when rising.

    A NaN filtered level (no block completed yet) compares false and gives P_b.
    """
    below = filtered_level < threshold_level
    falling = below * (gradient < 0)
    rising = below * (gradient > 0)
    factor = falling * multiplier_m + (1 - falling) * 1.0
    divisor = rising * divisor_d + (1 - rising) * 1.0
    probability: R = p_base * factor / divisor  # (NumPy types arithmetic on arrays of any dtype as Any)
    return probability


def turn_angle(standard_normal: R, mean_rad: float, std_rad: float) -> R:
    """A random turn relative to the heading: Normal(mean, std) from one standard normal draw."""
    angle: R = mean_rad + std_rad * standard_normal
    return angle


def block_decision(
    new_mean: R, previous_mean: R, threshold_level: float, p_base: float, multiplier_m: float, divisor_d: float
) -> tuple[R, R]:
    """What a completed block decides: (gradient against the previous block, held P).

    The controller and the swarm kernel both call this when a block of samples completes, so the
    order of the two rules (gradient first, then P from the new mean and that gradient) is written
    once.
    """
    gradient = block_gradient(new_mean, previous_mean)
    return gradient, turn_probability(new_mean, threshold_level, gradient, p_base, multiplier_m, divisor_d)


def rotation_step(rotation_left_rad: R, turn_rate_rad_s: float, dt_s: float) -> tuple[R, R]:
    """One step of an in-place rotation: (turn rate this step, rotation still left after it).

    The robot rotates at ``turn_rate_rad_s`` towards the remaining angle; the last step turns
    exactly what is left (rate = left / dt). Nothing left gives rate 0.
    """
    step = turn_rate_rad_s * dt_s
    last = abs(rotation_left_rad) <= step
    sign = (rotation_left_rad > 0) * 1.0 - (rotation_left_rad < 0) * 1.0
    rate = last * (rotation_left_rad / dt_s) + (1 - last) * (sign * turn_rate_rad_s)
    left = (1 - last) * (rotation_left_rad - sign * step)
    return rate, left
