"""The compiled swarm path: the same rules as the controller, compiled with Numba, parallel over runs.

The decision rules and the motion are not written here: ``chemotaxis_rules`` (block decision,
turn angle, wrap), ``motion`` (turn, drive straight, walls through ``walls``, robot separation),
``sound_model`` (the mean level) and ``nest.in_front`` (the nest's pause rule) are compiled from
their own source with ``kernel_cache.compile_shared``, whose cache stamp covers those files and
this one. What this module adds is only what makes the loop fast while staying exact in
distribution:

- the block mean of 40 samples A_i (1 - e_i), e_i ~ N(0, sigma), is drawn as one Gaussian:
  mean(A_i) - sigma * sqrt(sum A_i^2) / n * z (a sum of independent Gaussians is Gaussian);
- within a block the turn probability P is constant, so the next turn step is drawn from the
  geometric distribution instead of one uniform per step (the Bernoulli process of the
  controller's ``u < P`` draws, sampled by its gaps); a new block redraws it (memoryless);
- exp(-alpha d) (``sound_model.attenuation``) is advanced by its Taylor series in the step's change
  of distance (truncation below 1e-12 relative, re-anchored with a true exp every block and on any
  jump); the level is then ``sound_model.level_from_attenuation``, the second half of ``mean_level``;
- a target check is skipped for as many steps as the robot needs to come within reach of the
  nearest remaining target (results identical to checking every step; tested); a step is at most
  v_r dt long, or 2 v_r dt with speed noise (``motion.SPEED_NOISE_CLIP``), and the skip uses that
  bound (acceleration limits only slow a robot, heading noise only bends its path);
- the cosine and sine of each robot's heading are kept and recomputed only when it turns; with
  motion noise a driving robot's heading turns a little at every step, and its cosine and sine
  are turned with it by a rotation through that angle (``_rotate``, exact to a few units in the
  last place; re-anchored on the library's every block so rounding cannot drift);
- one SplitMix64 stream per robot (``streams``), seeded from its run's ``SeedSequence``, so a run
  gives the same numbers alone or in any batch, on any thread or Dask worker, and robots that do
  not interact can be stepped robot by robot (a block at a time) with the same numbers as step by
  step;
- the shared model functions are inlined into the loop (``compile_shared(..., inline=True)``): a
  call Numba leaves in place spills every floating-point register, once per robot and step.

Both turn modes are compiled: ``instant`` (the paper's reproduction setting) and ``rotate``
(``chemotaxis_rules.rotation_step``, shared with the controller). Motion realism
(``robot.motion``) is compiled from ``motion.realize`` (``motion.perturb`` alone when no
acceleration limit is set: the limits then pass the commands unchanged) and draws its normals by
the ziggurat (``streams.ziggurat``, one 64-bit draw for most) from a second SplitMix64 stream per
robot (purpose MOTION), so with it on the turn and block draws are those of the run without it;
with it off the kernel takes its original path, number for number. ``tests/test_swarm_kernel.py``
checks this path against the plain controller path.

How to read it: ``KernelParams`` holds one configuration's numbers by name. One robot's step is
``_robot_step``: ``_sense`` (the level at the robot), ``_decide`` (the controller's state machine,
once for both motion branches: lay it beside ``model/controller.py``), ``_move`` (``_move_ideal``
or ``_move_realistic``, then the walls); all three take and return scalars and tuples, so Numba
inlines them with no reference counting and a robot's state stays in registers. ``_block`` runs
one block of steps of every robot: the robots that something couples (robot contact, a moving
nest they could pause: ``_may_pause``) step together
(``_steps_together``: a step of each, then contact, the nest's advance, target checks), which fixes
the nest's row at every step; every other robot then runs the whole block alone on those rows
(``_steps_alone``, two robots side by side so the processor overlaps their steps). Targets couple
no robot: a target keeps the earliest time any robot reached it, whatever order robots are
stepped in (``_find_targets``). ``_run_one`` runs one run and ``_run_batch`` the runs in parallel.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numba as nb
import numpy as np

from robot_runtime.core import geometry
from robot_runtime.model import chemotaxis_rules, motion, nest, sound_model, walls
from robot_runtime.swarm import config as swarm_config
from robot_runtime.swarm import streams, world
from robot_runtime.swarm.kernel_cache import CACHE, compile_shared

wrap_angle = compile_shared(geometry, ["wrap_angle"])["wrap_angle"]
_rules = compile_shared(
    chemotaxis_rules,
    ["block_gradient", "turn_probability", "block_decision", "turn_angle", "rotation_step"],
    {"wrap_angle": wrap_angle},
)
rotation_step = _rules["rotation_step"]
block_decision = _rules["block_decision"]
turn_angle = _rules["turn_angle"]
_walls = compile_shared(walls, ["confine_circle", "confine_rectangle"], inline=True)
confine_circle = _walls["confine_circle"]
confine_rectangle = _walls["confine_rectangle"]
_motion = compile_shared(
    motion, ["turn", "drive_straight", "confine", "limit_change", "perturb", "realize", "arc"], _walls, inline=True
)
separate_robots = compile_shared(motion, ["separate_robots"])["separate_robots"]  # arrays: not inlined
turn = _motion["turn"]
drive_straight = _motion["drive_straight"]
confine = _motion["confine"]
realize = _motion["realize"]
perturb = _motion["perturb"]
arc = _motion["arc"]
_sound = compile_shared(sound_model, ["attenuation", "level_from_attenuation", "mean_level"], inline=True)
attenuation = _sound["attenuation"]
level_from_attenuation = _sound["level_from_attenuation"]
mean_level = _sound["mean_level"]
in_front = compile_shared(nest, ["in_front"], inline=True)["in_front"]


class KernelParams(NamedTuple):
    """One configuration's numbers as the kernel takes them (built by ``_params`` from the config).

    Every controller number comes from the same ``ControllerParams`` the plain path uses.
    """

    n_steps: int
    block: int  # samples per block (B)
    dt: float
    speed: float  # commanded forward speed v_r
    step_len: float  # v_r dt
    reach: float  # the longest step a robot can take (the target-check skip's bound)
    radius: float  # robot body radius
    threshold: float
    p_base: float
    multiplier: float
    divisor: float
    turn_mean: float
    turn_std: float
    rotate: bool  # turn_mode rotate (else instant)
    turn_rate: float
    sigma: float  # sound noise of one sample
    a0: float
    alpha: float
    ae: float
    volume: float
    wall_kind: int  # motion.WALL_NONE, WALL_CIRCLE or WALL_RECTANGLE
    wall_cx: float  # motion.wall_numbers: (cx, cy, radius, xmin, ymin, xmax, ymax), flat (a
    wall_cy: float  # tuple inside the tuple cannot cross Numba's parallel loop)
    wall_r: float
    wall_xmin: float
    wall_ymin: float
    wall_xmax: float
    wall_ymax: float
    nest_r: float
    pause: float
    nest_moves: bool
    nest_step: float  # the longest step of the nest's track (m)
    robot_contact: bool
    realism: bool  # robot.motion active
    heading_noise: float
    speed_noise: float
    max_lin: float  # inf: no limit
    max_ang: float
    limited: bool  # an acceleration limit is set
    step_major: bool  # tests: step all robots together even when they do not interact
    no_skip: bool  # tests: check targets every step


@nb.njit(cache=CACHE, inline="always")
def _turn_draw(ks, prm):
    """One random turn's angle, wrapped to the shorter way round: (angle, new stream state)."""
    z, ks = streams.box_muller(ks)
    return wrap_angle(turn_angle(z, prm.turn_mean, prm.turn_std)), ks


