"""The batched swarm world: seeds, initial state, results and the plain step-by-step path.

A batch of runs of one configuration (``swarm.config.SwarmConfig``) is advanced together: the
plain path here drives every robot of every repetition with one ``ChemotaxisController`` (one
random generator per run); the compiled path (``kernel``) does the same arithmetic with the same
rule functions; ``engine`` picks one. Both paths start from the same initial state and report the
same ``RunResults``.

Seeds: run ``rep`` of configuration ``config_index`` under master seed ``seed`` uses
``SeedSequence(seed, spawn_key=(config_index, rep, purpose))``, so any run can be replayed alone
and chunks can run anywhere (in-process, Dask) with identical numbers.

Order of one control step (both paths): sense (sound sample and statistics at the current
positions), decide (controller), move (turn, then drive), walls and robot contact (all three from
``model.motion``; contact flags feed the next step's decision, like a bumper), nest (pauses while
a robot is in front of it), targets (found when a robot's centre is within one robot radius;
removed). The single-robot simulated world moves with the same model, so a one-robot plain run
and a simulated ``run`` with the same start and random streams give the same trajectory. Motion
realism (``robot.motion``: noise, acceleration limits) draws from its own stream per run (purpose
MOTION), so turning it on leaves every other random number of a run as it was.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from robot_runtime.model import motion
from robot_runtime.model.controller import ChemotaxisController
from robot_runtime.model.nest import front_blocked
from robot_runtime.model.placement import start_poses
from robot_runtime.swarm.config import SwarmConfig, TargetsConfig

INIT, CONTROLLER, SOUND, KERNEL, MOTION = 0, 1, 2, 3, 4


def run_seed(seed: int, config_index: int, rep: int, purpose: int) -> np.random.SeedSequence:
    """The seed of one purpose (INIT, CONTROLLER, SOUND, KERNEL, MOTION) of one run."""
    return np.random.SeedSequence(int(seed), spawn_key=(int(config_index), int(rep), int(purpose)))


@dataclass
class InitialState:
    """Start of a batch of R runs: robots (R, N), targets (R, K, 2)."""

    x: np.ndarray
    y: np.ndarray
    heading: np.ndarray
    targets: np.ndarray


def initial_state(cfg: SwarmConfig, seed: int, config_index: int, reps) -> InitialState:
    """Robots uniform over the start annulus around the nest, random headings; targets by ``placement``."""
    reps = list(reps)
    n, k = cfg.swarm.robots, cfg.swarm.targets.count
    path = cfg.nest_path()
    nx, ny, _ = path.position(0.0)
    xs, ys, hs, ts = [], [], [], []
    for rep in reps:
        rng = np.random.Generator(np.random.PCG64(run_seed(seed, config_index, rep, INIT)))
        x, y, h = start_poses(rng, n, (nx, ny), *cfg.world.start_distance_m, wall=cfg.world.walls.wall(),
                              body_radius_m=cfg.robot.radius_m)
        xs.append(x)
        ys.append(y)
        hs.append(h)
        ts.append(_place_targets(cfg.swarm.targets, rng))
    shape = (len(reps), n)
    return InitialState(np.array(xs, float).reshape(shape), np.array(ys, float).reshape(shape),
                        np.array(hs, float).reshape(shape), np.array(ts, float).reshape(len(reps), k, 2))


def _place_targets(t: TargetsConfig, rng: np.random.Generator) -> np.ndarray:
    """``swarm.targets.placement``: fixed positions, or random over the area (or uniform in radius)."""
    if t.placement == "fixed":
        return np.array(t.positions_xy_m, float).reshape(-1, 2)
    if t.area == "circle":
        u = rng.random(t.count)
        # Uniform over the disc's area (r = R sqrt(u)), uniform in radius (r = R u: denser near the centre),
        # or the power law between and beyond them (r = R u^p: area density proportional to r^(1/p - 2)).
        if t.placement == "uniform-area":
            r = t.radius_m * np.sqrt(u)
        elif t.placement == "uniform-radius":
            r = t.radius_m * u
        else:  # radial-power: the config's validation requires its exponent
            assert t.radius_exponent is not None
            r = t.radius_m * u ** t.radius_exponent
        a = rng.uniform(0.0, 2.0 * math.pi, t.count)
        return np.column_stack([t.center_xy_m[0] + r * np.cos(a), t.center_xy_m[1] + r * np.sin(a)])
    lo, hi = np.asarray(t.min_xy_m, float), np.asarray(t.max_xy_m, float)
    return lo + (hi - lo) * rng.random((t.count, 2))


def nest_track(cfg: SwarmConfig) -> np.ndarray:
    """(L, 3) nest poses after 0, 1, ... steps of unpaused motion (one row for a still nest).

    A paused nest keeps its step count, so every nest of a batch is a row of this table.
    """
    path = cfg.nest_path()
    if not cfg.nest_moving:
        x, y, h = path.position(0.0)
        return np.array([[float(x), float(y), float(h)]])
    advance = cfg.nest_speed_m_s * cfg.dt_s
    steps = min(cfg.n_steps, int(math.ceil(path.length_m / advance)))
    x, y, h = path.position(np.arange(steps + 1) * advance)
    return np.column_stack([x, y, h])


@dataclass
class RunResults:
    """What a batch of R runs reports.

    ``within`` (R, len(distances_m)): time-averaged robots within each d_r of the nest;
    ``found_time_s`` (R, K): when each target was found (inf if never);
    ``mean_distance`` (R, S): mean robot distance from the nest sampled every block;
    ``nest_end`` (R, 2): where each nest ended; ``reps``: the repetition numbers.
    """

    within: np.ndarray
    found_time_s: np.ndarray
    mean_distance: np.ndarray
    nest_end: np.ndarray
    reps: np.ndarray

    @staticmethod
    def concat(parts: list[RunResults]) -> RunResults:
        return RunResults(*(np.concatenate([getattr(p, f) for p in parts]) for f in
                            ("within", "found_time_s", "mean_distance", "nest_end", "reps")))


@dataclass
class Recording:
    """One run's trajectory in the arrays the telemetry logger takes."""

    times_s: np.ndarray
    robots_xy: np.ndarray
    robots_heading: np.ndarray
    nest_xy: np.ndarray
    work_area_radius_m: float
    targets_xy: np.ndarray | None
    target_found_time_s: np.ndarray | None

    def as_kwargs(self) -> dict:
        return dict(times_s=self.times_s, robots_xy=self.robots_xy, robots_heading=self.robots_heading,
                    nest_xy=self.nest_xy, work_area_radius_m=self.work_area_radius_m,
                    targets_xy=self.targets_xy, target_found_time_s=self.target_found_time_s)


