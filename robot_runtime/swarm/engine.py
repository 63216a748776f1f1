"""Which path simulates a batch: the compiled kernel or the plain controller steps (``swarm.engine``).

The one place that imports both paths, so neither the plain engine nor the kernel imports the
other's dispatcher.
"""

from __future__ import annotations

import numpy as np

from robot_runtime.swarm.config import SwarmConfig
from robot_runtime.swarm.plain_engine import simulate_plain
from robot_runtime.swarm.world import Recording, RunResults


def simulate(cfg: SwarmConfig, seed: int, config_index: int, reps) -> RunResults:
    """Run repetitions ``reps`` of one configuration with the engine the config asks for."""
    reps = np.asarray(list(reps), dtype=np.int64)
    if cfg.use_kernel:
        from robot_runtime.swarm import kernel

        return kernel.simulate_compiled(cfg, seed, config_index, reps)
    return simulate_plain(cfg, seed, config_index, reps)


def record_run(cfg: SwarmConfig, seed: int, config_index: int, rep: int, every_n_steps: int = 40) -> Recording:
    """Replay one run alone and record it every ``every_n_steps`` steps (same engine as ``simulate``)."""
    if cfg.use_kernel:
        from robot_runtime.swarm import kernel

        return kernel.record_compiled(cfg, seed, config_index, rep, every_n_steps)
    rec: dict = {}
    simulate_plain(cfg, seed, config_index, np.array([rep]), record_every=every_n_steps, recording=rec)
    return rec["recording"]