@nb.njit(cache=CACHE, inline="always")
def _rotate(c, s, angle):
    """(cos, sin) of a heading turned by ``angle``, from its cosine and sine: a rotation.

    The motion noise turns a driving robot's heading by a small angle at every step (about
    0.35 sqrt(0.025) = 0.055 rad); the angle's cosine and sine by their Taylor series (to angle^12:
    the first term left out is below 1e-17 relative for |angle| <= 0.25) cost a dozen
    multiply-adds where the heading's cosine and sine cost two library calls. Larger angles (4.5
    standard deviations of that noise) take the library's.
    """
    if abs(angle) > 0.25:
        ca, sa = math.cos(angle), math.sin(angle)
    else:
        a2 = angle * angle
        sa = angle + angle * a2 * (
            -1.0 / 6.0 + a2 * (1.0 / 120.0 + a2 * (-1.0 / 5040.0 + a2 * (1.0 / 362880.0 + a2 * (-1.0 / 39916800.0))))
        )
        ca = 1.0 + a2 * (
            -0.5
            + a2
            * (
                1.0 / 24.0
                + a2 * (-1.0 / 720.0 + a2 * (1.0 / 40320.0 + a2 * (-1.0 / 3628800.0 + a2 * (1.0 / 479001600.0))))
            )
        )
    return c * ca - s * sa, s * ca + c * sa


# --- sense, decide, move: one robot, one step, scalars in and out -------------------------------


@nb.njit(cache=CACHE, inline="always")
def _sense(x, y, nest_x, nest_y, last_d, last_e, anchor, prm):
    """The sample's mean level at the robot: (distance to the nest, exp(-alpha d), level).

    exp(-alpha d) is updated by its Taylor series in the step's change of distance: with
    |alpha dd| <= 0.01 the 5th-order term is < 1e-12 relative (about 2e-16 at the paper's speeds),
    i.e. as exact as exp itself; a block start (``anchor``) or a big jump re-anchors on exp.
    """
    dx = x - nest_x
    dy = y - nest_y
    d = math.sqrt(dx * dx + dy * dy)
    xx = prm.alpha * (d - last_d)
    if anchor or abs(xx) > 0.01:
        e = attenuation(d, prm.alpha)
    else:
        e = last_e * (1.0 - xx * (1.0 - xx * (0.5 - xx * (1.0 / 6.0 - xx * (1.0 / 24.0)))))
    return d, e, level_from_attenuation(e, prm.a0, prm.ae, prm.volume)


