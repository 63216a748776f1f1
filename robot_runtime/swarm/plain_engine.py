"""The plain swarm engine: every step of every robot through ``ChemotaxisController`` and ``model.motion``.

The reference path (``engine: plain``): slow, but it runs the robot's own controller, so the
compiled kernel (``kernel``) is checked against it in distribution (``tests/test_swarm_kernel.py``).
It starts from ``world.initial_state`` and reports ``world.RunResults``.

Order of one control step (both engines): sense (sound sample and statistics at the current
positions), decide (controller), move (turn, then drive), walls and robot contact (all three from
``model.motion``; contact flags feed the next step's decision, like a bumper), nest (pauses while
a robot is in front of it), targets (found when a robot's centre is within one robot radius;
removed). The single-robot simulated world moves with the same model, so a one-robot plain run
and a simulated ``run`` with the same start pose and random streams take the same trajectory,
step for step, when the single-robot world's ``world.nest_is_obstacle`` is off (it is on by
default there; the swarm has no nest body); ``tests/test_motion.py`` checks this with a stationary nest,
walls, both turn modes and motion realism.
"""

from __future__ import annotations

import numpy as np

from robot_runtime.model import motion
from robot_runtime.model.controller import ChemotaxisController
from robot_runtime.model.nest import front_blocked
from robot_runtime.swarm.config import SwarmConfig
from robot_runtime.swarm.world import (
    CONTROLLER,
    MOTION,
    SOUND,
    InitialState,
    Recording,
    RunResults,
    initial_state,
    nest_track,
    run_seed,
)


def simulate_plain(
    cfg: SwarmConfig, seed: int, config_index: int, reps, record_every: int = 0, recording: dict | None = None
) -> RunResults:
    """The reference path: every step through ``ChemotaxisController`` and the shared model code."""
    reps = np.asarray(list(reps), dtype=np.int64)
    init = initial_state(cfg, seed, config_index, reps)
    gens = [np.random.Generator(np.random.PCG64(run_seed(seed, config_index, r, CONTROLLER))) for r in reps]
    sound_gens = [np.random.Generator(np.random.PCG64(run_seed(seed, config_index, r, SOUND))) for r in reps]
    motion_gens = [np.random.Generator(np.random.PCG64(run_seed(seed, config_index, r, MOTION))) for r in reps]
    return run_plain(cfg, init, gens, sound_gens, reps, record_every, recording, motion_gens)


