"""The chemotaxis controller pinned to docs/model.md: filter, probabilities, turns, batching."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from robot_runtime.model.controller import FORWARD, TURNING, ChemotaxisController, ControllerParams

P_B, M, D = 0.0025, 10.0, 1000.0
TH = 150.0


def params(**kw) -> ControllerParams:
    base = dict(speed_m_s=0.6, threshold_level=TH, p_base=P_B, multiplier_m=M, divisor_d=D)
    base.update(kw)
    return ControllerParams(**base)


def feed_blocks(ctrl, block_levels, n=40):
    """Feed constant-level blocks; return the probability seen at every step."""
    seen = []
    for level in block_levels:
        for _ in range(n):
            seen.append(float(ctrl.update([level]).probability[0]))
    return np.array(seen)


def test_probability_before_two_blocks_is_base():
    ctrl = ChemotaxisController(params(), 1, np.random.default_rng(0))
    seen = feed_blocks(ctrl, [100.0])  # one block, below threshold: still no gradient
    assert np.all(seen == P_B)
    assert ctrl.gradient[0] == 0


@pytest.mark.parametrize(
    ("levels", "expected"),
    [
        ([120.0, 110.0], P_B * M),  # below threshold, falling
        ([110.0, 120.0], P_B / D),  # below threshold, rising
        ([110.0, 110.0], P_B),  # below threshold, flat
        ([170.0, 160.0], P_B),  # above threshold, falling
        ([160.0, 170.0], P_B),  # above threshold, rising
    ],
)
def test_probability_exact_values(levels, expected):
    ctrl = ChemotaxisController(params(), 1, np.random.default_rng(0))
    feed_blocks(ctrl, levels)
    assert ctrl.probability[0] == expected  # exactly, not approximately


def test_probability_changes_only_at_block_boundaries():
    ctrl = ChemotaxisController(params(), 1, np.random.default_rng(1))
    rng = np.random.default_rng(2)
    probs, completed = [], []
    for _ in range(40 * 12):
        out = ctrl.update([rng.uniform(80, 200)])
        probs.append(float(out.probability[0]))
        completed.append(out.block_completed)
    probs = np.array(probs)
    changes = np.nonzero(np.diff(probs))[0] + 1
    assert len(changes) > 0
    assert all(completed[i] for i in changes)
    assert all(i % 40 == 39 for i in changes)  # the 40th, 80th... sample closes a block


def test_block_mean_uses_only_its_own_block():
    ctrl = ChemotaxisController(params(), 1, np.random.default_rng(0))
    for i in range(40):
        ctrl.update([float(i)])
    assert ctrl.filtered[0] == pytest.approx(np.mean(np.arange(40.0)))
    for i in range(40):
        out = ctrl.update([100.0 + i])
        if i < 39:
            assert out.filtered[0] == pytest.approx(19.5)  # held between blocks
    assert ctrl.filtered[0] == pytest.approx(100 + 19.5)
    assert ctrl.gradient[0] == 1


def test_turn_angle_distribution():
    # Every step a contact turn: angles are Normal(180 deg, 90 deg) relative to the heading.
    p = params(turn_mode="instant")
    ctrl = ChemotaxisController(p, 20000, np.random.default_rng(123))
    out = ctrl.update(np.full(20000, 170.0), np.ones(20000, bool))
    assert out.new_turn.all() and (out.forward_speed == 0).all()
    wrapped = out.turn_rate * p.dt_s  # the instant turn is applied within one step
    # Undo the wrap: heading change modulo 2 pi is what matters, so compare on the circle to the
    # unwrapped Normal(pi, pi/2) via a draw of the same normals.
    z = np.random.default_rng(123)
    z.random(20000)
    normals = z.standard_normal(20000)
    unwrapped = math.pi + math.pi / 2 * normals
    assert np.allclose(np.mod(wrapped - unwrapped + math.pi, 2 * math.pi) - math.pi, 0, atol=1e-9)
    deg = np.degrees(unwrapped)
    assert abs(deg.mean() - 180) < 2.0
    assert abs(deg.std() - 90) < 2.0
    assert stats.kstest(normals, "norm").pvalue > 0.01


def test_turn_angle_statistics_from_rotations():
    # Rotate mode: the total rotation of each turn equals the wrapped Normal(180, 90) draw.
    p = params(turn_mode="rotate", turn_rate_rad_s=math.pi, p_base=0.0)
    n = 5000
    ctrl = ChemotaxisController(p, n, np.random.default_rng(7))
    total = np.zeros(n)
    out = ctrl.update(np.full(n, 170.0), np.ones(n, bool))
    total += out.turn_rate * p.dt_s
    for _ in range(60):  # at most pi rad at pi rad/s: 40 steps
        out = ctrl.update(np.full(n, 170.0), np.zeros(n, bool))
        total += out.turn_rate * p.dt_s
        assert not out.new_turn.any()
    assert np.all(np.abs(total) <= math.pi + 1e-9)
    # The wrapped normal's absolute value: compare with the wrapped sample of Normal(pi, pi/2).
    ref = np.random.default_rng(99).normal(math.pi, math.pi / 2, 200000)
    ref = np.abs(np.mod(ref + math.pi, 2 * math.pi) - math.pi)
    assert stats.ks_2samp(np.abs(total), ref).pvalue > 0.01


def test_rotate_mode_draws_no_turn_mid_rotation():
    p = params(turn_mode="rotate", turn_rate_rad_s=1.5, p_base=1.0)  # would turn every step
    ctrl = ChemotaxisController(p, 1, np.random.default_rng(3))
    turning_steps = 0
    starts = []
    for k in range(400):
        out = ctrl.update([170.0], [k % 7 == 0])
        if out.new_turn[0]:
            starts.append(k)
            assert ctrl.rotation_left[0] != 0.0 or out.turn_rate[0] != 0.0
        if out.action[0] == TURNING:
            turning_steps += 1
            assert out.forward_speed[0] == 0.0
            assert abs(out.turn_rate[0]) <= 1.5 + 1e-12
    # A new turn only begins on the step after the previous rotation ended.
    ctrl2 = ChemotaxisController(p, 1, np.random.default_rng(3))
    left = []
    for k in range(400):
        ctrl2.update([170.0], [k % 7 == 0])
        left.append(ctrl2.rotation_left[0])
    for s in starts[1:]:
        assert left[s - 1] == 0.0
    assert len(starts) > 5 and turning_steps > len(starts)


def test_instant_turn_takes_one_step_then_drives():
    ctrl = ChemotaxisController(params(p_base=0.0), 1, np.random.default_rng(0))
    out = ctrl.update([170.0], [True])
    assert out.new_turn[0] and out.forward_speed[0] == 0 and out.action[0] == TURNING
    out = ctrl.update([170.0], [False])
    assert not out.new_turn[0] and out.forward_speed[0] == 0.6 and out.action[0] == FORWARD


def test_batch_equals_single_runs_step_for_step():
    n, steps = 50, 800
    seeds = list(range(100, 100 + n))
    levels = np.random.default_rng(5).uniform(60, 190, (steps, n))
    contact = np.random.default_rng(6).random((steps, n)) < 0.01
    for mode in ("instant", "rotate"):
        p = params(turn_mode=mode)
        batch = ChemotaxisController(p, n, [np.random.default_rng(s) for s in seeds])
        singles = [ChemotaxisController(p, 1, np.random.default_rng(s)) for s in seeds]
        for k in range(steps):
            b = batch.update(levels[k], contact[k])
            for i, single in enumerate(singles):
                s = single.update(levels[k, i : i + 1], contact[k, i : i + 1])
                assert b.forward_speed[i] == s.forward_speed[0]
                assert b.turn_rate[i] == s.turn_rate[0]
                assert b.probability[i] == s.probability[0]
        assert batch.turns.sum() > 20


def test_needs_injected_rng():
    with pytest.raises(Exception, match="random generator"):
        ChemotaxisController(params(), 1, None)