@nb.njit(cache=CACHE, inline="always")
def _complete_block(sum_a, sum_a2, prev, ks, prm):
    """A completed block: its noisy mean (one Gaussian draw), then the shared rule: (P, block mean, state).

    The mean of B samples A_i (1 - e_i), e_i ~ N(0, sigma), is mean(A_i) - sigma sqrt(sum A_i^2) / B z.
    """
    z, ks = streams.box_muller(ks)
    mean = sum_a / prm.block - prm.sigma * math.sqrt(sum_a2) / prm.block * z
    _, p = block_decision(mean, prev, prm.threshold, prm.p_base, prm.multiplier, prm.divisor)
    return p, mean, ks


@nb.njit(cache=CACHE, inline="always")
def _decide(step, j, level, contact, ctl, ks, prm):
    """The controller's step (``model.controller``) for one robot: (forward?, heading change, ctl, state).

    ``ctl`` is the robot's controller state (block sum, block sum of squares, previous block mean,
    held P, next turn step, rotation left). 1. The sample joins the block; a completed block gives a
    new held P. 2. Unless the robot is still rotating, it turns when its turn is due (the next step
    of the Bernoulli process ``u < P``, drawn as a geometric gap; a new P redraws it) or on contact.
    3. ``instant``: the whole turn within this step; ``rotate``: the wrapped angle at the turn rate,
    no new turn until it ends. Forward otherwise.
    """
    sum_a, sum_a2, prev, p, next_turn, rot_left = ctl
    sum_a += level
    sum_a2 += level * level
    if j == prm.block - 1:
        p, prev, ks = _complete_block(sum_a, sum_a2, prev, ks, prm)
        sum_a = sum_a2 = 0.0
        gap, ks = streams.geometric(ks, p)
        next_turn = step - 1 + gap
    due = next_turn == step
    if due:
        gap, ks = streams.geometric(ks, p)
        next_turn = step + gap
    forward, angle = True, 0.0
    if prm.rotate:
        if rot_left == 0.0 and (due or contact):
            rot_left, ks = _turn_draw(ks, prm)
        if rot_left != 0.0:
            rate, rot_left = rotation_step(rot_left, prm.turn_rate, prm.dt)
            forward, angle = False, rate * prm.dt
    elif due or contact:
        angle, ks = _turn_draw(ks, prm)
        forward = False
    return forward, angle, (sum_a, sum_a2, prev, p, next_turn, rot_left), ks


@nb.njit(cache=CACHE, inline="always")
def _move_ideal(pose, forward, angle, prm):
    """The paper's kinematics (``motion``): turn by ``angle`` in place, or one step straight on."""
    x, y, h, c, s = pose
    if forward:
        x, y = drive_straight(x, y, c, s, prm.step_len)
    else:
        h = turn(h, angle)
        c, s = math.cos(h), math.sin(h)
    return x, y, h, c, s


@nb.njit(cache=CACHE, inline="always")
def _move_realistic(pose, held, forward, angle, anchor, ms, prm):
    """The same command through ``motion.realize`` (limits, noise), the noise turn, then the arc.

    Returns (pose, held speed and rate, motion stream state). A straight step turns the kept cosine
    and sine by the noise angle (``_rotate``); ``anchor`` (a block start) recomputes them first.
    """
    x, y, h, c, s = pose
    if anchor:
        c, s = math.cos(h), math.sin(h)
    z_h = z_v = 0.0
    if prm.heading_noise > 0.0:
        z_h, ms = streams.ziggurat(ms)
    if prm.speed_noise > 0.0:
        z_v, ms = streams.ziggurat(ms)
    speed_cmd = prm.speed if forward else 0.0
    rate_cmd = 0.0 if forward else angle / prm.dt
    if prm.limited:
        v, w, kick, held_v, held_w = realize(
            speed_cmd,
            rate_cmd,
            held[0],
            held[1],
            prm.dt,
            prm.heading_noise,
            prm.speed_noise,
            prm.max_lin,
            prm.max_ang,
            z_h,
            z_v,
        )
        held = (held_v, held_w)
    else:
        # No limits: ``realize`` is ``perturb`` of the commands themselves.
        v, kick = perturb(speed_cmd, prm.dt, prm.heading_noise, prm.speed_noise, z_h, z_v)
        w = rate_cmd
    h = turn(h, kick)
    if w == 0.0:
        # ``arc`` at rate 0: this straight step on the turned heading.
        c, s = _rotate(c, s, kick)
        x, y = drive_straight(x, y, c, s, v * prm.dt)
    else:
        x, y, h = arc(x, y, h, v, w, prm.dt)
        c, s = math.cos(h), math.sin(h)
    return (x, y, h, c, s), held, ms


@nb.njit(cache=CACHE, inline="always")
def _move(pose, held, forward, angle, anchor, ms, prm):
    """One step of motion, then the walls: (pose, held speed and rate, contact, motion stream state)."""
    if prm.realism:
        pose, held, ms = _move_realistic(pose, held, forward, angle, anchor, ms, prm)
    else:
        pose = _move_ideal(pose, forward, angle, prm)
    x, y, h, c, s = pose
    wall = (prm.wall_cx, prm.wall_cy, prm.wall_r, prm.wall_xmin, prm.wall_ymin, prm.wall_xmax, prm.wall_ymax)
    x, y, contact = confine(x, y, prm.wall_kind, wall, prm.radius)
    return (x, y, h, c, s), held, contact, ms


