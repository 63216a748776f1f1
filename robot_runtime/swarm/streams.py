"""The compiled kernel's random streams: one SplitMix64 generator per robot, and the draws made from it.

A stream is one ``uint64`` of state (the kernel keeps one per robot and purpose), so every robot
draws on its own stream and a run gives the same numbers alone, in any batch, on any thread or
worker. Every draw takes the state and returns (value, new state): a function that takes the
state array would, inlined by Numba, reference-count the array at every call, which costs more
than the draw.

Two normal samplers, both exact in distribution:

- ``box_muller`` (two uniforms, a log, a root and a cosine; about 50 ns) draws the block means and
  the turn angles. It is the sampler those draws have always used, so runs without motion noise
  keep their numbers, bit for bit.
- ``ziggurat`` (Marsaglia and Tsang's method with 256 layers, the layout NumPy uses) draws the
  motion noise, one normal per robot and step: 98.8 % of the draws cost one 64-bit draw, a table
  look-up, a multiply and a compare; the rest fall to ``_ziggurat_edge`` (an exact rejection step
  on the layer's edge, or the tail beyond R by Marsaglia's exponential method).
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from robot_runtime.swarm.kernel_cache import CACHE

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_MIX1 = np.uint64(0xBF58476D1CE4E5B9)
_MIX2 = np.uint64(0x94D049BB133111EB)
_S30, _S27, _S31, _S11, _ONE = np.uint64(30), np.uint64(27), np.uint64(31), np.uint64(11), np.uint64(1)
NEVER = 1 << 60  # a turn time that never comes (turn probability 0)


def _ziggurat_tables(layers: int = 256, r: float = 3.6541528853610088):
    """(KI, WI, FI) for the 256-layer ziggurat of exp(-x^2 / 2) with 52-bit magnitudes.

    ``r`` is the right edge of the base layer, the root for 256 layers of equal area ``v`` (the
    base layer is the box [0, r] x [0, f(r)] plus the tail beyond r). Layer i >= 1 is the box
    [0, x_i] x [f(x_i), f(x_{i-1})]; a draw in the box left of x_{i-1} is under the curve for sure
    (KI, the fast path), otherwise one comparison with f decides.
    """
    f = lambda x: math.exp(-0.5 * x * x)  # noqa: E731
    v = r * f(r) + math.sqrt(math.pi / 2.0) * math.erfc(r / math.sqrt(2.0))
    x = np.zeros(layers)
    x[layers - 1] = r
    for i in range(layers - 1, 1, -1):
        x[i - 1] = math.sqrt(-2.0 * math.log(v / x[i] + f(x[i])))
    m = 2.0**52
    q = v / f(r)  # the base layer as one box of area v: [0, q] x [0, f(r)]
    ki = np.zeros(layers, np.int64)
    wi = np.zeros(layers)
    fi = np.zeros(layers)
    ki[0], wi[0], fi[0] = int(r / q * m), q / m, 1.0
    for i in range(1, layers):
        ki[i] = int(x[i - 1] / x[i] * m)
        wi[i] = x[i] / m
        fi[i] = f(x[i])
    return ki, wi, fi, v, x


ZIG_KI, ZIG_WI, ZIG_FI, ZIG_AREA, ZIG_X = _ziggurat_tables()
ZIG_R = float(ZIG_X[-1])
_ZIG_INV_R = 1.0 / ZIG_R
_LOW8, _S8, _S12 = np.uint64(0xFF), np.uint64(8), np.uint64(12)


@nb.njit(cache=CACHE, inline="always")
def _mix(s):
    """SplitMix64's output function of the state ``s``."""
    z = (s ^ (s >> _S30)) * _MIX1
    z = (z ^ (z >> _S27)) * _MIX2
    return z ^ (z >> _S31)


@nb.njit(cache=CACHE, inline="always")
def uniform(s):
    """Uniform on (0, 1] from a stream's state ``s``: returns (uniform, new state)."""
    s += _GOLDEN
    return ((_mix(s) >> _S11) + _ONE) * (1.0 / 9007199254740992.0), s


@nb.njit(cache=CACHE, inline="always")
def box_muller(s):
    """A standard normal by Box and Muller (the block means and turn angles): returns (normal, new state)."""
    u1, s = uniform(s)
    u2, s = uniform(s)
    return math.sqrt(-2.0 * math.log(u1)) * math.cos(2.0 * math.pi * u2), s


@nb.njit(cache=CACHE, inline="always")
def _ziggurat_box(r):
    """One 64-bit draw as (layer, magnitude, point): the layer from the low 8 bits, the sign from bit 8,
    a 52-bit magnitude from the top bits; the point is the signed magnitude scaled to the layer's box.

    Integers are converted as int64 (one instruction; a uint64 conversion is several) and the sign
    is a multiplication, not a branch that would be mispredicted half of the time.
    """
    layer = np.int64(r & _LOW8)
    rabs = np.int64(r >> _S12)
    sign = 1.0 - 2.0 * np.int64((r >> _S8) & _ONE)
    return layer, rabs, sign * (rabs * ZIG_WI[layer])


@nb.njit(cache=CACHE)
def _ziggurat_edge(s, layer, x):
    """The ziggurat's slow part: ``x`` fell outside the sure part of ``layer``; loop until a draw is accepted.

    Returns (normal, new state).
    """
    while True:
        if layer == 0:
            # The tail beyond R (Marsaglia 1964): R + e1 / R, accepted when 2 e2 > (e1 / R)^2.
            while True:
                u1, s = uniform(s)
                u2, s = uniform(s)
                t = -math.log(u1) * _ZIG_INV_R
                if -2.0 * math.log(u2) > t * t:
                    return (-(ZIG_R + t) if x < 0.0 else ZIG_R + t), s
        u, s = uniform(s)
        if ZIG_FI[layer] + (ZIG_FI[layer - 1] - ZIG_FI[layer]) * u < math.exp(-0.5 * x * x):
            return x, s
        s += _GOLDEN
        layer, rabs, x = _ziggurat_box(_mix(s))
        if rabs < ZIG_KI[layer]:
            return x, s


@nb.njit(cache=CACHE, inline="always")
def ziggurat(s):
    """A standard normal by the ziggurat from a stream's state ``s``: returns (normal, new state).

    The motion noise (one draw per robot and step). One 64-bit draw gives the layer, the sign and
    a 52-bit magnitude (``_ziggurat_box``).
    """
    s += _GOLDEN
    layer, rabs, x = _ziggurat_box(_mix(s))
    if rabs >= ZIG_KI[layer]:
        x, s = _ziggurat_edge(s, layer, x)
    return x, s


@nb.njit(cache=CACHE, inline="always")
def geometric(s, p):
    """Trials up to and including the first success, success probability ``p`` per trial: (trials, new state)."""
    if p >= 1.0:
        return 1, s
    if p <= 0.0:
        return NEVER, s
    u, s = uniform(s)
    g = math.floor(math.log(u) / math.log1p(-p))
    return (NEVER if g >= NEVER else int(g) + 1), s
