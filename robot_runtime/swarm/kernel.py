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
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from robot_runtime.core import geometry
from robot_runtime.model import chemotaxis_rules, motion, nest, sound_model, walls
from robot_runtime.swarm import config as swarm_config
from robot_runtime.swarm import streams, world
from robot_runtime.swarm.kernel_cache import CACHE, compile_shared

wrap_angle = compile_shared(geometry, ["wrap_angle"])["wrap_angle"]
_rules = compile_shared(chemotaxis_rules, ["block_gradient", "turn_probability", "block_decision",
                                           "turn_angle", "rotation_step"], {"wrap_angle": wrap_angle})
rotation_step = _rules["rotation_step"]
block_decision = _rules["block_decision"]
turn_angle = _rules["turn_angle"]
_walls = compile_shared(walls, ["confine_circle", "confine_rectangle"], inline=True)
confine_circle = _walls["confine_circle"]
confine_rectangle = _walls["confine_rectangle"]
_motion = compile_shared(motion, ["turn", "drive_straight", "confine", "limit_change", "perturb", "realize", "arc"],
                         _walls, inline=True)
separate_robots = compile_shared(motion, ["separate_robots"])["separate_robots"]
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

# Float parameters (fp) and integer parameters (ip) of one configuration, by index.
(DT, SPEED, RADIUS, THRESH, PB, MM, DD, SIGMA, A0, ALPHA, AE, TURN_MEAN, TURN_STD, WCX, WCY, WR,
 WX0, WY0, WX1, WY1, NEST_R, PAUSE, TURN_RATE, VOLUME, HEADING_NOISE, SPEED_NOISE, MAX_LIN_ACC,
 MAX_ANG_ACC) = range(28)
N_FP = 28
N_STEPS, BLOCK, WALL_KIND, ROBOT_CONTACT, NEST_MOVES, STEP_MAJOR, NO_SKIP, ROTATE, REALISM = range(9)


@nb.njit(cache=CACHE, inline="always")
def _turn_draw(state, i, turn_mean, turn_std):
    """One random turn's angle from stream ``i``, wrapped to the shorter way round."""
    return wrap_angle(turn_angle(streams.box_muller(state, i), turn_mean, turn_std))


@nb.njit(cache=CACHE, inline="always")
def _rotation(rot_left, i, due, state, turn_mean, turn_std, turn_rate, dt):
    """Rotate turns: (rotating, this step's turn rate); a due turn starts only when none is under way."""
    if rot_left[i] == 0.0:
        if not due:
            return False, 0.0
        rot_left[i] = _turn_draw(state, i, turn_mean, turn_std)
    rate, rot_left[i] = rotation_step(rot_left[i], turn_rate, dt)
    return True, rate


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
        sa = angle + angle * a2 * (-1.0 / 6.0 + a2 * (1.0 / 120.0 + a2 * (-1.0 / 5040.0 + a2 * (
            1.0 / 362880.0 + a2 * (-1.0 / 39916800.0)))))
        ca = 1.0 + a2 * (-0.5 + a2 * (1.0 / 24.0 + a2 * (-1.0 / 720.0 + a2 * (1.0 / 40320.0 + a2 * (
            -1.0 / 3628800.0 + a2 * (1.0 / 479001600.0))))))
    return c * ca - s * sa, s * ca + c * sa


@nb.njit(cache=CACHE)
def front_blocked_run(nx, ny, ch, sh, x, y, nest_r, robot_r, pause):
    """``nest.front_blocked`` for one nest (heading given by its cosine and sine) and one run's robots.

    The rule itself is the shared ``nest.in_front``; tested equal to ``front_blocked``.
    """
    for i in range(x.shape[0]):
        if in_front(nx, ny, ch, sh, x[i], y[i], nest_r, robot_r, pause):
            return True
    return False