# Rows of the per-robot float state ``rob`` (robots in columns).
X, Y, H, COS, SIN, LAST_D, LAST_E, SUM_A, SUM_A2, PREV, P, ROT_LEFT, HELD_V, HELD_W = range(14)
N_ROB = 14


# --- targets, the nest, recording ---------------------------------------------------------------


@nb.njit(cache=CACHE)
def front_blocked_run(nx, ny, ch, sh, x, y, sel, nest_r, robot_r, pause):
    """``nest.front_blocked`` for one nest (heading given by its cosine and sine) and the robots ``sel`` of a run.

    The rule itself is the shared ``nest.in_front``; tested equal to ``front_blocked``. It is asked
    only for robots within reach of the front (the bodies' gap below the pause distance, plus a
    micrometre, far above rounding): its ``hypot`` for every robot at every step was most of a
    moving nest's cost.
    """
    near = nest_r + robot_r + pause + 1e-6
    for i in range(x.shape[0]):
        if not sel[i]:
            continue
        dx = x[i] - nx
        dy = y[i] - ny
        if dx * dx + dy * dy < near * near and in_front(nx, ny, ch, sh, x[i], y[i], nest_r, robot_r, pause):
            return True
    return False


@nb.njit(cache=CACHE, inline="always")
def _cell_bound(px, py, cx, cy, grid):
    """The distance from (px, py) to the border of the 3 x 3 cells around its cell (cx, cy)."""
    gx0, gy0, gcs, gnx, gny = grid
    if cx < 0 or cy < 0 or cx >= gnx or cy >= gny:
        ox = max(gx0 - px, 0.0, px - (gx0 + gnx * gcs))
        oy = max(gy0 - py, 0.0, py - (gy0 + gny * gcs))
        return math.sqrt(ox * ox + oy * oy), False
    return min(
        px - (gx0 + (cx - 1) * gcs), gx0 + (cx + 2) * gcs - px, py - (gy0 + (cy - 1) * gcs), gy0 + (cy + 2) * gcs - py
    ), True


@nb.njit(cache=CACHE)
def _find_targets(px, py, step, found, tg, prm):
    """Mark targets within one robot radius of (px, py) found at this step; return the safe steps.

    A target's found time is the earliest step any robot came within reach: a target counts as
    remaining for this robot while its found time is later than this step, so robots stepped in
    any order (a block at a time each) give the found times of robots stepped together.
    Targets sit in the grid cell of their centre (``tg``: targets, cell starts, cell items, grid).
    Besides finding targets, the search bounds the distance from the robot to the nearest
    remaining one (targets in the 3 x 3 cells around it, or the border of those cells); a robot
    moves at most ``prm.reach`` per step (a wall only pulls it back), so for that many steps minus
    one no target can come within reach and the check can be skipped without changing any result.
    """
    targ, cstart, citems, grid = tg
    gx0, gy0, gcs, gnx, gny = grid
    cx = int(math.floor((px - gx0) / gcs))
    cy = int(math.floor((py - gy0) / gcs))
    bound, inside = _cell_bound(px, py, cx, cy, grid)
    r2 = prm.radius * prm.radius
    now = (step + 1) * prm.dt
    rows = range(max(cy - 1, 0), min(cy + 2, gny)) if inside else range(0)  # outside the grid: none near
    for ny in rows:
        for nx in range(max(cx - 1, 0), min(cx + 2, gnx)):
            cell = ny * gnx + nx
            for m in range(cstart[cell], cstart[cell + 1]):
                t = citems[m]
                if found[t] > now:  # not found by this step (by a robot stepped before or after this one)
                    ex = px - targ[t, 0]
                    ey = py - targ[t, 1]
                    d2 = ex * ex + ey * ey
                    if d2 <= r2:
                        found[t] = now
                    else:
                        bound = min(bound, math.sqrt(d2))
    safe = (bound - prm.radius) / prm.reach - 1.0
    return int(min(safe, 1e9)) if safe > 0.0 else 0


@nb.njit(cache=CACHE)
def _record(frame, i, pose, nest_xy, rec):
    """One robot's pose (and, with robot 0, the nest's position) into the recording's frame."""
    rec_xy, rec_h, rec_nest = rec
    rec_xy[frame, i, 0] = pose[0]
    rec_xy[frame, i, 1] = pose[1]
    rec_h[frame, i] = pose[2]
    if i == 0:
        rec_nest[frame, 0] = nest_xy[0]
        rec_nest[frame, 1] = nest_xy[1]


# --- the run: every robot, block by block -------------------------------------------------------


@nb.njit(cache=CACHE, inline="always")
def _robot_step(step, j, rs, nest_x, nest_y, prm):
    """Sense, decide, move: one robot's step (``rs``: its state, see ``_steps_alone``); returns (state, distance)."""
    pose, sound, ctl, held, contact, ks, ms = rs
    d, e, level = _sense(pose[0], pose[1], nest_x, nest_y, sound[0], sound[1], j == 0, prm)
    forward, angle, ctl, ks = _decide(step, j, level, contact, ctl, ks, prm)
    pose, held, contact, ms = _move(pose, held, forward, angle, j == 0, ms, prm)
    return (pose, (d, e), ctl, held, contact, ks, ms), d


