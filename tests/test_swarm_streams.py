"""The kernel's random streams: the ziggurat is an exact standard normal, and the heading rotation is exact.

The ziggurat replaces Box-Muller for the motion noise only, so it must give the same distribution:
its tables must tile the curve (every layer the same area), and a large sample must pass a
Kolmogorov-Smirnov test, hit the tail beyond R as often as the normal does, and have the normal's
moments. The kernel turns a driving robot's cosine and sine of the heading by a rotation through
the noise angle; it must equal the library's cosine and sine to a few units in the last place.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np
import pytest
from scipy import stats

from robot_runtime.swarm import kernel, streams


@nb.njit
def _draw(seed, n):
    out = np.empty(n)
    s = np.uint64(seed)
    for k in range(n):
        out[k], s = streams.ziggurat(s)
    return out


def test_the_ziggurat_layers_tile_the_normal_curve():
    x, v = streams.ZIG_X, streams.ZIG_AREA
    f = np.exp(-0.5 * x * x)
    # Layer i >= 1 is the box [0, x_i] x [f(x_i), f(x_{i-1})] (x_0 = 0, f = 1); each has area v.
    areas = x[1:] * (np.concatenate([[1.0], f[1:-1]]) - f[1:])
    np.testing.assert_allclose(areas, v, rtol=1e-11)
    # The base layer: the box under f(R) plus the tail beyond R, also v.
    assert x[-1] * f[-1] + math.sqrt(math.pi / 2) * math.erfc(x[-1] / math.sqrt(2)) == pytest.approx(v, rel=1e-15)
    # The sure part of each layer is the box under the next layer up, so below the curve.
    assert np.all(streams.ZIG_KI[2:] * streams.ZIG_WI[2:] <= x[1:-1] * (1 + 1e-15))


def test_the_ziggurat_draws_standard_normals():
    z = _draw(12345, 2_000_000)
    assert stats.kstest(z, "norm").pvalue > 1e-3
    assert abs(z.mean()) < 5 / math.sqrt(len(z))
    assert z.var() == pytest.approx(1.0, abs=5 * math.sqrt(2 / len(z)))
    assert abs(stats.skew(z)) < 5 * math.sqrt(6 / len(z))
    assert abs(stats.kurtosis(z)) < 5 * math.sqrt(24 / len(z))
    # The tail beyond R (the rarely taken exponential branch) as often as for the normal itself.
    tail = np.abs(z) > streams.ZIG_R
    expected = 2 * stats.norm.sf(streams.ZIG_R) * len(z)
    assert abs(tail.sum() - expected) < 5 * math.sqrt(expected)
    assert (z[tail] > 0).mean() == pytest.approx(0.5, abs=0.1)


def test_a_stream_replays_and_streams_differ():
    np.testing.assert_array_equal(_draw(7, 1000), _draw(7, 1000))
    assert abs(np.corrcoef(_draw(7, 10000), _draw(8, 10000))[0, 1]) < 0.05


@pytest.mark.parametrize("angle", [0.0, 1e-9, -0.003, 0.055, -0.2, 0.25, -0.26, 0.7, 3.0])
def test_the_heading_rotation_equals_the_library_cosine_and_sine(angle):
    for h in (0.0, 0.4, -2.0, 3.1):
        c, s = kernel._rotate(math.cos(h), math.sin(h), angle)
        assert c == pytest.approx(math.cos(h + angle), abs=1e-15)
        assert s == pytest.approx(math.sin(h + angle), abs=1e-15)