@nb.njit(cache=CACHE, inline="always")
def _find_targets(i, step, x, y, found, targ, cstart, citems, gx0, gy0, gcs, gnx, gny, radius, step_len, dt):
    """Mark targets within one robot radius of robot ``i`` found (so removed); return safe steps.

    Targets sit in the grid cell of their centre. Besides finding targets, the search bounds the
    distance from the robot to the nearest remaining one (targets in the 3 x 3 cells around it, or
    the border of those cells); a robot moves at most ``step_len`` per step (a wall only pulls it
    back), so for that many steps minus one no target can come within reach and the check can be
    skipped without changing any result.
    """
    px = x[i]
    py = y[i]
    cx = int(math.floor((px - gx0) / gcs))
    cy = int(math.floor((py - gy0) / gcs))
    if cx < 0 or cy < 0 or cx >= gnx or cy >= gny:
        ox = max(gx0 - px, 0.0, px - (gx0 + gnx * gcs))
        oy = max(gy0 - py, 0.0, py - (gy0 + gny * gcs))
        bound = math.sqrt(ox * ox + oy * oy)
    else:
        bound = min(px - (gx0 + (cx - 1) * gcs), gx0 + (cx + 2) * gcs - px,
                    py - (gy0 + (cy - 1) * gcs), gy0 + (cy + 2) * gcs - py)
        r2 = radius * radius
        for ny in range(max(cy - 1, 0), min(cy + 2, gny)):
            for nx in range(max(cx - 1, 0), min(cx + 2, gnx)):
                cell = ny * gnx + nx
                for m in range(cstart[cell], cstart[cell + 1]):
                    t = citems[m]
                    if math.isinf(found[t]):
                        ex = px - targ[t, 0]
                        ey = py - targ[t, 1]
                        d2 = ex * ex + ey * ey
                        if d2 <= r2:
                            found[t] = (step + 1) * dt
                        else:
                            bound = min(bound, math.sqrt(d2))
    safe = (bound - radius) / step_len - 1.0
    return int(min(safe, 1e9)) if safe > 0.0 else 0