@nb.njit(cache=CACHE, inline="always")
def _load(i, rob, next_turn, contact, state, mstate):
    """Robot ``i``'s state as the local tuple ``_robot_step`` takes: pose (x, y, heading, its cosine and sine),
    sound (last distance, exp(-alpha d)), controller state, held speed and rate, contact, its two stream states."""
    return (
        (rob[X, i], rob[Y, i], rob[H, i], rob[COS, i], rob[SIN, i]),
        (rob[LAST_D, i], rob[LAST_E, i]),
        (rob[SUM_A, i], rob[SUM_A2, i], rob[PREV, i], rob[P, i], next_turn[i], rob[ROT_LEFT, i]),
        (rob[HELD_V, i], rob[HELD_W, i]),
        contact[i],
        state[i],
        mstate[i],
    )


@nb.njit(cache=CACHE, inline="always")
def _store(i, rs, rob, next_turn, contact, state, mstate):
    """The local tuple back into robot ``i``'s columns (``_load``'s layout)."""
    pose, sound, ctl, held, contact[i], state[i], mstate[i] = rs
    rob[X, i], rob[Y, i], rob[H, i], rob[COS, i], rob[SIN, i] = pose
    rob[LAST_D, i], rob[LAST_E, i] = sound
    rob[SUM_A, i], rob[SUM_A2, i], rob[PREV, i], rob[P, i], next_turn[i], rob[ROT_LEFT, i] = ctl
    rob[HELD_V, i], rob[HELD_W, i] = held


@nb.njit(cache=CACHE)
def _next_alone(together, i):
    """The first robot from ``i`` on that is not stepped together (the robot count if none)."""
    while i < together.shape[0] and together[i]:
        i += 1
    return i


@nb.njit(cache=CACHE, inline="always")
def _bin(d, edges):
    """The containment statistic's bin of distance ``d``: how many of the sorted ``edges`` are at most ``d``."""
    k = 0
    while k < edges.shape[0] and d >= edges[k]:
        k += 1
    return k


