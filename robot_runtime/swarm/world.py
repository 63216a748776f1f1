"""The batched swarm world: seeds, initial state, the nest's track and results, shared by both engines.

A batch of runs of one configuration (``swarm.config.SwarmConfig``) is advanced together by one of
two engines: the plain path (``plain_engine``) drives every robot of every repetition with one
``ChemotaxisController``; the compiled path (``kernel``) runs the same rule functions compiled with
Numba; ``engine`` picks one. Both start from ``initial_state`` and report ``RunResults``.

Seeds: run ``rep`` of configuration ``config_index`` under master seed ``seed`` uses
``SeedSequence(seed, spawn_key=(config_index, rep, purpose))``, so any run can be replayed alone
and chunks can run anywhere (in-process, Dask) with identical numbers. Motion realism
(``robot.motion``: noise, acceleration limits) draws from its own stream per run (purpose MOTION),
so turning it on leaves every other random number of a run as it was.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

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
        x, y, h = start_poses(
            rng, n, (nx, ny), *cfg.world.start_distance_m, wall=cfg.world.walls.wall(), body_radius_m=cfg.robot.radius_m
        )
        xs.append(x)
        ys.append(y)
        hs.append(h)
        ts.append(_place_targets(cfg.swarm.targets, rng))
    shape = (len(reps), n)
    return InitialState(
        np.array(xs, float).reshape(shape),
        np.array(ys, float).reshape(shape),
        np.array(hs, float).reshape(shape),
        np.array(ts, float).reshape(len(reps), k, 2),
    )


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
            r = t.radius_m * u**t.radius_exponent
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
        return RunResults(
            *(
                np.concatenate([getattr(p, f) for p in parts])
                for f in ("within", "found_time_s", "mean_distance", "nest_end", "reps")
            )
        )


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
        return dict(
            times_s=self.times_s,
            robots_xy=self.robots_xy,
            robots_heading=self.robots_heading,
            nest_xy=self.nest_xy,
            work_area_radius_m=self.work_area_radius_m,
            targets_xy=self.targets_xy,
            target_found_time_s=self.target_found_time_s,
        )