@nb.njit(cache=CACHE)
def _run_one(x0, y0, h0, seeds, mseeds, track, fp, ip, edges, targ, cstart, citems, grid,
             within, found, mdist, nest_end, rec_every, rec_xy, rec_h, rec_nest):
    n = x0.shape[0]
    T = ip[N_STEPS]
    B = ip[BLOCK]
    dt = fp[DT]
    K = targ.shape[0]
    L = track.shape[0]
    radius = fp[RADIUS]
    wall_kind, robot_contact, nest_moves = ip[WALL_KIND], ip[ROBOT_CONTACT], ip[NEST_MOVES]
    # Robots interact (per step) only through a moving nest or robot contact; otherwise each robot
    # runs a whole block on its own, which keeps its state in registers.
    coupled = nest_moves or robot_contact or ip[STEP_MAJOR]
    no_skip = ip[NO_SKIP]  # tests: check targets every step
    nest_r, pause = fp[NEST_R], fp[PAUSE]
    rotate, turn_rate = ip[ROTATE], fp[TURN_RATE]
    rot_left = np.zeros(n)
    state = seeds.copy()
    mstate = mseeds.copy()  # motion noise: its own streams, so the other draws stay as they were
    realism = ip[REALISM]
    heading_noise, speed_noise, max_lin, max_ang = fp[HEADING_NOISE], fp[SPEED_NOISE], fp[MAX_LIN_ACC], fp[MAX_ANG_ACC]
    limited = max_lin < math.inf or max_ang < math.inf
    held_v = np.zeros(n)  # speed and turn rate after the acceleration limits; robots start at rest
    held_w = np.zeros(n)
    x = x0.copy()
    y = y0.copy()
    h = h0.copy()
    c = np.cos(h)
    s = np.sin(h)
    prev = np.full(n, np.nan)
    p = np.full(n, fp[PB])
    next_turn = np.empty(n, np.int64)
    for i in range(n):
        next_turn[i] = -1 + streams.geometric(state, i, p[i])
    sum_a = np.zeros(n)
    sum_a2 = np.zeros(n)
    last_d = np.zeros(n)
    last_e = np.ones(n)
    skip = np.zeros(n, np.int64)
    contact = np.zeros(n, np.bool_)
    hist = np.zeros(edges.shape[0] + 1)
    nk = 0
    gx0, gy0, gcs, gnx, gny = grid[0], grid[1], grid[2], int(grid[3]), int(grid[4])
    step_len, a0, alpha, ae, sigma, volume = fp[SPEED] * dt, fp[A0], fp[ALPHA], fp[AE], fp[SIGMA], fp[VOLUME]
    # The longest step a robot can take (the target-check skip's bound).
    reach = step_len * (1.0 + motion.SPEED_NOISE_CLIP) if realism and speed_noise > 0.0 else step_len
    thresh, pb, mm, dd, turn_mean, turn_std = fp[THRESH], fp[PB], fp[MM], fp[DD], fp[TURN_MEAN], fp[TURN_STD]
    wall = (fp[WCX], fp[WCY], fp[WR], fp[WX0], fp[WY0], fp[WX1], fp[WY1])
    n_edges = edges.shape[0]
    for b0 in range(0, T, B):
        b1 = min(T, b0 + B)
        # Coupled: step-major (all robots, then contact, nest and targets); else robot-major.
        n_outer, n_inner = (b1 - b0, n) if coupled else (n, b1 - b0)
        for o in range(n_outer):
            for u in range(n_inner):
                if coupled:
                    step, i = b0 + o, u
                else:
                    step, i = b0 + u, o
                nxp = track[nk, 0]
                nyp = track[nk, 1]
                if rec_every > 0 and step % rec_every == 0:
                    f = step // rec_every
                    rec_xy[f, i, 0] = x[i]
                    rec_xy[f, i, 1] = y[i]
                    rec_h[f, i] = h[i]
                    if i == 0:
                        rec_nest[f, 0] = nxp
                        rec_nest[f, 1] = nyp
                # Sense: the sample's mean level, and the containment statistic.
                j = step - b0
                if realism and j == 0:
                    # Re-anchor the rotated cosine and sine (rounding would drift over a whole run).
                    c[i] = math.cos(h[i])
                    s[i] = math.sin(h[i])
                dx = x[i] - nxp
                dy = y[i] - nyp
                d = math.sqrt(dx * dx + dy * dy)
                # exp(-alpha d) updated by its Taylor series in the step's change of distance: with
                # |alpha dd| <= 0.01 the 5th-order term is < 1e-12 relative (about 2e-16 at the
                # paper's speeds), i.e. as exact as exp itself; a block start or a big jump re-anchors.
                xx = alpha * (d - last_d[i])
                if j == 0 or abs(xx) > 0.01:
                    e = attenuation(d, alpha)
                else:
                    e = last_e[i] * (1.0 - xx * (1.0 - xx * (0.5 - xx * (1.0 / 6.0 - xx * (1.0 / 24.0)))))
                last_d[i] = d
                last_e[i] = e
                a = level_from_attenuation(e, a0, ae, volume)
                sum_a[i] += a
                sum_a2[i] += a * a
                k = 0
                while k < n_edges and d >= edges[k]:
                    k += 1
                hist[k] += 1.0
                if j == 0:
                    mdist[step // B] += d / n
                # Decide: a completed block gives a new held P (the shared rule) and a new turn time.
                if j == B - 1:
                    mean = sum_a[i] / B - sigma * math.sqrt(sum_a2[i]) / B * streams.box_muller(state, i)
                    _, p[i] = block_decision(mean, prev[i], thresh, pb, mm, dd)
                    prev[i] = mean
                    sum_a[i] = 0.0
                    sum_a2[i] = 0.0
                    next_turn[i] = step - 1 + streams.geometric(state, i, p[i])
                scheduled = next_turn[i] == step
                if scheduled:
                    next_turn[i] = step + streams.geometric(state, i, p[i])
                # Move (``motion``): a turn (instant: the heading jumps within the step; rotate: in
                # place at the turn rate, no new turn until it ends), speed 0 meanwhile; or one step
                # straight on, on the cached cosine and sine of the heading; then the walls. With
                # motion realism, the same commands go through ``motion.realize`` and the arc.
                if realism:
                    speed_cmd, rate_cmd = fp[SPEED], 0.0
                    if rotate:
                        rotating, rate = _rotation(rot_left, i, scheduled or contact[i], state, turn_mean,
                                                   turn_std, turn_rate, dt)
                        if rotating:
                            rate_cmd, speed_cmd = rate, 0.0
                    elif scheduled or contact[i]:
                        rate_cmd = _turn_draw(state, i, turn_mean, turn_std) / dt
                        speed_cmd = 0.0
                    z_h = z_v = 0.0
                    if heading_noise > 0.0:
                        z_h, mstate[i] = streams.ziggurat(mstate[i])
                    if speed_noise > 0.0:
                        z_v, mstate[i] = streams.ziggurat(mstate[i])
                    if limited:
                        v, w, kick, held_v[i], held_w[i] = realize(speed_cmd, rate_cmd, held_v[i], held_w[i], dt,
                                                                   heading_noise, speed_noise, max_lin, max_ang,
                                                                   z_h, z_v)
                    else:
                        # No limits: ``realize`` is ``perturb`` of the commands themselves.
                        v, kick = perturb(speed_cmd, dt, heading_noise, speed_noise, z_h, z_v)
                        w = rate_cmd
                    h[i] = turn(h[i], kick)
                    if w == 0.0:
                        # ``arc`` at rate 0 is this straight step on the turned heading.
                        c[i], s[i] = _rotate(c[i], s[i], kick)
                        x[i], y[i] = drive_straight(x[i], y[i], c[i], s[i], v * dt)
                    else:
                        x[i], y[i], h[i] = arc(x[i], y[i], h[i], v, w, dt)
                        c[i] = math.cos(h[i])
                        s[i] = math.sin(h[i])
                elif rotate:
                    rotating, rate = _rotation(rot_left, i, scheduled or contact[i], state, turn_mean, turn_std,
                                               turn_rate, dt)
                    if rotating:
                        h[i] = turn(h[i], rate * dt)
                        c[i] = math.cos(h[i])
                        s[i] = math.sin(h[i])
                    else:
                        x[i], y[i] = drive_straight(x[i], y[i], c[i], s[i], step_len)
                elif scheduled or contact[i]:
                    h[i] = turn(h[i], _turn_draw(state, i, turn_mean, turn_std))
                    c[i] = math.cos(h[i])
                    s[i] = math.sin(h[i])
                else:
                    x[i], y[i] = drive_straight(x[i], y[i], c[i], s[i], step_len)
                if wall_kind == motion.WALL_NONE:
                    # Nothing to confine; calling ``confine`` anyway measurably slows the wall-less
                    # workloads (the paper's containment runs).
                    contact[i] = False
                else:
                    x[i], y[i], contact[i] = confine(x[i], y[i], wall_kind, wall, radius)
                if K > 0 and not coupled:
                    if skip[i] > 0 and not no_skip:
                        skip[i] -= 1
                    else:
                        skip[i] = _find_targets(i, step, x, y, found, targ, cstart, citems, gx0, gy0, gcs,
                                                gnx, gny, radius, reach, dt)
            if coupled:
                if robot_contact:
                    separate_robots(x, y, contact, 2.0 * radius)
                if nest_moves and nk < L - 1:
                    if not front_blocked_run(track[nk, 0], track[nk, 1], track[nk, 3], track[nk, 4], x, y, nest_r,
                                             radius, pause):
                        nk += 1
                if K > 0:
                    for i in range(n):
                        # Robot contact can push a robot further than one step: no skipping then.
                        if skip[i] > 0 and not (robot_contact or no_skip):
                            skip[i] -= 1
                        else:
                            skip[i] = _find_targets(i, b0 + o, x, y, found, targ, cstart, citems, gx0, gy0,
                                                    gcs, gnx, gny, radius, reach, dt)
    total = 0.0
    for k in range(edges.shape[0]):
        total += hist[k]
        within[k] = total / T
    nest_end[0] = track[nk, 0]
    nest_end[1] = track[nk, 1]


@nb.njit(cache=CACHE, parallel=True)
def _run_batch(x0, y0, h0, seeds, mseeds, track, fp, ip, edges, targ, cstart, citems, grid,
               within, found, mdist, nest_end, rec_every, rec_xy, rec_h, rec_nest):
    for r in nb.prange(x0.shape[0]):
        _run_one(x0[r], y0[r], h0[r], seeds[r], mseeds[r], track, fp, ip, edges, targ[r], cstart[r], citems[r], grid,
                 within[r], found[r], mdist[r], nest_end[r], rec_every, rec_xy, rec_h, rec_nest)


def _params(cfg: swarm_config.SwarmConfig) -> tuple[np.ndarray, np.ndarray]:
    # Every controller number comes from the same ControllerParams the plain path uses.
    p, rb, sm = cfg.controller_params(), cfg.robot, cfg.sound_model
    wall_kind, wall = motion.wall_numbers(cfg.world.walls.wall())
    fp = np.zeros(N_FP)
    fp[[DT, SPEED, RADIUS, THRESH, PB, MM, DD]] = (p.dt_s, p.speed_m_s, rb.radius_m, p.threshold_level, p.p_base,
                                                  p.multiplier_m, p.divisor_d)
    fp[[SIGMA, A0, ALPHA, AE, VOLUME]] = sm.sigma, sm.A0, sm.alpha_per_m, sm.Ae, cfg.nest.volume
    fp[[TURN_MEAN, TURN_STD]] = p.turn_mean_rad, p.turn_std_rad
    fp[[WCX, WCY, WR, WX0, WY0, WX1, WY1]] = wall
    fp[[NEST_R, PAUSE, TURN_RATE]] = cfg.nest.radius_m, cfg.nest.pause_distance_m, p.turn_rate_rad_s
    fp[[HEADING_NOISE, SPEED_NOISE, MAX_LIN_ACC, MAX_ANG_ACC]] = rb.motion.numbers()
    ip = np.array([cfg.n_steps, p.block_size, wall_kind, int(cfg.swarm.robot_contact),
                   int(cfg.nest_moving), 0, 0, int(p.turn_mode == "rotate"), int(rb.motion.active)], dtype=np.int64)
    return fp, ip


def target_grid(targets: np.ndarray, cell_m: float = 2.0):
    """Per-run cell lists (CSR) of the targets by the cell of their centre, on one grid for all runs."""
    R, K = targets.shape[:2]
    if K == 0:
        return (np.zeros((R, 2), np.int64), np.zeros((R, 1), np.int64), np.array([0.0, 0.0, 1.0, 0.0, 0.0]))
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
    seeds = np.array([world.run_seed(seed, config_index, r, world.KERNEL).generate_state(N, np.uint64)
                      for r in reps], dtype=np.uint64).reshape(R, N)
    mseeds = np.array([world.run_seed(seed, config_index, r, world.MOTION).generate_state(N, np.uint64)
                       for r in reps], dtype=np.uint64).reshape(R, N)
    fp, ip = _params(cfg)
    ip[STEP_MAJOR] = int(step_major)
    ip[NO_SKIP] = int(no_skip)
    T, B = cfg.n_steps, cfg.control.block_size
    track = world.nest_track(cfg)
    track = np.column_stack([track, np.cos(track[:, 2]), np.sin(track[:, 2])])  # heading trig once
    edges = np.asarray(cfg.swarm.distances_m, float)
    cstart, citems, grid = target_grid(init.targets)
    within = np.zeros((R, len(edges)))
    found = np.full((R, K), np.inf)
    mdist = np.zeros((R, (T + B - 1) // B))
    nest_end = np.zeros((R, 2))
    frames = (T + rec_every - 1) // rec_every if rec_every else 0
    rec_xy, rec_h, rec_nest = np.zeros((frames, N, 2)), np.zeros((frames, N)), np.zeros((frames, 2))
    _run_batch(init.x, init.y, init.heading, seeds, mseeds, track, fp, ip, edges, init.targets, cstart, citems, grid,
               within, found, mdist, nest_end, int(rec_every), rec_xy, rec_h, rec_nest)
    results = world.RunResults(within, found, mdist, nest_end, reps)
    recording = None
    if rec_every:
        recording = world.Recording(np.arange(frames) * rec_every * cfg.control.dt_s, rec_xy, rec_h, rec_nest,
                                    cfg.work_area_radius_m, init.targets[0] if K else None,
                                    found[0] if K else None)
    return results, recording


def simulate_compiled(cfg: swarm_config.SwarmConfig, seed: int, config_index: int, reps) -> world.RunResults:
    return _run(cfg, seed, config_index, reps)[0]


def record_compiled(cfg: swarm_config.SwarmConfig, seed: int, config_index: int, rep: int,
                    every_n_steps: int = 40) -> world.Recording:
    return _run(cfg, seed, config_index, [rep], rec_every=max(1, int(every_n_steps)))[1]