@nb.njit(cache=CACHE)
def _steps_alone(b0, b1, together, kn, robots, out, scene, recording, prm):
    """One block [b0, b1) of the robots not ``together``, that nothing couples: each runs the whole block alone.

    Two robots at a time (``a`` and ``b``; ``b == a`` when one is left): each robot's state is a
    local tuple (``_load``) for the whole block, which keeps it in registers, and the two robots'
    steps share no operation, so the processor overlaps them (a robot's step is a chain of
    operations that each wait for the one before). ``kn[o]``: the nest's track row at step b0 + o
    (fixed for a still nest; for a moving one, as the robots stepped together left it). The
    bundles (``_block``) are taken apart once, here: an array taken out of a tuple costs a reference
    count, which the step loop must not pay.
    """
    rob, next_turn, contact, state, mstate, skip = robots
    hist, found, d0 = out
    track, tg, edges = scene
    rec_every, rec = recording
    n_targets = tg[0].shape[0]
    a = _next_alone(together, 0)
    while a < rob.shape[1]:
        b = _next_alone(together, a + 1)
        two = b < rob.shape[1]
        b = b if two else a
        ra = _load(a, rob, next_turn, contact, state, mstate)
        rb = _load(b, rob, next_turn, contact, state, mstate)
        nest_x, nest_y = track[kn[0], 0], track[kn[0], 1]
        for step in range(b0, b1):
            if prm.nest_moves:  # (a still nest's position stays in registers)
                nest_x, nest_y = track[kn[step - b0], 0], track[kn[step - b0], 1]
            if rec_every > 0 and step % rec_every == 0:
                _record(step // rec_every, a, ra[0], track[kn[step - b0]], rec)
                if two:  # (alone, rb is a's unstepped copy: it must not overwrite a's frame)
                    _record(step // rec_every, b, rb[0], track[kn[step - b0]], rec)
            ra, da = _robot_step(step, step - b0, ra, nest_x, nest_y, prm)
            hist[_bin(da, edges)] += 1.0
            if two:
                rb, db = _robot_step(step, step - b0, rb, nest_x, nest_y, prm)
                hist[_bin(db, edges)] += 1.0
            if step == b0:
                d0[a], d0[b] = da, (db if two else da)
            if n_targets > 0:
                # The target checks (written out: a helper taking the arrays would cost reference
                # counts at every step).
                if skip[a] > 0 and not prm.no_skip:
                    skip[a] -= 1
                else:
                    skip[a] = _find_targets(ra[0][0], ra[0][1], step, found, tg, prm)
                if not two:
                    continue
                if skip[b] > 0 and not prm.no_skip:
                    skip[b] -= 1
                else:
                    skip[b] = _find_targets(rb[0][0], rb[0][1], step, found, tg, prm)
        _store(a, ra, rob, next_turn, contact, state, mstate)
        if two:
            _store(b, rb, rob, next_turn, contact, state, mstate)
        a = _next_alone(together, b + 1)


@nb.njit(cache=CACHE)
def _check_targets_together(step, x, y, together, skip, found, tg, prm):
    """The target checks after a step of the robots ``together``."""
    for i in range(x.shape[0]):
        if not together[i]:
            continue
        # Robot contact can push a robot further than one step: no skipping then.
        if skip[i] > 0 and not (prm.robot_contact or prm.no_skip):
            skip[i] -= 1
        else:
            skip[i] = _find_targets(x[i], y[i], step, found, tg, prm)


@nb.njit(cache=CACHE)
def _steps_together(b0, b1, together, nk, kn, robots, out, scene, recording, prm):
    """One block [b0, b1) of the robots ``together``: each takes a step, then what couples them.

    That is robot contact, the nest's advance (only these robots can pause it: ``_may_pause``) and
    the target checks, in that order. Everything is done here, on arrays taken out once per block:
    a call per step that takes arrays costs reference counts. Fills ``kn`` (the nest's track row
    at each step) and returns the row after the block.
    """
    rob, next_turn, contact, state, mstate, skip = robots
    hist, found, d0 = out
    track, tg, edges = scene
    rec_every, rec = recording
    n_targets = tg[0].shape[0]
    x, y = rob[X], rob[Y]
    last = track.shape[0] - 1
    for step in range(b0, b1):
        kn[step - b0] = nk
        nest_x, nest_y = track[nk, 0], track[nk, 1]
        for i in range(rob.shape[1]):
            if not together[i]:
                continue
            rs = _load(i, rob, next_turn, contact, state, mstate)
            if rec_every > 0 and step % rec_every == 0:
                _record(step // rec_every, i, rs[0], track[nk], rec)
            rs, d = _robot_step(step, step - b0, rs, nest_x, nest_y, prm)
            hist[_bin(d, edges)] += 1.0
            if step == b0:
                d0[i] = d
            _store(i, rs, rob, next_turn, contact, state, mstate)
        if prm.robot_contact:
            separate_robots(x, y, contact, 2.0 * prm.radius)
        if (
            prm.nest_moves
            and nk < last
            and not front_blocked_run(
                track[nk, 0],
                track[nk, 1],
                track[nk, 3],
                track[nk, 4],
                x,
                y,
                together,
                prm.nest_r,
                prm.radius,
                prm.pause,
            )
        ):
            nk += 1
        if n_targets > 0:
            _check_targets_together(step, x, y, together, skip, found, tg, prm)
    return nk


@nb.njit(cache=CACHE)
def _may_pause(x, y, nest_x, nest_y, span, prm, out):
    """Which robots could come into the moving nest's front (``nest.in_front``) within ``span`` steps.

    A robot moves at most ``prm.reach`` per step (a wall only pulls it back) and the nest at most
    ``prm.nest_step``; the front is within nest radius + robot radius + pause distance of the nest's
    centre. A robot farther than that plus both their travel (and a micrometre, far above rounding)
    cannot pause the nest in the next ``span`` steps. Fills ``out``; returns how many could.
    """
    keep = prm.nest_r + prm.radius + prm.pause + span * (prm.reach + prm.nest_step) + 1e-6
    count = 0
    for i in range(x.shape[0]):
        dx = x[i] - nest_x
        dy = y[i] - nest_y
        out[i] = dx * dx + dy * dy <= keep * keep
        count += out[i]
    return count


@nb.njit(cache=CACHE)
def _block(b0, b1, nk, scratch, robots, out, scene, recording, prm):
    """One block [b0, b1) of every robot; returns the nest's track row after it.

    Robots are coupled (per step) by robot contact and by a moving nest that one of them could
    pause (``_may_pause``, once per block); targets do not couple them (``_find_targets`` keeps
    the earliest time whatever the order). Those robots are
    stepped together first, which fixes the nest's row at every step of the block (``kn``); every
    other robot then runs the whole block alone on that nest. A robot's own numbers do not depend
    on the order robots are stepped in (one stream per robot), and the block-start distances are
    summed in robot order after both, so the results are those of stepping all together.

    The arguments come in bundles (``_run_one`` makes them): ``scratch`` (which robots step
    together, the nest's row at each step, the block-start distances), ``robots`` (the state
    rows, next turn steps, contacts, the two stream states, the target-check skips), ``out``
    (histogram, found times, block mean distances), ``scene`` (the nest's track, the targets, the
    distance bins' edges) and ``recording`` (every how many steps, the frames' arrays).
    """
    sel, kn, d0 = scratch
    rob = robots[0]
    hist, found, mdist = out
    track = scene[0]
    n = rob.shape[1]
    last = track.shape[0] - 1
    if prm.robot_contact or prm.step_major:
        sel[:] = True
        coupled = n
    elif prm.nest_moves:
        coupled = _may_pause(rob[X], rob[Y], track[nk, 0], track[nk, 1], b1 - b0, prm, sel)
    else:
        sel[:] = False
        coupled = 0
    if coupled > 0:
        nk_end = _steps_together(b0, b1, sel, nk, kn, robots, (hist, found, d0), scene, recording, prm)
    else:
        # No robot can pause the nest in this block: it advances one row per step (to its end).
        for o in range(b1 - b0):
            kn[o] = min(nk + o, last) if prm.nest_moves else nk
        nk_end = min(nk + b1 - b0, last) if prm.nest_moves else nk
    if coupled < n:
        _steps_alone(b0, b1, sel, kn, robots, (hist, found, d0), scene, recording, prm)
    for i in range(n):
        mdist[b0 // prm.block] += d0[i] / n
    return nk_end


@nb.njit(cache=CACHE)
def _run_one(x0, y0, h0, seeds, mseeds, track, prm, edges, targets, results, recording):
    """One run: its robots' state, the blocks, then the containment statistic and the nest's end.

    ``targets``: the run's targets, their cell starts and items, and the grid (an array of
    (x0, y0, cell size, nx, ny)), as ``target_grid`` makes them; ``results``: this run's rows of
    within, found times, block mean distances and the nest's end.
    """
    within, found, mdist, nest_end = results
    targ, cstart, citems, g = targets
    tg = (targ, cstart, citems, (g[0], g[1], g[2], int(g[3]), int(g[4])))
    n = x0.shape[0]
    rob = np.zeros((N_ROB, n))
    rob[X], rob[Y], rob[H] = x0, y0, h0
    rob[COS], rob[SIN] = np.cos(h0), np.sin(h0)
    rob[LAST_E] = 1.0
    rob[PREV] = np.nan
    rob[P] = prm.p_base
    state = seeds.copy()
    mstate = mseeds.copy()  # motion noise: its own streams, so the other draws stay as they were
    next_turn = np.empty(n, np.int64)
    for i in range(n):
        gap, state[i] = streams.geometric(state[i], prm.p_base)
        next_turn[i] = gap - 1
    contact = np.zeros(n, np.bool_)
    skip = np.zeros(n, np.int64)
    hist = np.zeros(edges.shape[0] + 1)
    nk = 0
    sel = np.empty(n, np.bool_)  # scratch of _block: which robots are stepped together
    kn = np.empty(prm.block, np.int64)  # the nest's track row at each step of the block
    d0 = np.empty(n)  # and each robot's distance at the block's start
    robots = (rob, next_turn, contact, state, mstate, skip)
    scene = (track, tg, edges)
    for b0 in range(0, prm.n_steps, prm.block):
        b1 = min(prm.n_steps, b0 + prm.block)
        nk = _block(b0, b1, nk, (sel, kn, d0), robots, (hist, found, mdist), scene, recording, prm)
    within[:] = np.cumsum(hist[:-1]) / prm.n_steps
    nest_end[0] = track[nk, 0]
    nest_end[1] = track[nk, 1]


@nb.njit(cache=CACHE, parallel=True)
def _run_batch(start, seeds, track, prm, edges, targets, results, recording):
    """Every run of the batch, in parallel: ``start`` (x, y, heading), ``seeds`` (the robots' decision
    and motion streams), ``targets`` (per run, and the grid), ``results`` (within, found, block mean
    distances, nest end) and ``recording`` (every how many steps, the frames' arrays), run by run.

    The bundles are taken apart before the parallel loop, which passes arrays to its workers.
    """
    x0, y0, h0 = start
    kseeds, mseeds = seeds
    targ, cstart, citems, grid = targets
    within, found, mdist, nest_end = results
    rec_every, rec_xy, rec_h, rec_nest = recording
    for r in nb.prange(x0.shape[0]):
        run_targets = (targ[r], cstart[r], citems[r], grid)
        run_results = (within[r], found[r], mdist[r], nest_end[r])
        _run_one(
            x0[r],
            y0[r],
            h0[r],
            kseeds[r],
            mseeds[r],
            track,
            prm,
            edges,
            run_targets,
            run_results,
            (rec_every, (rec_xy, rec_h, rec_nest)),
        )


def _params(
    cfg: swarm_config.SwarmConfig, step_major: bool = False, no_skip: bool = False, nest_step: float = 0.0
) -> KernelParams:
    p, rb, sm = cfg.controller_params(), cfg.robot, cfg.sound_model
    wall_kind, wall = motion.wall_numbers(cfg.world.walls.wall())
    heading_noise, speed_noise, max_lin, max_ang = (float(v) for v in rb.motion.numbers())
    realism = bool(rb.motion.active)
    step_len = float(p.speed_m_s * p.dt_s)
    reach = step_len * (1.0 + motion.SPEED_NOISE_CLIP) if realism and speed_noise > 0.0 else step_len
    return KernelParams(
        n_steps=int(cfg.n_steps),
        block=int(p.block_size),
        dt=float(p.dt_s),
        speed=float(p.speed_m_s),
        step_len=step_len,
        reach=float(reach),
        radius=float(rb.radius_m),
        threshold=float(p.threshold_level),
        p_base=float(p.p_base),
        multiplier=float(p.multiplier_m),
        divisor=float(p.divisor_d),
        turn_mean=float(p.turn_mean_rad),
        turn_std=float(p.turn_std_rad),
        rotate=p.turn_mode == "rotate",
        turn_rate=float(p.turn_rate_rad_s),
        sigma=float(sm.sigma),
        a0=float(sm.A0),
        alpha=float(sm.alpha_per_m),
        ae=float(sm.Ae),
        volume=float(cfg.nest.volume),
        wall_kind=int(wall_kind),
        **dict(
            zip(
                ("wall_cx", "wall_cy", "wall_r", "wall_xmin", "wall_ymin", "wall_xmax", "wall_ymax"),
                (float(v) for v in wall),
                strict=True,
            )
        ),
        nest_r=float(cfg.nest.radius_m),
        pause=float(cfg.nest.pause_distance_m),
        nest_moves=bool(cfg.nest_moving),
        nest_step=float(nest_step),
        robot_contact=bool(cfg.swarm.robot_contact),
        realism=realism,
        heading_noise=heading_noise,
        speed_noise=speed_noise,
        max_lin=max_lin,
        max_ang=max_ang,
        limited=bool(max_lin < math.inf or max_ang < math.inf),
        step_major=bool(step_major),
        no_skip=bool(no_skip),
    )


def target_grid(targets: np.ndarray, cell_m: float = 2.0):
    """Per-run cell lists (CSR) of the targets by the cell of their centre, on one grid for all runs."""
    R, K = targets.shape[:2]
    if K == 0:
        return np.zeros((R, 2), np.int64), np.zeros((R, 1), np.int64), np.array([0.0, 0.0, 1.0, 0.0, 0.0])
    lo = targets.reshape(-1, 2).min(axis=0) - cell_m
    hi = targets.reshape(-1, 2).max(axis=0) + cell_m
    nx, ny = (int(v) for v in np.ceil((hi - lo) / cell_m))
    cx = np.clip(np.floor((targets[..., 0] - lo[0]) / cell_m).astype(np.int64), 0, nx - 1)
    cy = np.clip(np.floor((targets[..., 1] - lo[1]) / cell_m).astype(np.int64), 0, ny - 1)
    cells = cy * nx + cx
    starts = np.zeros((R, nx * ny + 1), np.int64)
    items = np.zeros((R, K), np.int64)
    for r in range(R):
        starts[r, 1:] = np.cumsum(np.bincount(cells[r], minlength=nx * ny))
        items[r] = np.argsort(cells[r], kind="stable")
    return starts, items, np.array([lo[0], lo[1], cell_m, nx, ny], float)


def _run(cfg, seed, config_index, reps, rec_every=0, step_major=False, no_skip=False):
    reps = np.asarray(reps, np.int64)
    R, N, K = len(reps), cfg.swarm.robots, cfg.swarm.targets.count
    init = world.initial_state(cfg, seed, config_index, reps)
    # One stream per robot, so results do not depend on the order robots are stepped in.
    seeds = np.array(
        [world.run_seed(seed, config_index, r, world.KERNEL).generate_state(N, np.uint64) for r in reps],
        dtype=np.uint64,
    ).reshape(R, N)
    mseeds = np.array(
        [world.run_seed(seed, config_index, r, world.MOTION).generate_state(N, np.uint64) for r in reps],
        dtype=np.uint64,
    ).reshape(R, N)
    T, B = cfg.n_steps, cfg.control.block_size
    track = world.nest_track(cfg)
    nest_step = float(np.hypot(*np.diff(track[:, :2], axis=0).T).max()) if len(track) > 1 else 0.0
    prm = _params(cfg, step_major, no_skip, nest_step)
    track = np.column_stack([track, np.cos(track[:, 2]), np.sin(track[:, 2])])  # heading trig once
    edges = np.asarray(cfg.swarm.distances_m, float)
    cstart, citems, grid = target_grid(init.targets)
    within = np.zeros((R, len(edges)))
    found = np.full((R, K), np.inf)
    mdist = np.zeros((R, (T + B - 1) // B))
    nest_end = np.zeros((R, 2))
    frames = (T + rec_every - 1) // rec_every if rec_every else 0
    rec_xy, rec_h, rec_nest = np.zeros((frames, N, 2)), np.zeros((frames, N)), np.zeros((frames, 2))
    _run_batch(
        (init.x, init.y, init.heading),
        (seeds, mseeds),
        track,
        prm,
        edges,
        (init.targets, cstart, citems, grid),
        (within, found, mdist, nest_end),
        (int(rec_every), rec_xy, rec_h, rec_nest),
    )
    results = world.RunResults(within, found, mdist, nest_end, reps)
    recording = None
    if rec_every:
        recording = world.Recording(
            np.arange(frames) * rec_every * cfg.control.dt_s,
            rec_xy,
            rec_h,
            rec_nest,
            cfg.work_area_radius_m,
            init.targets[0] if K else None,
            found[0] if K else None,
        )
    return results, recording


def simulate_compiled(cfg: swarm_config.SwarmConfig, seed: int, config_index: int, reps) -> world.RunResults:
    return _run(cfg, seed, config_index, reps)[0]


def record_compiled(
    cfg: swarm_config.SwarmConfig, seed: int, config_index: int, rep: int, every_n_steps: int = 40
) -> world.Recording:
    return _run(cfg, seed, config_index, [rep], rec_every=max(1, int(every_n_steps)))[1]