def run_plain(
    cfg: SwarmConfig,
    init: InitialState,
    controller_rngs,
    sound_rngs,
    reps,
    record_every: int = 0,
    recording: dict | None = None,
    motion_rngs=None,
) -> RunResults:
    """The plain path from a given start and given generators (one controller, sound and motion generator per run).

    ``simulate_plain`` derives them from the run seeds; a test can hand in a single-robot world's
    start pose and streams instead, to compare the two simulators step for step. The motion
    generators are used only with motion realism (``robot.motion``) on.
    """
    reps = np.asarray(reps, dtype=np.int64)
    R, N, K = len(reps), cfg.swarm.robots, cfg.swarm.targets.count
    c, rb = cfg.control, cfg.robot
    x, y, heading = init.x.copy(), init.y.copy(), init.heading.copy()
    controller = ChemotaxisController(cfg.controller_params(), R * N, rng=list(controller_rngs))
    wall_kind, wall = motion.wall_numbers(cfg.world.walls.wall())
    track = nest_track(cfg)
    nest_k = np.zeros(R, dtype=np.int64)
    edges = np.asarray(cfg.swarm.distances_m, float)
    within = np.zeros((R, len(edges)))
    found = np.full((R, K), np.inf)
    T, B = cfg.n_steps, c.block_size
    mean_distance = np.zeros((R, (T + B - 1) // B))
    contact = np.zeros((R, N), dtype=bool)
    realism = rb.motion.active
    if realism:
        heading_noise, speed_noise, max_lin, max_ang = rb.motion.numbers()
        held_speed, held_rate = np.zeros((R, N)), np.zeros((R, N))  # robots start at rest
    frames = []
    for step in range(T):
        nest = track[nest_k]
        d = np.hypot(x - nest[:, :1], y - nest[:, 1:2])
        within += (d[:, :, None] < edges).sum(axis=1)
        if step % B == 0:
            mean_distance[:, step // B] = d.mean(axis=1)
        if record_every and step % record_every == 0:
            frames.append((step * c.dt_s, x[0].copy(), y[0].copy(), heading[0].copy(), nest[0, :2].copy()))
        levels = np.concatenate([cfg.sound_model.sample(d[i], g, cfg.nest.volume) for i, g in enumerate(sound_rngs)])
        out = controller.update(levels, contact.ravel())
        speed, rate = out.forward_speed.reshape(R, N), out.turn_rate.reshape(R, N)
        if realism:
            z_heading, z_speed = _motion_draws(motion_rngs, N, heading_noise > 0, speed_noise > 0)
            # The model works on floats and arrays alike; here every value is an array (np.asarray: the same).
            speed, rate, kick, held_speed, held_rate = (
                np.asarray(v)
                for v in motion.realize(
                    speed,
                    rate,
                    held_speed,
                    held_rate,
                    c.dt_s,
                    heading_noise,
                    speed_noise,
                    max_lin,
                    max_ang,
                    z_heading,
                    z_speed,
                )
            )
            x, y, heading = (np.asarray(v) for v in motion.arc(x, y, motion.turn(heading, kick), speed, rate, c.dt_s))
        else:
            x, y, heading = (np.asarray(v) for v in motion.turn_then_drive(x, y, heading, speed, rate, c.dt_s))
        x, y, contact = (np.asarray(v) for v in motion.confine(x, y, wall_kind, wall, rb.radius_m))
        if cfg.swarm.robot_contact:
            for i in range(R):
                motion.separate_robots(x[i], y[i], contact[i], 2.0 * rb.radius_m)
        if len(track) > 1:
            nest = track[nest_k]
            blocked = front_blocked(
                nest[:, :2],
                nest[:, 2],
                np.stack([x, y], axis=-1),
                cfg.nest.radius_m,
                rb.radius_m,
                cfg.nest.pause_distance_m,
            )
            nest_k = np.minimum(nest_k + ~blocked, len(track) - 1)
        if K:
            t = init.targets
            dist2 = (x[:, :, None] - t[:, None, :, 0]) ** 2 + (y[:, :, None] - t[:, None, :, 1]) ** 2
            hit = (dist2 <= rb.radius_m**2).any(axis=1) & np.isinf(found)
            found[hit] = (step + 1) * c.dt_s
    if recording is not None:
        recording["recording"] = _recording_from_frames(cfg, frames, init, found)
    return RunResults(within / T, found, mean_distance, track[nest_k][:, :2], reps)


def _motion_draws(rngs, n: int, heading: bool, speed: bool) -> tuple[np.ndarray, np.ndarray]:
    """One step's standard normals of motion noise, (R, n) each: heading first, then speed, per run.

    A noise that is off draws nothing (zeros); the single-robot world draws in the same order.
    """
    z_heading = np.array([g.standard_normal(n) for g in rngs]) if heading else np.zeros((len(rngs), n))
    z_speed = np.array([g.standard_normal(n) for g in rngs]) if speed else np.zeros((len(rngs), n))
    return z_heading, z_speed


def _recording_from_frames(cfg, frames, init, found) -> Recording:
    times = np.array([f[0] for f in frames])
    xy = np.stack([np.column_stack([f[1], f[2]]) for f in frames])
    return Recording(
        times,
        xy,
        np.stack([f[3] for f in frames]),
        np.stack([f[4] for f in frames]),
        cfg.work_area_radius_m,
        init.targets[0] if cfg.swarm.targets.count else None,
        found[0] if cfg.swarm.targets.count else None,
    )