def simulate_plain(cfg: SwarmConfig, seed: int, config_index: int, reps, record_every: int = 0,
                   recording: dict | None = None) -> RunResults:
    """The reference path: every step through ``ChemotaxisController`` and the shared model code."""
    reps = np.asarray(list(reps), dtype=np.int64)
    init = initial_state(cfg, seed, config_index, reps)
    gens = [np.random.Generator(np.random.PCG64(run_seed(seed, config_index, r, CONTROLLER))) for r in reps]
    sound_gens = [np.random.Generator(np.random.PCG64(run_seed(seed, config_index, r, SOUND))) for r in reps]
    motion_gens = [np.random.Generator(np.random.PCG64(run_seed(seed, config_index, r, MOTION))) for r in reps]
    return run_plain(cfg, init, gens, sound_gens, reps, record_every, recording, motion_gens)


def run_plain(cfg: SwarmConfig, init: InitialState, controller_rngs, sound_rngs, reps, record_every: int = 0,
              recording: dict | None = None, motion_rngs=None) -> RunResults:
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
            speed, rate, kick, held_speed, held_rate = (np.asarray(v) for v in motion.realize(
                speed, rate, held_speed, held_rate, c.dt_s, heading_noise, speed_noise, max_lin, max_ang,
                z_heading, z_speed))
            x, y, heading = (np.asarray(v) for v in motion.arc(x, y, motion.turn(heading, kick), speed, rate, c.dt_s))
        else:
            x, y, heading = (np.asarray(v) for v in motion.turn_then_drive(x, y, heading, speed, rate, c.dt_s))
        x, y, contact = (np.asarray(v) for v in motion.confine(x, y, wall_kind, wall, rb.radius_m))
        if cfg.swarm.robot_contact:
            for i in range(R):
                motion.separate_robots(x[i], y[i], contact[i], 2.0 * rb.radius_m)
        if len(track) > 1:
            nest = track[nest_k]
            blocked = front_blocked(nest[:, :2], nest[:, 2], np.stack([x, y], axis=-1), cfg.nest.radius_m,
                                    rb.radius_m, cfg.nest.pause_distance_m)
            nest_k = np.minimum(nest_k + ~blocked, len(track) - 1)
        if K:
            t = init.targets
            dist2 = (x[:, :, None] - t[:, None, :, 0]) ** 2 + (y[:, :, None] - t[:, None, :, 1]) ** 2
            hit = (dist2 <= rb.radius_m ** 2).any(axis=1) & np.isinf(found)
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
    return Recording(times, xy, np.stack([f[3] for f in frames]), np.stack([f[4] for f in frames]),
                     cfg.work_area_radius_m, init.targets[0] if cfg.swarm.targets.count else None,
                     found[0] if cfg.swarm.targets.count else None)
